"""The Lyapunov safety filter on the residual: L keeps decreasing, every face takes it, its options."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs import parallel_env


def _lyapunov_along(safety_filter: bool, seed: int, steps: int = 200) -> np.ndarray:
    env = gym.make("MMParkingRandom-v1", action_mode="residual", safety_filter=safety_filter, max_episode_steps=steps)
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
        gym.make("MMParkingRandom-v1", safety_filter=True)  # acceleration mode
    with pytest.raises(ValueError, match="safety_kappa"):
        gym.make("MMParkingRandom-v1", action_mode="residual", safety_filter=True, safety_kappa=1.0)


def test_safety_filter_off_is_unchanged() -> None:
    """safety_filter=False (default) is bit-identical to not passing it."""
    a = gym.make("MMParkingRandom-v1", action_mode="residual")
    b = gym.make("MMParkingRandom-v1", action_mode="residual", safety_filter=False)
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
