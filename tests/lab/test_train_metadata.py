"""What a saved policy carries about its training: the options that change what its action means."""

from __future__ import annotations

import pytest

from baselines.train.common import checkpoint_metadata
from mm_envs.envs.config import POLICY_OPTIONS, EnvConfig


def test_checkpoint_metadata_spells_out_every_meaning_option() -> None:
    env_kwargs = {"action_mode": "residual", "action_scale": [1.0, 30.0, 0.6, 0.6], "speed_guard": 0.2}
    env_kwargs |= {"scenario": ["random1", "random2"], "time_limit": 40.0}  # a mix: not part of the meaning
    meta = checkpoint_metadata("sb3", "sac", "mm_parking_v1", env_kwargs)
    assert meta["algo"] == "sac" and meta["backend"] == "sb3" and meta["env_id"] == "mm_parking_v1"
    assert meta["residual"] is True
    assert set(meta["env_kwargs"]) == set(POLICY_OPTIONS)
    defaults = EnvConfig(action_mode="residual")
    for key, value in meta["env_kwargs"].items():
        expected = env_kwargs.get(key, getattr(defaults, key))
        assert value == (list(expected) if isinstance(expected, tuple) else expected), key
    assert checkpoint_metadata("rllib", "ppo", "mm_parking_v1", {}, module_id="shared")["module_id"] == "shared"
    assert checkpoint_metadata("sb3", "ppo", "MMParking-v1", {"action_mode": "acceleration"})["residual"] is False


def test_checkpoint_metadata_refuses_an_unknown_env_option() -> None:
    with pytest.raises(TypeError, match="action_scael"):
        checkpoint_metadata("sb3", "ppo", "MMParking-v1", {"action_scael": [1, 1, 1, 1]})


def test_a_checkpoint_trained_with_the_action_filter_is_evaluated_with_it(tmp_path) -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import SAC

    from baselines.policies import SB3Policy
    from mm_envs.eval import evaluate, suite_starts
    from mm_envs.eval.rollout import policy_config
    from mm_envs.rl.sb3 import make_vec_env

    env_kwargs = {"action_mode": "residual", "action_filter": 0.5}
    venv = make_vec_env("MMParkingRandom-v1", n_envs=1, seed=0, **env_kwargs)
    model = SAC("MlpPolicy", venv, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    model.mm_envs_meta = checkpoint_metadata("sb3", "sac", "MMParkingRandom-v1", env_kwargs)
    model.save(str(tmp_path / "filtered.zip"))
    pol = SB3Policy(tmp_path / "filtered.zip")
    assert pol.env_kwargs["action_filter"] == 0.5
    assert pol.obs_dim == EnvConfig(**env_kwargs).observation_layout(1).size  # the filter state is observed
    cfg = policy_config(pol, "random1")
    assert cfg.action_filter == 0.5
    m, _ = evaluate(pol, "random1", suite_starts("random1", 2, 0), time_limit=1.0)
    assert m["episodes"] == 2
    with pytest.raises(
        ValueError, match="action_filter: the policy's actions are meant for 0.5, the call asks for 0.0"
    ):
        evaluate(pol, "random1", suite_starts("random1", 2, 0), action_filter=0.0)


def test_a_run_on_some_robots_or_with_dropout_records_them_outside_the_contract() -> None:
    meta = checkpoint_metadata("sb3", "sac", "mm_parking_v1", {"robots": ("mm2",), "robot_dropout": 0.25})
    assert meta["robots"] == ["mm2"] and meta["robot_dropout"] == 0.25
    assert "robots" not in meta["env_kwargs"] and "robot_dropout" not in meta["env_kwargs"]
    assert "robots" not in checkpoint_metadata("sb3", "sac", "mm_parking_v1", {})
