"""Actions: what a policy's output becomes before the physics sees it.

Each channel of an action a is clipped to [-1, 1], passed through the dead band and
scaled by ``action_scale`` into (dv/dt, dw1/dt, dw2/dt, dw3/dt): the accelerations
(acceleration mode) or the residual added to u_LbCS (residual mode). NaN or inf is
refused (the caller raises ``ValueError``).
"""

from __future__ import annotations

import math

from numba import njit

from mm_envs.core._jit import JIT_NOALLOC

__all__ = ["prepare_controls"]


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
