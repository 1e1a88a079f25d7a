"""The Lyapunov function (3.12), its gradient, and the controller (3.11), generic form.

With the readings of ``docs/model.md`` (which differ from the paper as printed), for robot i

    F_i = 1/2 [ |e_i - p_i|^2 + sum_{j=1..3} rho_ij (th_ij - p_i,j+2)^2 ]          (3.10)
    H_i = 1/2 [ |e_i - p_i|^2 + sum_{j=2..3} rho_ij (th_ij - p_i,j+2)^2 + |w_i|^2 ] (3.1)
    R_i = sum_s alpha/W_is + sum_m [ sum_l gamma/FO_iml + sum_k varphi/LS_imk
          + sum_{j!=i} (zeta_j/TO_imj + sum_u psi/MO_imju) ]
          + sum_p xi/S_ip + sum_r beta/U_ir
    L   = sum_i L_i,    L_i = H_i + F_i R_i                                          (3.12)

Only U_ir depends on w_i, so dL/dw_iv = h_iv w_iv with h_iv = 1 + beta F_i / U_iv^2, and

    u_iv = -(delta_iv w_iv + c_iv) / h_iv,   c_i = J(q_i)^T grad_{q_i} L            (3.11)

gives dL/dt = -sum_iv delta_iv w_iv^2. grad_q L is computed by hand from the definition
(the MO pair (i, m, j, u) contributes through both F_i and F_j, docs/model.md, reading 7); the tests
check it against finite differences of L.

Everything is evaluated in one compiled pass, :func:`lyapunov_core`, per state of shape
(n, 9). It also returns the per-robot minimum of every avoidance family, so a caller
gets the domain check x in D(L) for free.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from mm_envs.scenario import Scenario

from ._batch import as_state_batch
from ._jit import JIT, JIT_NOALLOC
from .avoidance import disc, segment, singularities, speed, walls
from .domain import load_scenario
from .kinematics import body_centers_into, body_trig, jacobian_transpose_times, kinematics_into
from .layout import (
    G_ETA1,
    G_ETA2,
    G_L0,
    G_L1,
    G_L2,
    G_R1,
    G_R3,
    G_RADII,
    K_ALPHA,
    K_BETA,
    K_GAMMA,
    K_PSI,
    K_VARPHI,
    K_XI,
    MDT_A1,
    MDT_B1,
    MDT_EA,
    MDT_EB,
    MDT_Q1,
    MDT_Q2,
    N_FAMILIES,
    O_RADIUS,
    O_X,
    O_Y,
    P_BOUNDS,
    P_COEF,
    P_DELTA,
    P_GAINS,
    P_GEOM,
    P_MDT,
    P_OBSTACLES,
    P_RHO,
    P_SEGMENTS,
    P_TARGET,
    P_ZETA,
    T_GOAL,
    T_P1,
    T_P2,
    T_P3,
    T_P4,
    T_P5,
    T_RADIUS,
    WS_FAMILY_MIN,
    WS_GRAD,
    WS_H,
    WS_TERMS,
    WS_TRIG,
    pack_params,
    scenario_params,
    unpack_params,
)

__all__ = ["LyapunovController", "avoidance_minima", "closed_loop_rhs", "lyapunov_core", "lyapunov_terms"]

_INF = math.inf


@njit(**JIT)
def make_workspace(n):
    """Scratch arrays of :func:`lyapunov_core` for n robots (allocated once per caller).

    In the ``WS_*`` order of :mod:`mm_envs.core.layout`: body centres (n, 3, 2),
    d(sum F R)/dc (n, 3, 2), F_i (n,), R_i (n,), L_i (n,), family minima (n, 7), dL/dx
    (n, 9), h (n, 4), the cos/sin of th1, thQ, thT (n, 6) (computed once per state), and
    the presence mask (n,) bool, all True: a caller that marks robot j absent (robot
    dropout, docs/environments.md) removes it from L as :meth:`Scenario.subset` would.
    """
    return (
        np.empty((n, 3, 2)),
        np.empty((n, 3, 2)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, N_FAMILIES)),
        np.empty((n, 9)),
        np.empty((n, 4)),
        np.empty((n, 6)),
        np.ones(n, dtype=np.bool_),
    )


@njit(**JIT_NOALLOC)
def lyapunov_core(x, P, want_grad, ws):
    """L_i, family minima and (optionally) grad L and h at one state ``x`` (n, 9).

    Writes into the workspace ``ws`` (:func:`make_workspace`): ``terms`` (n,) with
    L_i = H_i + F_i R_i, ``fam_min`` (n, 7) with the minimum of each avoidance family per
    robot and, if ``want_grad``, ``grad`` (n, 9) with dL/dx and ``hdiag`` (n, 4) with
    h_iv. Returns the smallest avoidance value of all (the domain test: x is in D(L)
    iff it is > 0).

    A robot j absent in the workspace's presence mask has no terms: none of its own
    (L_j = 0, family minima +inf, grad 0, h 1) and none in anyone else's (no antitarget of
    its target, no moving-obstacle pair with its body); its bay lines stay, as they stay
    in :meth:`~mm_envs.scenario.Scenario.subset`. With every robot present the arithmetic
    is the same as without the mask.
    """
    C, G, F, R, terms, fam_min, grad, hdiag, T, present = ws  # the WS_* order
    geom, bounds, target, zeta, gains = P[P_GEOM], P[P_BOUNDS], P[P_TARGET], P[P_ZETA], P[P_GAINS]
    rho, obstacles, segments, coef, Q = P[P_RHO], P[P_OBSTACLES], P[P_SEGMENTS], P[P_COEF], P[P_MDT]
    n = x.shape[0]
    eta1, eta2 = geom[G_ETA1], geom[G_ETA2]
    q = obstacles.shape[0]
    K = segments.shape[0]

    # C: body centres; F: auxiliary function (3.10); R: sum of the repulsive ratios of
    # robot i; G: d(sum_j F_j R_j)/d c_im
    for i in range(n):
        trig = body_trig(x[i, 2], x[i, 3], x[i, 4])
        for k in range(6):
            T[i, k] = trig[k]
        body_centers_into(x[i, 0], x[i, 1], trig, coef, C, i)
        # the goal's columns: the target's posture, or a staged approach's waypoint
        ex = x[i, 0] - target[i, T_GOAL + T_P1]
        ey = x[i, 1] - target[i, T_GOAL + T_P2]
        e1 = x[i, 2] - target[i, T_GOAL + T_P3]
        e2 = x[i, 3] - target[i, T_GOAL + T_P4]
        e3 = x[i, 4] - target[i, T_GOAL + T_P5]
        F[i] = 0.5 * (ex * ex + ey * ey + rho[i, 0] * e1 * e1 + rho[i, 1] * e2 * e2 + rho[i, 2] * e3 * e3)

    # Q = P[P_MDT]: the bay segments as a structure of arrays (MDT_* rows)

    total_min = _INF
    for i in range(n):
        if not present[i]:
            R[i] = 0.0
            for f in range(N_FAMILIES):
                fam_min[i, f] = _INF
            for m in range(3):
                G[i, m, 0] = 0.0
                G[i, m, 1] = 0.0
            continue
        Fi = F[i]
        alpha, gamma, varphi, psi, xi, beta = (
            gains[i, K_ALPHA],
            gains[i, K_GAMMA],
            gains[i, K_VARPHI],
            gains[i, K_PSI],
            gains[i, K_XI],
            gains[i, K_BETA],
        )
        Ri = 0.0

        # walls (3.3)-(3.4): platform centre and Link 2 centre
        w = walls(C[i, 0, 0], C[i, 0, 1], C[i, 2, 0], C[i, 2, 1], geom[G_R1], geom[G_R3], eta1, eta2)
        mn = _INF
        iw = (1.0 / w[0], 1.0 / w[1], 1.0 / w[2], 1.0 / w[3], 1.0 / w[4], 1.0 / w[5], 1.0 / w[6], 1.0 / w[7])
        for k in range(8):
            Ri += alpha * iw[k]
            mn = min(mn, w[k])
        fam_min[i, 0] = mn
        # dR/dc of the walls (scaled by F_i below)
        wx0 = alpha * (iw[2] * iw[2] - iw[0] * iw[0])
        wy0 = alpha * (iw[3] * iw[3] - iw[1] * iw[1])
        wx2 = alpha * (iw[6] * iw[6] - iw[4] * iw[4])
        wy2 = alpha * (iw[7] * iw[7] - iw[5] * iw[5])

        fo_min = _INF
        ls_min = _INF
        to_min = _INF
        mo_min = _INF
        for m in range(3):
            px, py = C[i, m, 0], C[i, m, 1]
            rm = geom[G_RADII + m]
            gx = 0.0  # d R_i / d c_im, F_i applied at the end
            gy = 0.0
            gmx = 0.0  # moving obstacles: F_i and F_j already applied (docs/model.md, reading 7)
            gmy = 0.0
            if m == 0:
                gx = wx0
                gy = wy0
            elif m == 2:
                gx = wx2
                gy = wy2
            # fixed obstacles (3.5)
            for l in range(q):
                v = disc(px, py, obstacles[l, O_X], obstacles[l, O_Y], rm + obstacles[l, O_RADIUS])
                iv = 1.0 / v
                Ri += gamma * iv
                fo_min = min(fo_min, v)
                c = gamma * iv * iv
                gx -= c * (px - obstacles[l, O_X])
                gy -= c * (py - obstacles[l, O_Y])
            # bay lines with MDT (3.2)
            for k in range(K):
                v, dx, dy = segment(
                    px, py, Q[MDT_A1, k], Q[MDT_B1, k], Q[MDT_EA, k], Q[MDT_EB, k], Q[MDT_Q1, k], Q[MDT_Q2, k], rm
                )
                iv = 1.0 / v
                Ri += varphi * iv
                ls_min = min(ls_min, v)
                c = varphi * iv * iv
                gx -= c * dx
                gy -= c * dy
            # antitargets (3.6)
            for j in range(n):
                if j == i or not present[j]:
                    continue
                v = disc(px, py, target[j, T_P1], target[j, T_P2], rm + target[j, T_RADIUS])
                iv = 1.0 / v
                Ri += zeta[j] * iv
                to_min = min(to_min, v)
                c = zeta[j] * iv * iv
                gx -= c * (px - target[j, T_P1])
                gy -= c * (py - target[j, T_P2])
                # moving obstacles (3.7): MO_imju appears in L_i (psi_i F_i) and in
                # L_j as MO_jumi (psi_j F_j); both terms depend on c_im
                Fpsi = Fi * psi + F[j] * gains[j, K_PSI]
                for u in range(3):
                    dx = px - C[j, u, 0]
                    dy = py - C[j, u, 1]
                    v = disc(px, py, C[j, u, 0], C[j, u, 1], rm + geom[G_RADII + u])
                    iv = 1.0 / v
                    Ri += psi * iv
                    mo_min = min(mo_min, v)
                    c = Fpsi * iv * iv
                    gmx -= c * dx
                    gmy -= c * dy
            G[i, m, 0] = Fi * gx + gmx
            G[i, m, 1] = Fi * gy + gmy
        fam_min[i, 1] = fo_min
        fam_min[i, 2] = ls_min
        fam_min[i, 3] = to_min
        fam_min[i, 4] = mo_min

        # singularities (3.8)
        S1, S2, S3 = singularities(x[i, 3], x[i, 4])
        Ri += xi / S1 + xi / S2 + xi / S3
        fam_min[i, 5] = min(S1, min(S2, S3))
        # speeds (3.9)
        U0 = speed(x[i, 5], bounds[0])
        U1 = speed(x[i, 6], bounds[1])
        U2 = speed(x[i, 7], bounds[2])
        U3 = speed(x[i, 8], bounds[3])
        Ri += beta / U0 + beta / U1 + beta / U2 + beta / U3
        fam_min[i, 6] = min(min(U0, U1), min(U2, U3))
        R[i] = Ri

    for i in range(n):
        for f in range(7):
            total_min = min(total_min, fam_min[i, f])

    for i in range(n):
        if not present[i]:
            terms[i] = 0.0
            if want_grad:
                for k in range(9):
                    grad[i, k] = 0.0
                for k in range(4):
                    hdiag[i, k] = 1.0
            continue
        # the goal's columns: the target's posture, or a staged approach's waypoint
        ex = x[i, 0] - target[i, T_GOAL + T_P1]
        ey = x[i, 1] - target[i, T_GOAL + T_P2]
        e1 = x[i, 2] - target[i, T_GOAL + T_P3]
        e2 = x[i, 3] - target[i, T_GOAL + T_P4]
        e3 = x[i, 4] - target[i, T_GOAL + T_P5]
        wsq = x[i, 5] * x[i, 5] + x[i, 6] * x[i, 6] + x[i, 7] * x[i, 7] + x[i, 8] * x[i, 8]
        H = 0.5 * (ex * ex + ey * ey + rho[i, 1] * e2 * e2 + rho[i, 2] * e3 * e3 + wsq)
        terms[i] = H + F[i] * R[i]
        if not want_grad:
            continue
        Fi = F[i]
        Ri = R[i]
        xi, beta = gains[i, K_XI], gains[i, K_BETA]
        # chain rule through the body centres: dL/dTheta_k = sum_m K[m,k] (Gx sin - Gy cos)
        gx = G[i, 0, 0] + G[i, 1, 0] + G[i, 2, 0]
        gy = G[i, 0, 1] + G[i, 1, 1] + G[i, 2, 1]
        A0 = 0.0
        A1 = 0.0
        A2 = 0.0
        for m in range(3):
            A0 += coef[m, 0] * (G[i, m, 0] * T[i, 1] - G[i, m, 1] * T[i, 0])
            A1 += coef[m, 1] * (G[i, m, 0] * T[i, 3] - G[i, m, 1] * T[i, 2])
            A2 += coef[m, 2] * (G[i, m, 0] * T[i, 5] - G[i, m, 1] * T[i, 4])
        S1, S2, S3 = singularities(x[i, 3], x[i, 4])
        sg3 = 1.0 if x[i, 4] > 0.0 else -1.0  # docs/model.md, reading 8: |th3|/th3 = sign(th3)
        dS_th2 = xi * x[i, 3] / (S3 * S3)  # d(xi/S3)/dth2, dS3/dth2 = -th2
        dS_th3 = -xi * sg3 / (S1 * S1) + xi * sg3 / (S2 * S2)
        grad[i, 0] = (1.0 + Ri) * ex + gx
        grad[i, 1] = (1.0 + Ri) * ey + gy
        grad[i, 2] = Ri * rho[i, 0] * e1 + A0 + A1 + A2
        grad[i, 3] = (1.0 + Ri) * rho[i, 1] * e2 + A1 + A2 + Fi * dS_th2
        grad[i, 4] = (1.0 + Ri) * rho[i, 2] * e3 + A2 + Fi * dS_th3
        for k in range(4):
            U = speed(x[i, 5 + k], bounds[k])
            h = 1.0 + beta * Fi / (U * U)
            hdiag[i, k] = h
            grad[i, 5 + k] = h * x[i, 5 + k]
    return total_min


@njit(**JIT_NOALLOC)
def controls_from_gradient(x, P, ws, u):
    """(3.11): u_iv = -(delta_iv w_iv + c_iv) / h_iv with c_i = J^T grad_q L.

    Uses grad, h and trig of the workspace filled by :func:`lyapunov_core` at ``x``.
    """
    geom, delta = P[P_GEOM], P[P_DELTA]
    grad, hdiag, T = ws[WS_GRAD], ws[WS_H], ws[WS_TRIG]
    l0, l1, l2 = geom[G_L0], geom[G_L1], geom[G_L2]
    for i in range(x.shape[0]):
        trig = (T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5])
        c = jacobian_transpose_times(grad[i, 0], grad[i, 1], grad[i, 2], grad[i, 3], grad[i, 4], trig, l0, l1, l2)
        for k in range(4):
            u[i, k] = -(delta[i, k] * x[i, 5 + k] + c[k]) / hdiag[i, k]


@njit(**JIT_NOALLOC)
def closed_loop_rhs(x, P, offset, ws, xdot, u):
    """Closed loop (2.1) + (3.11) with ``u = u_LbCS(x) + offset``; returns min avoidance.

    ``ws`` is a :func:`make_workspace`. Outside D(L) (return value <= 0) ``xdot`` is
    still filled but meaningless.
    """
    n = x.shape[0]
    mn = lyapunov_core(x, P, True, ws)
    controls_from_gradient(x, P, ws, u)
    for i in range(n):
        for k in range(4):
            u[i, k] += offset[i, k]
    kinematics_into(x, P[P_GEOM], ws[WS_TRIG], u, xdot)
    return mn


# --------------------------------------------------------------------------- batch kernels


@njit(**JIT)
def _terms_batch(X, P, terms, fam_min):
    ws = make_workspace(X.shape[1])
    for b in range(X.shape[0]):
        lyapunov_core(X[b], P, False, ws)
        terms[b] = ws[WS_TERMS]
        fam_min[b] = ws[WS_FAMILY_MIN]


@njit(**JIT)
def _gradient_batch(X, P, terms, grad, hdiag, u, rate):
    n = X.shape[1]
    ws = make_workspace(n)
    xdot = np.empty((n, 9))
    for b in range(X.shape[0]):
        lyapunov_core(X[b], P, True, ws)
        terms[b] = ws[WS_TERMS]
        grad[b] = ws[WS_GRAD]
        hdiag[b] = ws[WS_H]
        controls_from_gradient(X[b], P, ws, u[b])
        kinematics_into(X[b], P[P_GEOM], ws[WS_TRIG], u[b], xdot)
        acc = 0.0
        for i in range(n):
            for k in range(9):
                acc += grad[b, i, k] * xdot[i, k]
        rate[b] = acc


@njit(**JIT)
def closed_loop_rhs_batch(X, flat, offset, xdot, u):
    """:func:`closed_loop_rhs` over a batch (B, n, 9), params packed by
    :func:`mm_envs.core.layout.pack_params`.

    Returns the smallest avoidance value over the batch.
    """
    P = unpack_params(flat)
    ws = make_workspace(X.shape[1])
    mn = _INF
    for b in range(X.shape[0]):
        mn = min(mn, closed_loop_rhs(X[b], P, offset[b], ws, xdot[b], u[b]))
    return mn


def lyapunov_terms(scenario: Scenario, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L_i per robot (..., n), per-robot family minima (..., n, 7)) at x (..., n, 9)."""
    n = scenario.n_robots
    X, lead = as_state_batch(x, n)
    terms = np.empty(X.shape[:2])
    fam_min = np.empty(X.shape[:2] + (N_FAMILIES,))
    _terms_batch(X, scenario_params(scenario), terms, fam_min)
    return terms.reshape(lead + (n,)), fam_min.reshape(lead + (n, N_FAMILIES))


def avoidance_minima(scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """Per-robot minimum of each family, ``(..., n, 9) -> (..., n, 7)`` in
    :data:`~mm_envs.core.layout.FAMILIES` order (one pass of :func:`lyapunov_core`).

    A family with no terms (no obstacles, a single robot's ``moving``) has minimum +inf.
    """
    return lyapunov_terms(scenario, x)[1]


class LyapunovController:
    """The Lyapunov-based control scheme (LbCS) of a scenario: L (3.12) and u (3.11).

    :param scenario: a :class:`~mm_envs.scenario.Scenario` (or a name/path for
        :func:`~mm_envs.load_scenario`).

    Every method takes states of shape ``(..., n, 9)`` with any leading batch axes.
    Outside D(L) the values are those of the formulas (no clipping) and meaningless.
    """

    def __init__(self, scenario: Scenario | str) -> None:
        self.scenario = load_scenario(scenario)
        self._flat = pack_params(scenario_params(self.scenario))

    def _full(self, x: np.ndarray):
        n = self.scenario.n_robots
        X, lead = as_state_batch(x, n)
        B = X.shape[0]
        terms = np.empty((B, n))
        grad = np.empty((B, n, 9))
        hdiag = np.empty((B, n, 4))
        u = np.empty((B, n, 4))
        rate = np.empty(B)
        _gradient_batch(X, scenario_params(self.scenario), terms, grad, hdiag, u, rate)
        return lead, terms, grad, hdiag, u, rate

    def lyapunov(self, x: np.ndarray) -> np.ndarray:
        """L(x) (3.12): ``(..., n, 9) -> (...)``."""
        terms, _ = lyapunov_terms(self.scenario, x)
        return terms.sum(axis=-1)

    def lyapunov_terms(self, x: np.ndarray) -> np.ndarray:
        """Each robot's own term L_i = H_i + F_i R_i: ``(..., n, 9) -> (..., n)``."""
        return lyapunov_terms(self.scenario, x)[0]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dL/dx: ``(..., n, 9) -> (..., n, 9)``."""
        lead, _, grad, _, _, _ = self._full(x)
        return grad.reshape(lead + grad.shape[1:])

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """u(x) (3.11): ``(..., n, 9) -> (..., n, 4)`` = (dv/dt, dw1/dt, dw2/dt, dw3/dt)."""
        lead, _, _, _, u, _ = self._full(x)
        return u.reshape(lead + u.shape[1:])

    def h(self, x: np.ndarray) -> np.ndarray:
        """h_iv = 1 + beta F_i / U_iv^2, with dL/dw_iv = h_iv w_iv: ``(..., n, 4)``."""
        lead, _, _, hdiag, _, _ = self._full(x)
        return hdiag.reshape(lead + hdiag.shape[1:])

    def closed_loop(self, x: np.ndarray, offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(dx/dt, u) of the closed loop (2.1) + (3.11), u = u_LbCS(x) + offset.

        :param x: states (..., n, 9).
        :param offset: added to the controls, (..., n, 4); zero if None.
        """
        n = self.scenario.n_robots
        X, lead = as_state_batch(x, n)
        off = (
            np.zeros(X.shape[:2] + (4,))
            if offset is None
            else np.ascontiguousarray(np.broadcast_to(offset, lead + (n, 4)), dtype=np.float64).reshape(
                X.shape[:2] + (4,)
            )
        )
        xdot = np.empty_like(X)
        u = np.empty(X.shape[:2] + (4,))
        closed_loop_rhs_batch(X, self._flat, off, xdot, u)
        return xdot.reshape(lead + (n, 9)), u.reshape(lead + (n, 4))

    def lyapunov_rate(self, x: np.ndarray) -> np.ndarray:
        """dL/dt = grad L . f(x) along the closed loop: ``(..., n, 9) -> (...)``."""
        lead, _, _, _, _, rate = self._full(x)
        return rate.reshape(lead)


@njit(parallel=True, **JIT)
def closed_loop_rhs_batch_parallel(X, flat, offset, xdot, u):
    """:func:`closed_loop_rhs_batch` with the batch split over threads (opt-in).

    Import :mod:`mm_envs.core.parallel` (which sets a passive wait policy) rather than
    calling this directly.
    """
    P = unpack_params(flat)
    B = X.shape[0]
    mins = np.empty(B)
    for b in prange(B):
        ws = make_workspace(X.shape[1])
        mins[b] = closed_loop_rhs(X[b], P, offset[b], ws, xdot[b], u[b])
    return mins.min()
