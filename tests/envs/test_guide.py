"""The geodesic guide distance and its reward term."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import mm_envs
from mm_envs import load_scenario
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.guide import GuideField
from mm_envs.envs.task import ParkingTask


@pytest.mark.parametrize("name", mm_envs.bundled_scenarios())
def test_field_is_finite_and_zero_at_each_target(name: str) -> None:
    sc = load_scenario(name)
    g = GuideField(sc)
    assert g.values.shape[0] == sc.n_robots
    assert np.isfinite(g.values).all()
    for i, r in enumerate(sc.robots):
        assert g(i, *r.target.end_effector) < g.h
        # never shorter than the straight line (up to the target's offset from its node)
        ny, nx = g.values.shape[1:]
        X, Y = np.meshgrid(np.arange(nx) * g.h, np.arange(ny) * g.h)
        straight = np.hypot(X - r.target.end_effector[0], Y - r.target.end_effector[1])
        assert (g.values[i] >= straight - g.h).all()


def test_open_workspace_gives_the_straight_line_distance() -> None:
    sc = load_scenario("random1")
    robots = tuple(dataclasses.replace(r, bay=()) for r in sc.robots)
    open_sc = dataclasses.replace(sc, obstacles=(), robots=robots)
    g = GuideField(open_sc)
    tx, ty = sc.robots[0].target.end_effector
    # along a grid axis and along a grid diagonal an 8-connected path is exact
    assert g(0, tx - 10.0, ty) == pytest.approx(10.0, abs=g.h)
    assert g(0, tx - 10.0, ty - 10.0) == pytest.approx(10.0 * math.sqrt(2.0), abs=g.h)


def test_behind_a_bay_wall_the_guide_goes_round_its_end() -> None:
    sc = load_scenario("random1")
    g = GuideField(sc)
    target = np.array(sc.robots[0].target.end_effector)
    a1, b1, a2, b2 = sc.robots[0].bay[0]
    mouth_end = np.array([a1, b1])  # the end of the wall at the bay mouth
    behind = np.array([22.6, 26.7])  # above the wall, where the LbCS alone gets stuck
    assert b1 + (behind[0] - a1) * (b2 - b1) / (a2 - a1) < behind[1]  # really on the outside
    around = np.linalg.norm(behind - mouth_end) + np.linalg.norm(mouth_end - target)
    # every free path passes within the inflation of the wall's end
    assert g(0, *behind) >= around - 2.0 * g.inflation
    assert g(0, *behind) > 2.0 * np.linalg.norm(behind - target)


def test_guide_reward_sums_to_the_decrease_of_the_guide_distance() -> None:
    cfg = EnvConfig(
        scenario="random1",
        action_mode="residual",
        time_limit=3.0,
        reward_weights={"progress": 0.0, "parking": 0.0, "violation": 0.0, "effort": 0.0, "guide": 1.0},
    )
    E = 6
    task = ParkingTask(cfg, E)
    rng = np.random.default_rng(3)
    starts = np.stack([task.start_state(rng) for _ in range(E)])
    task.reset(None, starts)
    g0 = np.array([task.guide(0, *s[0, :2]) for s in starts])
    total = np.zeros(E)
    while task.active.any():
        out = task.step(rng.uniform(-1, 1, (E, 1, 4)))
        total += out.rewards[:, 0]
    g1 = np.array([task.guide(0, *s[0, :2]) for s in task.world.state])
    assert np.abs(total).max() > 0.5  # the robots moved
    np.testing.assert_allclose(total, g0 - g1, atol=1e-9)


def test_zero_guide_weight_builds_no_field_and_leaves_rewards_unchanged() -> None:
    kw = {"scenario": "random1", "action_mode": "residual", "time_limit": 1.0}
    base = ParkingTask(EnvConfig(**kw), 2)
    assert base.guide is None
    with_guide = ParkingTask(EnvConfig(**kw, reward_weights={"guide": 0.5}), 2)
    rng = np.random.default_rng(0)
    starts = np.stack([base.start_state(rng) for _ in range(2)])
    base.reset(None, starts)
    with_guide.reset(None, starts)
    a = rng.uniform(-1, 1, (2, 1, 4))
    r0 = base.step(a).rewards
    r1 = with_guide.step(a).rewards
    g_before = [with_guide.guide(0, *s[0, :2]) for s in starts]
    g_after = [with_guide.guide(0, *s[0, :2]) for s in with_guide.world.state]
    np.testing.assert_allclose(r1 - r0, 0.5 * (np.array(g_before) - np.array(g_after))[:, None], atol=1e-9)


# ---------------------------------------------------------------- guide observation


def _observed(
    scenario: str, observe_guide: bool, observe_reference: bool = True, steps: int = 10
) -> tuple[np.ndarray, ParkingTask]:
    sc = mm_envs.load_scenario(scenario)
    starts = sc.initial_state()[None] if sc.random_start is None else mm_envs.sample_starts(sc, 4, 2)
    cfg = EnvConfig(
        scenario=scenario,
        action_mode="residual",
        random_start=False,
        observe_guide=observe_guide,
        observe_reference=observe_reference,
    )
    task = ParkingTask(cfg, starts.shape[0])
    out = task.reset(None, starts)
    for _ in range(steps):
        out = task.step(np.zeros((starts.shape[0], starts.shape[1], 4)))
    return out.obs, task


@pytest.mark.parametrize("observe_reference", [True, False])
@pytest.mark.parametrize("scenario", ["random1", "random2", "scenario2"])
def test_guide_observation_is_inserted_before_the_neighbour_blocks(scenario: str, observe_reference: bool) -> None:
    """The three guide slots follow the own features; everything else is unchanged, so a
    policy's first ``obs_dim`` entries are still its own features."""
    plain, _ = _observed(scenario, False, observe_reference)
    guided, task = _observed(scenario, True, observe_reference)
    own = 27 if observe_reference else 23
    n = task.n
    assert guided.shape[-1] == own + 3 + 14 * (n - 1) == task.obs_dim
    np.testing.assert_array_equal(guided[..., :own], plain[..., :own])
    np.testing.assert_array_equal(guided[..., own + 3 :], plain[..., own:])
    assert np.isfinite(guided).all() and np.abs(guided).max() <= 1.0


def test_guide_observation_values_point_down_the_guide_distance() -> None:
    """Slot 0 is tanh(G / diagonal); slots 1-2 are a unit vector, in the target frame,
    along which G decreases."""
    _, task = _observed("random1", True, steps=0)
    sc, g = task.scenario, task.guide
    diag = math.hypot(sc.workspace.width, sc.workspace.height)
    p3 = sc.robots[0].target.angles[0]
    c, s = math.cos(p3), math.sin(p3)
    rng = np.random.default_rng(5)
    starts = np.stack([task.start_state(rng) for _ in range(200)])
    task2 = ParkingTask(task.config, starts.shape[0])
    obs = task2.reset(None, starts).obs[:, 0, 27:30].astype(np.float64)
    checked = 0
    for (x, y), (t, dx, dy) in zip(starts[:, 0, :2], obs, strict=True):
        G = g(0, x, y)
        assert t == pytest.approx(math.tanh(G / diag), abs=1e-6)
        if dx == 0.0 and dy == 0.0:
            continue
        assert math.hypot(dx, dy) == pytest.approx(1.0, abs=1e-5)
        wx, wy = c * dx - s * dy, s * dx + c * dy  # back to the world frame
        eps = 1e-4
        assert g(0, x + eps * wx, y + eps * wy) < G
        checked += 1
    assert checked > 150


def test_guide_observation_env_passes_gymnasium_check_env() -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make("MMParkingRandom-v1", observe_guide=True, action_mode="residual", time_limit=3.0)
    assert env.observation_space.shape == (30,)
    check_env(env.unwrapped, skip_render_check=True)
    with pytest.raises(TypeError, match="observe_guide"):
        EnvConfig(scenario="random1", observe_guide=1)
