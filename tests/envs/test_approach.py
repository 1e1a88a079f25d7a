"""The staged approach (env option approach_waypoint, docs/model.md, section 5)."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.core.approach import (
    ROUTE_CLEARANCE,
    SWITCH_RADIUS,
    VIA_RADIUS,
    approach_records,
    in_bay,
    leg_clear,
    route_records,
    via_point_bound,
)
from mm_envs.core.kinematics import state_derivative
from mm_envs.core.layout import (
    APPROACH_SIZE,
    P_DELTA,
    P_OBSTACLES,
    P_SEGMENTS,
    P_TARGET,
    ROUTE_NODES,
    T_GOAL,
    T_PLANES,
    T_ROUTE,
    T_WAYPOINT,
    scenario_params,
    unpack_params,
)
from mm_envs.core.lyapunov import _gradient_batch, _terms_batch
from mm_envs.envs.config import POLICY_OPTIONS
from mm_envs.scenario.geometry import end_effector_to_platform_center, platform_center_to_end_effector


def suite_starts(suite, episodes, seed):
    """The benchmark's starts of ``random4`` or ``random4[mm1]`` (mm_envs.eval.suites, a layer above)."""
    starts = mm_envs.sample_starts(mm_envs.load_scenario("random4"), episodes, seed)
    return starts[:, :1] if suite.endswith("[mm1]") else starts


def _state(sc, i, center, angles):
    """A state of ``sc`` with robot i's platform centre at ``center`` and the others at their targets."""
    x = sc.target_state().copy()
    x[i, :2] = platform_center_to_end_effector(center, angles, sc.robot)
    x[i, 2:5] = angles
    return x


def _params_with(sc, distance):
    """scenario_params with the approach columns of ``distance`` and each goal at its waypoint."""
    P = list(scenario_params(sc))
    target = P[P_TARGET].copy()
    target[:, T_WAYPOINT : T_WAYPOINT + APPROACH_SIZE] = approach_records(sc, distance)
    target[:, T_GOAL : T_GOAL + 5] = target[:, T_WAYPOINT : T_WAYPOINT + 5]
    P[P_TARGET] = target
    return tuple(P)


def _goal(P):
    return P[P_TARGET][:, T_GOAL : T_GOAL + 5]


def test_the_waypoint_lies_before_the_mouth_on_the_bay_axis():
    sc = mm_envs.load_scenario("random4")
    A = approach_records(sc, 3.0)
    mm1 = sc.robots[0]  # bay lines from x = 20.803 (mouth) to 26.303, target heading 0
    center = end_effector_to_platform_center(tuple(A[0, :2]), tuple(A[0, 2:5]), sc.robot)
    np.testing.assert_allclose(center, (20.803 - 3.0, 14.0), atol=1e-9)
    np.testing.assert_array_equal(A[0, 2:5], mm1.target.angles)
    for i, r in enumerate(sc.robots):  # every bay: 3 m before its mouth, along -p3
        c = end_effector_to_platform_center(tuple(A[i, :2]), r.target.angles, sc.robot)
        u = np.array([math.cos(r.target.angles[0]), math.sin(r.target.angles[0])])
        tc = np.array(end_effector_to_platform_center(r.target.end_effector, r.target.angles, sc.robot))
        assert (tc - np.asarray(c)) @ u > 3.0
    # the half-planes hold at the target and fail before the mouth and in the gap beside the inner end
    P = _params_with(sc, 3.0)
    angles = mm1.target.angles
    assert in_bay(sc.target_state(), P, 0)
    assert not in_bay(_state(sc, 0, (19.0, 14.0), angles), P, 0)  # before the mouth
    assert not in_bay(_state(sc, 0, (27.0, 16.5), (-math.pi / 2, 0.5, -1.0)), P, 0)  # past the upper line's end
    assert not in_bay(_state(sc, 0, (24.0, 18.0), angles), P, 0)  # beside the bay, outside its upper line
    assert in_bay(_state(sc, 0, (22.0, 14.0), angles), P, 0)
    assert P[P_TARGET][0, T_PLANES : T_PLANES + 3].tolist() == pytest.approx([1.0, 0.0, 20.803])


def test_the_lyapunov_rate_holds_for_the_staged_goal():
    """dL/dt = grad L . f = -sum delta w^2 for the L of a goal that is not the target."""
    sc = mm_envs.load_scenario("random4")
    P = _params_with(sc, 3.0)
    assert not np.allclose(_goal(P), P[P_TARGET][:, :5])
    x = suite_starts("random4", 20, 3)
    B, n = x.shape[:2]
    terms, grad, hdiag, u, rate = (
        np.empty((B, n)),
        np.empty((B, n, 9)),
        np.empty((B, n, 4)),
        np.empty((B, n, 4)),
        np.empty(B),
    )
    _gradient_batch(x, P, terms, grad, hdiag, u, rate)
    expected = -np.sum(P[P_DELTA] * x[..., 5:] ** 2, axis=(-2, -1))
    np.testing.assert_allclose(rate, expected, rtol=1e-9)

    def L(s):
        t, fm = np.empty((B, n)), np.empty((B, n, 7))
        _terms_batch(np.ascontiguousarray(s), P, t, fm)
        return t.sum(axis=-1)

    f = state_derivative(sc, x, u)
    eps = 1e-6
    fd = (L(x + eps * f) - L(x - eps * f)) / (2 * eps)
    np.testing.assert_allclose(fd, expected, rtol=1e-4, atol=1e-6 * np.abs(L(x)).max())
    # and the staged L differs from the paper's (the goal is used)
    t0, fm0 = np.empty((B, n)), np.empty((B, n, 7))
    _terms_batch(x, scenario_params(sc), t0, fm0)
    assert np.abs(t0.sum(axis=-1) - L(x)).min() > 1.0


def _staged_env(distance, **options):
    """random4[mm1] in residual mode, staged at ``distance``, the heading wrapped."""
    return gym.make(
        "MMParking-v1",
        scenario="random4",
        robots=("mm1",),
        action_mode="residual",
        approach_waypoint=distance,
        wrap_heading="always",
        **options,
    )


def _run(start, distance, steps=1200):
    env = _staged_env(distance)
    world = env.unwrapped.task.world
    _, info = env.reset(options={"state": start})
    goals, rewards, lyap = [world.params[0, :].copy()], [], [info["lyapunov"]]
    info = {}
    for _ in range(steps):
        _, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        goals.append(world.params[0, :].copy())
        rewards.append(r)
        lyap.append(info["lyapunov"])
        if term or trunc:
            break
    return env, info, np.array(goals), np.array(rewards), np.array(lyap)


def test_a_staged_robot_goes_round_by_the_mouth_and_parks():
    """A random4[mm1] start from which the paper's LbCS stops in the gap past a bay wall's end
    (validation suite, episode 4) parks staged; its goal is the waypoint until within
    SWITCH_RADIUS of it, then the target; the switch's interval counts no jump of L."""
    start = suite_starts("random4[mm1]", 5, 1)[4]
    _, info, _, _, _ = _run(start, None)
    assert not info["is_success"]
    env, info, rows, rewards, lyap = _run(start, 3.0)
    assert info["is_success"]
    P0 = unpack_params(rows[0])
    waypoint = P0[P_TARGET][0, T_WAYPOINT : T_WAYPOINT + 5]
    goals = np.array([_goal(unpack_params(r))[0] for r in rows])
    at_waypoint = np.all(goals == waypoint, axis=1)
    at_target = np.all(goals == P0[P_TARGET][0, :5], axis=1)
    assert at_waypoint[0] and at_target[-1] and np.all(at_waypoint | at_target)
    k = int(np.argmax(at_target))  # the first step with the target
    assert np.all(at_target[k:])
    # L of the target after the switch is far above the waypoint's L before it ...
    assert lyap[k] > lyap[k - 1] + 5.0
    # ... but the reward of that interval is an ordinary one (progress under one goal)
    assert rewards[k - 1] > -0.5
    assert np.log1p(lyap[k - 1]) - np.log1p(lyap[k]) < -1.0
    env.close()


def test_a_start_inside_the_bay_starts_with_the_target():
    sc = mm_envs.load_scenario("random4").subset(("mm1",))
    x = _state(sc, 0, (23.0, 14.2), (0.05, 0.7, -1.5))
    env = gym.make("MMParking-v1", scenario="random4", robots=("mm1",), action_mode="residual", approach_waypoint=3.0)
    env.reset(options={"state": x})
    P = unpack_params(env.unwrapped.task.world.params[0])
    np.testing.assert_array_equal(_goal(P), P[P_TARGET][:, :5])
    x2 = _state(sc, 0, (5.0, 22.0), (0.05, 0.7, -1.5))
    env.reset(options={"state": x2})
    P = unpack_params(env.unwrapped.task.world.params[0])
    np.testing.assert_array_equal(_goal(P), P[P_TARGET][:, T_WAYPOINT : T_WAYPOINT + 5])
    assert SWITCH_RADIUS == 0.5


def test_each_env_of_a_batch_keeps_its_own_goals():
    """Per-env goals: the vector of staged envs is the staged env run one at a time."""
    starts = suite_starts("random4[mm1]", 4, 1)
    venv = mm_envs.batched_parallel_env(4, "random4", robots=("mm1",), action_mode="residual", approach_waypoint=3.0)
    venv.reset(options={"state": starts})
    for _ in range(150):
        obs, *_ = venv.step(np.zeros((4, 1, 4), np.float32))
    finals = obs[:, 0]
    for b in range(4):
        env = gym.make(
            "MMParking-v1", scenario="random4", robots=("mm1",), action_mode="residual", approach_waypoint=3.0
        )
        env.reset(options={"state": starts[b]})
        for _ in range(150):
            o, *_ = env.step(np.zeros(4, np.float32))
        np.testing.assert_allclose(o, finals[b], rtol=0, atol=1e-5)


def test_bad_approach_options_are_refused_by_name():
    with pytest.raises(ValueError, match="approach_waypoint must be a positive finite number, got -1"):
        gym.make("MMParking-v1", scenario="random4", approach_waypoint=-1)
    with pytest.raises(ValueError, match="approach_waypoint must be a positive finite number, got nan"):
        gym.make("MMParking-v1", scenario="random4", approach_waypoint=float("nan"))
    sc = mm_envs.load_scenario("random4")
    one_line = dataclasses.replace(
        sc, robots=(dataclasses.replace(sc.robots[0], bay=sc.robots[0].bay[:1]), *sc.robots[1:])
    )
    with pytest.raises(ValueError, match="robot 'mm1' has a bay of 1 line"):
        gym.make("MMParking-v1", scenario=one_line, approach_waypoint=3.0)
    # random4's waypoints 4.5 m before the mouths lie in the central island
    with pytest.raises(
        ValueError, match="robot 'mm1''s waypoint lies outside D.L. .avoidance family 'obstacles' is -2.93"
    ):
        gym.make("MMParking-v1", scenario="random4", approach_waypoint=4.5)
    assert "approach_waypoint" in POLICY_OPTIONS  # it changes what a residual action means


def test_a_sequence_of_distances_gives_each_bay_the_longest_that_clears_it():
    """random2's bays clear a 6 m approach and random4's only 3 m (its central island): with
    (6, 4.5, 3) each robot's waypoint is that of the first distance whose posture lies in D(L)."""
    seq = (6.0, 4.5, 3.0)
    for name, expected in (("random2", 6.0), ("random4", 3.0)):
        sc = mm_envs.load_scenario(name)
        np.testing.assert_array_equal(approach_records(sc, list(seq)), approach_records(sc, expected))
    mixed = mm_envs.load_scenario("random2")
    # a distance the bays do not clear, first: skipped for the next
    np.testing.assert_array_equal(approach_records(mixed, (60.0, 6.0)), approach_records(mixed, 6.0))
    with pytest.raises(ValueError, match="robot 'mm1''s waypoint lies outside D.L. at every distance .at 4.5 m"):
        approach_records(mm_envs.load_scenario("random4"), (6.0, 4.5))
    env = gym.make("MMParking-v1", scenario="random4", action_mode="residual", approach_waypoint=[6, 4.5, 3])
    assert env.unwrapped.config.approach_waypoint == seq  # a list is read as the tuple it is
    assert env.unwrapped.config.policy_contract()["approach_waypoint"] == list(seq)
    for bad, msg in (([], "non-empty sequence"), ([6.0, -1.0], r"approach_waypoint\[1\] must be a positive")):
        with pytest.raises(ValueError, match=msg):
            gym.make("MMParking-v1", scenario="random4", approach_waypoint=bad)


# ---------------------------------------------------------------- the routed approach


def test_route_records_hold_clear_via_points_and_their_shortest_routes():
    """random4's via-points keep their clearance; each one's length to the waypoint is the
    shortest over clear legs (Bellman's equation over the via-points and the waypoint)."""
    sc = mm_envs.load_scenario("random4")
    A = approach_records(sc, 3.0)
    R = route_records(sc, A)
    P = scenario_params(sc)
    obstacles, segments = P[P_OBSTACLES], P[P_SEGMENTS]
    m = int(R[0, 0])
    assert 0 < m <= via_point_bound(len(sc.obstacles), len(sc.segments)) <= ROUTE_NODES
    for i in range(sc.n_robots):
        assert int(R[i, 0]) == m
        V = R[i, 1 : 1 + 3 * m].reshape(m, 3)
        for vx, vy, _ in V:
            assert leg_clear(vx, vy, vx, vy, obstacles, segments, 1.5) and 1.5 <= min(vx, vy, 28 - vx, 28 - vy)
        wp = A[i, :2]

        def leg(a, b):
            ok = leg_clear(a[0], a[1], b[0], b[1], obstacles, segments, ROUTE_CLEARANCE)
            return math.hypot(b[0] - a[0], b[1] - a[1]) if ok else math.inf

        c = np.where(V[:, 2] < 0, math.inf, V[:, 2])
        assert np.isfinite(c).sum() >= m - 2  # all but boxed-in via-points reach the waypoint
        for k in range(m):
            best = min([leg(V[k, :2], wp)] + [leg(V[k, :2], V[j, :2]) + c[j] for j in range(m) if j != k])
            assert c[k] == pytest.approx(best, rel=1e-12) if np.isfinite(best) else c[k] == math.inf
        # the via-points beside mm1's bay lines' outer ends are there (the corner routes)
        if i == 0:
            assert np.min(np.hypot(V[:, 0] - 18.96, V[:, 1] - 12.01)) < 0.05


def _routed_run(start, route, steps=1200):
    env = _staged_env((6.0, 4.5, 3.0), approach_route=route)
    world = env.unwrapped.task.world
    env.reset(options={"state": start})
    goals, info = [_goal(unpack_params(world.params[0]))[0].copy()], {}
    for _ in range(steps):
        _, _, term, trunc, info = env.step(np.zeros(4, np.float32))
        goals.append(_goal(unpack_params(world.params[0]))[0].copy())
        if term or trunc:
            break
    return env, info, np.array(goals), world.state[0, 0].copy()


def test_a_robot_behind_a_bay_wall_is_routed_round_the_line_and_parks():
    """random4[mm1] validation start 1 (the NE corner, behind the upper line of mm1's bay):
    staged, L's descent stops against the line; routed, the robot is led to a via-point by
    the line's outer end, then to the waypoint and the target, and parks."""
    start = suite_starts("random4[mm1]", 2, 1)[1]
    env, info, _, x = _routed_run(start, False)
    sc = env.unwrapped.task.scenario
    assert not info["is_success"] and x[0] > 20.8 and x[1] > 16.0  # beside the upper bay line
    env, info, goals, _ = _routed_run(start, True)
    assert info["is_success"]
    P0 = unpack_params(env.unwrapped.task.world.params[0])
    target, waypoint = P0[P_TARGET][0, :5], P0[P_TARGET][0, T_WAYPOINT : T_WAYPOINT + 5]
    m = int(P0[P_TARGET][0, T_ROUTE])
    vias = P0[P_TARGET][0, T_ROUTE + 1 : T_ROUTE + 1 + 3 * m].reshape(m, 3)[:, :2]
    stage = np.where(np.all(goals == target, 1), 2, np.where(np.all(goals == waypoint, 1), 1, 0))
    assert stage[0] == 0 and stage[-1] == 2 and np.all(np.diff(stage) >= 0)  # via, waypoint, target
    for g in goals[stage == 0]:  # a via-point of the route, with the target's angles
        assert np.min(np.hypot(*(vias - g[:2]).T)) == 0.0 and np.all(g[2:] == target[2:])
    assert VIA_RADIUS == 1.0 and sc.n_robots == 1


def test_a_clear_leg_is_the_staged_approach():
    """Where no bay line lies within ROUTE_CLEARANCE of the leg to the waypoint, the routed
    env is the staged env: the same goal from the start and the same trajectory."""
    starts = suite_starts("random4[mm1]", 8, 1)
    clear = 0
    for start in starts:
        env, _, goals, x = _routed_run(start, True, steps=200)
        if not np.all(
            goals[0] == unpack_params(env.unwrapped.task.world.params[0])[P_TARGET][0, T_WAYPOINT : T_WAYPOINT + 5]
        ):
            continue
        clear += 1
        _, _, goals_staged, x_staged = _routed_run(start, False, steps=200)
        np.testing.assert_array_equal(goals, goals_staged)
        np.testing.assert_array_equal(x, x_staged)
    assert 2 <= clear < len(starts)


def test_bad_route_options_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="approach_route=True routes the leg to a waypoint: set approach_waypoint"):
        gym.make("MMParking-v1", scenario="random4", approach_route=True)
    with pytest.raises(TypeError, match="approach_route must be True or False, got 'yes'"):
        gym.make("MMParking-v1", scenario="random4", approach_waypoint=3.0, approach_route="yes")
    assert "approach_route" in POLICY_OPTIONS  # it changes what a residual action means
    family = tmp_path / "crowded.toml"
    family.write_text('name = "crowded"\n[generate]\nrobots = 2\nbays = 3\nobstacles = 4\n')
    with pytest.raises(
        ValueError, match=r"family 'crowded' \(4 obstacles, 6 bay lines\) may have 56 via-points, more than the 40"
    ):
        gym.make("MMParking-v1", scenario=str(family), approach_waypoint=3.0, approach_route=True)
