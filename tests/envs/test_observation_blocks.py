"""The opt-in own blocks of the observation: ``time``, ``target`` and ``obstacles``."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.records import (
    OBS_PER_NEIGHBOUR,
    OBS_PER_OBSTACLE,
    OBSTACLE_DISTANCE_SCALE,
    OBSTACLE_KIND_BAY_LINE,
    OBSTACLE_KIND_DISC,
    OBSTACLE_KIND_OWN_BAY_LINE,
    OBSTACLE_KIND_WALL,
)
from mm_envs.envs.task import ParkingTask
from mm_envs.scenario import Scenario

SCENARIOS = ("scenario1", "scenario2", "random1", "random2", "random4")
ALL_ON = {"observe_time": True, "observe_target": True, "observe_obstacles": 5}


def _observe(scenario: str | Scenario, states: np.ndarray, **kw: object) -> tuple[np.ndarray, ParkingTask]:
    """The observations (B, n, D) of ``states`` (B, n, 9) as a reset observes them."""
    task = ParkingTask(EnvConfig(scenario=scenario, random_start=False, **kw), states.shape[0])
    return task.reset(None, states).obs, task


def _random_states(sc: Scenario, count: int, seed: int) -> np.ndarray:
    """Arbitrary states: end effectors anywhere in the workspace, any angles (the obstacle
    features are geometry, defined inside D(L) or not), plus starts of the scenario's own
    distribution when it has one."""
    rng = np.random.default_rng(seed)
    n = sc.n_robots
    x = np.zeros((count, n, 9))
    x[..., 0] = rng.uniform(0.0, sc.workspace.width, (count, n))
    x[..., 1] = rng.uniform(0.0, sc.workspace.height, (count, n))
    x[..., 2:5] = rng.uniform(-math.pi, math.pi, (count, n, 3))
    if sc.random_start is not None:
        x = np.concatenate([x, mm_envs.sample_starts(sc, count, seed)])
    return x


def _centres(sc: Scenario, s: np.ndarray) -> np.ndarray:
    """Body centres (3, 2) of one robot's state by (2.2) (docs/model.md), in numpy."""
    g = sc.robot
    l0, (l1, l2) = g.platform_length, g.link_lengths
    th1, thq = s[2], s[2] + s[3]
    tht = thq + s[4]
    a = np.array([[math.cos(t), math.sin(t)] for t in (th1, thq, tht)])
    K = np.array([[0.5 * l0, l1, l2], [0.0, 0.5 * l1, l2], [0.0, 0.0, 0.5 * l2]])
    return s[:2] - K @ a


def _reference_blocks(sc: Scenario, x: np.ndarray, i: int, blocks: int) -> np.ndarray:
    """Robot i's obstacle blocks (blocks, 4), computed independently: for each wall, disc
    and bay line, the clearance and direction of the nearest of its three discs; sorted
    by clearance (stable), padded with (1, 0, 0, 0)."""
    W, H = sc.workspace.width, sc.workspace.height
    radii = sc.robot.protective_radii
    C = _centres(sc, x[i])
    rows = []  # (clearance, world direction, kind) per candidate, in candidate order

    def nearest(points: list[np.ndarray], gap: float, kind: float) -> None:
        # points[m]: the obstacle's nearest point to disc m
        best = None
        for m in range(3):
            v = points[m] - C[m]
            d = float(np.hypot(*v))
            clear = d - radii[m] - gap
            if best is None or clear < best[0]:
                best = (clear, v / d if d > 0 else np.zeros(2))
        rows.append((best[0], best[1], kind))

    # the walls as the lines of W (3.3)-(3.4): signed (negative for a centre beyond the
    # line), towards the outward normal
    normals = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])  # left, lower, right, upper
    for side in range(4):
        inside = [[c[0], c[1], W - c[0], H - c[1]][side] - radii[m] for m, c in enumerate(C)]
        m = int(np.argmin(inside))
        rows.append((inside[m], normals[side], OBSTACLE_KIND_WALL))
    for o in sc.obstacles:
        nearest([np.array(o.center)] * 3, o.radius, OBSTACLE_KIND_DISC)
    for j, r in enumerate(sc.robots):
        for a1, b1, a2, b2 in r.bay:
            a, e = np.array([a1, b1]), np.array([a2 - a1, b2 - b1])
            pts = [a + np.clip(np.dot(c - a, e) / np.dot(e, e), 0.0, 1.0) * e for c in C]
            nearest(pts, 0.0, OBSTACLE_KIND_OWN_BAY_LINE if j == i else OBSTACLE_KIND_BAY_LINE)
    order = np.argsort([r[0] for r in rows], kind="stable")
    p3 = sc.robots[i].target.angles[0]
    c, s = math.cos(p3), math.sin(p3)
    out = np.tile([1.0, 0.0, 0.0, 0.0], (blocks, 1))
    for a, k in enumerate(order[:blocks]):
        clear, (ux, uy), kind = rows[k]
        out[a] = [math.tanh(clear / OBSTACLE_DISTANCE_SCALE), c * ux + s * uy, -s * ux + c * uy, kind]
    return out


def _candidates(sc: Scenario) -> int:
    return 4 + len(sc.obstacles) + sum(len(r.bay) for r in sc.robots)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_obstacle_blocks_match_an_independent_numpy_computation(scenario: str) -> None:
    """Every block, on arbitrary states and the scenario's own starts, with fewer blocks
    than candidates and with more (the rest padded)."""
    sc = mm_envs.load_scenario(scenario)
    x = _random_states(sc, 12, 7)
    for blocks in (3, _candidates(sc) + 2):
        obs, task = _observe(scenario, x, observe_obstacles=blocks)
        sl = task.layout.slices()["obstacles"]
        assert sl.stop - sl.start == OBS_PER_OBSTACLE * blocks
        for b in range(x.shape[0]):
            for i in range(sc.n_robots):
                got = obs[b, i, sl].reshape(blocks, OBS_PER_OBSTACLE)
                np.testing.assert_allclose(got, _reference_blocks(sc, x[b], i, blocks), atol=2e-6, err_msg=f"{b} {i}")


def test_obstacle_blocks_pad_with_far_and_no_direction() -> None:
    """More blocks than candidates (the bound, 64): the extra blocks are exactly (1, 0, 0,
    0) and every entry stays finite in [-1, 1]; the real ones are sorted nearest first
    and each direction is a unit vector."""
    sc = mm_envs.load_scenario("random1")
    x = _random_states(sc, 20, 3)
    obs, task = _observe("random1", x, observe_obstacles=64)
    blocks = obs[:, 0, task.layout.slices()["obstacles"]].reshape(-1, 64, OBS_PER_OBSTACLE)
    real = _candidates(sc)
    np.testing.assert_array_equal(blocks[:, real:], np.tile([1.0, 0.0, 0.0, 0.0], (x.shape[0], 64 - real, 1)))
    assert np.isfinite(obs).all() and np.abs(obs).max() <= 1.0
    assert np.all(np.diff(blocks[:, :real, 0], axis=1) >= 0.0)  # nearest first
    np.testing.assert_allclose(np.hypot(blocks[:, :real, 1], blocks[:, :real, 2]), 1.0, atol=1e-6)
    kinds = [OBSTACLE_KIND_WALL] * 4 + [OBSTACLE_KIND_DISC] * len(sc.obstacles) + [OBSTACLE_KIND_OWN_BAY_LINE] * 2
    for row in blocks:  # every candidate exactly once
        np.testing.assert_array_equal(np.sort(row[:real, 3]), np.sort(np.float32(kinds)))


def test_obstacle_direction_is_zero_at_a_degenerate_point() -> None:
    """A protective disc centred exactly on a bay line's end point (and a zero-length bay
    line): no direction, no NaN; the clearance is -r of that disc."""
    sc = mm_envs.load_scenario("random1")
    a1, b1, a2, b2 = sc.robots[0].bay[0]
    state = sc.initial_state().copy()
    s = state[0]
    # put Link 2's centre (disc 3) on the line's start point: shift the end effector
    s[:2] += np.array([a1, b1]) - _centres(sc, s)[2]
    robot = dataclasses.replace(sc.robots[0], bay=((a1, b1, a1, b1), *sc.robots[0].bay[1:]))
    degenerate = dataclasses.replace(sc, robots=(robot,), random_start=None)
    for scenario in (sc, degenerate):
        obs, task = _observe(scenario, state[None], observe_obstacles=_candidates(sc))
        blocks = obs[0, 0, task.layout.slices()["obstacles"]].reshape(-1, OBS_PER_OBSTACLE)
        assert np.isfinite(blocks).all()
        first = blocks[0]
        r3 = sc.robot.protective_radii[2]
        assert first[0] == pytest.approx(math.tanh(-r3 / OBSTACLE_DISTANCE_SCALE), abs=1e-6)
        assert first[1] == 0.0 and first[2] == 0.0 and first[3] == OBSTACLE_KIND_OWN_BAY_LINE


def _rotated(sc: Scenario, k: int) -> Scenario:
    """``sc`` turned by k quarter turns about the centre of its (square) workspace."""
    W = sc.workspace.width
    assert W == sc.workspace.height
    cx = 0.5 * W

    def pt(x: float, y: float) -> tuple[float, float]:
        for _ in range(k):
            x, y = cx - (y - cx), cx + (x - cx)
        return x, y

    turn = k * 0.5 * math.pi
    robots = []
    for r in sc.robots:
        st = dataclasses.replace(
            r.start, end_effector=pt(*r.start.end_effector), angles=(r.start.angles[0] + turn, *r.start.angles[1:])
        )
        tg = dataclasses.replace(
            r.target, end_effector=pt(*r.target.end_effector), angles=(r.target.angles[0] + turn, *r.target.angles[1:])
        )
        bay = tuple((*pt(a1, b1), *pt(a2, b2)) for a1, b1, a2, b2 in r.bay)
        robots.append(dataclasses.replace(r, start=st, target=tg, bay=bay))
    obstacles = tuple(dataclasses.replace(o, center=pt(*o.center)) for o in sc.obstacles)
    return dataclasses.replace(sc, robots=tuple(robots), obstacles=obstacles, random_start=None)


@pytest.mark.parametrize("scenario", ["random4", "random2"])
def test_obstacle_blocks_are_invariant_when_world_and_target_turn_together(scenario: str) -> None:
    """Turning the scenario (walls, discs, bays, targets) and the states by a quarter turn
    leaves every obstacle block unchanged: clearances are distances, directions are in
    the target frame. The target block (world frame) turns with the target."""
    sc = mm_envs.load_scenario(scenario)
    assert sc.workspace.width == sc.workspace.height == 28.0
    x = mm_envs.sample_starts(sc, 10, 4)
    obs, task = _observe(sc, x, **ALL_ON)
    sl = task.layout.slices()
    for k in (1, 2, 3):
        turned = _rotated(sc, k)
        xr = x.copy()
        for _ in range(k):
            xr[..., 0], xr[..., 1] = 14.0 - (xr[..., 1] - 14.0), 14.0 + (xr[..., 0] - 14.0)
        xr[..., 2] += k * 0.5 * math.pi
        obs_r, _ = _observe(turned, xr, **ALL_ON)
        np.testing.assert_allclose(obs_r[..., sl["obstacles"]], obs[..., sl["obstacles"]], atol=3e-6)
        np.testing.assert_allclose(obs_r[..., sl["target_offset"]], obs[..., sl["target_offset"]], atol=1e-6)
        for i, r in enumerate(turned.robots):
            px, py = r.target.end_effector
            p3 = r.target.angles[0]
            want = [2 * px / 28.0 - 1, 2 * py / 28.0 - 1, math.cos(p3), math.sin(p3)]
            np.testing.assert_allclose(obs_r[:, i, sl["target"]], np.tile(want, (x.shape[0], 1)), atol=1e-6)


def test_obstacle_frame_by_a_hand_checked_case() -> None:
    """random1's robot with its platform 0.5 m from the left wall, every other obstacle
    far: the nearest block is the left wall, clearance 0.5 - r1, direction (-1, 0) of the
    world, which is (-cos p3, sin p3) in the target frame."""
    sc = mm_envs.load_scenario("random1")
    s = sc.initial_state()[0].copy()
    s[2:5] = (0.5 * math.pi, 0.0, -0.3)  # heading up the wall, the links over the platform
    r1 = sc.robot.protective_radii[0]
    s[:2] += np.array([r1 + 0.5, 14.0]) - _centres(sc, s)[0]
    obs, task = _observe("random1", s[None, None], observe_obstacles=1)
    block = obs[0, 0, task.layout.slices()["obstacles"]]
    p3 = sc.robots[0].target.angles[0]
    np.testing.assert_allclose(
        block, [math.tanh(0.5 / OBSTACLE_DISTANCE_SCALE), -math.cos(p3), math.sin(p3), OBSTACLE_KIND_WALL], atol=1e-6
    )


# ---------------------------------------------------------------- the own bay


def test_the_default_observation_gives_the_target_implicitly() -> None:
    """What docs/environments.md says: p3 from ``pose`` (th1) and ``angle_errors`` (th1 - p3),
    then p = e - diagonal R(p3) target_offset with e from ``pose``; the ``target`` block
    states the same explicitly."""
    sc = mm_envs.load_scenario("random4")
    x = mm_envs.sample_starts(sc, 6, 1)
    obs, task = _observe("random4", x, observe_target=True)
    sl = task.layout.slices()
    W = H = 28.0
    diag = math.hypot(W, H)
    for b in range(x.shape[0]):
        for i, r in enumerate(sc.robots):
            o = obs[b, i].astype(np.float64)
            ct, st = o[sl["pose"]][2:]  # cos th1, sin th1
            se, ce = o[sl["angle_errors"]][:2]  # sin, cos (th1 - p3)
            cp, sp = ct * ce + st * se, st * ce - ct * se  # p3 = th1 - (th1 - p3)
            e = (o[sl["pose"]][:2] + 1.0) * np.array([W, H]) / 2.0
            dx, dy = diag * o[sl["target_offset"]]
            p = e - np.array([cp * dx - sp * dy, sp * dx + cp * dy])
            np.testing.assert_allclose(p, r.target.end_effector, atol=1e-4)
            explicit = o[sl["target"]]
            np.testing.assert_allclose((explicit[:2] + 1.0) * 14.0, r.target.end_effector, atol=1e-5)
            np.testing.assert_allclose(explicit[2:], [cp, sp], atol=1e-5)


# ---------------------------------------------------------------- the time remaining


def _time(obs: np.ndarray, layout) -> np.ndarray:
    return obs[..., layout.slices()["time"]][..., 0]


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_time_remaining_through_autoresets_of_the_batched_face(mode: str) -> None:
    """1 - 2 k / limit after k steps of an episode, 1 at every (auto)reset, the same for
    every agent; the SAME_STEP final observation holds the ending step's value."""
    from gymnasium.vector import AutoresetMode

    am = AutoresetMode.NEXT_STEP if mode == "next_step" else AutoresetMode.SAME_STEP
    env = mm_envs.batched_parallel_env(3, scenario="random2", time_limit=0.35, observe_time=True, autoreset_mode=am)
    limit = env.task.config.step_limit
    assert limit == 7
    obs, _ = env.reset(seed=2)
    layout = env.task.layout
    np.testing.assert_array_equal(_time(obs, layout), 1.0)
    k = np.zeros(3, dtype=int)
    ended = np.zeros(3, dtype=bool)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(30):
        obs, _, term, trunc, infos = env.step(rng.uniform(-0.3, 0.3, (3, 2, 4)).astype(np.float32))
        done = (term | trunc).all(axis=1)
        if mode == "next_step":
            k = np.where(ended, 0, k + 1)
            ended = done
            resets += int(done.sum())
        else:
            k += 1
            if done.any():
                final = infos["final_obs"][done]
                want = np.repeat((1.0 - 2.0 * k[done] / limit)[:, None], 2, 1)
                np.testing.assert_allclose(_time(final, layout), want, atol=1e-6)
                resets += int(done.sum())
            k[done] = 0
        np.testing.assert_allclose(_time(obs, layout), np.repeat((1.0 - 2.0 * k / limit)[:, None], 2, 1), atol=1e-6)
    assert resets >= 6
    assert _time(obs, layout).min() >= -1.0


def test_time_remaining_in_the_parallel_env_and_mmparking() -> None:
    """The PettingZoo face over two episodes (reset and step), and MMParking-v1's blocks."""
    env = mm_envs.parallel_env(scenario="random2", time_limit=0.3, observe_time=True)
    idx = env.observation_structure
    t = list(idx).index("time")
    at = sum(list(idx.values())[:t])
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        steps = 0
        assert all(o[at] == 1.0 for o in obs.values())
        while env.agents:
            live = [a for i, a in enumerate(env.possible_agents) if env.task.active[0, i]]
            obs, *_ = env.step({a: np.zeros(4, np.float32) for a in env.agents})
            steps += 1
            for a in live:  # the agents that acted in this step observe its end
                assert obs[a][at] == pytest.approx(1.0 - 2.0 * steps / 6, abs=1e-6)
        assert steps == 6  # coasting for 0.3 s: the time limit ends it
    g = gym.make("MMParking-v1", observe_time=True, time_limit=0.3).unwrapped
    o, _ = g.reset(seed=0)
    o, *_ = g.step(np.zeros(g.action_space.shape, np.float32))
    names = list(g.observation_structure)
    for i in range(2):
        j = names.index(f"mm_{i}/time")
        assert o[sum(list(g.observation_structure.values())[:j])] == pytest.approx(1.0 - 2.0 / 6, abs=1e-6)


# ---------------------------------------------------------------- layout, spaces, options


def test_new_blocks_sit_between_the_own_features_and_the_neighbours() -> None:
    """With every block on, the default own features are unchanged, the blocks follow in
    the order guide, time, target, obstacles, and the neighbour blocks are the default
    ones: a single-robot observation is a prefix of the multi-robot one with the same
    options."""
    sc = mm_envs.load_scenario("random4")
    x = mm_envs.sample_starts(sc, 5, 9)
    plain, t0 = _observe("random4", x, observe_guide=True)
    full, t1 = _observe("random4", x, observe_guide=True, **ALL_ON)
    own0 = t0.layout.own_size
    extra = 1 + 4 + OBS_PER_OBSTACLE * 5
    assert t1.layout.own_size == own0 + extra and full.shape[-1] == plain.shape[-1] + extra
    np.testing.assert_array_equal(full[..., :own0], plain[..., :own0])
    np.testing.assert_array_equal(full[..., own0 + extra :], plain[..., own0:])
    sl = t1.layout.slices()
    assert list(sl)[-6:] == ["pose", "guide", "time", "target", "obstacles", "neighbours"]
    one = mm_envs.observation_slices(1, observe_guide=True, **ALL_ON)
    four = mm_envs.observation_slices(4, observe_guide=True, **ALL_ON)
    assert {k: v for k, v in one.items() if k != "neighbours"} == {k: v for k, v in four.items() if k != "neighbours"}
    assert four["neighbours"] == slice(one["neighbours"].start, one["neighbours"].start + 3 * OBS_PER_NEIGHBOUR)
    assert one["neighbours"].start == one["neighbours"].stop == t1.layout.own_size


def test_observation_structure_and_spaces_of_every_face() -> None:
    kw = {**ALL_ON, "observe_obstacles": 8}
    per = 27 + 1 + 4 + 32
    sl = mm_envs.observation_slices(4, **kw)
    par = mm_envs.parallel_env(scenario="random4", **kw)
    assert par.observation_space("mm_0").shape == (per + 3 * 14,)
    assert par.observation_structure == {k: v.stop - v.start for k, v in sl.items()}
    assert par.observation_structure["obstacles"] == 32 and par.observation_structure["time"] == 1
    b = mm_envs.batched_parallel_env(2, scenario="random4", **kw)
    assert b.observation_structure == par.observation_structure
    obs, _ = b.reset(seed=0)
    assert obs.shape == (2, 4, per + 42)
    g = gym.make("MMParking-v1", scenario="scenario2", **kw).unwrapped
    assert g.observation_space.shape == (4 * (per + 42),)
    assert list(g.observation_structure)[: len(sl)] == [f"mm_0/{k}" for k in sl]
    assert g.observation_structure["mm_3/obstacles"] == 32
    v = gym.make_vec("MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point", **kw)
    assert v.single_observation_space.shape == (per,)
    o, _ = v.reset(seed=0)
    assert np.isfinite(o).all() and np.abs(o).max() <= 1.0


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        ({"observe_obstacles": -1}, ValueError, r"observe_obstacles must be an integer in \[0, 64\], got -1"),
        ({"observe_obstacles": 65}, ValueError, "observe_obstacles"),
        ({"observe_obstacles": 2.0}, ValueError, "observe_obstacles"),
        ({"observe_obstacles": True}, ValueError, "observe_obstacles"),
        ({"observe_time": 1}, TypeError, "observe_time must be True or False, got 1"),
        ({"observe_target": "yes"}, TypeError, "observe_target"),
    ],
)
def test_bad_values_are_refused_naming_the_option(kw: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        EnvConfig(scenario="random1", **kw)


def test_the_blocks_are_policy_options_in_the_contract() -> None:
    contract = EnvConfig(scenario="random1", **ALL_ON).policy_contract()
    assert {k: contract[k] for k in ALL_ON} == ALL_ON
    defaults = EnvConfig().policy_contract()
    assert (defaults["observe_time"], defaults["observe_target"], defaults["observe_obstacles"]) == (False, False, 0)


def test_the_blocks_do_not_depend_on_the_threaded_physics() -> None:
    """parallel=True (each thread block its own scratch) observes what one thread does."""
    sc = mm_envs.load_scenario("random4")
    x = mm_envs.sample_starts(sc, 6, 5)
    cfg = EnvConfig(scenario="random4", random_start=False, action_mode="residual", **ALL_ON)
    tasks = [ParkingTask(cfg, x.shape[0], parallel=p) for p in (False, True)]
    outs = [t.reset(None, x) for t in tasks]
    np.testing.assert_array_equal(outs[0].obs, outs[1].obs)
    rng = np.random.default_rng(1)
    for _ in range(5):
        a = rng.uniform(-0.5, 0.5, (x.shape[0], 4, 4))
        outs = [t.step(a) for t in tasks]
        np.testing.assert_array_equal(outs[0].obs, outs[1].obs)


def test_time_remaining_through_the_vector_envs_autoreset() -> None:
    """MMParkingRandom-v1's vector env (NEXT_STEP): 1 - 2 k / limit, 1 on the reset step."""
    v = gym.make_vec(
        "MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point", observe_time=True, time_limit=0.2
    )
    at = mm_envs.observation_slices(1, observe_time=True)["time"].start
    obs, _ = v.reset(seed=0)
    np.testing.assert_array_equal(obs[:, at], 1.0)
    k = np.zeros(2, dtype=int)
    ended = np.zeros(2, dtype=bool)
    resets = 0
    for _ in range(11):
        obs, _, term, trunc, _ = v.step(np.zeros((2, 4), np.float32))
        resets += int(ended.sum())
        k = np.where(ended, 0, k + 1)
        ended = term | trunc
        np.testing.assert_allclose(obs[:, at], 1.0 - 2.0 * k / 4, atol=1e-6)
    assert resets >= 2


def test_a_subsets_removed_bay_lines_are_lines_of_another_robot() -> None:
    """random2 without mm1: its bay stays as two lines of no robot, seen as another robot's."""
    from mm_envs.envs.records import (
        OBSTACLE_KIND_BAY_LINE,
        OBSTACLE_KIND_DISC,
        OBSTACLE_KIND_OWN_BAY_LINE,
        OBSTACLE_KIND_WALL,
    )

    env = mm_envs.batched_parallel_env(num_envs=1, scenario="random2", robots=("mm2",), observe_obstacles=9)
    obs, _ = env.reset(seed=0)
    kinds = obs[0, 0, env.task.layout.slices()["obstacles"]].reshape(9, 4)[:, 3]
    counts = {k: int(np.isclose(kinds, k).sum()) for k in (OBSTACLE_KIND_WALL, OBSTACLE_KIND_DISC)}
    counts["own"] = int(np.isclose(kinds, OBSTACLE_KIND_OWN_BAY_LINE).sum())
    counts["other"] = int(np.isclose(kinds, OBSTACLE_KIND_BAY_LINE).sum())
    assert counts == {OBSTACLE_KIND_WALL: 4, OBSTACLE_KIND_DISC: 1, "own": 2, "other": 2}
