"""Frames say what each robot has done: parked, failed (with the family), or nothing while it drives."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.core.domain import load_scenario
from mm_envs.core.layout import VIOLATIONS
from mm_envs.envs import parallel_env
from mm_envs.envs.rendering import robot_labels
from mm_envs.envs.task import ParkingTask

pytest.importorskip("matplotlib")


def test_labels_follow_the_task_state() -> None:
    task = ParkingTask.__new__(ParkingTask)  # only what robot_labels reads
    task.scenario = load_scenario("scenario2")
    task.is_success = np.array([[True, False, False, False], [False, False, False, False]])
    task.violation = np.array([[-1, 2, -1, -1], [-1, -1, 7, -1]])
    a, b, c, _ = (r.name for r in task.scenario.robots)
    assert robot_labels(task, 0) == [f"{a}: parked", f"{b}: failed: {VIOLATIONS[2]}", "", ""]
    assert robot_labels(task, 1) == ["", "", f"{c}: failed: integration", ""]


def test_a_parked_robot_is_labelled_in_the_env_frame() -> None:
    env = parallel_env(scenario="scenario2", action_mode="residual", render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    while not env.task.is_success[0].any():
        env.step({a: np.zeros(4, dtype=np.float32) for a in env.agents})
    labels = robot_labels(env.task, 0)
    names = [r.name for r in env.task.scenario.robots]
    assert labels == [f"{n}: parked" if p else "" for n, p in zip(names, env.task.is_success[0], strict=True)]
    # the frame is that of the labelled state, not the unlabelled one
    frame = env.render()
    r = env._renderer
    assert np.array_equal(frame, r.frame(env.task.state[0], float(env.task.time[0]), labels))
    assert not np.array_equal(frame, r.frame(env.task.state[0], float(env.task.time[0])))
    assert before.shape == frame.shape
    env.close()


def test_a_robot_absent_from_the_episode_is_not_drawn() -> None:
    """Robot dropout: the frame leaves out the absent robot (its bay stays); every pixel that
    differs from the frame with it drawn lies within its own artists' extent."""
    from mm_envs.viz.plotting import _new_figure, render_frame

    env = parallel_env(scenario="random2", action_mode="residual", robot_dropout=0.5, render_mode="rgb_array")
    for seed in range(50):
        env.reset(seed=seed)
        present = env.task.world.present[0].copy()
        if present.sum() == 1:
            break
    (gone,) = np.flatnonzero(~present)
    frame = env.render()
    sc, state, kw = env.task.scenario, env.task.state[0], {"time": 0.0, "labels": robot_labels(env.task, 0)}
    fig = _new_figure((5.0, 5.0), 100)
    full = render_frame(sc, state, fig=fig, **kw)
    assert np.array_equal(frame, render_frame(sc, state, present=present, **kw))
    rows, cols = np.nonzero((frame != full).any(axis=2))
    assert rows.size > 50  # the absent robot was drawn in `full`
    render_frame(sc, state, fig=fig)  # the artists where `full` drew them
    renderer = fig.canvas.get_renderer()
    boxes = [a.get_window_extent(renderer) for a in fig._mm_envs_render["scene"].robot_artists(gone)]
    x0, x1 = min(b.x0 for b in boxes) - 2, max(b.x1 for b in boxes) + 2
    y0, y1 = min(b.y0 for b in boxes) - 2, max(b.y1 for b in boxes) + 2
    height = frame.shape[0]
    assert (cols >= x0).all() and (cols <= x1).all()
    assert (height - rows >= y0).all() and (height - rows <= y1).all()
    with pytest.raises(ValueError, match=r"present: one per robot \(2\), got 3"):
        render_frame(sc, state, present=[True, True, False])
