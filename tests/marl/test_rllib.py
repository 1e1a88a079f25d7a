"""The package's RLlib MultiAgentEnv adapter: "__all__" on every episode end."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner  # noqa: E402
from ray.rllib.utils.pre_checks.env import check_multiagent_environments  # noqa: E402

from mm_envs.rl.rllib import MMParkingMultiAgentEnv  # noqa: E402

ZERO = np.zeros(4, np.float32)


def _run(env: MMParkingMultiAgentEnv):
    env.reset(seed=0)
    steps = 0
    while True:
        obs, rew, term, trunc, infos = env.step({a: ZERO for a in env.agents})
        steps += 1
        if term["__all__"] or trunc["__all__"]:
            return steps, term, trunc
        assert env.agents, "agents gone but __all__ not set"


@pytest.mark.parametrize("lifecycle", ["stay", "leave"])
def test_mixed_endings_set_truncated_all(lifecycle: str) -> None:
    # zero residual: mm_1 parks at step 427; the 22 s limit (step 440) falls before mm_0 parks
    env = MMParkingMultiAgentEnv(
        {"scenario": "scenario1", "action_mode": "residual", "time_limit": 22.0, "finished_agents": lifecycle}
    )
    steps, term, trunc = _run(env)
    assert steps == 440
    assert trunc["__all__"] and not term["__all__"]
    assert env.agents == []


@pytest.mark.parametrize("lifecycle", ["stay", "leave"])
def test_every_robot_parked_sets_terminated_all(lifecycle: str) -> None:
    env = MMParkingMultiAgentEnv({"scenario": "scenario1", "action_mode": "residual", "finished_agents": lifecycle})
    steps, term, trunc = _run(env)
    assert steps == 480
    assert term["__all__"] and not trunc["__all__"]


def test_rllib_checks_and_samples_episodes_through_the_adapter() -> None:
    env_config = {"scenario": "scenario1", "action_mode": "residual", "time_limit": 22.0}
    check_multiagent_environments(MMParkingMultiAgentEnv(env_config))
    config = (
        PPOConfig()
        .environment(MMParkingMultiAgentEnv, env_config=env_config)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        # seeded: the module's random residuals may end an episode early by a violation
        .debugging(seed=0)
    )
    runner = MultiAgentEnvRunner(config=config)
    # RLlib's sampler steps past the end of an episode only if "__all__" is missed
    episodes = runner.sample(num_episodes=2)
    assert len(episodes) == 2
    assert all(e.is_done and e.env_t == 440 for e in episodes)
    runner.stop()


def test_rllib_vectorises_copies_of_the_adapter() -> None:
    # RLlib's only multi-agent vectorisation: a SyncVectorMultiAgentEnv of adapter copies
    config = (
        PPOConfig()
        .environment(MMParkingMultiAgentEnv, env_config={"scenario": "scenario1", "time_limit": 1.0})
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=2)
    )
    runner = MultiAgentEnvRunner(config=config)
    assert runner.num_envs == 2
    episodes = runner.sample(num_episodes=4)
    assert len(episodes) >= 4 and all(e.is_done and 1 <= e.env_t <= 20 for e in episodes)
    runner.stop()


def test_config_must_be_a_mapping() -> None:
    with pytest.raises(TypeError, match="config must be a mapping"):
        MMParkingMultiAgentEnv(["scenario1"])
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        MMParkingMultiAgentEnv({"bogus": 1})
