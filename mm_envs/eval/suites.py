"""The benchmark's suites: the paper's fixed scenarios and seeded random starts.

The suite of the benchmark is the paper's ``scenario1`` and ``scenario2`` (their fixed
starts, one episode each) and random starts of the bundled ``random1``, ``random2`` and
``random4`` (1, 2 and 4 robots), drawn by :func:`mm_envs.core.domain.sample_starts` from
``numpy.random.default_rng([seed, n_robots])``, a stream no training run uses (training
resets are seeded with plain integers). Every policy sees the same starts.
"""

from __future__ import annotations

import numpy as np

from mm_envs.core.domain import load_scenario, sample_starts

__all__ = ["FIXED_SUITES", "RANDOM_SUITES", "chunk_starts", "suite_starts"]

FIXED_SUITES = ("scenario1", "scenario2")
RANDOM_SUITES = ("random1", "random2", "random4")


def suite_starts(scenario: str, episodes: int, seed: int) -> np.ndarray:
    """The start states (E, n, 9) of a suite: a paper scenario's fixed start (E = 1) or
    ``episodes`` draws of a random scenario from ``default_rng([seed, n_robots])``.

    :param scenario: bundled scenario name.
    :param episodes: number of random starts.
    :param seed: suite seed.
    """
    sc = load_scenario(scenario)
    if sc.random_start is None:
        return sc.initial_state()[None]
    return sample_starts(sc, episodes, seed)


def chunk_starts(starts: np.ndarray, chunk: int | None) -> list[np.ndarray]:
    """A suite's starts cut, in order, into chunks of ``chunk`` episodes (the last one
    shorter), or left whole (``None``).

    :param starts: start states (E, n, 9).
    :param chunk: episodes per chunk, or ``None`` for one chunk of every start.
    """
    if chunk is None:
        return [starts]
    return [starts[k : k + chunk] for k in range(0, starts.shape[0], chunk)]
