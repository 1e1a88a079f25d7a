"""The model, the avoidance functions, L (3.12), the controller (3.11) and the integrator."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mm_envs
from mm_envs.core.integrator import MODE_OPEN_LOOP, STATUS_LEFT_DOMAIN, IntegratorOptions, integrate_interval
from mm_envs.core.kinematics import body_center_velocities, body_centers, state_derivative
from mm_envs.core.layout import scenario_params
from mm_envs.core.parking import posture_errors

PAPER = ("scenario1", "scenario2")


@pytest.fixture(scope="module", params=PAPER)
def run(request):
    """The paper scenario and its 60 s closed-loop trajectory."""
    return mm_envs.simulate(request.param, duration=60.0)


def _states_in_domain(run, count: int, seed: int, noise: float = 0.05) -> np.ndarray:
    """States near the closed-loop trajectory, perturbed, and kept only inside D(L)."""
    rng = np.random.default_rng(seed)
    sc = run.scenario
    idx = rng.integers(0, run.times.size, size=4 * count)
    x = run.states[idx] + noise * rng.standard_normal(run.states[idx].shape)
    mins = mm_envs.avoidance_minima(sc, x).reshape(x.shape[0], -1).min(axis=1)
    x = x[mins > 1e-3][:count]
    assert x.shape[0] == count
    return x


# --------------------------------------------------------------------------- geometry


def test_protective_radii_and_bounds():
    g = mm_envs.load_scenario("scenario1").robot
    r1, r2, r3 = g.protective_radii
    assert r1 == pytest.approx(0.5 * math.hypot(2.0 + 0.4, 1.0 + 0.2))
    assert (r2, r3) == pytest.approx((0.6, 0.9))
    vmax, w1max, w2max, w3max = g.speed_bounds
    assert w1max == pytest.approx(10.0 * math.tan(7 * math.pi / 18) / 2.0)
    assert (vmax, w2max, w3max) == (10.0, 1.0, 1.0)


def test_body_centres_match_paper_formula_2_2():
    """(2.2) written with the paper's floor(m/k) notation, independently of the code."""
    sc = mm_envs.load_scenario("scenario2")
    rng = np.random.default_rng(0)
    x = sc.initial_state() + rng.normal(scale=0.3, size=(sc.n_robots, 9))
    lengths = (sc.robot.platform_length, *sc.robot.link_lengths)
    got = body_centers(sc, x)
    for i in range(sc.n_robots):
        for m in (1, 2, 3):
            cx, cy = x[i, 0], x[i, 1]
            for k in range(m, 4):
                ang = x[i, 2 : 2 + k].sum()
                coef = lengths[k - 1] / 2 ** (m // k)
                cx -= coef * math.cos(ang)
                cy -= coef * math.sin(ang)
            assert got[i, m - 1] == pytest.approx((cx, cy), abs=1e-12)


@pytest.mark.parametrize("name", PAPER)
def test_body_centre_velocities_are_finite_differences_along_2_1(name):
    sc = mm_envs.load_scenario(name)
    rng = np.random.default_rng(1)
    x = sc.initial_state() + rng.normal(scale=0.2, size=(8, sc.n_robots, 9))
    u = rng.normal(size=(8, sc.n_robots, 4))
    xdot = state_derivative(sc, x, u)
    eps = 1e-6
    fd = (body_centers(sc, x + eps * xdot) - body_centers(sc, x - eps * xdot)) / (2 * eps)
    np.testing.assert_allclose(body_center_velocities(sc, x), fd, rtol=1e-6, atol=1e-7)
    # the platform centre obeys the platform model of Section 2.1
    th1, v, w1 = x[..., 2], x[..., 5], x[..., 6]
    l0 = sc.robot.platform_length
    vc = body_center_velocities(sc, x)[..., 0, :]
    np.testing.assert_allclose(vc[..., 0], v * np.cos(th1) - 0.5 * l0 * w1 * np.sin(th1), atol=1e-12)
    np.testing.assert_allclose(vc[..., 1], v * np.sin(th1) + 0.5 * l0 * w1 * np.cos(th1), atol=1e-12)


# --------------------------------------------------------------------------- L and u


def test_gradient_matches_central_differences(run):
    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    for x in _states_in_domain(run, 6, seed=2):
        g = ctrl.gradient(x)
        fd = np.empty_like(x)
        for i in range(sc.n_robots):
            for k in range(9):
                h = 1e-6 * max(1.0, abs(x[i, k]))
                xp, xm = x.copy(), x.copy()
                xp[i, k] += h
                xm[i, k] -= h
                fd[i, k] = (ctrl.lyapunov(xp) - ctrl.lyapunov(xm)) / (2 * h)
        scale = np.abs(g).max()
        np.testing.assert_allclose(g, fd, atol=2e-6 * scale, rtol=1e-5)


def test_lyapunov_rate_is_minus_sum_delta_w_squared(run):
    """dL/dt = grad L . f(x) = -sum delta w^2 (docs/model.md), relative error < 1e-9."""
    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    x = _states_in_domain(run, 40, seed=3)
    delta = scenario_params(sc)[6]
    expected = -np.sum(delta * x[..., 5:] ** 2, axis=(-2, -1))
    rate = ctrl.lyapunov_rate(x)
    np.testing.assert_allclose(rate, expected, rtol=1e-9)
    # and independently of the hand-written gradient: L along the flow, by differences
    u = ctrl.accelerations(x)
    f = state_derivative(sc, x, u)
    eps = 1e-6
    fd = (ctrl.lyapunov(x + eps * f) - ctrl.lyapunov(x - eps * f)) / (2 * eps)
    np.testing.assert_allclose(fd, expected, rtol=1e-4, atol=1e-6 * np.abs(ctrl.lyapunov(x)).max())


def test_controller_vanishes_at_the_target_posture():
    for name in PAPER:
        sc = mm_envs.load_scenario(name)
        ctrl = mm_envs.LyapunovController(sc)
        xe = sc.target_state()
        assert ctrl.lyapunov(xe) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(ctrl.accelerations(xe), 0.0, atol=1e-12)
        assert ctrl.lyapunov(sc.initial_state()) > 0


def test_h_is_the_velocity_gradient_factor(run):
    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    x = _states_in_domain(run, 5, seed=4)
    np.testing.assert_allclose(ctrl.gradient(x)[..., 5:], ctrl.h(x) * x[..., 5:], rtol=1e-14)
    assert np.all(ctrl.h(x) >= 1.0)


def test_batch_equals_one_call_per_state(run):
    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    x = _states_in_domain(run, 6, seed=5).reshape(2, 3, sc.n_robots, 9)
    L, u, g = ctrl.lyapunov(x), ctrl.accelerations(x), ctrl.gradient(x)
    av = mm_envs.core.avoidance(sc, x)
    assert L.shape == (2, 3) and u.shape == (2, 3, sc.n_robots, 4) and g.shape == x.shape
    for a in range(2):
        for b in range(3):
            assert L[a, b] == ctrl.lyapunov(x[a, b])
            np.testing.assert_array_equal(u[a, b], ctrl.accelerations(x[a, b]))
            np.testing.assert_array_equal(g[a, b], ctrl.gradient(x[a, b]))
            one = mm_envs.core.avoidance(sc, x[a, b])
            for fam in mm_envs.FAMILIES:
                np.testing.assert_array_equal(av[fam][a, b], one[fam])


def test_closed_loop_and_parallel_path_agree_with_the_pieces(run):
    from mm_envs.core.layout import pack_params, unpack_params
    from mm_envs.core.parallel import closed_loop_rhs_parallel

    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    x = _states_in_domain(run, 7, seed=6)
    offset = np.random.default_rng(7).normal(size=(7, sc.n_robots, 4))
    xdot, u = ctrl.closed_loop(x, offset)
    np.testing.assert_allclose(u, ctrl.accelerations(x) + offset, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(xdot, state_derivative(sc, x, u), rtol=1e-12, atol=1e-12)
    flat = pack_params(scenario_params(sc))
    for a, b in zip(unpack_params(flat), scenario_params(sc), strict=True):
        np.testing.assert_array_equal(a, b)
    xd2, u2 = np.empty_like(x), np.empty_like(u)
    closed_loop_rhs_parallel(flat, np.ascontiguousarray(x), offset, xd2, u2)
    np.testing.assert_allclose(xd2, xdot, rtol=1e-12, atol=1e-12)


def test_avoidance_shapes_and_minima_agree():
    sc = mm_envs.load_scenario("scenario2")
    x = sc.initial_state()
    av = mm_envs.core.avoidance(sc, x)
    n, q, K = 4, 1, 8
    shapes = {
        "walls": (n, 8),
        "obstacles": (n, 3, q),
        "bay_lines": (n, 3, K),
        "antitargets": (n, 3, n - 1),
        "moving": (n, 3, n - 1, 3),
        "singularities": (n, 3),
        "speeds": (n, 4),
    }
    assert {k: v.shape for k, v in av.items()} == shapes
    mins = mm_envs.avoidance_minima(sc, x)
    for f, fam in enumerate(mm_envs.FAMILIES):
        np.testing.assert_allclose(mins[:, f], av[fam].reshape(n, -1).min(axis=1), rtol=1e-14)
    # MO is symmetric: body m of i vs body u of j equals body u of j vs body m of i
    mo = av["moving"]
    assert mo[0, 1, 0, 2] == pytest.approx(mo[1, 2, 0, 1], rel=1e-14)


def test_bay_line_uses_the_clipped_closest_point():
    """Erratum 4: beyond a segment's end the distance is to the end point, not the line."""
    sc = mm_envs.load_scenario("scenario1")
    a1, b1, a2, b2 = sc.robots[0].bay[0]
    r1 = sc.robot.protective_radii[0]
    # place the platform centre far beyond the segment's end, on the line's extension
    d = np.array([a2 - a1, b2 - b1]) / math.hypot(a2 - a1, b2 - b1)
    pc = np.array([a2, b2]) + 3.0 * d - np.array([0.0, 6.0])
    x = sc.initial_state()
    x[0, 0:2] = pc + (x[0, 0:2] - body_centers(sc, x)[0, 0])
    ls = mm_envs.core.avoidance(sc, x)["bay_lines"][0, 0, 0]
    assert ls == pytest.approx(0.5 * (np.sum((pc - [a2, b2]) ** 2) - r1**2), rel=1e-12)


# --------------------------------------------------------------------------- closed loop


def test_lyapunov_never_increases_along_the_paper_scenarios(run):
    L = run.lyapunov
    assert np.all(np.diff(L) <= 1e-9 * np.maximum(1.0, L[:-1]))
    assert np.all(run.lyapunov_rate <= 1e-9 * np.maximum(1.0, np.abs(L)))
    assert L[-1] < 1e-3 * L[0]


def test_paper_scenarios_park_as_specified(run):
    """docs/model.md, parked: every robot parks (0.1 m, 0.1 rad) and stays; D(L) never left."""
    assert run.parked.all(), run.table()
    pos, ang = posture_errors(run.scenario, run.states[-10:])
    assert np.all(pos <= 0.1) and np.all(np.abs(ang) <= 0.1)
    assert run.avoidance_minima.min() > 0.0
    expected = {"scenario1": (15.0, 30.0), "scenario2": (9.0, 18.0)}[run.scenario.name]
    t_all = np.nanmax(run.parking_times)
    assert expected[0] <= t_all <= expected[1], run.table()
    # the speeds have died out
    assert np.abs(run.states[-1, :, 5:]).max() < 0.05


def test_tighter_tolerances_agree(run):
    """The adaptive integrator converges: the final state barely depends on rtol."""
    fine = mm_envs.simulate(run.scenario, duration=20.0, options=IntegratorOptions(rtol=1e-10, atol=1e-12))
    k = fine.times.size
    np.testing.assert_allclose(run.states[k - 1], fine.states[-1], atol=1e-4)


def test_open_loop_into_a_wall_is_reported_not_hidden():
    sc = mm_envs.load_scenario("scenario1")
    x = sc.initial_state()
    x[:, 5:] = 0.0
    offset = np.zeros((sc.n_robots, 4))
    offset[:, 0] = -5.0  # reverse hard towards the left wall
    frozen = np.zeros(sc.n_robots, dtype=np.bool_)
    stats = np.zeros(4)
    status, _ = integrate_interval(
        x,
        0.0,
        10.0,
        1e-3,
        scenario_params(sc),
        MODE_OPEN_LOOP,
        offset,
        frozen,
        IntegratorOptions().as_array(),
        np.empty_like(x),
        stats,
    )
    assert status == STATUS_LEFT_DOMAIN


def test_frozen_robots_do_not_move():
    sc = mm_envs.load_scenario("scenario2")
    x = sc.initial_state()
    x0 = x.copy()
    frozen = np.array([True, False, False, False])
    stats = np.zeros(4)
    from mm_envs.core.integrator import MODE_LBCS

    status, _ = integrate_interval(
        x,
        0.0,
        0.5,
        1e-3,
        scenario_params(sc),
        MODE_LBCS,
        np.zeros((4, 4)),
        frozen,
        IntegratorOptions().as_array(),
        np.empty_like(x),
        stats,
    )
    assert status == 0
    np.testing.assert_array_equal(x[0], x0[0])
    assert np.abs(x[1:] - x0[1:]).max() > 0.1


def test_simulate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        mm_envs.simulate("scenario1", duration=-1.0)
    with pytest.raises(ValueError, match="dt"):
        mm_envs.simulate("scenario1", duration=1.0, dt=0.0)
    with pytest.raises(ValueError, match="rtol"):
        IntegratorOptions(rtol=float("nan"))


def test_trajectory_save_round_trip(tmp_path, run):
    npz, js = run.save(tmp_path)
    data = np.load(npz)
    np.testing.assert_array_equal(data["states"], run.states)
    assert list(data["families"]) == list(mm_envs.FAMILIES)
    import json

    summary = json.loads(js.read_text())
    assert summary["all_parked"] is True
    assert [r["name"] for r in summary["robots"]] == list(run.scenario.robot_names)


def test_safety_filter_keeps_lyapunov_decreasing_under_random_residuals():
    """u = u_LbCS + r with r projected at every integrator stage: L never increases."""
    from mm_envs.core.integrator import MODE_LBCS, MODE_LBCS_FILTERED

    sc = mm_envs.load_scenario("scenario2")
    ctrl = mm_envs.LyapunovController(sc)
    rng = np.random.default_rng(8)
    frozen = np.zeros(sc.n_robots, dtype=np.bool_)
    increases = {}
    # start near the parking posture, where L is small and a residual matters most
    x_near = mm_envs.simulate(sc, duration=12.0).states[-1]
    for mode in (MODE_LBCS, MODE_LBCS_FILTERED):
        x = x_near.copy()
        opts = IntegratorOptions(safety_kappa=0.5).as_array()
        h, L, worst = 1e-3, [ctrl.lyapunov(x)], 0.0
        for _ in range(200):
            offset = rng.uniform(-1.0, 1.0, size=(sc.n_robots, 4)) * np.array([5.0, 10.0, 2.0, 2.0])
            stats = np.zeros(4)
            status, h = integrate_interval(
                x, 0.0, 0.05, h, scenario_params(sc), mode, offset, frozen, opts, np.empty_like(x), stats
            )
            if status != 0:
                break
            L.append(ctrl.lyapunov(x))
            worst = max(worst, L[-1] - L[-2])
        increases[mode] = worst
    assert increases[MODE_LBCS_FILTERED] <= 1e-9 * max(1.0, L[0])
    assert increases[MODE_LBCS] > 1e-3  # the unfiltered residual does push L up


def test_safety_filter_is_a_projection_onto_the_half_space(run):
    """The filtered residual satisfies sum h r w <= kappa sum delta w^2 and moves minimally."""
    from mm_envs.core.filters import safety_filter
    from mm_envs.core.lyapunov import lyapunov_core, make_workspace

    sc = run.scenario
    ctrl = mm_envs.LyapunovController(sc)
    x = _states_in_domain(run, 20, seed=9)
    r = np.random.default_rng(10).normal(scale=5.0, size=x.shape[:2] + (4,))
    delta = scenario_params(sc)[6]
    kappa = 0.3
    eps = 1e-6  # the continuity scaling only acts for |h w| < eps: not at these states
    for b in range(x.shape[0]):
        ws = make_workspace(sc.n_robots)
        lyapunov_core(x[b], scenario_params(sc), True, ws)
        rf = np.empty((sc.n_robots, 4))
        safety_filter(x[b], scenario_params(sc), ws, kappa, eps, r[b], rf)
        hw = ctrl.h(x[b]) * x[b, :, 5:]
        assert np.all(np.linalg.norm(hw, axis=-1) > eps)
        bound = kappa * np.sum(delta * x[b, :, 5:] ** 2, axis=-1)
        lhs = np.sum(hw * rf, axis=-1)
        assert np.all(lhs <= bound + 1e-9 * (1 + np.abs(bound)))
        inside = np.sum(hw * r[b], axis=-1) <= bound
        np.testing.assert_allclose(rf[inside], r[b][inside], atol=1e-12)
        # outside, the correction is along h * w and lands on the boundary (a projection)
        np.testing.assert_allclose(lhs[~inside], bound[~inside], rtol=1e-9, atol=1e-9)
        d = r[b] - rf
        cross = d[:, :, None] * hw[:, None, :] - d[:, None, :] * hw[:, :, None]
        np.testing.assert_allclose(cross, 0.0, atol=1e-9 * (1 + np.abs(d).max() * np.abs(hw).max()))
        xdot, _ = ctrl.closed_loop(x[b], rf)
        rate = np.sum(ctrl.gradient(x[b]) * xdot)
        assert rate <= -(1 - kappa) * np.sum(delta * x[b, :, 5:] ** 2) + 1e-8 * (1 + abs(rate))
    # near rest the filtered residual shrinks continuously to 0, staying in the half-space
    xs = x[0].copy()
    xs[:, 5:] *= 1e-4 / np.abs(xs[:, 5:]).max()
    ws = make_workspace(sc.n_robots)
    lyapunov_core(xs, scenario_params(sc), True, ws)
    rf = np.empty((sc.n_robots, 4))
    safety_filter(xs, scenario_params(sc), ws, kappa, 0.01, r[0], rf)
    assert np.abs(rf).max() < 0.05 * np.abs(r[0]).max()
    hw = ctrl.h(xs) * xs[:, 5:]
    assert np.all(np.sum(hw * rf, axis=-1) <= kappa * np.sum(delta * xs[:, 5:] ** 2, axis=-1) + 1e-15)


def test_event_options_end_a_failing_interval_early_and_leave_the_closed_loop_alone():
    """h_event / domain_margin turn a residual pushed across a barrier into a quick event."""
    from mm_envs.core.integrator import MODE_LBCS, STATUS_STEP_TOO_SMALL

    sc = mm_envs.load_scenario("scenario2")
    offset = np.tile([5.0, 0.0, 0.0, 0.0], (sc.n_robots, 1))  # full throttle past v_max
    frozen = np.zeros(sc.n_robots, dtype=np.bool_)
    results = {}
    for name, opts in (("plain", IntegratorOptions()), ("event", IntegratorOptions(h_event=1e-6, domain_margin=1e-6))):
        x = sc.initial_state()
        stats = np.zeros(4)
        status, _ = integrate_interval(
            x, 0.0, 0.05, 1e-3, scenario_params(sc), MODE_LBCS, offset, frozen, opts.as_array(), np.empty_like(x), stats
        )
        results[name] = (status, stats[0], mm_envs.avoidance_minima(sc, x).min())
    assert results["plain"][0] == STATUS_STEP_TOO_SMALL
    assert results["event"][0] == STATUS_LEFT_DOMAIN
    assert results["event"][1] < 0.7 * results["plain"][1]
    assert 0.0 < results["event"][2] and results["plain"][2] > 0.0  # both stop inside D(L)
    for name in PAPER:
        a = mm_envs.simulate(name, duration=30.0)
        b = mm_envs.simulate(name, duration=30.0, options=IntegratorOptions(h_event=1e-6, domain_margin=1e-6))
        np.testing.assert_array_equal(a.states, b.states)


def test_speed_guard_fades_only_components_pushing_towards_a_bound():
    from mm_envs.core.filters import speed_guard

    sc = mm_envs.load_scenario("scenario1")
    bounds = np.asarray(sc.robot.speed_bounds)
    g = 0.19  # acts once |w| > 0.9 b, zero push once U <= U_g / 5
    x = sc.initial_state()
    r = np.array([[3.0, -4.0, 1.5, -0.5], [-2.0, 2.0, -1.0, 1.0]])
    out = np.empty_like(r)
    x[:, 5:] = 0.5 * bounds  # far from every bound: unchanged
    speed_guard(x, scenario_params(sc), g, r, out)
    np.testing.assert_array_equal(out, r)
    for frac in (0.92, 0.97, 0.985, 0.999, 1.0):
        x[0, 5:] = frac * bounds * np.sign(r[0])  # robot 0: every component pushes outwards
        x[1, 5:] = frac * bounds * np.sign(r[1]) * -1.0  # robot 1: every component pulls back
        speed_guard(x, scenario_params(sc), g, r, out)
        expect = min(1.0, max(0.0, 1.25 * (1.0 - frac**2) / g - 0.25))
        np.testing.assert_allclose(out[0], r[0] * expect, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(out[1], r[1])
    assert np.all(out[0] == 0.0)  # at the bound nothing pushes further


def test_speed_guard_keeps_rates_inside_their_bounds_under_random_residuals():
    """Random residuals at the full default acceleration limits carry Scenario 2's speeds
    across their bounds within a fraction of a second; guarded, never (and L may rise)."""
    from mm_envs.core.integrator import MODE_LBCS

    sc = mm_envs.load_scenario("scenario2")
    ctrl = mm_envs.LyapunovController(sc)
    frozen = np.zeros(sc.n_robots, dtype=np.bool_)
    bounds = np.asarray(sc.robot.speed_bounds)
    status_of = {}
    for guard in (0.0, 0.2):
        rng = np.random.default_rng(4)
        x = sc.initial_state()
        opts = IntegratorOptions(speed_guard=guard, max_steps=200_000).as_array()
        h, L, status, worst_rate = 1e-3, [ctrl.lyapunov(x)], 0, 0.0
        for _ in range(20):
            offset = rng.uniform(-1.0, 1.0, size=(sc.n_robots, 4)) * np.array([5.0, 10.0, 2.0, 2.0])
            status, h = integrate_interval(
                x, 0.0, 0.05, h, scenario_params(sc), MODE_LBCS, offset, frozen, opts, np.empty_like(x), np.zeros(4)
            )
            if status != 0:
                break
            L.append(ctrl.lyapunov(x))
            worst_rate = max(worst_rate, float((np.abs(x[:, 5:]) / bounds).max()))
        status_of[guard] = status
        if guard > 0.0:
            assert status == 0 and worst_rate < 1.0
            assert max(np.diff(L)) > 0.0  # the guard does not make L decrease
    assert status_of[0.0] != 0  # unguarded, the residual leaves D(L)
