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
``<!-- results:begin -->`` and ``<!-- results:end -->`` of FILE; with ``--section NAME``, between
``<!-- results:NAME:begin -->`` and ``<!-- results:NAME:end -->`` (a page of several tables).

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
from baselines.report import aggregate_table, table_cell
from mm_envs._io import write_text
from mm_envs.core._extras import require

__all__ = ["BEGIN", "END", "leaderboard", "markers", "load_runs", "plot_training", "run", "run_plot", "training_curve"]

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"


# the metrics of a policy's row that the leaderboard reads (or "skipped")
_ROW_KEYS = ("success_rate", "success_ci", "robots_parked", "violation_rate", "control_effort")


def _labels(files: list[Path]) -> list[str]:
    """A label per run: the shortest trailing part of its directory's path that no other run
    shares (``exp1/bench`` and ``exp2/bench``, not ``bench`` twice)."""
    parts = [f.parent.resolve().parts for f in files]
    for depth in range(1, max(len(p) for p in parts) + 1):
        labels = ["/".join(p[-depth:]) for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    raise AssertionError("distinct resolved paths have distinct suffixes")


def _check_run(f: Path, data: Any) -> None:
    """Refuse a ``benchmark.json`` without the fields the leaderboard reads, naming the key."""
    if not isinstance(data, dict) or not isinstance(data.get("suites"), dict):
        raise ValueError(f"{f}: not a benchmark result (no mapping 'suites')")
    for suite, sres in data["suites"].items():
        if not isinstance(sres, dict) or not isinstance(sres.get("policies"), dict):
            raise ValueError(f"{f}: suites.{suite}: no mapping 'policies'")
        for name, m in sres["policies"].items():
            missing = [] if isinstance(m, dict) and "skipped" in m else [k for k in _ROW_KEYS if k not in (m or {})]
            if not isinstance(m, dict) or missing:
                raise ValueError(f"{f}: suites.{suite}.policies.{name}: missing {missing or 'a mapping'}")


def load_runs(paths: list[str | Path]) -> list[tuple[str, dict[str, Any]]]:
    """``(label, results)`` of each ``benchmark.json`` (a directory holding one, or the file),
    labelled by :func:`_labels`; a run given twice is refused.

    :param paths: directories or files.
    """
    files = []
    for p in paths:
        f = Path(p)
        if f.is_dir():
            f = f / "benchmark.json"
        if not f.is_file():
            raise ValueError(f"no benchmark.json at {str(p)!r}")
        if any(f.resolve() == g.resolve() for g in files):
            raise ValueError(f"{str(p)!r}: the run {f} is given twice")
        files.append(f)
    runs = []
    for f, label in zip(files, _labels(files), strict=True):
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{f}: not a benchmark result ({exc})") from None
        _check_run(f, data)
        runs.append((label, data))
    return runs


def leaderboard(runs: list[tuple[str, dict[str, Any]]]) -> tuple[str, dict[str, dict[str, dict[str, Any]]]]:
    """The merged Markdown and the table (suite -> policy -> metrics) of the figure. A suite
    whose rows come from runs of other suite seeds, episode counts or chunks is flagged:
    their rates are not measured on the same starts.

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
    mixed = []
    for suite, rows in table.items():
        if len({(m["_seed"], m["_episodes"], m["_chunk"]) for m in rows.values()}) > 1:
            mixed.append(suite)
        ranked = sorted(rows.items(), key=lambda kv: -kv[1].get("success_rate", -1.0))
        for name, m in ranked:
            # a chunk size is part of a run's definition (baselines.benchmark): shown unless the default
            chunk = "" if m["_chunk"] is None else f", chunk {m['_chunk']}"
            where = f"{m['_run']} ({m['_seed']}, {m['_episodes']}{chunk})"
            if "skipped" in m:
                lines.append(f"| {suite} | {name} | skipped: {table_cell(m['skipped'])} | | | | {where} |")
                continue
            lo, hi = m["success_ci"]
            lines.append(
                f"| {suite} | {name} | {m['success_rate']:.0%} [{lo:.0%}, {hi:.0%}] | {m['robots_parked']:.0%} "
                f"| {m['violation_rate']:.0%} | {m['control_effort']:.3f} | {where} |"
            )
    text = "\n".join(lines) + "\n"
    if mixed:
        text += (
            f"\n**Not comparable:** the rows of {', '.join(mixed)} come from runs of different suite seeds, episode "
            "counts or chunks, so they were not measured on the same starts.\n"
        )
    for label, data in runs:
        if data.get("aggregates"):
            text += f"\nSeed aggregates of {label}:\n\n" + aggregate_table(data["aggregates"])
    return text, table


def markers(section: str | None = None) -> tuple[str, str]:
    """The lines around a generated section: :data:`BEGIN` and :data:`END`, or those of the
    section ``NAME`` (``<!-- results:NAME:begin -->``, ``<!-- results:NAME:end -->``).

    :param section: the section's name (letters, digits, ``-``, ``_`` and ``.``), or None.
    """
    if section is None:
        return BEGIN, END
    if not section or not all(c.isalnum() or c in "-_." for c in section):
        raise ValueError(f"--section: a name of letters, digits, '-', '_' and '.', got {section!r}")
    return f"<!-- results:{section}:begin -->", f"<!-- results:{section}:end -->"


def write_into(path: Path, text: str, section: str | None = None) -> None:
    """Replace the generated section of ``path`` (between :func:`markers`).

    :param path: the Markdown file.
    :param text: the new section.
    :param section: the section's name (None: the file's unnamed one).
    """
    begin, end = markers(section)
    doc = path.read_text(encoding="utf-8")
    if doc.count(begin) != 1 or doc.count(end) != 1 or doc.index(begin) > doc.index(end):
        raise ValueError(f"--into {path}: the file needs the lines {begin} and {end}, once each, around the section")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    note = "<!-- generated by `mm-envs results`; edit the runs, not this table -->\n"
    write_text(path, f"{head}{begin}\n{note}{text}{end}{tail}")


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
        info = (
            json.loads((run / "train_info.json").read_text(encoding="utf-8"))
            if (run / "train_info.json").is_file()
            else {}
        )
        per_frame = info.get("total_timesteps", 1) / max(info.get("total_frames", 1), 1)  # agents per env
        vals = {
            int(float(a)): float(b)
            for a, b in (line.split(",")[:2] for line in csvs[-1].read_text(encoding="utf-8").split())
        }
        total = {
            int(float(a)): float(b)
            for a, b in (line.split(",")[:2] for line in frames[-1].read_text(encoding="utf-8").split())
        }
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
        try:
            record = json.loads(f.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{f}: not an evaluations record ({exc})") from None
        evs = record.get("evaluations") if isinstance(record, dict) else None
        if not isinstance(evs, list) or not all(isinstance(e, dict) and key in e and "timesteps" in e for e in evs):
            raise ValueError(f"{f}: 'evaluations' must be a list of records with 'timesteps' and {key!r}")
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


def run(args: argparse.Namespace) -> int:
    """``mm-envs results`` from parsed flags.

    :param args: the parsed flags.
    """
    section = getattr(args, "section", None)
    markers(section)  # a bad name fails before any work
    text, table = leaderboard(load_runs(args.runs))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "leaderboard.md", text)
    written = [out / "leaderboard.md"]
    if not args.no_plots:
        written.append(success_figure(table, out / "leaderboard.png", "merged benchmark runs"))
    if args.into:
        write_into(Path(args.into), text, section)
        written.append(Path(args.into))
    print(text, end="")
    print("wrote " + ", ".join(str(w) for w in written))
    for line in text.splitlines():
        if line.startswith("**Not comparable:**"):
            print("mm-envs results: warning: " + line.removeprefix("**Not comparable:**").strip(), file=sys.stderr)
    return 0


def run_plot(args: argparse.Namespace) -> int:
    """``mm-envs plot-training`` from parsed flags.

    :param args: the parsed flags.
    """
    print(f"wrote {plot_training(args.runs, args.out, args.key)}")
    return 0
