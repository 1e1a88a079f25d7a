"""The ``wrap_heading`` option: which representative of the platform heading th1 the
state carries."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mm_envs
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.task import ParkingTask

P3 = math.pi / 4  # random1's target heading


def _task(mode: str, starts: np.ndarray, **kw: object) -> ParkingTask:
    cfg = EnvConfig(scenario="random1", action_mode="residual", random_start=False, wrap_heading=mode, **kw)
    return ParkingTask(cfg, starts.shape[0])


def _rollout(mode: str, starts: np.ndarray, steps: int, seed: int | None = None, **kw: object):
    """States (T + 1, E, 9) and L_i (T + 1, E) of ``steps`` control intervals (zero or
    seeded random residuals)."""
    task = _task(mode, starts, **kw)
    out = task.reset(None, starts)
    rng = None if seed is None else np.random.default_rng(seed)
    X, L = [task.world.state[:, 0].copy()], [out.phys[:, 0, 0].copy()]
    for _ in range(steps):
        a = np.zeros((len(starts), 1, 4)) if rng is None else rng.uniform(-1, 1, (len(starts), 1, 4))
        out = task.step(a)
        X.append(task.world.state[:, 0].copy())
        L.append(out.phys[:, 0, 0].copy())
    return np.array(X), np.array(L)


def _far_and_near() -> tuple[np.ndarray, np.ndarray]:
    st = mm_envs.sample_starts(mm_envs.load_scenario("random1"), 100, 0)
    far = np.abs(st[:, 0, 2] - P3) > math.pi
    return st[far], st[~far][:8]


def test_wrap_heading_validation() -> None:
    for bad in (True, "yes", None):
        with pytest.raises(ValueError, match="wrap_heading"):
            EnvConfig(scenario="random1", wrap_heading=bad)


def test_start_wrap_is_the_lbcs_from_the_nearest_representative() -> None:
    """``"start"``: a start within pi of p3 runs exactly as without the option; a start
    farther away runs exactly as the same pose given with th1 shifted by 2 pi."""
    far, near = _far_and_near()
    assert len(far) >= 5
    np.testing.assert_array_equal(_rollout("start", near, 30, seed=1)[0], _rollout("off", near, 30, seed=1)[0])
    shifted = far.copy()
    shifted[:, 0, 2] += 2.0 * math.pi * np.round((P3 - far[:, 0, 2]) / (2.0 * math.pi))
    assert np.all(np.abs(shifted[:, 0, 2] - P3) <= math.pi)
    before = far.copy()
    X_wrap, L_wrap = _rollout("start", far, 30)
    np.testing.assert_array_equal(far, before)  # the caller's starts are not changed
    X_off, L_off = _rollout("off", shifted, 30)
    np.testing.assert_allclose(X_wrap, X_off, rtol=0, atol=1e-9)  # th1 + 2 pi k rounds differently
    np.testing.assert_allclose(L_wrap, L_off, rtol=1e-9)
    assert np.all(L_wrap[0] < _rollout("off", far, 0)[1][0])  # the same pose, a smaller L


def test_start_wrap_observation_sees_the_same_pose() -> None:
    far, _ = _far_and_near()
    o_wrap = _task("start", far).reset(None, far).obs
    o_off = _task("off", far).reset(None, far).obs
    ref = slice(19, 23)  # only the reference action u_LbCS differs
    np.testing.assert_allclose(np.delete(o_wrap, np.r_[ref], axis=2), np.delete(o_off, np.r_[ref], axis=2), atol=1e-6)
    assert np.abs(o_wrap[..., ref] - o_off[..., ref]).max() > 1e-3


@pytest.mark.parametrize("seed", [None, 3])
def test_always_wrap_keeps_the_heading_within_pi_and_l_never_increases(seed: int | None) -> None:
    """``"always"``: after every control interval |th1 - p3| <= pi; a shift by 2 pi only
    lowers L, so under the LbCS (zero residual) L never increases, shifts included.
    With random residuals (seed 3) L may rise, but the heading stays in range."""
    st = mm_envs.sample_starts(mm_envs.load_scenario("random1"), 24, 4)
    X, L = _rollout("always", st, 200, seed=seed)
    assert np.all(np.abs(X[:, :, 2] - P3) <= math.pi + 1e-12)
    jumps = np.abs(np.diff(X[:, :, 2], axis=0)) > 4.0
    assert jumps.any()  # some heading was shifted
    if seed is None:
        assert np.all(np.diff(L, axis=0) <= 1e-9 * np.maximum(1.0, L[:-1])), np.diff(L, axis=0).max()
        # the same starts without the option leave some heading more than pi away
        X_off, _ = _rollout("off", st, 200)
        assert (np.abs(X_off[-1, :, 2] - P3) > math.pi).any()


def test_always_wrap_parks_more_of_the_far_starts() -> None:
    """The 13 starts of the held-out suite that begin more than pi from p3: without the
    option the LbCS winds most of them further; with it, most end near p3."""
    far, _ = _far_and_near()
    X_off, _ = _rollout("off", far, 40)
    X_on, _ = _rollout("always", far, 40)
    err = lambda X: np.abs(X[-1, :, 2] - P3)  # noqa: E731
    assert (err(X_on) < 1.0).sum() >= len(far) // 2
    assert (err(X_off) < 1.0).sum() <= 3
