"""Benchmark policies against the Lyapunov controller on one fixed, seeded suite.

    python -m baselines.benchmark lyapunov baselines/checkpoints/sac_residual_wrapped_random1.zip random zero \\
        --episodes 100 --seed 0 --out runs/benchmark

The suite: the paper's ``scenario1`` and ``scenario2`` (their fixed starts, one episode
each) and ``--episodes`` random starts for each of 1, 2 and 4 robots (bundled
``random1``, ``random2``, ``random4``; starts drawn by :func:`mm_envs.sample_starts` from
``numpy.random.default_rng([seed, n_robots])``, a stream no training run uses: training
resets are seeded with plain integers). Every policy sees the same starts. Episodes run
on the batched task API (:class:`mm_envs.envs.task.ParkingTask`, the per-agent interface
under every env face, all episodes of a suite stepped together): each live agent's observation is one row
of the policy's batch, so a policy trained on one robot runs on every suite (parameter
sharing, see :mod:`baselines.policies`). Default env options (60 s limit, 0.1 m /
0.1 rad / 0.1 parking tolerances, parked robots frozen, an avoidance violation ends the
episode).

Metrics per policy and suite (an episode succeeds when every robot parks):

* ``success_rate`` with its 95% Wilson interval ``success_ci``;
* ``violation_rate``: fraction of episodes in which some robot entered an avoidance
  region, and ``violations`` per family (and ``integration``);
* ``robots_parked``: fraction of robots parked;
* ``time_to_park``: mean time [s] until the last robot parked, successful episodes;
* ``position_error`` [m] / ``angle_error`` [rad]: final end-effector distance to the
  target and largest wrapped |angle - prescribed angle| of th1..th3
  (:func:`mm_envs.posture_errors`), mean over robots and episodes (parked robots keep
  their parked posture);
* ``min_clearance``: smallest normalised avoidance value tanh(m_f / s_f) of the
  geometric families (walls, obstacles, bay lines, antitargets, moving obstacles) seen
  by any robot during the episode, mean over episodes (0: touching a region);
* ``control_effort``: the median over episodes of each episode's mean over its live
  robot-steps of |clip(u / (5, 10, 2, 2), -1, 1)|^2 / 4, in [0, 1] (u the applied
  acceleration at the start of each interval, u_LbCS + scale a in residual mode,
  normalised by the default acceleration limits whatever the policy's ``action_scale``).
  Clipping at the limits keeps the LbCS's unbounded start spikes (1518 m/s^2 at Scenario
  2's start) from dominating, and the median keeps a few such episodes from moving the
  figure as episodes are added (the former unclipped mean read 2.7, 14.1 and 83.7 for the
  LbCS on random2 at 20, 50 and 100 episodes);
* ``end_modes`` (with ``--failure-modes``): how each robot's episode ended, counted by
  mode (:func:`mm_envs.core.parking.end_modes`: parked, violation by family, at target
  with the posture off, heading wound, blocked by another robot, behind a bay wall,
  elsewhere).

Several checkpoints of one configuration (one per training seed: ``NAME=PATH1,PATH2,...``
or ``NAME=GLOB``) are benchmarked as ``NAME[0]``, ``NAME[1]``, ... and aggregated
(:mod:`baselines.aggregate`): success per run, mean, range, the interquartile mean over
runs with a stratified-bootstrap 95% interval, and the probability of improvement of each
configuration over the others (``aggregates`` in the JSON, a third table), and its
performance profile (``OUT/performance_profiles.png``).

Writes ``OUT/benchmark.json``, ``OUT/benchmark.md`` (Markdown table; with
``--failure-modes`` a second table of the end modes),
``OUT/success_rates.png`` and ``OUT/trajectories_<suite>.png`` (end-effector paths of
the first episode of each suite for each policy).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mm_envs
from baselines.aggregate import aggregate_configurations, aggregate_table, expand_configurations
from baselines.plots import performance_profiles, success_figure, trajectory_grid
from baselines.policies import Policy, make_policy
from mm_envs.core._extras import require
from mm_envs.core.layout import N_GEOMETRIC, OBS_AVOIDANCE, VIOLATIONS
from mm_envs.core.parking import END_MODES, Tolerances, end_modes
from mm_envs.envs.config import DEFAULT_ACTION_SCALE, EnvConfig
from mm_envs.envs.task import ParkingTask

__all__ = [
    "FIXED_SUITES",
    "RANDOM_SUITES",
    "Episodes",
    "episode_end_modes",
    "run_episodes",
    "evaluate",
    "main",
    "run_benchmark",
    "select_best",
    "wilson_interval",
]

FIXED_SUITES = ("scenario1", "scenario2")
RANDOM_SUITES = ("random1", "random2", "random4")
# observation entries of the geometric families (walls .. moving obstacles)
GEOMETRIC = slice(OBS_AVOIDANCE, OBS_AVOIDANCE + N_GEOMETRIC)


def select_best(evaluations: list[dict[str, Any]], reference_violation_rate: float) -> dict[str, Any] | None:
    """The evaluation whose policy ``best_model.zip`` keeps: the highest success rate among
    those with a violation rate no higher than ``reference_violation_rate`` (the Lyapunov
    controller's on the same starts), the earlier one on ties; ``None`` if none qualifies.

    :param evaluations: dicts with ``success_rate`` and ``violation_rate``, in training order.
    :param reference_violation_rate: the largest violation rate a selected policy may have.
    """
    best = None
    for ev in evaluations:
        if ev["violation_rate"] > reference_violation_rate + 1e-12:
            continue
        if best is None or ev["success_rate"] > best["success_rate"]:
            best = ev
    return best


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion.

    :param successes: number of successes.
    :param n: number of trials (0 gives (0, 1)).
    :param z: normal quantile (default: 95%).
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def suite_starts(scenario: str, episodes: int, seed: int) -> np.ndarray:
    """The start states (E, n, 9) of a suite: a paper scenario's fixed start (E = 1) or
    ``episodes`` draws of a random scenario from ``default_rng([seed, n_robots])``.

    :param scenario: bundled scenario name.
    :param episodes: number of random starts.
    :param seed: suite seed.
    """
    sc = mm_envs.load_scenario(scenario)
    if sc.random_start is None:
        return sc.initial_state()[None]
    return mm_envs.sample_starts(sc, episodes, seed)


@dataclass
class Episodes:
    """The raw outcome of :func:`run_episodes`: every episode's end, per robot.

    :ivar config: the env options the episodes ran with.
    :ivar scenario: the loaded scenario.
    :ivar state: final states (E, n, 9).
    :ivar is_success: (E, n) parked.
    :ivar violation: (E, n) violation codes (-1: none; :data:`~mm_envs.core.layout.VIOLATIONS`).
    :ivar park_step: (E, n) the control interval at which each robot parked (-1: never).
    :ivar min_clearance: (E,) smallest normalised geometric avoidance value seen.
    :ivar effort: (E,) each episode's mean over live robot-steps of |clip(u / unit)|^2 / 4.
    :ivar paths: end-effector paths (T, n, 2) of the first ``record`` episodes.
    """

    config: EnvConfig
    scenario: Any
    state: np.ndarray
    is_success: np.ndarray
    violation: np.ndarray
    park_step: np.ndarray
    min_clearance: np.ndarray
    effort: np.ndarray
    paths: list[np.ndarray]


def run_episodes(
    policy: Policy,
    scenario: str,
    starts: np.ndarray,
    record: int = 1,
    progress: Any = None,
    **env_kwargs: Any,
) -> Episodes:
    """Run ``policy`` from every start, all episodes stepped together on the batched task
    API, until every robot's episode has ended.

    :param policy: the policy (its ``action_mode`` and ``env_kwargs`` set the env).
    :param scenario: bundled scenario name.
    :param starts: start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are kept.
    :param progress: optional tqdm bar, advanced by one per control interval.
    :param env_kwargs: other env options (:class:`mm_envs.envs.config.EnvConfig`).
    """
    cfg = EnvConfig(
        scenario=scenario,
        action_mode=policy.action_mode,
        random_start=False,
        **{**policy.env_kwargs, **env_kwargs},
    )
    E, n = starts.shape[0], starts.shape[1]
    if policy.joint is not None and policy.joint != n:
        raise ValueError(f"a centralised policy of {policy.joint} robots cannot run {n}-robot episodes")
    task = ParkingTask(cfg, E)
    rows = np.ones(E, dtype=np.bool_)
    out = task.reset(rows, starts)
    policy.reset()
    scale = np.asarray(cfg.action_scale)
    unit = np.asarray(DEFAULT_ACTION_SCALE)
    park_step = np.full((E, n), -1, dtype=np.int64)
    min_clear = out.obs[:, :, GEOMETRIC].min(axis=(1, 2)).astype(np.float64)
    effort_sum = np.zeros(E)
    effort_cnt = np.zeros(E)
    paths = [[task.state[k, :, :2].copy()] for k in range(min(record, E))]
    actions = np.zeros((E, n, 4))
    step = 0
    while task.active.any():
        act = task.active.copy()
        actions[:] = 0.0
        if policy.joint is not None:  # centralised: every robot of each live env at once
            live = act.any(axis=1)
            actions[live] = np.asarray(policy(out.obs[live]), dtype=np.float64)
            actions[~act] = 0.0  # finished robots' actions are ignored
        elif act.any():
            actions[act] = np.asarray(policy(out.obs[act]), dtype=np.float64)
        a = np.clip(actions, -1.0, 1.0)
        u = a * scale + (out.u_lbcs if cfg.action_mode == "residual" else 0.0)
        u = np.clip(u / unit, -1.0, 1.0)  # clipped: the LbCS's start spikes (1518 m/s^2) count as 1
        effort_sum += ((u**2).sum(axis=2) / 4.0 * act).sum(axis=1)
        effort_cnt += act.sum(axis=1)
        out = task.step(actions)
        step += 1
        newly = out.is_success & (park_step < 0)
        park_step[newly] = step
        clear = np.where(act[:, :, None], out.obs[:, :, GEOMETRIC], 1.0).min(axis=(1, 2))
        min_clear = np.minimum(min_clear, clear)
        for k in range(len(paths)):
            paths[k].append(task.state[k, :, :2].copy())
        if progress is not None:
            progress.update(1)
    return Episodes(
        config=cfg,
        scenario=task.scenario,
        state=task.state.copy(),
        is_success=task.is_success.copy(),
        violation=task.violation.copy(),
        park_step=park_step,
        min_clearance=min_clear,
        effort=effort_sum / np.maximum(effort_cnt, 1.0),
        paths=[np.stack(p) for p in paths],
    )


def episode_end_modes(ep: Episodes) -> list[list[str]]:
    """How each robot's episode ended (:func:`mm_envs.core.parking.end_modes`), per episode.

    :param ep: the output of :func:`run_episodes`.
    """
    cfg = ep.config
    tol = Tolerances(cfg.position_tolerance, cfg.angle_tolerance, cfg.speed_tolerance)
    return end_modes(ep.scenario, ep.state, ep.is_success, ep.violation, tol)


def evaluate(
    policy: Policy,
    scenario: str,
    starts: np.ndarray,
    record: int = 1,
    progress: Any = None,
    failure_modes: bool = False,
    **env_kwargs: Any,
) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Run ``policy`` from every start (:func:`run_episodes`) and score it.

    :param policy: the policy (its ``action_mode`` and ``env_kwargs`` set the env).
    :param scenario: bundled scenario name.
    :param starts: start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are returned.
    :param progress: optional tqdm bar, advanced by one per control interval.
    :param failure_modes: add ``end_modes``, the count of each robot's end mode.
    :param env_kwargs: other env options (:class:`mm_envs.envs.config.EnvConfig`).
    :return: (metrics dict, list of (T, n, 2) end-effector paths).
    """
    ep = run_episodes(policy, scenario, starts, record, progress, **env_kwargs)
    E, n = starts.shape[0], starts.shape[1]
    pos_err, dang = mm_envs.posture_errors(ep.scenario, ep.state)
    ang_err = np.abs(dang).max(axis=2)
    success = ep.is_success.all(axis=1)
    viol = ep.violation
    s = int(success.sum())
    lo, hi = wilson_interval(s, E)
    t_park = ep.park_step.max(axis=1)[success] * ep.config.dt
    metrics = {
        "episodes": E,
        "n_robots": n,
        "successes": s,
        "success_rate": s / E,
        "success_ci": [lo, hi],
        "robots_parked": float(ep.is_success.mean()),
        "violation_rate": float((viol >= 0).any(axis=1).mean()),
        "violations": {f: float((viol == c).any(axis=1).mean()) for c, f in enumerate(VIOLATIONS)},
        "time_to_park": float(t_park.mean()) if t_park.size else None,
        "position_error": float(pos_err.mean()),
        "angle_error": float(ang_err.mean()),
        "min_clearance": float(ep.min_clearance.mean()),
        # the median over episodes of each episode's mean over robot-steps (see the module docstring)
        "control_effort": float(np.median(ep.effort)),
        "action_mode": ep.config.action_mode,
    }
    if failure_modes:
        modes = [m for e in episode_end_modes(ep) for m in e]
        keys = [*END_MODES, *sorted({m for m in modes if m not in END_MODES})]
        metrics["end_modes"] = {k: modes.count(k) for k in keys}
    return metrics, ep.paths


def run_benchmark(
    policies: Sequence[str | Policy],
    episodes: int = 100,
    seed: int = 0,
    out: str | Path | None = "runs/benchmark",
    suites: Sequence[str] = (*FIXED_SUITES, *RANDOM_SUITES),
    plots: bool = True,
    progress: bool = True,
    failure_modes: bool = False,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """Evaluate every policy on every suite; write JSON, Markdown and plots to ``out``.

    :param policies: policy names / checkpoint paths (see :func:`make_policy`) or policies.
    :param episodes: random starts per random suite.
    :param seed: suite seed (and the random policy's seed).
    :param out: output directory, or None to write nothing.
    :param suites: the scenarios of the suite.
    :param plots: write the PNG figures.
    :param progress: show a progress bar (tqdm).
    :param failure_modes: count how each robot's episode ended (``end_modes``).
    :param env_kwargs: env options for every episode (default: the env defaults).
    :return: the results (also ``benchmark.json``).
    """
    tqdm = require("tqdm.auto", "rl", "the benchmark's progress bar").tqdm

    specs, configs = expand_configurations([p for p in policies if isinstance(p, str)])
    pols = [make_policy(p, seed=seed) for p in specs] + [p for p in policies if not isinstance(p, str)]
    names = [p.name for p in pols]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique, got {names}; label checkpoints as NAME=PATH")
    starts = {s: suite_starts(s, episodes, seed) for s in suites}
    limit = EnvConfig(**{k: v for k, v in env_kwargs.items() if k in ("time_limit", "dt")}).step_limit
    bar = tqdm(total=len(pols) * len(suites) * limit, disable=not progress, unit="step", desc="benchmark")
    results: dict[str, Any] = {
        "seed": seed,
        "episodes": episodes,
        "env_kwargs": env_kwargs,
        "policies": names,
        "suites": {},
    }
    paths: dict[str, dict[str, list[np.ndarray]]] = {}
    t0 = time.time()
    for suite in suites:
        results["suites"][suite] = {"episodes": int(starts[suite].shape[0]), "policies": {}}
        paths[suite] = {}
        for pol in pols:
            bar.set_postfix_str(f"{suite} / {pol.name}")
            before = bar.n
            try:
                m, p = evaluate(pol, suite, starts[suite], progress=bar, failure_modes=failure_modes, **env_kwargs)
            except Exception as exc:  # noqa: BLE001 - a policy that cannot run this suite: skip it, say why
                m, p = {"skipped": f"{type(exc).__name__}: {exc}"}, []
                bar.write(f"{pol.name} skipped on {suite}: {m['skipped']}")
            bar.update(max(0, limit - (bar.n - before)))
            results["suites"][suite]["policies"][pol.name] = m
            paths[suite][pol.name] = p
    bar.close()
    if configs:
        results["configurations"] = configs
        results["aggregates"] = aggregate_configurations(results, configs)
    results["wall_time_s"] = round(time.time() - t0, 1)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "benchmark.json").write_text(json.dumps(results, indent=2) + "\n")
        (out / "benchmark.md").write_text(markdown_table(results))
        if plots:
            plot_results(results, paths, out)
    return results


def _fmt(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def markdown_table(results: dict[str, Any]) -> str:
    """The Markdown table of a benchmark result (one row per suite and policy).

    :param results: the output of :func:`run_benchmark`.
    """
    lines = [
        f"Benchmark: seed {results['seed']}, {results['episodes']} random starts per random suite.",
        "",
        "| suite | policy | success [95% CI] | robots parked | violations (by family) | time to park [s] "
        "| pos. error [m] | angle error [rad] | min clearance | effort |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for suite, sres in results["suites"].items():
        for name, m in sres["policies"].items():
            if "skipped" in m:
                lines.append(f"| {suite} | {name} | skipped: {m['skipped']} |" + " |" * 7)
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


def plot_results(results: dict[str, Any], paths: dict[str, dict[str, list[np.ndarray]]], out: Path) -> list[Path]:
    """The success figure (:func:`baselines.plots.success_figure`) and one grid of example
    end-effector paths per suite (:func:`baselines.plots.trajectory_grid`).

    :param results: the output of :func:`run_benchmark`.
    :param paths: suite -> policy -> list of (T, n, 2) paths.
    :param out: output directory.
    """
    table = {s: r["policies"] for s, r in results["suites"].items()}
    title = f"suite seed {results['seed']}, {results['episodes']} random starts per random suite"
    written = [success_figure(table, out / "success_rates.png", title)]
    if results.get("aggregates"):
        written.append(performance_profiles(results["aggregates"], out / "performance_profiles.png"))
    for suite, by_policy in paths.items():
        rates = {n: ("skipped" if "skipped" in m else f"{m['success_rate']:.0%}") for n, m in table[suite].items()}
        written.append(trajectory_grid(suite, by_policy, rates, out / f"trajectories_{suite}.png"))
    return written


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command-line flags of the benchmark (shared with ``mm-envs benchmark``).

    :param p: the parser to add them to.
    """
    p.add_argument(
        "policies",
        nargs="*",
        default=["lyapunov", "zero", "random"],
        help=(
            "lyapunov, lyapunov-wrapped, lyapunov-held, zero, random, random-residual, an SB3 checkpoint .zip, "
            "a TorchRL policy .pt, or a callable module:attr mapping (B, D) observations to (B, 4) actions "
            "(NAME=SPEC to label it); NAME=PATH1,PATH2,... or NAME=GLOB: one configuration of several seeds, "
            "aggregated (IQM, bootstrap CIs); a policy that cannot run a suite is skipped there, with the reason"
        ),
    )
    p.add_argument("--episodes", type=int, default=100, help="random starts per random suite (default 100)")
    p.add_argument("--seed", type=int, default=0, help="suite seed (default 0)")
    p.add_argument("--out", default="runs/benchmark", help="output directory (default runs/benchmark)")
    p.add_argument(
        "--suites",
        nargs="+",
        default=[*FIXED_SUITES, *RANDOM_SUITES],
        help="scenarios of the suite (default scenario1 scenario2 random1 random2 random4)",
    )
    p.add_argument("--time-limit", type=float, default=None, help="episode time limit [s] (default: the env's 60)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--failure-modes",
        action="store_true",
        help="also count how each robot's episode ended (parked, violation, posture off, heading wound, "
        "behind a bay wall, elsewhere)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark from parsed arguments and print the Markdown table.

    :param args: the parsed flags.
    """
    if args.episodes < 1:
        raise ValueError(f"--episodes must be positive, got {args.episodes}")
    kw = {} if args.time_limit is None else {"time_limit": args.time_limit}
    res = run_benchmark(
        args.policies,
        episodes=args.episodes,
        seed=args.seed,
        out=args.out,
        suites=args.suites,
        plots=not args.no_plots,
        progress=not args.no_progress,
        failure_modes=args.failure_modes,
        **kw,
    )
    print(markdown_table(res), end="")
    print(f"wrote {args.out}/benchmark.json, benchmark.md" + ("" if args.no_plots else " and plots"))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m baselines.benchmark``.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(prog="python -m baselines.benchmark", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
