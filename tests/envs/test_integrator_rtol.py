"""``integrator_rtol``: the residual-mode integrator's relative tolerance as an env option.

A relaxed tolerance must reach the integrator, cost fewer right-hand-side evaluations,
never let a state leave D(L) unreported, and stay out of the policy contract (what it
changes in evaluated outcomes: tests/eval/test_integrator_rtol_outcomes.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mm_envs
from mm_envs.core.avoidance import avoidance
from mm_envs.core.integrator import DEFAULT_ATOL, DEFAULT_RTOL
from mm_envs.core.layout import OPT_ATOL, OPT_RTOL, ST_EVALS
from mm_envs.envs.config import POLICY_OPTIONS, EnvConfig
from mm_envs.envs.records import OPTS_EVENTS, OPTS_EXACT


def test_the_default_is_the_cores_and_reaches_both_option_records() -> None:
    assert EnvConfig().integrator_rtol == DEFAULT_RTOL == 1e-7
    for rtol in (DEFAULT_RTOL, 1e-4):
        env = mm_envs.batched_parallel_env(2, scenario="random2", action_mode="residual", integrator_rtol=rtol)
        opts = env.task.world.opts
        for row in (OPTS_EXACT, OPTS_EVENTS):
            assert opts[row, OPT_RTOL] == rtol
            assert opts[row, OPT_ATOL] == DEFAULT_ATOL  # atol does not follow (EnvConfig's docstring)


@pytest.mark.parametrize("bad", [0.0, -1e-4, math.nan, math.inf, 1e-13, 0.1, True, "1e-4", None])
def test_a_bad_tolerance_is_named(bad: object) -> None:
    with pytest.raises(ValueError, match=r"integrator_rtol must be a number in \[1e-12, 0.01\], got"):
        EnvConfig(action_mode="residual", integrator_rtol=bad)


def test_the_tolerance_is_no_policy_option() -> None:
    assert "integrator_rtol" not in POLICY_OPTIONS
    assert "integrator_rtol" not in EnvConfig(action_mode="residual", integrator_rtol=1e-4).policy_contract()


def test_acceleration_mode_refuses_a_tolerance_it_has_no_use_for() -> None:
    with pytest.raises(ValueError, match="integrator_rtol=0.0001 needs action_mode='residual'"):
        mm_envs.parallel_env(scenario="scenario1", integrator_rtol=1e-4)
    assert EnvConfig(integrator_rtol=1e-7).integrator_rtol == DEFAULT_RTOL  # the default is no request
    EnvConfig(action_mode="residual", integrator_rtol=1e-2)  # both ends of the range
    EnvConfig(action_mode="residual", integrator_rtol=1e-12)


def _evaluations_per_interval(rtol: float, steps: int = 40) -> float:
    env = mm_envs.batched_parallel_env(16, scenario="random4", action_mode="residual", integrator_rtol=rtol)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    stats = env.task.world.stats
    evals = intervals = 0.0
    for _ in range(steps):
        before = stats[:, ST_EVALS].copy()
        live = env.agent_mask.any(axis=1)
        env.step(rng.uniform(-1.0, 1.0, (16, env.n, 4)).astype(np.float32))
        grew = stats[:, ST_EVALS] >= before  # a reset row starts its counter at 0
        evals += float((stats[:, ST_EVALS] - before)[live & grew].sum())
        intervals += float((live & grew).sum())
    return evals / intervals


def test_a_relaxed_tolerance_costs_fewer_evaluations() -> None:
    default, relaxed = _evaluations_per_interval(DEFAULT_RTOL), _evaluations_per_interval(1e-4)
    assert relaxed < 0.6 * default, (default, relaxed)
    assert relaxed >= 7  # at least one DP5(4) step per interval


@pytest.mark.parametrize("rtol", [1e-4, 1e-3])
@pytest.mark.parametrize("speed_guard", [0.2, 0.0], ids=["guarded", "unguarded"])
def test_random_residuals_never_leave_the_domain_unreported(rtol: float, speed_guard: float) -> None:
    """Random residuals on random4 at a relaxed tolerance: after every step every robot's
    state lies in D(L) (each avoidance function > 0, checked from the state by the core's
    avoidance functions) and th3 keeps its sign unless a singularity violation is reported.
    Without the speed guard random residuals drive robots into the speed barriers, so the
    located events (violations) are exercised too."""
    B = 32
    env = mm_envs.batched_parallel_env(
        B, scenario="random4", action_mode="residual", integrator_rtol=rtol, speed_guard=speed_guard
    )
    sc = env.scenario
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    violations = 0
    singular = mm_envs.VIOLATIONS.index("singularities")
    for _ in range(200):
        before = env.physical_state.copy()
        live = env.agent_mask
        _, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, (B, env.n, 4)).astype(np.float32))
        state = env.physical_state
        assert np.isfinite(state).all()
        for fam, values in avoidance(sc, state).items():
            assert (values > 0.0).all(), fam
        reported = info["violation"] & live
        violations += int(reported.sum())
        flipped = live & ((state[..., 4] > 0) != (before[..., 4] > 0))
        assert not (flipped & ~(info["violation_family"] == singular)).any()
    if speed_guard == 0.0:
        assert violations > 0  # the event path ran
