"""The adapters report the info keys of mm_envs/envs/info.py: SB3's slots the per-agent
keys, TorchRL's specs the batched face's keys with their dtypes and bounds."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.envs.info import AGENT_INFO, BATCHED_INFO

# what an SB3 slot adds on the step its episode ends
SB3_KEYS = {"terminal_observation", "TimeLimit.truncated", "episode"}
# a dead slot's info (an agent that finished earlier): the flag, and on its env's last step the end
DEAD_KEYS = {"dead", "terminal_observation", "TimeLimit.truncated"}
PY_TYPES = {np.bool_: bool, np.int64: int, np.float64: float}


def test_sb3_slots_report_the_per_agent_keys() -> None:
    pytest.importorskip("stable_baselines3")
    from mm_envs.rl.sb3 import make_vec_env

    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, scenario="scenario2", action_mode="acceleration")
    venv.reset()
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(40):
        _, _, done, infos = venv.step(rng.uniform(-1, 1, (venv.num_envs, 4)).astype(np.float32))
        for k, info in enumerate(infos):
            if info.get("dead"):  # a dead slot of an agent that finished earlier
                assert info["dead"] is True and set(info) == (DEAD_KEYS if done[k] else {"dead"}), set(info)
                continue
            assert set(AGENT_INFO) <= set(info) and set(info) - set(AGENT_INFO) <= SB3_KEYS, set(info)
            assert done[k] or set(info) == set(AGENT_INFO)
            ended += bool(done[k])
            for key, field in AGENT_INFO.items():
                if field.shape:
                    assert info[key].dtype == field.dtype and info[key].shape == field.shape, key
                else:
                    assert type(info[key]) is PY_TYPES[field.dtype], key
    assert ended > 0  # random accelerations in scenario2 end agents within 40 steps


def test_torchrl_specs_follow_the_schema() -> None:
    pytest.importorskip("torchrl")
    import torch

    from mm_envs.rl.torchrl import INFO_KEYS, MMParkingTorchRLEnv

    assert list(INFO_KEYS) == list(BATCHED_INFO)
    env = MMParkingTorchRLEnv(2, scenario="scenario2", seed=0)
    spec = env.full_observation_spec["agents", "info"]
    for key, field in BATCHED_INFO.items():
        s = spec[key]
        assert s.dtype == torch.from_numpy(np.zeros(0, field.dtype)).dtype and s.shape == (2, 4, *field.shape), key
        if field.bounds is not None and field.dtype != np.bool_:
            assert s.space.low.min().item() == field.bounds[0] and s.space.high.max().item() == field.bounds[1], key
    td = env.reset()
    for key, field in BATCHED_INFO.items():
        assert td["agents", "info", key].shape == (2, 4, *field.shape), key
