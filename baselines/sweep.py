"""Seed and hyperparameter sweeps on Ray Tune (``mm-envs sweep SWEEP.yml``).

    mm-envs sweep baselines/sweeps/sac_residual_wrapped_random1.yml
    mm-envs sweep SWEEP.yml --address auto

A sweep file names one training configuration of :mod:`baselines.train` (a backend of its
registry: ``sb3``, ``benchmarl`` or ``rllib``, an algorithm, an env, residual or not), a list
of ``seeds`` and a ``grid`` of hyperparameter values (dotted keys of the backend's YAML entry,
each with a list of values: ``learning_rate: [1e-4, 3e-4]``, ``training.lr: [...]``). Every
point of the grid times every seed is one Ray Tune trial, and each trial is a
:class:`~baselines.train.spec.RunSpec` (:func:`trial_spec`) run by the package's own
:func:`baselines.train.train`, with its time limit, validation and best-model keeping,
writing its run to ``OUT/trials/<trial>/`` as ``mm-envs train`` would. Tune
schedules the trials over the CPUs of the cluster (``trial_cpus`` each; an RLlib trial
also reserves one CPU per env runner) and reports each one's validation.

At the end the best model of every trial is benchmarked (:func:`baselines.benchmark.run_benchmark`,
on Ray: ``--ray``'s chunks, the same results as a serial run): the seeds of each grid
point form one configuration (``NAME=PATH1,PATH2,...``), aggregated over seeds (IQM,
bootstrap intervals, probability of improvement, :mod:`baselines.aggregate`), beside the
sweep's ``baselines`` (e.g. ``lyapunov``). Writes ``OUT/sweep.json`` (every trial: its
seed, grid point, command, validation, best model, status) and ``OUT/benchmark/``
(``benchmark.json`` / ``.md``, with the seed-aggregated table). Tune's own records go to
``OUT/tune/``.

Keys of a sweep file (unknown keys and wrong types are refused, every problem with its
key path, in one message):

* ``name`` (str), ``backend`` (``sb3`` | ``benchmarl`` | ``rllib``), ``algo``, ``env``
  (default: the backend's), ``residual`` (bool, sb3; default true), ``scenario`` (optional);
* ``seeds``: non-empty list of distinct integers; ``grid``: mapping of dotted keys to
  non-empty lists (default: none, a seed sweep);
* ``time_limit_s``, ``total_timesteps``, ``eval_every``, ``eval_episodes`` (optional:
  the YAML's); ``num_env_runners`` (rllib, default 0: sampling inside the trial);
* ``trial_cpus`` (default 1), ``max_concurrent_trials`` (default: as many as fit);
* ``out`` (default ``runs/sweeps/<name>``; relative to the working directory, which on a
  cluster must be storage every node reaches, docs/cluster.md);
* ``benchmark``: ``episodes`` (100), ``seed`` (0), ``suites`` (the standard suite),
  ``baselines`` (``[lyapunov]``), ``chunk`` (episodes per Ray task, default 25).
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from baselines.benchmark import run_benchmark
from baselines.distributed import ray_session
from baselines.report import markdown_table
from baselines.rundir import prepare_out
from baselines.train import BACKENDS, get_backend, train
from baselines.train.spec import ALGOS, DEFAULT_ENV, EvalSpec, RunSpec, flag_of
from mm_envs._io import write_text
from mm_envs.core._extras import require
from mm_envs.eval import FIXED_SUITES, RANDOM_SUITES

__all__ = ["SweepError", "grid_points", "load_sweep", "run", "run_sweep", "run_trial", "trial_name", "trial_spec"]


class SweepError(RuntimeError):
    """Some trials of a sweep failed (their errors are in ``sweep.json``)."""


_BACKENDS = {name: ALGOS[name] for name in BACKENDS}
#: the keys of a sweep file that are RunSpec fields of its trials (``eval.*``: the EvalSpec's)
_SPEC_FIELDS = {
    "backend": "backend",
    "algo": "algo",
    "env": "env",
    "residual": "residual",
    "scenario": "scenario",
    "total_timesteps": "total_steps",
    "time_limit_s": "time_limit_s",
    "eval_every": "eval.every",
    "eval_episodes": "eval.episodes",
    "num_env_runners": "num_env_runners",
    "quick": "quick",
}
_KEYS = {
    "name": str,
    "backend": str,
    "algo": str,
    "env": str,
    "residual": bool,
    "scenario": str,
    "seeds": list,
    "grid": dict,
    "time_limit_s": (int, float),
    "total_timesteps": int,
    "eval_every": int,
    "eval_episodes": int,
    "num_env_runners": int,
    "trial_cpus": int,
    "max_concurrent_trials": int,
    "out": str,
    "benchmark": dict,
    "quick": bool,
}
#: the bundled sweep files (``mm-envs sweep NAME`` finds ``NAME.yml`` here from any directory)
SWEEPS_DIR = Path(__file__).resolve().parent / "sweeps"
#: random starts per random suite of a ``--quick`` sweep's benchmark (the benchmark's --quick)
QUICK_EPISODES = 10
_BENCHMARK_KEYS = {"episodes": int, "seed": int, "suites": list, "baselines": list, "chunk": int}


def _type_ok(value: Any, kind: Any) -> bool:
    if isinstance(value, bool) and kind is not bool:
        return False  # YAML's true is not a number
    return isinstance(value, kind)


def load_sweep(path: str | Path, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Read and validate a sweep file; defaults filled in (see the module docstring).

    :param path: the YAML file, or the name of a bundled one (:data:`SWEEPS_DIR`).
    :param overrides: top-level keys that replace the file's (``--seeds``, ``--out``,
        ``--quick``), validated with it.
    :raises ValueError: every problem, each with its key path, in one message.
    """
    yaml = require("yaml", "rl", "reading a sweep file")
    path = Path(path)
    if not path.is_file() and (SWEEPS_DIR / f"{path.name}.yml").is_file() and path.name == str(path):
        path = SWEEPS_DIR / f"{path.name}.yml"  # a bundled sweep by name
    if not path.is_file():
        bundled = sorted(p.stem for p in SWEEPS_DIR.glob("*.yml"))
        raise ValueError(f"sweep file {str(path)!r}: no such file (bundled sweeps, by name: {bundled})")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not YAML ({exc})") from None
    if not isinstance(spec, dict):
        raise ValueError(f"{path}: a sweep file is a mapping of keys {sorted(_KEYS)}, got {type(spec).__name__}")
    spec.update(overrides or {})
    problems: list[str] = []
    for key in sorted(set(spec) - set(_KEYS)):
        problems.append(f"{key}: unknown key (known: {', '.join(_KEYS)})")
    for key, kind in _KEYS.items():
        if key in spec and not _type_ok(spec[key], kind):
            problems.append(f"{key}: {spec[key]!r} is not a {getattr(kind, '__name__', 'number')}")
    for key in ("name", "backend", "algo", "seeds"):
        if key not in spec:
            problems.append(f"{key}: missing")
    backend, algo = spec.get("backend"), spec.get("algo")
    if isinstance(backend, str) and backend not in _BACKENDS:
        problems.append(f"backend: {backend!r} is not one of {list(_BACKENDS)}")
    elif isinstance(backend, str) and isinstance(algo, str) and algo not in _BACKENDS[backend]:
        problems.append(f"algo: {algo!r} is not one of {list(_BACKENDS[backend])} (backend {backend})")
    name = spec.get("name")
    if isinstance(name, str) and not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        problems.append(f"name: {name!r} must be letters, digits, '_', '.' or '-' (it names directories)")
    seeds = spec.get("seeds")
    if isinstance(seeds, list):
        if not seeds:
            problems.append("seeds: empty")
        for i, s in enumerate(seeds):
            if not _type_ok(s, int) or s < 0:
                problems.append(f"seeds[{i}]: {s!r} is not an integer >= 0")
        if len(set(map(repr, seeds))) != len(seeds):
            problems.append(f"seeds: {seeds} repeats a seed")
    for key, values in (spec.get("grid") or {}).items() if isinstance(spec.get("grid"), dict) else ():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key):
            problems.append(f"grid.{key}: not a dotted key of the YAML entry")
        elif not isinstance(values, list) or not values:
            problems.append(f"grid.{key}: {values!r} is not a non-empty list of values")
    for key, low in (
        ("time_limit_s", 0),
        ("total_timesteps", 1),
        ("eval_every", 0),
        ("eval_episodes", 1),
        ("num_env_runners", 0),
        ("trial_cpus", 1),
        ("max_concurrent_trials", 1),
    ):
        if _type_ok(spec.get(key), _KEYS[key]) and spec[key] < low:
            problems.append(f"{key}: {spec[key]!r} is below {low}")
    if not problems:  # the trials' spec: its own checks, and the keys its backend does not take
        try:
            unused = trial_spec({**spec, "out": "."}, {}, spec["seeds"][0]).unused_flags()
        except ValueError as exc:
            problems.append(str(exc))
        else:
            flags = {k: flag_of(f) for k, f in _SPEC_FIELDS.items()}
            problems += [f"{k}: not taken by the {backend} backend" for k in spec if flags.get(k) in unused]
    bench = spec.get("benchmark") or {}
    if isinstance(bench, dict):
        for key in sorted(set(bench) - set(_BENCHMARK_KEYS)):
            problems.append(f"benchmark.{key}: unknown key (known: {', '.join(_BENCHMARK_KEYS)})")
        for key, kind in _BENCHMARK_KEYS.items():
            if key in bench and not _type_ok(bench[key], kind):
                problems.append(f"benchmark.{key}: {bench[key]!r} is not a {kind.__name__}")
            elif key in ("episodes", "chunk") and key in bench and bench[key] < 1:
                problems.append(f"benchmark.{key}: {bench[key]!r} is below 1")
    if problems:
        raise ValueError(f"{path}: " + "; ".join(problems))
    out = dict(spec)
    out.setdefault("env", DEFAULT_ENV[backend])
    out.setdefault("grid", {})
    out.setdefault("trial_cpus", 1)
    out.setdefault("out", f"runs/sweeps/{name}")
    if backend == "sb3":
        out.setdefault("residual", True)
    elif backend == "rllib":
        out.setdefault("num_env_runners", 0)  # sampling inside the trial
    out["benchmark"] = {
        "episodes": 100,
        "seed": 0,
        "suites": [*FIXED_SUITES, *RANDOM_SUITES],
        "baselines": ["lyapunov"],
        "chunk": 25,
        **bench,
    }
    out["out"] = str(Path(out["out"]).resolve())  # trials run in Tune's own working directories
    return out


def grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, each as nested hyperparameter overrides
    (a dotted key ``a.b`` becomes ``{"a": {"b": value}}``); ``[{}]`` for an empty grid.

    :param grid: dotted keys to lists of values.
    """
    keys = list(grid)
    points = []
    for values in itertools.product(*(grid[k] for k in keys)):
        point: dict[str, Any] = {}
        for key, value in zip(keys, values, strict=True):
            node = point
            *parents, leaf = key.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = value
        points.append(point)
    return points


def _flat(point: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in point.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def configuration_name(name: str, point: dict[str, Any]) -> str:
    """The label of one grid point: the sweep's name, then ``[key:value]`` of each grid key.

    :param name: the sweep's name.
    :param point: the grid point (:func:`grid_points`).
    """
    # no "=" or ",": the label is the NAME of the benchmark's NAME=PATH1,PATH2
    tags = [f"{k.rsplit('.', 1)[-1]}:{json.dumps(v, separators=(';', ':'))}" for k, v in _flat(point).items()]
    return name + "".join(f"[{t}]" for t in tags)


def trial_name(name: str, point: dict[str, Any], seed: int) -> str:
    """The directory name of one trial: the grid point's label made file-safe, then ``_s<seed>``.

    :param name: the sweep's name.
    :param point: the grid point.
    :param seed: the trial's seed.
    """
    label = re.sub(r"[^A-Za-z0-9_.-]+", "_", configuration_name(name, point)).strip("_")
    return f"{label}_s{seed}"


def trial_spec(sweep: dict[str, Any], point: dict[str, Any], seed: int) -> RunSpec:
    """The run of one trial: the sweep's keys of :data:`_SPEC_FIELDS`, the seed, the grid point
    as hyperparameter overrides, the run in ``OUT/trials/<trial>/``, quiet.

    :param sweep: the sweep (:func:`load_sweep`).
    :param point: the grid point (:func:`grid_points`).
    :param seed: the trial's seed.
    """
    fields: dict[str, Any] = {}
    for key, name in _SPEC_FIELDS.items():
        if sweep.get(key) is not None:
            if name.startswith("eval."):
                fields.setdefault("eval", {})[name[5:]] = sweep[key]
            else:
                fields[name] = sweep[key]
    run = Path(sweep["out"]) / "trials" / trial_name(sweep["name"], point, seed)
    fields["eval"] = EvalSpec(**fields.get("eval", {}))
    return RunSpec(**fields, seed=seed, out=str(run), hyperparams=point, progress=False, verbose=0)


def run_trial(config: dict[str, Any]) -> dict[str, Any]:
    """One trial (the Ray Tune function trainable): :func:`baselines.train.train` of
    :func:`trial_spec`; reports the validation.

    :param config: ``spec`` (the sweep, :func:`load_sweep`), ``point`` and ``seed``.
    """
    spec = trial_spec(config["spec"], config["point"], int(config["seed"]))
    train(spec)
    run = Path(spec.out)
    info = json.loads((run / "train_info.json").read_text())
    best = (info.get("validation") or {}).get("best") or {}
    report = {
        "validation_success": best.get("success_rate"),
        "validation_violations": best.get("violation_rate"),
        "timesteps": info.get("total_timesteps"),
        "wall_time_s": info.get("total_wall_time_s"),
        "stopped_by": info.get("stopped_by"),
    }
    require("ray.tune", "ray", "a sweep").report(report)
    return report


def _trial_resources(spec: dict[str, Any]) -> Any:
    tune = require("ray.tune", "ray", "a sweep")
    bundles = [{"CPU": spec["trial_cpus"]}]
    if spec["backend"] == "rllib":  # RLlib's env runners are actors of one CPU, inside the trial's group
        bundles += [{"CPU": 1}] * spec["num_env_runners"]
    return tune.PlacementGroupFactory(bundles)


def run_sweep(
    path: str | Path,
    address: str | None = None,
    num_cpus: int | None = None,
    progress: bool = True,
    overrides: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run a sweep file's trials on Ray Tune, then benchmark every trial's best model;
    returns the contents of ``OUT/sweep.json``.

    :param path: the sweep file.
    :param address: a running Ray cluster (``auto``, ``host:port``, ``ray://host:port``);
        ``None``: a local instance.
    :param num_cpus: CPUs of a local instance (default: all).
    :param progress: Tune's progress table and the benchmark's progress bar.
    :param overrides: top-level keys replacing the file's (:func:`load_sweep`).
    :param overwrite: replace a sweep that ``out`` holds already (else refused, before any trial).
    """
    spec = load_sweep(path, overrides)
    tune = require("ray.tune", "ray", "a sweep")
    points = grid_points(spec["grid"])
    out = prepare_out(spec["out"], ("sweep.json", "trials", "benchmark", "tune"), overwrite, "a sweep")
    t0 = time.time()
    with ray_session(address, num_cpus):
        tuner = tune.Tuner(
            tune.with_resources(run_trial, _trial_resources(spec)),
            param_space={"spec": spec, "point": tune.grid_search(points), "seed": tune.grid_search(spec["seeds"])},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=spec.get("max_concurrent_trials"),
                trial_name_creator=lambda t: trial_name(spec["name"], t.config["point"], t.config["seed"]),
                trial_dirname_creator=lambda t: trial_name(spec["name"], t.config["point"], t.config["seed"]),
            ),
            run_config=tune.RunConfig(name=spec["name"], storage_path=str(out / "tune"), verbose=1 if progress else 0),
        )
        grid = tuner.fit()
        trials = []
        for res in grid:
            cfg = res.config
            run = out / "trials" / trial_name(spec["name"], cfg["point"], cfg["seed"])
            entry: dict[str, Any] = {
                "trial": run.name,
                "seed": cfg["seed"],
                "point": cfg["point"],
                "configuration": configuration_name(spec["name"], cfg["point"]),
                "run": str(run),
                "status": "error" if res.error else "done",
            }
            if res.error:
                entry["error"] = f"{type(res.error).__name__}: {res.error}"
            else:
                info = json.loads((run / "train_info.json").read_text())
                entry.update(
                    command=info.get("command"),
                    policy=str(get_backend(spec["backend"]).kept_policy(run)),
                    **{
                        k: v
                        for k, v in (res.metrics or {}).items()
                        if k
                        in ("validation_success", "validation_violations", "timesteps", "wall_time_s", "stopped_by")
                    },
                )
            trials.append(entry)
        trials.sort(key=lambda e: (e["configuration"], e["seed"]))
        failed = [e for e in trials if e["status"] != "done"]
        record: dict[str, Any] = {
            "sweep": str(Path(path)),
            "spec": spec,
            "trials": trials,
            "train_wall_time_s": round(time.time() - t0, 1),
        }
        write_text(out / "sweep.json", json.dumps(record, indent=2, default=str) + "\n")
        if failed:
            raise SweepError(
                f"{len(failed)} of {len(trials)} trials failed (see {out / 'sweep.json'}): "
                + "; ".join(f"{e['trial']}: {e['error']}" for e in failed)
            )
        configs: dict[str, list[str]] = {}
        for e in trials:
            configs.setdefault(e["configuration"], []).append(e["policy"])
        bench = spec["benchmark"]
        if spec.get("quick"):  # a smoke run: its benchmark a first look too
            bench = {**bench, "episodes": min(bench["episodes"], QUICK_EPISODES)}
        policies = [*bench["baselines"], *(f"{name}={','.join(paths)}" for name, paths in configs.items())]
        results = run_benchmark(
            policies,
            episodes=bench["episodes"],
            seed=bench["seed"],
            out=out / "benchmark",
            suites=bench["suites"],
            progress=progress,
            chunk=bench["chunk"],
            ray=True,
        ).results
    record["benchmark"] = {"dir": str(out / "benchmark"), "aggregates": results.get("aggregates")}
    record["wall_time_s"] = round(time.time() - t0, 1)
    write_text(out / "sweep.json", json.dumps(record, indent=2, default=str) + "\n")
    record["table"] = markdown_table(results)
    return record


def run(args: argparse.Namespace) -> int:
    """``mm-envs sweep`` from parsed flags.

    :param args: the parsed flags.
    """
    if args.num_cpus is not None and args.address is not None:
        raise ValueError("--num-cpus is for a local Ray instance; a cluster at --address has its own CPUs")
    try:
        overrides = {k: v for k, v in (("seeds", args.seeds), ("out", args.out)) if v is not None}
        if args.quick:
            overrides["quick"] = True
        record = run_sweep(args.sweep, args.address, args.num_cpus, not args.no_progress, overrides, args.overwrite)
    except SweepError as exc:
        print(f"mm-envs sweep: {exc}", file=sys.stderr)
        return 1
    print(record["table"], end="")
    out = Path(record["spec"]["out"])
    print(f"wrote {out / 'sweep.json'} and {out / 'benchmark'}/ ({record['wall_time_s']:g} s)")
    return 0
