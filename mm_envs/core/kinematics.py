"""The 2MM model: kinematics (2.1), body centres (2.2) and protective radii.

State rows are ``(x, y, th1, th2, th3, v, w1, w2, w3)`` with ``(x, y)`` the end-effector
(``docs/model.md``, state). Angles of the three bodies in the world frame are
``Theta = (th1, thQ, thT)`` with ``thQ = th1 + th2`` and ``thT = thQ + th3``; their rates
are ``Omega = (w1, w1 + w2, w1 + w2 + w3)``.

Body centre m (1 platform, 2 Link 1 midpoint, 3 Link 2 midpoint) is, by (2.2),

    c_m = e - sum_k K[m, k] a(Theta_k),    a(t) = (cos t, sin t),

with the centre coefficients ``K = [[l0/2, l1, l2], [0, l1/2, l2], [0, 0, l2/2]]``. The
one matrix K serves the centres, their velocities and the chain rule of grad L.

The scalar functions here are compiled with numba and called from the kernels; the
public functions at the bottom take ``(..., n, 9)`` arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mm_envs.scenario import Scenario

from ._batch import as_state_batch
from ._jit import JIT, JIT_NOALLOC
from .layout import G_L0, G_L1, G_L2, P_COEF, P_GEOM, center_coefficients, scenario_params

__all__ = [
    "body_center_velocities",
    "body_centers",
    "center_coefficients",
    "jacobian_transpose_times",
    "kinematics_into",
    "state_derivative",
]


@njit(**JIT)
def body_trig(th1: float, th2: float, th3: float) -> tuple[float, float, float, float, float, float]:
    """(cos th1, sin th1, cos thQ, sin thQ, cos thT, sin thT)."""
    tq = th1 + th2
    tt = tq + th3
    return math.cos(th1), math.sin(th1), math.cos(tq), math.sin(tq), math.cos(tt), math.sin(tt)


@njit(**JIT_NOALLOC)
def body_centers_into(x: float, y: float, trig: tuple, coef: np.ndarray, out: np.ndarray, i: int) -> None:
    """Body centres (2.2) of robot i: ``out[i, m] = e - sum_k K[m, k] a(Theta_k)``.

    ``out`` has shape (n, 3, 2). (Indices rather than a view ``out[i]``: array views
    cost reference counting inside the compiled hot loops.)
    """
    c1, s1, cq, sq, ct, st = trig
    for m in range(3):
        out[i, m, 0] = x - coef[m, 0] * c1 - coef[m, 1] * cq - coef[m, 2] * ct
        out[i, m, 1] = y - coef[m, 0] * s1 - coef[m, 1] * sq - coef[m, 2] * st


@njit(**JIT)
def end_effector_velocity(
    v: float, w1: float, w2: float, w3: float, trig: tuple, l0: float, l1: float, l2: float
) -> tuple[float, float]:
    """(dx/dt, dy/dt) of (2.1): the first two rows of J(q) w."""
    c1, s1, cq, sq, ct, st = trig
    wq = w1 + w2
    wt = wq + w3
    xd = v * c1 - l0 * w1 * s1 - l1 * wq * sq - l2 * wt * st
    yd = v * s1 + l0 * w1 * c1 + l1 * wq * cq + l2 * wt * ct
    return xd, yd


@njit(**JIT)
def jacobian_transpose_times(
    gx: float, gy: float, g1: float, g2: float, g3: float, trig: tuple, l0: float, l1: float, l2: float
) -> tuple[float, float, float, float]:
    """J(q)^T g for g = grad_q (5,) -> (4,): the c_iv of (3.11), docs/model.md."""
    c1, s1, cq, sq, ct, st = trig
    a3x = -l2 * st
    a3y = l2 * ct
    a2x = -l1 * sq + a3x
    a2y = l1 * cq + a3y
    a1x = -l0 * s1 + a2x
    a1y = l0 * c1 + a2y
    return (
        gx * c1 + gy * s1,
        gx * a1x + gy * a1y + g1,
        gx * a2x + gy * a2y + g2,
        gx * a3x + gy * a3y + g3,
    )


@njit(**JIT_NOALLOC)
def kinematics_into(x, geom, T, u, xdot):
    """(2.1): xdot = (J(q) w, u) for every robot of one state x (n, 9); T (n, 6) holds
    :func:`body_trig` of each robot (cached by the Lyapunov kernel), ``geom`` = P[P_GEOM]."""
    l0, l1, l2 = geom[G_L0], geom[G_L1], geom[G_L2]
    for i in range(x.shape[0]):
        trig = (T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5])
        xd, yd = end_effector_velocity(x[i, 5], x[i, 6], x[i, 7], x[i, 8], trig, l0, l1, l2)
        xdot[i, 0] = xd
        xdot[i, 1] = yd
        xdot[i, 2] = x[i, 6]
        xdot[i, 3] = x[i, 7]
        xdot[i, 4] = x[i, 8]
        for k in range(4):
            xdot[i, 5 + k] = u[i, k]


@njit(**JIT)
def _state_derivative_batch(X, U, geom, out):
    T = np.empty((X.shape[1], 6))
    for b in range(X.shape[0]):
        for i in range(X.shape[1]):
            trig = body_trig(X[b, i, 2], X[b, i, 3], X[b, i, 4])
            for k in range(6):
                T[i, k] = trig[k]
        kinematics_into(X[b], geom, T, U[b], out[b])


@njit(**JIT)
def _centers_batch(X: np.ndarray, coef: np.ndarray, out: np.ndarray) -> None:
    for b in range(X.shape[0]):
        ob = out[b]
        for i in range(X.shape[1]):
            body_centers_into(X[b, i, 0], X[b, i, 1], body_trig(X[b, i, 2], X[b, i, 3], X[b, i, 4]), coef, ob, i)


@njit(**JIT_NOALLOC)
def body_center_velocity(
    x: np.ndarray, i: int, trig: tuple, geom: np.ndarray, coef: np.ndarray, m: int
) -> tuple[float, float]:
    """d/dt of body centre m of robot i (2.2) along (2.1): (vx, vy) [m/s].

    ``trig`` is :func:`body_trig` of robot i; ``x`` the state (n, 9).
    """
    xd, yd = end_effector_velocity(x[i, 5], x[i, 6], x[i, 7], x[i, 8], trig, geom[G_L0], geom[G_L1], geom[G_L2])
    om0 = x[i, 6]
    om1 = om0 + x[i, 7]
    om2 = om1 + x[i, 8]
    # d/dt of -K a(Theta_k) = K Omega_k (sin, -cos)
    vx = xd + coef[m, 0] * om0 * trig[1] + coef[m, 1] * om1 * trig[3] + coef[m, 2] * om2 * trig[5]
    vy = yd - coef[m, 0] * om0 * trig[0] - coef[m, 1] * om1 * trig[2] - coef[m, 2] * om2 * trig[4]
    return vx, vy


@njit(**JIT)
def _center_velocities_batch(X: np.ndarray, geom: np.ndarray, coef: np.ndarray, out: np.ndarray) -> None:
    for b in range(X.shape[0]):
        xb = X[b]
        for i in range(X.shape[1]):
            trig = body_trig(xb[i, 2], xb[i, 3], xb[i, 4])
            for m in range(3):
                vx, vy = body_center_velocity(xb, i, trig, geom, coef, m)
                out[b, i, m, 0] = vx
                out[b, i, m, 1] = vy


def body_centers(scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """Body centres (2.2) of every 2MM: ``(..., n, 9) -> (..., n, 3, 2)`` [m]."""
    X, lead = as_state_batch(x, scenario.n_robots)
    out = np.empty(X.shape[:2] + (3, 2))
    _centers_batch(X, scenario_params(scenario)[P_COEF], out)
    return out.reshape(lead + out.shape[1:])


def body_center_velocities(scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """d/dt of the body centres along (2.1), ``(..., n, 9) -> (..., n, 3, 2)`` [m/s]."""
    X, lead = as_state_batch(x, scenario.n_robots)
    out = np.empty(X.shape[:2] + (3, 2))
    P = scenario_params(scenario)
    _center_velocities_batch(X, P[P_GEOM], P[P_COEF], out)
    return out.reshape(lead + out.shape[1:])


def state_derivative(scenario: Scenario, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Right-hand side of (2.1): ``dx/dt = (J(q) w, u)``; x (..., n, 9), u (..., n, 4)."""
    X, lead = as_state_batch(x, scenario.n_robots)
    U = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=np.float64), lead + (scenario.n_robots, 4))).reshape(
        -1, scenario.n_robots, 4
    )
    out = np.empty_like(X)
    _state_derivative_batch(X, U, scenario_params(scenario)[P_GEOM], out)
    return out.reshape(lead + out.shape[1:])
