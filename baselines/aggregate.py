"""Seed aggregation of benchmark results: the estimators of Agarwal et al. (2021),
"Deep Reinforcement Learning at the Edge of the Statistical Precipice" (the ``rliable``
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

A *configuration* is several checkpoints of one training setup (one per training seed):
``mm-envs benchmark NAME=PATH1,PATH2,...`` or ``NAME=GLOB``; each checkpoint is benchmarked
as ``NAME[k]`` and the configuration's scores (success rate per suite and run) are
aggregated by :func:`aggregate_configurations`.
"""

from __future__ import annotations

import glob
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "aggregate_configurations",
    "aggregate_table",
    "expand_configurations",
    "iqm",
    "performance_profile",
    "probability_of_improvement",
    "stratified_bootstrap_ci",
]

_GLOB = set("*?[")
TAUS = np.linspace(0.0, 1.0, 21)  # thresholds of the performance profiles (success rates)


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


def expand_configurations(specs: Sequence[str]) -> tuple[list[str], dict[str, list[str]]]:
    """Split policy specs into single policies and configurations of several checkpoints.

    ``NAME=P1,P2,...`` and ``NAME=GLOB`` (or a bare glob, named after its pattern) become
    the members ``NAME[0]=P1``, ``NAME[1]=P2``, ... (glob matches sorted); every other spec
    is returned as it is.

    :param specs: the benchmark's policy arguments.
    :return: (the expanded specs, configuration name -> its member labels).
    """
    out: list[str] = []
    configs: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, rest = spec.partition("=")
        if not sep:
            name, rest = "", spec
        is_glob = bool(_GLOB & set(rest))
        if not is_glob and "," not in rest:
            out.append(spec)
            continue
        paths: list[str] = []
        for part in rest.split(","):
            if _GLOB & set(part):
                matches = sorted(glob.glob(part))
                if not matches:
                    raise ValueError(f"policy {spec!r}: the pattern {part!r} matches no file")
                paths += matches
            elif part:
                paths.append(part)
        if not paths:
            raise ValueError(f"policy {spec!r}: no checkpoint in the list")
        cname = name or Path(rest).stem.replace("*", "")
        if cname in configs:
            raise ValueError(f"configuration name {cname!r} given twice")
        labels = [f"{cname}[{k}]" for k in range(len(paths))]
        configs[cname] = labels
        out += [f"{lab}={p}" for lab, p in zip(labels, paths, strict=True)]
    return out, configs


def aggregate_configurations(
    results: dict[str, Any], configs: dict[str, list[str]], reps: int = 2000
) -> dict[str, Any]:
    """Per configuration: its runs' success rates per suite (held-out success per seed),
    mean, range, IQM over runs with a stratified-bootstrap 95% interval, per suite and over
    all suites; the performance profile over all suites (the fraction of (run, suite)
    success rates above each tau of :data:`TAUS`); and the probability of improvement of
    each configuration over each other.

    Suites on which some member was skipped are left out of that configuration's figures.

    :param results: the output of :func:`baselines.benchmark.run_benchmark`.
    :param configs: configuration name -> member policy labels.
    :param reps: bootstrap replications.
    """
    suites = list(results["suites"])
    agg: dict[str, Any] = {}
    matrices: dict[str, tuple[list[str], np.ndarray]] = {}
    for cname, members in configs.items():
        ok = [s for s in suites if all("skipped" not in results["suites"][s]["policies"][m] for m in members)]
        per_suite = {}
        for s in ok:
            ms = [results["suites"][s]["policies"][m] for m in members]
            rates = np.array([m["success_rate"] for m in ms])
            robots = np.array([m["robots_parked"] for m in ms])
            lo, hi = stratified_bootstrap_ci(rates[:, None], reps=reps)
            per_suite[s] = {
                "success_per_run": rates.tolist(),
                "robots_parked_per_run": robots.tolist(),
                "violation_rate_per_run": [m["violation_rate"] for m in ms],
                "mean": float(rates.mean()),
                "min": float(rates.min()),
                "max": float(rates.max()),
                "iqm": iqm(rates),
                "iqm_ci": [lo, hi],
            }
        entry: dict[str, Any] = {"members": list(members), "runs": len(members), "suites": per_suite}
        if ok:
            mat = np.array([[results["suites"][s]["policies"][m]["success_rate"] for s in ok] for m in members])
            entry["all_suites"] = {"iqm": iqm(mat), "iqm_ci": list(stratified_bootstrap_ci(mat, reps=reps))}
            entry["performance_profile"] = {"tau": TAUS.tolist(), "fraction": performance_profile(mat, TAUS).tolist()}
            matrices[cname] = (ok, mat)
        agg[cname] = entry
    for a, (sa, ma) in matrices.items():
        agg[a]["probability_of_improvement"] = {}
        for b, (sb, mb) in matrices.items():
            common = [s for s in sa if s in sb]
            if a == b or not common:
                continue
            xa = ma[:, [sa.index(s) for s in common]]
            xb = mb[:, [sb.index(s) for s in common]]
            agg[a]["probability_of_improvement"][b] = probability_of_improvement(xa, xb)
    return agg


def aggregate_table(agg: dict[str, Any]) -> str:
    """The Markdown table of :func:`aggregate_configurations`: one row per configuration
    and suite (held-out success per run, mean, range, IQM [95% CI])."""
    lines = [
        "Configurations (several training seeds each): success per run, mean, range and IQM "
        "[95% stratified-bootstrap CI]",
        "",
        "| configuration | suite | runs | success per run | mean | range | IQM [95% CI] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for cname, e in agg.items():
        for s, f in e["suites"].items():
            runs = ", ".join(f"{r:.0%}" for r in f["success_per_run"])
            lo, hi = f["iqm_ci"]
            lines.append(
                f"| {cname} | {s} | {e['runs']} | {runs} | {f['mean']:.0%} | {f['min']:.0%}-{f['max']:.0%} "
                f"| {f['iqm']:.0%} [{lo:.0%}, {hi:.0%}] |"
            )
        if "all_suites" in e:
            lo, hi = e["all_suites"]["iqm_ci"]
            lines.append(
                f"| {cname} | all suites | {e['runs']} | | | | {e['all_suites']['iqm']:.0%} [{lo:.0%}, {hi:.0%}] |"
            )
    poi = [(a, b, p) for a, e in agg.items() for b, p in e.get("probability_of_improvement", {}).items()]
    if poi:
        lines += ["", "| P(X > Y) | X | Y |", "| --- | --- | --- |"]
        lines += [f"| {p:.2f} | {a} | {b} |" for a, b, p in poi]
    return "\n".join(lines) + "\n"
