"""The seed statistics (Agarwal et al. 2021) against their definitions."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.eval.stats import iqm, performance_profile, probability_of_improvement, stratified_bootstrap_ci


def test_aggregate_estimators_match_their_definitions() -> None:
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0])
    assert iqm(x) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))  # 2 of 8 trimmed from each end
    assert iqm([0.3, 0.5, 0.9]) == pytest.approx(np.mean([0.3, 0.5, 0.9]))  # 3 runs: nothing trimmed
    s = np.array([[0.1, 0.5], [0.2, 0.6], [0.3, 0.7]])
    lo, hi = stratified_bootstrap_ci(s, reps=500)
    assert 0.1 <= lo <= iqm(s) <= hi <= 0.7
    assert stratified_bootstrap_ci(s, reps=500) == (lo, hi)  # seeded
    assert stratified_bootstrap_ci(np.full((3, 2), 0.4), reps=50) == (pytest.approx(0.4), pytest.approx(0.4))
    np.testing.assert_allclose(performance_profile(s, [0.0, 0.25, 0.65]), [1.0, 4 / 6, 1 / 6])
    assert probability_of_improvement(s + 1, s) == 1.0 and probability_of_improvement(s, s + 1) == 0.0
    assert probability_of_improvement(s, s) == pytest.approx(0.5)
