"""Figures of benchmark results that stay readable for any number of policies.

* :func:`success_figure`: one panel per suite, one horizontal bar per policy (episode
  success with its 95% interval), a diamond at the share of robots parked; the policies
  are named on the y axis, so no legend covers anything;
* :func:`trajectory_grid`: example end-effector paths of one suite, one panel per policy,
  in a grid of at most four columns;
* :func:`learning_curves`: validation success against training steps of several runs
  (``evaluations.json``), one line per run, seeds of a configuration in one colour.

matplotlib is imported when a figure is drawn (the ``plot`` extra).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs._io import atomic_path
from mm_envs.core._extras import require
from mm_envs.eval.suites import suite_scenario
from mm_envs.viz.plotting import draw_workspace, robot_color

__all__ = ["learning_curves", "performance_profiles", "policy_colors", "success_figure", "trajectory_grid"]


def _pyplot() -> Any:
    matplotlib = require("matplotlib", "plot", "the benchmark's plots (or pass --no-plots)")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def policy_colors(names: Sequence[str]) -> dict[str, Any]:
    """A distinct colour per name (tab10, then tab20b and tab20c: 50 colours before any repeats).

    :param names: the policy names, in order.
    """
    plt = _pyplot()
    cmap = [*plt.get_cmap("tab10").colors, *plt.get_cmap("tab20b").colors, *plt.get_cmap("tab20c").colors]
    return {n: cmap[k % len(cmap)] for k, n in enumerate(names)}


def success_figure(table: dict[str, dict[str, dict[str, Any]]], path: str | Path, title: str | None = None) -> Path:
    """Episode success with 95% intervals and robots parked, per suite and policy.

    :param table: suite -> policy -> metrics (``success_rate``, ``success_ci``,
        ``robots_parked``; a ``skipped`` entry is drawn as "skipped").
    :param path: the PNG to write.
    :param title: the figure's title.
    """
    plt = _pyplot()
    suites = list(table)
    names: list[str] = []
    for s in suites:
        names += [n for n in table[s] if n not in names]
    colors = policy_colors(names)
    height = 1.2 + 0.28 * len(names)
    fig, axes = plt.subplots(
        1, len(suites), figsize=(2.6 * len(suites) + 2.2, height), dpi=110, sharey=True, squeeze=False
    )
    y = np.arange(len(names))[::-1]
    for ax, s in zip(axes[0], suites, strict=True):
        for yi, n in zip(y, names, strict=True):
            m = table[s].get(n)
            if m is None or "skipped" in m:
                ax.text(0.02, yi, "skipped" if m is not None else "-", va="center", fontsize=7, color="0.4")
                continue
            r = m["success_rate"]
            lo, hi = m["success_ci"]
            ax.barh(yi, r, 0.7, color=colors[n])
            ax.errorbar(r, yi, xerr=[[max(r - lo, 0.0)], [max(hi - r, 0.0)]], fmt="none", ecolor="k", lw=0.8)
            ax.plot(m["robots_parked"], yi, "D", ms=4, mfc="white", mec="k", mew=0.8)
        ax.set_xlim(0, 1.02)
        ax.set_title(s, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(axis="x", lw=0.3)
        ax.set_xlabel("success (95% CI); \u25c7 robots parked", fontsize=7)
    axes[0][0].set_yticks(y, names, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return p


def trajectory_grid(
    suite: str,
    paths: dict[str, list[np.ndarray]],
    labels: dict[str, str],
    path: str | Path,
    columns: int = 4,
    robots: Sequence[int | str] | None = None,
    layout_seed: int | None = None,
) -> Path:
    """The first recorded episode of each policy on one suite, in a grid.

    :param suite: the suite's scenario (``random2[mm2]``: a subset of its robots).
    :param paths: policy -> list of (T, n, 2) end-effector paths (empty: skipped).
    :param labels: policy -> the label shown after its name (the drawn episode's outcome).
    :param path: the PNG to write.
    :param columns: panels per row.
    :param robots: the env option ``robots`` the suite ran with (None: the suite's).
    :param layout_seed: a layout family's suite: the layout of the drawn episode.
    """
    plt = _pyplot()
    sc = suite_scenario(suite, robots, layout_seed)
    names = list(paths)
    cols = max(1, min(columns, len(names)))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.0 * rows), dpi=100, squeeze=False)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(names):
            ax.set_axis_off()
            continue
        name = names[k]
        draw_workspace(ax, sc)
        for traj in paths[name][:1]:
            for i in range(traj.shape[1]):
                ax.plot(traj[:, i, 0], traj[:, i, 1], color=robot_color(i), lw=1.2)
                ax.plot(traj[0, i, 0], traj[0, i, 1], "o", color=robot_color(i), ms=3)
        ax.set_title(f"{name} ({labels.get(name, '')})", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle(f"{suite}: first episode of each policy", fontsize=9)
    fig.tight_layout()
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return p


def learning_curves(
    runs: dict[str, list[dict[str, Any]]],
    path: str | Path,
    key: str = "success_rate",
    training: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> Path:
    """Validation figures against agent steps of several runs, one line per run; runs whose
    labels share the part before ``[`` (``NAME[k]``: seeds of one configuration) share a colour.

    :param runs: run label -> its evaluations (``timesteps`` and ``key``; optional
        ``per_scenario`` -> scenario -> figures, drawn as extra panels).
    :param path: the PNG to write.
    :param key: the figure plotted (``success_rate`` or ``robots_parked``).
    :param training: run label -> (agent steps, share of robots parked in the training
        episodes), drawn as a last panel.
    """
    plt = _pyplot()
    groups = list(dict.fromkeys(label.split("[")[0] for label in runs))
    colors = policy_colors(groups)
    scenarios: list[str] = []
    for evs in runs.values():
        for e in evs:
            scenarios += [s for s in e.get("per_scenario", {}) if s not in scenarios]
    panels = ["all", *scenarios] if scenarios else ["all"]
    if training:
        panels.append("training")
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.0), dpi=110, squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        if panel == "training":
            for label, (steps, vals) in (training or {}).items():
                ax.plot(steps / 1e6, vals, lw=0.8, color=colors[label.split("[")[0]], label=label)
            ax.set_title("training episodes: robots parked (sampled actions)", fontsize=9)
            ax.set_xlabel("agent steps [M]", fontsize=8)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(lw=0.3)
            ax.tick_params(labelsize=7)
            continue
        for label, evs in runs.items():
            steps = [e["timesteps"] for e in evs]
            if panel == "all":
                vals = [e[key] for e in evs]
            else:
                vals = [e.get("per_scenario", {}).get(panel, {}).get(key, np.nan) for e in evs]
            ax.plot(np.asarray(steps) / 1e6, vals, "-o", ms=2.5, lw=1.0, color=colors[label.split("[")[0]], label=label)
        ax.set_title("mean over scenarios" if panel == "all" and scenarios else panel, fontsize=9)
        ax.set_xlabel("agent steps [M]", fontsize=8)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(lw=0.3)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel(f"validation {key.replace('_', ' ')}", fontsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(6, len(labels)), fontsize=7, bbox_to_anchor=(0.5, 0.0))
    fig.tight_layout()
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, bbox_inches="tight")
    plt.close(fig)
    return p


def performance_profiles(aggregates: dict[str, Any], path: str | Path) -> Path:
    """The performance profile of each configuration (:mod:`baselines.aggregate`): the
    fraction of its (run, suite) success rates above each threshold tau.

    :param aggregates: the ``aggregates`` of a benchmark result.
    :param path: the PNG to write.
    """
    plt = _pyplot()
    colors = policy_colors(list(aggregates))
    fig, ax = plt.subplots(figsize=(4.6, 3.2), dpi=110)
    for name, e in aggregates.items():
        prof = e.get("performance_profile")
        if prof:
            ax.step(prof["tau"], prof["fraction"], where="post", color=colors[name], label=f"{name} ({e['runs']} runs)")
    ax.set_xlabel("success rate tau", fontsize=8)
    ax.set_ylabel("fraction of (run, suite) with success > tau", fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.grid(lw=0.3)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7)
    fig.tight_layout()
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return p
