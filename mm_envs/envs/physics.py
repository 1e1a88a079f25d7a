"""Compiled kernels of the environment world: one call advances and observes B envs.

The equations are the core's (:mod:`mm_envs.core.lyapunov`, :mod:`mm_envs.core.kinematics`,
:mod:`mm_envs.core.integrator`, :mod:`mm_envs.core.parking`); this module only composes
them per control interval:

* acceleration mode: u held constant over the interval; the angles and rates are exact
  (w(t) = w + u t), the end effector integrates the open-loop kinematics (2.1)
  (:func:`mm_envs.core.kinematics.end_effector_velocity`) by Simpson's rule over
  ``substeps`` panels; D(L) is checked at the end of the interval with
  :func:`mm_envs.core.lyapunov.lyapunov_core`, and the singularity and speed regions over
  the whole interval from the exact angle and rate trajectories (S_1 = |th3| would not
  notice th3 jumping across 0). The open loop moves a body centre
  by at most ~0.5 m per 0.05 s interval, less than the width of every region, so no
  region can be crossed unnoticed; an excursion into a region and out again within one
  interval (a depth of order |acceleration| dt^2 / 8) can be;
* residual mode: the core's adaptive DP5(4) :func:`mm_envs.core.integrator.integrate_interval_into`
  in ``MODE_LBCS`` with the scaled action as the offset (``MODE_LBCS_FILTERED``, the
  Lyapunov safety filter applied to the offset at every stage, with ``safety_filter``).

Then parking detection (:func:`mm_envs.core.parking.robot_parked`), freezing, the
per-robot L_i, family minima, the reference u_LbCS and the observation of every robot
(:class:`mm_envs.envs.records.ObservationLayout`). No rewards are computed here.

The world record (built by :class:`mm_envs.envs.world.World`, stepped by :func:`step_world`)
is the tuple ``(state, controls, frozen, params, cfg, norm, opts, H, K1, stats, phys,
event, obs, present)``: ``params`` packed by :func:`mm_envs.core.layout.pack_params`; ``opts`` (2,
OPT_SIZE) two integrator-option records (rows ``OPTS_EXACT`` without, ``OPTS_EVENTS`` with
event location); ``cfg``,
``norm`` and ``phys`` the ``CFG_*``, ``NORM_*`` and ``PHYS_*`` records
of :mod:`mm_envs.envs.records`; ``event`` (B, n) int64 the ``EVENT_*`` codes (a family
index 0..6 for a region entered; only for advanced rows); ``present`` (B, n) bool the
robots that exist. An absent robot (robot dropout, docs/environments.md) is frozen from
its reset, has no term in anyone's L (the Lyapunov workspace's presence mask,
:func:`mm_envs.core.lyapunov.lyapunov_core`), is nobody's neighbour, and its own
observation and ``phys`` row are those of no robot (zeros; L_i 0, family minima +inf).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mm_envs.core._jit import JIT, JIT_NOALLOC
from mm_envs.core.approach import start_goals, switch_due, switch_goals
from mm_envs.core.avoidance import segment
from mm_envs.core.integrator import (
    STATUS_MAX_STEPS,
    STATUS_OK,
    all_finite,
    integrate_interval_into,
    make_integrator_scratch,
)
from mm_envs.core.kinematics import body_center_velocity, body_trig, end_effector_velocity
from mm_envs.core.layout import (
    EVENT_INTEGRATION,
    EVENT_NONE,
    EVENT_PARKED,
    F_SINGULARITIES,
    G_L0,
    G_L1,
    G_L2,
    G_RADII,
    MODE_LBCS,
    MODE_LBCS_FILTERED,
    N_FAMILIES,
    O_RADIUS,
    O_X,
    O_Y,
    P_COEF,
    P_GEOM,
    P_OBSTACLES,
    P_SEGMENTS,
    P_TARGET,
    ST_K1_VALID,
    T_P1,
    T_P2,
    T_P3,
    WS_CENTERS,
    WS_FAMILY_MIN,
    WS_PRESENT,
    WS_TERMS,
    WS_TRIG,
    unpack_params_view,
)
from mm_envs.core.lyapunov import controls_from_gradient, lyapunov_core, make_workspace
from mm_envs.core.parking import robot_parked

from .records import (
    CFG_ANGLE_TOL,
    CFG_APPROACH,
    CFG_DT,
    CFG_FREEZE_PARKED,
    CFG_MODE,
    CFG_NEIGHBOUR_SLOTS,
    CFG_OBSERVE_OBSTACLES,
    CFG_OBSERVE_REFERENCE,
    CFG_OBSERVE_TARGET,
    CFG_POSITION_TOL,
    CFG_SPEED_TOL,
    CFG_SUBSTEPS,
    CFG_TASK_SLOTS,
    CFG_WRAP_HEADING,
    N_WALLS,
    NB_POSITIONS,
    NB_PRESENT,
    NB_STOPPED,
    NB_VELOCITIES,
    NORM_ACTION_SCALE,
    NORM_AVOIDANCE_SCALES,
    NORM_DIAGONAL,
    NORM_HEIGHT,
    NORM_PER_ROBOT,
    NORM_SPEED_BOUNDS,
    NORM_TARGET_TRIG,
    NORM_WIDTH,
    OB_CLEARANCE,
    OB_DIRECTION,
    OB_KIND,
    OBS_ANGLE_ERRORS,
    OBS_AVOIDANCE,
    OBS_OPTIONAL,
    OBS_PER_NEIGHBOUR,
    OBS_PER_OBSTACLE,
    OBS_POSE_SIZE,
    OBS_RATES,
    OBS_REFERENCE_SIZE,
    OBS_TARGET_OFFSET,
    OBS_TARGET_SIZE,
    OBSTACLE_DISTANCE_SCALE,
    OBSTACLE_KIND_BAY_LINE,
    OBSTACLE_KIND_DISC,
    OBSTACLE_KIND_OWN_BAY_LINE,
    OBSTACLE_KIND_WALL,
    OC_CLEARANCE,
    OC_KIND,
    OC_UX,
    OC_UY,
    OPTS_EVENTS,
    OPTS_EXACT,
    PHYS_FAMILY_MIN,
    PHYS_L,
    PHYS_L_END,
    PHYS_U_LBCS,
    PHYSICS_ACCELERATION,
    PHYSICS_RESIDUAL,
    WR_CFG,
    WR_PARAMS,
    WR_STATE,
    WRAP_ALWAYS,
    WRAP_OFF,
    PhysicsScratch,
)

__all__ = ["make_scratch", "obstacle_candidates", "step_batch", "step_batch_parallel", "step_world"]


@njit(**JIT)
def make_scratch(n, candidates):
    """The :class:`~mm_envs.envs.records.PhysicsScratch` of one env step for n robots and
    ``candidates`` obstacle candidates (:func:`obstacle_candidates`; allocated once per
    batch call; each allocation costs ~40 ns, which matters at batch size 1)."""
    return PhysicsScratch(
        make_workspace(n),
        np.empty((n, 9)),
        np.empty((n, 9)),
        np.empty((n, 3, 2)),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.bool_),
        np.empty((n, 4)),
        make_integrator_scratch(n),
        np.empty((candidates, OBS_PER_OBSTACLE)),
    )


@njit(**JIT_NOALLOC)
def obstacle_candidates(params, cfg):
    """How many obstacles the ``obstacles`` blocks choose from: the four workspace walls,
    the fixed discs and every bay line, at most over the rows of ``params`` (the world's
    parameter records, one per env or one for all, :class:`~mm_envs.envs.world.World`);
    0 without ``observe_obstacles``."""
    if cfg[CFG_OBSERVE_OBSTACLES] < 0.5:
        return 0
    most = 0
    for b in range(params.shape[0]):
        most = max(most, int(params[b, 1]) + int(params[b, 2]))  # the header's q + K
    return N_WALLS + most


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
    for f in range(N_FAMILIES):
        if not (fam_min[i, f] > 0.0):
            return f
    return EVENT_INTEGRATION


# sampling of D(L) along an open-loop interval: at most this fraction of the smallest
# protective radius r_min travelled by any body centre between two checks. Every region
# is at least 2 r_min wide (a capsule or disc of radius >= r_min around a line or point),
# so no body crosses one between two checks; a graze shallower than r_min (1 - sqrt(3)/2)
# (8 cm for the paper's robots) can fall between them, as it could between two intervals.
CHECK_SPACING = 1.0


@njit(**JIT_NOALLOC)
def _checks_needed(x, u, frozen, geom, dt):
    """How many evenly spaced checks of D(L) an open-loop interval needs (1: the end only).

    A bound on the speed of every body centre over the interval, from (2.1)-(2.2):
    |v| + l0 |Omega_1| + l1 |Omega_2| + (l2 / 2) |Omega_3| (Link 2's centre, the fastest
    body; the rates are linear in t, so each |rate| is largest at an end)."""
    l0, l1, l2 = geom[G_L0], geom[G_L1], geom[G_L2]
    r_min = min(geom[G_RADII], min(geom[G_RADII + 1], geom[G_RADII + 2]))
    fastest = 0.0
    for i in range(x.shape[0]):
        if frozen[i]:
            continue
        for end in range(2):
            t = dt * end
            v = abs(x[i, 5] + u[i, 0] * t)
            o1 = x[i, 6] + u[i, 1] * t
            o2 = o1 + x[i, 7] + u[i, 2] * t
            o3 = o2 + x[i, 8] + u[i, 3] * t
            fastest = max(fastest, v + l0 * abs(o1) + l1 * abs(o2) + 0.5 * l2 * abs(o3))
    travel = fastest * dt
    spacing = CHECK_SPACING * r_min
    if not (travel > spacing):
        return 1
    return min(int(math.ceil(travel / spacing)), 10_000)


@njit(**JIT_NOALLOC)
def _state_at(x, u, frozen, t, panels, l0, l1, l2, out):
    """The open-loop state at time t of an interval with u held (end effector by Simpson's
    rule over ``panels`` panels, angles and rates exact), into ``out``."""
    hh = 0.5 * t * t
    for i in range(x.shape[0]):
        s = x[i]
        ui = u[i]
        for k in range(9):
            out[i, k] = s[k]
        if frozen[i]:
            continue
        h = t / panels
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
        out[i, 0] = s[0] + ax
        out[i, 1] = s[1] + ay
        for k in range(3):
            out[i, 2 + k] = s[2 + k] + s[6 + k] * t + ui[1 + k] * hh
        for k in range(4):
            out[i, 5 + k] = s[5 + k] + ui[k] * t


@njit(**JIT_NOALLOC)
def _advance_open_loop(x, u, frozen, P, dt, panels, scr, event):
    """One control interval with u held; False if it left D(L) (x then stays unchanged).

    With u constant, w(t) = w + u t and the angles th(t) = th + w t + u t^2 / 2 are
    exact; the end-effector position integrates the core's
    :func:`~mm_envs.core.kinematics.end_effector_velocity` along them by Simpson's rule with
    ``panels`` panels (error ~ dt^5 / 2880 |d^4 v / dt^4| per panel, sub-micrometre at
    0.05 s). Being exact, the angle and rate trajectories are checked exactly against
    the singularity (3.8) and speed (3.9) regions over the whole interval (S_1 = |th3|
    > 0 at both ends would not exclude a crossing of th3 = 0); the other families are
    checked with :func:`~mm_envs.core.lyapunov.lyapunov_core` at the end of the interval
    and, when a body centre can travel farther than r_min (the smallest protective radius,
    the half-width of the thinnest region) in it, also at evenly spaced times between, so
    that no region is crossed within one interval (:func:`_checks_needed`).
    """
    ws, xn = scr.ws, scr.x_end
    flipped = scr.flipped
    geom = P[P_GEOM]
    l0, l1, l2 = geom[G_L0], geom[G_L1], geom[G_L2]
    n = x.shape[0]
    half_pi = 0.5 * math.pi
    for i in range(n):
        s = x[i]
        ui = u[i]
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
    _state_at(x, u, frozen, dt, panels, l0, l1, l2, xn)
    if not all_finite(xn):
        for i in range(n):
            if not frozen[i]:
                event[i] = EVENT_INTEGRATION
        return False
    fam_min = ws[WS_FAMILY_MIN]
    # an avoidance value exactly 0 is no special case: with error_model="numpy" its
    # 1/0 is inf, and the minimum 0 fails the test below
    checks = _checks_needed(x, u, frozen, geom, dt)
    mn = math.inf
    if checks > 1:
        xs = scr.x_start  # free in acceleration mode (the start state of residual mode)
        for j in range(1, checks):
            _state_at(x, u, frozen, dt * j / checks, panels, l0, l1, l2, xs)
            mn = lyapunov_core(xs, P, False, ws)
            if not (mn > 0.0):
                break
    if mn > 0.0:
        mn = lyapunov_core(xn, P, True, ws)
    bad = not (mn > 0.0)
    for i in range(n):
        bad = bad or flipped[i]
    if bad:
        for i in range(n):
            if frozen[i]:
                continue
            if flipped[i]:
                event[i] = F_SINGULARITIES
                continue
            own = math.inf
            for f in range(N_FAMILIES):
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
    ws = scr.ws
    x0 = scr.x_start
    flipped = scr.flipped
    n = x.shape[0]
    for idx in range(x.size):
        x0.flat[idx] = x.flat[idx]
    stats[ST_K1_VALID] = 0.0  # the offset changes every step: f(x) of the last call is stale
    # Event location (OPTS_EVENTS) only where a residual can drive the state out of D(L):
    # a nonzero residual without the safety filter. Under zero residual the closed loop is
    # the LbCS, and under the filter L never increases: neither can leave D(L), so a step
    # that shrinks is stiffness, not a crossing, and the interval runs as simulate runs it
    # (OPTS_EXACT, no event location), never reported as a violation.
    pushed = False
    if mode == MODE_LBCS:
        for i in range(n):
            if not frozen[i]:
                for k in range(4):
                    pushed = pushed or u[i, k] != 0.0
    st, h = integrate_interval_into(
        x, 0.0, dt, H[0], P, mode, u, frozen, opts[OPTS_EVENTS if pushed else OPTS_EXACT], k1, stats, scr.integrator
    )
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
                event[i] = F_SINGULARITIES
            elif not frozen[i] and not any_flip:
                event[i] = EVENT_INTEGRATION
        for idx in range(x.size):
            x.flat[idx] = x0.flat[idx]
        return False
    # x is the last accepted state, inside D(L): the robots closest to the boundary are
    # the ones whose region the integrator could not avoid (a moving-obstacle pair shares
    # one value, so both robots of the pair are named)
    lyapunov_core(x, P, False, ws)
    fam_min = ws[WS_FAMILY_MIN]
    gmin = math.inf
    for i in range(n):
        if not frozen[i]:
            for f in range(N_FAMILIES):
                gmin = min(gmin, fam_min[i, f])
    for i in range(n):
        if frozen[i]:
            continue
        own = math.inf
        best = 0
        for f in range(N_FAMILIES):
            if fam_min[i, f] < own:
                own = fam_min[i, f]
                best = f
        if own == gmin:
            # a family only when a residual pushed the state there; otherwise the integrator
            # could not continue inside D(L)
            event[i] = EVENT_INTEGRATION if (st == STATUS_MAX_STEPS or not pushed) else best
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
    b = NORM_TARGET_TRIG + NORM_PER_ROBOT * i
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
def _set_candidate(cand, j, clearance, dx, dy, d, kind):
    """Row j of ``cand``: the clearance, the unit vector of (dx, dy) (length d; (0, 0) for
    d = 0, a disc centre exactly on the obstacle's nearest point) and the kind."""
    cand[j, OC_CLEARANCE] = clearance
    cand[j, OC_UX] = dx / d if d > 0.0 else 0.0
    cand[j, OC_UY] = dy / d if d > 0.0 else 0.0
    cand[j, OC_KIND] = kind


@njit(**JIT_NOALLOC)
def _obstacle_candidates(C, i, geom, obstacles, segments, norm, n, cand):
    """Every obstacle candidate of robot i into ``cand`` (``OC_*`` columns): the
    clearance [m] of the nearest of its three protective discs (body centre C[i, m],
    radius r_m) and the unit direction, world frame, from that disc's centre to the
    obstacle's nearest point. Rows: the walls (left, lower, right, upper: the lines of W
    (3.3)-(3.4), clearance = signed distance to the line - r_m, direction the outward
    normal), the fixed discs (|c - o| - R - r_m, towards o), the bay lines (distance to
    the segment's closest point, as LS (3.2) takes it, - r_m), in ``P_SEGMENTS`` order."""
    width, height = norm[NORM_WIDTH], norm[NORM_HEIGHT]
    owners = NORM_TARGET_TRIG + NORM_PER_ROBOT * n  # norm[owners + k]: the robot of bay line k
    q = obstacles.shape[0]
    left = lower = right = upper = math.inf
    for m in range(3):
        r = geom[G_RADII + m]
        left = min(left, C[i, m, 0] - r)
        lower = min(lower, C[i, m, 1] - r)
        right = min(right, width - C[i, m, 0] - r)
        upper = min(upper, height - C[i, m, 1] - r)
    _set_candidate(cand, 0, left, -1.0, 0.0, 1.0, OBSTACLE_KIND_WALL)
    _set_candidate(cand, 1, lower, 0.0, -1.0, 1.0, OBSTACLE_KIND_WALL)
    _set_candidate(cand, 2, right, 1.0, 0.0, 1.0, OBSTACLE_KIND_WALL)
    _set_candidate(cand, 3, upper, 0.0, 1.0, 1.0, OBSTACLE_KIND_WALL)
    for l in range(q):
        best, bx, by, bd = math.inf, 0.0, 0.0, 0.0
        for m in range(3):
            dx = obstacles[l, O_X] - C[i, m, 0]
            dy = obstacles[l, O_Y] - C[i, m, 1]
            d = math.sqrt(dx * dx + dy * dy)
            clear = d - obstacles[l, O_RADIUS] - geom[G_RADII + m]
            if clear < best:
                best, bx, by, bd = clear, dx, dy, d
        _set_candidate(cand, N_WALLS + l, best, bx, by, bd, OBSTACLE_KIND_DISC)
    for k in range(segments.shape[0]):
        a1, b1 = segments[k, 0], segments[k, 1]
        ea = segments[k, 2] - a1
        eb = segments[k, 3] - b1
        den = ea * ea + eb * eb
        # a zero-length line (no bundled scenario has one) is its end point: lambda = 0
        q1 = ea / den if den > 0.0 else 0.0
        q2 = eb / den if den > 0.0 else 0.0
        best, bx, by, bd = math.inf, 0.0, 0.0, 0.0
        for m in range(3):
            r = geom[G_RADII + m]
            _, dx, dy = segment(C[i, m, 0], C[i, m, 1], a1, b1, ea, eb, q1, q2, r)  # (dx, dy) = p - closest
            d = math.sqrt(dx * dx + dy * dy)
            if d - r < best:
                best, bx, by, bd = d - r, -dx, -dy, d
        own = int(norm[owners + k]) == i
        kind = OBSTACLE_KIND_OWN_BAY_LINE if own else OBSTACLE_KIND_BAY_LINE
        _set_candidate(cand, N_WALLS + q + k, best, bx, by, bd, kind)


@njit(**JIT_NOALLOC)
def _nearest_obstacles(cand, blocks, c, s, obs, i, p):
    """The ``blocks`` nearest candidates (smallest clearance first; ties in candidate
    order) into ``obs[i, p:]`` as obstacle blocks (``OB_*``), directions rotated into the
    target frame (cos p3 = c, sin p3 = s); blocks beyond the candidates are empty: far,
    no direction, kind 0. Sorts ``cand`` in place (an insertion sort: a few dozen rows)."""
    nc = cand.shape[0]
    for a in range(1, nc):
        v, ux, uy, kind = cand[a, OC_CLEARANCE], cand[a, OC_UX], cand[a, OC_UY], cand[a, OC_KIND]
        b = a - 1
        while b >= 0 and cand[b, OC_CLEARANCE] > v:
            for col in range(OBS_PER_OBSTACLE):
                cand[b + 1, col] = cand[b, col]
            b -= 1
        cand[b + 1, OC_CLEARANCE] = v
        cand[b + 1, OC_UX] = ux
        cand[b + 1, OC_UY] = uy
        cand[b + 1, OC_KIND] = kind
    for a in range(blocks):
        o = p + OBS_PER_OBSTACLE * a
        if a >= nc:
            obs[i, o + OB_CLEARANCE] = 1.0
            obs[i, o + OB_DIRECTION] = 0.0
            obs[i, o + OB_DIRECTION + 1] = 0.0
            obs[i, o + OB_KIND] = 0.0
            continue
        ux, uy = cand[a, OC_UX], cand[a, OC_UY]
        obs[i, o + OB_CLEARANCE] = math.tanh(cand[a, OC_CLEARANCE] / OBSTACLE_DISTANCE_SCALE)
        obs[i, o + OB_DIRECTION] = c * ux + s * uy
        obs[i, o + OB_DIRECTION + 1] = -s * ux + c * uy
        obs[i, o + OB_KIND] = cand[a, OC_KIND]


@njit(**JIT_NOALLOC)
def _observe(x, P, cfg, norm, frozen, scr, phys, obs):
    """phys and obs rows of one env from the workspace filled by lyapunov_core(x, grad=True)."""
    ws = scr.ws
    C, terms, fam_min, T = ws[WS_CENTERS], ws[WS_TERMS], ws[WS_FAMILY_MIN], ws[WS_TRIG]
    present = ws[WS_PRESENT]
    V = scr.velocities
    dist = scr.neighbour_dist
    order = scr.neighbour_order
    n = x.shape[0]
    target = P[P_TARGET]
    observe_ref = cfg[CFG_OBSERVE_REFERENCE] > 0.5
    blocks = int(cfg[CFG_NEIGHBOUR_SLOTS])  # neighbour blocks: the nearest others, then empty ones
    observe_target = cfg[CFG_OBSERVE_TARGET] > 0.5
    obstacle_blocks = int(cfg[CFG_OBSERVE_OBSTACLES])
    diag = norm[NORM_DIAGONAL]
    W = norm[NORM_WIDTH]
    Hh = norm[NORM_HEIGHT]
    u = scr.u_lbcs
    controls_from_gradient(x, P, ws, u)
    geom, coef = P[P_GEOM], P[P_COEF]
    for i in range(n):
        trig = (T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5])
        for m in range(3):
            vx, vy = body_center_velocity(x, i, trig, geom, coef, m)
            V[i, m, 0] = vx
            V[i, m, 1] = vy
    vscale = 2.0 * norm[NORM_SPEED_BOUNDS]  # 2 v_max
    for i in range(n):
        phys[i, PHYS_L] = terms[i]
        for f in range(N_FAMILIES):
            phys[i, PHYS_FAMILY_MIN + f] = fam_min[i, f]
        for k in range(4):
            phys[i, PHYS_U_LBCS + k] = 0.0 if frozen[i] else u[i, k]
        if not present[i]:  # no robot: the empty observation
            for k in range(obs.shape[1]):
                obs[i, k] = 0.0
            continue
        b = NORM_TARGET_TRIG + NORM_PER_ROBOT * i
        c = norm[b]  # cos p3: the target frame
        s = norm[b + 1]
        ex = x[i, 0] - target[i, T_P1]
        ey = x[i, 1] - target[i, T_P2]
        obs[i, OBS_TARGET_OFFSET] = (c * ex + s * ey) / diag
        obs[i, OBS_TARGET_OFFSET + 1] = (-s * ex + c * ey) / diag
        ae = _angle_errors(T, norm, i)
        for k in range(6):
            obs[i, OBS_ANGLE_ERRORS + k] = ae[k]
        for k in range(4):
            obs[i, OBS_RATES + k] = x[i, 5 + k] / norm[NORM_SPEED_BOUNDS + k]
        for f in range(N_FAMILIES):
            m = fam_min[i, f]
            obs[i, OBS_AVOIDANCE + f] = 1.0 if m == math.inf else math.tanh(m / norm[NORM_AVOIDANCE_SCALES + f])
        p = OBS_OPTIONAL
        if observe_ref:
            for k in range(4):
                obs[i, p + k] = phys[i, PHYS_U_LBCS + k] / norm[NORM_ACTION_SCALE + k]
            p += OBS_REFERENCE_SIZE
        obs[i, p] = 2.0 * x[i, 0] / W - 1.0
        obs[i, p + 1] = 2.0 * x[i, 1] / Hh - 1.0
        obs[i, p + 2] = T[i, 0]
        obs[i, p + 3] = T[i, 1]
        p += OBS_POSE_SIZE + int(cfg[CFG_TASK_SLOTS])  # slots the task fills (guide, time)
        if observe_target:  # the own bay: the target in the workspace frame, normalised as the pose
            obs[i, p] = 2.0 * target[i, T_P1] / W - 1.0
            obs[i, p + 1] = 2.0 * target[i, T_P2] / Hh - 1.0
            obs[i, p + 2] = c
            obs[i, p + 3] = s
            p += OBS_TARGET_SIZE
        if obstacle_blocks > 0:
            # this env's candidates: the first rows of the scratch (sized for the largest layout)
            cand = scr.obstacles[: N_WALLS + P[P_OBSTACLES].shape[0] + P[P_SEGMENTS].shape[0]]
            _obstacle_candidates(C, i, geom, P[P_OBSTACLES], P[P_SEGMENTS], norm, n, cand)
            _nearest_obstacles(cand, obstacle_blocks, c, s, obs, i, p)
            p += OBS_PER_OBSTACLE * obstacle_blocks
        # the other robots, nearest platform centre first
        m = 0
        for j in range(n):
            if j != i and present[j]:  # an absent robot is an empty neighbour block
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
        shown = min(m, blocks)
        for a in range(shown):
            j = order[a]
            obs[i, p + NB_PRESENT] = 1.0
            obs[i, p + NB_STOPPED] = 1.0 if frozen[j] else 0.0
            for k in range(3):
                dx = C[j, k, 0] - C[i, 0, 0]
                dy = C[j, k, 1] - C[i, 0, 1]
                obs[i, p + NB_POSITIONS + 2 * k] = (c * dx + s * dy) / diag
                obs[i, p + NB_POSITIONS + 1 + 2 * k] = (-s * dx + c * dy) / diag
                dvx = V[j, k, 0] - V[i, 0, 0]
                dvy = V[j, k, 1] - V[i, 0, 1]
                obs[i, p + NB_VELOCITIES + 2 * k] = (c * dvx + s * dvy) / vscale
                obs[i, p + NB_VELOCITIES + 1 + 2 * k] = (-s * dvx + c * dvy) / vscale
            p += OBS_PER_NEIGHBOUR
        for _ in range(shown, blocks):
            for k in range(OBS_PER_NEIGHBOUR):
                obs[i, p + k] = 0.0
            p += OBS_PER_NEIGHBOUR
        for k in range(obs.shape[1]):
            v = obs[i, k]
            if not (v >= -1.0):  # also NaN
                obs[i, k] = -1.0 if v < -1.0 else 0.0
            elif v > 1.0:
                obs[i, k] = 1.0


@njit(**JIT_NOALLOC)
def _step_env(x, u, frozen, present, advance, P, cfg, norm, opts, H, k1, stats, scr, phys, event, obs):
    n = x.shape[0]
    ws = scr.ws
    mask, imask = ws[WS_PRESENT], scr.integrator[0][WS_PRESENT]  # the physics' and the integrator's L
    for i in range(n):
        event[i] = EVENT_NONE
        mask[i] = present[i]
        imask[i] = present[i]
    fresh = False  # the workspace holds lyapunov_core(x, grad=True) of the current x
    if advance:
        physics = int(cfg[CFG_MODE])
        if physics == PHYSICS_ACCELERATION:
            fresh = _advance_open_loop(x, u, frozen, P, cfg[CFG_DT], int(cfg[CFG_SUBSTEPS]), scr, event)
        else:
            mode = MODE_LBCS if physics == PHYSICS_RESIDUAL else MODE_LBCS_FILTERED
            _advance_residual(x, u, frozen, P, cfg[CFG_DT], opts, H, k1, stats, scr, event, mode)
    approach = cfg[CFG_APPROACH] > 0.5
    switched = False
    if approach:  # docs/model.md, section 5: each robot's goal, its waypoint or its target
        if not advance:
            start_goals(x, P)
        elif switch_due(x, P, frozen):
            if not fresh:  # a switched robot's L_i under the goal the interval began with (the reward's)
                lyapunov_core(x, P, True, ws)
            switch_goals(x, P, frozen, ws[WS_TERMS], phys[:, PHYS_L_END])
            switched = True
            fresh = False
    wrap = int(cfg[CFG_WRAP_HEADING])
    if wrap == WRAP_ALWAYS or (wrap != WRAP_OFF and not advance):
        # wrap_heading: th1 back into [p3 - pi, p3 + pi) at a reset (a row observed, not
        # advanced; "start" and "always") and after every interval ("always"). Only F_i's
        # term rho (th1 - p3)^2 / 2 changes, and it drops, so L only jumps down.
        tg = P[P_TARGET]
        for i in range(n):
            e = x[i, 2] - tg[i, T_P3]
            if not frozen[i] and (e < -math.pi or e >= math.pi):
                x[i, 2] -= 2.0 * math.pi * math.floor((e + math.pi) / (2.0 * math.pi))
                fresh = False
    if not fresh:
        lyapunov_core(x, P, True, ws)
    if advance:
        target = P[P_TARGET]
        freeze_parked = cfg[CFG_FREEZE_PARKED] > 0.5
        pos_tol, ang_tol, speed_tol = cfg[CFG_POSITION_TOL], cfg[CFG_ANGLE_TOL], cfg[CFG_SPEED_TOL]
        changed = False
        for i in range(n):
            if frozen[i]:
                continue
            if event[i] == EVENT_NONE:
                if not robot_parked(x, i, target, pos_tol, ang_tol, speed_tol):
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
    for i in range(n):
        if not (switched and phys[i, PHYS_L_END] >= 0.0):
            phys[i, PHYS_L_END] = phys[i, PHYS_L]


@njit(**JIT_NOALLOC)
def _step_rows(
    lo, hi, X, U, frozen, present, advance, observe, params, cfg, norms, opts, H, K1, stats, phys, event, obs, scr
):
    # one parameter and norm record for every env (a fixed scenario: unpacked once), or a
    # row of each per env (a layout family: row b is env b's layout, zero-padded)
    shared = params.shape[0] == 1
    P = unpack_params_view(params[0])
    norm = norms[0]
    for b in range(lo, hi):
        if advance[b] or observe[b]:
            if not shared:
                P = unpack_params_view(params[b])
                norm = norms[b]
            _step_env(
                X[b],
                U[b],
                frozen[b],
                present[b],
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


@njit(**JIT_NOALLOC)
def step_world(world, advance, observe, scr, lo, hi):
    """Advance the rows b in [lo, hi) with ``advance[b]`` by one control interval, observe
    those with ``observe[b]`` (rows just loaded). ``world`` is the world record (module
    docstring; its ``params`` (R, P) and ``norm`` (R, N) hold one row for every env, R = 1,
    or one per env, R = B, each row read through :func:`mm_envs.core.layout.unpack_params`),
    ``scr`` a :func:`make_scratch`. The world's controls are read as they are: the
    accelerations (acceleration mode) or the offsets added to u_LbCS (residual mode)."""
    X, U, frozen, params, cfg, norm, opts, H, K1, stats, phys, event, obs, present = world
    _step_rows(
        lo, hi, X, U, frozen, present, advance, observe, params, cfg, norm, opts, H, K1, stats, phys, event, obs, scr
    )


@njit(**JIT)
def step_batch(world, advance, observe):
    """:func:`step_world` over every row, in one thread."""
    scr = make_scratch(world[WR_STATE].shape[1], obstacle_candidates(world[WR_PARAMS], world[WR_CFG]))
    step_world(world, advance, observe, scr, 0, world[WR_STATE].shape[0])


@njit(parallel=True, **JIT)
def step_batch_parallel(world, advance, observe, chunks):
    """:func:`step_batch` with the rows split into ``chunks`` blocks over numba threads."""
    B = world[WR_STATE].shape[0]
    size = (B + chunks - 1) // chunks
    candidates = obstacle_candidates(world[WR_PARAMS], world[WR_CFG])
    for c in prange(chunks):
        scr = make_scratch(world[WR_STATE].shape[1], candidates)
        lo = c * size
        hi = min(B, lo + size)
        step_world(world, advance, observe, scr, lo, hi)
