"""The batched multi-agent face equals B separate ParallelEnvs, step for step."""

from __future__ import annotations

import copy
import functools
import pickle

import numpy as np
import pytest
from _rows import agent_rows, assert_row  # tests/envs/_rows.py
from gymnasium.vector import AutoresetMode

import mm_envs

INFO_KEYS = (
    "is_success",
    "violation",
    "violation_family",
    "avoidance_minima",
    "cost",
    "lyapunov",
    "reference_action",
    "present",
)


def _separate(B: int, seed: int, **kw):
    envs = [mm_envs.parallel_env(**kw) for _ in range(B)]
    firsts = [e.reset(seed=seed + i) for i, e in enumerate(envs)]
    return envs, firsts


_as_arrays = functools.partial(agent_rows, info_keys=INFO_KEYS)
_compare = assert_row


def _run(mode: AutoresetMode, steps: int, scale: float, seed: int = 5, B: int = 3, **kw):
    """Step both faces with the same random actions; return the events seen."""
    benv = mm_envs.batched_parallel_env(B, autoreset_mode=mode, **kw)
    obs, infos = benv.reset(seed=seed)
    envs, firsts = _separate(B, seed, **kw)
    for b, (o, inf) in enumerate(firsts):
        _compare({"obs": obs, **infos}, b, _as_arrays(envs[b], o, infos=inf), "reset")
    rng = np.random.default_rng(seed)
    events = {"parked": 0, "violation_family": 0, "truncated": 0, "resets": 0}
    pending = np.zeros(B, dtype=bool)  # NEXT_STEP: ended at the last step
    for t in range(steps):
        actions = (scale * rng.uniform(-1, 1, (B, benv.n, 4))).astype(np.float32)
        obs, rew, term, trunc, infos = benv.step(actions)
        got = {"obs": obs, "rew": rew, "term": term, "trunc": trunc, **infos}
        for b, env in enumerate(envs):
            where = f"step {t}, env {b}"
            if pending[b]:  # the batched env resets it on this step, reward 0
                o, inf = env.reset()
                single = _as_arrays(env, o, infos=inf)
                _compare(got, b, single, where + " (next-step reset)")
                assert not rew[b].any() and not term[b].any() and not trunc[b].any()
                pending[b] = False
                events["resets"] += 1
                continue
            single = _as_arrays(env, *env.step({a: actions[b, i] for i, a in enumerate(env.possible_agents)}))
            over = not env.agents
            if over:
                events["parked"] += int(single["is_success"].sum())
                events["violation_family"] += int((single["violation_family"] >= 0).sum())
                events["truncated"] += int(single["trunc"].sum())
                pending[b] = mode == AutoresetMode.NEXT_STEP
            if mode == AutoresetMode.SAME_STEP and over:
                assert infos["_final_obs"][b]
                final = {"obs": infos["final_obs"], **infos["final_info"]}
                _compare(final, b, {k: v for k, v in single.items() if k in final}, where + " (final)")
                for k in ("rew", "term", "trunc"):
                    np.testing.assert_array_equal(got[k][b], single[k], err_msg=where)
                o, inf = env.reset()
                _compare(got, b, _as_arrays(env, o, infos=inf), where + " (same-step reset)")
                events["resets"] += 1
            else:
                _compare(got, b, single, where)
            np.testing.assert_array_equal(infos["agent_mask"][b], env.task.active[0], err_msg=where)
        np.testing.assert_array_equal(
            benv.state(), np.stack([np.concatenate([o for o in got["obs"][b]]) for b in range(B)])
        )
    return events


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=["next_step", "same_step"])
def test_residual_mode_equals_separate_envs_through_parking_and_time_limits(mode) -> None:
    # scenario1 under small residuals: mm_1 parks near step 427, the 22 s limit stops mm_0
    ev = _run(mode, 900, 0.05, scenario="scenario1", action_mode="residual", time_limit=22.0)
    assert ev["parked"] >= 3 and ev["truncated"] >= 3 and ev["resets"] >= 3, ev
    # random starts: every reset draws from the env's own generator
    ev = _run(mode, 300, 0.2, scenario="random2", action_mode="residual", time_limit=5.0)
    assert ev["truncated"] > 0 and ev["resets"] >= 6, ev


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=["next_step", "same_step"])
def test_acceleration_mode_equals_separate_envs_through_violations(mode) -> None:
    ev = _run(mode, 150, 1.0, scenario="scenario2", action_mode="acceleration")
    assert ev["violation_family"] > 0 and ev["resets"] >= 3, ev


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=["next_step", "same_step"])
def test_robot_dropout_equals_separate_envs_through_autoresets(mode) -> None:
    # each env draws its robots from its own generator at every reset, autoresets included
    ev = _run(mode, 120, 0.2, scenario="random4", action_mode="residual", time_limit=1.5, robot_dropout=0.5)
    assert ev["resets"] >= 6, ev


def test_a_parked_agent_is_masked_frozen_and_unrewarded_until_its_env_ends() -> None:
    benv = mm_envs.batched_parallel_env(2, scenario="scenario1", action_mode="residual")
    benv.reset(seed=0)
    zero = np.zeros((2, 2, 4), np.float32)
    for t in range(1, 481):
        obs, rew, term, trunc, infos = benv.step(zero)
        if t == 427:  # mm_1 parks: masked, its observation kept; nothing is reported yet
            assert benv.agent_mask.tolist() == [[True, False]] * 2
            frozen = obs[:, 1].copy()
            assert not term.any() and (rew[:, 1] > 5.0).all()
        if t > 427:
            np.testing.assert_array_equal(obs[:, 1], frozen)
            assert (rew[:, 1] == 0).all()
        if t < 480:
            assert not term.any()
    assert term.all() and not trunc.any() and infos["is_success"].all()
    assert not benv.agent_mask.any()


def test_disabled_autoreset_and_reset_mask() -> None:
    benv = mm_envs.batched_parallel_env(3, scenario="scenario2", action_mode="acceleration", autoreset_mode="disabled")
    obs0, _ = benv.reset(seed=1)
    actions = np.zeros((3, 4, 4), np.float32)
    actions[0], actions[2] = 1.0, -1.0  # env 0 fails first
    for _ in range(100):
        obs, _, term, _, _ = benv.step(actions)
        if term.any():
            break
    ended = term.any(axis=1)
    assert ended.any() and not ended.all()
    with pytest.raises(RuntimeError, match="reset them first"):
        benv.step(actions)
    obs2, _ = benv.reset(options={"reset_mask": ended})
    np.testing.assert_array_equal(obs2[~ended], obs[~ended])  # the others keep their episode
    np.testing.assert_array_equal(obs2[ended], obs0[ended])  # scenario2's fixed start
    benv.step(actions)


def test_bad_input_is_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="num_envs must be a positive integer, got 0"):
        mm_envs.batched_parallel_env(0)
    with pytest.raises(ValueError, match="finished_agents must be 'stay'"):
        mm_envs.batched_parallel_env(2, finished_agents="leave")
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        mm_envs.batched_parallel_env(2, frameskip=4)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        mm_envs.batched_parallel_env(2, autoreset_mode="sometimes")
    benv = mm_envs.batched_parallel_env(2, scenario="scenario1")
    with pytest.raises(RuntimeError, match="before reset"):
        benv.step(np.zeros((2, 2, 4)))
    benv.reset(seed=0)
    with pytest.raises(ValueError, match=r"must have shape \(2, 2, 4\)"):
        benv.step(np.zeros((2, 8)))
    bad = np.zeros((2, 2, 4))
    bad[1, 0, 2] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        benv.step(bad)
    with pytest.raises(ValueError, match=r"env_index must be in \[0, 2\)"):
        benv.render(5)


def test_render_draws_a_chosen_env() -> None:
    pytest.importorskip("matplotlib")
    benv = mm_envs.batched_parallel_env(2, scenario="random2", render_mode="rgb_array")
    benv.reset(seed=0)
    f0, f1 = benv.render(), benv.render(1)
    assert f0.ndim == 3 and f0.shape == f1.shape and not np.array_equal(f0, f1)


def test_a_copy_continues_step_for_step() -> None:
    benv = mm_envs.batched_parallel_env(3, scenario="random2", action_mode="residual", time_limit=3.0)
    benv.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(30):
        benv.step(rng.uniform(-0.3, 0.3, (3, 2, 4)))
    twins = [copy.deepcopy(benv), pickle.loads(pickle.dumps(benv))]
    for _ in range(60):  # through the time limit and the next-step resets
        a = rng.uniform(-0.3, 0.3, (3, 2, 4))
        want = benv.step(a)
        for twin in twins:
            got = twin.step(a)
            for x, y in zip(got[:4], want[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            np.testing.assert_array_equal(twin.agent_mask, benv.agent_mask)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP], ids=["next_step", "same_step"])
def test_the_action_filter_state_is_per_env_and_cleared_at_each_autoreset(mode) -> None:
    # the observation holds the filter state: a state carried over an autoreset, or shared
    # between envs, would differ from the separate envs' (each reset on its own)
    ev = _run(mode, 300, 0.5, scenario="random2", action_mode="residual", time_limit=3.0, action_filter=0.5)
    assert ev["truncated"] > 0 and ev["resets"] >= 6, ev
