"""The adapters take a layout family as their scenario: a new layout at every reset, fixed spaces."""

from __future__ import annotations

import numpy as np
import pytest

import mm_envs
from mm_envs.rl.sb3 import make_vec_env


def test_the_sb3_batched_adapter_runs_a_family_with_new_layouts_at_its_autoresets() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=3, scenario="layouts2", max_episode_steps=3)
    obs = venv.reset()
    assert obs.shape == (4, venv.observation_space.shape[0])  # 2 envs x 2 agents
    seen = set(venv.benv.layout_seeds.tolist())
    for _ in range(8):
        obs, _, _, _ = venv.step(np.zeros((4, 4), dtype=np.float32))
        seen |= set(venv.benv.layout_seeds.tolist())
    assert len(seen) >= 6  # new layouts at the autoresets (every 3 steps)
    assert {mm_envs.LayoutFamily.split(s) for s in seen} == {"train"}


def test_the_torchrl_env_of_a_family_passes_the_spec_check() -> None:
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from mm_envs.rl.torchrl import MMParkingTorchRLEnv

    env = MMParkingTorchRLEnv(2, scenario="layouts2", seed=0, max_episode_steps=3)
    check_env_specs(env)
    seeds = env.batched_env.layout_seeds
    env.rollout(8, break_when_any_done=False)
    assert (env.batched_env.layout_seeds != seeds).any()  # TorchRL's resets drew new layouts


def test_the_benchmarl_tasks_of_the_families() -> None:
    pytest.importorskip("benchmarl")
    from mm_envs.rl.benchmarl import MMParkingTask

    task = MMParkingTask.LAYOUTS2.get_task()
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    assert env.n_agents == 2
    with pytest.raises(ValueError, match="has 1 robots, the task LAYOUTS2 has 2"):
        MMParkingTask.LAYOUTS2.get_task({"scenario": "layouts1"})


def test_the_rllib_env_takes_the_layout_seed_option() -> None:
    pytest.importorskip("ray.rllib")
    from mm_envs.rl.rllib import MMParkingMultiAgentEnv

    fam = mm_envs.load_family("layouts1")
    s = fam.seeds("train", 2)[1]
    env = MMParkingMultiAgentEnv({"scenario": "layouts1"})
    env.reset(seed=0, options={"layout_seed": s})
    assert env.par_env.layout_seed == s and env.par_env.scenario == fam.scenario(s)
    env.step({a: np.zeros(4, dtype=np.float32) for a in env.agents})


def test_sb3_set_options_fixes_each_envs_next_layout() -> None:
    """SB3's convention: ``set_options`` (a dict per slot) is used by the next ``reset()`` only;
    an env of several agent slots takes its first slot's."""
    import gymnasium as gym

    from mm_envs.rl.sb3 import VectorEnvAdapter

    fam = mm_envs.load_family("layouts2")
    a, b = fam.seeds("train", 2)
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=3, scenario="layouts2", max_episode_steps=3)
    venv.set_options([{"layout_seed": a}, {"layout_seed": 0}, {"layout_seed": b}, {}])  # env 1: slot 2
    venv.reset()
    assert venv.benv.layout_seeds.tolist() == [a, b]
    assert venv.benv.scenario_of(1) == fam.scenario(b)
    venv.reset()  # the options were used up: new layouts
    assert a not in venv.benv.layout_seeds.tolist()
    venv.set_options([{"layout_seed": a}, {}, {}, {}])
    with pytest.raises(ValueError, match=r"'layout_seed' must be given for every env .* missing for env\(s\) \[1\]"):
        venv.reset()
    single = VectorEnvAdapter(
        gym.make_vec("MMParkingRandom-v1", num_envs=2, vectorization_mode="vector_entry_point", scenario="layouts1"),
        seed=0,
    )
    f1 = mm_envs.load_family("layouts1")
    c, d = f1.seeds("train", 2)
    single.set_options([{"layout_seed": c}, {"layout_seed": d}])
    single.reset()
    assert single.venv.layout_seeds.tolist() == [c, d]
    single.set_options({"layout_seed": d})  # one dict: every env
    single.reset()
    assert single.venv.layout_seeds.tolist() == [d, d]


def test_the_torchrl_reset_takes_a_layout_seed_entry() -> None:
    pytest.importorskip("torchrl")
    import torch
    from tensordict import TensorDict

    from mm_envs.rl.torchrl import MMParkingTorchRLEnv

    fam = mm_envs.load_family("layouts2")
    a, b = fam.seeds("train", 2)
    env = MMParkingTorchRLEnv(2, scenario="layouts2", seed=0, max_episode_steps=3)
    env.reset(TensorDict({"layout_seed": torch.tensor([a, b])}, batch_size=[2]))
    assert env.batched_env.layout_seeds.tolist() == [a, b]
    # a partial reset: only the env of the mask takes its entry
    td = TensorDict({"layout_seed": torch.tensor([b, a]), "_reset": torch.tensor([[False], [True]])}, batch_size=[2])
    env.reset(td)
    assert env.batched_env.layout_seeds.tolist() == [a, a]
