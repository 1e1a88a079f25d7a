"""Rewards, costs and episode ends of the parking task, from the world's physical outputs.

For agent i over one control interval, with a in [-1, 1]^4 its (clipped, dead-banded)
action and L_i = H_i + F_i R_i its own term of the Lyapunov function (3.12):

    r_i = w_progress  * [log(eps + L_i(x_k)) - log(eps + L_i(x_k+1))]
        + w_guide     * [G_i(x_k) - G_i(x_k+1)]
        + w_parking   * 1[agent i reached the parking posture in this step]
        - w_violation * 1[agent i entered an avoidance region in this step]
        - w_effort    * |a|^2 / 4

with eps = ``progress_offset`` (default 1: log(1 + L), nearly linear in L near the
target; a small eps makes the same relative decrease of L worth the same reward at every
scale, down to the parking tolerances, where L is of order 0.01) and G_i the guide
distance [m] of agent i's end effector to its target around the obstacles and bay lines
(:mod:`mm_envs.envs.guide`; ``w_guide`` is 0 by default, and the field is then not
built). Both difference terms are potential-based shaping: over an
episode they sum to the potential at the start minus the potential at the end.

``cost_i`` is 1 while any normalised avoidance value of agent i, tanh(m_f / s_f), is
below ``safety_margin`` (the Safety-Gymnasium convention of a per-step cost signal).

The physics (:mod:`mm_envs.envs.world`) never computes rewards; this module never
integrates anything.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._jit import JIT_NOALLOC
from .guide import guide_distance

__all__ = ["prepare_controls", "task_step"]


@njit(**JIT_NOALLOC)
def prepare_controls(actions, active, scale, deadband, clipped, controls):
    """Clip actions to [-1, 1], apply the dead band, into ``clipped``; scale them into
    ``controls``.

    ``actions`` (B, n, 4) float; ``active`` (B, n) bool: inactive robots get zero
    control. ``deadband`` d in [0, 1): a -> sign(a) max(|a| - d, 0) / (1 - d), so that
    every |a| <= d acts as exactly 0 and +-1 stay the limits. Returns False (and stops)
    at the first value that is not finite.
    """
    B, n = actions.shape[0], actions.shape[1]
    for b in range(B):
        for i in range(n):
            for k in range(4):
                a = actions[b, i, k]
                if not math.isfinite(a):
                    return False
                a = min(1.0, max(-1.0, a))
                if deadband > 0.0:
                    m = max(abs(a) - deadband, 0.0) / (1.0 - deadband)
                    a = m if a > 0.0 else -m
                clipped[b, i, k] = a
                controls[b, i, k] = a * scale[k] if active[b, i] else 0.0
    return True


@njit(**JIT_NOALLOC)
def task_step(
    advance,
    active,
    clipped,
    phys,
    event,
    L_prev,
    X,
    guide,
    guide_h,
    G_prev,
    steps,
    step_limit,
    weights,
    end_on_failure,
    residual,
    scale,
    cost_threshold,
    rewards,
    terminated,
    truncated,
    is_success,
    violation,
    cost,
    reference,
):
    """Bookkeeping of one step for every advanced env (in place on the (B, n) arrays).

    ``weights`` = (progress, parking, violation, effort, guide, progress offset eps);
    ``cost_threshold`` (7,) the raw family values below which cost is 1. ``X`` (B, n, 9) the states after the
    step, ``guide`` (n, ny, nx) the guide node values of spacing ``guide_h`` (read only
    if the guide weight is not 0). Updates ``active``, ``L_prev``, ``G_prev``, ``steps``,
    ``is_success``, ``violation`` (family index, 7 integration failure, -1 none); writes
    ``rewards``, ``terminated``, ``truncated``, ``cost`` and ``reference`` (the action
    that follows the LbCS: clip(u_LbCS / scale) in acceleration mode, 0 in residual mode).
    """
    B, n = phys.shape[0], phys.shape[1]
    wp, wpark, wv, we, wg, eps = weights[0], weights[1], weights[2], weights[3], weights[4], weights[5]
    for b in range(B):
        for i in range(n):
            c = 0.0
            for f in range(7):
                if phys[b, i, 1 + f] < cost_threshold[f]:
                    c = 1.0
            cost[b, i] = c
            for k in range(4):
                reference[b, i, k] = 0.0 if residual else min(1.0, max(-1.0, phys[b, i, 8 + k] / scale[k]))
        if not advance[b]:
            for i in range(n):
                rewards[b, i] = 0.0
                terminated[b, i] = False
                truncated[b, i] = False
                L_prev[b, i] = phys[b, i, 0]  # a row just reset: the start of its episode
                if wg != 0.0:
                    G_prev[b, i] = guide_distance(guide, guide_h, i, X[b, i, 0], X[b, i, 1])
            continue
        steps[b] += 1
        env_fail = False
        for i in range(n):
            if active[b, i] and 0 <= event[b, i] <= 7:
                env_fail = True
        limit = steps[b] >= step_limit
        for i in range(n):
            L = phys[b, i, 0]
            if not active[b, i]:
                rewards[b, i] = 0.0
                terminated[b, i] = False
                truncated[b, i] = False
                L_prev[b, i] = L
                continue
            ev = event[b, i]
            parked = ev == 8
            failed = 0 <= ev <= 7
            if not (L > 0.0 and L_prev[b, i] > 0.0):
                progress = 0.0
            elif eps == 1.0:
                progress = math.log1p(L_prev[b, i]) - math.log1p(L)
            else:
                progress = math.log(eps + L_prev[b, i]) - math.log(eps + L)
            if not math.isfinite(progress):
                progress = 0.0
            e = 0.0
            for k in range(4):
                e += clipped[b, i, k] * clipped[b, i, k]
            r = wp * progress - we * 0.25 * e
            if wg != 0.0:
                G = guide_distance(guide, guide_h, i, X[b, i, 0], X[b, i, 1])
                r += wg * (G_prev[b, i] - G)
                G_prev[b, i] = G
            if parked:
                r += wpark
                is_success[b, i] = True
            if failed:
                r -= wv
                violation[b, i] = ev
            rewards[b, i] = r
            term = parked or failed or (end_on_failure and env_fail)
            terminated[b, i] = term
            truncated[b, i] = (not term) and limit
            if term or limit:
                active[b, i] = False
            L_prev[b, i] = L


def cost_thresholds(avoidance_scales: tuple[float, ...], safety_margin: float) -> np.ndarray:
    """Raw family values m_f below which tanh(m_f / s_f) < safety_margin."""
    return np.asarray(avoidance_scales, dtype=np.float64) * math.atanh(safety_margin)
