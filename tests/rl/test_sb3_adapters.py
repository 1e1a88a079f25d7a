"""The SB3 adapters: the vector adapter equals separate envs; the parallel adapter's slots and dead agents."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from mm_envs.envs import parallel_env


def test_vector_adapter_matches_separate_envs() -> None:
    """VectorEnvAdapter: SB3 semantics (same-step reset, terminal_observation,
    TimeLimit.truncated, episode stats) against separate gym envs with the same seeds."""
    from mm_envs.rl.sb3 import make_vec_env

    B, steps = 3, 25
    venv = make_vec_env("MMParkingRandom-v1", n_envs=B, seed=10, action_mode="residual", max_episode_steps=steps)
    envs = [gym.make("MMParkingRandom-v1", action_mode="residual", max_episode_steps=steps) for _ in range(B)]
    obs = venv.reset()
    ref = [e.reset(seed=10 + i)[0] for i, e in enumerate(envs)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(2 * steps + 3):
        act = rng.uniform(-1, 1, (B, 4)).astype(np.float32)
        obs, rew, done, infos = venv.step(act)
        for i, e in enumerate(envs):
            o, r, te, tr, info = e.step(act[i])
            assert rew[i] == pytest.approx(r, abs=1e-5)
            assert done[i] == (te or tr)
            if te or tr:
                ends += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                assert infos[i]["episode"]["l"] >= 1
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ends >= B


def test_parallel_adapter_slots_and_dead_agents() -> None:
    """ParallelEnvAdapter: one slot per agent; an agent that finishes early reports done
    once with its terminal observation, then plays a dead episode (reward 0, actions
    ignored) until its copy resets; observations equal a plain ParallelEnv's."""
    from mm_envs.rl.sb3 import ParallelEnvAdapter

    kw = dict(scenario="scenario1", action_mode="residual", time_limit=40.0, finished_agents="leave")
    adapter = ParallelEnvAdapter([lambda: parallel_env(**kw) for _ in range(2)], seed=0)
    assert adapter.num_envs == 4
    plain = parallel_env(**kw)
    obs = adapter.reset()
    pobs, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs[0], pobs["mm_0"])
    np.testing.assert_array_equal(obs[1], pobs["mm_1"])
    zeros = np.zeros((4, 4), dtype=np.float32)
    done_steps: dict[int, list[int]] = {k: [] for k in range(4)}
    dead_seen = False
    for t in range(1, 801):
        obs, rew, done, infos = adapter.step(zeros)
        if plain.agents:
            po, pr, pte, ptr, _ = plain.step({a: np.zeros(4) for a in plain.agents})
            for i, a in enumerate(("mm_0", "mm_1")):
                if a in po:
                    assert rew[i] == pytest.approx(pr[a], abs=1e-6)
                    if not done[i]:
                        np.testing.assert_array_equal(obs[i], po[a])
                    else:
                        np.testing.assert_array_equal(infos[i]["terminal_observation"], po[a])
                else:
                    assert rew[i] == 0.0
        for k in range(4):
            if done[k]:
                done_steps[k].append(t)
                dead_seen |= bool(infos[k].get("dead"))
                assert "terminal_observation" in infos[k]
    # scenario1 under the LbCS: both robots park, at different times
    first = [done_steps[0][0], done_steps[1][0]]
    assert first[0] != first[1]
    assert dead_seen
    # the copy resets once both are done: the later robot's end and the dead slot's end coincide
    later = max(first)
    assert later in done_steps[0] and later in done_steps[1]
