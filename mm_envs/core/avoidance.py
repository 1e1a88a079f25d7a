"""Obstacle avoidance functions (3.2)-(3.9): each is positive inside D(L).

Families, in the order used everywhere in the package (:data:`FAMILIES`):

=================  ===========  ============================================================
family             paper        per robot i
=================  ===========  ============================================================
``walls``          W (3.3-3.4)  8: platform centre vs left/lower/right/upper, then Link 2
``obstacles``      FO (3.5)     (3, q): body m vs fixed disc l
``bay_lines``      LS (3.2)     (3, K): body m vs the closest point of bay segment k (MDT)
``antitargets``    TO (3.6)     (3, n-1): body m vs the target disc of every other robot j
``moving``         MO (3.7)     (3, n-1, 3): body m vs body u of every other robot j
``singularities``  S (3.8)      3: |th3|, pi - |th3|, (pi/2 - th2)(pi/2 + th2)/2
``speeds``         U (3.9)      4: (v_max^2 - v^2)/2, ... for v, w1, w2, w3
=================  ===========  ============================================================

K counts every bay line (each robot's, then the scenario's ``extra_bay_lines``): every robot avoids every one, its own included (docs/model.md, reading 5). In the
``antitargets`` and ``moving`` arrays the axis of the other robots skips i itself and
keeps the order of the others.

The scalar functions here are the single implementation of each formula; the Lyapunov
kernel (:mod:`mm_envs.core.lyapunov`) and :func:`avoidance` both call them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mm_envs.scenario import Scenario

from ._batch import as_state_batch
from ._jit import JIT
from .kinematics import body_centers_into, body_trig
from .layout import (
    FAMILIES,
    G_ETA1,
    G_ETA2,
    G_R1,
    G_R3,
    G_RADII,
    O_RADIUS,
    O_X,
    O_Y,
    P_BOUNDS,
    P_COEF,
    P_GEOM,
    P_OBSTACLES,
    P_SEGMENTS,
    P_TARGET,
    T_P1,
    T_P2,
    T_RADIUS,
    scenario_params,
    segment_direction,
)

__all__ = ["FAMILIES", "avoidance", "inside_domain"]


@njit(**JIT)
def walls(x1: float, y1: float, x3: float, y3: float, r1: float, r3: float, eta1: float, eta2: float) -> tuple:
    """W_i1..W_i8 (3.3a-d, 3.4a-d) from the platform centre and the Link 2 centre."""
    return (
        x1 - r1,
        y1 - r1,
        eta1 - (r1 + x1),
        eta2 - (r1 + y1),
        x3 - r3,
        y3 - r3,
        eta1 - (r3 + x3),
        eta2 - (r3 + y3),
    )


@njit(**JIT)
def disc(px: float, py: float, ox: float, oy: float, radius: float) -> float:
    """0.5 (|p - o|^2 - R^2): FO (3.5), TO (3.6) and MO (3.7) share this form.

    Its gradient with respect to p is simply ``p - o``.
    """
    dx = px - ox
    dy = py - oy
    return 0.5 * (dx * dx + dy * dy - radius * radius)


@njit(**JIT)
def segment(
    px: float, py: float, a1: float, b1: float, ea: float, eb: float, q1: float, q2: float, r: float
) -> tuple[float, float, float]:
    """LS (3.2) with the MDT closest point, lambda clipped to [0, 1] (docs/model.md, reading 4).

    The segment starts at (a1, b1); ``(ea, eb, q1, q2)`` come from
    :func:`mm_envs.core.layout.segment_direction`. Returns ``(LS, dx, dy)`` where ``(dx, dy) = p - (c, d)``
    is the gradient of LS with respect to the body centre p (docs/model.md, reading 5).
    """
    # lambda = (x - a1) q1 + (y - b1) q2, clipped without branches
    lam = min(max((px - a1) * q1 + (py - b1) * q2, 0.0), 1.0)
    dx = px - (a1 + lam * ea)
    dy = py - (b1 + lam * eb)
    return 0.5 * (dx * dx + dy * dy - r * r), dx, dy


@njit(**JIT)
def singularities(th2: float, th3: float) -> tuple[float, float, float]:
    """S_i1, S_i2, S_i3 (3.8a-c)."""
    a = abs(th3)
    return a, math.pi - a, 0.5 * (0.5 * math.pi - th2) * (0.5 * math.pi + th2)


@njit(**JIT)
def speed(w: float, bound: float) -> float:
    """U_ir (3.9a-d): 0.5 (bound^2 - w^2) for one of v, w1, w2, w3."""
    return 0.5 * (bound * bound - w * w)


@njit(**JIT)
def _avoidance_batch(X, P, Wo, FOo, LSo, TOo, MOo, So, Uo):
    geom, bounds, target = P[P_GEOM], P[P_BOUNDS], P[P_TARGET]
    obstacles, segments, coef = P[P_OBSTACLES], P[P_SEGMENTS], P[P_COEF]
    r = (geom[G_RADII], geom[G_RADII + 1], geom[G_RADII + 2])
    B, n = X.shape[0], X.shape[1]
    C = np.empty((n, 3, 2))
    for b in range(B):
        for i in range(n):
            s = X[b, i]
            body_centers_into(s[0], s[1], body_trig(s[2], s[3], s[4]), coef, C, i)
        for i in range(n):
            s = X[b, i]
            w = walls(
                C[i, 0, 0], C[i, 0, 1], C[i, 2, 0], C[i, 2, 1], geom[G_R1], geom[G_R3], geom[G_ETA1], geom[G_ETA2]
            )
            for k in range(8):
                Wo[b, i, k] = w[k]
            for m in range(3):
                px, py = C[i, m, 0], C[i, m, 1]
                for l in range(obstacles.shape[0]):
                    FOo[b, i, m, l] = disc(px, py, obstacles[l, O_X], obstacles[l, O_Y], r[m] + obstacles[l, O_RADIUS])
                for k in range(segments.shape[0]):
                    ea, eb, q1, q2 = segment_direction(segments[k, 0], segments[k, 1], segments[k, 2], segments[k, 3])
                    LSo[b, i, m, k] = segment(px, py, segments[k, 0], segments[k, 1], ea, eb, q1, q2, r[m])[0]
                jj = 0
                for j in range(n):
                    if j == i:
                        continue
                    TOo[b, i, m, jj] = disc(px, py, target[j, T_P1], target[j, T_P2], r[m] + target[j, T_RADIUS])
                    for u in range(3):
                        MOo[b, i, m, jj, u] = disc(px, py, C[j, u, 0], C[j, u, 1], r[m] + r[u])
                    jj += 1
            sv = singularities(s[3], s[4])
            for p in range(3):
                So[b, i, p] = sv[p]
            for k in range(4):
                Uo[b, i, k] = speed(s[5 + k], bounds[k])


@njit(**JIT)
def _inside_batch(X, P, margin, ok):
    """``ok[b]``: every avoidance function of state b exceeds ``margin`` (NaN does not): the
    values of :func:`_avoidance_batch`, reduced in the kernel."""
    B, n = X.shape[0], X.shape[1]
    q, K = P[P_OBSTACLES].shape[0], P[P_SEGMENTS].shape[0]
    Wo = np.empty((B, n, 8))
    FOo = np.empty((B, n, 3, q))
    LSo = np.empty((B, n, 3, K))
    TOo = np.empty((B, n, 3, n - 1))
    MOo = np.empty((B, n, 3, n - 1, 3))
    So = np.empty((B, n, 3))
    Uo = np.empty((B, n, 4))
    _avoidance_batch(X, P, Wo, FOo, LSo, TOo, MOo, So, Uo)
    for b in range(B):
        ok[b] = (
            _above(Wo[b].ravel(), margin)
            and _above(FOo[b].ravel(), margin)
            and _above(LSo[b].ravel(), margin)
            and _above(TOo[b].ravel(), margin)
            and _above(MOo[b].ravel(), margin)
            and _above(So[b].ravel(), margin)
            and _above(Uo[b].ravel(), margin)
        )


@njit(**JIT)
def _above(values, margin):
    """Every entry of ``values`` exceeds ``margin`` (NaN does not)."""
    for v in values:
        if not v > margin:
            return False
    return True


def inside_domain(scenario: Scenario, x: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether every avoidance function at ``x`` (..., n, 9) exceeds ``margin``: the states in
    D(L) by the margin, (...) bool (a NaN value is outside); what
    ``min(avoidance(scenario, x)) > margin`` says, in one compiled call.

    :param scenario: the scenario.
    :param x: joint states (..., n, 9).
    :param margin: the smallest value every avoidance function must exceed.
    """
    X, lead = as_state_batch(x, scenario.n_robots)
    ok = np.empty(X.shape[0], dtype=np.bool_)
    _inside_batch(X, scenario_params(scenario), float(margin), ok)
    return ok.reshape(lead)


def avoidance(scenario: Scenario, x: np.ndarray) -> dict[str, np.ndarray]:
    """Every avoidance function at ``x`` (..., n, 9), by family (see the module table).

    Each value is positive inside D(L); a value <= 0 means that region has been entered.
    """
    n = scenario.n_robots
    X, lead = as_state_batch(x, n)
    B = X.shape[0]
    q = len(scenario.obstacles)
    P = scenario_params(scenario)
    K = P[P_SEGMENTS].shape[0]
    out = {
        "walls": np.empty((B, n, 8)),
        "obstacles": np.empty((B, n, 3, q)),
        "bay_lines": np.empty((B, n, 3, K)),
        "antitargets": np.empty((B, n, 3, n - 1)),
        "moving": np.empty((B, n, 3, n - 1, 3)),
        "singularities": np.empty((B, n, 3)),
        "speeds": np.empty((B, n, 4)),
    }
    _avoidance_batch(X, P, *out.values())
    return {k: v.reshape(lead + v.shape[1:]) for k, v in out.items()}
