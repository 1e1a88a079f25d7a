"""Seed aggregation of benchmark results: configurations of several checkpoints and their
aggregates, with the estimators of :mod:`mm_envs.eval.stats` (Agarwal et al. 2021: IQM,
stratified-bootstrap intervals, performance profiles, probability of improvement).

A *configuration* is several checkpoints of one training setup (one per training seed):
``mm-envs benchmark NAME=PATH1,PATH2,...`` or ``NAME=GLOB``; each checkpoint is benchmarked
as ``NAME[k]`` and the configuration's scores (success rate per suite and run) are
aggregated by :func:`aggregate_configurations`.
"""

from __future__ import annotations

import glob
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.eval.stats import iqm, performance_profile, probability_of_improvement, stratified_bootstrap_ci

__all__ = ["TAUS", "aggregate_configurations", "expand_configurations"]

_GLOB = set("*?[")
TAUS = np.linspace(0.0, 1.0, 21)  # thresholds of the performance profiles (success rates)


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
