"""Region-of-attraction maps: from which starts does a policy park (``mm-envs roa``)?

    mm-envs roa random1 --grid 64 --headings 8 --out runs/roa_random1
    mm-envs roa scenario1 --robot mm2 --policy lyapunov --out runs/roa_s1_mm2
    mm-envs roa random1 --policy baselines/checkpoints/sac_residual_wrapped_random1.zip --compare lyapunov

The paper leaves the region of attraction of its controller as future work; this maps
it on a grid. For each cell of an N x N grid over the workspace (the cell's centre is
the chosen robot's platform centre) and each of K headings th1 = -pi + 2 pi k / K, the
chosen robot starts at rest with its arm at the scenario's start angles (th2, th3); the
other robots start at the scenario's start. Starts outside D(L) (a body inside a wall,
an obstacle, a bay line, ...) are marked ``infeasible`` and not run. Every other start
runs as one episode of the benchmark's batched rollout (:func:`mm_envs.eval.rollout.run_episodes`,
the env's own episode ends, default options: 60 s, parked robots frozen, a violation ends
the episode), and the chosen robot's ending is classified (:data:`OUTCOMES`):

* ``parked`` (with its time to park), then the failure modes of
  :func:`mm_envs.core.parking.end_modes`: ``behind a bay wall``, ``past a bay wall's end``, ``at target, posture
  off``, ``heading wound``, ``blocked by another robot``, ``timeout`` (its "elsewhere":
  stopped or still moving at the time limit), ``violation:<family>``;
* ``ended by another robot``: another robot's violation ended the episode first.

The feasible starts run in batches of ``--batch`` episodes (in grid order), each batch one
call of :func:`~mm_envs.eval.rollout.run_episodes`. With ``--ray`` (the ``ray`` extra) every
batch is one Ray task of one CPU, on a local instance or on the running cluster at
``--address ADDR`` (which needs ``--ray``), through
:func:`baselines.distributed.run_tasks`; each task classifies its batch as the serial loop
does (:func:`roa_batch`), so the maps are identical to the serial run's with the same
flags, the batch included (``--batch`` keeps its default of 8192 with ``--ray``: the batch
is part of a map's definition, as the benchmark's chunk is, since a random policy is
re-seeded per batch and a network may round differently on another batch size). A
policy given by name or path is rebuilt in each task, so a checkpoint path must exist on
every node (as for the benchmark, :mod:`baselines.benchmark`).

Writes ``OUT/roa.npz`` (``outcome`` (K, N, N) codes into :data:`OUTCOMES`, -1 infeasible;
``park_time`` (K, N, N) [s], NaN where not parked; ``x``, ``y``, ``headings``), ``OUT/roa.json``
(settings, counts per outcome, the share of feasible starts parked: identical between
serial and ``--ray`` runs), ``OUT/run_info.json`` (how the run executed, as the
benchmark's: ``execution``, ``address``, ``batch``, ``tasks``, ``cluster_cpus``, ``nodes``,
``ray_start_s``, ``wall_time_s``, and per policy its map's ``wall_time_s``, ``episodes_per_s`` and ``tasks``)
and ``OUT/roa.png`` (one panel per heading and the fraction of headings parked per cell).
``--compare B`` also runs policy B on the same starts and draws ``OUT/roa_vs.png``: per cell
the fraction of headings parked by the policy minus that of B, and counts the starts gained
and lost.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import mm_envs
from baselines.distributed import check_ray_flags, ray_session, run_tasks, task_policy
from baselines.policies import make_policy
from baselines.rundir import prepare_out
from mm_envs._io import atomic_path, write_text
from mm_envs.core._extras import require
from mm_envs.core.generate import bundled_families, family_of
from mm_envs.core.layout import VIOLATIONS
from mm_envs.envs.lifecycle import agent_ids
from mm_envs.eval.policy import Policy
from mm_envs.eval.rollout import episode_end_modes, run_episodes
from mm_envs.scenario import platform_center_to_end_effector, scenario_to_toml
from mm_envs.viz.plotting import draw_workspace

__all__ = ["OUTCOMES", "RoaMap", "describe_outcomes", "roa_batch", "roa_map", "roa_starts"]

OUTCOMES: tuple[str, ...] = (
    "parked",
    "behind a bay wall",
    "past a bay wall's end",
    "at target, posture off",
    "heading wound",
    "blocked by another robot",
    "timeout",
    "ended by another robot",
    *(f"violation:{f}" for f in VIOLATIONS),
)
_CODE = {name: k for k, name in enumerate(OUTCOMES)}
_CODE["elsewhere"] = _CODE["timeout"]
INFEASIBLE = -1
# the most starts one map may hold (grid x grid x headings): larger maps are refused before any work
MAX_STARTS = 1 << 20
# what a run writes into --out (roa.npz marks a run)
ARTEFACTS = ("roa.npz", "roa.json", "run_info.json", "roa.png", "roa_vs.png", "roa_vs_policy.png", "layout.toml")


def roa_starts(
    scenario: Any, robot: int, grid: int, headings: int
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The grid of starts: (K, N, N, n, 9) states, a (K, N, N) mask of those inside D(L), and the axes.

    :param scenario: the loaded scenario.
    :param robot: the index of the robot whose start varies.
    :param grid: N, cells per side.
    :param headings: K, headings per cell.
    """
    sc = scenario
    W, H = sc.workspace.width, sc.workspace.height
    xs = (np.arange(grid) + 0.5) * W / grid
    ys = (np.arange(grid) + 0.5) * H / grid
    th = -math.pi + 2.0 * math.pi * np.arange(headings) / headings
    base = sc.initial_state()
    states = np.broadcast_to(base, (headings, grid, grid, *base.shape)).copy()
    K, Y, X = np.meshgrid(th, ys, xs, indexing="ij")  # (K, N, N): row = y, column = x
    angles = np.stack([K, np.full_like(K, base[robot, 3]), np.full_like(K, base[robot, 4])], axis=-1)
    centers = np.stack([X, Y], axis=-1)
    ee = platform_center_to_end_effector(centers, angles, sc.robot)
    states[..., robot, 0:2] = ee
    states[..., robot, 2:5] = angles
    states[..., robot, 5:9] = 0.0  # at rest
    flat = states.reshape(-1, *base.shape)
    feasible = np.ones(flat.shape[0], dtype=np.bool_)
    for values in mm_envs.avoidance(sc, flat).values():
        feasible &= (values.reshape(flat.shape[0], -1) > 0.0).all(axis=1)
    return states, feasible.reshape(headings, grid, grid), {"x": xs, "y": ys, "headings": th}


class RoaMap:
    """One policy's map: outcome codes and park times on the grid (see the module docstring).

    :ivar outcome: (K, N, N) codes into :data:`OUTCOMES` (-1: infeasible start).
    :ivar park_time: (K, N, N) [s], NaN where the robot did not park.
    :ivar axes: ``x``, ``y`` (cell centres [m]) and ``headings`` [rad].
    :ivar wall_time_s: time of the rollouts.
    :ivar execution: how the map ran: ``execution`` (serial or ray), ``batch``, ``tasks``,
        and with Ray ``cluster_cpus``, ``nodes`` and ``ray_start_s``
        (:func:`baselines.distributed.run_tasks`).
    """

    def __init__(
        self,
        outcome: np.ndarray,
        park_time: np.ndarray,
        axes: dict[str, np.ndarray],
        wall: float,
        execution: dict[str, Any] | None = None,
    ) -> None:
        self.outcome = outcome
        self.park_time = park_time
        self.axes = axes
        self.wall_time_s = wall
        self.execution = execution or {}

    @property
    def feasible(self) -> np.ndarray:
        return self.outcome != INFEASIBLE

    def parked_fraction(self) -> np.ndarray:
        """(N, N): the fraction of a cell's feasible headings parked (NaN: none feasible)."""
        feas = self.feasible.sum(axis=0)
        parked = (self.outcome == _CODE["parked"]).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(feas > 0, parked / np.maximum(feas, 1), np.nan)

    def counts(self) -> dict[str, int]:
        """Starts per outcome (and ``infeasible``)."""
        out = {name: int((self.outcome == k).sum()) for k, name in enumerate(OUTCOMES)}
        out["infeasible"] = int((self.outcome == INFEASIBLE).sum())
        return out


def roa_batch(
    policy: str | Policy, seed: int, scenario: str, starts: np.ndarray, robot: int, env_kwargs: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """One batch of a map, serial or a Ray task: the chosen robot's outcome code
    (:data:`OUTCOMES`) and park time [s] (NaN: not parked) from each start.

    :param policy: the policy or its spec (:func:`baselines.distributed.task_policy`).
    :param seed: seed of the random policies.
    :param scenario: bundled scenario name.
    :param starts: the batch's start states (B, n, 9).
    :param robot: index of the robot whose start varies.
    :param env_kwargs: env options.
    """
    ep = run_episodes(task_policy(policy, seed), scenario, starts, record=0, **env_kwargs)
    modes = episode_end_modes(ep)
    others = np.delete(ep.violation, robot, axis=1)
    outcome = np.empty(starts.shape[0], dtype=np.int16)
    for j in range(starts.shape[0]):
        mode = modes[j][robot]
        if mode.startswith("violation:"):
            outcome[j] = _CODE[mode]
        elif mode != "parked" and (others[j] >= 0).any():
            outcome[j] = _CODE["ended by another robot"]
        else:
            outcome[j] = _CODE[mode]
    parked = ep.is_success[:, robot]
    park_time = np.where(parked, ep.park_step[:, robot] * ep.config.dt, np.nan)
    return outcome, park_time


def roa_map(
    scenario: str,
    policy: str | Policy,
    robot: int = 0,
    grid: int = 64,
    headings: int = 8,
    batch: int = 8192,
    progress: bool = False,
    ray: bool = False,
    address: str | None = None,
    **env_kwargs: Any,
) -> RoaMap:
    """The region-of-attraction map of ``policy`` (see the module docstring).

    :param scenario: bundled scenario name.
    :param policy: the policy, or its spec (:func:`~baselines.policies.make_policy`, seed 0).
    :param robot: index of the robot whose start varies.
    :param grid: N, cells per side.
    :param headings: K, headings per cell.
    :param batch: episodes stepped together (one Ray task with ``ray``); part of the map's definition.
    :param progress: print a line per batch.
    :param ray: run each batch as a Ray task (the same map as serial).
    :param address: the Ray cluster (with ``ray``; default this process's instance, else a local one).
    :param env_kwargs: env options (default: the env's).
    """
    check_ray_flags(ray, address)
    sc = mm_envs.load_scenario(scenario)
    if not 0 <= robot < sc.n_robots:
        raise ValueError(f"robot must be in [0, {sc.n_robots - 1}] for {scenario}, got {robot}")
    for name, v in (("grid", grid), ("headings", headings), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    pol = make_policy(policy)  # a spec is checked (and named) here, rebuilt in each task
    states, feasible, axes = roa_starts(sc, robot, grid, headings)
    flat = states.reshape(-1, sc.n_robots, 9)
    todo = np.flatnonzero(feasible.ravel())
    outcome = np.full(flat.shape[0], INFEASIBLE, dtype=np.int16)
    park_time = np.full(flat.shape[0], np.nan)
    batches = [todo[b0 : b0 + batch] for b0 in range(0, todo.size, batch)]
    t0 = time.time()

    def report(done: int) -> None:
        if progress:
            starts = min(done * batch, todo.size)  # with Ray, the batches finished
            print(f"roa {pol.name}: {starts}/{todo.size} starts, {time.time() - t0:.1f} s", file=sys.stderr, flush=True)

    execution: dict[str, Any] = {"execution": "ray" if ray else "serial", "batch": batch}
    if ray:
        calls = [(policy, 0, scenario, flat[idx], robot, env_kwargs) for idx in batches]
        results, info = run_tasks(roa_batch, calls, address, on_done=report)
        execution.update(info)
    else:
        results = []
        for k, idx in enumerate(batches):
            results.append(roa_batch(pol, 0, scenario, flat[idx], robot, env_kwargs))
            report(k + 1)
        execution["tasks"] = len(batches)
    for idx, (codes, times) in zip(batches, results, strict=True):
        outcome[idx] = codes
        park_time[idx] = times
    shape = (headings, grid, grid)
    return RoaMap(outcome.reshape(shape), park_time.reshape(shape), axes, time.time() - t0, execution)


def _summary(m: RoaMap, policy: Policy) -> dict[str, Any]:
    counts = m.counts()
    feasible = int(m.feasible.sum())
    pt = m.park_time[np.isfinite(m.park_time)]
    return {
        "policy": policy.name,
        "counts": counts,
        "feasible_starts": feasible,
        "parked_share": counts["parked"] / max(feasible, 1),
        "median_time_to_park_s": float(np.median(pt)) if pt.size else None,
    }


def describe_outcomes(summary: dict[str, Any]) -> str:
    """One line of a map's summary (``roa.json``'s ``counts``): the share of the feasible starts
    that park, then every other outcome by its share, largest first.

    :param summary: a policy's entry of ``roa.json`` (``counts``, ``feasible_starts``,
        ``median_time_to_park_s``).
    """
    feasible = max(summary["feasible_starts"], 1)
    counts = {k: v for k, v in summary["counts"].items() if k != "infeasible" and v}
    parked = counts.pop("parked", 0)
    median = summary["median_time_to_park_s"]
    head = f"parks {parked / feasible:.0%} of {summary['feasible_starts']:,} starts inside D(L)"
    head += f" (median {median:.1f} s)" if median is not None else ""
    rest = ", ".join(f"{k} {v / feasible:.0%}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
    return head + (f"; {rest}" if rest else "")


def _timing(m: RoaMap) -> dict[str, Any]:
    """A map's entry of ``run_info.json``: its wall time, episodes per second and tasks."""
    feasible = int(m.feasible.sum())
    return {
        "wall_time_s": round(m.wall_time_s, 2),
        "episodes_per_s": round(feasible / max(m.wall_time_s, 1e-9), 1),
        "tasks": m.execution.get("tasks"),
    }


def _colors() -> dict[str, Any]:
    plt = require("matplotlib.pyplot", "plot", "ROA maps")
    tab = plt.get_cmap("tab20").colors
    base = {
        "parked": (0.17, 0.63, 0.17),
        "behind a bay wall": (0.84, 0.15, 0.16),
        "past a bay wall's end": (0.94, 0.5, 0.75),
        "at target, posture off": (1.0, 0.73, 0.47),
        "heading wound": (0.58, 0.4, 0.74),
        "blocked by another robot": (0.55, 0.34, 0.29),
        "timeout": (0.5, 0.5, 0.5),
        "ended by another robot": (0.74, 0.74, 0.13),
    }
    for k, f in enumerate(VIOLATIONS):
        base[f"violation:{f}"] = tab[(2 * k + 1) % len(tab)]
    return base


def plot_map(m: RoaMap, scenario: str, robot: int, title: str, path: Path) -> Path:
    """One panel per heading (outcome colours) and the fraction of headings parked per cell."""
    matplotlib = require("matplotlib", "plot", "ROA maps")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    sc = mm_envs.load_scenario(scenario)
    colors = _colors()
    cmap = ListedColormap([(1.0, 1.0, 1.0), *(colors[o] for o in OUTCOMES)])
    K = m.outcome.shape[0]
    cols = min(5, K + 1)
    rows = math.ceil((K + 1) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols, 2.9 * rows + 0.8), dpi=100, squeeze=False)
    ext = (0, sc.workspace.width, 0, sc.workspace.height)
    for k, ax in enumerate(axes.ravel()):
        if k > K:
            ax.set_axis_off()
            continue
        if k < K:
            ax.imshow(m.outcome[k] + 1, origin="lower", extent=ext, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) + 0.5,
                      interpolation="nearest")  # fmt: skip
            ax.set_title(f"th1 = {math.degrees(m.axes['headings'][k]):.0f} deg", fontsize=8)
        else:
            im = ax.imshow(m.parked_fraction(), origin="lower", extent=ext, cmap="Greens", vmin=0, vmax=1)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04).ax.tick_params(labelsize=6)
            ax.set_title("fraction of headings parked", fontsize=8)
        draw_workspace(ax, sc)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("")
        ax.set_ylabel("")
    present = [o for o in OUTCOMES if (m.outcome == _CODE[o]).any()]
    handles = [Patch(color=colors[o], label=o) for o in present] + [
        Patch(facecolor="white", edgecolor="0.5", label="infeasible")
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(5, len(handles)), fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path


def plot_difference(a: RoaMap, b: RoaMap, scenario: str, names: tuple[str, str], path: Path) -> Path:
    """Per cell: fraction of headings parked by ``a`` minus that of ``b``."""
    matplotlib = require("matplotlib", "plot", "ROA maps")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = mm_envs.load_scenario(scenario)
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
    d = a.parked_fraction() - b.parked_fraction()
    im = ax.imshow(d, origin="lower", extent=(0, sc.workspace.width, 0, sc.workspace.height), cmap="RdBu",
                   vmin=-1, vmax=1, interpolation="nearest")  # fmt: skip
    draw_workspace(ax, sc)
    fig.colorbar(im, ax=ax, label=f"parked share: {names[0]} - {names[1]}")
    pa = a.outcome == _CODE["parked"]
    pb = b.outcome == _CODE["parked"]
    ax.set_title(
        f"{names[0]}\nvs {names[1]}: parks {int((pa & ~pb).sum())} more starts, {int((pb & ~pa).sum())} fewer",
        fontsize=8,
    )
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path


def _robot_index(scenario: Any, robot: str | None, label: str | None = None) -> int:
    sc = mm_envs.load_scenario(scenario)
    scenario = scenario if label is None else label
    if robot is None:
        return 0
    names = [r.name for r in sc.robots]
    if robot in names:
        return names.index(robot)
    if robot.isdigit() and int(robot) < len(names):
        return int(robot)
    agents = agent_ids(len(names))  # the envs' agent ids of the same robots
    if robot in agents:
        return agents.index(robot)
    raise ValueError(
        f"--robot {robot}: {scenario} has the robots {names} (agents {agents}, or an index 0-{len(names) - 1})"
    )


def run(args: argparse.Namespace) -> int:
    """``mm-envs roa`` from parsed flags.

    :param args: the parsed flags.
    """
    t0 = time.time()
    check_ray_flags(args.ray, args.address)
    starts = args.grid * args.grid * args.headings
    if starts > MAX_STARTS:
        raise ValueError(
            f"--grid {args.grid} --headings {args.headings}: {starts:,} starts; at most {MAX_STARTS:,} "
            f"(at some 180 episodes/s on one core, {MAX_STARTS / 180 / 3600:.1f} hours)"
        )
    # a layout family: the layout of --layout-seed, mapped as a scenario file in the run (layout.toml)
    family = family_of(args.scenario)
    layout_seed = getattr(args, "layout_seed", None)
    if layout_seed is not None and family is None:
        raise ValueError(
            f"--layout-seed {layout_seed}: {args.scenario!r} is not a layout family (one of {bundled_families()} "
            "or a family file)"
        )
    if family is not None and layout_seed is None:
        raise ValueError(f"{args.scenario!r} is a layout family: choose the layout to map with --layout-seed N")
    layout = None if family is None else family.scenario(layout_seed)
    label = args.scenario if layout is None else f"{args.scenario} layout {layout_seed}"
    robot = _robot_index(args.scenario if layout is None else layout, args.robot, label)
    out = prepare_out(args.out, ARTEFACTS, args.overwrite, "a region-of-attraction map")
    scenario = args.scenario
    if layout is not None:
        scenario = str(out / "layout.toml")
        write_text(Path(scenario), scenario_to_toml(layout))
    specs = [args.policy] + ([args.vs] if args.vs else [])
    pols = [make_policy(s) for s in specs]
    if len(pols) == 2 and pols[0].name == pols[1].name:
        raise ValueError(f"--policy and --compare are the same policy {pols[0].name!r}; label one NAME=SPEC")
    ray_start = 0.0
    with contextlib.ExitStack() as stack:
        if args.ray:  # one Ray session for every map
            t_ray = time.time()
            stack.enter_context(ray_session(args.address))
            ray_start = time.time() - t_ray
        maps = [
            roa_map(
                scenario,
                s if args.ray else p,  # with Ray the spec, rebuilt in each task
                robot,
                args.grid,
                args.headings,
                args.batch,
                progress=True,
                ray=args.ray,
                address=args.address,
            )
            for s, p in zip(specs, pols, strict=True)
        ]
    m = maps[0]
    arrays = {"outcome": m.outcome, "park_time": m.park_time, **m.axes}
    if args.vs:
        arrays.update(vs_outcome=maps[1].outcome, vs_park_time=maps[1].park_time)
    with atomic_path(out / "roa.npz") as tmp:
        np.savez_compressed(tmp, outcomes=np.array(OUTCOMES), **arrays)
    sc = mm_envs.load_scenario(scenario)
    info: dict[str, Any] = {
        "scenario": args.scenario,
        **({} if layout is None else {"layout_seed": layout_seed}),
        "robot": sc.robots[robot].name,
        "grid": args.grid,
        "headings": args.headings,
        "outcomes": list(OUTCOMES),
        **_summary(m, pols[0]),
    }
    if args.vs:
        b = maps[1]
        pa, pb = m.outcome == _CODE["parked"], b.outcome == _CODE["parked"]
        info["vs"] = {**_summary(b, pols[1]), "gained": int((pa & ~pb).sum()), "lost": int((pb & ~pa).sum())}
    write_text(out / "roa.json", json.dumps(info, indent=2) + "\n")
    run_info: dict[str, Any] = {
        "execution": "ray" if args.ray else "serial",
        "address": args.address,
        "batch": args.batch,
        "tasks": sum(mp.execution["tasks"] for mp in maps),
        "cluster_cpus": m.execution.get("cluster_cpus"),
        "nodes": sorted({n for mp in maps for n in mp.execution.get("nodes", [])}) if args.ray else None,
        "ray_start_s": round(ray_start, 2) if args.ray else None,
        "wall_time_s": round(time.time() - t0, 1),
        "policies": {p.name: _timing(mp) for p, mp in zip(pols, maps, strict=True)},
    }
    write_text(out / "run_info.json", json.dumps(run_info, indent=2) + "\n")
    if not args.no_plots:
        title = f"{label}, robot {sc.robots[robot].name}, {pols[0].name}: parked {info['parked_share']:.0%} of feasible starts"
        plot_map(m, scenario, robot, title, out / "roa.png")
        if args.vs:
            plot_map(
                maps[1],
                scenario,
                robot,
                title.replace(pols[0].name, pols[1].name).split(":")[0],
                out / "roa_vs_policy.png",
            )
            plot_difference(m, maps[1], scenario, (pols[0].name, pols[1].name), out / "roa_vs.png")
    # the figures in words (roa.json holds them all)
    print(f"{label}, robot {info['robot']}: {args.grid} x {args.grid} x {args.headings} starts")
    summaries = [info, *([info["vs"]] if args.vs else [])]
    for p, mp, s in zip(pols, maps, summaries, strict=True):
        t = _timing(mp)
        print(f"{p.name}: {describe_outcomes(s)}")
        print(f"  {t['wall_time_s']:.1f} s of rollouts, {t['episodes_per_s']:.0f} episodes/s, {t['tasks']} batches")
    if args.vs:
        print(
            f"{pols[0].name} parks {info['vs']['gained']:,} starts {pols[1].name} does not, and loses {info['vs']['lost']:,}"
        )
    where = f"ray, {run_info['cluster_cpus']} CPUs" if args.ray else "serial"
    print(f"wall time {run_info['wall_time_s']:.1f} s ({where})")
    print(f"wrote {out}/roa.npz, roa.json, run_info.json" + ("" if args.no_plots else " and the maps"))
    return 0
