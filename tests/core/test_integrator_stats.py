"""The core's named records: the integrator statistics ST_* are what the integrator counts."""

from __future__ import annotations

import numpy as np

import mm_envs
from mm_envs.core.integrator import MODE_LBCS, STATUS_OK, IntegratorOptions, integrate_interval
from mm_envs.core.layout import ST_ACCEPTED, ST_EVALS, ST_K1_VALID, ST_REJECTED, ST_SIZE, scenario_params


def test_integrator_statistics_slots() -> None:
    sc = mm_envs.load_scenario("scenario2")
    x = sc.initial_state()
    n = sc.n_robots
    args = (scenario_params(sc), MODE_LBCS, np.zeros((n, 4)), np.zeros(n, dtype=np.bool_))
    opts = IntegratorOptions().as_array()
    k1 = np.empty_like(x)
    stats = np.zeros(ST_SIZE)
    status, h = integrate_interval(x, 0.0, 0.5, 1e-3, *args, opts, k1, stats)
    assert status == STATUS_OK
    # the first call evaluates f(x(t0)) once, then 6 stages per attempted step (DP5(4), FSAL)
    attempts = stats[ST_ACCEPTED] + stats[ST_REJECTED]
    assert stats[ST_ACCEPTED] >= 1 and stats[ST_EVALS] == 1 + 6 * attempts
    assert stats[ST_K1_VALID] == 1.0
    # with k1 valid the next interval reuses it: no extra evaluation
    before = stats.copy()
    status, _ = integrate_interval(x, 0.5, 1.0, h, *args, opts, k1, stats)
    assert status == STATUS_OK
    attempts = (stats[ST_ACCEPTED] - before[ST_ACCEPTED]) + (stats[ST_REJECTED] - before[ST_REJECTED])
    assert stats[ST_EVALS] - before[ST_EVALS] == 6 * attempts
    # simulate reports the same counters by name
    traj = mm_envs.simulate("scenario1", duration=1.0)
    assert traj.stats["rhs_evaluations"] == 1 + 6 * (traj.stats["accepted"] + traj.stats["rejected"])
