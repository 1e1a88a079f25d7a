"""Start curricula: the batched faces move each drawn start through the hook, at reset and at
every autoreset; at progress 1 the shipped one gives the scenario's starts exactly."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.core.avoidance import avoidance
from mm_envs.core.domain import load_scenario, with_start
from mm_envs.envs.curriculum import CURRICULA, TowardTarget, check_progress
from mm_envs.envs.vector import MMParkingVectorEnv


def _starts_over_autoresets(env, steps: int, seed: int = 3) -> list[np.ndarray]:
    """The first observations of every episode in ``steps`` zero-action steps (SAME_STEP)."""
    obs, _ = env.reset(seed=seed)
    firsts = [obs.copy()]
    zeros = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        obs, _, _, _, info = env.step(zeros)
        if info.get("_final_obs") is not None and info["_final_obs"].any():
            firsts.append(obs[info["_final_obs"]].copy())
    return firsts


@pytest.mark.parametrize("face", ["batched", "vector"])
def test_progress_one_gives_the_scenarios_starts_exactly(face: str) -> None:
    def make():
        kw = {"scenario": "random2", "time_limit": 1.0, "autoreset_mode": "same_step"}
        return mm_envs.batched_parallel_env(3, **kw) if face == "batched" else MMParkingVectorEnv(3, **kw)

    plain, curried = make(), make()
    curried.set_start_curriculum(TowardTarget())
    curried.set_start_progress(1.0)
    a, b = _starts_over_autoresets(plain, 60), _starts_over_autoresets(curried, 60)
    assert len(a) == len(b) > 3  # the first reset and several autoresets
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # early in training they differ, and the same seeds give the same moved starts
    early = [make(), make()]
    for env in early:
        env.set_start_curriculum(TowardTarget())
        env.set_start_progress(0.0)
    c, d = (_starts_over_autoresets(env, 60) for env in early)
    assert not np.array_equal(a[0], c[0])
    for x, y in zip(c, d, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("scenario", ["random1", "random2", "random4"])
def test_toward_target_starts_lie_in_d_of_l_and_nearer_the_target(scenario: str) -> None:
    sc = load_scenario(scenario)
    rng = np.random.default_rng(0)
    from mm_envs.core.domain import sample_start

    cur = TowardTarget()
    target = sc.target_state()
    for _ in range(30):
        drawn = sample_start(sc, rng)
        for progress in (0.0, 0.2, 0.4):
            moved = cur(sc, drawn.copy(), progress)
            with_start(sc, moved)  # raises outside D(L)
            assert all(v.min() > sc.random_start.margin for v in avoidance(sc, moved[None]).values() if v.size)
            assert np.abs(moved - target).sum() <= np.abs(drawn - target).sum() + 1e-12
        assert cur(sc, drawn, 0.5) is drawn and cur(sc, drawn, 1.0) is drawn
    assert [cur.weight(p) for p in (0.0, 0.25, 0.5, 1.0)] == pytest.approx([0.3, 0.65, 1.0, 1.0])


def test_the_hook_sees_every_drawn_start_and_the_progress() -> None:
    calls = []

    def recorder(scenario, start, progress):
        calls.append((scenario.name, start.shape, progress))
        return start

    env = mm_envs.batched_parallel_env(2, scenario="random2", time_limit=1.0, autoreset_mode="same_step")
    env.set_start_curriculum(recorder)
    env.set_start_progress(0.25)
    env.reset(seed=0)
    env.set_start_progress(0.75)
    for _ in range(25):
        env.step(np.zeros((2, 2, 4), dtype=np.float32))
    assert calls[:2] == [("random2", (2, 9), 0.25)] * 2
    assert len(calls) > 2 and all(c == ("random2", (2, 9), 0.75) for c in calls[2:])
    # starts given as options are not moved
    n = len(calls)
    env.reset(options={"state": load_scenario("random2").initial_state()})
    assert len(calls) == n


def test_a_start_outside_d_of_l_is_refused() -> None:
    def collide(scenario, start, progress):
        out = start.copy()
        out[1, :5] = out[0, :5]  # both robots on one spot
        return out

    env = mm_envs.batched_parallel_env(1, scenario="random2")
    env.set_start_curriculum(collide)
    with pytest.raises(
        ValueError, match="start curriculum .*collide.* at progress 0: not a start of 'random2' inside D"
    ):
        env.reset(seed=0)


def test_bad_progress_and_curricula_are_refused() -> None:
    env = mm_envs.batched_parallel_env(1, scenario="random2")
    for bad in (-0.1, 1.5, float("nan"), True, "0.5"):
        with pytest.raises(ValueError, match="progress must be a number in \\[0, 1\\]"):
            env.set_start_progress(bad)
    with pytest.raises(TypeError, match="curriculum must be"):
        env.set_start_curriculum(3)
    with pytest.raises(ValueError, match="begin must be a number in \\(0, 1\\]"):
        TowardTarget(begin=0.0)
    assert check_progress(1) == 1.0 and isinstance(CURRICULA["toward-target"], TowardTarget)
