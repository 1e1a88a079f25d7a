"""Actions: what a policy's output becomes before the physics sees it.

Each channel of an action a is clipped to [-1, 1], passed through the action filter (a
first-order low pass, ``action_filter``; off by default), then the dead band, and
scaled by ``action_scale`` into (dv/dt, dw1/dt, dw2/dt, dw3/dt): the accelerations
(acceleration mode) or the residual added to u_LbCS (residual mode). NaN or inf is
refused (the caller raises ``ValueError``). :func:`applied_controls` reads back what the
physics then applied at the start of an interval: in residual mode u_LbCS plus the residual
after the safety filter and the speed guard.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from mm_envs.core._jit import JIT, JIT_NOALLOC
from mm_envs.core.integrator import _rhs, make_integrator_scratch
from mm_envs.core.layout import (
    MODE_LBCS,
    MODE_LBCS_FILTERED,
    WS_PRESENT,
    unpack_params,
)

from .records import (
    CFG_MODE,
    OPTS_EXACT,
    PHYSICS_ACCELERATION,
    PHYSICS_RESIDUAL,
    WR_CFG,
    WR_CONTROLS,
    WR_OPTS,
    WR_PARAMS,
    WR_PRESENT,
)

__all__ = ["action_array", "applied_controls", "filter_observation", "prepare_controls"]


def action_array(value: Any, shape: tuple[int, ...], what: str, layout: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape``, refusing what is not an array of real
    numbers (complex numbers, strings, objects, booleans) with a message naming ``what``.

    :param value: the action(s) as given.
    :param shape: the shape they must have.
    :param what: the name used in messages (e.g. ``"action of agent 'mm_0'"``).
    :param layout: what the entries are, for the shape message.
    """
    if type(value) is np.ndarray and value.dtype.kind == "f" and value.shape == shape:
        return value.astype(np.float64, copy=False)  # the common case, checked cheaply
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        shown = repr(value)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise TypeError(f"{what} must be real numbers (int or float), got dtype {arr.dtype}: {shown}")
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape} ({layout}), got shape {arr.shape}")
    return arr.astype(np.float64, copy=False)


@njit(**JIT_NOALLOC)
def prepare_controls(actions, active, advance, scale, deadband, alpha, filtered, clipped, controls):
    """Clip actions to [-1, 1], filter them, apply the dead band, into ``clipped``; scale
    them into ``controls``.

    ``actions`` (B, n, 4) float; ``active`` (B, n) bool: inactive robots get zero
    control, and their actions are ignored (not even checked). ``alpha`` in (0, 1] is the
    action filter's 1 - exp(-dt / tau) (docs/environments.md, ``action_filter``): the
    state ``filtered`` (B, n, 4) becomes y + alpha (a - y) in the rows ``advance`` (B,) bool
    (only an interval that runs moves the filter); alpha = 1 is off (y = a, exactly).
    ``deadband`` d in [0, 1): y -> sign(y) max(|y| - d, 0) / (1 - d), so that every
    |y| <= d acts as exactly 0 and +-1 stay the limits (after the filter, so that a filtered
    action decaying to 0 reaches exact 0, the LbCS in residual mode). Returns False (and stops)
    at the first value that is not finite, before anything changes (the filter state persists).
    """
    B, n = actions.shape[0], actions.shape[1]
    for b in range(B):
        for i in range(n):
            if active[b, i]:
                for k in range(4):
                    if not math.isfinite(actions[b, i, k]):
                        return False
    for b in range(B):
        for i in range(n):
            if not active[b, i]:
                for k in range(4):
                    clipped[b, i, k] = 0.0
                    controls[b, i, k] = 0.0
                continue
            for k in range(4):
                a = min(1.0, max(-1.0, actions[b, i, k]))
                if alpha < 1.0:
                    a = filtered[b, i, k] + alpha * (a - filtered[b, i, k])
                if advance[b]:
                    filtered[b, i, k] = a
                if deadband > 0.0:
                    m = max(abs(a) - deadband, 0.0) / (1.0 - deadband)
                    a = m if a > 0.0 else -m
                clipped[b, i, k] = a
                controls[b, i, k] = a * scale[k]
    return True


@njit(**JIT_NOALLOC)
def filter_observation(filtered, obs, offset):
    """Write every agent's action-filter state y (4,) into ``obs[:, :, offset:offset + 4]``
    (the ``action_filter`` block: with the next action it determines the next control, so the
    filtered task stays Markov)."""
    B, n = filtered.shape[0], filtered.shape[1]
    for b in range(B):
        for i in range(n):
            for k in range(4):
                obs[b, i, offset + k] = filtered[b, i, k]


@njit(**JIT)
def applied_controls(world, states, rows, out):
    """The accelerations u (B, n, 4) that the physics applies at the start of a control
    interval from ``states`` with the world's controls (after clip, filter, dead band and scale):
    the controls themselves in acceleration mode; in residual mode u_LbCS(x) plus the
    residual as the integrator's right-hand side sees it (the safety filter, then the
    speed guard, :mod:`mm_envs.core.integrator`). Rows not in ``rows`` (bool (B,)) get 0.

    ``world`` is the world record (:mod:`mm_envs.envs.physics`); ``states`` (B, n, 9) the
    states the interval started from (the world's own are those at its end).
    """
    U, cfg, opts = world[WR_CONTROLS], world[WR_CFG], world[WR_OPTS]
    B, n = states.shape[0], states.shape[1]
    physics = int(cfg[CFG_MODE])
    for b in range(B):
        for i in range(n):
            for k in range(4):
                out[b, i, k] = U[b, i, k] if rows[b] else 0.0
    if physics == PHYSICS_ACCELERATION:
        return
    mode = MODE_LBCS if physics == PHYSICS_RESIDUAL else MODE_LBCS_FILTERED
    params = world[WR_PARAMS]  # one row for every env, or one per env
    P = unpack_params(params[0])
    ws, _, _, _, rbuf = make_integrator_scratch(n)
    xdot = np.empty((n, 9))
    u = np.empty((n, 4))
    moving = np.zeros(n, dtype=np.bool_)  # the robots still running at the start were not frozen
    present = world[WR_PRESENT]
    for b in range(B):
        if rows[b]:
            if params.shape[0] > 1:
                P = unpack_params(params[b])
            for i in range(n):  # absent robots are not in L (mm_envs.envs.physics)
                ws[WS_PRESENT][i] = present[b, i]
            # opts rows 0 and 1 differ in event location only, not in the filter or the guard
            _rhs(states[b], P, mode, U[b], moving, ws, xdot, u, opts[OPTS_EXACT], rbuf)
            for i in range(n):
                for k in range(4):
                    out[b, i, k] = u[i, k]
