"""SuperSuit's vector conversion into SB3, with both libraries' default arguments."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs

ss = pytest.importorskip("supersuit")
sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402


class _Parks(BaseCallback):
    """Counts slot-steps that earn the parking bonus (reward > 5)."""

    def __init__(self) -> None:
        super().__init__()
        self.parks = 0
        self.dones = 0

    def _on_step(self) -> bool:
        self.parks += int((np.asarray(self.locals["rewards"]) > 5.0).sum())
        self.dones += int(np.asarray(self.locals["dones"]).sum())
        return True


def test_supersuit_vec_env_trains_sb3_ppo_and_robots_park() -> None:
    env = mm_envs.parallel_env(scenario="scenario1", action_mode="residual")
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 4, num_cpus=0, base_class="stable_baselines3")
    assert venv.num_envs == 8  # 4 copies x 2 robots
    model = sb3.PPO("MlpPolicy", venv, verbose=0)
    counter = _Parks()
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(4096, callback=counter)
    # a robot that parks stays in the episode (frozen, reward 0): MarkovVectorEnv's
    # assertion on a varying agent count never fires, and episodes end and restart
    assert counter.parks > 0 and counter.dones > 0
    assert any(
        not np.array_equal(b.numpy(), p.detach().numpy())
        for b, p in zip(before, model.policy.parameters(), strict=True)
    )
