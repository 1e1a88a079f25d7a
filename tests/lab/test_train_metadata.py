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


def test_a_run_on_some_robots_or_with_dropout_records_them_outside_the_contract() -> None:
    meta = checkpoint_metadata("sb3", "sac", "mm_parking_v1", {"robots": ("mm2",), "robot_dropout": 0.25})
    assert meta["robots"] == ["mm2"] and meta["robot_dropout"] == 0.25
    assert "robots" not in meta["env_kwargs"] and "robot_dropout" not in meta["env_kwargs"]
    assert "robots" not in checkpoint_metadata("sb3", "sac", "mm_parking_v1", {})
