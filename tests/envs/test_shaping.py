"""Potential-based shaping with the discount (``reward_weights.shaping``, docs/environments.md,
Rewards): F = gamma Phi(x_k+1) - Phi(x_k), Phi = -log(1 + L_i / eps), Phi = 0 after a termination."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs.config import EnvConfig, RewardWeights
from mm_envs.envs.rewards import shaping_potential, shaping_term
from mm_envs.envs.task import ParkingTask

GAMMA, EPS, W = 0.99, 0.01, 2.0
# the shaping term alone: every other weight 0
SHAPING_ONLY = {
    "progress": 0.0,
    "parking": 0.0,
    "violation": 0.0,
    "effort": 0.0,
    "progress_offset": EPS,
    "shaping": W,
    "shaping_gamma": GAMMA,
}


def phi(L: np.ndarray) -> np.ndarray:
    return -W * np.log1p(np.asarray(L) / EPS)


@pytest.mark.parametrize(
    ("L_prev", "L", "terminal"), [(3.0, 2.5, False), (0.02, 0.5, False), (1.0, 0.001, True), (0.0, 4.0, True)]
)
def test_the_shaping_term_on_hand_made_transitions(L_prev: float, L: float, terminal: bool) -> None:
    after = 0.0 if terminal else -math.log(1.0 + L / EPS)
    expected = GAMMA * after + math.log(1.0 + L_prev / EPS)
    assert shaping_term(GAMMA, L_prev, L, EPS, terminal) == pytest.approx(expected, rel=1e-14)
    assert shaping_potential(0.0, EPS) == 0.0  # the target


def test_at_rest_the_term_is_one_minus_gamma_times_minus_phi_and_zero_at_the_target() -> None:
    """The exact property: for x_k+1 = x_k (at rest, not terminated) F = (gamma - 1) Phi(x_k) =
    (1 - gamma) log(1 + L / eps) >= 0, which is exactly 0 at the target (L = 0), over any number
    of steps; and a robot that rests at its target and terminates there (parks) gets F = 0 too."""
    for _ in range(1000):
        assert shaping_term(GAMMA, 0.0, 0.0, EPS, False) == 0.0
        assert shaping_term(GAMMA, 0.0, 0.0, EPS, True) == 0.0
    for L in (1e-4, 0.05, 3.0):
        assert shaping_term(GAMMA, L, L, EPS, False) == pytest.approx((1 - GAMMA) * math.log1p(L / EPS), rel=1e-12)


def _resting_task(heading_error: float) -> tuple[ParkingTask, np.ndarray]:
    """One robot at rest at its target pose but for ``heading_error`` [rad] of the platform, in
    acceleration mode: zero actions keep it exactly where it is."""
    task = ParkingTask(EnvConfig(scenario="random1", reward_weights=SHAPING_ONLY), 1)
    x = task.scenario.target_state().astype(np.float64).copy()
    x[:, 2] += heading_error
    x[:, 5:] = 0.0
    return task, x[None]


def test_a_stalled_robot_at_rest_is_paid_exactly_one_minus_gamma_of_its_potential_per_step() -> None:
    task, x = _resting_task(0.15)  # the stall: 0.15 rad off, outside the 0.1 rad tolerance
    out = task.reset(None, x)
    L0 = float(out.lyapunov[0, 0])
    assert L0 > 0.0
    for _ in range(100):
        out = task.step(np.zeros((1, 1, 4)))
        assert task.active[0, 0] and float(out.lyapunov[0, 0]) == L0  # at rest: the same state
        assert out.rewards[0, 0] == pytest.approx(-(1 - GAMMA) * phi(L0), rel=1e-12)


def test_a_robot_resting_at_its_target_is_paid_nothing() -> None:
    task, x = _resting_task(0.0)
    out = task.reset(None, x)
    assert float(out.lyapunov[0, 0]) == 0.0
    out = task.step(np.zeros((1, 1, 4)))
    assert out.terminated[0, 0] and out.is_success[0, 0]  # it parks where it rests
    assert out.rewards[0, 0] == 0.0


def _discounted_episode(env: gym.Env, actions) -> tuple[float, int, float, float, dict]:
    """(sum_k gamma^k r_k, T, Phi(x_0), Phi(x_T) of the robots still running at T, last info)."""
    obs, info = env.reset(seed=0)
    phi0 = float(phi(info["lyapunov_terms"]).sum())
    total, k = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(actions(k))
        total += GAMMA**k * r
        k += 1
        if term or trunc:
            break
    running = ~env.unwrapped.task.is_success[0] & (env.unwrapped.task.violation[0] < 0)
    phiT = 0.0 if term else float(phi(info["lyapunov_terms"][running]).sum())
    return total, k, phi0, phiT, info


def test_over_an_episode_the_discounted_sum_is_gamma_to_the_t_phi_end_minus_phi_start() -> None:
    # scenario1 under the LbCS (zero residual): mm_1 parks (Phi of its terminal state is 0),
    # the 22 s limit truncates mm_0 (the learner bootstraps: Phi(x_T) counts)
    env = gym.make("MMParking-v1", action_mode="residual", time_limit=22.0, reward_weights=SHAPING_ONLY)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    total, T, phi0, phiT, info = _discounted_episode(env, lambda k: zero)
    assert T == 440 and info["parked"].tolist() == [False, True] and phiT < 0.0
    assert total == pytest.approx(GAMMA**T * phiT - phi0, rel=1e-9)


def test_a_terminal_violation_ends_the_sum_at_minus_phi_start() -> None:
    env = gym.make("MMParking-v1", scenario="scenario2", reward_weights=SHAPING_ONLY)
    rng = np.random.default_rng(1)
    total, T, phi0, phiT, info = _discounted_episode(
        env, lambda k: rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
    )
    assert info["violation"] and phiT == 0.0  # end_on_failure: every robot terminated
    assert total == pytest.approx(-phi0, rel=1e-9)


def test_the_term_adds_to_the_other_rewards_and_weight_zero_leaves_them_as_they_were() -> None:
    """r(shaping = w) - r(shaping = 0) is w F step for step (the rest of the formula
    unchanged), on random residuals of a multi-robot env with the default weights."""
    base = {"progress_offset": EPS}
    with_shaping = {**base, "shaping": W, "shaping_gamma": GAMMA}
    envs = [
        mm_envs.batched_parallel_env(2, scenario="random2", action_mode="residual", reward_weights=rw)
        for rw in (base, with_shaping)
    ]
    outs = [e.reset(seed=4) for e in envs]
    L_prev = outs[0][1]["lyapunov"].copy()
    rng = np.random.default_rng(2)
    for _ in range(60):
        a = rng.uniform(-1, 1, (2, 2, 4)).astype(np.float32)
        mask = envs[0].agent_mask.copy()
        (o0, r0, te0, tr0, i0), (o1, r1, te1, tr1, i1) = (e.step(a) for e in envs)
        np.testing.assert_array_equal(o0, o1)
        L = i0["lyapunov"]
        F = np.where(te0, 0.0, GAMMA * phi(L)) - phi(L_prev)
        np.testing.assert_allclose(r1 - r0, np.where(mask, F, 0.0), rtol=1e-9, atol=1e-12)
        L_prev = np.where(mask, L, L_prev)
        if (te0 | tr0).all(axis=1).any():
            break


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"shaping": 1.0}, "needs reward_weights.shaping_gamma"),
        ({"shaping_gamma": 0.99}, "has no effect with reward_weights.shaping 0"),
        ({"shaping": 1.0, "shaping_gamma": 0.0}, r"shaping_gamma must be a discount in \(0, 1\], got 0.0"),
        ({"shaping": 1.0, "shaping_gamma": 1.5}, "shaping_gamma must be a discount"),
        ({"shaping": math.nan, "shaping_gamma": 0.9}, "reward_weights.shaping must be a finite number"),
    ],
)
def test_bad_shaping_settings_are_refused_naming_the_field(kw: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        RewardWeights(**kw)
    with pytest.raises(ValueError, match=needle):
        EnvConfig(reward_weights=kw)


def test_off_by_default_and_not_a_policy_option() -> None:
    rw = RewardWeights()
    assert rw.shaping == 0.0 and rw.shaping_gamma is None
    assert "reward_weights" not in EnvConfig().policy_contract()
