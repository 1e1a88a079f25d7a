"""Metrics of the benchmark: the Wilson interval and the end modes."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.core.parking import END_MODES, behind_bay_wall
from mm_envs.eval.metrics import evaluate, wilson_interval
from mm_envs.eval.policy import make_policy
from mm_envs.eval.suites import suite_starts


def test_wilson_interval() -> None:
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_failure_modes_agree_with_the_benchmark_and_the_geometry() -> None:
    sc = mm_envs.load_scenario("random1")
    target = np.array(sc.robots[0].target.end_effector)
    bay = sc.robots[0].bay
    assert behind_bay_wall(np.array([22.6, 26.7]), target, bay)  # above the upper wall
    assert not behind_bay_wall(np.array([22.0, 22.0]), target, bay)  # in the bay mouth
    assert not behind_bay_wall(np.array([5.0, 5.0]), target, bay)  # beyond the walls' extent
    starts = suite_starts("random1", 12, 0)
    m, _ = evaluate(make_policy("lyapunov"), "random1", starts, failure_modes=True)
    modes = m["end_modes"]
    assert sum(modes.values()) == 12 and set(modes) <= set(END_MODES)
    assert modes["parked"] == m["successes"]
    assert modes["behind a bay wall"] > 0  # the LbCS's typical trap is among the first 12 starts
