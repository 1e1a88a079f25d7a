"""The staged approach: the LbCS led to a waypoint in front of the bay mouth, then to the target.

Not the paper: an option of the environments (``EnvConfig.approach_waypoint``), read in
docs/model.md, section 5. L of (3.12) attracts the end effector along a straight line to
its target, so from beside a bay its descent leads into the gap between a bay line's inner
end and the wall behind the target, where it stops. Staged, the attraction of robot i
(the goal columns ``T_GOAL`` of its ``P[P_TARGET]`` row, the posture of H_i and F_i) is
first the *waypoint*: the target's angles, with the platform centre a distance d in front of
the mouth on the bay's axis (given several distances, the first whose waypoint lies in
D(L)). Within
:data:`SWITCH_RADIUS` of the waypoint's end-effector position the goal becomes the target
for the rest of the episode. A robot that starts inside its bay (its platform centre past
the mouth line and on the inner side of both bay lines) starts with the target.

Everything else of L (the avoidance functions, the other robots' antitargets at their
targets) is unchanged, so within each stage L and the controller are those of the paper
with the goal in place of the target, and dL/dt = -sum(delta w^2) holds for that L.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mm_envs.scenario import Scenario
from mm_envs.scenario.geometry import platform_center_to_end_effector

from ._jit import JIT_NOALLOC
from .kinematics import body_trig
from .layout import (
    APPROACH_SIZE,
    F_BAY_LINES,
    FAMILIES,
    P_COEF,
    P_TARGET,
    T_GOAL,
    T_P1,
    T_P2,
    T_PLANES,
    T_WAYPOINT,
)
from .lyapunov import avoidance_minima

__all__ = ["SWITCH_RADIUS", "approach_records", "in_bay", "start_goals", "switch_due", "switch_goals"]

_A_PLANES = T_PLANES - T_WAYPOINT  # the planes' offset in an approach_records row
_GOAL_SIZE = 5  # p1..p5

SWITCH_RADIUS = 0.5  # [m] end effector to the waypoint's: from here the goal is the target
_STATIC_FAMILIES = F_BAY_LINES + 1  # walls, obstacles, bay lines: what a waypoint must clear


def approach_records(scenario: Scenario, distance: float | tuple[float, ...]) -> np.ndarray:
    """The approach columns (n, 14) of a staged approach (``P[P_TARGET][:, T_WAYPOINT:]``: the
    waypoint's posture, then the bay's half-planes) with the waypoint's platform centre
    ``distance`` [m] in front of each bay's mouth.

    The mouth is the segment between the outer ends (those farther from the target) of the
    robot's two bay lines; the waypoint's platform centre lies ``distance`` before the
    mouth's midpoint along the target heading p3, with the target's angles.

    :param scenario: the scenario; every robot's bay must have two lines.
    :param distance: d > 0 [m], or a sequence of them: each robot takes the first whose
        waypoint posture lies in D(L) (the longest approach a bay allows, given longest first).
    :raises ValueError: naming the robot whose bay has not two lines, whose mouth is not in
        front of its target along p3, or whose waypoint posture lies outside D(L) (a wall,
        an obstacle or a bay line in the way) at every distance.
    """
    distances = tuple(distance) if isinstance(distance, (tuple, list)) else (distance,)
    rows = np.zeros((scenario.n_robots, APPROACH_SIZE))
    for i, r in enumerate(scenario.robots):
        if len(r.bay) != 2:
            raise ValueError(
                f"approach_waypoint={distance!r}: robot {r.name!r} has a bay of {len(r.bay)} line(s); "
                "a staged approach needs two"
            )
        tgt = np.array(r.target.end_effector)
        outer, inner = [], []
        for a1, b1, a2, b2 in r.bay:
            p, q = np.array([a1, b1]), np.array([a2, b2])
            far, near = (p, q) if np.linalg.norm(p - tgt) >= np.linalg.norm(q - tgt) else (q, p)
            outer.append(far)
            inner.append(near)
        mouth = 0.5 * (outer[0] + outer[1])
        p3 = r.target.angles[0]
        u = np.array([math.cos(p3), math.sin(p3)])
        if (tgt - mouth) @ u <= 0.0:
            raise ValueError(
                f"approach_waypoint={distance!r}: robot {r.name!r}'s bay mouth is not behind its target "
                "along the target heading p3"
            )
        sub = scenario.subset((i,))
        for d in distances:
            center = mouth - d * u
            rows[i, 0:2] = platform_center_to_end_effector(center, r.target.angles, scenario.robot)
            rows[i, 2:5] = r.target.angles
            # the waypoint posture, at rest, must clear the walls, the obstacles and the bay
            # lines (the LbCS cannot reach a goal outside D(L))
            x = np.zeros((1, 9))
            x[0, :5] = rows[i, :5]
            minima = avoidance_minima(sub, x)[0]
            f = int(np.argmin(minima[:_STATIC_FAMILIES]))
            if minima[f] > 0.0:
                break
        else:
            where = f"(avoidance family {FAMILIES[f]!r} is {minima[f]:.3g} there)"
            if len(distances) > 1:
                where = (
                    f"at every distance (at {distances[-1]:g} m, avoidance family {FAMILIES[f]!r} is {minima[f]:.3g})"
                )
            raise ValueError(
                f"approach_waypoint={distance!r}: robot {r.name!r}'s waypoint lies outside D(L) {where}; "
                "choose a smaller distance"
            )
        # half-planes nx px + ny py >= c: past the mouth, then inside each bay line (the side
        # of the midpoint of the inner ends)
        inside = 0.5 * (inner[0] + inner[1])
        planes = [(u, float(u @ mouth))]
        for o, e in zip(outer, inner, strict=True):
            d = e - o
            nrm = np.array([-d[1], d[0]])
            if nrm @ (inside - o) < 0.0:
                nrm = -nrm
            planes.append((nrm, float(nrm @ o)))
        for k, (nrm, c) in enumerate(planes):
            rows[i, _A_PLANES + 3 * k : _A_PLANES + 3 * k + 3] = (nrm[0], nrm[1], c)
    return rows


@njit(**JIT_NOALLOC)
def in_bay(x, P, i):
    """Robot i's platform centre (state ``x`` (n, 9)) is inside its bay: past the mouth line
    and on the inner side of both bay lines (the half-planes of its ``P[P_TARGET]`` row)."""
    # the platform centre: row 0 of K in (2.2)
    c1, s1, cq, sq, ct, st = body_trig(x[i, 2], x[i, 3], x[i, 4])
    K = P[P_COEF]
    cx = x[i, 0] - K[0, 0] * c1 - K[0, 1] * cq - K[0, 2] * ct
    cy = x[i, 1] - K[0, 0] * s1 - K[0, 1] * sq - K[0, 2] * st
    A = P[P_TARGET]
    for k in range(3):
        o = T_PLANES + 3 * k
        if A[i, o] * cx + A[i, o + 1] * cy < A[i, o + 2]:
            return False
    return True


@njit(**JIT_NOALLOC)
def start_goals(x, P):
    """Each robot's goal at the start of an episode: its target inside its bay, else the waypoint."""
    target = P[P_TARGET]
    for i in range(x.shape[0]):
        staged = not in_bay(x, P, i)
        for k in range(_GOAL_SIZE):
            target[i, T_GOAL + k] = target[i, T_WAYPOINT + k] if staged else target[i, k]


@njit(**JIT_NOALLOC)
def _switch_due(x, target, frozen, i):
    """Robot i is still led to its waypoint, not ``frozen``, and its end effector is within
    :data:`SWITCH_RADIUS` of the waypoint's."""
    gx, gy = target[i, T_GOAL + T_P1], target[i, T_GOAL + T_P2]
    if frozen[i] or (gx == target[i, T_P1] and gy == target[i, T_P2]):
        return False
    return math.hypot(x[i, 0] - gx, x[i, 1] - gy) < SWITCH_RADIUS


@njit(**JIT_NOALLOC)
def switch_due(x, P, frozen):
    """Some robot's goal is due to become its target (:func:`switch_goals`); no L needed."""
    for i in range(x.shape[0]):
        if _switch_due(x, P[P_TARGET], frozen, i):
            return True
    return False


@njit(**JIT_NOALLOC)
def switch_goals(x, P, frozen, terms, L_before):
    """The goal of every robot due (:func:`switch_due`) becomes its target. Writes
    ``L_before[i]`` = ``terms[i]`` (L_i under the goal before) for a switched robot, -1 for
    the others."""
    target = P[P_TARGET]
    for i in range(x.shape[0]):
        L_before[i] = -1.0
        if _switch_due(x, target, frozen, i):
            for k in range(_GOAL_SIZE):
                target[i, T_GOAL + k] = target[i, k]
            L_before[i] = terms[i]
