"""The wall-time limit every backend shares: stop before an iteration that would end past it."""

from __future__ import annotations

import pytest

from baselines.train import common
from baselines.train.common import TimeBudget


def test_a_budget_stops_before_an_iteration_that_would_end_past_the_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter([100.0, 103.0, 106.5, 108.0])  # the calls: before iterations 1-4
    monkeypatch.setattr(common.time, "time", lambda: next(clock))
    budget = TimeBudget(10.0, t_start=98.0)
    assert not budget.stop_before_next()  # 2 s used, the first iteration's length unknown
    assert not budget.stop_before_next()  # 5 s used, the last one took 3 s: 8 s < 10 s
    assert budget.stop_before_next()  # 8.5 s used + 3.5 s ahead >= 10 s
    assert budget.stopped and budget.reason == "time limit 10 s"


def test_no_limit_never_stops(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter([1e6, 2e6])
    monkeypatch.setattr(common.time, "time", lambda: next(clock))
    budget = TimeBudget(0.0, t_start=0.0)
    assert not budget.stop_before_next() and not budget.stop_before_next() and not budget.stopped
