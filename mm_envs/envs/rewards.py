"""The reward and the cost of an agent over one control interval.

The reward formula, its weights and defaults, and the cost are specified once, in
docs/environments.md (Rewards); :func:`agent_reward` and :func:`agent_cost` implement
them.

The physics (:mod:`mm_envs.envs.physics`) never computes rewards; this module never
integrates anything.
"""

from __future__ import annotations

import math

from numba import njit

from mm_envs.core._jit import JIT_NOALLOC
from mm_envs.core.layout import N_FAMILIES

from .records import PHYS_FAMILY_MIN, W_EFFORT, W_GUIDE, W_PARKING, W_PROGRESS, W_PROGRESS_OFFSET, W_VIOLATION

__all__ = ["agent_cost", "agent_reward", "progress_term", "shaping_potential", "shaping_term"]


@njit(**JIT_NOALLOC)
def progress_term(L_prev: float, L: float, eps: float) -> float:
    """log(eps + L_prev) - log(eps + L); 0 where either L is not positive or the
    difference is not finite."""
    if not (L > 0.0 and L_prev > 0.0):
        return 0.0
    if eps == 1.0:
        p = math.log1p(L_prev) - math.log1p(L)
    else:
        p = math.log(eps + L_prev) - math.log(eps + L)
    return p if math.isfinite(p) else 0.0


@njit(**JIT_NOALLOC)
def shaping_potential(L: float, eps: float) -> float:
    """Phi = -log(1 + L / eps) of the discounted shaping term: 0 at the target (L = 0),
    negative elsewhere."""
    return -math.log1p(L / eps)


@njit(**JIT_NOALLOC)
def shaping_term(gamma: float, L_prev: float, L: float, eps: float, terminal: bool) -> float:
    """F = gamma Phi(x_k+1) - Phi(x_k) (Ng, Harada and Russell 1999), with Phi(x_k+1) = 0
    when the agent's episode terminated in this interval (parked, failed), so that the
    shaping does not change which policies are optimal; at a truncation the learner
    bootstraps from x_k+1, so Phi(x_k+1) counts as usual."""
    after = 0.0 if terminal else shaping_potential(L, eps)
    return gamma * after - shaping_potential(L_prev, eps)


@njit(**JIT_NOALLOC)
def agent_reward(weights, shaping, L_prev, L, clipped_action, guide_decrease, parked, failed, terminal):
    """r_i of one interval: ``weights`` the W_* record, ``shaping`` (weight, gamma) of the
    discounted shaping term, ``clipped_action`` (4,) in [-1, 1] (after the filter and the
    dead band), ``guide_decrease`` G_i(x_k) - G_i(x_k+1) (0 with the guide weight 0),
    ``terminal`` the agent's episode terminated in this interval."""
    e = 0.0
    for k in range(4):
        e += clipped_action[k] * clipped_action[k]
    r = weights[W_PROGRESS] * progress_term(L_prev, L, weights[W_PROGRESS_OFFSET]) - weights[W_EFFORT] * 0.25 * e
    if weights[W_GUIDE] != 0.0:
        r += weights[W_GUIDE] * guide_decrease
    if shaping[0] != 0.0:
        r += shaping[0] * shaping_term(shaping[1], L_prev, L, weights[W_PROGRESS_OFFSET], terminal)
    if parked:
        r += weights[W_PARKING]
    if failed:
        r -= weights[W_VIOLATION]
    return r


@njit(**JIT_NOALLOC)
def agent_cost(phys_row, cost_threshold) -> float:
    """1.0 while some family minimum of the agent (``phys_row``, the PHYS_* record) is
    below its threshold (raw values of tanh(m_f / s_f) = safety_margin), else 0.0."""
    c = 0.0
    for f in range(N_FAMILIES):
        if phys_row[PHYS_FAMILY_MIN + f] < cost_threshold[f]:
            c = 1.0
    return c
