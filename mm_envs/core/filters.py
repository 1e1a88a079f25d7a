"""Residual filters: what a policy's residual r may add to u_LbCS, at every integrator stage.

Both act on the residual of robot i in residual mode (u = u_LbCS + r), one interface:
``filter(x, P, ..., residual (n, 4), out (n, 4))``, called by
:func:`mm_envs.core.integrator.integrate_interval_into` (safety-control-gym's
``certify_action`` in compiled form).

* :func:`safety_filter`: restricts dL/dt <= -(1 - kappa) sum delta w^2 (L cannot rise).
* :func:`speed_guard`: keeps every rate inside its speed bound (3.9); L may rise.
"""

from __future__ import annotations

import math

from numba import njit

from ._jit import JIT_NOALLOC
from .layout import P_BOUNDS, P_DELTA, WS_H

__all__ = ["safety_filter", "speed_guard"]


@njit(**JIT_NOALLOC)
def safety_filter(x, P, ws, kappa, eps, residual, filtered):
    """Lyapunov safety filter: the residual restricted to dL/dt <= -(1 - kappa) sum delta w^2.

    With u = u_LbCS + r, dL/dt = -sum_iv delta_iv w_iv^2 + sum_iv h_iv r_iv w_iv. Robot i's
    residual r_i (``residual[i]``) is projected (Euclidean) onto the half-space

        sum_v h_iv w_iv r_iv <= kappa sum_v delta_iv w_iv^2,      kappa in [0, 1),

    r' = r - max(0, a.r - b) a / |a|^2 with a = h_i * w_i, b = kappa sum_v delta_iv w_iv^2,
    and then scaled by min(1, |a| / eps). The projection alone is discontinuous at w = 0
    (the half-space turns with the direction of w), which makes an adaptive integrator
    grind to microsecond steps wherever the closed loop slides along w = 0; the scaling
    makes the filter continuous there and keeps r' inside the half-space (b >= 0, so a
    shorter vector of the half-space stays in it). ``eps`` > 0 [units of h w]; ``ws``
    must hold :func:`lyapunov_core` at ``x`` (for h). Writes r' to ``filtered`` (n, 4).
    """
    delta = P[P_DELTA]
    hdiag = ws[WS_H]
    for i in range(x.shape[0]):
        s = 0.0
        b = 0.0
        aa = 0.0
        for k in range(4):
            a = hdiag[i, k] * x[i, 5 + k]
            s += a * residual[i, k]
            b += delta[i, k] * x[i, 5 + k] * x[i, 5 + k]
            aa += a * a
        b *= kappa
        corr = (s - b) / aa if (s > b and aa > 0.0) else 0.0
        scale = min(1.0, math.sqrt(aa) / eps)
        for k in range(4):
            filtered[i, k] = scale * (residual[i, k] - corr * hdiag[i, k] * x[i, 5 + k])


@njit(**JIT_NOALLOC)
def speed_guard(x, P, guard, residual, guarded):
    """Speed guard: each residual component that pushes a rate towards its bound is
    faded out as the rate nears the bound, and is 0 close to it.

    For rate w_v (v, w1, w2, w3) with bound b_v, U_v = (b_v^2 - w_v^2) / 2 (3.9) and
    U_g = g b_v^2 / 2 (g = ``guard`` in (0, 1]), a component with r_v w_v > 0 becomes
    r_v clip((U_v / U_g - 1/5) / (4/5), 0, 1): unchanged while U_v >= U_g (|w_v| <=
    sqrt(1 - g) b_v), 0 once U_v <= U_g / 5. The others are unchanged. Why no rate then
    crosses its bound: dU_v/dt = -w_v (u_LbCS,v + r_v), and below U_g / 5 only the LbCS
    term can push, which is O(U_v^2) there (u_LbCS,v = -(delta w + c) / h_v with
    h_v = 1 + beta F / U_v^2), so U_v decays no faster than 1 / t: it never reaches 0
    (nor, within an episode, the env's event margin). Unlike the safety filter it does
    not restrict dL/dt (a policy may still climb out of a minimum of L). Writes the
    guarded residual to ``guarded`` (n, 4) (may be ``residual`` itself).
    """
    bounds = P[P_BOUNDS]
    for i in range(x.shape[0]):
        for k in range(4):
            r = residual[i, k]
            w = x[i, 5 + k]
            if r * w > 0.0:
                b2 = bounds[k] * bounds[k]
                f = 1.25 * (b2 - w * w) / (guard * b2) - 0.25
                if f < 1.0:
                    r *= max(f, 0.0)
            guarded[i, k] = r
