"""ThreadedCollector: rollouts stepped in a background thread equal those stepped in the
calling thread, errors reach the caller, and the thread stops when closed."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import mm_envs
from mm_envs.envs import Rollout, ThreadedCollector, collect_rollout

FIELDS = ("obs", "actions", "rewards", "terminated", "truncated", "next_obs", "mask")


def _env() -> mm_envs.envs.BatchedParallelEnv:
    # short episodes, so that rollouts cross episode ends and autoresets
    return mm_envs.batched_parallel_env(
        4, scenario="random2", action_mode="residual", integrator_rtol=1e-4, max_episode_steps=7
    )


def _policy(obs: np.ndarray) -> np.ndarray:
    """Deterministic, and different for every observation."""
    return np.tanh(3.0 * obs[..., :4] + obs[..., 4:8]).astype(np.float32)


def test_threaded_rollouts_equal_those_stepped_in_the_calling_thread() -> None:
    steps, rollouts = 10, 3
    callers: set[str] = set()

    def policy(obs: np.ndarray) -> np.ndarray:
        callers.add(threading.current_thread().name)
        return _policy(obs)

    with ThreadedCollector(_env(), policy, steps, seed=5) as collector:
        got = [collector.get(timeout=120) for _ in range(rollouts)]
    assert callers == {"mm-envs collector"}  # stepped in the collector thread, not here
    env = _env()
    obs, _ = env.reset(seed=5)
    for k in range(rollouts):
        ref = collect_rollout(env, _policy, obs, steps)
        obs = ref.next_obs[-1]
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(got[k], name), getattr(ref, name), err_msg=f"rollout {k} {name}")
    all_done = np.concatenate([r.terminated | r.truncated for r in got])
    assert all_done.any() and not np.concatenate([r.mask for r in got]).all()  # episodes ended and restarted


def test_collect_rollout_records_what_the_env_returned() -> None:
    env = _env()
    obs, _ = env.reset(seed=1)
    r = collect_rollout(env, _policy, obs, 8)
    assert isinstance(r, Rollout) and r.obs.shape == (8, 4, 2, env.task.obs_dim) and r.actions.shape == (8, 4, 2, 4)
    np.testing.assert_array_equal(r.obs[0], obs)
    np.testing.assert_array_equal(r.obs[1:], r.next_obs[:-1])  # each step starts where the last ended
    np.testing.assert_array_equal(r.actions[0], _policy(obs))
    # on the step after an episode's end (autoreset) no agent acts
    ended = (r.terminated | r.truncated)[:-1].any(axis=2)
    assert ended.any() and not r.mask[1:][ended].any()


def test_an_error_in_the_thread_reaches_the_caller_and_close_stops_it() -> None:
    calls = 0

    def failing(obs: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        if calls > 12:
            raise FloatingPointError("policy diverged")
        return _policy(obs)

    collector = ThreadedCollector(_env(), failing, 5, seed=0).start()
    collector.get(timeout=120)
    collector.get(timeout=120)
    with pytest.raises(FloatingPointError, match="policy diverged"):
        collector.get(timeout=120)
    collector.close()
    assert not collector._thread.is_alive()
    running = ThreadedCollector(_env(), _policy, 5, seed=0).start()
    running.close()  # while it collects, or waits to hand a rollout over
    assert not running._thread.is_alive()
    with pytest.raises(RuntimeError, match="already started"):
        running.start()


@pytest.mark.parametrize(("key", "value"), [("steps", 0), ("steps", 2.5), ("ahead", 0), ("steps", True)])
def test_bad_sizes_are_named(key: str, value: object) -> None:
    kwargs = {"steps": 4, "ahead": 1, key: value}
    with pytest.raises(ValueError, match=f"{key} must be a positive integer"):
        ThreadedCollector(_env(), _policy, kwargs.pop("steps"), **kwargs)
