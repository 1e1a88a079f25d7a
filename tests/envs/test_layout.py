"""The published observation layout is where the kernel writes each feature."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.core.layout import FAMILIES, OBS_PER_NEIGHBOUR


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

    env = gym.make("MMParking-v0").unwrapped
    per_agent = mm_envs.observation_slices(2)
    assert sum(env.observation_structure.values()) == env.observation_space.shape[0]
    assert list(env.observation_structure)[: len(per_agent)] == [f"mm_0/{k}" for k in per_agent]
