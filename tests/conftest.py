"""Test selection: ``slow`` marks what a contributor's fast loop leaves out.

``python -m pytest -m "not slow"`` runs the fast subset (the mathematics, the scenario
loader, the environments, evaluation, the command line and the lab's quick checks); CI runs
everything. Slow are the tests of the MARL stacks and of Ray (``tests/marl``, ``tests/ray``:
experiments, Ray instances, tutorials run end to end) and the training runs in subprocesses
(modules that set ``pytestmark = pytest.mark.slow``), plus single tests marked in place.
"""

from __future__ import annotations

import importlib.util

import pytest

# test directories whose every test is slow
SLOW_DIRS = frozenset({"marl", "ray"})


def pytest_configure(config: pytest.Config) -> None:
    # torch's default of one thread per core spins its workers against the tests' own work:
    # on 2 shared cores a small MLP update took 110-280 ms with 2 threads against 12 ms with 1
    # (the CLI defaults to 1 too, --torch-threads). Only where torch is installed: the core
    # install's tests run without it
    if importlib.util.find_spec("torch") is not None:
        import torch

        torch.set_num_threads(1)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.parent.name in SLOW_DIRS:
            item.add_marker(pytest.mark.slow)
