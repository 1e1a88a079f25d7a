"""The named records of the env kernels: their field order is the order the builders use."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.core.layout import OPT_H_EVENT, OPT_SIZE, WS_PRESENT
from mm_envs.envs import physics
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.records import (
    OPTS_EVENTS,
    OPTS_EXACT,
    PHYS_L,
    PHYS_SIZE,
    VIEW_ALL_PARKED,
    VIEW_COST,
    VIEW_LYAPUNOV,
    VIEW_SIZE,
    VIEW_VIOLATION,
    OutRec,
    PhysicsScratch,
    TaskRec,
)
from mm_envs.envs.task import ParkingTask, StepBatch
from mm_envs.envs.vector import _centralised_view

# TaskRec field -> the ParkingTask attribute the task record holds there
TASK_ATTRIBUTES = {
    "active": "active",
    "clipped": "_clipped",
    "filtered": "_filtered",
    "L_prev": "L_prev",
    "G_prev": "G_prev",
    "steps": "steps",
    "is_success": "is_success",
    "violation": "violation",
    "tconst": "_tconst",
}


@pytest.fixture(scope="module")
def task() -> ParkingTask:
    t = ParkingTask(EnvConfig(scenario="scenario2"), num_envs=2)
    t.reset(None, np.stack([t.start_state(np.random.default_rng(0))] * 2))
    return t


def test_task_record_is_the_tasks_arrays_in_field_order(task: ParkingTask) -> None:
    rec = task._task_record
    assert tuple(TASK_ATTRIBUTES) == TaskRec._fields
    assert len(rec) == len(TaskRec._fields)
    for k, name in enumerate(TaskRec._fields):
        assert rec[k] is getattr(task, TASK_ATTRIBUTES[name]), name
        assert getattr(TaskRec(*rec), name) is rec[k]


def test_out_record_is_the_step_batch_in_field_order(task: ParkingTask) -> None:
    out = task.step(np.zeros((2, task.n, 4)))
    rec = out.record()
    assert set(OutRec._fields) == set(StepBatch.__slots__) and len(rec) == len(OutRec._fields)
    for k, name in enumerate(OutRec._fields):
        assert rec[k] is getattr(out, name), name
    # the kernel wrote them by name: the copies of the task's accumulators are in place
    np.testing.assert_array_equal(out.is_success, task.is_success)
    np.testing.assert_array_equal(out.violation, task.violation)
    assert out.obs.dtype == np.float32 and out.phys.shape == task.world.phys.shape


def test_physics_scratch_fields() -> None:
    n = 3
    scr = physics.make_scratch(n, 0)
    assert type(scr) is PhysicsScratch
    assert len(scr.ws) == WS_PRESENT + 1 and len(scr.integrator) == 5
    assert scr.ws[WS_PRESENT].dtype == np.bool_ and scr.ws[WS_PRESENT].all()  # every robot, unless marked
    assert scr.x_start.shape == scr.x_end.shape == (n, 9)
    assert scr.velocities.shape == (n, 3, 2)
    assert scr.neighbour_dist.shape == (n,) and scr.neighbour_order.dtype == np.int64
    assert scr.flipped.dtype == np.bool_ and scr.u_lbcs.shape == (n, 4)


def test_vector_view_slots() -> None:
    B, n = 2, 3
    violation = np.array([[-1, 4, 2], [-1, -1, -1]])
    is_success = np.array([[True, False, True], [True, True, True]])
    cost = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    phys = np.zeros((B, n, PHYS_SIZE))
    phys[:, :, PHYS_L] = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    flags = np.zeros((B, n), dtype=np.bool_)
    reward, terminated, truncated = np.empty(B), np.empty(B, dtype=np.bool_), np.empty(B, dtype=np.bool_)
    view = np.full((B, VIEW_SIZE), np.nan)
    present = np.ones((B, n), dtype=np.bool_)
    _centralised_view(
        violation, is_success, present, flags, flags, np.ones((B, n)), cost, phys, np.zeros(B, dtype=np.bool_),
        reward, terminated, truncated, view,
    )  # fmt: skip
    np.testing.assert_array_equal(view[:, VIEW_ALL_PARKED], [0.0, 1.0])
    np.testing.assert_array_equal(view[:, VIEW_VIOLATION], [4.0, -1.0])  # the first failing robot's code
    np.testing.assert_array_equal(view[:, VIEW_COST], [1.0, 0.0])
    np.testing.assert_array_equal(view[:, VIEW_LYAPUNOV], [6.0, 15.0])
    np.testing.assert_array_equal(reward, [3.0, 3.0])
    assert terminated.all() and not truncated.any()
    # all parked means every present robot parked: an absent robot (never parked) does not count
    violation[0] = -1
    present[0, 1] = False
    _centralised_view(
        violation, is_success, present, flags, flags, np.ones((B, n)), cost, phys, np.zeros(B, dtype=np.bool_),
        reward, terminated, truncated, view,
    )  # fmt: skip
    np.testing.assert_array_equal(view[:, VIEW_ALL_PARKED], [1.0, 1.0])
    present[0, 1] = True
    _centralised_view(
        violation, is_success, present, flags, flags, np.ones((B, n)), cost, phys, np.zeros(B, dtype=np.bool_),
        reward, terminated, truncated, view,
    )  # fmt: skip
    np.testing.assert_array_equal(view[:, VIEW_ALL_PARKED], [0.0, 1.0])


def test_world_option_rows(task: ParkingTask) -> None:
    opts = task.world.opts
    assert opts.shape == (2, OPT_SIZE)
    assert opts[OPTS_EXACT, OPT_H_EVENT] == 0.0 and opts[OPTS_EVENTS, OPT_H_EVENT] > 0.0
    np.testing.assert_array_equal(np.delete(opts[OPTS_EXACT], OPT_H_EVENT), np.delete(opts[OPTS_EVENTS], OPT_H_EVENT))
