"""Figures of a closed-loop run: workspace and 2MM snapshots, L, controls, angles.

matplotlib is an optional extra (``pip install mm-envs[plot]``) and is imported inside
the functions only, so ``import mm_envs`` never pays for it. The figures are built with
the object-oriented API (:class:`matplotlib.figure.Figure` on an Agg canvas), never with
``pyplot``: that is headless-safe on any machine and leaves the user's global backend
alone.

Drawing conventions (docs/model.md, state): a state row is
``(x, y, th1, th2, th3, v, w1, w2, w3)`` with ``(x, y)`` the end-effector. The platform
is a rectangle ``l0 x b0`` around the platform centre ``c1`` (2.2), heading ``th1``; Link 1
starts at the mid-front axle point ``c1 + (l0/2) a(th1)`` at angle ``th1 + th2``; Link 2
continues at angle ``th1 + th2 + th3`` and ends at the end-effector.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mm_envs._io import atomic_path
from mm_envs.core.kinematics import body_centers
from mm_envs.scenario import Scenario

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from mm_envs.core.simulate import Trajectory

__all__ = [
    "ROBOT_COLORS",
    "draw_scene",
    "draw_workspace",
    "plot_angles",
    "plot_controls",
    "plot_lyapunov",
    "plot_trajectory",
    "render_frame",
    "text_banner",
    "robot_color",
    "save_all",
    "scene_geometry",
    "snapshot_indices",
]

#: One colour per robot (matplotlib's tab10), cycled when there are more than ten robots.
ROBOT_COLORS: tuple[str, ...] = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)

_DPI = 120


def robot_color(i: int) -> str:
    """The colour of robot ``i`` (0-based).

    :param i: robot index.
    """
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


# --------------------------------------------------------------------------- geometry (numpy only)


def scene_geometry(scenario: Scenario, state: np.ndarray) -> dict[str, np.ndarray]:
    """The points that :func:`draw_scene` draws, for one state (n, 9).

    Returned keys (n robots): ``platform_center`` (n, 2), ``platform_corners`` (n, 4, 2),
    ``axle`` (n, 2) the mid-front axle point where Link 1 starts, ``elbow`` (n, 2) the joint
    between Link 1 and Link 2, ``tip`` (n, 2) the end of Link 2 (equal to the end-effector
    ``state[:, :2]``), ``centers`` (n, 3, 2) the protective circle centres and ``radii`` (3,).

    :param scenario: the scenario that gives the dimensions.
    :param state: one joint state, shape (n, 9).
    """
    x = _check_state(scenario, state)
    g = scenario.robot
    l0, b0 = g.platform_length, g.platform_width
    l1, l2 = g.link_lengths
    th1 = x[:, 2]
    thq = th1 + x[:, 3]
    tht = thq + x[:, 4]
    centers = body_centers(scenario, x)
    pc = centers[:, 0, :]
    a1 = np.stack([np.cos(th1), np.sin(th1)], axis=-1)
    n1 = np.stack([-np.sin(th1), np.cos(th1)], axis=-1)
    axle = pc + 0.5 * l0 * a1
    elbow = axle + l1 * np.stack([np.cos(thq), np.sin(thq)], axis=-1)
    tip = elbow + l2 * np.stack([np.cos(tht), np.sin(tht)], axis=-1)
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # along, across
    corners = pc[:, None, :] + 0.5 * (
        signs[None, :, 0:1] * l0 * a1[:, None, :] + signs[None, :, 1:2] * b0 * n1[:, None, :]
    )
    return {
        "platform_center": pc,
        "platform_corners": corners,
        "axle": axle,
        "elbow": elbow,
        "tip": tip,
        "centers": centers,
        "radii": np.array(g.protective_radii),
    }


def _check_state(scenario: Scenario, state: np.ndarray) -> np.ndarray:
    x = np.asarray(state, dtype=np.float64)
    if x.shape != (scenario.n_robots, 9):
        raise ValueError(
            f"state must have shape ({scenario.n_robots}, 9) for scenario {scenario.name!r}, got {x.shape}"
        )
    return x


def snapshot_indices(traj: Trajectory, count: int = 6) -> np.ndarray:
    """Sample indices of ``count`` snapshots, evenly spaced in time, first and last included.

    Once every robot has parked the picture no longer changes, so the snapshots are spread
    over the motion: from the start to the latest parking time (or to the end of the run if
    some robot never parks), and the last snapshot is the final sample.

    :param traj: the trajectory.
    :param count: number of snapshots (>= 2; fewer if the run has fewer samples).
    """
    m = traj.times.size
    if m == 1:
        return np.zeros(1, dtype=int)
    t0, t_end = float(traj.times[0]), float(traj.times[-1])
    t_span = _motion_end(traj)
    if t_span <= t0:
        t_span = t_end
    wanted = np.linspace(t0, t_span, max(2, count))
    idx = np.searchsorted(traj.times, wanted).clip(0, m - 1)
    idx[-1] = m - 1
    return np.unique(idx)


# --------------------------------------------------------------------------- drawing on an Axes


def draw_workspace(ax: Axes, scenario: Scenario) -> None:
    """Draw the workspace boundary, bay segments, fixed obstacles and targets; equal aspect.

    :param ax: the matplotlib Axes to draw on.
    :param scenario: the scenario whose workspace, obstacles, bays and targets are drawn.
    """
    from matplotlib.patches import Circle, Rectangle

    W, H = scenario.workspace.width, scenario.workspace.height
    ax.add_patch(Rectangle((0.0, 0.0), W, H, fill=False, edgecolor="black", linewidth=1.5, zorder=1))
    for o in scenario.obstacles:
        ax.add_patch(Circle(o.center, o.radius, facecolor="0.55", edgecolor="0.25", linewidth=1.0, zorder=1))
    for a1, b1, a2, b2 in scenario.extra_bay_lines:  # bay lines of no robot (left by Scenario.subset)
        ax.plot([a1, a2], [b1, b2], color="0.15", linewidth=2.5, solid_capstyle="round", zorder=2)
    for i, r in enumerate(scenario.robots):
        c = robot_color(i)
        for a1, b1, a2, b2 in r.bay:
            ax.plot([a1, a2], [b1, b2], color="0.15", linewidth=2.5, solid_capstyle="round", zorder=2)
        p = r.target.end_effector
        ax.add_patch(Circle(p, r.target.radius, fill=False, edgecolor=c, linewidth=1.2, zorder=5))
        ax.plot([p[0]], [p[1]], marker="x", color=c, markersize=6, markeredgewidth=1.5, zorder=5)
    pad = 0.02 * max(W, H)
    ax.set_xlim(-pad, W + pad)
    ax.set_ylim(-pad, H + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_scene(
    ax: Axes,
    scenario: Scenario,
    state: np.ndarray,
    *,
    alpha: float = 1.0,
    protective: bool = True,
    colors: Sequence[str] | None = None,
    fill: bool = True,
    joints: bool = True,
) -> list[Any]:
    """Draw one snapshot of every 2MM: platform rectangle, both links, protective circles.

    Returns the artists added, so that a caller can remove them to redraw a new state.

    :param ax: the matplotlib Axes to draw on.
    :param scenario: the scenario that gives the dimensions of the 2MMs.
    :param state: one joint state, shape (n, 9), rows ``(x, y, th1, th2, th3, v, w1, w2, w3)``
        with ``(x, y)`` the end-effector.
    :param alpha: opacity of this snapshot in (0, 1] (older snapshots fainter).
    :param protective: also draw the three protective circles of every 2MM (dashed).
    :param colors: one colour per robot; default :func:`robot_color`.
    :param fill: fill the platform rectangle (an outline only otherwise).
    :param joints: mark the joints (black dots) and the end-effector (open circle).
    """
    scene = _SceneArtists(ax, scenario, alpha=alpha, protective=protective, colors=colors, fill=fill, joints=joints)
    scene.update(scene_geometry(scenario, state))
    return scene.artists


class _SceneArtists:
    """The artists of one snapshot, created once and moved by :meth:`update` (fast redraws)."""

    def __init__(
        self,
        ax: Axes,
        scenario: Scenario,
        *,
        alpha: float,
        protective: bool,
        colors: Sequence[str] | None,
        fill: bool,
        joints: bool,
    ) -> None:
        from matplotlib.patches import Circle, Polygon

        n = scenario.n_robots
        radii = scenario.robot.protective_radii
        zero = np.zeros((4, 2))
        self.bodies, self.headings, self.chains, self.joints, self.tips = [], [], [], [], []
        self.circles: list[list[Any]] = []
        for i in range(n):
            c = colors[i % len(colors)] if colors else robot_color(i)
            face = _rgba(c, 0.35 * alpha) if fill else "none"
            self.bodies.append(
                ax.add_patch(
                    Polygon(zero, closed=True, facecolor=face, edgecolor=_rgba(c, alpha), linewidth=1.2, zorder=6)
                )
            )
            # heading mark: from the platform centre to the front axle point
            (h,) = ax.plot([], [], color=c, alpha=alpha, linewidth=0.8, zorder=6)
            (ch,) = ax.plot([], [], color=c, alpha=alpha, linewidth=2.4, solid_capstyle="round", zorder=7)
            self.headings.append(h)
            self.chains.append(ch)
            if joints:
                (j,) = ax.plot(
                    [], [], linestyle="none", marker="o", markersize=3.0, color="black", alpha=alpha, zorder=8
                )
                (tp,) = ax.plot(
                    [],
                    [],
                    linestyle="none",
                    marker="o",
                    markersize=4.0,
                    markerfacecolor="white",
                    markeredgecolor=c,
                    alpha=alpha,
                    zorder=8,
                )
                self.joints.append(j)
                self.tips.append(tp)
            if protective:
                self.circles.append(
                    [
                        ax.add_patch(
                            Circle(
                                (0.0, 0.0),
                                radii[m],
                                fill=False,
                                edgecolor=c,
                                linestyle=(0, (2, 2)),
                                linewidth=0.7,
                                alpha=0.8 * alpha,
                                zorder=4,
                            )
                        )
                        for m in range(3)
                    ]
                )
        self.artists: list[Any] = [
            *self.bodies,
            *self.headings,
            *self.chains,
            *self.joints,
            *self.tips,
            *(c for row in self.circles for c in row),
        ]

    def robot_artists(self, i: int) -> list[Any]:
        """The artists of robot ``i``."""
        out = [self.bodies[i], self.headings[i], self.chains[i]]
        if self.joints:
            out += [self.joints[i], self.tips[i]]
        return out + (list(self.circles[i]) if self.circles else [])

    def update(self, geo: dict[str, np.ndarray]) -> None:
        """Move every artist to the snapshot ``geo`` (from :func:`scene_geometry`)."""
        for i, body in enumerate(self.bodies):
            body.set_xy(geo["platform_corners"][i])
            pc, axle = geo["platform_center"][i], geo["axle"][i]
            self.headings[i].set_data([pc[0], axle[0]], [pc[1], axle[1]])
            chain = np.stack([axle, geo["elbow"][i], geo["tip"][i]])
            self.chains[i].set_data(chain[:, 0], chain[:, 1])
            if self.joints:
                self.joints[i].set_data(chain[:2, 0], chain[:2, 1])
                self.tips[i].set_data(chain[2:, 0], chain[2:, 1])
            if self.circles:
                for m, circ in enumerate(self.circles[i]):
                    circ.set_center(tuple(geo["centers"][i, m]))


def _rgba(color: str, alpha: float) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgba

    return to_rgba(color, alpha)


def _new_figure(figsize: tuple[float, float], dpi: int = _DPI) -> Figure:
    """A pyplot-free Figure on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=fig.dpi)
    return p


# --------------------------------------------------------------------------- figures of a trajectory


def plot_trajectory(traj: Trajectory, path: str | Path, *, snapshots: int | Sequence[float] = 6) -> Path:
    """Workspace, end-effector paths and snapshots of every 2MM (the paper's Figures 2 and 6).

    Snapshots are evenly spaced in time over the motion (see :func:`snapshot_indices`),
    older ones fainter; the final one is drawn solid with its protective circles. Their
    times are listed under the axes.

    :param traj: the trajectory to draw.
    :param path: output image file (PNG by suffix).
    :param snapshots: number of snapshots (start and end included), or the snapshot times [s].
    """
    sc = traj.scenario
    fig = _new_figure((7.5, 7.5 * sc.workspace.height / sc.workspace.width + 0.7))
    ax = fig.add_subplot(1, 1, 1)
    draw_workspace(ax, sc)
    for i, r in enumerate(sc.robots):
        xy = traj.states[:, i, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=robot_color(i), linewidth=1.2, zorder=3, label=r.name)
    if isinstance(snapshots, int):
        idx = snapshot_indices(traj, snapshots)
    else:
        wanted = np.asarray(snapshots, dtype=np.float64)
        idx = np.unique(np.abs(traj.times[None, :] - wanted[:, None]).argmin(axis=1))
    alphas = np.linspace(0.3, 1.0, idx.size) if idx.size > 1 else np.ones(1)
    for k, a in zip(idx, alphas, strict=True):
        last = bool(k == idx[-1])
        draw_scene(ax, sc, traj.states[k], alpha=float(a), protective=last, fill=last, joints=last)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    labels = [f"{traj.times[k]:.3g}" for k in idx]
    if idx.size > 1 and idx[-1] == traj.times.size - 1 and bool(np.all(traj.parked)):
        labels[-1] = f"{traj.times[-1]:.3g} (all parked)"
    ax.set_title(f"{sc.name}: end-effector paths and 2MM snapshots", fontsize=10)
    status = "; ".join(
        f"{r.name}: parked at {tp:.3g} s" if p else f"{r.name}: NOT parked"
        for r, p, tp in zip(sc.robots, traj.parked, traj.parking_times, strict=True)
    )
    fig.text(
        0.5,
        0.012,
        f"snapshots (faint to solid) at t = {', '.join(labels)} s\n{status}",
        ha="center",
        va="bottom",
        fontsize=8,
    )
    fig.tight_layout(rect=(0.0, 0.045, 1.0, 1.0))
    return _save(fig, path)


def plot_lyapunov(traj: Trajectory, path: str | Path) -> Path:
    """L(t) on a log scale and dL/dt(t) on a symmetric-log scale, two stacked axes.

    :param traj: the trajectory to draw.
    :param path: output image file.
    """
    fig = _new_figure((7.0, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t = traj.times
    L = np.asarray(traj.lyapunov)
    if np.all(L > 0):
        ax1.semilogy(t, L, color="black", linewidth=1.2)
    else:  # L > 0 inside D(L); plot linearly rather than hide a violation
        ax1.plot(t, L, color="black", linewidth=1.2)
    ax1.set_ylabel("L")
    ax1.set_title(f"{traj.scenario.name}: Lyapunov function (3.12) along the closed loop", fontsize=9)
    ax1.grid(True, which="both", alpha=0.3)
    dL = np.asarray(traj.lyapunov_rate)
    ax2.plot(t, dL, color="tab:blue", linewidth=1.0)
    finite = np.abs(dL[np.isfinite(dL)])
    nonzero = finite[finite > 0]
    lin = float(max(1e-6, np.quantile(nonzero, 0.05))) if nonzero.size else 1e-6
    ax2.set_yscale("symlog", linthresh=lin)
    ax2.axhline(0.0, color="0.5", linewidth=0.6)
    ax2.set_ylabel("dL/dt")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, which="major", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_controls(traj: Trajectory, path: str | Path, robot: int = 0) -> Path:
    """Controls of one robot: u1, u2 (platform) and u3, u4 (links) over time (Figures 4-5, 8-9).

    :param traj: the trajectory to draw.
    :param path: output image file.
    :param robot: 0-based index of the robot.
    """
    sc = traj.scenario
    if not 0 <= robot < sc.n_robots:
        raise ValueError(f"robot must be in [0, {sc.n_robots - 1}], got {robot}")
    fig = _new_figure((7.0, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t, u = traj.times, traj.controls[:, robot, :]
    ax1.plot(t, u[:, 0], label="u1 = dv/dt [m/s²]", color="tab:blue", linewidth=1.0)
    ax1.plot(t, u[:, 1], label="u2 = dω1/dt [rad/s²]", color="tab:red", linewidth=1.0)
    ax2.plot(t, u[:, 2], label="u3 = dω2/dt [rad/s²]", color="tab:green", linewidth=1.0)
    ax2.plot(t, u[:, 3], label="u4 = dω3/dt [rad/s²]", color="tab:orange", linewidth=1.0)
    t_motion = _motion_end(traj)
    for a, data, names in ((ax1, u[:, :2], ("u1", "u2")), (ax2, u[:, 2:], ("u3", "u4"))):
        _robust_ylim(a, t, data, t_motion, names)
        a.axhline(0.0, color="0.5", linewidth=0.6)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
        a.set_ylabel("control")
    ax1.set_title(f"{sc.name}: controls of {sc.robots[robot].name}", fontsize=9)
    ax2.set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def _robust_ylim(ax: Axes, t: np.ndarray, data: np.ndarray, t_motion: float, names: Sequence[str]) -> None:
    """Clip the y range to the bulk of the motion when a short spike would flatten the rest.

    The range is the 1-99 % quantiles of the samples up to ``t_motion`` (padded); it is used
    only if the full range is more than three times larger. Off-scale extremes are written
    in the axes, so that nothing is hidden silently.
    """
    d = np.asarray(data, dtype=np.float64)
    finite = np.isfinite(d)
    if not finite.any():
        return
    full_lo, full_hi = float(d[finite].min()), float(d[finite].max())
    window = d[t <= t_motion]
    window = window[np.isfinite(window)]
    if window.size < 20:
        return
    lo, hi = (float(v) for v in np.quantile(window, [0.01, 0.99]))
    lo, hi = min(lo, 0.0), max(hi, 0.0)
    pad = 0.15 * (hi - lo) if hi > lo else 1.0
    lo, hi = lo - pad, hi + pad
    if (full_hi - full_lo) <= 3.0 * (hi - lo):
        return
    ax.set_ylim(lo, hi)
    notes = []
    for j, name in enumerate(names):
        col = d[:, j]
        for k, off in ((int(np.nanargmax(col)), col.max() > hi), (int(np.nanargmin(col)), col.min() < lo)):
            if off:
                notes.append(f"{name} = {col[k]:.4g} at t = {t[k]:.3g} s")
    if notes:
        ax.text(
            0.01,
            0.03,
            "off scale: " + "; ".join(notes),
            transform=ax.transAxes,
            fontsize=7,
            color="0.3",
            va="bottom",
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5},
        )


def _motion_end(traj: Trajectory) -> float:
    """The latest parking time if every robot parks, else the end of the run [s]."""
    t_end = float(traj.times[-1])
    if bool(np.all(traj.parked)) and np.all(np.isfinite(traj.parking_times)):
        return min(t_end, float(np.max(traj.parking_times)))
    return t_end


def plot_angles(traj: Trajectory, path: str | Path) -> Path:
    """th1, th2, th3 of every robot over time, one subplot per robot, targets dashed (Figure 7).

    A heading th1 that ends a whole number of turns away from its prescribed value is the
    same posture; its dashed target is drawn at the equivalent angle nearest the final th1.

    :param traj: the trajectory to draw.
    :param path: output image file.
    """
    sc = traj.scenario
    n = sc.n_robots
    fig = _new_figure((7.0, 2.4 * n + 0.6))
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    t = traj.times
    names = ("θ1 (platform)", "θ2 (Link 1)", "θ3 (Link 2)")
    colors = ("tab:blue", "tab:red", "tab:green")
    for i, (ax, r) in enumerate(zip(axes, sc.robots, strict=True)):
        for j in range(3):
            th = traj.states[:, i, 2 + j]
            ax.plot(t, th, color=colors[j], linewidth=1.1, label=names[j])
            target = r.target.angles[j]
            target += 2.0 * np.pi * np.round((th[-1] - target) / (2.0 * np.pi))
            ax.axhline(target, color=colors[j], linestyle="--", linewidth=0.9, alpha=0.8)
        ax.set_ylabel(f"{r.name}\nangle [rad]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=3)
    axes[0].set_title(f"{sc.name}: angles (dashed: prescribed final values)", fontsize=9)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def save_all(traj: Trajectory, directory: str | Path) -> list[Path]:
    """Write trajectory.png, lyapunov.png, controls.png (first robot) and angles.png.

    :param traj: the trajectory to draw.
    :param directory: output directory (created if needed).
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectory(traj, d / "trajectory.png"),
        plot_lyapunov(traj, d / "lyapunov.png"),
        plot_controls(traj, d / "controls.png", robot=0),
        plot_angles(traj, d / "angles.png"),
    ]


# --------------------------------------------------------------------------- frames for render()


def text_banner(text: str, width: int, height: int = 28) -> np.ndarray:
    """An RGB strip (height, width, 3) uint8 with ``text`` centred: a panel's label in
    side-by-side rollout videos.

    :param text: the label.
    :param width: width in pixels (the panel's).
    :param height: height in pixels.
    """
    fig = _new_figure((width / 100.0, height / 100.0), dpi=100)
    fig.text(0.5, 0.5, text, ha="center", va="center", fontsize=10)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    return img[:height, :width] if img.shape[:2] != (height, width) else img


def render_frame(
    scenario: Scenario,
    state: np.ndarray,
    *,
    time: float | None = None,
    labels: Sequence[str] | None = None,
    present: Sequence[bool] | np.ndarray | None = None,
    fig: Figure | None = None,
    size: tuple[float, float] = (5.0, 5.0),
    dpi: int = 100,
) -> np.ndarray:
    """An RGB image (H, W, 3) uint8 of the workspace and the current snapshot of every 2MM.

    Pass the same ``fig`` on every call (e.g. one per environment) for speed: the static
    workspace is rendered once per figure and scenario and kept as a bitmap; later calls
    only draw the robots (and the time) over it.

    :param scenario: the scenario being rendered.
    :param state: the joint state, shape (n, 9).
    :param time: simulated time shown above the axes on the right, if given [s].
    :param labels: one text per robot drawn above its platform in its colour (e.g. its
        status, ``"parked"``); an empty string draws none. None: no labels.
    :param present: (n,) bool, the robots that exist in the episode (an env's robot dropout);
        an absent robot and its label are not drawn (its bay and target are). None: every robot.
    :param fig: a Figure from a previous call (or any Figure, which is cleared) to reuse.
    :param size: figure size in inches of a newly created figure.
    :param dpi: resolution of a newly created figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    _check_state(scenario, state)
    if fig is None:
        fig = _new_figure(size, dpi)
    cache = getattr(fig, "_mm_envs_render", None)
    if (
        cache is None
        or cache["scenario"] is not scenario
        or not isinstance(fig.canvas, FigureCanvasAgg)
        or cache["size"] != tuple(fig.bbox.size)
        or not fig.axes
        or cache["ax"] is not fig.axes[0]
    ):
        if not isinstance(fig.canvas, FigureCanvasAgg):
            FigureCanvasAgg(fig)
        fig.clear()
        ax = fig.add_subplot(1, 1, 1)
        draw_workspace(ax, scenario)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_fontsize(8)
        ax.yaxis.label.set_fontsize(8)
        ax.set_title(scenario.name, fontsize=9, loc="left")
        fig.tight_layout()
        fig.canvas.draw()
        cache = {
            "scenario": scenario,
            "ax": ax,
            "size": tuple(fig.bbox.size),
            "background": fig.canvas.copy_from_bbox(fig.bbox),
            "scene": None,
            "clock": None,
        }
        fig._mm_envs_render = cache  # type: ignore[attr-defined]
    ax = cache["ax"]
    canvas = fig.canvas
    canvas.restore_region(cache["background"])
    if cache["scene"] is None:
        cache["scene"] = _SceneArtists(ax, scenario, alpha=1.0, protective=True, colors=None, fill=True, joints=True)
        cache["clock"] = ax.text(1.0, 1.01, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=8, zorder=10)
        cache["labels"] = [
            ax.text(
                0.0, 0.0, "", ha="center", va="bottom", fontsize=7, color=robot_color(i), fontweight="bold", zorder=10
            )
            for i in range(scenario.n_robots)
        ]
    scene, clock = cache["scene"], cache["clock"]
    geo = scene_geometry(scenario, state)
    scene.update(geo)
    clock.set_text("" if time is None else f"t = {time:.2f} s")
    if labels is not None and len(labels) != scenario.n_robots:
        raise ValueError(f"labels: one per robot ({scenario.n_robots}), got {len(labels)}")
    if present is not None and len(present) != scenario.n_robots:
        raise ValueError(f"present: one per robot ({scenario.n_robots}), got {len(present)}")
    shown = [True] * scenario.n_robots if present is None else [bool(p) for p in present]
    for i in range(scenario.n_robots):
        for art in scene.robot_artists(i):
            art.set_visible(shown[i])
        cache["labels"][i].set_visible(shown[i])
    texts = []
    # above the highest protective circle, so that the label never hides the robot
    top = geo["centers"][:, :, 1].max(axis=1) + max(scenario.robot.protective_radii) + 0.2
    for i, art in enumerate(cache["labels"]):
        art.set_text("" if labels is None else labels[i])
        art.set_position((geo["platform_center"][i, 0], top[i]))
        texts.append(art)
    for art in sorted([*scene.artists, clock, *texts], key=lambda x: x.get_zorder()):
        ax.draw_artist(art)
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3], dtype=np.uint8)
