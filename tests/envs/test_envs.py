"""Environments: API conformance (Gymnasium, PettingZoo, SB3), determinism, pickling,
zero residual == simulate(), finite observations, vector == separate envs, bad inputs."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import mm_envs
import mm_envs.envs
from mm_envs.core.layout import scenario_params
from mm_envs.envs import ENV_IDS, MMParkingEnv, parallel_env
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.task import VIOLATIONS

SCENARIOS = mm_envs.bundled_scenarios()
MODES = ("acceleration", "residual")


def _random_actions(env, rng):
    return {a: rng.uniform(-1.0, 1.0, 4).astype(np.float32) for a in env.agents}


# --------------------------------------------------------------------------- API conformance


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_check_env(env_id: str, mode: str) -> None:
    env = gym.make(env_id, action_mode=mode, time_limit=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (4 * env.unwrapped.task.n,)


def test_registered_ids_also_reachable_by_module_prefix() -> None:
    env = gym.make("mm_envs:MMParking-v1")
    assert isinstance(env.unwrapped, MMParkingEnv)
    assert env.unwrapped.scenario.name == "scenario1"
    assert gym.make("MMParkingRandom-v1").unwrapped.scenario.name == "random1"


def test_import_mm_envs_registers_ids_in_a_fresh_interpreter() -> None:
    code = "import gymnasium as gym, mm_envs; print(gym.make('MMParking-v1').unwrapped.scenario.name); print(mm_envs.parallel_env)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True).stdout
    assert out.splitlines()[0] == "scenario1"


def test_stable_baselines3_check_env() -> None:
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    for env_id in sorted(ENV_IDS):
        sb3.check_env(gym.make(env_id, time_limit=5.0).unwrapped, warn=True)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("mode", MODES)
def test_pettingzoo_parallel_api(scenario: str, mode: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the test passes options={"options": 1}
        parallel_api_test(parallel_env(scenario, action_mode=mode, time_limit=3.0), num_cycles=100)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_pettingzoo_parallel_seed(scenario: str) -> None:
    parallel_seed_test(lambda: parallel_env(scenario, time_limit=3.0))


def test_pettingzoo_aec_api() -> None:
    api_test(mm_envs.envs.env("scenario2", time_limit=2.0), num_cycles=50)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_spaces_identical_for_all_agents_and_observations_inside(scenario: str) -> None:
    env = parallel_env(scenario)
    obs, infos = env.reset(seed=0)
    assert len({env.observation_space(a).shape for a in env.possible_agents}) == 1
    assert env.possible_agents == [f"mm_{i}" for i in range(env.task.n)]
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
        assert set(infos[a]) == {
            "is_success",
            "violation",
            "violation_family",
            "avoidance_minima",
            "cost",
            "lyapunov",
            "reference_action",
            "present",
        }
    assert env.state().shape == env.state_space.shape
    assert env.state_space.contains(env.state())


# --------------------------------------------------------------------------- determinism, pickling


def _rollout_parallel(env, seed: int, steps: int) -> list:
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        if not env.agents:
            out.append(env.reset())
        out.append(env.step(_random_actions(env, rng)))
    return out


@pytest.mark.parametrize("scenario", ["random2", "scenario2"])
@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_rollout(scenario: str, mode: str) -> None:
    a = _rollout_parallel(parallel_env(scenario, action_mode=mode, time_limit=2.0), 7, 60)
    b = _rollout_parallel(parallel_env(scenario, action_mode=mode, time_limit=2.0), 7, 60)
    assert data_equivalence(a, b)


def test_random_starts_depend_on_the_seed_only() -> None:
    env = parallel_env("random4")
    s1 = env.reset(seed=1)[0]
    s2 = env.reset(seed=2)[0]
    s1b = env.reset(seed=1)[0]
    assert data_equivalence(s1, s1b)
    assert not data_equivalence(s1, s2)


def test_pickle_parallel_and_gym_envs() -> None:
    env = parallel_env("scenario2", action_mode="residual", time_limit=3.0)
    env.reset(seed=3)
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.config == env.config
    assert data_equivalence(_rollout_parallel(env, 3, 10), _rollout_parallel(env2, 3, 10))
    g = gym.make("MMParkingRandom-v1").unwrapped
    g2 = pickle.loads(pickle.dumps(g))
    assert data_equivalence(g.reset(seed=5), g2.reset(seed=5))


# --------------------------------------------------------------------------- physics


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_zero_residual_reproduces_simulate(scenario: str) -> None:
    traj = mm_envs.simulate(scenario, duration=60.0)
    env = parallel_env(scenario, action_mode="residual", freeze_parked=False)
    env.reset()
    zero = np.zeros(4, dtype=np.float32)
    k = 0
    worst = 0.0
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: zero for a in env.agents})
        k += 1
        worst = max(worst, float(np.abs(env.task.world.state[0] - traj.states[k]).max()))
        assert all(v < 0 for v in (i["violation_family"] for i in infos.values()))
    assert worst < 1e-6, worst
    assert all(env.task.is_success[0]), "the LbCS parks every robot within 60 s"
    assert 100 < k < traj.times.size
    # default: parked robots freeze; identical to simulate() until the first one parks
    env = parallel_env(scenario, action_mode="residual", finished_agents="leave")
    env.reset()
    k = 0
    while len(env.agents) == env.task.n:
        env.step({a: zero for a in env.agents})
        k += 1
        if len(env.agents) == env.task.n:
            assert np.abs(env.physical_state - traj.states[k]).max() < 1e-6
    assert k > 100


def test_parked_robot_is_frozen_and_success_reported() -> None:
    env = parallel_env("scenario1", action_mode="residual", finished_agents="leave")
    env.reset()
    zero = np.zeros(4, dtype=np.float32)
    parked: dict[str, np.ndarray] = {}
    while env.agents:
        _, rew, term, _, infos = env.step({a: zero for a in env.agents})
        for a in term:
            if term[a]:
                assert infos[a]["is_success"] and infos[a]["violation_family"] == -1
                assert rew[a] > 5.0  # the parking bonus
                parked[a] = env.physical_state[int(a[3:])]
        for a, x in parked.items():
            i = int(a[3:])
            assert np.array_equal(env.physical_state[i], x), "a parked robot stays in place"
            assert not np.any(x[5:]), "and at rest"
    assert set(parked) == set(env.possible_agents)


def test_failure_ends_the_episode_and_names_the_family() -> None:
    env = parallel_env("scenario2")  # acceleration mode: zero action coasts into the bays
    env.reset()
    zero = np.zeros(4, dtype=np.float32)
    for _ in range(200):
        _, rew, term, trunc, infos = env.step({a: zero for a in env.agents})
        if not env.agents:
            break
    assert not env.agents and all(term.values())
    codes = {i["violation_family"] for i in infos.values()} - {-1}
    assert codes and codes <= set(range(len(VIOLATIONS)))
    failed = [a for a, i in infos.items() if i["violation_family"] >= 0]
    assert all(rew[a] < -5.0 for a in failed)
    assert not any(i["is_success"] for i in infos.values())
    # the state stays inside D(L): the failing interval ends at the last state inside
    _, fam = mm_envs.core.lyapunov.lyapunov_terms(env.scenario, env.physical_state)
    assert np.all(fam > 0)


def test_without_end_on_failure_only_the_failing_agent_stops() -> None:
    env = parallel_env("scenario2", end_on_failure=False, time_limit=10.0, finished_agents="leave")
    env.reset()
    zero = np.zeros(4, dtype=np.float32)
    while env.agents:
        _, _, term, _, infos = env.step({a: zero for a in env.agents})
        done = [a for a in term if term[a]]
        if done:
            assert all(infos[a]["violation_family"] >= 0 for a in done)
            assert len(env.agents) == 4 - len(done) or len(env.agents) < 4
            break


def test_action_dict_forms_give_the_same_rollout() -> None:
    """float32 arrays for the live agents (the fast path) and lists for every agent,
    finished ones included (the validating path, which ignores those), step alike."""
    a = parallel_env("scenario2", end_on_failure=False, time_limit=5.0, finished_agents="leave")
    b = parallel_env("scenario2", end_on_failure=False, time_limit=5.0, finished_agents="leave")
    a.reset(seed=3)
    b.reset(seed=3)
    rng = np.random.default_rng(0)
    finished_seen = False
    while a.agents:
        acts = {ag: rng.uniform(-0.2, 0.2, 4).astype(np.float32) for ag in a.possible_agents}
        out_a = a.step({ag: acts[ag] for ag in a.agents})
        finished_seen |= len(b.agents) < 4
        out_b = b.step({ag: acts[ag].tolist() for ag in b.possible_agents})
        for d_a, d_b in zip(out_a[:4], out_b[:4], strict=True):
            assert d_a.keys() == d_b.keys()
            for k in d_a:
                np.testing.assert_array_equal(d_a[k], d_b[k])
        assert a.agents == b.agents
    assert finished_seen
    with pytest.raises(KeyError, match="unknown agent 'robot7'"):
        a.reset(seed=0)
        a.step({**{ag: np.zeros(4) for ag in a.agents}, "robot7": np.zeros(4)})


def test_acceleration_mode_matches_the_core_open_loop_integrator() -> None:
    """Exact angles + Simpson for (x, y) vs the core's DP5(4) in MODE_OPEN_LOOP."""
    from mm_envs.core.integrator import MODE_OPEN_LOOP, IntegratorOptions, integrate_interval

    sc = mm_envs.load_scenario("scenario1")
    rng = np.random.default_rng(0)
    env = parallel_env(sc, time_limit=1.0)
    for _ in range(5):
        env.reset()
        x0 = env.physical_state
        a = rng.uniform(-1, 1, (sc.n_robots, 4))
        env.step({ag: a[i] for i, ag in enumerate(env.agents)})
        ref = x0.copy()
        opts = IntegratorOptions(rtol=1e-12, atol=1e-12).as_array()
        u = a * np.array(env.config.action_scale)
        status, _ = integrate_interval(
            ref,
            0.0,
            env.config.dt,
            1e-3,
            scenario_params(sc),
            MODE_OPEN_LOOP,
            u,
            np.zeros(sc.n_robots, bool),
            opts,
            np.zeros_like(ref),
            np.zeros(4),
        )
        assert status == 0
        err = np.abs(env.physical_state - ref).max()
        assert err < 1e-6, err  # Simpson, one panel per 0.05 s: sub-micrometre


def test_rewards_follow_the_documented_formula() -> None:
    env = parallel_env("scenario1", action_mode="residual", reward_weights={"progress": 2.0, "effort": 0.5})
    _, infos = env.reset()
    L0 = {a: i["lyapunov"] for a, i in infos.items()}
    act = {a: np.full(4, 0.5, dtype=np.float32) for a in env.agents}
    _, rew, _, _, infos = env.step(act)
    for a in rew:
        expect = 2.0 * (np.log1p(L0[a]) - np.log1p(infos[a]["lyapunov"])) - 0.5 * 0.25
        assert rew[a] == pytest.approx(expect, rel=1e-9, abs=1e-12)
        assert infos[a]["cost"] in (0.0, 1.0)
        np.testing.assert_array_equal(infos[a]["reference_action"], 0.0)  # residual mode
    env = parallel_env("scenario1", action_mode="residual", reward_weights={"effort": 0.0, "progress_offset": 0.01})
    _, infos = env.reset()
    L0 = {a: i["lyapunov"] for a, i in infos.items()}
    _, rew, _, _, infos = env.step(act)
    for a in rew:
        expect = np.log(0.01 + L0[a]) - np.log(0.01 + infos[a]["lyapunov"])
        assert rew[a] == pytest.approx(expect, rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="reward_weights.progress_offset must be positive, got 0.0"):
        parallel_env("scenario1", reward_weights={"progress_offset": 0.0})


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scenario=st.sampled_from(SCENARIOS),
    mode=st.sampled_from(MODES),
    seed=st.integers(0, 2**31 - 1),
    amplitude=st.sampled_from([0.05, 0.3, 1.0]),
)
def test_random_actions_never_give_nan(scenario: str, mode: str, seed: int, amplitude: float) -> None:
    env = parallel_env(scenario, action_mode=mode, time_limit=1.0)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(3):  # episodes
        steps = 0
        while env.agents:
            actions = {a: amplitude * rng.uniform(-1.0, 1.0, 4) for a in env.agents}
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            for a, o in obs.items():
                assert np.all(np.isfinite(o)) and np.all(np.abs(o) <= 1.0)
                assert np.isfinite(rew[a])
                assert np.all(np.isfinite(infos[a]["reference_action"]))
                assert np.isfinite(infos[a]["lyapunov"])
        assert steps <= env.config.step_limit
        env.reset()


# --------------------------------------------------------------------------- vector env


def _step_both(vec, sync, rng: np.random.Generator) -> tuple[tuple, np.ndarray]:
    """One step of both vector envs with the same random actions; their results must be equal."""
    a = (0.3 * rng.uniform(-1, 1, vec.action_space.shape)).astype(np.float32)
    r1, r2 = vec.step(a), sync.step(a)
    for x, y, what in zip(r1, r2, ("obs", "reward", "terminated", "truncated", "info"), strict=True):
        assert data_equivalence(x, y), what
    return r1, a


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_mode": "residual"},
        {"scenario": "random2", "time_limit": 1.0},
        {"scenario": "scenario2", "end_on_failure": False},
        # the filter state and the shaping potential: per sub-env, restarted at each autoreset
        {
            "scenario": "random2",
            "time_limit": 1.0,
            "action_mode": "residual",
            "action_filter": 0.5,
            "reward_weights": {"shaping": 1.0, "shaping_gamma": 0.99},
        },
    ],
)
def test_vector_env_equals_separate_envs(kwargs: dict) -> None:
    B = 4
    vec = gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="sync", **kwargs)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert data_equivalence(vec.reset(seed=11), sync.reset(seed=11))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        r1, _ = _step_both(vec, sync, rng)
        ends += int(r1[2].sum() + r1[3].sum())
    if kwargs.get("scenario") == "random2":
        assert ends > 0  # autoresets were exercised


def test_vector_env_parallel_matches_serial() -> None:
    from mm_envs.envs.vector import MMParkingVectorEnv

    a = MMParkingVectorEnv(8, scenario="random1", parallel=False)
    b = MMParkingVectorEnv(8, scenario="random1", parallel=True)
    assert data_equivalence(a.reset(seed=2), b.reset(seed=2))
    rng = np.random.default_rng(1)
    for _ in range(20):
        act = rng.uniform(-1, 1, a.action_space.shape)
        assert data_equivalence(a.step(act), b.step(act))


# --------------------------------------------------------------------------- bad input


def test_bad_actions_raise_clear_errors() -> None:
    env = parallel_env("scenario1")
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step({"mm_0": np.zeros(3), "mm_1": np.zeros(4)})
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step({"mm_0": np.array([0.0, np.nan, 0.0, 0.0]), "mm_1": np.zeros(4)})
    with pytest.raises(ValueError, match="no action for live agent"):
        env.step({"mm_0": np.zeros(4)})
    with pytest.raises(KeyError, match="unknown agent 'robot7'"):
        env.step({"robot7": np.zeros(4)})
    g = gym.make("MMParking-v1").unwrapped
    g.reset()
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        g.step(np.zeros(4))
    with pytest.raises(ValueError, match="NaN or inf"):
        g.step(np.full(8, np.inf))
    v = gym.make_vec("MMParking-v1", num_envs=2, vectorization_mode="vector_entry_point")
    v.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 8\)"):
        v.step(np.zeros(8))


def test_bad_construction_raises_clear_errors() -> None:
    with pytest.raises(FileNotFoundError, match="unknown scenario 'nope'"):
        parallel_env("nope")
    with pytest.raises(TypeError, match=r"got an unexpected keyword argument 'colour'; known: \[.*'time_limit'"):
        gym.make("MMParking-v1", colour="red")
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'time_limt'"):
        parallel_env("scenario1", time_limt=3.0)
    with pytest.raises(ValueError, match="action_mode must be one of"):
        parallel_env("scenario1", action_mode="torque")
    with pytest.raises(ValueError, match="action_scale"):
        parallel_env("scenario1", action_scale=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="freeze_parked=False needs action_mode='residual'"):
        parallel_env("scenario1", freeze_parked=False)
    with pytest.raises(ValueError, match="no \\[random_start\\] table"):
        parallel_env("scenario1", random_start=True)
    with pytest.raises(TypeError, match="reward_weights: unknown key"):
        parallel_env("scenario1", reward_weights={"bonus": 1.0})
    for bad in (1.0, -0.1, float("nan"), True):
        with pytest.raises(ValueError, match=r"action_deadband must be a number in \[0, 1\), got"):
            parallel_env("scenario1", action_deadband=bad)
    with pytest.raises(ValueError, match=r"reward_weights.guide must be a finite number, got inf"):
        parallel_env("scenario1", reward_weights={"guide": float("inf")})


def test_speed_guard_option() -> None:
    with pytest.raises(ValueError, match=r"speed_guard=0.2 needs action_mode='residual'"):
        parallel_env("scenario1", speed_guard=0.2)
    for bad in (-0.1, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match=r"speed_guard must be a number in \[0, 1\], got"):
            parallel_env("scenario1", action_mode="residual", speed_guard=bad)
    # zero residuals: the guard has nothing to scale, the rollout is the LbCS's exactly
    states = []
    for guard in (0.0, 0.3):
        env = parallel_env("scenario2", action_mode="residual", speed_guard=guard)
        env.reset(seed=0)
        for _ in range(10):
            env.step({a: np.zeros(4, dtype=np.float32) for a in env.agents})
        states.append(env.physical_state)
    np.testing.assert_array_equal(states[0], states[1])
    # random residuals in Scenario 2 cross a speed bound in the first steps; guarded, never
    for guard, expect_violation in ((0.0, True), (0.2, False)):
        env = parallel_env("scenario2", action_mode="residual", speed_guard=guard, max_episode_steps=40)
        rng = np.random.default_rng(1)
        env.reset(seed=1)
        violated = False
        while env.agents:
            _, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})
            violated |= any(i["violation_family"] >= 0 for i in infos.values())
        assert violated == expect_violation


@pytest.mark.parametrize("mode", MODES)
def test_action_deadband_maps_the_band_to_zero_and_keeps_the_limits(mode: str) -> None:
    def rollout(deadband: float, value: float) -> tuple[np.ndarray, list[float]]:
        env = parallel_env("scenario1", action_mode=mode, action_deadband=deadband)
        env.reset(seed=0)
        rewards = []
        for _ in range(5):
            _, rew, _, _, _ = env.step({a: np.full(4, value, dtype=np.float32) for a in env.agents})
            rewards.append(sum(rew.values()))
        return env.physical_state, rewards

    zero, _ = rollout(0.0, 0.0)
    inside, _ = rollout(0.25, 0.2)
    np.testing.assert_array_equal(inside, zero)  # |a| <= d is exactly a zero action
    half, r_half = rollout(0.0, 0.5)
    mapped, r_mapped = rollout(0.25, 0.625)  # (0.625 - 0.25) / 0.75 = 0.5, exact in binary
    np.testing.assert_allclose(mapped, half, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r_mapped, r_half, rtol=0, atol=1e-12)  # the effort term sees the mapped action
    assert not np.allclose(half, zero)
    full, _ = rollout(0.0, 1.0)
    full_db, _ = rollout(0.25, 1.0)
    np.testing.assert_array_equal(full_db, full)  # the limits stay the limits


def test_start_outside_domain_is_rejected_with_the_family() -> None:
    env = parallel_env("scenario1")
    x = env.scenario.initial_state()
    x[0, 5] = 20.0  # v above v_max = 10 m/s
    with pytest.raises(mm_envs.ScenarioError, match="speeds"):
        env.reset(options={"state": x})
    with pytest.raises(ValueError, match=r"shape \(2, 9\)"):
        env.reset(options={"state": x[0]})
    g = gym.make("MMParking-v1").unwrapped
    with pytest.raises(mm_envs.ScenarioError, match="outside D\\(L\\)"):
        g.reset(options={"state": x})
    with pytest.raises(ValueError, match="has 4 robots but this environment was built for 2"):
        g.reset(options={"scenario": "scenario2"})


def test_exact_start_and_scenario_option() -> None:
    env = parallel_env("scenario1")
    x = env.scenario.initial_state()
    x[:, 5] = 1.0
    env.reset(options={"state": x})
    np.testing.assert_array_equal(env.physical_state, x)
    env.reset(options={"scenario": "random2"})
    assert env.scenario.name == "random2"


def test_config_defaults_documented() -> None:
    c = EnvConfig()
    assert (c.position_tolerance, c.angle_tolerance, c.speed_tolerance) == (0.1, 0.1, 0.1)
    assert c.step_limit == 1200 and c.dt == 0.05


# --------------------------------------------------------------------------- rendering


def test_render_rgb_array_and_record_video(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    env = parallel_env("scenario2", render_mode="rgb_array")
    assert env.metadata["render_fps"] == pytest.approx(20.0)
    env.reset()
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    g = gym.make("MMParking-v1", render_mode="rgb_array")
    g.reset()
    assert g.render().shape == frame.shape
    pytest.importorskip("moviepy")
    rec = gym.wrappers.RecordVideo(
        gym.make("MMParking-v1", render_mode="rgb_array", time_limit=0.5), str(tmp_path), episode_trigger=lambda e: True
    )
    rec.reset(seed=0)
    done = False
    while not done:
        _, _, te, tr, _ = rec.step(np.zeros(8, dtype=np.float32))
        done = te or tr
    rec.close()
    assert list(tmp_path.glob("*.mp4"))


def test_cli_render_writes_a_gif(tmp_path) -> None:
    pytest.importorskip("imageio")
    from mm_envs.cli import main

    out = tmp_path / "run.gif"
    assert main(["render", "random1", "--policy", "random", "--out", str(out), "--time-limit", "1", "--seed", "0"]) == 0
    assert out.stat().st_size > 0


@pytest.mark.parametrize("scenario", ["random1", "random2", "random4"])
def test_zero_residual_never_reports_a_violation_from_random_starts(scenario):
    """The LbCS keeps x in D(L): the residual env's event options must not flag it."""
    env = mm_envs.parallel_env(scenario=scenario, action_mode="residual", time_limit=20.0)
    violations = []
    for seed in range(6):
        env.reset(seed=seed)
        while env.agents:
            _, _, _, _, infos = env.step({a: np.zeros(4, np.float32) for a in env.agents})
            violations += [
                VIOLATIONS[inf["violation_family"]] for inf in infos.values() if inf["violation_family"] >= 0
            ]
    assert violations == []


@pytest.mark.parametrize("mode", ["NEXT_STEP", "SAME_STEP", "DISABLED"])
def test_vector_env_equals_sync_vector_env_in_every_autoreset_mode(mode: str) -> None:
    B = 4
    am = gym.vector.AutoresetMode[mode]
    kw = {"scenario": "random2", "time_limit": 1.0}
    vec = gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point", autoreset_mode=am, **kw)
    sync = gym.make_vec(
        "MMParking-v1", num_envs=B, vectorization_mode="sync", vector_kwargs={"autoreset_mode": am}, **kw
    )
    assert vec.autoreset_mode == am and vec.metadata["autoreset_mode"] == am
    assert data_equivalence(vec.reset(seed=5), sync.reset(seed=5))
    rng = np.random.default_rng(2)
    ends = 0
    saw_final = False
    for _ in range(80):
        r1, a = _step_both(vec, sync, rng)
        saw_final |= "final_obs" in r1[4]
        ended = r1[2] | r1[3]
        ends += int(ended.sum())
        if am == gym.vector.AutoresetMode.DISABLED and ended.any():
            with pytest.raises(RuntimeError, match="reset them first"):
                vec.step(a)
            opts = {"reset_mask": ended.copy()}
            assert data_equivalence(vec.reset(options=dict(opts)), sync.reset(options=dict(opts)))
    assert ends > 0
    assert saw_final == (am == gym.vector.AutoresetMode.SAME_STEP)
