"""The action filter (``action_filter``, docs/environments.md): a first-order low pass on each
clipped action channel, before the dead band, inside the task's compiled step."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs.config import POLICY_OPTIONS, EnvConfig
from mm_envs.envs.records import OBS_FILTER_SIZE
from mm_envs.envs.task import ParkingTask

# only the effort term: the reward then reads the applied (filtered, dead-banded) action alone
EFFORT_ONLY = {"progress": 0.0, "parking": 0.0, "violation": 0.0, "effort": 1.0}


def _task(B: int = 1, **kw) -> tuple[ParkingTask, np.ndarray]:
    task = ParkingTask(EnvConfig(scenario="scenario1", **kw), B)
    starts = np.stack([task.start_state(np.random.default_rng(0))] * B)
    return task, starts


@pytest.mark.parametrize("mode", ["acceleration", "residual"])
def test_a_constant_action_gives_the_first_order_step_response(mode: str) -> None:
    tau, dt = 0.4, 0.05
    task, starts = _task(action_mode=mode, action_filter=tau, dt=dt, reward_weights=EFFORT_ONLY)
    out = task.reset(None, starts)
    block = task.layout.slices()["action_filter"]
    np.testing.assert_array_equal(out.obs[:, :, block], 0.0)  # y = 0 at a reset
    a = np.array([0.7, -0.3, 1.0, -1.0])
    actions = np.broadcast_to(a, (1, task.n, 4)).copy()
    actions[0, :, 2] = 3.0  # clipped to 1 before the filter
    scale = np.array(task.config.action_scale)
    for k in range(1, 41):
        start = task.state.copy()
        out = task.step(actions)
        y = a * (1.0 - math.exp(-k * dt / tau))  # the step response of tau dy/dt = a - y, sampled
        np.testing.assert_allclose(task._filtered[0], np.broadcast_to(y, (task.n, 4)), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(out.obs[0, :, block], np.broadcast_to(y, (task.n, 4)), rtol=1e-6, atol=1e-7)
        # the physics ran with the filtered action, and effort reads the same
        np.testing.assert_allclose(task.world.controls[0], np.broadcast_to(y * scale, (task.n, 4)), rtol=1e-12)
        np.testing.assert_allclose(out.rewards[0], -0.25 * np.sum(y**2), rtol=1e-12)
        u = task.world.applied_controls(start, np.ones(1, dtype=bool))
        if mode == "acceleration":
            np.testing.assert_allclose(u[0], np.broadcast_to(y * scale, (task.n, 4)), rtol=1e-12)
        if not task.active.all():
            break
    assert k > 12  # the comparison ran over a good part of the rise (tau = 8 intervals)


def test_the_filter_comes_before_the_dead_band() -> None:
    """A filtered action inside the dead band acts as exactly 0 (the LbCS in residual mode)."""
    d, tau, dt = 0.2, 0.5, 0.05
    task, starts = _task(action_mode="residual", action_filter=tau, action_deadband=d, reward_weights=EFFORT_ONLY)
    task.reset(None, starts)
    alpha = 1.0 - math.exp(-dt / tau)
    y = 0.0
    for _ in range(30):
        out = task.step(np.full((1, task.n, 4), 0.5))
        y = y + alpha * (0.5 - y)
        applied = max(y - d, 0.0) / (1.0 - d)
        np.testing.assert_allclose(task._clipped[0], applied, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(out.rewards[0], -0.25 * 4 * applied**2, rtol=1e-12, atol=0.0)
        if y <= d:
            assert not task.world.controls.any()  # exactly the LbCS while the filtered action is small
    assert y > d  # and it left the dead band


def test_a_reset_clears_the_filter_state_and_the_episode_repeats() -> None:
    task, starts = _task(action_mode="residual", action_filter=1.0)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (20, 1, task.n, 4))

    def episode() -> list[np.ndarray]:
        obs = [task.reset(None, starts).obs]
        return obs + [task.step(a).obs for a in actions]

    first = episode()
    assert np.abs(task._filtered).max() > 0.05
    second = episode()
    for k, (a, b) in enumerate(zip(first, second, strict=True)):
        np.testing.assert_array_equal(a, b, err_msg=f"step {k}")


def test_a_refused_action_leaves_the_filter_state_as_it_was() -> None:
    task, starts = _task(B=2, action_mode="residual", action_filter=1.0)
    task.reset(None, starts)
    task.step(np.full((2, task.n, 4), 0.5))
    before = task._filtered.copy()
    bad = np.full((2, task.n, 4), 0.9)
    bad[1, 0, 3] = np.nan  # the last row: the rows before it would be filtered first
    with pytest.raises(ValueError, match="NaN or inf"):
        task.step(bad)
    np.testing.assert_array_equal(task._filtered, before)


def test_the_filter_state_is_an_own_block_before_the_neighbours_in_every_face() -> None:
    env = mm_envs.parallel_env(scenario="scenario2", action_filter=0.3)
    structure = env.observation_structure
    names = list(structure)
    assert structure["action_filter"] == OBS_FILTER_SIZE
    assert names.index("action_filter") == names.index("neighbours") - 1
    plain = mm_envs.parallel_env(scenario="scenario2")
    assert "action_filter" not in plain.observation_structure
    D = env.observation_space("mm_0").shape[0]
    assert D == plain.observation_space("mm_0").shape[0] + OBS_FILTER_SIZE
    # a single robot's own features are a prefix of the multi-robot observation (warm start)
    one = EnvConfig(scenario="random1", action_filter=0.3).observation_layout(1)
    four = EnvConfig(scenario="random4", action_filter=0.3).observation_layout(4)
    assert one.slices()["action_filter"] == four.slices()["action_filter"]
    # the gym face: the block of every robot, and it moves with the actions
    genv = gym.make("MMParking-v1", action_filter=0.3, action_mode="residual")
    obs, _ = genv.reset(seed=0)
    obs, *_ = genv.step(np.full(genv.action_space.shape, 0.5, dtype=np.float32))
    lay = genv.unwrapped.task.layout
    alpha = 1.0 - math.exp(-0.05 / 0.3)
    for i in range(genv.unwrapped.task.n):
        block = obs[i * lay.size :][lay.slices()["action_filter"]]
        np.testing.assert_allclose(block, 0.5 * alpha, rtol=1e-6)


@pytest.mark.parametrize("bad", [-0.1, math.inf, math.nan, "0.5", True])
def test_a_bad_time_constant_is_refused_naming_the_field(bad: object) -> None:
    with pytest.raises(ValueError, match="action_filter"):
        EnvConfig(action_filter=bad)


def test_off_by_default_and_a_policy_option() -> None:
    cfg = EnvConfig()
    assert cfg.action_filter == 0.0 and "action_filter" in POLICY_OPTIONS
    assert "action_filter" not in cfg.observation_layout(2).slices()
    assert EnvConfig(action_filter=0.5).policy_contract()["action_filter"] == 0.5


def test_the_threaded_physics_filters_as_the_single_call_does() -> None:
    """``parallel=True`` prepares the controls in a call of its own: the same filter, the same results."""
    rng = np.random.default_rng(7)
    cfg = EnvConfig(scenario="random2", action_mode="residual", action_filter=0.3)
    serial, threaded = ParkingTask(cfg, 3), ParkingTask(cfg, 3, parallel=True)
    starts = np.stack([serial.start_state(np.random.default_rng(k)) for k in range(3)])
    a, b = serial.reset(None, starts), threaded.reset(None, starts)
    for k in range(15):
        actions = rng.uniform(-1, 1, (3, serial.n, 4))
        a, b = serial.step(actions), threaded.step(actions)
        np.testing.assert_array_equal(a.obs, b.obs, err_msg=f"step {k}")
        np.testing.assert_array_equal(a.rewards, b.rewards, err_msg=f"step {k}")
    np.testing.assert_array_equal(serial._filtered, threaded._filtered)
    assert np.abs(serial._filtered).max() > 0.1


@pytest.mark.parametrize("observe_guide", [False, True])
def test_the_other_features_stay_where_they_were(observe_guide: bool) -> None:
    """With the block inserted, every other feature (the guide's, the neighbours') holds the
    values of the env without the filter, step for step while the actions leave the dead band."""
    kw = {"scenario": "random2", "action_mode": "residual", "observe_guide": observe_guide}
    # a large dead band: the filtered and the plain actions both act as exactly 0 (the LbCS),
    # so the two envs run the same states while the filter state moves
    plain, filtered = (
        mm_envs.parallel_env(**kw, action_deadband=0.9),
        mm_envs.parallel_env(**kw, action_deadband=0.9, action_filter=0.5),
    )
    (p, _), (f, _) = plain.reset(seed=3), filtered.reset(seed=3)
    block = filtered.task.layout.slices()["action_filter"]
    keep = np.ones(filtered.task.obs_dim, dtype=bool)
    keep[block] = False
    for _ in range(10):
        for a in plain.agents:
            np.testing.assert_array_equal(f[a][keep], p[a])
        act = {a: np.full(4, 0.8, dtype=np.float32) for a in plain.agents}
        p, *_ = plain.step(act)
        f, *_ = filtered.step(act)
    assert f["mm_0"][block].min() > 0.5  # the filter state moved meanwhile


def test_a_time_constant_far_below_dt_passes_the_action_and_still_observes_it() -> None:
    """tau = 1 ms: alpha = 1 - exp(-50) is 1.0 in floating point; the block must still hold y = a."""
    task, starts = _task(action_mode="residual", action_filter=0.001)
    task.reset(None, starts)
    a = np.array([0.3, -0.2, 0.1, 0.5])
    out = task.step(np.broadcast_to(a, (1, task.n, 4)).copy())
    block = task.layout.slices()["action_filter"]
    np.testing.assert_allclose(out.obs[0, :, block], np.broadcast_to(a, (task.n, 4)), rtol=1e-6)
