"""Adaptive Dormand-Prince 5(4) integration of the closed loop with a domain guard.

The closed loop is stiff near a barrier (|u| reaches several hundred in Scenario 2) and
fixed-step RK4 at dt >= 1e-3 jumps across barriers (docs/model.md, integration). Each step here
is an embedded Dormand-Prince 5(4) step with the usual error control, and a step is
*rejected and shrunk* whenever any stage state, or the end state, is not finite or lies
outside D(L) (some avoidance function <= 0): L and the controller are only defined on
D(L). The stage-7 evaluation at the end state is reused (FSAL) and doubles as the
domain check of that state.

When the step size falls below ``h_min`` or the step budget is used up the integrator
stops and returns a status code; the Python callers turn a non-zero status into
:class:`IntegrationError` with the time and the reason. Nothing is dropped silently.

Control modes (``mode``):

* ``MODE_LBCS``: u = u_LbCS(x(t)) + offset, the controller re-evaluated at every stage.
* ``MODE_LBCS_FILTERED``: as ``MODE_LBCS`` with the residual ``offset`` passed through
  the Lyapunov safety filter (:func:`mm_envs.core.filters.safety_filter`, kappa =
  ``IntegratorOptions.safety_kappa``, eps = ``IntegratorOptions.safety_epsilon``) at
  every stage: dL/dt <= -(1 - kappa) sum delta w^2 wherever the right-hand side is
  evaluated, whatever the offset.
* ``IntegratorOptions.speed_guard`` g > 0 (both LbCS modes, after the filter): the
  residual passes through :func:`mm_envs.core.filters.speed_guard` at every stage, so no
  residual drives a rate across its bound.
* ``MODE_OPEN_LOOP``: u = offset, held constant (the controller is not evaluated, but
  the domain guard still is, so a step never ends outside D(L) unnoticed:
  it is reported with ``STATUS_LEFT_DOMAIN`` at the first stage that leaves it).

Besides D(L), every stage keeps each th3 on the side of 0 where the interval started:
S_i1 = |th3| is positive on both sides, so a stage that jumps across th3 = 0 would
otherwise go unnoticed (docs/model.md, reading 8).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._jit import JIT, JIT_NOALLOC
from .filters import safety_filter, speed_guard
from .kinematics import kinematics_into
from .layout import (
    MODE_LBCS,
    MODE_LBCS_FILTERED,
    MODE_OPEN_LOOP,
    OPT_ATOL,
    OPT_DOMAIN_MARGIN,
    OPT_H_EVENT,
    OPT_H_MAX,
    OPT_H_MIN,
    OPT_MAX_STEPS,
    OPT_RTOL,
    OPT_SAFETY_EPSILON,
    OPT_SAFETY_KAPPA,
    OPT_SIZE,
    OPT_SPEED_GUARD,
    P_GEOM,
    ST_ACCEPTED,
    ST_EVALS,
    ST_K1_VALID,
    ST_REJECTED,
    WS_PRESENT,
    WS_TRIG,
)
from .lyapunov import closed_loop_rhs, lyapunov_core, make_workspace

__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "MODE_LBCS",
    "MODE_LBCS_FILTERED",
    "MODE_OPEN_LOOP",
    "STATUS_MESSAGES",
    "IntegrationError",
    "IntegratorOptions",
    "integrate_interval",
    "integrate_interval_into",
    "make_integrator_scratch",
]

# the tolerances of IntegratorOptions by default (simulate's, and the environments' unless
# EnvConfig.integrator_rtol relaxes rtol)
DEFAULT_RTOL = 1e-7
DEFAULT_ATOL = 1e-9

STATUS_OK = 0
STATUS_STEP_TOO_SMALL = 1
STATUS_MAX_STEPS = 2
STATUS_LEFT_DOMAIN = 3
STATUS_MESSAGES = {
    STATUS_OK: "ok",
    STATUS_STEP_TOO_SMALL: "step size fell below h_min: no progress is possible without leaving D(L)",
    STATUS_MAX_STEPS: "step budget exhausted",
    STATUS_LEFT_DOMAIN: "the state left D(L) (an avoidance function reached 0)",
}


class IntegrationError(RuntimeError):
    """The integrator could not make progress; ``status``, ``time`` and ``state`` say where."""

    def __init__(self, status: int, time: float, state: np.ndarray, detail: str = "") -> None:
        self.status = status
        self.time = time
        self.state = state
        msg = f"integration failed at t = {time:.6g} s: {STATUS_MESSAGES.get(status, status)}"
        super().__init__(msg + (f" ({detail})" if detail else ""))


class IntegratorOptions:
    """Tolerances of the adaptive integrator.

    :param rtol: relative tolerance of the local error estimate.
    :param atol: absolute tolerance [state units].
    :param h_init: first trial step [s].
    :param h_min: smallest step before giving up [s].
    :param h_max: largest step [s].
    :param max_steps: step budget (accepted + rejected) per integration call.
    :param safety_kappa: kappa in [0, 1) of the safety filter (``MODE_LBCS_FILTERED``).
    :param safety_epsilon: below |h w| = safety_epsilon the filtered residual is scaled
        down linearly, keeping the filter continuous at w = 0 [units of h w].
    :param h_event: a step that leaves D(L) and shrinks below this size ends the call with
        ``STATUS_LEFT_DOMAIN`` (the crossing located to within h_event) instead of
        creeping up to the boundary down to ``h_min`` [s]; 0 (default) disables it. The
        environments use it: a policy that drives a robot out of D(L) fails quickly.
    :param speed_guard: g in [0, 1]: with g > 0 the residual of the LbCS modes passes
        through :func:`mm_envs.core.filters.speed_guard` (components pushing a rate towards
        its bound fade out once |w| > sqrt(1 - g) b, and are 0 near it); 0 (default)
        disables it.
    :param domain_margin: a stage counts as outside D(L) once any avoidance function is
        <= domain_margin (default 0, D(L) itself). Near the speed barriers the closed
        loop is singular (h_iv = 1 + beta F_i / U_iv^2), and a residual pushing across
        makes the error control shrink the step towards ``h_min``; a small margin
        turns that approach into a located event.
    """

    def __init__(
        self,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        h_init: float = 1e-3,
        h_min: float = 1e-12,
        h_max: float = 0.5,
        max_steps: int = 10_000_000,
        safety_kappa: float = 0.5,
        safety_epsilon: float = 0.01,
        h_event: float = 0.0,
        domain_margin: float = 0.0,
        speed_guard: float = 0.0,
    ) -> None:
        for name, v in (("rtol", rtol), ("atol", atol), ("h_init", h_init), ("h_min", h_min), ("h_max", h_max)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"IntegratorOptions.{name} must be a positive finite number, got {v!r}")
        if h_min > h_max:
            raise ValueError(f"IntegratorOptions.h_min ({h_min}) exceeds h_max ({h_max})")
        if max_steps < 1:
            raise ValueError(f"IntegratorOptions.max_steps must be >= 1, got {max_steps!r}")
        if not (0.0 <= safety_kappa < 1.0):
            raise ValueError(f"IntegratorOptions.safety_kappa must lie in [0, 1), got {safety_kappa!r}")
        self.safety_kappa = float(safety_kappa)
        if not (math.isfinite(safety_epsilon) and safety_epsilon > 0):
            raise ValueError(
                f"IntegratorOptions.safety_epsilon must be a positive finite number, got {safety_epsilon!r}"
            )
        self.safety_epsilon = float(safety_epsilon)
        if not (math.isfinite(h_event) and h_event >= 0):
            raise ValueError(f"IntegratorOptions.h_event must be a finite number >= 0, got {h_event!r}")
        self.h_event = float(h_event)
        if not (math.isfinite(domain_margin) and domain_margin >= 0):
            raise ValueError(f"IntegratorOptions.domain_margin must be a finite number >= 0, got {domain_margin!r}")
        self.domain_margin = float(domain_margin)
        if not (math.isfinite(speed_guard) and 0.0 <= speed_guard <= 1.0):
            raise ValueError(f"IntegratorOptions.speed_guard must lie in [0, 1], got {speed_guard!r}")
        self.speed_guard = float(speed_guard)
        self.rtol, self.atol, self.h_init, self.h_min, self.h_max, self.max_steps = (
            rtol,
            atol,
            h_init,
            h_min,
            h_max,
            int(max_steps),
        )

    def as_array(self) -> np.ndarray:
        """The options as the kernels read them: the ``OPT_*`` record of
        :mod:`mm_envs.core.layout` (``h_init`` is the caller's first trial step)."""
        out = np.empty(OPT_SIZE)
        out[OPT_RTOL] = self.rtol
        out[OPT_ATOL] = self.atol
        out[OPT_H_MIN] = self.h_min
        out[OPT_H_MAX] = self.h_max
        out[OPT_MAX_STEPS] = float(self.max_steps)
        out[OPT_SAFETY_KAPPA] = self.safety_kappa
        out[OPT_SAFETY_EPSILON] = self.safety_epsilon
        out[OPT_H_EVENT] = self.h_event
        out[OPT_DOMAIN_MARGIN] = self.domain_margin
        out[OPT_SPEED_GUARD] = self.speed_guard
        return out


# Dormand-Prince 5(4) tableau
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# error coefficients b - b*
_E1, _E3, _E4, _E5, _E6, _E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40


@njit(**JIT_NOALLOC)
def _rhs(x, P, mode, offset, frozen, ws, xdot, u, opts, rbuf):
    guard = opts[OPT_SPEED_GUARD]
    if mode == MODE_LBCS:
        if guard > 0.0:
            speed_guard(x, P, guard, offset, rbuf)
            mn = closed_loop_rhs(x, P, rbuf, ws, xdot, u)
        else:
            mn = closed_loop_rhs(x, P, offset, ws, xdot, u)
    elif mode == MODE_LBCS_FILTERED:
        mn = closed_loop_rhs(x, P, offset, ws, xdot, u)
        safety_filter(x, P, ws, opts[OPT_SAFETY_KAPPA], opts[OPT_SAFETY_EPSILON], offset, rbuf)
        if guard > 0.0:
            # after the filter: shrinking components with r w > 0 keeps r in its half-space
            speed_guard(x, P, guard, rbuf, rbuf)
        for i in range(x.shape[0]):
            for k in range(4):
                u[i, k] += rbuf[i, k] - offset[i, k]
                xdot[i, 5 + k] = u[i, k]
    else:
        mn = lyapunov_core(x, P, False, ws)
        kinematics_into(x, P[P_GEOM], ws[WS_TRIG], offset, xdot)
        for i in range(x.shape[0]):
            for k in range(4):
                u[i, k] = offset[i, k]
    for i in range(x.shape[0]):
        if frozen[i]:
            for k in range(9):
                xdot[i, k] = 0.0
            for k in range(4):
                u[i, k] = 0.0
    return mn


@njit(**JIT_NOALLOC)
def _same_side(x, side):
    for i in range(x.shape[0]):
        if x[i, 4] * side[i] <= 0.0:
            return False
    return True


@njit(**JIT_NOALLOC)
def all_finite(a):
    """No NaN or inf in the array ``a``."""
    for v in a.flat:
        if not math.isfinite(v):
            return False
    return True


@njit(**JIT)
def make_integrator_scratch(n):
    """Scratch arrays of :func:`integrate_interval_into` for n robots:
    ``(ws, u, stages, side, rbuf)`` with the :func:`~mm_envs.core.lyapunov.make_workspace`
    ``ws``, u (n, 4), the stage buffers k2..k7, y, yn (8, n, 9), side (n,), rbuf (n, 4)."""
    return make_workspace(n), np.empty((n, 4)), np.empty((8, n, 9)), np.empty(n), np.empty((n, 4))


@njit(**JIT)
def integrate_interval(x, t0, t1, h, P, mode, offset, frozen, opts, k1, stats):
    """Integrate one state ``x`` (n, 9) in place from t0 to t1.

    ``offset`` (n, 4) is added to u_LbCS (``MODE_LBCS``) or is u itself
    (``MODE_OPEN_LOOP``); robots with ``frozen[i]`` (n,) bool do not move (parked robots
    that stay in place as static obstacles). ``opts`` is :meth:`IntegratorOptions.as_array`.

    ``k1`` holds f(x(t0)) on entry if ``stats[ST_K1_VALID] == 1`` (FSAL carry-over) and
    f(x(t1)) on return. ``h`` is the trial step; returns ``(status, h_next)``. ``stats``
    (``ST_SIZE``,) accumulates the ``ST_*`` record of :mod:`mm_envs.core.layout` (rhs
    evaluations, accepted steps, rejected steps, k1-valid flag).
    """
    return integrate_interval_into(
        x, t0, t1, h, P, mode, offset, frozen, opts, k1, stats, make_integrator_scratch(x.shape[0])
    )


@njit(**JIT_NOALLOC)
def integrate_interval_into(x, t0, t1, h, P, mode, offset, frozen, opts, k1, stats, scratch):
    """:func:`integrate_interval` with its scratch arrays passed in
    (:func:`make_integrator_scratch`): no allocation, for callers that step many states."""
    rtol, atol, h_min, h_max = opts[OPT_RTOL], opts[OPT_ATOL], opts[OPT_H_MIN], opts[OPT_H_MAX]
    max_steps, h_event, margin = opts[OPT_MAX_STEPS], opts[OPT_H_EVENT], opts[OPT_DOMAIN_MARGIN]
    n = x.shape[0]
    ws, u, stages, side, rbuf = scratch
    k2 = stages[0]
    k3 = stages[1]
    k4 = stages[2]
    k5 = stages[3]
    k6 = stages[4]
    k7 = stages[5]
    y = stages[6]
    yn = stages[7]
    present = ws[WS_PRESENT]
    size = 0  # the RMS error runs over the robots that exist (an absent one is no state)
    for i in range(n):  # sign of th3 at t0 (docs/model.md, reading 8)
        side[i] = 1.0 if x[i, 4] > 0.0 else -1.0
        if present[i]:
            size += x.shape[1]
    t = t0
    h = min(max(h, h_min), h_max)
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return STATUS_MAX_STEPS, h
        steps += 1
        if stats[ST_K1_VALID] == 0.0:
            mn = _rhs(x, P, mode, offset, frozen, ws, k1, u, opts, rbuf)
            stats[ST_EVALS] += 1
            if not (mn > 0.0) or not all_finite(k1) or not _same_side(x, side):
                return STATUS_LEFT_DOMAIN, h
            stats[ST_K1_VALID] = 1.0
        last = False
        hs = h
        if t + hs >= t1 or t1 - (t + hs) < 1e-12 * max(1.0, abs(t1)):
            hs = t1 - t
            last = True
        ok = True
        # stages; reject at the first stage outside D(L)
        for idx in range(x.size):
            y.flat[idx] = x.flat[idx] + hs * _A21 * k1.flat[idx]
        if not (_rhs(y, P, mode, offset, frozen, ws, k2, u, opts, rbuf) > margin and _same_side(y, side)):
            ok = False
        if ok:
            for idx in range(x.size):
                y.flat[idx] = x.flat[idx] + hs * (_A31 * k1.flat[idx] + _A32 * k2.flat[idx])
            ok = _rhs(y, P, mode, offset, frozen, ws, k3, u, opts, rbuf) > margin and _same_side(y, side)
        if ok:
            for idx in range(x.size):
                y.flat[idx] = x.flat[idx] + hs * (_A41 * k1.flat[idx] + _A42 * k2.flat[idx] + _A43 * k3.flat[idx])
            ok = _rhs(y, P, mode, offset, frozen, ws, k4, u, opts, rbuf) > margin and _same_side(y, side)
        if ok:
            for idx in range(x.size):
                y.flat[idx] = x.flat[idx] + hs * (
                    _A51 * k1.flat[idx] + _A52 * k2.flat[idx] + _A53 * k3.flat[idx] + _A54 * k4.flat[idx]
                )
            ok = _rhs(y, P, mode, offset, frozen, ws, k5, u, opts, rbuf) > margin and _same_side(y, side)
        if ok:
            for idx in range(x.size):
                y.flat[idx] = x.flat[idx] + hs * (
                    _A61 * k1.flat[idx]
                    + _A62 * k2.flat[idx]
                    + _A63 * k3.flat[idx]
                    + _A64 * k4.flat[idx]
                    + _A65 * k5.flat[idx]
                )
            ok = _rhs(y, P, mode, offset, frozen, ws, k6, u, opts, rbuf) > margin and _same_side(y, side)
        if ok:
            for idx in range(x.size):
                yn.flat[idx] = x.flat[idx] + hs * (
                    _B1 * k1.flat[idx]
                    + _B3 * k3.flat[idx]
                    + _B4 * k4.flat[idx]
                    + _B5 * k5.flat[idx]
                    + _B6 * k6.flat[idx]
                )
            ok = (
                _rhs(yn, P, mode, offset, frozen, ws, k7, u, opts, rbuf) > margin
                and _same_side(yn, side)
                and all_finite(k7)
                and all_finite(yn)
            )
        stats[ST_EVALS] += 6
        if not ok:
            if mode == MODE_OPEN_LOOP:
                # open loop: no controller keeps the state inside; report, do not hide
                return STATUS_LEFT_DOMAIN, h
            stats[ST_REJECTED] += 1
            h = 0.25 * hs
            if h < h_min:
                return STATUS_STEP_TOO_SMALL, h
            if h < h_event:
                # the boundary of D(L) lies within h_event of t: located well enough
                return STATUS_LEFT_DOMAIN, h
            continue
        err = 0.0
        for idx in range(x.size):
            e = hs * (
                _E1 * k1.flat[idx]
                + _E3 * k3.flat[idx]
                + _E4 * k4.flat[idx]
                + _E5 * k5.flat[idx]
                + _E6 * k6.flat[idx]
                + _E7 * k7.flat[idx]
            )
            sc = atol + rtol * max(abs(x.flat[idx]), abs(yn.flat[idx]))
            err += (e / sc) ** 2
        err = math.sqrt(err / size)
        if err <= 1.0:
            t = t1 if last else t + hs
            for idx in range(x.size):
                x.flat[idx] = yn.flat[idx]
                k1.flat[idx] = k7.flat[idx]
            stats[ST_ACCEPTED] += 1
            fac = 5.0 if err == 0.0 else min(5.0, 0.9 * err**-0.2)
            hn = hs * fac
            # a step cut short to land on t1 must not shrink the next one
            h = min(h_max, max(hn, h) if last else hn)
        else:
            stats[ST_REJECTED] += 1
            h = hs * max(0.2, 0.9 * err**-0.2)
            if h < h_min:
                return STATUS_STEP_TOO_SMALL, h
    return STATUS_OK, h


@njit(**JIT)
def integrate_grid(x0, times, h0, P, mode, offset, opts, states, stats):
    """Integrate from ``times[0]`` through every time of ``times``; states (M, n, 9).

    Returns ``(status, index of the last state written)``.
    """
    x = x0.copy()
    k1 = np.empty_like(x)
    frozen = np.zeros(x.shape[0], dtype=np.bool_)
    states[0] = x
    h = h0
    scratch = make_integrator_scratch(x.shape[0])
    for s in range(1, times.shape[0]):
        status, h = integrate_interval_into(
            x, times[s - 1], times[s], h, P, mode, offset, frozen, opts, k1, stats, scratch
        )
        if status != STATUS_OK:
            return status, s - 1
        states[s] = x
    return STATUS_OK, times.shape[0] - 1


@njit(**JIT)
def integrate_batch(X, t0, t1, H, P, mode, offsets, frozen, opts, K1, stats, status):
    """:func:`integrate_interval` for a batch of independent states X (B, n, 9), in place.

    ``H`` (B,) trial steps (updated), ``offsets`` (B, n, 4), ``frozen`` (B, n) bool,
    ``K1`` (B, n, 9) FSAL buffers, ``stats`` (B, ST_SIZE) counters (``stats[b, ST_K1_VALID]`` marks K1[b]
    valid; clear it whenever X[b] or offsets[b] is changed from outside), ``status`` (B,)
    int64 out. A failing element does not stop the others.
    """
    scratch = make_integrator_scratch(X.shape[1])
    for b in range(X.shape[0]):
        st, H[b] = integrate_interval_into(
            X[b], t0, t1, H[b], P, mode, offsets[b], frozen[b], opts, K1[b], stats[b], scratch
        )
        status[b] = st
