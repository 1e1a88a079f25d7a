"""The named layout of the core's packed arrays at the kernel boundary, declared once.

Compiled kernels take plain float64/int64 arrays (and tuples of them); this module is the
only place that says what each position of the core's arrays means. Kernels and their Python
callers read the positions through the names below; numba freezes module-level integers
as compile-time constants, so a name costs nothing over a literal.

Records:

* state rows (``..., n, 9``) and controls (``..., n, 4``): :data:`STATE_SLOTS`;
* avoidance families :data:`FAMILIES` and the event / violation codes;
* the scenario parameter record ``P`` (:func:`scenario_params`, :func:`pack_params`,
  :func:`unpack_params`): ``P[P_GEOM][G_R1]`` is r1;
* the Lyapunov workspace (``WS_*``), the integrator options (:data:`OPT_SIZE` slots,
  built by :meth:`mm_envs.core.integrator.IntegratorOptions.as_array`), the integrator
  statistics (``ST_*``) and the control modes (``MODE_*``).

The records only the environments read (their configuration, normalisation, task
constants, world record and observation layout) are in :mod:`mm_envs.envs.records`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mm_envs.scenario import Scenario

from ._jit import JIT, JIT_NOALLOC

# --------------------------------------------------------------------------- state, controls

S_X, S_Y, S_TH1, S_TH2, S_TH3, S_V, S_W1, S_W2, S_W3 = range(9)
STATE_SIZE = 9
S_ANGLES = S_TH1  # th1, th2, th3 at S_ANGLES + 0..2
S_RATES = S_V  # v, w1, w2, w3 at S_RATES + 0..3
CONTROL_SIZE = 4  # u = (dv/dt, dw1/dt, dw2/dt, dw3/dt)
STATE_SLOTS = ("x", "y", "th1", "th2", "th3", "v", "w1", "w2", "w3")

# --------------------------------------------------------------------------- families, events

FAMILIES: tuple[str, ...] = ("walls", "obstacles", "bay_lines", "antitargets", "moving", "singularities", "speeds")
F_WALLS, F_OBSTACLES, F_BAY_LINES, F_ANTITARGETS, F_MOVING, F_SINGULARITIES, F_SPEEDS = range(7)
N_FAMILIES = 7
N_GEOMETRIC = 5  # walls .. moving: the families of positions (not of angles and rates)

# event codes written by the env kernels per robot; 0..6 are the family entered (F_*)
EVENT_NONE = -1
EVENT_INTEGRATION = 7  # the integrator could not continue inside D(L)
EVENT_PARKED = 8
# names of the violation codes 0..7 (info["violation_family"]): the families, then a numerical failure
VIOLATIONS: tuple[str, ...] = (*FAMILIES, "integration")

# --------------------------------------------------------------------------- scenario parameters

# the parameter record P: a tuple of arrays, in this order
P_GEOM, P_BOUNDS, P_TARGET, P_ZETA, P_GAINS, P_RHO, P_DELTA, P_OBSTACLES, P_SEGMENTS, P_COEF, P_MDT = range(11)
# P[P_GEOM] (8,)
G_L0, G_L1, G_L2, G_R1, G_R2, G_R3, G_ETA1, G_ETA2 = range(8)
G_RADII = G_R1  # r1, r2, r3 at G_RADII + m
# P[P_BOUNDS] (4,): v_max, w1max, w2max, w3max
# P[P_TARGET] (n, TARGET_SIZE) rows: the target (p1, p2, p3, p4, p5, rt), then a staged approach's columns
# (mm_envs.core.approach; docs/model.md, section 5), kept in the target's row so that the kernels'
# parameter record and its cache lines stay as they are without one
T_P1, T_P2, T_P3, T_P4, T_P5, T_RADIUS = range(6)
T_ANGLES = T_P3  # p3, p4, p5 at T_ANGLES + 0..2
T_GOAL = 6  # (5,) the posture L attracts the robot to, in T_P1..T_P5 order: the target's unless staged
T_WAYPOINT = 11  # (5,) the approach waypoint's posture (zeros where no approach is staged)
T_PLANES = 16  # (9,) the bay's half-planes (nx, ny, c) x 3, inside iff nx px + ny py >= c at the
# platform centre: past the mouth line, then inside each bay line
APPROACH_SIZE = 14  # the waypoint and the planes: T_WAYPOINT .. T_WAYPOINT + 13
T_ROUTE = 25  # a routed approach: the number m of via-points, then m rows (x, y, c) from
# T_ROUTE + 1 (the via-point's end-effector position and the length of its shortest route to
# the waypoint; c < 0: no route), zeros where no route is set
ROUTE_NODES = 40  # the most via-points a layout may have
ROUTE_SIZE = 1 + 3 * ROUTE_NODES
TARGET_SIZE = T_ROUTE + ROUTE_SIZE
# P[P_GAINS] (n, 6) rows: the tuning parameters of (3.12)
K_ALPHA, K_GAMMA, K_VARPHI, K_PSI, K_XI, K_BETA = range(6)
# P[P_OBSTACLES] (q, 3) rows (o1, o2, rad); P[P_SEGMENTS] (K, 4) rows (a1, b1, a2, b2)
O_X, O_Y, O_RADIUS = range(3)
# P[P_MDT] (6, K): the bay segments as a structure of arrays (no division by |e_k|^2 in
# the kernels, and their segment loop vectorises)
MDT_A1, MDT_B1, MDT_EA, MDT_EB, MDT_Q1, MDT_Q2 = range(6)


def center_coefficients(l0: float, l1: float, l2: float) -> np.ndarray:
    """K of (2.2): row m gives the lengths along a(th1), a(thQ), a(thT) from e to body
    centre m (see :mod:`mm_envs.core.kinematics`)."""
    return np.array([[0.5 * l0, l1, l2], [0.0, 0.5 * l1, l2], [0.0, 0.0, 0.5 * l2]], dtype=np.float64)


@njit(**JIT)
def segment_direction(a1: float, b1: float, a2: float, b2: float) -> tuple[float, float, float, float]:
    """(a2 - a1, b2 - b1, q_k1, q_k2) of a bay segment: the MDT constants of Section 3.1.2,
    with lambda = (x - a1) q_k1 + (y - b1) q_k2 (:func:`mm_envs.core.avoidance.segment`).
    Compiled, and called from Python too, so that every caller gets the same bits."""
    ea = a2 - a1
    eb = b2 - b1
    den = ea * ea + eb * eb
    return ea, eb, ea / den, eb / den


def scenario_params(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """The scenario packed into the parameter record P (read-only contiguous float64
    arrays, in the ``P_*`` order), computed once per scenario object.

    * ``P_GEOM``: (l0, l1, l2, r1, r2, r3, eta1, eta2) (``G_*``)
    * ``P_BOUNDS``: (v_max, w1max, w2max, w3max)
    * ``P_TARGET``: (n, TARGET_SIZE) rows (p1, p2, p3, p4, p5, rt) (``T_*``), then the goal
      (``T_GOAL``: here the target's p1..p5) and a staged approach's columns (``T_WAYPOINT``,
      ``T_PLANES``, ``T_ROUTE``: zeros here, filled by an env that stages one,
      :mod:`mm_envs.core.approach`)
    * ``P_ZETA``: (n,) antitarget gain of each robot's target
    * ``P_GAINS``: (n, 6) rows (alpha, gamma, varphi, psi, xi, beta) (``K_*``)
    * ``P_RHO``: (n, 3); ``P_DELTA``: (n, 4)
    * ``P_OBSTACLES``: (q, 3) rows (o1, o2, rad)
    * ``P_SEGMENTS``: (K, 4) rows (a1, b1, a2, b2), every bay line (``Scenario.segments``:
      each robot's, then those of no robot)
    * ``P_COEF``: (3, 3) centre coefficients K of (2.2), see :mod:`mm_envs.core.kinematics`
    * ``P_MDT``: (6, K) rows (a1, b1, a2 - a1, b2 - b1, q_k1, q_k2) (``MDT_*``)
    """
    cached = scenario.derived.get("params")
    if cached is not None:
        return cached
    g = scenario.robot
    r1, r2, r3 = g.protective_radii
    geom = np.array(
        [g.platform_length, *g.link_lengths, r1, r2, r3, scenario.workspace.width, scenario.workspace.height]
    )
    bounds = np.array(g.speed_bounds)
    target = np.array(
        [
            [*r.target.end_effector, *r.target.angles, r.target.radius, *r.target.end_effector, *r.target.angles]
            + [0.0] * (APPROACH_SIZE + ROUTE_SIZE)
            for r in scenario.robots
        ]
    )
    zeta = np.array([r.target.antitarget_gain for r in scenario.robots])
    gains = np.array(
        [
            [r.gains.walls, r.gains.obstacles, r.gains.bay_lines, r.gains.moving, r.gains.singularities, r.gains.speeds]
            for r in scenario.robots
        ]
    )
    rho = np.array([r.gains.angle_gains for r in scenario.robots])
    delta = np.array([r.gains.convergence for r in scenario.robots])
    obstacles = np.array([[*o.center, o.radius] for o in scenario.obstacles], dtype=np.float64).reshape(-1, 3)
    segments = np.array(scenario.segments, dtype=np.float64).reshape(-1, 4)
    coef = center_coefficients(g.platform_length, *g.link_lengths)
    mdt = np.array([[s[0], s[1], *segment_direction(*s)] for s in segments], dtype=np.float64).reshape(-1, 6).T
    out = tuple(
        np.ascontiguousarray(a, dtype=np.float64)
        for a in (geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef, mdt)
    )
    for a in out:
        a.setflags(write=False)
    scenario.derived["params"] = out
    return out


def pack_params(params: tuple[np.ndarray, ...]) -> np.ndarray:
    """The parameter record as one flat float64 array (header n, q, K), see :func:`unpack_params`.

    A compiled kernel called from Python pays the unboxing of every array argument
    (~0.3 us each); one flat array instead of a tuple of eleven saves ~2 us per call.
    """
    n = params[P_TARGET].shape[0]
    q = params[P_OBSTACLES].shape[0]
    K = params[P_SEGMENTS].shape[0]
    return np.concatenate([np.array([n, q, K], dtype=np.float64)] + [np.ravel(a) for a in params])


@njit(**JIT)
def unpack_params(flat):
    """Inverse of :func:`pack_params`: the parameter record as views into ``flat``."""
    n = int(flat[0])
    q = int(flat[1])
    K = int(flat[2])
    o = 3
    geom = flat[o : o + 8]
    o += 8
    bounds = flat[o : o + 4]
    o += 4
    target = flat[o : o + TARGET_SIZE * n].reshape((n, TARGET_SIZE))
    o += TARGET_SIZE * n
    zeta = flat[o : o + n]
    o += n
    gains = flat[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    rho = flat[o : o + 3 * n].reshape((n, 3))
    o += 3 * n
    delta = flat[o : o + 4 * n].reshape((n, 4))
    o += 4 * n
    obstacles = flat[o : o + 3 * q].reshape((q, 3))
    o += 3 * q
    segments = flat[o : o + 4 * K].reshape((K, 4))
    o += 4 * K
    coef = flat[o : o + 9].reshape((3, 3))
    o += 9
    mdt = flat[o : o + 6 * K].reshape((6, K))
    return geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef, mdt


@njit(**JIT_NOALLOC)
def unpack_params_view(flat):
    """:func:`unpack_params` for the kernels that never allocate (``JIT_NOALLOC``: no reference
    counting), as the env kernels read one parameter row per env (:mod:`mm_envs.envs.physics`).

    A copy of its body, not ``njit(...)(unpack_params.py_func)``: two dispatchers of one Python
    function share its on-disk cache entries whatever their options, and a reference-counting
    caller would then run the copy that does not count (a premature free)."""
    n = int(flat[0])
    q = int(flat[1])
    K = int(flat[2])
    o = 3
    geom = flat[o : o + 8]
    o += 8
    bounds = flat[o : o + 4]
    o += 4
    target = flat[o : o + TARGET_SIZE * n].reshape((n, TARGET_SIZE))
    o += TARGET_SIZE * n
    zeta = flat[o : o + n]
    o += n
    gains = flat[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    rho = flat[o : o + 3 * n].reshape((n, 3))
    o += 3 * n
    delta = flat[o : o + 4 * n].reshape((n, 4))
    o += 4 * n
    obstacles = flat[o : o + 3 * q].reshape((q, 3))
    o += 3 * q
    segments = flat[o : o + 4 * K].reshape((K, 4))
    o += 4 * K
    coef = flat[o : o + 9].reshape((3, 3))
    o += 9
    mdt = flat[o : o + 6 * K].reshape((6, K))
    return geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef, mdt


# the workspace of the Lyapunov kernel (mm_envs.core.lyapunov.make_workspace), a tuple in this order
(
    WS_CENTERS,  # (n, 3, 2) body centres
    WS_G,  # (n, 3, 2) d(sum_j F_j R_j) / d c_im
    WS_F,  # (n,) F_i (3.10)
    WS_R,  # (n,) R_i
    WS_TERMS,  # (n,) L_i = H_i + F_i R_i
    WS_FAMILY_MIN,  # (n, 7) per-robot minimum of each family
    WS_GRAD,  # (n, 9) dL/dx
    WS_H,  # (n, 4) h_iv
    WS_TRIG,  # (n, 6) cos/sin of th1, thQ, thT
    WS_PRESENT,  # (n,) bool: the robots that exist (all, unless the caller marks some absent)
) = range(10)

# --------------------------------------------------------------------------- integrator options

(
    OPT_RTOL,
    OPT_ATOL,
    OPT_H_MIN,
    OPT_H_MAX,
    OPT_MAX_STEPS,
    OPT_SAFETY_KAPPA,
    OPT_SAFETY_EPSILON,
    OPT_H_EVENT,
    OPT_DOMAIN_MARGIN,
    OPT_SPEED_GUARD,
) = range(10)
OPT_SIZE = 10

# the integrator statistics (float64, ST_SIZE slots per state): counters accumulated by
# mm_envs.core.integrator.integrate_interval_into, and the FSAL flag
ST_EVALS = 0  # right-hand-side evaluations
ST_ACCEPTED = 1  # accepted steps
ST_REJECTED = 2  # rejected steps
ST_K1_VALID = 3  # 1: k1 holds f(x) of the current state (FSAL carry-over); 0: recompute it
ST_SIZE = 4

# control modes of the integrator's right-hand side
MODE_LBCS = 0  # u = u_LbCS(x(t)) + offset
MODE_OPEN_LOOP = 1  # u = offset, held
MODE_LBCS_FILTERED = 2  # as MODE_LBCS, the offset through the safety filter


def _check() -> None:
    # the records are complete (a cheap guard against an edited list)
    assert len(VIOLATIONS) == EVENT_INTEGRATION + 1
    assert ST_K1_VALID + 1 == ST_SIZE and OPT_SPEED_GUARD + 1 == OPT_SIZE


_check()
