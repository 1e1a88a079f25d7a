"""Benchmark policies against the Lyapunov controller on one fixed, seeded suite.

    mm-envs benchmark lyapunov baselines/checkpoints/sac_residual_wrapped_random1.zip random zero \\
        --episodes 100 --seed 0 --out runs/benchmark

The suite (:mod:`mm_envs.eval.suites`): the paper's ``scenario1`` and ``scenario2`` (their
fixed starts, one episode each) and ``--episodes`` random starts for each of 1, 2 and 4
robots (bundled ``random1``, ``random2``, ``random4``, seeded by ``--seed``). Every policy
sees the same starts. Episodes run on the batched task API, all episodes of a suite
stepped together (:func:`mm_envs.eval.rollout.run_episodes`): each live agent's
observation is one row of the policy's batch, so a policy trained on one robot runs on
every suite (parameter sharing, :mod:`mm_envs.eval.policy`). Env options given to the
benchmark are added to each policy's own (its action mode and policy options); one that
contradicts a policy's is refused. Default env options (60 s limit, 0.1 m / 0.1 rad / 0.1
parking tolerances, parked robots frozen, an avoidance violation ends the episode).

Metrics per policy and suite (an episode succeeds when every robot parks):
``success_rate`` with its 95% Wilson interval, ``violation_rate`` and ``violations`` per
family, ``robots_parked``, ``time_to_park``, ``position_error``, ``angle_error``,
``min_clearance``, ``control_effort`` (of the accelerations the task applied) and, with
``--failure-modes``, ``end_modes``: defined in :mod:`mm_envs.eval.metrics`.

Several checkpoints of one configuration (one per training seed: ``NAME=PATH1,PATH2,...``
or ``NAME=GLOB``) are benchmarked as ``NAME[0]``, ``NAME[1]``, ... and aggregated
(:mod:`baselines.aggregate`): success per run, mean, range, the interquartile mean over
runs with a stratified-bootstrap 95% interval (:mod:`mm_envs.eval.stats`), and the
probability of improvement of each configuration over the others (``aggregates`` in the
JSON, a third table), and its performance profile (``OUT/performance_profiles.png``).

Chunks and Ray (``--chunk N``, ``--ray``, ``--address ADDR``):

    mm-envs benchmark lyapunov zero random --chunk 25 --ray                   # a local Ray instance
    mm-envs benchmark lyapunov zero random --chunk 25 --ray --address auto    # the cluster of this machine

``--chunk N`` splits each suite's starts, in order, into chunks of N episodes (the last
one shorter); each chunk runs as one batch (:func:`~mm_envs.eval.rollout.run_episodes`),
the chunks' episodes are concatenated in order
(:func:`~mm_envs.eval.rollout.concat_episodes`, the paths from the first chunk) and scored
together (:func:`~mm_envs.eval.metrics.score`). The chunk size is part of the benchmark's
definition: the random policies are re-seeded at every batch, so their draws depend on how
the starts are cut, and a network may round differently on batches of another size (an
ended episode is not stepped on while the rest of its batch runs, so its final state is
its own). ``chunk`` is therefore recorded in ``benchmark.json`` (``null``: each suite in
one batch, the default and the shipped results'), and runs of different chunks are
different benchmarks.

``--ray`` runs every (policy, suite, chunk) as one Ray task of one CPU (the ``ray`` extra,
:func:`baselines.distributed.run_tasks`: a local instance of this machine's CPUs, or the
running cluster at ``--address``, which needs ``--ray``), a tqdm bar advancing per
finished task (without tqdm, the ``rl`` extra, no bar), and merges the tasks' episodes
exactly as the serial run merges its chunks: ``benchmark.json`` of ``--ray`` is byte for
byte the serial run's with the same policies, seed, suites, episodes, env options and
chunk (on nodes with the same CPU type and package versions: numba compiles for the host
CPU). A policy given by name or path is rebuilt in each task from its spec
(:func:`~baselines.policies.make_policy`; a checkpoint path must exist on every node: the
workers of a local instance share the driver's working directory, a cluster's need paths
valid on their node), a :class:`~mm_envs.eval.policy.Policy` object passed to
:func:`run_benchmark` is sent pickled; either way a policy must hold no state that its
``reset()`` does not restore (every policy of :mod:`mm_envs.eval.policy` and
:mod:`baselines.policies` does). A policy that cannot run a suite is skipped there with
the reason of its first failing chunk, on either path.

The reference policies need no extra: ``mm-envs benchmark lyapunov lyapunov-held zero
random`` runs on the core install (numpy, numba, gymnasium, pettingzoo; the figures need
the ``plot`` extra, ``--no-plots`` does not).

Writes ``OUT/benchmark.json``, ``OUT/benchmark.md`` (Markdown table,
:func:`baselines.report.markdown_table`; with ``--failure-modes`` a second table of the
end modes), ``OUT/success_rates.png`` and ``OUT/trajectories_<suite>.png`` (end-effector
paths of the first episode of each suite for each policy), and ``OUT/run_info.json``: how
the run executed, which differs between runs of one benchmark and so stays out of
``benchmark.json`` (``execution``: serial or ray; ``address``; ``chunk``; ``tasks``: the
(policy, suite, chunk) units; ``cluster_cpus``, ``nodes`` (the Ray node ids that ran
tasks) and ``ray_start_s`` with ``--ray``; ``wall_time_s``: the whole run, policies loaded
and Ray started and stopped included, the writing of the outputs not)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

try:
    from tqdm.auto import tqdm
except ImportError:  # the rl extra; without it the benchmark runs without a bar
    tqdm = None

from baselines.aggregate import aggregate_configurations, expand_configurations
from baselines.distributed import check_ray_flags, ray_module, run_tasks, task_policy
from baselines.plots import performance_profiles, success_figure, trajectory_grid
from baselines.policies import make_policy
from baselines.report import markdown_table
from baselines.rundir import prepare_out
from mm_envs._io import write_text
from mm_envs.envs.config import EnvConfig
from mm_envs.eval.metrics import score
from mm_envs.eval.policy import Policy, PolicyError
from mm_envs.eval.rollout import Episodes, check_policy_options, concat_episodes, policy_config, run_episodes
from mm_envs.eval.suites import FIXED_SUITES, RANDOM_SUITES, chunk_starts, suite_layouts, suite_options, suite_starts

__all__ = ["ARTEFACTS", "BenchmarkRun", "chunk_episodes", "plot_results", "run", "run_benchmark"]


# what a run writes into --out (benchmark.json marks a run)
ARTEFACTS = (
    "benchmark.json",
    "benchmark.md",
    "run_info.json",
    "success_rates.png",
    "performance_profiles.png",
    "trajectories_*.png",
)


class _NoBar:
    """The progress bar's interface when tqdm (the ``rl`` extra) is not installed: no bar."""

    n = 0

    def __init__(self, **_: Any) -> None:
        self.n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, _: str) -> None:
        pass

    def close(self) -> None:
        pass

    @staticmethod
    def write(text: str) -> None:
        print(text, file=sys.stderr)


def _progress_bar(progress: bool, **kwargs: Any) -> Any:
    """A tqdm bar (``disable`` when not ``progress``), or :class:`_NoBar` without tqdm."""
    return _NoBar() if tqdm is None else tqdm(disable=not progress, **kwargs)


class BenchmarkRun(NamedTuple):
    """The outcome of :func:`run_benchmark` (``results, run_info = run_benchmark(...)``).

    :ivar results: the results (``benchmark.json``): seed, episodes, chunk, env options,
        policies, and per suite and policy the metrics (:mod:`mm_envs.eval.metrics`).
    :ivar run_info: how the run executed (``run_info.json``, see the module docstring).
    """

    results: dict[str, Any]
    run_info: dict[str, Any]


def chunk_episodes(
    policy: str | Policy,
    seed: int,
    suite: str,
    starts: np.ndarray,
    record: int,
    env_kwargs: dict[str, Any],
    progress: Any = None,
    layout_seeds: np.ndarray | None = None,
) -> Episodes | str:
    """One unit of the benchmark, serial or a Ray task: ``policy`` on one chunk of a suite's starts.

    :param policy: the policy or its spec (:func:`baselines.distributed.task_policy`).
    :param seed: seed of the random policies.
    :param suite: bundled scenario name.
    :param starts: the chunk's start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are kept.
    :param env_kwargs: env options.
    :param progress: optional progress bar, advanced by one per control interval.
    :param layout_seeds: a layout family's suite: the chunk's layouts (E,).
    :return: the episodes, or why the policy cannot run them (``"ErrorType: message"``).
    """
    pol = task_policy(policy, seed)
    try:
        return run_episodes(pol, suite, starts, record, progress, layout_seeds, **env_kwargs)
    except Exception as exc:  # noqa: BLE001 - a policy that cannot run this suite: skipped, with the reason
        cause = exc.__cause__ if isinstance(exc, PolicyError) and exc.__cause__ is not None else exc
        return f"{type(cause).__name__}: {cause}"


def _merge(parts: list[Episodes | str], failure_modes: bool) -> tuple[dict[str, Any], list[np.ndarray], str]:
    """The metrics and paths of a (policy, suite) from its chunks, in order, and the outcome of
    its first episode (the one whose path is drawn): skipped with the reason of the first chunk
    that failed (or of the scoring)."""
    for part in parts:
        if isinstance(part, str):
            return {"skipped": part}, [], "skipped"
    try:
        ep = concat_episodes(parts)  # type: ignore[arg-type]
        return score(ep, failure_modes), ep.paths, _first_episode(ep)
    except Exception as exc:  # noqa: BLE001 - as a failing chunk
        return {"skipped": f"{type(exc).__name__}: {exc}"}, [], "skipped"


def _first_episode(ep: Episodes) -> str:
    """The outcome of episode 0, as its trajectory panel is titled: robots parked, and failures."""
    parked, n = int(ep.is_success[0].sum()), ep.is_success.shape[1]
    failed = int((ep.violation[0] >= 0).sum())
    return f"{parked}/{n} parked" + (f", {failed} failed" if failed else "")


def run_benchmark(
    policies: Sequence[str | Policy],
    episodes: int = 100,
    seed: int = 0,
    out: str | Path | None = "runs/benchmark",
    suites: Sequence[str] = (*FIXED_SUITES, *RANDOM_SUITES),
    plots: bool = True,
    progress: bool = True,
    failure_modes: bool = False,
    chunk: int | None = None,
    ray: bool = False,
    address: str | None = None,
    overwrite: bool = False,
    **env_kwargs: Any,
) -> BenchmarkRun:
    """Evaluate every policy on every suite; write JSON, Markdown and plots to ``out``
    (and ``run_info.json``, see the module docstring).

    :param policies: policy names / checkpoint paths (see :func:`baselines.policies.make_policy`) or policies.
    :param episodes: random starts per random suite.
    :param seed: suite seed (and the random policy's seed).
    :param out: output directory, or None to write nothing.
    :param suites: the scenarios of the suite.
    :param plots: write the PNG figures.
    :param progress: show a progress bar (tqdm, if installed).
    :param failure_modes: count how each robot's episode ended (``end_modes``).
    :param chunk: episodes per batch (``None``: a suite in one batch); part of the result.
    :param ray: run each (policy, suite, chunk) as a Ray task.
    :param address: the Ray cluster (with ``ray``; default a local instance).
    :param overwrite: replace a benchmark that ``out`` holds already (else refused, before any work).
    :param env_kwargs: env options for every episode, added to each policy's own (one that
        contradicts a policy's is refused; default: the env defaults).
    :return: the results (also ``benchmark.json``) and how the run executed.
    """
    t0 = time.time()
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"--chunk must be a positive integer (episodes per batch), got {chunk!r}")
    check_ray_flags(ray, address)
    if ray:
        ray_module()  # the extra's error before any policy loads
    if out is not None:  # an unusable or used --out fails now, not after the whole run
        out = prepare_out(out, ARTEFACTS, overwrite, "a benchmark")

    specs, configs = expand_configurations([p for p in policies if isinstance(p, str)])
    objects = [p for p in policies if not isinstance(p, str)]
    pols = [make_policy(p, seed=seed) for p in specs] + objects
    names = [p.name for p in pols]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique, got {names}; label checkpoints as NAME=PATH")
    for pol in pols:  # before any episode: an option that contradicts a policy's is the caller's mistake
        check_policy_options(pol, env_kwargs)
    chunks = {s: chunk_starts(suite_starts(s, episodes, seed, env_kwargs.get("robots")), chunk) for s in suites}
    # a layout family's suite: each episode's layout (held out for suite seed 0) and the split it
    # is checked against (mm_envs.eval.suites)
    layout_seeds = {s: suite_layouts(s, episodes, seed) for s in suites}
    layouts = {s: [None] * len(chunks[s]) if v is None else chunk_starts(v, chunk) for s, v in layout_seeds.items()}
    suite_kwargs = {s: {**env_kwargs, **suite_options(s, seed)} for s in suites}
    # the units, suite by suite, policy by policy, chunk by chunk; a chunk but the first records no path
    units = [(s, k, c) for s in suites for k in range(len(pols)) for c in range(len(chunks[s]))]
    parts: dict[tuple[str, int], list[Episodes | str]] = {(s, k): [] for s in suites for k in range(len(pols))}
    info: dict[str, Any] = {"execution": "ray" if ray else "serial", "address": address, "chunk": chunk}
    if ray:
        bar = _progress_bar(progress, total=len(units), unit="task", desc="benchmark")
        sent = [*specs, *objects]  # specs rebuilt in the workers, objects pickled
        calls = [
            (sent[k], seed, s, chunks[s][c], int(c == 0), suite_kwargs[s], None, layouts[s][c]) for s, k, c in units
        ]
        cost = [chunks[s][c].shape[0] * chunks[s][c].shape[1] for s, _, c in units]  # robot-episodes
        done, ray_info = run_tasks(chunk_episodes, calls, address, on_done=lambda _: bar.update(1), cost=cost)
        for (s, k, _), got in zip(units, done, strict=True):
            parts[s, k].append(got)
        info.update(ray_info)
    else:
        limit = EnvConfig(**{k: v for k, v in env_kwargs.items() if k in ("time_limit", "dt")}).step_limit
        bar = _progress_bar(progress, total=len(units) * limit, unit="step", desc="benchmark")
        for s, k, c in units:
            bar.set_postfix_str(f"{s} / {names[k]}")
            before = bar.n
            if not parts[s, k] or not isinstance(parts[s, k][-1], str):  # none after a failed chunk
                parts[s, k].append(
                    chunk_episodes(pols[k], seed, s, chunks[s][c], int(c == 0), suite_kwargs[s], bar, layouts[s][c])
                )
            bar.update(max(0, limit - (bar.n - before)))
        info.update(tasks=len(units), cluster_cpus=None, nodes=None, ray_start_s=None)
    bar.close()
    results: dict[str, Any] = {
        "seed": seed,
        "episodes": episodes,
        "chunk": chunk,
        "env_kwargs": env_kwargs,
        "policies": names,
        "suites": {},
        # what each policy's actions and observations meant (its options, resolved), for the record
        "policy_options": {p.name: policy_config(p, suites[0], **env_kwargs).policy_contract() for p in pols},
    }
    paths: dict[str, dict[str, list[np.ndarray]]] = {}
    outcomes: dict[str, dict[str, str]] = {}
    for s in suites:
        results["suites"][s] = {"episodes": int(sum(c.shape[0] for c in chunks[s])), "policies": {}}
        if layout_seeds[s] is not None:  # which layouts ran, of which split
            results["suites"][s]["layout_split"] = suite_kwargs[s]["layout_split"]
            results["suites"][s]["layout_seeds"] = layout_seeds[s].tolist()
        paths[s], outcomes[s] = {}, {}
        for k, name in enumerate(names):
            m, p, outcomes[s][name] = _merge(parts[s, k], failure_modes)
            if "skipped" in m:
                bar.write(f"{name} skipped on {s}: {m['skipped']}")
            results["suites"][s]["policies"][name] = m
            paths[s][name] = p
    if configs:
        results["configurations"] = configs
        results["aggregates"] = aggregate_configurations(results, configs)
    info["wall_time_s"] = round(time.time() - t0, 1)
    if out is not None:
        write_text(out / "benchmark.json", json.dumps(results, indent=2) + "\n")
        write_text(out / "benchmark.md", markdown_table(results))
        write_text(out / "run_info.json", json.dumps(info, indent=2) + "\n")
        if plots:
            plot_results(results, paths, out, outcomes)
    return BenchmarkRun(results, info)


def plot_results(
    results: dict[str, Any],
    paths: dict[str, dict[str, list[np.ndarray]]],
    out: Path,
    outcomes: dict[str, dict[str, str]] | None = None,
) -> list[Path]:
    """The success figure (:func:`baselines.plots.success_figure`) and one grid of example
    end-effector paths per suite (:func:`baselines.plots.trajectory_grid`).

    :param results: the output of :func:`run_benchmark`.
    :param paths: suite -> policy -> list of (T, n, 2) paths.
    :param out: output directory.
    :param outcomes: suite -> policy -> the outcome of the drawn episode (its panel's title,
        after the name); without it, the panel says the suite's success rate.
    """
    table = {s: r["policies"] for s, r in results["suites"].items()}
    title = f"suite seed {results['seed']}, {results['episodes']} random starts per random suite"
    written = [success_figure(table, out / "success_rates.png", title)]
    if results.get("aggregates"):
        written.append(performance_profiles(results["aggregates"], out / "performance_profiles.png"))
    for suite, by_policy in paths.items():
        if outcomes is not None:
            labels = outcomes[suite]
        else:
            labels = {
                n: ("skipped" if "skipped" in m else f"suite {m['success_rate']:.0%}") for n, m in table[suite].items()
            }
        robots = results["env_kwargs"].get("robots")
        first = results["suites"][suite].get("layout_seeds", [None])[0]  # the drawn episode's layout
        written.append(
            trajectory_grid(
                suite, by_policy, labels, out / f"trajectories_{suite}.png", robots=robots, layout_seed=first
            )
        )
    return written


def run(args: argparse.Namespace) -> int:
    """Run the benchmark from parsed arguments and print the Markdown table.

    :param args: the parsed flags.
    """
    kw = {} if args.time_limit is None else {"time_limit": args.time_limit}
    res, info = run_benchmark(
        args.policies,
        episodes=args.episodes,
        seed=args.suite_seed,
        out=args.out,
        suites=args.suites or (*FIXED_SUITES, *RANDOM_SUITES),
        plots=not args.no_plots,
        progress=not args.no_progress,
        failure_modes=args.failure_modes,
        chunk=args.chunk,
        ray=args.ray,
        address=args.address,
        overwrite=args.overwrite,
        **kw,
    )
    print(markdown_table(res), end="")
    ran = [m for sres in res["suites"].values() for m in sres["policies"].values() if "skipped" not in m]
    where = f"ray, {info['cluster_cpus']} CPUs" if args.ray else "serial"
    print(f"wall time {info['wall_time_s']:.1f} s ({where}, {info['tasks']} tasks)")
    print(f"wrote {args.out}/benchmark.json, benchmark.md, run_info.json" + ("" if args.no_plots else " and plots"))
    if not ran:
        print(
            "mm-envs benchmark: every policy was skipped on every suite (the reasons are in the table)", file=sys.stderr
        )
        return 1
    return 0
