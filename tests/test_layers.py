"""The test suite keeps the layers too: tests of a layer import nothing above it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
# the packages above each tested layer (loading a scenario ends in mm_envs.core.domain, so
# the scenario tests use the core too)
ABOVE = {
    "scenario": ("mm_envs.envs", "mm_envs.viz", "mm_envs.rl", "baselines"),
    "core": ("mm_envs.envs", "mm_envs.viz", "mm_envs.rl", "baselines"),
    "envs": ("mm_envs.eval", "mm_envs.rl", "baselines"),
    # the evaluation's tests run on the core install: the benchmark's orchestration
    # (baselines.benchmark) with the reference policies, nothing of the extras
    "eval": ("mm_envs.rl", "torch", "stable_baselines3", "torchrl", "ray", "tqdm", "yaml"),
}


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("layer", sorted(ABOVE))
def test_tests_of_a_layer_import_nothing_above_it(layer: str) -> None:
    files = sorted((TESTS / layer).glob("*.py"))
    assert files, f"no tests in tests/{layer}"
    bad = {
        f.name: sorted(m for m in _imports(f) if any(m == a or m.startswith(a + ".") for a in ABOVE[layer]))
        for f in files
    }
    assert not any(bad.values()), bad
