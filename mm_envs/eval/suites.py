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

The layout families (``layouts1``, ``layouts2``, ``layouts4``, :data:`FAMILY_SUITES`) are
suites too: episode e runs layout ``suite_layouts(...)[e]`` of the family from a random start
of that layout. Suite seed 0, the benchmark's, draws held-out layout seeds
(:meth:`~mm_envs.LayoutFamily.split` ``"test"``, env option ``layout_split="heldout"``)
from ``default_rng([0, robots, 1])`` and the starts from ``default_rng([0, robots, 2])``; any
other suite seed (training's validation: suite seed 1) draws training layouts
(``layout_split="train"``) with new starts, as Procgen selects on training levels. So a
held-out layout is never seen before the benchmark: training draws from the training split
only (``EnvConfig.layout_split`` defaults to ``"train"``), and so does its validation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mm_envs.core.domain import check_scenario, load_scenario, sample_start, sample_starts
from mm_envs.core.generate import LayoutFamily, family_of
from mm_envs.scenario import Scenario

__all__ = [
    "FAMILY_SUITES",
    "FIXED_SUITES",
    "RANDOM_SUITES",
    "chunk_starts",
    "suite_family",
    "suite_layouts",
    "suite_options",
    "suite_robots",
    "suite_scenario",
    "suite_starts",
]

FIXED_SUITES = ("scenario1", "scenario2")
RANDOM_SUITES = ("random1", "random2", "random4")
FAMILY_SUITES = ("layouts1", "layouts2", "layouts4")
# the streams of a family suite: default_rng([seed, robots, stream])
_LAYOUT_STREAM = 1
_START_STREAM = 2


def suite_family(suite: str) -> LayoutFamily | None:
    """The layout family a suite runs (a bundled family's name or a family file), or None.

    :param suite: the suite's name.
    """
    base = suite.split("[", 1)[0] if suite.endswith("]") else suite
    family = family_of(base)
    if family is not None and base != suite:
        raise ValueError(f"suite {suite!r}: a layout family's suite runs every robot of its layouts; drop the [...]")
    return family


def suite_options(suite: str, seed: int) -> dict[str, str]:
    """The env options a suite of suite seed ``seed`` runs with: ``layout_split`` of a family
    suite (``"heldout"`` for suite seed 0, the benchmark's, ``"train"`` otherwise), none for a
    scenario.

    :param suite: the suite's name.
    :param seed: the suite seed.
    """
    if suite_family(suite) is None:
        return {}
    return {"layout_split": "heldout" if seed == 0 else "train"}


def suite_layouts(suite: str, episodes: int, seed: int) -> np.ndarray | None:
    """The layout seeds (E,) of a family suite's episodes (held-out ones for suite seed 0,
    training ones otherwise, :func:`suite_options`), drawn from ``default_rng([seed, robots,
    1])``; None for a scenario's suite.

    :param suite: the suite's name.
    :param episodes: number of episodes E.
    :param seed: suite seed.
    """
    family = suite_family(suite)
    if family is None:
        return None
    rng = np.random.default_rng([seed, family.robots, _LAYOUT_STREAM])
    split = "test" if seed == 0 else "train"
    return np.array([LayoutFamily.draw_seed(rng, split) for _ in range(episodes)], dtype=np.int64)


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


def suite_scenario(suite: str, robots: Sequence[int | str] | None = None, layout_seed: int | None = None) -> Scenario:
    """The scenario a suite runs: the bundled scenario, or the subset of its robots
    (:func:`suite_robots`), checked in D(L).

    A family suite's scenario is one of its layouts: ``layout_seed`` (default the first
    episode's of suite seed 0).

    :param suite: a bundled scenario name, optionally with ``[robots]``, or a family.
    :param robots: the env option ``robots`` (None: the suite's).
    :param layout_seed: a family suite's layout.
    """
    family = suite_family(suite)
    if family is not None:
        if layout_seed is None:
            layouts = suite_layouts(suite, 1, 0)
            assert layouts is not None
            layout_seed = int(layouts[0])
        sc = family.scenario(layout_seed)
        return sc if robots is None else check_scenario(sc.subset(robots))
    base, robots = suite_robots(suite, robots)
    sc = load_scenario(base)
    return sc if robots is None else check_scenario(sc.subset(robots))


def suite_starts(scenario: str, episodes: int, seed: int, robots: Sequence[int | str] | None = None) -> np.ndarray:
    """The start states (E, n, 9) of a suite: a paper scenario's fixed start (E = 1) or
    ``episodes`` draws of a random scenario from ``default_rng([seed, n_robots])``; of a
    subset of its robots (:func:`suite_robots`), their columns of the full suite's starts; of
    a layout family, a draw of each episode's layout (:func:`suite_layouts`) from
    ``default_rng([seed, robots, 2])``, in episode order.

    :param scenario: bundled scenario name, optionally with ``[robots]``.
    :param episodes: number of random starts.
    :param seed: suite seed.
    :param robots: the env option ``robots`` (None: the suite's).
    """
    family = suite_family(scenario)
    if family is not None:  # a random start of each episode's layout
        if robots is not None:
            raise ValueError(f"suite {scenario!r}: a layout family's suite runs every robot; drop robots={robots!r}")
        layouts = suite_layouts(scenario, episodes, seed)
        assert layouts is not None
        rng = np.random.default_rng([seed, family.robots, _START_STREAM])
        return np.stack([sample_start(family.scenario(int(s)), rng) for s in layouts]).astype(np.float64)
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
