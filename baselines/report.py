"""The Markdown tables of a benchmark: one row per suite and policy (:func:`markdown_table`,
``OUT/benchmark.md``, printed by ``mm-envs benchmark``), the end modes (``--failure-modes``)
and the configurations of several seeds (:func:`aggregate_table`, :mod:`baselines.aggregate`).
"""

from __future__ import annotations

from typing import Any

from mm_envs.core.parking import END_MODES

__all__ = ["aggregate_table", "markdown_table", "table_cell"]


def _fmt(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def table_cell(text: object) -> str:
    """``text`` as one Markdown table cell: on one line, without the column separator.

    :param text: a message (a skip reason may span lines and hold a ``|``).
    """
    return " ".join(str(text).split()).replace("|", "/")


def markdown_table(results: dict[str, Any]) -> str:
    """The Markdown table of a benchmark result (one row per suite and policy).

    :param results: the results of :func:`baselines.benchmark.run_benchmark` (``benchmark.json``).
    """
    lines = [
        f"Benchmark: seed {results['seed']}, {results['episodes']} random starts per random suite"
        + (f", in chunks of {results['chunk']}." if results.get("chunk") else "."),
        "",
        "| suite | policy | success [95% CI] | robots parked | violations (by family) | time to park [s] "
        "| pos. error [m] | angle error [rad] | min clearance | effort |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for suite, sres in results["suites"].items():
        for name, m in sres["policies"].items():
            if "skipped" in m:
                lines.append(f"| {suite} | {name} | skipped: {table_cell(m['skipped'])} |" + " |" * 7)
                continue
            fam = ", ".join(f"{f} {v:.0%}" for f, v in m["violations"].items() if v > 0)
            viol = f"{m['violation_rate']:.0%}" + (f" ({fam})" if fam else "")
            lo, hi = m["success_ci"]
            lines.append(
                f"| {suite} (n={m['n_robots']}, {m['episodes']} ep.) | {name} | {m['success_rate']:.0%} "
                f"[{lo:.0%}, {hi:.0%}] | {m['robots_parked']:.0%} | {viol} | {_fmt(m['time_to_park'], 1)} "
                f"| {_fmt(m['position_error'])} | {_fmt(m['angle_error'])} | {_fmt(m['min_clearance'])} "
                f"| {_fmt(m['control_effort'])} |"
            )
    modes = [
        (suite, name, m["end_modes"])
        for suite, sres in results["suites"].items()
        for name, m in sres["policies"].items()
        if "end_modes" in m
    ]
    if modes:
        keys = list(END_MODES) + sorted({k for _, _, em in modes for k in em if k not in END_MODES})
        lines += ["", "How each robot's episode ended (robot-episodes):", ""]
        lines.append("| suite | policy | " + " | ".join(keys) + " |")
        lines.append("| --- | --- | " + " | ".join("---" for _ in keys) + " |")
        for suite, name, em in modes:
            lines.append(f"| {suite} | {name} | " + " | ".join(str(em.get(k, 0)) for k in keys) + " |")
    text = "\n".join(lines) + "\n"
    if results.get("aggregates"):
        text += "\n" + aggregate_table(results["aggregates"])
    return text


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
