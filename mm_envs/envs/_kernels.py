"""Compiled kernels of the environment world: one call advances and observes B envs.

The equations are the core's (:mod:`mm_envs.lyapunov`, :mod:`mm_envs.model`,
:mod:`mm_envs.integrate`); this module only composes them per control interval:

* acceleration mode: u held constant over the interval, fixed RK4 substeps of the
  open-loop kinematics (2.1) (:func:`mm_envs.lyapunov.kinematics_into`; w(t) = w + u t
  is exact), D(L) checked at the end of the interval with
  :func:`mm_envs.lyapunov.lyapunov_core` plus a sign test of th3 after every substep
  (S_1 = |th3| would not notice th3 jumping across 0). The open loop moves a body centre
  by at most ~0.5 m per 0.05 s interval, less than the width of every region, so no
  region can be crossed unnoticed; an excursion into a region and out again within one
  interval (a depth of order |acceleration| dt^2 / 8) can be;
* residual mode: the core's adaptive DP5(4) :func:`mm_envs.integrate.integrate_interval_into`
  in ``MODE_LBCS`` with the scaled action as the offset (``MODE_LBCS_FILTERED``, the
  Lyapunov safety filter applied to the offset at every stage, with ``safety_filter``).

Then parking detection, freezing, the per-robot L_i, family minima, the reference
u_LbCS and the observation of every robot. No rewards are computed here.

Packed arrays (built by :class:`mm_envs.envs.world.World`):

* ``cfg`` (float64): dt, substeps, mode (0 acceleration, 1 residual, 2 filtered residual), position tol,
  angle tol, speed tol, freeze_parked (0/1), observe_reference (0/1), number of own
  observation slots left for the task to fill before the neighbour blocks (the guide
  features, 0 or :data:`OBS_GUIDE`), wrap_heading (0 off, 1 start: wrap th1 when a row is
  observed without advancing, i.e. at a reset, 2 always: also after every advance).
* ``norm`` (float64): action scale (4), avoidance scales (7), workspace diagonal,
  width, height, v bounds (4), then per robot cos/sin of its target angles p3, p4, p5 (6).
* ``phys`` out (B, n, 12): L_i, family minima (7, :data:`mm_envs.FAMILIES` order), u_LbCS (4).
* ``event`` out (B, n) int64: -1 nothing, 0..6 entered that family's region, 7
  integration failure, 8 reached the parking posture (only for advanced rows).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mm_envs.integrate import (
    MODE_LBCS,
    MODE_LBCS_FILTERED,
    STATUS_MAX_STEPS,
    STATUS_OK,
    all_finite,
    integrate_interval_into,
    make_integrator_scratch,
)
from mm_envs.lyapunov import controls_from_gradient, lyapunov_core, make_workspace, unpack_params
from mm_envs.model import body_center_velocity, body_trig, end_effector_velocity

from .._jit import JIT, JIT_NOALLOC

EVENT_NONE = -1
EVENT_INTEGRATION = 7
EVENT_PARKED = 8

OBS_OWN_NO_REF = 23  # own features without the reference action
OBS_REF = 4
OBS_GUIDE = 3  # guide distance and direction, filled by the task (mm_envs.envs.guide)
OBS_PER_NEIGHBOUR = 14


def own_obs_size(observe_reference: bool, observe_guide: bool = False) -> int:
    """Length of an agent's own features (before the neighbour blocks)."""
    return OBS_OWN_NO_REF + (OBS_REF if observe_reference else 0) + (OBS_GUIDE if observe_guide else 0)


def obs_size(n_robots: int, observe_reference: bool, observe_guide: bool = False) -> int:
    """Length of one agent's observation vector."""
    return own_obs_size(observe_reference, observe_guide) + OBS_PER_NEIGHBOUR * (n_robots - 1)


@njit(**JIT)
def _scratch(n):
    """Scratch arrays of one env step (allocated once per batch call; each allocation
    costs ~40 ns, which matters at batch size 1)."""
    ws = make_workspace(n)
    return (
        ws,
        np.empty((n, 9)),  # x at the start of a residual interval
        np.empty((n, 9)),  # xn: end of an open-loop interval
        np.empty((n, 3, 2)),  # body centre velocities
        np.empty(n),  # neighbour distances
        np.empty(n, dtype=np.int64),  # neighbour order
        np.empty(n, dtype=np.bool_),  # th3 sign flipped
        np.empty((n, 4)),  # u_LbCS
        make_integrator_scratch(n),  # residual mode
    )


@njit(**JIT_NOALLOC)
def _ee_velocity_at(s, u, t, l0, l1, l2):
    """End-effector velocity (2.1) at time t of an interval with u held (exact angles/rates)."""
    hh = 0.5 * t * t
    trig = body_trig(s[2] + s[6] * t + u[1] * hh, s[3] + s[7] * t + u[2] * hh, s[4] + s[8] * t + u[3] * hh)
    return end_effector_velocity(s[5] + u[0] * t, s[6] + u[1] * t, s[7] + u[2] * t, s[8] + u[3] * t, trig, l0, l1, l2)


@njit(**JIT_NOALLOC)
def _crosses(a0, rate, acc, t1, level):
    """Does a0 + rate t + acc t^2 / 2 reach ``level`` for some t in (0, t1]?"""
    a1 = a0 + rate * t1 + 0.5 * acc * t1 * t1
    if (a1 - level > 0.0) != (a0 - level > 0.0) or a1 == level:
        return True
    if acc != 0.0:
        ts = -rate / acc
        if 0.0 < ts < t1:
            am = a0 + rate * ts + 0.5 * acc * ts * ts
            if (am - level > 0.0) != (a0 - level > 0.0) or am == level:
                return True
    return False


@njit(**JIT_NOALLOC)
def _first_violated_family(fam_min, i):
    for f in range(7):
        if not (fam_min[i, f] > 0.0):
            return f
    return EVENT_INTEGRATION


@njit(**JIT_NOALLOC)
def _advance_open_loop(x, u, frozen, P, dt, panels, scr, event):
    """One control interval with u held; False if it left D(L) (x then stays unchanged).

    With u constant, w(t) = w + u t and the angles th(t) = th + w t + u t^2 / 2 are
    exact; the end-effector position integrates the core's
    :func:`~mm_envs.model.end_effector_velocity` along them by Simpson's rule with
    ``panels`` panels (error ~ dt^5 / 2880 |d^4 v / dt^4| per panel, sub-micrometre at
    0.05 s). Being exact, the angle and rate trajectories are checked exactly against
    the singularity (3.8) and speed (3.9) regions over the whole interval (S_1 = |th3|
    > 0 at both ends would not exclude a crossing of th3 = 0); the other families are
    checked at the end of the interval with :func:`~mm_envs.lyapunov.lyapunov_core`.
    """
    ws, xn = scr[0], scr[2]
    flipped = scr[6]
    geom = P[0]
    l0, l1, l2 = geom[0], geom[1], geom[2]
    n = x.shape[0]
    half_pi = 0.5 * math.pi
    for i in range(n):
        s = x[i]
        ui = u[i]
        for k in range(9):
            xn[i, k] = s[k]
        flipped[i] = False
        if frozen[i]:
            continue
        # singularities over the whole interval: th3 = 0, |th3| = pi, |th2| = pi/2
        if (
            _crosses(s[4], s[8], ui[3], dt, 0.0)
            or _crosses(s[4], s[8], ui[3], dt, math.pi)
            or _crosses(s[4], s[8], ui[3], dt, -math.pi)
        ):
            flipped[i] = True
        if _crosses(s[3], s[7], ui[2], dt, half_pi) or _crosses(s[3], s[7], ui[2], dt, -half_pi):
            flipped[i] = True
        h = dt / panels
        vx0, vy0 = _ee_velocity_at(s, ui, 0.0, l0, l1, l2)
        ax = 0.0
        ay = 0.0
        for p in range(panels):
            t0 = p * h
            vxm, vym = _ee_velocity_at(s, ui, t0 + 0.5 * h, l0, l1, l2)
            vx1, vy1 = _ee_velocity_at(s, ui, t0 + h, l0, l1, l2)
            ax += (h / 6.0) * (vx0 + 4.0 * vxm + vx1)
            ay += (h / 6.0) * (vy0 + 4.0 * vym + vy1)
            vx0, vy0 = vx1, vy1
        xn[i, 0] = s[0] + ax
        xn[i, 1] = s[1] + ay
        hh = 0.5 * dt * dt
        for k in range(3):
            xn[i, 2 + k] = s[2 + k] + s[6 + k] * dt + ui[1 + k] * hh
        for k in range(4):
            xn[i, 5 + k] = s[5 + k] + ui[k] * dt
    if not all_finite(xn):
        for i in range(n):
            if not frozen[i]:
                event[i] = EVENT_INTEGRATION
        return False
    fam_min = ws[5]
    # an avoidance value exactly 0 is no special case: with error_model="numpy" its
    # 1/0 is inf, and the minimum 0 fails the test below
    mn = lyapunov_core(xn, P, True, ws)
    bad = not (mn > 0.0)
    for i in range(n):
        bad = bad or flipped[i]
    if bad:
        for i in range(n):
            if frozen[i]:
                continue
            if flipped[i]:
                event[i] = 5
                continue
            own = math.inf
            for f in range(7):
                own = min(own, fam_min[i, f])
            if not (own > 0.0):
                event[i] = _first_violated_family(fam_min, i)
        return False
    for idx in range(x.size):
        x.flat[idx] = xn.flat[idx]
    return True


@njit(**JIT_NOALLOC)
def _advance_residual(x, u, frozen, P, dt, opts, H, k1, stats, scr, event, mode):
    """DP5(4) over one interval with u = u_LbCS + offset; False if the interval failed."""
    ws = scr[0]
    x0 = scr[1]
    flipped = scr[6]
    n = x.shape[0]
    for idx in range(x.size):
        x0.flat[idx] = x.flat[idx]
    stats[3] = 0.0  # the offset changes every step: f(x) of the last call is stale
    st, h = integrate_interval_into(x, 0.0, dt, H[0], P, mode, u, frozen, opts, k1, stats, scr[8])
    H[0] = h
    any_flip = False
    for i in range(n):
        flipped[i] = (not frozen[i]) and (x[i, 4] > 0.0) != (x0[i, 4] > 0.0)
        any_flip = any_flip or flipped[i]
    if st == STATUS_OK and not any_flip:
        return True
    if any_flip or not all_finite(x):
        # th3 crossed 0 (S_1) or a non-finite state: back to the start of the interval
        for i in range(n):
            if flipped[i]:
                event[i] = 5
            elif not frozen[i] and not any_flip:
                event[i] = EVENT_INTEGRATION
        for idx in range(x.size):
            x.flat[idx] = x0.flat[idx]
        return False
    # x is the last accepted state, inside D(L): the robots closest to the boundary are
    # the ones whose region the integrator could not avoid (a moving-obstacle pair shares
    # one value, so both robots of the pair are named)
    lyapunov_core(x, P, False, ws)
    fam_min = ws[5]
    gmin = math.inf
    for i in range(n):
        if not frozen[i]:
            for f in range(7):
                gmin = min(gmin, fam_min[i, f])
    for i in range(n):
        if frozen[i]:
            continue
        own = math.inf
        best = 0
        for f in range(7):
            if fam_min[i, f] < own:
                own = fam_min[i, f]
                best = f
        if own == gmin:
            event[i] = EVENT_INTEGRATION if st == STATUS_MAX_STEPS else best
    return False


@njit(**JIT_NOALLOC)
def _angle_errors(T, norm, i):
    """(sin, cos) of th1 - p3, th2 - p4, th3 - p5 of robot i from the cached trig T of
    (th1, thQ, thT) and the target trig in ``norm`` (no new sin/cos evaluations)."""
    c1, s1, cq, sq, ct, st = T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5]
    c2 = cq * c1 + sq * s1  # th2 = thQ - th1
    s2 = sq * c1 - cq * s1
    c3 = ct * cq + st * sq  # th3 = thT - thQ
    s3 = st * cq - ct * sq
    b = 18 + 6 * i
    cp3, sp3, cp4, sp4, cp5, sp5 = norm[b], norm[b + 1], norm[b + 2], norm[b + 3], norm[b + 4], norm[b + 5]
    return (
        s1 * cp3 - c1 * sp3,
        c1 * cp3 + s1 * sp3,
        s2 * cp4 - c2 * sp4,
        c2 * cp4 + s2 * sp4,
        s3 * cp5 - c3 * sp5,
        c3 * cp5 + s3 * sp5,
    )


@njit(**JIT_NOALLOC)
def _observe(x, P, cfg, norm, frozen, scr, phys, obs):
    """phys and obs rows of one env from the workspace filled by lyapunov_core(x, grad=True)."""
    ws = scr[0]
    C, terms, fam_min, T = ws[0], ws[4], ws[5], ws[8]
    V = scr[3]
    dist = scr[4]
    order = scr[5]
    n = x.shape[0]
    target = P[2]
    observe_ref = cfg[7] > 0.5
    diag = norm[11]
    W = norm[12]
    Hh = norm[13]
    u = scr[7]
    controls_from_gradient(x, P, ws, u)
    geom, coef = P[0], P[9]
    for i in range(n):
        trig = (T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5])
        for m in range(3):
            vx, vy = body_center_velocity(x, i, trig, geom, coef, m)
            V[i, m, 0] = vx
            V[i, m, 1] = vy
    vscale = 2.0 * norm[14]
    for i in range(n):
        phys[i, 0] = terms[i]
        for f in range(7):
            phys[i, 1 + f] = fam_min[i, f]
        for k in range(4):
            phys[i, 8 + k] = 0.0 if frozen[i] else u[i, k]
        b = 18 + 6 * i
        c = norm[b]  # cos p3: the target frame
        s = norm[b + 1]
        ex = x[i, 0] - target[i, 0]
        ey = x[i, 1] - target[i, 1]
        obs[i, 0] = (c * ex + s * ey) / diag
        obs[i, 1] = (-s * ex + c * ey) / diag
        ae = _angle_errors(T, norm, i)
        for k in range(6):
            obs[i, 2 + k] = ae[k]
        for k in range(4):
            obs[i, 8 + k] = x[i, 5 + k] / norm[14 + k]
        for f in range(7):
            m = fam_min[i, f]
            obs[i, 12 + f] = 1.0 if m == math.inf else math.tanh(m / norm[4 + f])
        p = 19
        if observe_ref:
            for k in range(4):
                obs[i, p + k] = phys[i, 8 + k] / norm[k]
            p += 4
        obs[i, p] = 2.0 * x[i, 0] / W - 1.0
        obs[i, p + 1] = 2.0 * x[i, 1] / Hh - 1.0
        obs[i, p + 2] = T[i, 0]
        obs[i, p + 3] = T[i, 1]
        p += 4 + int(cfg[8])  # slots the task fills (the guide features)
        # the other robots, nearest platform centre first
        m = 0
        for j in range(n):
            if j != i:
                dist[m] = (C[j, 0, 0] - C[i, 0, 0]) ** 2 + (C[j, 0, 1] - C[i, 0, 1]) ** 2
                order[m] = j
                m += 1
        for a in range(1, m):
            dj = dist[a]
            oj = order[a]
            q = a - 1
            while q >= 0 and dist[q] > dj:
                dist[q + 1] = dist[q]
                order[q + 1] = order[q]
                q -= 1
            dist[q + 1] = dj
            order[q + 1] = oj
        for a in range(m):
            j = order[a]
            obs[i, p] = 1.0
            obs[i, p + 1] = 1.0 if frozen[j] else 0.0
            for k in range(3):
                dx = C[j, k, 0] - C[i, 0, 0]
                dy = C[j, k, 1] - C[i, 0, 1]
                obs[i, p + 2 + 2 * k] = (c * dx + s * dy) / diag
                obs[i, p + 3 + 2 * k] = (-s * dx + c * dy) / diag
                dvx = V[j, k, 0] - V[i, 0, 0]
                dvy = V[j, k, 1] - V[i, 0, 1]
                obs[i, p + 8 + 2 * k] = (c * dvx + s * dvy) / vscale
                obs[i, p + 9 + 2 * k] = (-s * dvx + c * dvy) / vscale
            p += OBS_PER_NEIGHBOUR
        for k in range(obs.shape[1]):
            v = obs[i, k]
            if not (v >= -1.0):  # also NaN
                obs[i, k] = -1.0 if v < -1.0 else 0.0
            elif v > 1.0:
                obs[i, k] = 1.0


@njit(**JIT_NOALLOC)
def _step_env(x, u, frozen, advance, P, cfg, norm, opts, H, k1, stats, scr, phys, event, obs):
    n = x.shape[0]
    ws = scr[0]
    for i in range(n):
        event[i] = EVENT_NONE
    fresh = False  # the workspace holds lyapunov_core(x, grad=True) of the current x
    if advance:
        if cfg[2] < 0.5:
            fresh = _advance_open_loop(x, u, frozen, P, cfg[0], int(cfg[1]), scr, event)
        else:
            mode = MODE_LBCS if cfg[2] < 1.5 else MODE_LBCS_FILTERED
            _advance_residual(x, u, frozen, P, cfg[0], opts, H, k1, stats, scr, event, mode)
    if cfg[9] > (1.5 if advance else 0.5):
        # wrap_heading: th1 back into [p3 - pi, p3 + pi) at a reset (a row observed, not
        # advanced; "start" and "always") and after every interval ("always"). Only F_i's
        # term rho (th1 - p3)^2 / 2 changes, and it drops, so L only jumps down.
        tg = P[2]
        for i in range(n):
            e = x[i, 2] - tg[i, 2]
            if not frozen[i] and (e < -math.pi or e >= math.pi):
                x[i, 2] -= 2.0 * math.pi * math.floor((e + math.pi) / (2.0 * math.pi))
                fresh = False
    if not fresh:
        lyapunov_core(x, P, True, ws)
    if advance:
        target = P[2]
        freeze_parked = cfg[6] > 0.5
        cos_tol = math.cos(cfg[4])
        changed = False
        for i in range(n):
            if frozen[i]:
                continue
            if event[i] < 0:
                # parked: |e - p| <= tol, every wrapped angle error <= tol (cos >= cos tol), speeds <= tol
                if (x[i, 0] - target[i, 0]) ** 2 + (x[i, 1] - target[i, 1]) ** 2 > cfg[3] * cfg[3]:
                    continue
                ok = True
                for k in range(4):
                    if abs(x[i, 5 + k]) > cfg[5]:
                        ok = False
                ae = _angle_errors(ws[8], norm, i)
                if ae[1] < cos_tol or ae[3] < cos_tol or ae[5] < cos_tol:
                    ok = False
                if not ok:
                    continue
                event[i] = EVENT_PARKED
                if not freeze_parked:
                    continue
            # stop in place: a static obstacle from now on
            frozen[i] = True
            for k in range(4):
                x[i, 5 + k] = 0.0
            changed = True
        if changed:
            lyapunov_core(x, P, True, ws)
    _observe(x, P, cfg, norm, frozen, scr, phys, obs)


@njit(**JIT_NOALLOC)
def _step_rows(lo, hi, X, U, frozen, advance, observe, P, cfg, norm, opts, H, K1, stats, phys, event, obs, scr):
    for b in range(lo, hi):
        if advance[b] or observe[b]:
            _step_env(
                X[b],
                U[b],
                frozen[b],
                advance[b],
                P,
                cfg,
                norm,
                opts,
                H[b : b + 1],
                K1[b],
                stats[b],
                scr,
                phys[b],
                event[b],
                obs[b],
            )


@njit(**JIT)
def step_batch(X, U, frozen, advance, observe, flat, cfg, norm, opts, H, K1, stats, phys, event, obs):
    """Advance the rows with ``advance[b]`` by one control interval; observe those with
    ``observe[b]``. ``flat``: the scenario parameters packed by
    :func:`mm_envs.lyapunov.pack_params`."""
    P = unpack_params(flat)
    scr = _scratch(X.shape[1])
    _step_rows(0, X.shape[0], X, U, frozen, advance, observe, P, cfg, norm, opts, H, K1, stats, phys, event, obs, scr)


@njit(parallel=True, **JIT)
def step_batch_parallel(X, U, frozen, advance, observe, flat, cfg, norm, opts, H, K1, stats, phys, event, obs, chunks):
    """:func:`step_batch` with the rows split into ``chunks`` blocks over numba threads."""
    P = unpack_params(flat)
    B = X.shape[0]
    size = (B + chunks - 1) // chunks
    for c in prange(chunks):
        scr = _scratch(X.shape[1])
        lo = c * size
        hi = min(B, lo + size)
        _step_rows(lo, hi, X, U, frozen, advance, observe, P, cfg, norm, opts, H, K1, stats, phys, event, obs, scr)
