"""Test selection: ``slow`` marks what a contributor's fast loop leaves out.

``python -m pytest -m "not slow"`` runs the fast subset (the mathematics, the scenario
loader, the environments, evaluation, the command line and the lab's quick checks); CI runs
everything. Slow are the tests of the MARL stacks and of Ray (``tests/marl``, ``tests/ray``:
experiments, Ray instances, tutorials run end to end) and the training runs in subprocesses
(modules that set ``pytestmark = pytest.mark.slow``), plus single tests marked in place.
"""

from __future__ import annotations

import pytest

# test directories whose every test is slow
SLOW_DIRS = frozenset({"marl", "ray"})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.parent.name in SLOW_DIRS:
            item.add_marker(pytest.mark.slow)
