"""Misuse a demanding user would try: each test reproduces one reported defect."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.scenario.geometry import platform_center_to_end_effector

ROOT = Path(__file__).resolve().parents[2]
INTEGRATION = mm_envs.VIOLATIONS.index("integration")


def _start_with_platform(sc: mm_envs.Scenario, i: int, center: tuple[float, float], **rates: float) -> np.ndarray:
    """The scenario's start with robot i's platform centre moved to ``center``; every
    robot at rest except the given rates (v, w1, w2, w3)."""
    x = sc.initial_state()
    x[:, 5:] = 0.0
    x[i, :2] = platform_center_to_end_effector(center, x[i, 2:5], sc.robot)
    for k, name in enumerate(("v", "w1", "w2", "w3")):
        x[i, 5 + k] = rates.get(name, 0.0)
    return x


# ------------------------------------------------------------------ 1. threads


def test_parallel_vector_envs_stepped_from_two_threads_do_not_abort() -> None:
    code = textwrap.dedent(
        """
        import os, threading
        import numpy as np, gymnasium as gym
        import mm_envs, mm_envs.core.parallel, numba
        errors = []
        def work(seed):
            try:
                env = gym.make_vec("MMParking-v1", num_envs=16, vectorization_mode="vector_entry_point",
                                   scenario="random4", action_mode="residual", parallel=True)
                env.reset(seed=seed)
                rng = np.random.default_rng(seed)
                for _ in range(15):
                    env.step(rng.uniform(-0.2, 0.2, env.action_space.shape))
            except Exception as exc:
                errors.append(repr(exc))
        threads = [threading.Thread(target=work, args=(s,)) for s in (0, 1)]
        [t.start() for t in threads]
        [t.join() for t in threads]
        print(numba.threading_layer(), os.environ["OMP_WAIT_POLICY"], errors)
        """
    )
    drop = ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY", "OMP_WAIT_POLICY")
    env = {k: v for k, v in __import__("os").environ.items() if k not in drop}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    layer, wait, errors = res.stdout.split()
    assert layer in ("omp", "workqueue") and wait == "PASSIVE" and errors == "[]", res.stdout


def test_the_passive_wait_is_set_only_when_a_parallel_kernel_is_used() -> None:
    # it reaches every OpenMP runtime loaded later (torch's), so serial use must not set it
    code = textwrap.dedent(
        """
        import os
        import numpy as np, gymnasium as gym
        import mm_envs
        env = mm_envs.batched_parallel_env(4, scenario="scenario1")
        env.reset(seed=0)
        env.step(np.zeros((4, 2, 4)))
        before = os.environ.get("OMP_WAIT_POLICY", "unset")
        gym.make_vec("MMParking-v1", num_envs=4, vectorization_mode="vector_entry_point", parallel=True)
        print(before, os.environ.get("OMP_WAIT_POLICY", "unset"))
        """
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "OMP_WAIT_POLICY"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["unset", "PASSIVE"], res.stdout


# ------------------------------------------------------------------ 2. and 8. no false violations


def _first_step_matches_simulate(sc: mm_envs.Scenario, x0: np.ndarray, **kw: object) -> None:
    """The env's first zero-residual interval from ``x0`` ends as simulate's does: the same
    state, or (where the integrator cannot continue inside D(L)) "integration", never a
    family violation."""
    env = mm_envs.parallel_env(scenario=sc, action_mode="residual", freeze_parked=False, **kw)
    env.reset(options={"state": x0})
    _, _, term, _, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    try:
        ref = mm_envs.simulate(sc, 0.05, dt=0.05, x0=x0).states[-1]
    except mm_envs.IntegrationError:
        assert any(term.values())
        assert {i["violation_family"] for i in infos.values()} <= {-1, INTEGRATION}, infos
        return
    assert not any(term.values()), infos
    assert all(i["violation_family"] == -1 for i in infos.values()), infos
    np.testing.assert_allclose(env.physical_state, ref, rtol=0, atol=1e-7)


def test_robot_at_rest_1_mm_from_the_wall_is_no_violation() -> None:
    sc = mm_envs.load_scenario("scenario1")
    r1 = sc.robot.protective_radii[0]
    x0 = _start_with_platform(sc, 0, (r1 + 1e-3, 3.0))
    _first_step_matches_simulate(sc, x0)


@pytest.mark.parametrize(
    "what",
    ["speed just below v_max", "th3 just below 0", "platform 1 um from a wall", "w1 at 99.998% of its bound"],
)
def test_states_at_the_edge_of_the_domain_run_as_simulate(what: str) -> None:
    sc = mm_envs.load_scenario("scenario1")
    r1 = sc.robot.protective_radii[0]
    vmax, w1max = sc.robot.speed_bounds[:2]
    if what == "speed just below v_max":
        x0 = _start_with_platform(sc, 0, (8.0, 3.0), v=vmax - 1e-9)
    elif what == "th3 just below 0":
        x0 = _start_with_platform(sc, 0, (8.0, 3.0))
        x0[0, 4] = -1e-9
        x0[0, :2] = platform_center_to_end_effector((8.0, 3.0), x0[0, 2:5], sc.robot)
    elif what == "platform 1 um from a wall":
        x0 = _start_with_platform(sc, 0, (r1 + 1e-6, 3.0))
    else:
        x0 = _start_with_platform(sc, 0, (r1 + 6e-4, 3.0), w1=0.99998 * w1max)
    mm_envs.with_start(sc, x0)  # the state lies in D(L): reset accepts it
    _first_step_matches_simulate(sc, x0)


def test_near_boundary_starts_end_as_in_simulate() -> None:
    # episodes under the LbCS from starts near walls: the env ends an episode only where
    # simulate's closed loop leaves D(L) (it never does) or parks
    sc = mm_envs.load_scenario("scenario1")
    r1 = sc.robot.protective_radii[0]
    starts = [
        _start_with_platform(sc, 0, (r1 + 1e-3, 3.0)),
        _start_with_platform(sc, 0, (8.0, r1 + 1e-3)),
        _start_with_platform(sc, 0, (r1 + 5e-3, 6.0), v=-2.0),  # backing into the wall
        _start_with_platform(sc, 0, (r1 + 2e-3, r1 + 2e-3), v=-1.0),  # into the corner
    ]
    for x0 in starts:
        env = mm_envs.parallel_env(scenario=sc, action_mode="residual", freeze_parked=False, time_limit=3.0)
        env.reset(options={"state": x0})
        while env.agents:
            _, _, _, _, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
            assert all(i["violation_family"] == -1 for i in infos.values()), infos
        traj = mm_envs.simulate(sc, 3.0, x0=x0)
        assert traj.avoidance_minima.min() > 0.0
        np.testing.assert_allclose(env.physical_state, traj.states[-1], rtol=0, atol=1e-6)


def test_safety_filter_never_reports_a_family_from_near_boundary_starts() -> None:
    # under the filter L cannot rise, so no avoidance region can be reached
    sc = mm_envs.load_scenario("scenario1")
    r1 = sc.robot.protective_radii[0]
    w1max = sc.robot.speed_bounds[1]
    rng = np.random.default_rng(0)
    for x0 in (
        _start_with_platform(sc, 0, (r1 + 6e-4, 3.0), w1=0.99998 * w1max),
        _start_with_platform(sc, 0, (r1 + 1e-3, 3.0)),
    ):
        env = mm_envs.parallel_env(scenario=sc, action_mode="residual", safety_filter=True, time_limit=2.0)
        env.reset(options={"state": x0})
        while env.agents:
            _, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
            assert all(i["violation_family"] in (-1, INTEGRATION) for i in infos.values()), infos


# ------------------------------------------------------------------ 3. tunnelling


def test_acceleration_mode_does_not_tunnel_through_an_obstacle() -> None:
    # robot 0 at 9.5 m/s heading at Scenario 1's obstacle (centre (12, 15), radius 2); one
    # 1.5 s interval carries it 14 m, through the obstacle to a free state
    sc = mm_envs.load_scenario("scenario1")
    x0 = sc.initial_state()
    x0[:, 5:] = 0.0
    x0[0, 2:5] = (np.pi / 2, 0.0, -0.5)
    x0[0, :2] = platform_center_to_end_effector((12.0, 6.5), x0[0, 2:5], sc.robot)
    x0[0, 5] = 9.5
    x0[1, :2] = platform_center_to_end_effector((4.0, 24.0), x0[1, 2:5], sc.robot)
    env = mm_envs.parallel_env(scenario=sc, dt=1.5, time_limit=30.0)
    env.reset(options={"state": x0})
    _, _, term, _, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
    assert infos["mm_0"]["violation_family"] == mm_envs.VIOLATIONS.index("obstacles"), infos


def test_intervals_at_the_default_dt_are_checked_at_their_end_only() -> None:
    # the sampled check costs nothing where no body can travel r_min within an interval
    from mm_envs.core.layout import P_GEOM, scenario_params
    from mm_envs.envs.physics import _checks_needed

    sc = mm_envs.load_scenario("scenario2")
    geom = scenario_params(sc)[P_GEOM]
    x = sc.initial_state()
    frozen = np.zeros(sc.n_robots, dtype=np.bool_)
    u = np.zeros((sc.n_robots, 4))
    assert _checks_needed(x, u, frozen, geom, 0.05) == 1
    assert _checks_needed(x, u, frozen, geom, 1.5) > 1
    x[0, 5] = 9.5
    assert _checks_needed(x, u, frozen, geom, 1.5) >= 9.5 * 1.5 / 0.6


# ------------------------------------------------------------------ 5. copies keep the episode


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_continue_the_episode_step_for_step(how: str) -> None:
    def clone(e):
        return copy.deepcopy(e) if how == "deepcopy" else pickle.loads(pickle.dumps(e))

    rng = np.random.default_rng(1)
    penv = mm_envs.parallel_env(scenario="scenario1", action_mode="residual")
    penv.reset(seed=3)
    for _ in range(5):
        penv.step({a: rng.uniform(-0.05, 0.05, 4).astype(np.float32) for a in penv.agents})
    twin = clone(penv)
    assert twin.agents == penv.agents and twin.time == penv.time
    for _ in range(10):
        acts = {a: rng.uniform(-0.05, 0.05, 4).astype(np.float32) for a in penv.agents}
        a, b = penv.step(acts), twin.step(acts)
        for x, y in zip(a, b, strict=True):
            assert x.keys() == y.keys()
            for k in x:
                if isinstance(x[k], dict):
                    assert {kk: np.asarray(v).tolist() for kk, v in x[k].items()} == {
                        kk: np.asarray(v).tolist() for kk, v in y[k].items()
                    }
                else:
                    np.testing.assert_array_equal(x[k], y[k])
        if not penv.agents:
            break
    genv = gym.make("MMParking-v1", action_mode="residual")
    genv.reset(seed=0)
    for _ in range(5):
        genv.step(np.full(genv.action_space.shape, 0.02, np.float32))
    gtwin = clone(genv)
    act = np.full(genv.action_space.shape, 0.02, np.float32)
    for _ in range(5):
        o1, r1, *_ = genv.step(act)
        o2, r2, *_ = gtwin.step(act)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


# ------------------------------------------------------------------ 9. smaller items


def test_non_utf8_scenario_file_is_a_scenario_error(tmp_path: Path) -> None:
    p = tmp_path / "latin1.toml"
    p.write_bytes("name = 'caf\xe9'\n".encode("latin-1"))
    with pytest.raises(mm_envs.ScenarioError, match="not UTF-8"):
        mm_envs.load_scenario(p)


def test_parked_robots_action_is_ignored_even_if_nan() -> None:
    env = gym.make("MMParking-v1", action_mode="residual")
    env.reset(seed=0)
    task = env.unwrapped.task
    while task.active[0].all():
        env.step(np.zeros(8, np.float32))
    parked = np.flatnonzero(~task.active[0])
    assert parked.size == 1
    act = np.zeros(8, np.float32)
    act[4 * parked[0] : 4 * parked[0] + 4] = np.nan
    env.step(act)  # no error: the parked robot's slot is ignored
    act[:] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(act)


def test_aec_env_raises_a_bad_action_at_the_offending_agents_step() -> None:
    env = mm_envs.env(scenario="scenario2")
    env.reset(seed=0)
    assert env.agent_selection == "mm_0"
    with pytest.raises(ValueError, match="action of agent 'mm_0' contains NaN"):
        env.step(np.array([np.nan, 0, 0, 0], np.float32))


@pytest.mark.parametrize("bad", [np.array([1j, 0, 0, 0]), np.array(["0.1", "0", "0", "0"]), ["0.1", 0, 0, 0]])
def test_complex_and_string_actions_are_refused(bad: object) -> None:
    env = mm_envs.parallel_env(scenario="scenario1")
    env.reset(seed=0)
    with pytest.raises(TypeError, match="must be real numbers"):
        env.step({a: bad for a in env.agents})
    genv = gym.make("MMParking-v1").unwrapped
    genv.reset(seed=0)
    with pytest.raises(TypeError, match="must be real numbers"):
        genv.step(np.concatenate([np.asarray(bad)] * 2))


def test_numpy_scalars_are_accepted_as_options() -> None:
    env = mm_envs.parallel_env(
        scenario="scenario1", max_episode_steps=np.int64(5), substeps=np.int64(2), end_on_failure=np.bool_(True)
    )
    assert env.config.max_episode_steps == 5 and type(env.config.max_episode_steps) is int
    assert env.config.substeps == 2 and env.config.end_on_failure is True
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: np.zeros(4, np.float32) for a in env.agents})
        steps += 1
    assert steps == 5


def test_vector_env_parallel_flag_is_validated() -> None:
    with pytest.raises(TypeError, match="parallel must be True or False, got 'yes'"):
        gym.make_vec("MMParking-v1", num_envs=2, vectorization_mode="vector_entry_point", parallel="yes")


def test_safety_kappa_without_the_safety_filter_is_an_error() -> None:
    with pytest.raises(ValueError, match="safety_kappa=0.2 has no effect without safety_filter=True"):
        mm_envs.parallel_env(scenario="scenario1", action_mode="residual", safety_kappa=0.2)
    mm_envs.parallel_env(scenario="scenario1", action_mode="residual", safety_filter=True, safety_kappa=0.2)


def test_avoidance_minima_of_a_family_without_terms_is_documented_as_inf() -> None:
    env = mm_envs.parallel_env(scenario="random1")
    _, infos = env.reset(seed=0)
    m = infos["mm_0"]["avoidance_minima"]
    assert np.isinf(m[list(mm_envs.FAMILIES).index("moving")])
    assert "`+inf` for a family without terms" in (ROOT / "docs" / "environments.md").read_text(encoding="utf-8")
