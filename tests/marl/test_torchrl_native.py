"""The native batched TorchRL env (mm_envs.rl.torchrl) over batched_parallel_env."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("torchrl")
import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs import EnvBase, ParallelEnv, SerialEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs, step_mdp  # noqa: E402

import mm_envs  # noqa: E402
from mm_envs.rl.torchrl import INFO_KEYS, MMParkingTorchRLEnv  # noqa: E402

GROUP = "agents"


def _zeros(env: MMParkingTorchRLEnv):
    def policy(td: TensorDict) -> TensorDict:
        return td.update(env.full_action_spec.zero())

    return policy


def _replay(actions: np.ndarray):
    """A policy that plays ``actions[t]`` (T, B, n, 4) at its t-th call."""
    calls = iter(range(actions.shape[0]))

    def policy(td: TensorDict) -> TensorDict:
        td.set((GROUP, "action"), torch.from_numpy(actions[next(calls)]))
        return td

    return policy


@pytest.mark.parametrize(
    "kwargs", [{}, {"scenario": "random2", "action_mode": "residual"}], ids=["scenario2", "random2"]
)
def test_specs_pass_torchrls_check(kwargs) -> None:
    env = MMParkingTorchRLEnv(3, seed=0, **kwargs)
    check_env_specs(env)
    n, D = env.n_agents, env.batched_env.single_observation_space.shape[0]
    assert env.group_map == {GROUP: [f"mm_{i}" for i in range(n)]}
    spec = env.full_observation_spec
    assert spec[GROUP, "observation"].shape == (3, n, D) and spec["state"].shape == (3, n * D)
    assert set(spec[GROUP, "info"].keys()) == set(INFO_KEYS)
    assert env.full_action_spec[GROUP, "action"].shape == (3, n, 4)
    assert env.full_reward_spec[GROUP, "reward"].shape == (3, n, 1)
    assert set(env.full_done_spec.keys(True, True)) == {
        "done",
        "terminated",
        "truncated",
        (GROUP, "done"),
        (GROUP, "terminated"),
        (GROUP, "truncated"),
    }
    # the infos are the batched env's, dtypes kept
    _, infos = env.batched_env.reset()
    assert set(infos) == set(INFO_KEYS)
    for key, (dtype, tail) in INFO_KEYS.items():
        assert torch.from_numpy(infos[key]).dtype == dtype and infos[key].shape == (3, n, *tail), key


def test_a_zero_residual_rollout_parks_both_robots_and_the_env_is_reset_by_torchrl() -> None:
    env = MMParkingTorchRLEnv(2, scenario="scenario1", action_mode="residual")
    td = env.rollout(600, policy=_zeros(env), break_when_any_done=False)
    assert td.batch_size == (2, 600)
    done = td.get(("next", "done"))[..., 0]
    # zero residual = the LbCS: the last robot parks at step 480 (index 479), in both envs
    assert done[:, 479].all() and not done[:, :479].any() and not done[:, 480:].any()
    assert td.get(("next", GROUP, "info", "is_success"))[:, 479].all()
    assert td.get(("next", GROUP, "terminated"))[:, 479].all() and not td.get(("next", GROUP, "truncated")).any()
    assert td.get(("next", "terminated"))[:, 479].all() and not td.get(("next", "truncated")).any()
    # TorchRL reset both envs after the end: the next episode starts where the first did
    obs = td.get((GROUP, "observation"))
    assert torch.equal(obs[:, 480], obs[:, 0])
    assert td.get(("next", GROUP, "info", "agent_mask"))[:, 480:].all()


def test_root_flags_when_one_robot_parked_and_the_other_hit_the_time_limit() -> None:
    # scenario1's robot mm_1 parks at step 427, mm_0 only at 480: a limit of 450 truncates mm_0
    env = MMParkingTorchRLEnv(1, scenario="scenario1", action_mode="residual", max_episode_steps=450)
    td = env.rollout(450, policy=_zeros(env))
    assert td.batch_size == (1, 450)
    last = td[0, -1].get("next")
    assert last.get((GROUP, "terminated")).reshape(-1).tolist() == [False, True]
    assert last.get((GROUP, "truncated")).reshape(-1).tolist() == [True, False]
    # exactly one root flag: truncated, since some agent was
    assert bool(last["done"]) and bool(last["truncated"]) and not bool(last["terminated"])


def test_equal_to_the_batched_env_through_violations_and_partial_resets() -> None:
    B, T, n = 3, 200, 4
    kwargs = {"scenario": "scenario2", "action_mode": "acceleration"}
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, (T, B, n, 4)).astype(np.float32)
    env = MMParkingTorchRLEnv(B, seed=0, **kwargs)
    td = env.rollout(T, policy=_replay(actions), break_when_any_done=False)

    # the batched env driven the same way: ended envs reset with a reset_mask after each step
    ref = mm_envs.batched_parallel_env(B, autoreset_mode="disabled", **kwargs)
    obs, _ = ref.reset(seed=0)
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("obs", "next_obs", "reward", "term", "trunc", "state")}
    rec.update({k: [] for k in INFO_KEYS})
    partial = 0
    for t in range(T):
        rec["obs"].append(obs)
        next_obs, rewards, term, trunc, infos = ref.step(actions[t])
        for key, value in zip(("next_obs", "reward", "term", "trunc"), (next_obs, rewards, term, trunc), strict=True):
            rec[key].append(value)
        rec["state"].append(ref.state())
        for key in INFO_KEYS:
            rec[key].append(infos[key])
        ended = (term | trunc).any(axis=1)
        obs = next_obs
        if ended.any():
            partial += not ended.all()
            obs, _ = ref.reset(options={"reset_mask": ended})
    assert partial > 10  # violations ended single envs many times
    ours = {
        "obs": td.get((GROUP, "observation")),
        "next_obs": td.get(("next", GROUP, "observation")),
        "reward": td.get(("next", GROUP, "reward"))[..., 0],
        "term": td.get(("next", GROUP, "terminated"))[..., 0],
        "trunc": td.get(("next", GROUP, "truncated"))[..., 0],
        "state": td.get(("next", "state")),
        **{key: td.get(("next", GROUP, "info", key)) for key in INFO_KEYS},
    }
    for key, value in ours.items():
        expected = np.stack(rec[key], axis=1)  # (B, T, ...), as TorchRL stacks
        if key == "reward":
            expected = expected.astype(np.float32)
        np.testing.assert_array_equal(value.numpy(), expected, err_msg=key)
    term, trunc = np.stack(rec["term"], axis=1), np.stack(rec["trunc"], axis=1)
    np.testing.assert_array_equal(td.get(("next", "done"))[..., 0].numpy(), (term | trunc).any(axis=-1))
    np.testing.assert_array_equal(td.get(("next", GROUP, "done"))[..., 0].numpy(), term | trunc)


@pytest.mark.parametrize("key", ["_reset", (GROUP, "_reset")], ids=["root", "group"])
def test_a_partial_reset_keeps_the_other_envs(key) -> None:
    env = MMParkingTorchRLEnv(3, scenario="random2", seed=0)
    td = env.reset()
    for _ in range(5):
        td = step_mdp(env.step(td.update(env.full_action_spec.zero())))
    before, state_before, time_before = td.clone(), env.batched_env.state(), env.batched_env.time.copy()
    mask = torch.tensor([False, True, False])
    td.set(key, mask.reshape(3, 1) if key == "_reset" else mask.reshape(3, 1, 1).expand(3, 2, 1).clone())
    out = env.reset(td)
    keep = ~mask
    obs, obs_before = out.get((GROUP, "observation")), before.get((GROUP, "observation"))
    assert torch.equal(obs[keep], obs_before[keep]) and not torch.equal(obs[mask], obs_before[mask])
    np.testing.assert_array_equal(env.batched_env.state()[keep.numpy()], state_before[keep.numpy()])
    assert env.batched_env.time.tolist() == [time_before[0], 0.0, time_before[2]]
    assert not out.get("done").any()
    # and the envs go on from there
    nxt = env.step(out.update(env.full_action_spec.zero()))
    assert nxt.get(("next", GROUP, "observation")).shape == (3, 2, obs.shape[-1])


def test_an_all_false_reset_mask_resets_nothing() -> None:
    env = MMParkingTorchRLEnv(2, scenario="random2", seed=0)
    td = step_mdp(env.step(env.reset().update(env.full_action_spec.zero())))
    time_before = env.batched_env.time.copy()
    out = env.reset(td.set("_reset", torch.zeros(2, 1, dtype=torch.bool)))
    np.testing.assert_array_equal(env.batched_env.time, time_before)
    assert torch.equal(out.get((GROUP, "observation")), td.get((GROUP, "observation")))


def test_seeds_env_i_with_seed_plus_i_on_the_next_full_reset() -> None:
    ref, _ = mm_envs.batched_parallel_env(2, scenario="random2", autoreset_mode="disabled").reset(seed=7)
    env = MMParkingTorchRLEnv(2, scenario="random2", seed=7)
    first = env.reset().get((GROUP, "observation"))
    np.testing.assert_array_equal(first.numpy(), ref)
    # a seed is used once: the next reset draws new starts
    assert not torch.equal(env.reset().get((GROUP, "observation")), first)
    # TorchRL's convention: set_seed returns the seed of a next env, and seeds the next reset
    assert env.set_seed(7) != 7
    np.testing.assert_array_equal(env.reset().get((GROUP, "observation")).numpy(), ref)


def test_one_batched_env_not_a_serial_or_parallel_env_of_single_ones() -> None:
    env = MMParkingTorchRLEnv(4, scenario="random1", seed=0)
    assert isinstance(env, EnvBase) and not isinstance(env, (SerialEnv, ParallelEnv))
    assert env.batch_size == (4,) and env.num_envs == 4
    # random actions may drive a robot over a bay line within 3 steps (a true violation,
    # about 1 rollout in 400): keep going through it, as the shape is what is tested here
    assert env.rollout(3, break_when_any_done=False).batch_size == (4, 3)


def test_render_passthrough() -> None:
    env = MMParkingTorchRLEnv(2, scenario="random2", render_mode="rgb_array")
    env.reset()
    frame = env.render(1)
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[-1] == 3
    env.close()
    assert MMParkingTorchRLEnv(1, scenario="random1").render() is None


def test_bad_input_is_refused_with_a_clear_message() -> None:
    with pytest.raises(ValueError, match="autoreset_mode.*'next_step'"):
        MMParkingTorchRLEnv(2, autoreset_mode="next_step")
    with pytest.raises(ValueError, match="violation_names=True"):
        MMParkingTorchRLEnv(2, violation_names=True)
    with pytest.raises(ValueError, match="group"):
        MMParkingTorchRLEnv(2, group="state")
    with pytest.raises(ValueError, match="num_envs"):
        MMParkingTorchRLEnv(0)
    MMParkingTorchRLEnv(1, autoreset_mode="disabled")  # the one mode it runs, accepted by name
    env = MMParkingTorchRLEnv(2, scenario="scenario1")
    with pytest.raises(KeyError, match=r"no action at \('agents', 'action'\); set one of shape \(2, 2, 4\)"):
        env.step(env.reset())  # a step without an action (it was an AttributeError)


@pytest.mark.parametrize("blocked", ["torchrl", "tensordict", "torch"])
def test_without_the_marl_extra_the_import_names_it_in_one_line(blocked: str) -> None:
    # a module set to None in sys.modules cannot be imported: as if it were not installed
    code = (
        f"import sys\nsys.modules[{blocked!r}] = None\n"
        "from mm_envs.core._extras import MissingExtraError\n"
        "try:\n    import mm_envs.rl.torchrl\nexcept MissingExtraError as exc:\n    print(exc)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith('pip install "mm-envs[marl]"'), res.stdout + res.stderr
    assert f"the TorchRL env needs {blocked}" in lines[0]
