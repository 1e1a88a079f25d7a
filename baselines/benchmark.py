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

Chunks and Ray (``--chunk N``, ``--ray``, ``--address ADDR``):

    mm-envs benchmark lyapunov zero random --chunk 25 --ray                   # a local Ray instance
    mm-envs benchmark lyapunov zero random --chunk 25 --ray --address auto    # the cluster of this machine

``--chunk N`` splits each suite's starts, in order, into chunks of N episodes (the last
one shorter); each chunk runs as one batch (:func:`run_episodes`), the chunks' episodes
are concatenated in order (:func:`concat_episodes`, the paths from the first chunk) and
scored together (:func:`score`). The chunk size is part of the benchmark's definition: the
random policies are re-seeded at every batch, so their draws depend on how the starts are
cut, and a network may round differently on batches of another size (an ended episode is
not stepped on while the rest of its batch runs, so its final state is its own). ``chunk`` is
therefore recorded in ``benchmark.json`` (``null``: each suite in one batch, the default
and the shipped results'), and runs of different chunks are different benchmarks.

``--ray`` runs every (policy, suite, chunk) as one Ray task of one CPU (the ``ray`` extra,
:func:`baselines.distributed.ray_session`: a local instance of this machine's CPUs, or
the running cluster at ``--address``, which needs ``--ray``), a tqdm bar advancing per
finished task, and merges the tasks' episodes exactly as the serial run merges its
chunks: ``benchmark.json`` of ``--ray`` is byte for byte the serial run's with the same
policies, seed, suites, episodes, env options and chunk (on nodes with the same CPU type
and package versions: numba compiles for the host CPU). A policy given by name or path is
rebuilt in each task from its spec (:func:`~baselines.policies.make_policy`; a checkpoint
path must exist on every node: the workers of a local instance share the driver's working
directory, a cluster's need paths valid on their node), a
:class:`~baselines.policies.Policy` object passed to :func:`run_benchmark`
is sent pickled; either way a policy must hold no state that its ``reset()`` does not
restore (every policy of :mod:`baselines.policies` does). A policy that cannot run a suite
is skipped there with the reason of its first failing chunk, on either path.

Writes ``OUT/benchmark.json``, ``OUT/benchmark.md`` (Markdown table; with
``--failure-modes`` a second table of the end modes),
``OUT/success_rates.png`` and ``OUT/trajectories_<suite>.png`` (end-effector paths of
the first episode of each suite for each policy), and ``OUT/run_info.json``: how the run
executed, which differs between runs of one benchmark and so stays out of
``benchmark.json`` (``execution``: serial or ray; ``address``; ``chunk``; ``tasks``: the
(policy, suite, chunk) units; ``cluster_cpus``, ``nodes`` (the Ray node ids that ran
tasks) and ``ray_start_s`` with ``--ray``; ``wall_time_s``: the whole run, policies loaded
and Ray started and stopped included, the writing of the outputs not).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mm_envs
from baselines.aggregate import aggregate_configurations, aggregate_table, expand_configurations
from baselines.distributed import ray_module, ray_session
from baselines.plots import performance_profiles, success_figure, trajectory_grid
from baselines.policies import Policy, make_policy
from mm_envs.core._extras import require
from mm_envs.core.layout import N_GEOMETRIC, VIOLATIONS
from mm_envs.core.parking import END_MODES, Tolerances, end_modes
from mm_envs.envs.config import DEFAULT_ACTION_SCALE, EnvConfig
from mm_envs.envs.records import OBS_AVOIDANCE
from mm_envs.envs.task import ParkingTask

__all__ = [
    "FIXED_SUITES",
    "RANDOM_SUITES",
    "Episodes",
    "TaskSetupError",
    "check_ray_flags",
    "chunk_episodes",
    "chunk_starts",
    "concat_episodes",
    "episode_end_modes",
    "evaluate",
    "execute_benchmark",
    "main",
    "run_benchmark",
    "run_episodes",
    "run_tasks",
    "score",
    "select_best",
    "task_policy",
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
        # only the envs with a robot still running: an ended episode's final state stays as it ended
        out = task.step(actions, advance=act.any(axis=1))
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


def chunk_starts(starts: np.ndarray, chunk: int | None) -> list[np.ndarray]:
    """A suite's starts cut, in order, into chunks of ``chunk`` episodes (the last one
    shorter), or left whole (``None``).

    :param starts: start states (E, n, 9).
    :param chunk: episodes per chunk, or ``None`` for one chunk of every start.
    """
    if chunk is None:
        return [starts]
    return [starts[k : k + chunk] for k in range(0, starts.shape[0], chunk)]


def concat_episodes(chunks: Sequence[Episodes]) -> Episodes:
    """The episodes of several chunks of one suite as one :class:`Episodes`, in the chunks'
    order (the paths are those the chunks recorded, in practice the first chunk's).

    :param chunks: the :func:`run_episodes` outputs of consecutive chunks, same env options.
    """
    if not chunks:
        raise ValueError("no chunk of episodes to concatenate")
    first = chunks[0]
    for c in chunks[1:]:
        if c.config != first.config:
            raise ValueError(f"chunks of different env options: {first.config} and {c.config}")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(c, name) for c in chunks], axis=0)

    return Episodes(
        config=first.config,
        scenario=first.scenario,
        state=cat("state"),
        is_success=cat("is_success"),
        violation=cat("violation"),
        park_step=cat("park_step"),
        min_clearance=cat("min_clearance"),
        effort=cat("effort"),
        paths=[p for c in chunks for p in c.paths],
    )


def score(ep: Episodes, failure_modes: bool = False) -> dict[str, Any]:
    """The metrics of a suite's episodes (see the module docstring).

    :param ep: the episodes (:func:`run_episodes`, or chunks merged by :func:`concat_episodes`).
    :param failure_modes: add ``end_modes``, the count of each robot's end mode.
    """
    E, n = ep.state.shape[0], ep.state.shape[1]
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
    return metrics


def evaluate(
    policy: Policy,
    scenario: str,
    starts: np.ndarray,
    record: int = 1,
    progress: Any = None,
    failure_modes: bool = False,
    chunk: int | None = None,
    **env_kwargs: Any,
) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Run ``policy`` from every start (:func:`run_episodes`, chunk by chunk) and score it (:func:`score`).

    :param policy: the policy (its ``action_mode`` and ``env_kwargs`` set the env).
    :param scenario: bundled scenario name.
    :param starts: start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are returned (of the first chunk).
    :param progress: optional tqdm bar, advanced by one per control interval.
    :param failure_modes: add ``end_modes``, the count of each robot's end mode.
    :param chunk: episodes per batch (:func:`chunk_starts`; default every start in one batch).
    :param env_kwargs: other env options (:class:`mm_envs.envs.config.EnvConfig`).
    :return: (metrics dict, list of (T, n, 2) end-effector paths).
    """
    parts = [
        run_episodes(policy, scenario, c, record if k == 0 else 0, progress, **env_kwargs)
        for k, c in enumerate(chunk_starts(starts, chunk))
    ]
    ep = concat_episodes(parts)
    return score(ep, failure_modes), ep.paths


class TaskSetupError(ValueError):
    """A Ray task could not set itself up on its node (e.g. a checkpoint missing there)."""


def task_policy(policy: str | Policy, seed: int) -> Policy:
    """The policy a task runs: a :class:`Policy` as it is (sent pickled to a Ray worker), a
    spec rebuilt with :func:`make_policy` (in every task: a checkpoint loads in some 0.03 s
    once torch is imported, and nothing carries over from another task).

    :param policy: the policy or its spec.
    :param seed: seed of the random policies.
    """
    if isinstance(policy, Policy):
        return policy
    try:
        return make_policy(policy, seed=seed)
    except Exception as exc:  # noqa: BLE001 - it was built on the driver: this node lacks something
        raise TaskSetupError(
            f"policy {policy!r} cannot be built on a Ray worker ({type(exc).__name__}: {exc}); "
            "a checkpoint or module must be reachable from every node"
        ) from None


def chunk_episodes(
    policy: str | Policy,
    seed: int,
    suite: str,
    starts: np.ndarray,
    record: int,
    env_kwargs: dict[str, Any],
    progress: Any = None,
) -> Episodes | str:
    """One unit of the benchmark, serial or a Ray task: ``policy`` on one chunk of a suite's starts.

    :param policy: the policy or its spec (:func:`task_policy`).
    :param seed: seed of the random policies.
    :param suite: bundled scenario name.
    :param starts: the chunk's start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are kept.
    :param env_kwargs: env options.
    :param progress: optional tqdm bar, advanced by one per control interval.
    :return: the episodes, or why the policy cannot run them (``"ErrorType: message"``).
    """
    pol = task_policy(policy, seed)
    try:
        return run_episodes(pol, suite, starts, record, progress, **env_kwargs)
    except Exception as exc:  # noqa: BLE001 - a policy that cannot run this suite: skipped, with the reason
        return f"{type(exc).__name__}: {exc}"


def _call_on_node(fn: Callable[..., Any], *args: Any) -> tuple[Any, str]:
    """Body of every Ray task: ``fn(*args)`` in one torch thread, and the id of the node that ran it."""
    torch = sys.modules.get("torch")  # loaded by a pickled policy; never imported for a policy without it
    if torch is not None:
        torch.set_num_threads(1)
    return fn(*args), ray_module().get_runtime_context().get_node_id()


def run_tasks(
    fn: Callable[..., Any],
    calls: Sequence[tuple[Any, ...]],
    address: str | None = None,
    on_done: Callable[[int], None] | None = None,
    cost: Sequence[float] | None = None,
) -> tuple[list[Any], dict[str, Any]]:
    """``fn(*args)`` for every ``args`` of ``calls``, each a Ray task of one CPU, returned in
    the order of ``calls`` whatever the order they run and finish in.

    Every argument object (a pickled policy, the env options) is sent once however many
    tasks share it. A :class:`TaskSetupError` of a task is raised as it is; the tasks
    still pending are cancelled when one fails.

    :param fn: a module-level function (Ray pickles it by reference).
    :param calls: the arguments of each task.
    :param address: the Ray cluster (:func:`baselines.distributed.ray_session`; ``None``: this
        process's instance, else a local one).
    :param on_done: called with the number of finished tasks after each one finishes.
    :param cost: an estimate of each task's cost: the dearest are submitted first, so
        that no long task starts last (default: in order).
    :return: (the results, ``tasks``, ``cluster_cpus``, ``nodes`` (ids of the nodes that
        ran tasks) and ``ray_start_s``).
    """
    t0 = time.time()
    with ray_session(address) as ray:
        started = time.time() - t0
        remote = ray.remote(num_cpus=1)(_call_on_node)
        sent: dict[int, Any] = {}

        def ref(arg: Any) -> Any:
            if arg is None or isinstance(arg, (str, int, float, bool)):
                return arg
            if id(arg) not in sent:
                sent[id(arg)] = ray.put(arg)
            return sent[id(arg)]

        order = range(len(calls)) if cost is None else sorted(range(len(calls)), key=lambda k: -cost[k])
        index = {remote.remote(fn, *(ref(a) for a in calls[k])): k for k in order}
        refs = list(index)
        results: list[Any] = [None] * len(refs)
        nodes: set[str] = set()
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for r in done:
                    try:
                        value, node = ray.get(r)
                    except ray.exceptions.RayTaskError as exc:
                        if isinstance(exc.cause, TaskSetupError):
                            raise TaskSetupError(str(exc.cause)) from None
                        raise
                    results[index[r]] = value
                    nodes.add(node)
                    if on_done is not None:
                        on_done(len(refs) - len(pending))
        finally:
            for r in pending:
                ray.cancel(r)
        cpus = ray.cluster_resources().get("CPU", 0.0)
    info = {
        "tasks": len(refs),
        "cluster_cpus": int(cpus) if float(cpus).is_integer() else cpus,
        "nodes": sorted(nodes),
        "ray_start_s": round(started, 2),
    }
    return results, info


def check_ray_flags(ray: bool, address: str | None) -> None:
    """Refuse ``--address`` without ``--ray``.

    :param ray: ``--ray`` given.
    :param address: ``--address``.
    """
    if address is not None and not ray:
        raise ValueError(f"--address {address} needs --ray: it names the Ray cluster to run the tasks on")


def _merge(parts: list[Episodes | str], failure_modes: bool) -> tuple[dict[str, Any], list[np.ndarray]]:
    """The metrics and paths of a (policy, suite) from its chunks, in order: skipped with the
    reason of the first chunk that failed (or of the scoring)."""
    for part in parts:
        if isinstance(part, str):
            return {"skipped": part}, []
    try:
        ep = concat_episodes(parts)  # type: ignore[arg-type]
        return score(ep, failure_modes), ep.paths
    except Exception as exc:  # noqa: BLE001 - as a failing chunk
        return {"skipped": f"{type(exc).__name__}: {exc}"}, []


def execute_benchmark(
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
    **env_kwargs: Any,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`run_benchmark`, also returning how the run executed (``OUT/run_info.json``).

    :param policies: policy names / checkpoint paths (see :func:`make_policy`) or policies.
    :param episodes: random starts per random suite.
    :param seed: suite seed (and the random policy's seed).
    :param out: output directory, or None to write nothing.
    :param suites: the scenarios of the suite.
    :param plots: write the PNG figures.
    :param progress: show a progress bar (tqdm).
    :param failure_modes: count how each robot's episode ended (``end_modes``).
    :param chunk: episodes per batch (``None``: a suite in one batch); part of the result.
    :param ray: run each (policy, suite, chunk) as a Ray task.
    :param address: the Ray cluster (with ``ray``; default a local instance).
    :param env_kwargs: env options for every episode (default: the env defaults).
    :return: (the results, the run info).
    """
    t0 = time.time()
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"--chunk must be a positive integer (episodes per batch), got {chunk!r}")
    check_ray_flags(ray, address)
    tqdm = require("tqdm.auto", "rl", "the benchmark's progress bar").tqdm
    if ray:
        ray_module()  # the extra's error before any policy loads

    specs, configs = expand_configurations([p for p in policies if isinstance(p, str)])
    objects = [p for p in policies if not isinstance(p, str)]
    pols = [make_policy(p, seed=seed) for p in specs] + objects
    names = [p.name for p in pols]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique, got {names}; label checkpoints as NAME=PATH")
    chunks = {s: chunk_starts(suite_starts(s, episodes, seed), chunk) for s in suites}
    # the units, suite by suite, policy by policy, chunk by chunk; a chunk but the first records no path
    units = [(s, k, c) for s in suites for k in range(len(pols)) for c in range(len(chunks[s]))]
    parts: dict[tuple[str, int], list[Episodes | str]] = {(s, k): [] for s in suites for k in range(len(pols))}
    info: dict[str, Any] = {"execution": "ray" if ray else "serial", "address": address, "chunk": chunk}
    if ray:
        bar = tqdm(total=len(units), disable=not progress, unit="task", desc="benchmark")
        sent = [*specs, *objects]  # specs rebuilt in the workers, objects pickled
        calls = [(sent[k], seed, s, chunks[s][c], int(c == 0), env_kwargs) for s, k, c in units]
        cost = [chunks[s][c].shape[0] * chunks[s][c].shape[1] for s, _, c in units]  # robot-episodes
        done, ray_info = run_tasks(chunk_episodes, calls, address, on_done=lambda _: bar.update(1), cost=cost)
        for (s, k, _), got in zip(units, done, strict=True):
            parts[s, k].append(got)
        info.update(ray_info)
    else:
        limit = EnvConfig(**{k: v for k, v in env_kwargs.items() if k in ("time_limit", "dt")}).step_limit
        bar = tqdm(total=len(units) * limit, disable=not progress, unit="step", desc="benchmark")
        for s, k, c in units:
            bar.set_postfix_str(f"{s} / {names[k]}")
            before = bar.n
            if not parts[s, k] or not isinstance(parts[s, k][-1], str):  # none after a failed chunk
                parts[s, k].append(chunk_episodes(pols[k], seed, s, chunks[s][c], int(c == 0), env_kwargs, bar))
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
    }
    paths: dict[str, dict[str, list[np.ndarray]]] = {}
    for s in suites:
        results["suites"][s] = {"episodes": int(sum(c.shape[0] for c in chunks[s])), "policies": {}}
        paths[s] = {}
        for k, name in enumerate(names):
            m, p = _merge(parts[s, k], failure_modes)
            if "skipped" in m:
                tqdm.write(f"{name} skipped on {s}: {m['skipped']}")
            results["suites"][s]["policies"][name] = m
            paths[s][name] = p
    if configs:
        results["configurations"] = configs
        results["aggregates"] = aggregate_configurations(results, configs)
    info["wall_time_s"] = round(time.time() - t0, 1)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "benchmark.json").write_text(json.dumps(results, indent=2) + "\n")
        (out / "benchmark.md").write_text(markdown_table(results))
        (out / "run_info.json").write_text(json.dumps(info, indent=2) + "\n")
        if plots:
            plot_results(results, paths, out)
    return results, info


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
    **env_kwargs: Any,
) -> dict[str, Any]:
    """Evaluate every policy on every suite; write JSON, Markdown and plots to ``out``
    (and ``run_info.json``, see the module docstring).

    :param policies: policy names / checkpoint paths (see :func:`make_policy`) or policies.
    :param episodes: random starts per random suite.
    :param seed: suite seed (and the random policy's seed).
    :param out: output directory, or None to write nothing.
    :param suites: the scenarios of the suite.
    :param plots: write the PNG figures.
    :param progress: show a progress bar (tqdm).
    :param failure_modes: count how each robot's episode ended (``end_modes``).
    :param chunk: episodes per batch (``None``: a suite in one batch); part of the result.
    :param ray: run each (policy, suite, chunk) as a Ray task; the same result as serial.
    :param address: the Ray cluster (with ``ray``; default a local instance).
    :param env_kwargs: env options for every episode (default: the env defaults).
    :return: the results (also ``benchmark.json``).
    """
    return execute_benchmark(
        policies, episodes, seed, out, suites, plots, progress, failure_modes, chunk, ray, address, **env_kwargs
    )[0]


def _fmt(v: float | None, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def markdown_table(results: dict[str, Any]) -> str:
    """The Markdown table of a benchmark result (one row per suite and policy).

    :param results: the output of :func:`run_benchmark`.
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
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        metavar="N",
        help="run each suite's starts in chunks of N episodes, in order, scored together; part of the benchmark's "
        "definition (recorded in benchmark.json: the random policies draw per chunk), so compare runs of one chunk "
        "size only (default: each suite in one batch)",
    )
    p.add_argument(
        "--ray",
        action="store_true",
        help="run each (policy, suite, chunk) as a Ray task of one CPU ('ray' extra; a local instance unless "
        "--address): benchmark.json is identical to the serial run's with the same flags",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --ray: the running Ray cluster to use (auto, host:port of its head, or ray://host:10001)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark from parsed arguments and print the Markdown table.

    :param args: the parsed flags.
    """
    if args.episodes < 1:
        raise ValueError(f"--episodes must be positive, got {args.episodes}")
    kw = {} if args.time_limit is None else {"time_limit": args.time_limit}
    res, info = execute_benchmark(
        args.policies,
        episodes=args.episodes,
        seed=args.seed,
        out=args.out,
        suites=args.suites,
        plots=not args.no_plots,
        progress=not args.no_progress,
        failure_modes=args.failure_modes,
        chunk=args.chunk,
        ray=args.ray,
        address=args.address,
        **kw,
    )
    print(markdown_table(res), end="")
    where = f"ray, {info['cluster_cpus']} CPUs" if args.ray else "serial"
    print(f"wall time {info['wall_time_s']:.1f} s ({where}, {info['tasks']} tasks)")
    print(f"wrote {args.out}/benchmark.json, benchmark.md, run_info.json" + ("" if args.no_plots else " and plots"))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m baselines.benchmark``.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(prog="python -m baselines.benchmark", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    # run the importable module, not this __main__ copy: Ray pickles the task functions by reference
    from baselines import benchmark

    sys.exit(benchmark.main())
