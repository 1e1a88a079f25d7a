"""Seed statistics of benchmark scores: the estimators of Agarwal et al. (2021), "Deep
Reinforcement Learning at the Edge of the Statistical Precipice" (the ``rliable``
library), implemented here on numpy.

``rliable`` 1.2.0 itself does not run on the current scientific stack (its ``arch``
dependency fails to import with pandas 3), so the package carries the few estimators it
uses, with the definitions of that paper:

* :func:`iqm`: the interquartile mean, the mean of the middle 50% of the scores (25%
  trimmed from each end, as ``scipy.stats.trim_mean(x, 0.25)``);
* :func:`stratified_bootstrap_ci`: a percentile confidence interval of an aggregate over
  runs x tasks, resampling the runs with replacement independently within each task;
* :func:`performance_profile`: the fraction of runs (over all tasks) whose score exceeds
  each threshold tau;
* :func:`probability_of_improvement`: P(X > Y) + P(X = Y) / 2 for a run X of one
  configuration and a run Y of another on the same task, averaged over tasks.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["iqm", "performance_profile", "probability_of_improvement", "stratified_bootstrap_ci"]


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all entries: the mean after trimming 25% from each end.

    :param scores: any array of scores.
    """
    x = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    if x.size == 0:
        raise ValueError("iqm of no scores")
    cut = int(0.25 * x.size)  # scipy.stats.trim_mean's count
    return float(x[cut : x.size - cut].mean())


def stratified_bootstrap_ci(
    scores: np.ndarray,
    statistic: Callable[[np.ndarray], float] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over a (runs, tasks) score matrix,
    the runs resampled with replacement within each task (stratified by task).

    :param scores: (R, T) scores, R runs (seeds) of T tasks (suites).
    :param statistic: aggregate of a (R, T) matrix (default :func:`iqm`).
    :param reps: bootstrap replications.
    :param confidence: the interval's coverage.
    :param seed: seed of the resampling (the interval is reproducible).
    """
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, tasks) matrix, got shape {s.shape}")
    R, T = s.shape
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, R, size=(reps, R, T))
    stats = np.array([statistic(np.take_along_axis(s, idx[b], axis=0)) for b in range(reps)])
    a = (1.0 - confidence) / 2.0
    return float(np.quantile(stats, a)), float(np.quantile(stats, 1.0 - a))


def performance_profile(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """The fraction of (run, task) scores above each threshold.

    :param scores: (R, T) scores.
    :param taus: thresholds.
    """
    s = np.asarray(scores, dtype=np.float64).ravel()
    return np.array([(s > t).mean() for t in np.asarray(taus, dtype=np.float64)])


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) + P(X = Y) / 2 of a run X of configuration x and a run Y of y on the same
    task, averaged over tasks (the Mann-Whitney U statistic per task, normalised).

    :param x: (R_x, T) scores of one configuration.
    :param y: (R_y, T) scores of the other, on the same T tasks.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1]:
        raise ValueError(f"need (runs, tasks) matrices over the same tasks, got {x.shape} and {y.shape}")
    gt = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float((gt + 0.5 * eq).mean())
