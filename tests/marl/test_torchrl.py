"""TorchRL's PettingZoo and Gym wrappers over the package's envs, with their defaults."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mm_envs

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
from torchrl.envs import GymEnv, GymWrapper  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402


def _with_actions(env):
    def policy(td):
        td.update(env.full_action_spec.zero())
        return td

    return policy


def test_pettingzoo_wrapper_specs_and_a_zero_residual_rollout_in_which_both_robots_park() -> None:
    env = PettingZooWrapper(mm_envs.parallel_env(scenario="scenario1", action_mode="residual"), use_mask=True)
    check_env_specs(env)
    assert env.group_map == {"mm": ["mm_0", "mm_1"]}
    td = env.rollout(2000, policy=_with_actions(env))  # break_when_any_done=True: the default
    success = td.get(("next", "mm", "info", "is_success"))
    steps = td.batch_size[0]
    # zero residual = the LbCS: robot mm_1 parks at step 427, mm_0 at step 480, and the
    # episode runs until the second one (the fixed agent set, not ended by the first)
    assert steps == 480
    assert bool(td.get(("next", "done"))[-1]) and not bool(td.get(("next", "done"))[-2])
    assert success[-1].bool().all()
    first = int(torch.nonzero(success[:, 1].reshape(-1))[0])
    assert first + 1 == 427
    # the parked robot's observation is frozen from the step it parked
    obs = td.get(("next", "mm", "observation"))[:, 1]
    assert torch.equal(obs[first], obs[-1])


def test_infos_reach_torchrl_as_numeric_tensors() -> None:
    env = PettingZooWrapper(mm_envs.parallel_env(scenario="scenario2"), use_mask=True)
    td = env.rollout(5, policy=_with_actions(env))
    info = td.get(("next", "mm", "info"))
    assert set(info.keys()) >= {"is_success", "violation", "cost", "lyapunov", "avoidance_minima"}
    assert info.get("avoidance_minima").shape[-2:] == (4, 7)
    assert (info.get("violation_family") == -1).all() and not info.get("violation").any()


@pytest.mark.parametrize("mode", [gym.vector.AutoresetMode.SAME_STEP, gym.vector.AutoresetMode.DISABLED])
def test_gym_wrapper_over_the_fast_vector_env(mode) -> None:
    venv = gym.make_vec("MMParkingRandom-v1", num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode)
    env = GymWrapper(venv)
    assert env.batch_size == torch.Size([3])
    check_env_specs(env)
    td = env.rollout(30, break_when_any_done=False)
    assert td.batch_size == torch.Size([3, 30])
    assert torch.isfinite(td.get(("next", "observation"))).all()


def test_gym_wrapper_refuses_next_step_with_torchrls_own_message() -> None:
    # Gymnasium's default; TorchRL asks for SAME_STEP or DISABLED (documented in the README)
    venv = gym.make_vec("MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="SAME_STEP or DISABLED"):
        GymWrapper(venv)


@pytest.mark.parametrize("env_id", ["MMParkingRandom-v1", "MMParking-v1"])
def test_gym_env_by_id(env_id: str) -> None:
    env = GymEnv(env_id)
    check_env_specs(env)
    td = env.rollout(20)
    assert td.batch_size[0] >= 1
    assert np.isfinite(td.get(("next", "observation")).numpy()).all()
