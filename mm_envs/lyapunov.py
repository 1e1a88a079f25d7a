"""The Lyapunov function (3.12), its gradient, and the controller (3.11), generic form.

With the errata of SPEC.md section 2, for robot i

    F_i = 1/2 [ |e_i - p_i|^2 + sum_{j=1..3} rho_ij (th_ij - p_i,j+2)^2 ]          (3.10)
    H_i = 1/2 [ |e_i - p_i|^2 + sum_{j=2..3} rho_ij (th_ij - p_i,j+2)^2 + |w_i|^2 ] (3.1)
    R_i = sum_s alpha/W_is + sum_m [ sum_l gamma/FO_iml + sum_k varphi/LS_imk
          + sum_{j!=i} (zeta_j/TO_imj + sum_u psi/MO_imju) ]
          + sum_p xi/S_ip + sum_r beta/U_ir
    L   = sum_i L_i,    L_i = H_i + F_i R_i                                          (3.12)

Only U_ir depends on w_i, so dL/dw_iv = h_iv w_iv with h_iv = 1 + beta F_i / U_iv^2, and

    u_iv = -(delta_iv w_iv + c_iv) / h_iv,   c_i = J(q_i)^T grad_{q_i} L            (3.11)

gives dL/dt = -sum_iv delta_iv w_iv^2. grad_q L is computed by hand from the definition
(the MO pair (i, m, j, u) contributes through both F_i and F_j, erratum 7); the tests
check it against finite differences of L.

Everything is evaluated in one compiled pass, :func:`lyapunov_core`, per state of shape
(n, 9). It also returns the per-robot minimum of every avoidance family, so a caller
gets the domain check x in D(L) for free.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._batch import as_state_batch
from ._jit import JIT, JIT_NOALLOC
from .avoidance import disc, segment, singularities, speed, walls
from .model import body_centers_into, body_trig, end_effector_velocity, jacobian_transpose_times

__all__ = ["LyapunovController", "closed_loop_rhs", "lyapunov_core", "lyapunov_terms", "pack_params", "unpack_params"]

_INF = math.inf


@njit(**JIT)
def make_workspace(n):
    """Scratch arrays of :func:`lyapunov_core` for n robots (allocated once per caller).

    ``(C, G, F, R, terms, fam_min, grad, hdiag, trig)``: body centres (n, 3, 2),
    d(sum F R)/dc (n, 3, 2), F_i (n,), R_i (n,), L_i (n,), family minima (n, 7), dL/dx
    (n, 9), h (n, 4), and the cos/sin of th1, thQ, thT (n, 6) (computed once per state).
    """
    return (
        np.empty((n, 3, 2)),
        np.empty((n, 3, 2)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, 7)),
        np.empty((n, 9)),
        np.empty((n, 4)),
        np.empty((n, 6)),
    )


@njit(**JIT_NOALLOC)
def lyapunov_core(x, P, want_grad, ws):
    """L_i, family minima and (optionally) grad L and h at one state ``x`` (n, 9).

    Writes into the workspace ``ws`` (:func:`make_workspace`): ``terms`` (n,) with
    L_i = H_i + F_i R_i, ``fam_min`` (n, 7) with the minimum of each avoidance family per
    robot and, if ``want_grad``, ``grad`` (n, 9) with dL/dx and ``hdiag`` (n, 4) with
    h_iv. Returns the smallest avoidance value of all (the domain test: x is in D(L)
    iff it is > 0).
    """
    C, G, F, R, terms, fam_min, grad, hdiag, T = ws
    geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef, Q = P
    n = x.shape[0]
    eta1, eta2 = geom[6], geom[7]
    q = obstacles.shape[0]
    K = segments.shape[0]

    # C: body centres; F: auxiliary function (3.10); R: sum of the repulsive ratios of
    # robot i; G: d(sum_j F_j R_j)/d c_im
    for i in range(n):
        trig = body_trig(x[i, 2], x[i, 3], x[i, 4])
        for k in range(6):
            T[i, k] = trig[k]
        body_centers_into(x[i, 0], x[i, 1], trig, coef, C, i)
        ex = x[i, 0] - target[i, 0]
        ey = x[i, 1] - target[i, 1]
        e1 = x[i, 2] - target[i, 2]
        e2 = x[i, 3] - target[i, 3]
        e3 = x[i, 4] - target[i, 4]
        F[i] = 0.5 * (ex * ex + ey * ey + rho[i, 0] * e1 * e1 + rho[i, 1] * e2 * e2 + rho[i, 2] * e3 * e3)

    # Q = mdt: the bay segments as structure of arrays (a1, b1, ea, eb, q1, q2), see Scenario.params

    total_min = _INF
    for i in range(n):
        Fi = F[i]
        alpha, gamma, varphi, psi, xi, beta = (
            gains[i, 0],
            gains[i, 1],
            gains[i, 2],
            gains[i, 3],
            gains[i, 4],
            gains[i, 5],
        )
        Ri = 0.0

        # walls (3.3)-(3.4): platform centre and Link 2 centre
        w = walls(C[i, 0, 0], C[i, 0, 1], C[i, 2, 0], C[i, 2, 1], geom[3], geom[5], eta1, eta2)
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
            rm = geom[3 + m]
            gx = 0.0  # d R_i / d c_im, F_i applied at the end
            gy = 0.0
            gmx = 0.0  # moving obstacles: F_i and F_j already applied (erratum 7)
            gmy = 0.0
            if m == 0:
                gx = wx0
                gy = wy0
            elif m == 2:
                gx = wx2
                gy = wy2
            # fixed obstacles (3.5)
            for l in range(q):
                v = disc(px, py, obstacles[l, 0], obstacles[l, 1], rm + obstacles[l, 2])
                iv = 1.0 / v
                Ri += gamma * iv
                fo_min = min(fo_min, v)
                c = gamma * iv * iv
                gx -= c * (px - obstacles[l, 0])
                gy -= c * (py - obstacles[l, 1])
            # bay lines with MDT (3.2)
            for k in range(K):
                v, dx, dy = segment(px, py, Q[0, k], Q[1, k], Q[2, k], Q[3, k], Q[4, k], Q[5, k], rm)
                iv = 1.0 / v
                Ri += varphi * iv
                ls_min = min(ls_min, v)
                c = varphi * iv * iv
                gx -= c * dx
                gy -= c * dy
            # antitargets (3.6)
            for j in range(n):
                if j == i:
                    continue
                v = disc(px, py, target[j, 0], target[j, 1], rm + target[j, 5])
                iv = 1.0 / v
                Ri += zeta[j] * iv
                to_min = min(to_min, v)
                c = zeta[j] * iv * iv
                gx -= c * (px - target[j, 0])
                gy -= c * (py - target[j, 1])
                # moving obstacles (3.7): MO_imju appears in L_i (psi_i F_i) and in
                # L_j as MO_jumi (psi_j F_j); both terms depend on c_im
                Fpsi = Fi * psi + F[j] * gains[j, 3]
                for u in range(3):
                    dx = px - C[j, u, 0]
                    dy = py - C[j, u, 1]
                    v = disc(px, py, C[j, u, 0], C[j, u, 1], rm + geom[3 + u])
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
        ex = x[i, 0] - target[i, 0]
        ey = x[i, 1] - target[i, 1]
        e1 = x[i, 2] - target[i, 2]
        e2 = x[i, 3] - target[i, 3]
        e3 = x[i, 4] - target[i, 4]
        wsq = x[i, 5] * x[i, 5] + x[i, 6] * x[i, 6] + x[i, 7] * x[i, 7] + x[i, 8] * x[i, 8]
        H = 0.5 * (ex * ex + ey * ey + rho[i, 1] * e2 * e2 + rho[i, 2] * e3 * e3 + wsq)
        terms[i] = H + F[i] * R[i]
        if not want_grad:
            continue
        Fi = F[i]
        Ri = R[i]
        xi, beta = gains[i, 4], gains[i, 5]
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
        sg3 = 1.0 if x[i, 4] > 0.0 else -1.0  # erratum 8: |th3|/th3 = sign(th3)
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
    geom, delta = P[0], P[6]
    grad, hdiag, T = ws[6], ws[7], ws[8]
    l0, l1, l2 = geom[0], geom[1], geom[2]
    for i in range(x.shape[0]):
        trig = (T[i, 0], T[i, 1], T[i, 2], T[i, 3], T[i, 4], T[i, 5])
        c = jacobian_transpose_times(grad[i, 0], grad[i, 1], grad[i, 2], grad[i, 3], grad[i, 4], trig, l0, l1, l2)
        for k in range(4):
            u[i, k] = -(delta[i, k] * x[i, 5 + k] + c[k]) / hdiag[i, k]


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
    delta = P[6]
    hdiag = ws[7]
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
    bounds = P[1]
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


@njit(**JIT_NOALLOC)
def kinematics_into(x, P, T, u, xdot):
    """(2.1): xdot = (J(q) w, u) for every robot of one state (n, 9); T holds its trig."""
    geom = P[0]
    l0, l1, l2 = geom[0], geom[1], geom[2]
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
    kinematics_into(x, P, ws[8], u, xdot)
    return mn


# --------------------------------------------------------------------------- batch kernels


@njit(**JIT)
def _terms_batch(X, P, terms, fam_min):
    ws = make_workspace(X.shape[1])
    for b in range(X.shape[0]):
        lyapunov_core(X[b], P, False, ws)
        terms[b] = ws[4]
        fam_min[b] = ws[5]


@njit(**JIT)
def _gradient_batch(X, P, terms, grad, hdiag, u, rate):
    n = X.shape[1]
    ws = make_workspace(n)
    xdot = np.empty((n, 9))
    for b in range(X.shape[0]):
        lyapunov_core(X[b], P, True, ws)
        terms[b] = ws[4]
        grad[b] = ws[6]
        hdiag[b] = ws[7]
        controls_from_gradient(X[b], P, ws, u[b])
        kinematics_into(X[b], P, ws[8], u[b], xdot)
        acc = 0.0
        for i in range(n):
            for k in range(9):
                acc += grad[b, i, k] * xdot[i, k]
        rate[b] = acc


def pack_params(params: tuple[np.ndarray, ...]) -> np.ndarray:
    """``Scenario.params`` as one flat float64 array (header n, q, K), see :func:`unpack_params`.

    A compiled kernel called from Python pays the unboxing of every array argument
    (~0.3 us each); one flat array instead of a tuple of ten saves ~2 us per call.
    """
    n = params[2].shape[0]
    q = params[7].shape[0]
    K = params[8].shape[0]
    return np.concatenate([np.array([n, q, K], dtype=np.float64)] + [np.ravel(a) for a in params])


@njit(**JIT)
def unpack_params(flat):
    """Inverse of :func:`pack_params`: the params tuple as views into ``flat``."""
    n = int(flat[0])
    q = int(flat[1])
    K = int(flat[2])
    o = 3
    geom = flat[o : o + 8]
    o += 8
    bounds = flat[o : o + 4]
    o += 4
    target = flat[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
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


@njit(**JIT)
def closed_loop_rhs_batch(X, flat, offset, xdot, u):
    """:func:`closed_loop_rhs` over a batch (B, n, 9), params packed by :func:`pack_params`.

    Returns the smallest avoidance value over the batch.
    """
    P = unpack_params(flat)
    ws = make_workspace(X.shape[1])
    mn = _INF
    for b in range(X.shape[0]):
        mn = min(mn, closed_loop_rhs(X[b], P, offset[b], ws, xdot[b], u[b]))
    return mn


def lyapunov_terms(scenario, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L_i per robot (..., n), per-robot family minima (..., n, 7)) at x (..., n, 9)."""
    n = scenario.n_robots
    X, lead = as_state_batch(x, n)
    terms = np.empty(X.shape[:2])
    fam_min = np.empty(X.shape[:2] + (7,))
    _terms_batch(X, scenario.params, terms, fam_min)
    return terms.reshape(lead + (n,)), fam_min.reshape(lead + (n, 7))


class LyapunovController:
    """The Lyapunov-based control scheme (LbCS) of a scenario: L (3.12) and u (3.11).

    :param scenario: a :class:`~mm_envs.scenario.Scenario` (or a name/path for
        :func:`~mm_envs.load_scenario`).

    Every method takes states of shape ``(..., n, 9)`` with any leading batch axes.
    Outside D(L) the values are those of the formulas (no clipping) and meaningless.
    """

    def __init__(self, scenario) -> None:
        from .scenario import load_scenario

        self.scenario = load_scenario(scenario)
        self._flat = pack_params(self.scenario.params)

    def _full(self, x: np.ndarray):
        n = self.scenario.n_robots
        X, lead = as_state_batch(x, n)
        B = X.shape[0]
        terms = np.empty((B, n))
        grad = np.empty((B, n, 9))
        hdiag = np.empty((B, n, 4))
        u = np.empty((B, n, 4))
        rate = np.empty(B)
        _gradient_batch(X, self.scenario.params, terms, grad, hdiag, u, rate)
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

    Import :mod:`mm_envs.parallel` (which sets a passive wait policy) rather than
    calling this directly.
    """
    P = unpack_params(flat)
    B = X.shape[0]
    mins = np.empty(B)
    for b in prange(B):
        ws = make_workspace(X.shape[1])
        mins[b] = closed_loop_rhs(X[b], P, offset[b], ws, xdot[b], u[b])
    return mins.min()
