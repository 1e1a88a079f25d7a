"""The published observation layout is where the kernel writes each feature."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.core.layout import FAMILIES
from mm_envs.envs.records import OBS_PER_NEIGHBOUR


@pytest.mark.parametrize("observe_reference", [True, False])
@pytest.mark.parametrize("observe_guide", [False, True])
def test_observation_structure_matches_what_the_env_writes(observe_reference: bool, observe_guide: bool) -> None:
    env = mm_envs.parallel_env(scenario="scenario2", observe_reference=observe_reference, observe_guide=observe_guide)
    obs, infos = env.reset(seed=0)
    D = env.observation_space("mm_0").shape[0]
    assert sum(env.observation_structure.values()) == D
    sl = mm_envs.observation_slices(4, observe_reference, observe_guide)
    assert list(sl) == list(env.observation_structure)
    assert sl["neighbours"].stop == D and sl["neighbours"].stop - sl["neighbours"].start == 3 * OBS_PER_NEIGHBOUR
    x = env.physical_state
    sc = env.scenario
    for i, a in enumerate(env.agents):
        o = obs[a]
        th1 = x[i, 2]
        np.testing.assert_allclose(o[sl["pose"]][2:], [np.cos(th1), np.sin(th1)], atol=1e-6)
        bounds = sc.robot.speed_bounds
        np.testing.assert_allclose(o[sl["rates"]], np.clip(x[i, 5:] / bounds, -1, 1), atol=1e-6)
        m = infos[a]["avoidance_minima"]
        assert m.shape == (len(FAMILIES),)
        assert np.all((o[sl["avoidance"]] > 0) == (m > 0))
        dth = x[i, 2:5] - sc.target_state()[i, 2:5]
        np.testing.assert_allclose(o[sl["angle_errors"]][0::2], np.sin(dth), atol=1e-6)
        if observe_reference:
            assert "reference_action" in sl
        else:
            assert "reference_action" not in sl


def test_centralised_observation_structure_is_the_agents_blocks_in_order() -> None:
    import gymnasium as gym

    env = gym.make("MMParking-v1").unwrapped
    per_agent = mm_envs.observation_slices(2)
    assert sum(env.observation_structure.values()) == env.observation_space.shape[0]
    assert list(env.observation_structure)[: len(per_agent)] == [f"mm_0/{k}" for k in per_agent]


@pytest.mark.parametrize("scenario", ["random1", "random2", "random4"])
@pytest.mark.parametrize("K", [0, 1, 3, 5])
@pytest.mark.parametrize("blocks", [{}, {"observe_time": True, "observe_target": True, "observe_obstacles": 4}])
def test_neighbour_slots_fix_the_observation_size(scenario: str, K: int, blocks: dict) -> None:
    """With neighbour_slots=K every agent sees the K nearest other robots' blocks exactly
    as the default observation shows them, then empty blocks: D = own + 14 K on any n
    (with the opt-in own blocks too)."""
    full = mm_envs.parallel_env(scenario=scenario, action_mode="residual", **blocks)
    fixed = mm_envs.parallel_env(scenario=scenario, action_mode="residual", neighbour_slots=K, **blocks)
    o_full, _ = full.reset(seed=3)
    o_fixed, _ = fixed.reset(seed=3)
    n = len(full.agents)
    own = mm_envs.observation_slices(n, **blocks)["neighbours"].start
    assert fixed.observation_space("mm_0").shape == (own + OBS_PER_NEIGHBOUR * K,)
    assert fixed.observation_structure["neighbours"] == OBS_PER_NEIGHBOUR * K
    rng = np.random.default_rng(0)
    for _ in range(30):  # the same physics: equal observations along the way
        for a in full.agents:
            a_full, a_fixed = o_full[a], o_fixed[a]
            assert a_fixed.shape == fixed.observation_space(a).shape
            np.testing.assert_array_equal(a_fixed[:own], a_full[:own])
            shown = min(K, n - 1) * OBS_PER_NEIGHBOUR
            np.testing.assert_array_equal(a_fixed[own : own + shown], a_full[own : own + shown])
            assert not a_fixed[own + shown :].any()  # empty blocks: present = 0 and all zeros
        act = {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in full.agents}
        o_full, *_ = full.step(act)
        o_fixed, *_ = fixed.step(act)


@pytest.mark.parametrize("bad", [-1, 65, 1.5, True, "3"])
def test_neighbour_slots_rejects_bad_values(bad: object) -> None:
    with pytest.raises(ValueError, match="neighbour_slots"):
        mm_envs.parallel_env(scenario="random2", neighbour_slots=bad)


def test_neighbour_slots_in_every_face() -> None:
    """The batched env, the vector env and MMParking-v1 take the option too."""
    import gymnasium as gym

    b = mm_envs.batched_parallel_env(3, scenario="random4", neighbour_slots=1)
    obs, _ = b.reset(seed=0)
    assert obs.shape == (3, 4, 27 + 14)
    env = gym.make("MMParking-v1", scenario="scenario2", neighbour_slots=5)
    assert env.observation_space.shape == (4 * (27 + 5 * 14),)
    v = gym.make_vec("MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point", neighbour_slots=2)
    assert v.single_observation_space.shape == (27 + 28,)
    assert mm_envs.observation_slices(1, neighbour_slots=2)["neighbours"] == slice(27, 55)
