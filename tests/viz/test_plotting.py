"""Figures and frames of mm_envs.viz.plotting."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mm_envs
from mm_envs.core.kinematics import body_centers

pytest.importorskip("matplotlib")
iio = pytest.importorskip("imageio.v3")

from mm_envs.viz import plotting  # noqa: E402


@pytest.fixture(scope="module")
def traj() -> mm_envs.Trajectory:
    return mm_envs.simulate("scenario1", duration=30.0)


@pytest.fixture(scope="module")
def scenario2() -> mm_envs.Scenario:
    return mm_envs.load_scenario("scenario2")


def read_png(path: Path) -> np.ndarray:
    assert path.is_file() and path.stat().st_size > 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = np.asarray(iio.imread(path))
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    return img


def random_states(sc: mm_envs.Scenario, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.zeros((count, sc.n_robots, 9))
    x[..., :2] = rng.uniform(3.0, 25.0, size=(count, sc.n_robots, 2))
    x[..., 2:5] = rng.uniform(-np.pi, np.pi, size=(count, sc.n_robots, 3))
    return x


# --------------------------------------------------------------------------- geometry


def test_geometry_matches_the_scenario_start() -> None:
    sc = mm_envs.load_scenario("scenario1")
    geo = plotting.scene_geometry(sc, sc.initial_state())
    # scenario1.toml gives the start platform centres (5, 3) and (5, 25), heading 0
    np.testing.assert_allclose(geo["platform_center"], [[5.0, 3.0], [5.0, 25.0]], atol=1e-9)
    np.testing.assert_allclose(geo["axle"], [[6.0, 3.0], [6.0, 25.0]], atol=1e-9)
    # th2 = pi/3: Link 1 rises at 60 degrees; th3 = -2 pi/3: Link 2 falls at -60 degrees
    np.testing.assert_allclose(geo["elbow"][0], [6.0 + 0.6, 3.0 + 1.2 * np.sin(np.pi / 3)], atol=1e-9)
    np.testing.assert_allclose(geo["tip"][0], [7.2, 3.0], atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_geometry_chain_ends_at_end_effector(seed: int, scenario2: mm_envs.Scenario) -> None:
    sc = scenario2
    g = sc.robot
    for x in random_states(sc, 5, seed):
        geo = plotting.scene_geometry(sc, x)
        np.testing.assert_allclose(geo["tip"], x[:, :2], atol=1e-9)
        np.testing.assert_allclose(geo["centers"], body_centers(sc, x), atol=1e-12)
        np.testing.assert_allclose(geo["platform_center"], body_centers(sc, x)[:, 0], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(geo["elbow"] - geo["axle"], axis=-1), g.link_lengths[0])
        np.testing.assert_allclose(np.linalg.norm(geo["tip"] - geo["elbow"], axis=-1), g.link_lengths[1])
        c = geo["platform_corners"]
        np.testing.assert_allclose(np.linalg.norm(c[:, 0] - c[:, 1], axis=-1), g.platform_length)
        np.testing.assert_allclose(np.linalg.norm(c[:, 1] - c[:, 2], axis=-1), g.platform_width)
        np.testing.assert_allclose(c.mean(axis=1), geo["platform_center"], atol=1e-12)
        # the axle is the midpoint of the front edge (corners 0 and 3)
        np.testing.assert_allclose(0.5 * (c[:, 0] + c[:, 3]), geo["axle"], atol=1e-12)
        np.testing.assert_allclose(geo["radii"], g.protective_radii)


def test_wrong_state_shape_is_rejected(scenario2: mm_envs.Scenario) -> None:
    with pytest.raises(ValueError, match=r"\(4, 9\)"):
        plotting.scene_geometry(scenario2, np.zeros((2, 9)))
    with pytest.raises(ValueError):
        plotting.render_frame(scenario2, np.zeros((4, 5)))


def test_snapshot_indices(traj: mm_envs.Trajectory) -> None:
    idx = plotting.snapshot_indices(traj, 6)
    assert idx[0] == 0 and idx[-1] == traj.times.size - 1
    assert idx.size == 6 and np.all(np.diff(idx) > 0)
    # spread over the motion: the second-to-last snapshot is not after the last parking time
    assert traj.times[idx[-2]] <= np.nanmax(traj.parking_times) + 1e-9


# --------------------------------------------------------------------------- figures


def test_import_does_not_load_matplotlib() -> None:
    code = "import sys, mm_envs, mm_envs.viz.plotting; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=180).returncode == 0


@pytest.mark.parametrize("name", ["plot_trajectory", "plot_lyapunov", "plot_controls", "plot_angles"])
def test_plot_functions_write_png(name: str, traj: mm_envs.Trajectory, tmp_path: Path) -> None:
    path = tmp_path / "sub" / f"{name}.png"
    out = getattr(plotting, name)(traj, path)
    assert Path(out) == path
    img = read_png(path)
    assert img[..., :3].std() > 5.0, "image is (almost) uniform"


def test_plot_controls_other_robot_and_range(traj: mm_envs.Trajectory, tmp_path: Path) -> None:
    read_png(plotting.plot_controls(traj, tmp_path / "c2.png", robot=1))
    with pytest.raises(ValueError):
        plotting.plot_controls(traj, tmp_path / "c3.png", robot=2)


def test_save_all(traj: mm_envs.Trajectory, tmp_path: Path) -> None:
    paths = plotting.save_all(traj, tmp_path / "all")
    assert [p.name for p in paths] == ["trajectory.png", "lyapunov.png", "controls.png", "angles.png"]
    for p in paths:
        read_png(p)


def test_plot_trajectory_explicit_times(traj: mm_envs.Trajectory, tmp_path: Path) -> None:
    read_png(plotting.plot_trajectory(traj, tmp_path / "t.png", snapshots=[0.0, 10.0, 30.0]))


# --------------------------------------------------------------------------- frames


def test_render_frame_shape_and_content(traj: mm_envs.Trajectory) -> None:
    frame = plotting.render_frame(traj.scenario, traj.states[0], time=0.0)
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[0] > 100 and frame.shape[1] > 100
    assert frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10, "frame is (almost) uniform"


def test_render_frame_reuse_matches_fresh(traj: mm_envs.Trajectory) -> None:
    sc = traj.scenario
    fig = None
    frames = []
    for k in (0, 200, 400):
        fresh = plotting.render_frame(sc, traj.states[k], time=float(traj.times[k]))
        if fig is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(5.0, 5.0), dpi=100)
        reused = plotting.render_frame(sc, traj.states[k], time=float(traj.times[k]), fig=fig)
        np.testing.assert_array_equal(reused, fresh)
        frames.append(reused)
    assert not np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[1], frames[2])


def _pixel(fig, point: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """The RGB value of ``frame`` at data point ``point`` of the figure's axes."""
    px, py = fig.axes[0].transData.transform(point)
    return frame[int(round(frame.shape[0] - py)), int(round(px))].astype(int)


def test_render_frame_draws_robots_where_they_are() -> None:
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure

    sc = mm_envs.load_scenario("scenario1")
    x = sc.initial_state()
    fig = Figure(figsize=(6.0, 6.0), dpi=100)
    frame = plotting.render_frame(sc, x, fig=fig)
    geo = plotting.scene_geometry(sc, x)
    # a point inside the platform, halfway between its centre and its rear edge
    inside = geo["platform_center"][0] - 0.25 * sc.robot.platform_length * np.array([np.cos(x[0, 2]), np.sin(x[0, 2])])
    fill = 255.0 * (0.65 + 0.35 * np.array(to_rgb(plotting.robot_color(0))))
    np.testing.assert_allclose(_pixel(fig, inside, frame), fill, atol=12)
    # Link 2's midpoint is drawn in the robot's colour
    link2_mid = 0.5 * (geo["elbow"][0] + geo["tip"][0])
    np.testing.assert_allclose(
        _pixel(fig, link2_mid, frame), 255.0 * np.array(to_rgb(plotting.robot_color(0))), atol=40
    )
    # move robot 0 by 8 m: its old platform spot is background (white) again
    moved = x.copy()
    moved[0, 0] += 8.0
    frame2 = plotting.render_frame(sc, moved, fig=fig)
    np.testing.assert_array_equal(_pixel(fig, inside, frame2), [255, 255, 255])
    np.testing.assert_allclose(_pixel(fig, inside + [8.0, 0.0], frame2), fill, atol=12)


def test_render_frame_labels_are_drawn_above_their_robot_only() -> None:
    from matplotlib.figure import Figure

    sc = mm_envs.load_scenario("scenario1")
    x = sc.initial_state()
    fig = Figure(figsize=(6.0, 6.0), dpi=100)
    plain = plotting.render_frame(sc, x, fig=fig).astype(int)
    labelled = plotting.render_frame(sc, x, labels=["parked", ""], fig=fig).astype(int)
    changed = np.argwhere(np.abs(labelled - plain).sum(axis=-1) > 0)
    assert changed.size, "the label was not drawn"
    # every changed pixel lies above robot 0's platform centre and far from robot 1's
    geo = plotting.scene_geometry(sc, x)
    ax = fig.axes[0]
    px0 = ax.transData.transform(geo["platform_center"][0])
    px1 = ax.transData.transform(geo["platform_center"][1])
    rows = frame_rows = plain.shape[0]
    ys = frame_rows - changed[:, 0]  # pixel rows counted from the bottom, as display coordinates
    xs = changed[:, 1]
    assert (ys > px0[1]).all() and np.abs(xs - px0[0]).max() < 60, (px0, xs.min(), xs.max())
    assert np.hypot(xs - px1[0], ys - px1[1]).min() > 40 or np.abs(px0 - px1).max() < 40
    # the next frame without labels is the plain frame again (the cached text is cleared)
    np.testing.assert_array_equal(plotting.render_frame(sc, x, fig=fig), plain)
    assert rows == labelled.shape[0]
    with pytest.raises(ValueError, match="labels: one per robot"):
        plotting.render_frame(sc, x, labels=["parked"], fig=fig)
