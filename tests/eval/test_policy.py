"""The reference policies of mm_envs.eval: the LbCS through the policy interface, and
make_policy's names and callables."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.envs import parallel_env
from mm_envs.eval.policy import LyapunovPolicy, ReferencePolicy


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_lyapunov_policy_is_the_lbcs(scenario: str) -> None:
    """The Lyapunov policy (zero residual) driven through the batched policy interface
    reproduces the closed-loop LbCS of ``mm_envs.simulate``."""
    pol = LyapunovPolicy()
    assert pol.action_mode == "residual"
    traj = mm_envs.simulate(scenario, duration=10.0)
    env = parallel_env(scenario, action_mode=pol.action_mode, freeze_parked=False, time_limit=10.0)
    obs, _ = env.reset()
    k = 0
    while env.agents:
        batch = np.stack([obs[a] for a in env.agents])
        act = pol(batch)
        assert act.shape == (len(env.agents), 4)
        obs, *_ = env.step({a: act[i] for i, a in enumerate(env.agents)})
        k += 1
        assert np.abs(env.physical_state - traj.states[k]).max() < 1e-6
    assert k == 200


def test_reference_policy_outputs_the_observed_reference() -> None:
    """In acceleration mode the reference policy returns clip(u_LbCS / scale) of the
    observation (indices 19-22), which is the env's info["reference_action"]."""
    env = parallel_env("scenario2")
    obs, infos = env.reset()
    pol = ReferencePolicy()
    for _ in range(5):
        batch = np.stack([obs[a] for a in env.agents])
        act = pol(batch)
        for i, a in enumerate(env.agents):
            np.testing.assert_array_equal(act[i], infos[a]["reference_action"])
        obs, _, _, _, infos = env.step({a: act[i] for i, a in enumerate(env.agents)})
