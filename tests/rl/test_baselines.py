"""Residual RL, safety filter, SB3 adapters, benchmark, shipped checkpoint (training: tests/lab/)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs import parallel_env

ROOT = Path(__file__).resolve().parents[2]
# the shipped residual policy (README "Shipped policy")
CHECKPOINT = ROOT / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


# ---------------------------------------------------------------- residual / Lyapunov policy


# ---------------------------------------------------------------- safety filter


def _lyapunov_along(safety_filter: bool, seed: int, steps: int = 200) -> np.ndarray:
    env = gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=safety_filter, max_episode_steps=steps)
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    L = [info["lyapunov"]]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        L.append(info["lyapunov"])
        done = term or trunc
    return np.array(L)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_safety_filter_keeps_lyapunov_decreasing(seed: int) -> None:
    """With the filter on, L never increases along an episode driven by random residuals;
    without it, the same residuals make L increase."""
    L = _lyapunov_along(True, seed)
    assert np.all(np.diff(L) <= 1e-9 * np.maximum(1.0, L[:-1])), np.diff(L).max()
    assert L[-1] < L[0]
    L_raw = _lyapunov_along(False, seed)
    assert np.diff(L_raw).max() > 1e-3


def test_safety_filter_multi_robot_parallel_env() -> None:
    """The filter also holds for the sum over robots in the two-robot ParallelEnv (no
    robot is frozen early: freeze_parked=False)."""
    env = parallel_env(
        "random2", action_mode="residual", safety_filter=True, freeze_parked=False, max_episode_steps=150
    )
    rng = np.random.default_rng(5)
    env.reset(seed=5)
    L = [mm_envs.LyapunovController(env.scenario).lyapunov(env.physical_state)]
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 4) for a in env.agents})
        L.append(mm_envs.LyapunovController(env.scenario).lyapunov(env.physical_state))
    L = np.array(L)
    assert np.all(np.diff(L) <= 1e-9 * np.maximum(1.0, L[:-1]))


def test_safety_filter_option_validation() -> None:
    with pytest.raises(ValueError, match="safety_filter"):
        gym.make("MMParkingRandom-v0", safety_filter=True)  # acceleration mode
    with pytest.raises(ValueError, match="safety_kappa"):
        gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=True, safety_kappa=1.0)


def test_safety_filter_off_is_unchanged() -> None:
    """safety_filter=False (default) is bit-identical to not passing it."""
    a = gym.make("MMParkingRandom-v0", action_mode="residual")
    b = gym.make("MMParkingRandom-v0", action_mode="residual", safety_filter=False)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        act = rng.uniform(-0.3, 0.3, 4).astype(np.float32)
        oa, _, te, tr, _ = a.step(act)
        ob, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        if te or tr:
            break


# ---------------------------------------------------------------- SB3 adapters


def test_vector_adapter_matches_separate_envs() -> None:
    """VectorEnvAdapter: SB3 semantics (same-step reset, terminal_observation,
    TimeLimit.truncated, episode stats) against separate gym envs with the same seeds."""
    from mm_envs.rl.sb3 import make_vec_env

    B, steps = 3, 25
    venv = make_vec_env("MMParkingRandom-v0", n_envs=B, seed=10, action_mode="residual", max_episode_steps=steps)
    envs = [gym.make("MMParkingRandom-v0", action_mode="residual", max_episode_steps=steps) for _ in range(B)]
    obs = venv.reset()
    ref = [e.reset(seed=10 + i)[0] for i, e in enumerate(envs)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(2 * steps + 3):
        act = rng.uniform(-1, 1, (B, 4)).astype(np.float32)
        obs, rew, done, infos = venv.step(act)
        for i, e in enumerate(envs):
            o, r, te, tr, info = e.step(act[i])
            assert rew[i] == pytest.approx(r, abs=1e-5)
            assert done[i] == (te or tr)
            if te or tr:
                ends += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (tr and not te)
                assert infos[i]["episode"]["l"] >= 1
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ends >= B


def test_parallel_adapter_slots_and_dead_agents() -> None:
    """ParallelEnvAdapter: one slot per agent; an agent that finishes early reports done
    once with its terminal observation, then plays a dead episode (reward 0, actions
    ignored) until its copy resets; observations equal a plain ParallelEnv's."""
    from mm_envs.rl.sb3 import ParallelEnvAdapter

    kw = dict(scenario="scenario1", action_mode="residual", time_limit=40.0, finished_agents="leave")
    adapter = ParallelEnvAdapter([lambda: parallel_env(**kw) for _ in range(2)], seed=0)
    assert adapter.num_envs == 4
    plain = parallel_env(**kw)
    obs = adapter.reset()
    pobs, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs[0], pobs["mm_0"])
    np.testing.assert_array_equal(obs[1], pobs["mm_1"])
    zeros = np.zeros((4, 4), dtype=np.float32)
    done_steps: dict[int, list[int]] = {k: [] for k in range(4)}
    dead_seen = False
    for t in range(1, 801):
        obs, rew, done, infos = adapter.step(zeros)
        if plain.agents:
            po, pr, pte, ptr, _ = plain.step({a: np.zeros(4) for a in plain.agents})
            for i, a in enumerate(("mm_0", "mm_1")):
                if a in po:
                    assert rew[i] == pytest.approx(pr[a], abs=1e-6)
                    if not done[i]:
                        np.testing.assert_array_equal(obs[i], po[a])
                    else:
                        np.testing.assert_array_equal(infos[i]["terminal_observation"], po[a])
                else:
                    assert rew[i] == 0.0
        for k in range(4):
            if done[k]:
                done_steps[k].append(t)
                dead_seen |= bool(infos[k].get("dead"))
                assert "terminal_observation" in infos[k]
    # scenario1 under the LbCS: both robots park, at different times
    first = [done_steps[0][0], done_steps[1][0]]
    assert first[0] != first[1]
    assert dead_seen
    # the copy resets once both are done: the later robot's end and the dead slot's end coincide
    later = max(first)
    assert later in done_steps[0] and later in done_steps[1]


# ---------------------------------------------------------------- benchmark


def test_import_mm_envs_does_not_import_torch() -> None:
    code = (
        "import sys, gymnasium as gym, mm_envs, mm_envs.cli; mm_envs.cli.build_parser(); "
        "gym.make('MMParkingRandom-v0').reset(seed=0); mm_envs.envs.parallel_env().reset(); "
        "sys.exit(int('torch' in sys.modules or 'stable_baselines3' in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0


# ---------------------------------------------------------------- failure modes


def test_training_curves_come_from_each_backends_logs(tmp_path: Path) -> None:
    """plot-training's last panel: SB3's TensorBoard rollout/success_rate, or BenchMARL's
    robots-parked CSV with frames turned into agent steps."""
    from torch.utils.tensorboard import SummaryWriter

    from baselines.results import training_curve

    sb3 = tmp_path / "sb3_s0"
    w = SummaryWriter(str(sb3 / "tb" / "sac_1"))
    for step, v in ((100, 0.1), (200, 0.4)):
        w.add_scalar("rollout/success_rate", v, step)
    w.close()
    steps, vals = training_curve(sb3)
    np.testing.assert_array_equal(steps, [100, 200])
    np.testing.assert_allclose(vals, [0.1, 0.4], atol=1e-6)
    bm = tmp_path / "masac_s0"
    scalars = bm / "benchmarl" / "exp" / "exp" / "scalars"
    scalars.mkdir(parents=True)
    (scalars / "mm_parking_robots_parked.csv").write_text("0,0.25\n2,0.5\n")
    (scalars / "counters_total_frames.csv").write_text("0,4000\n1,8000\n2,12000\n")
    (bm / "train_info.json").write_text(json.dumps({"total_frames": 12000, "total_timesteps": 24000}))
    steps, vals = training_curve(bm)
    np.testing.assert_array_equal(steps, [8000, 24000])  # 2 agents per frame
    np.testing.assert_array_equal(vals, [0.25, 0.5])
    assert training_curve(tmp_path) is None
