"""Merge benchmark runs into one leaderboard (``mm-envs results``) and draw learning curves
(``mm-envs plot-training``).

    mm-envs results runs/benchmark runs/benchmark_multi --out runs/leaderboard
    mm-envs results runs/benchmark --into docs/results.md   # rewrite its generated section
    mm-envs plot-training runs/sac_shared_s0 runs/sac_shared_s1 --out curves.png

``results`` reads ``benchmark.json`` from each directory (or file) given, and writes
``OUT/leaderboard.md`` (per suite, every policy of every run sorted by success, with the
run it came from, its seed and episodes (and its ``--chunk``, if not the default), and the
seed aggregates of the runs that have them) and ``OUT/leaderboard.png`` (:func:`baselines.plots.success_figure`). A policy name
that several runs use is labelled with its run's directory name wherever it appears. With
``--into FILE`` the Markdown replaces the text between the lines
``<!-- results:begin -->`` and ``<!-- results:end -->`` of FILE.

``plot-training`` reads each run's ``evaluations.json`` (written by ``mm-envs train``
with validation, either backend) and draws validation success against agent steps, one
line per run, per scenario for a mix (:func:`baselines.plots.learning_curves`), and, from
the run's own training logs (SB3's TensorBoard events, BenchMARL's CSV), the share of
robots parked in the training episodes (:func:`training_curve`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from baselines.plots import learning_curves, success_figure
from baselines.report import aggregate_table
from mm_envs.core._extras import require

__all__ = ["BEGIN", "END", "leaderboard", "load_runs", "main", "plot_training", "training_curve"]

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"


def load_runs(paths: list[str | Path]) -> list[tuple[str, dict[str, Any]]]:
    """``(label, results)`` of each ``benchmark.json`` (a directory holding one, or the file).

    :param paths: directories or files.
    """
    runs = []
    for p in paths:
        f = Path(p)
        if f.is_dir():
            f = f / "benchmark.json"
        if not f.is_file():
            raise ValueError(f"no benchmark.json at {str(p)!r}")
        try:
            data = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{f}: not a benchmark result ({exc})") from None
        if not isinstance(data, dict) or "suites" not in data:
            raise ValueError(f"{f}: not a benchmark result (no 'suites')")
        runs.append((f.parent.name, data))
    return runs


def leaderboard(runs: list[tuple[str, dict[str, Any]]]) -> tuple[str, dict[str, dict[str, dict[str, Any]]]]:
    """The merged Markdown and the table (suite -> policy -> metrics) of the figure.

    :param runs: the output of :func:`load_runs`.
    """
    table: dict[str, dict[str, dict[str, Any]]] = {}
    owners: dict[str, set[str]] = {}
    for label, data in runs:
        for sres in data["suites"].values():
            for name in sres["policies"]:
                owners.setdefault(name, set()).add(label)
    for label, data in runs:
        for suite, sres in data["suites"].items():
            rows = table.setdefault(suite, {})
            for name, m in sres["policies"].items():
                # a name that several runs use is labelled with its run everywhere
                key = name if len(owners[name]) == 1 else f"{name} ({label})"
                rows[key] = {
                    **m,
                    "_run": label,
                    "_seed": data.get("seed"),
                    "_episodes": sres.get("episodes"),
                    "_chunk": data.get("chunk"),
                }
    lines = ["| suite | policy | success [95% CI] | robots parked | violations | effort | run (suite seed, episodes) |"]
    lines.append("| --- | --- | --- | --- | --- | --- | --- |")
    for suite, rows in table.items():
        ranked = sorted(rows.items(), key=lambda kv: -kv[1].get("success_rate", -1.0))
        for name, m in ranked:
            # a chunk size is part of a run's definition (baselines.benchmark): shown unless the default
            chunk = "" if m["_chunk"] is None else f", chunk {m['_chunk']}"
            where = f"{m['_run']} ({m['_seed']}, {m['_episodes']}{chunk})"
            if "skipped" in m:
                lines.append(f"| {suite} | {name} | skipped: {m['skipped']} | | | | {where} |")
                continue
            lo, hi = m["success_ci"]
            lines.append(
                f"| {suite} | {name} | {m['success_rate']:.0%} [{lo:.0%}, {hi:.0%}] | {m['robots_parked']:.0%} "
                f"| {m['violation_rate']:.0%} | {m['control_effort']:.3f} | {where} |"
            )
    text = "\n".join(lines) + "\n"
    for label, data in runs:
        if data.get("aggregates"):
            text += f"\nSeed aggregates of {label}:\n\n" + aggregate_table(data["aggregates"])
    return text, table


def write_into(path: Path, text: str) -> None:
    """Replace the generated section of ``path`` (between :data:`BEGIN` and :data:`END`)."""
    doc = path.read_text()
    if BEGIN not in doc or END not in doc or doc.index(BEGIN) > doc.index(END):
        raise ValueError(f"--into {path}: the file needs the lines {BEGIN} and {END} around the generated section")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    note = "<!-- generated by `mm-envs results`; edit the runs, not this table -->\n"
    path.write_text(f"{head}{BEGIN}\n{note}{text}{END}{tail}")


def training_curve(run: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The share of robots parked in the training episodes (sampled actions) against agent
    steps, from a run's own logs: SB3's ``rollout/success_rate`` in ``OUT/tb`` (one slot is
    one robot), or BenchMARL's ``mm_parking/robots_parked`` CSV; ``None`` if neither is there.

    :param run: the run directory.
    """
    events = sorted(run.glob("tb/*/events.out.tfevents.*"))
    if events:
        accumulator = require(
            "tensorboard.backend.event_processing.event_accumulator", "rl", "reading training logs"
        ).EventAccumulator
        ea = accumulator(str(events[-1]), size_guidance={"scalars": 0})
        ea.Reload()
        if "rollout/success_rate" in ea.Tags()["scalars"]:
            ev = ea.Scalars("rollout/success_rate")
            return np.array([e.step for e in ev], dtype=float), np.array([e.value for e in ev])
    csvs = sorted(run.glob("benchmarl/**/scalars/mm_parking_robots_parked.csv"))
    frames = sorted(run.glob("benchmarl/**/scalars/counters_total_frames.csv"))
    if csvs and frames:
        info = json.loads((run / "train_info.json").read_text()) if (run / "train_info.json").is_file() else {}
        per_frame = info.get("total_timesteps", 1) / max(info.get("total_frames", 1), 1)  # agents per env
        vals = {int(float(a)): float(b) for a, b in (line.split(",")[:2] for line in csvs[-1].read_text().split())}
        total = {int(float(a)): float(b) for a, b in (line.split(",")[:2] for line in frames[-1].read_text().split())}
        its = sorted(k for k in vals if k in total)
        return np.array([total[k] * per_frame for k in its]), np.array([vals[k] for k in its])
    return None


def plot_training(runs: list[str | Path], out: str | Path, key: str = "success_rate") -> Path:
    """Learning curves of runs (directories with ``evaluations.json``), see :func:`baselines.plots.learning_curves`.

    :param runs: run directories; a run named ``NAME_s<k>`` is labelled ``NAME[k]``, so seeds share a colour.
    :param out: the PNG to write.
    :param key: ``success_rate`` or ``robots_parked``.
    """
    curves = {}
    training = {}
    for r in runs:
        f = Path(r) / "evaluations.json" if Path(r).is_dir() else Path(r)
        if not f.is_file():
            raise ValueError(f"no evaluations.json at {str(r)!r} (train with --eval-every N)")
        evs = json.loads(f.read_text()).get("evaluations") or []
        if not evs:
            raise ValueError(f"{f}: no evaluations yet")
        name = f.parent.name
        stem, _, seed = name.rpartition("_s")
        label = f"{stem}[{seed}]" if stem and seed.isdigit() else name
        curves[label] = evs
        logged = training_curve(f.parent)
        if logged is not None:
            training[label] = logged
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return learning_curves(curves, out, key, training)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs results``.

    :param p: the parser to add them to.
    """
    p.add_argument("runs", nargs="+", help="benchmark output directories (or benchmark.json files)")
    p.add_argument("--out", default="runs/leaderboard", help="output directory (default runs/leaderboard)")
    p.add_argument("--into", default=None, metavar="FILE", help="also rewrite the generated section of FILE")
    p.add_argument("--no-plots", action="store_true", help="skip leaderboard.png")


def run(args: argparse.Namespace) -> int:
    """``mm-envs results`` from parsed flags.

    :param args: the parsed flags.
    """
    text, table = leaderboard(load_runs(args.runs))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "leaderboard.md").write_text(text)
    written = [out / "leaderboard.md"]
    if not args.no_plots:
        written.append(success_figure(table, out / "leaderboard.png", "merged benchmark runs"))
    if args.into:
        write_into(Path(args.into), text)
        written.append(Path(args.into))
    print(text, end="")
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs plot-training``.

    :param p: the parser to add them to.
    """
    p.add_argument("runs", nargs="+", help="training run directories (with evaluations.json)")
    p.add_argument("--out", default="runs/learning_curves.png", help="output PNG (default runs/learning_curves.png)")
    p.add_argument("--key", choices=("success_rate", "robots_parked"), default="success_rate", help="figure plotted")


def run_plot(args: argparse.Namespace) -> int:
    """``mm-envs plot-training`` from parsed flags.

    :param args: the parsed flags.
    """
    print(f"wrote {plot_training(args.runs, args.out, args.key)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m baselines.results``.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(prog="python -m baselines.results", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
