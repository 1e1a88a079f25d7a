"""The agent lifecycle and the numeric infos that the standard MARL wrappers need."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import mm_envs


def test_finished_agents_stay_with_frozen_observation_and_zero_reward() -> None:
    env = mm_envs.parallel_env(scenario="scenario1", action_mode="residual")  # finished_agents="stay"
    env.reset(seed=0)
    zero = {a: np.zeros(4, np.float32) for a in env.possible_agents}
    parked_at: dict[str, int] = {}
    frozen: dict[str, np.ndarray] = {}
    k = 0
    while env.agents:
        assert env.agents == env.possible_agents  # a fixed agent set until the end
        obs, rew, term, trunc, infos = env.step(zero)
        k += 1
        over = not env.agents
        assert all(t == (over and infos[a]["is_success"]) for a, t in term.items()), (k, term)
        for a in env.possible_agents:
            if a in parked_at:
                np.testing.assert_array_equal(obs[a], frozen[a])
                assert rew[a] == 0.0
            elif infos[a]["is_success"]:
                parked_at[a] = k
                frozen[a] = obs[a].copy()
                assert rew[a] > 5.0  # the parking bonus, once
    assert set(parked_at) == set(env.possible_agents)
    assert len(set(parked_at.values())) == 2  # at different steps, one episode end
    assert all(term.values()) and not any(trunc.values())


def test_mixed_endings_on_the_last_step_end_the_episode_for_every_agent() -> None:
    # robot mm_1 parks first; the time limit then falls before mm_0 parks
    env = mm_envs.parallel_env(scenario="scenario1", action_mode="residual", time_limit=22.0)
    env.reset(seed=0)
    zero = {a: np.zeros(4, np.float32) for a in env.possible_agents}
    while env.agents:
        _, _, term, trunc, infos = env.step(zero)
    assert term == {"mm_0": False, "mm_1": True} and trunc == {"mm_0": True, "mm_1": False}
    assert infos["mm_1"]["is_success"] and not infos["mm_0"]["is_success"]


def test_leave_mode_removes_an_agent_when_it_finishes() -> None:
    env = mm_envs.parallel_env(scenario="scenario1", action_mode="residual", finished_agents="leave")
    env.reset(seed=0)
    sizes = set()
    while env.agents:
        env.step({a: np.zeros(4, np.float32) for a in env.agents})
        sizes.add(len(env.agents))
    assert sizes == {2, 1, 0}


def test_infos_are_numbers_and_arrays_only() -> None:
    env = mm_envs.parallel_env(scenario="scenario2")
    _, infos = env.reset(seed=0)
    for _ in range(200):
        _, _, _, _, infos = env.step({a: np.zeros(4, np.float32) for a in env.possible_agents})
        if not env.agents:
            break
    for info in infos.values():
        for k, v in info.items():
            assert isinstance(v, (bool, int, float, np.ndarray)), (k, v)
    codes = [i["violation_family"] for i in infos.values()]
    assert any(c >= 0 for c in codes)  # zero acceleration coasts into a region in Scenario 2
    named = mm_envs.parallel_env(scenario="scenario2", violation_names=True)
    named.reset(seed=0)
    while named.agents:
        _, _, _, _, ninfos = named.step({a: np.zeros(4, np.float32) for a in named.possible_agents})
    for i in ninfos.values():
        assert i["violation_name"] == (mm_envs.VIOLATIONS[i["violation_family"]] if i["violation_family"] >= 0 else "")
    genv = gym.make("MMParking-v1")
    _, info = genv.reset(seed=0)
    assert isinstance(info["violation_family"], int) and info["violation_family"] == -1
    venv = gym.make_vec("MMParking-v1", num_envs=3, vectorization_mode="vector_entry_point")
    _, vinfo = venv.reset(seed=0)
    assert vinfo["violation_family"].dtype == np.int64 and (vinfo["violation_family"] == -1).all()
    assert all(v.dtype != object for k, v in vinfo.items())


def test_pettingzoo_max_cycles_test_and_the_alias() -> None:
    import pytest
    from pettingzoo.test import max_cycles_test

    import mm_envs.envs.mm_parking_v1 as module

    max_cycles_test(module)
    assert mm_envs.parallel_env(max_cycles=7).config.max_episode_steps == 7
    with pytest.raises(TypeError, match="not both"):
        mm_envs.parallel_env(max_cycles=7, max_episode_steps=8)


def test_pettingzoo_api_tests_print_no_warning_of_the_package() -> None:
    import warnings

    from pettingzoo.test import api_test, parallel_api_test

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(mm_envs.parallel_env(scenario="scenario1"), num_cycles=50)
        api_test(mm_envs.env(scenario="scenario1"), num_cycles=50)
    ours = [w for w in caught if "mm_envs" in str(w.filename) or "reset options" in str(w.message)]
    assert not ours, [str(w.message) for w in ours]


def test_residual_mode_guards_the_speed_bounds_by_default() -> None:
    from mm_envs.envs.config import EnvConfig

    assert EnvConfig(action_mode="residual").speed_guard == 0.2
    assert EnvConfig(action_mode="acceleration").speed_guard == 0.0
    assert EnvConfig(action_mode="residual", speed_guard=0.0).speed_guard == 0.0
    # random residuals now explore: Scenario 2's episodes last, instead of ending at a
    # speed bound within the first interval (as with speed_guard=0)
    rng = np.random.default_rng(0)
    lengths = {}
    for guard in (None, 0.0):
        env = mm_envs.parallel_env(scenario="scenario2", action_mode="residual", speed_guard=guard, time_limit=2.0)
        env.reset(seed=0)
        k = 0
        while env.agents:
            env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.possible_agents})
            k += 1
        lengths[guard] = k
    assert lengths[0.0] <= 2 < 20 < lengths[None]


def test_registration_sets_the_env_own_step_limit_and_gymnasium_applies_it() -> None:
    from mm_envs.envs.config import EnvConfig
    from mm_envs.envs.registration import ENV_IDS, MAX_EPISODE_STEPS

    assert MAX_EPISODE_STEPS == EnvConfig.from_kwargs("test").step_limit == 1200
    for env_id in ENV_IDS:
        assert gym.spec(env_id).max_episode_steps == 1200
    zero = np.zeros(4, np.float32)

    def length(env) -> int:
        env.reset(seed=3)
        k = 0
        while True:
            k += 1
            _, _, term, trunc, _ = env.step(zero)
            if term or trunc:
                return k

    # a robot that never parks: zero acceleration from a start with zero speeds
    still = {"action_mode": "acceleration"}
    assert length(gym.make("MMParkingRandom-v1", **still)) == 1200
    # a longer horizon is cut by the registered TimeLimit unless the caller lifts it
    assert length(gym.make("MMParkingRandom-v1", time_limit=70.0, **still)) == 1200
    assert length(gym.make("MMParkingRandom-v1", time_limit=70.0, max_episode_steps=-1, **still)) == 1400
    venv = gym.make_vec("MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point", time_limit=70.0)
    assert venv.unwrapped.config.step_limit == 1200
    venv = gym.make_vec(
        "MMParkingRandom-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        time_limit=70.0,
        max_episode_steps=None,
    )
    assert venv.unwrapped.config.step_limit == 1400
