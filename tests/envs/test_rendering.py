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
