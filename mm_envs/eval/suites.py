"""The benchmark's suites: the paper's fixed scenarios and seeded random starts.

The suite of the benchmark is the paper's ``scenario1`` and ``scenario2`` (their fixed
starts, one episode each) and random starts of the bundled ``random1``, ``random2`` and
``random4`` (1, 2 and 4 robots), drawn by :func:`mm_envs.core.domain.sample_starts` from
``numpy.random.default_rng([seed, n_robots])``, a stream no training run uses (training
resets are seeded with plain integers). Every policy sees the same starts.

A suite may run a subset of a scenario's robots: ``"random2[mm2]"`` (the name of
:meth:`Scenario.subset <mm_envs.scenario.Scenario.subset>`, robots by name or index) is
robot mm2 of random2 alone, from the random2 suite's own starts (its column of them), so
that it compares with the full suite start for start. The env option ``robots`` does the
same to every suite.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mm_envs.core.domain import check_scenario, load_scenario, sample_starts
from mm_envs.scenario import Scenario

__all__ = ["FIXED_SUITES", "RANDOM_SUITES", "chunk_starts", "suite_robots", "suite_scenario", "suite_starts"]

FIXED_SUITES = ("scenario1", "scenario2")
RANDOM_SUITES = ("random1", "random2", "random4")


def suite_robots(suite: str, robots: Sequence[int | str] | None = None) -> tuple[str, tuple[int | str, ...] | None]:
    """The scenario and the robots of a suite: ``"random2[mm2]"`` is ``("random2", ("mm2",))``,
    ``"random4[0,2]"`` ``("random4", (0, 2))`` (an entry of digits that is no robot's name is
    an index), ``"random2"`` ``("random2", robots)``.

    :param suite: a bundled scenario name, optionally with ``[robots]``.
    :param robots: the env option ``robots`` (None: all); refused beside a suite's own.
    """
    if not suite.endswith("]") or "[" not in suite:
        return suite, None if robots is None else tuple(robots)
    base, inner = suite[:-1].split("[", 1)
    if robots is not None:
        raise ValueError(f"suite {suite!r} names its robots: drop the env option robots={robots!r}")
    names = load_scenario(base).robot_names
    picked = tuple(int(t) if t not in names and t.isdigit() else t for t in (s.strip() for s in inner.split(",")) if t)
    return base, picked


def suite_scenario(suite: str, robots: Sequence[int | str] | None = None) -> Scenario:
    """The scenario a suite runs: the bundled scenario, or the subset of its robots
    (:func:`suite_robots`), checked in D(L).

    :param suite: a bundled scenario name, optionally with ``[robots]``.
    :param robots: the env option ``robots`` (None: the suite's).
    """
    base, robots = suite_robots(suite, robots)
    sc = load_scenario(base)
    return sc if robots is None else check_scenario(sc.subset(robots))


def suite_starts(scenario: str, episodes: int, seed: int, robots: Sequence[int | str] | None = None) -> np.ndarray:
    """The start states (E, n, 9) of a suite: a paper scenario's fixed start (E = 1) or
    ``episodes`` draws of a random scenario from ``default_rng([seed, n_robots])``; of a
    subset of its robots (:func:`suite_robots`), their columns of the full suite's starts.

    :param scenario: bundled scenario name, optionally with ``[robots]``.
    :param episodes: number of random starts.
    :param seed: suite seed.
    :param robots: the env option ``robots`` (None: the suite's).
    """
    base, robots = suite_robots(scenario, robots)
    sc = load_scenario(base)
    starts = sc.initial_state()[None] if sc.random_start is None else sample_starts(sc, episodes, seed)
    if robots is None:
        return starts
    return starts[:, list(sc.robot_indices(robots))]


def chunk_starts(starts: np.ndarray, chunk: int | None) -> list[np.ndarray]:
    """A suite's starts cut, in order, into chunks of ``chunk`` episodes (the last one
    shorter), or left whole (``None``).

    :param starts: start states (E, n, 9).
    :param chunk: episodes per chunk, or ``None`` for one chunk of every start.
    """
    if chunk is None:
        return [starts]
    return [starts[k : k + chunk] for k in range(0, starts.shape[0], chunk)]
