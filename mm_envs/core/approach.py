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

Routed (``EnvConfig.approach_route``), a robot whose straight leg to its waypoint passes
within :data:`ROUTE_CLEARANCE` of a bay line (from behind a bay wall) is first led along
*via-points*: points around each obstacle and past each end of each bay line
(:func:`route_records`); an obstacle alone in the way routes nothing, as L's descent
slides round a disc by itself. Its goal is the via-point that minimises
the leg to it (itself clear) plus the via-point's shortest route to the waypoint, with the
target's angles; within :data:`VIA_RADIUS` of it the choice is made again from there, until
the leg to the waypoint is clear (:func:`route_goal`). Routed, a robot stalled within
:data:`STALL_RADIUS` of its via-point or waypoint has reached it too: L's minimum there
lies off the goal, where an avoidance function holds the robot back (random4's waypoints,
3 m before the mouth where 3.25 m already leaves D(L), sit by the island's region).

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
    P_OBSTACLES,
    P_SEGMENTS,
    P_TARGET,
    ROUTE_NODES,
    ROUTE_SIZE,
    T_GOAL,
    T_P1,
    T_P2,
    T_PLANES,
    T_ROUTE,
    T_WAYPOINT,
    scenario_params,
)
from .lyapunov import avoidance_minima

__all__ = [
    "ROUTE_CLEARANCE",
    "STALL_RADIUS",
    "STALL_SPEED",
    "SWITCH_RADIUS",
    "VIA_RADIUS",
    "approach_records",
    "in_bay",
    "leg_clear",
    "route_goal",
    "route_records",
    "start_goals",
    "switch_due",
    "switch_goals",
    "via_point_bound",
]

_A_PLANES = T_PLANES - T_WAYPOINT  # the planes' offset in an approach_records row
_GOAL_SIZE = 5  # p1..p5

SWITCH_RADIUS = 0.5  # [m] end effector to the waypoint's: from here the goal is the target
_STATIC_FAMILIES = F_BAY_LINES + 1  # walls, obstacles, bay lines: what a waypoint must clear

VIA_RADIUS = 1.0  # [m] end effector to a via-point: from here the next goal is chosen
STALL_RADIUS = 2.0  # [m] end effector to its waypoint or via-point: routed and stalled within
# it, the goal is reached (a via-point within it is not chosen again)
STALL_SPEED = 0.05  # [m/s, rad/s] every speed and rate below it: stalled
ROUTE_CLEARANCE = 1.0  # [m] a leg's least distance to an obstacle's disc or a bay line
_RING = 2.5  # [m] the via-points round an obstacle lie this far outside its radius, 8 of them
_PAST_END = 1.5  # [m] the via-points by a bay line's end: this far past it, and to each side
_NODE_CLEARANCE = 1.5  # [m] a via-point's least distance to an obstacle, a bay line and a wall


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


def _leg_weight(a: np.ndarray, b: np.ndarray, obstacles: np.ndarray, segments: np.ndarray) -> float:
    """The length of the leg from a to b, inf if it is not clear (:func:`leg_clear`)."""
    if not leg_clear(a[0], a[1], b[0], b[1], obstacles, segments, ROUTE_CLEARANCE):
        return math.inf
    return math.hypot(b[0] - a[0], b[1] - a[1])


def via_point_bound(obstacles: int, lines: int) -> int:
    """The most via-points :func:`route_records` gives a layout of ``obstacles`` obstacles and
    ``lines`` bay lines (8 round each obstacle, 4 by each line)."""
    return 8 * obstacles + 4 * lines


def route_records(scenario: Scenario, approach: np.ndarray) -> np.ndarray:
    """The route columns (n, ``ROUTE_SIZE``) of a routed approach (``P[P_TARGET][:, T_ROUTE:]``):
    the number m of via-points, then each via-point's end-effector position and the length of
    its shortest route to the robot's waypoint (-1: none), by Dijkstra over the legs that are
    clear (:func:`leg_clear`).

    The via-points are 8 round each obstacle, :data:`_RING` outside its radius, and 2 by each
    end of each bay line, :data:`_PAST_END` past the end and as far to each side; those
    within :data:`_NODE_CLEARANCE` of an obstacle, a bay line or a wall are dropped.

    :param scenario: the scenario.
    :param approach: its approach columns (:func:`approach_records`): the waypoints.
    :raises ValueError: if the layout gives more than ``ROUTE_NODES`` via-points.
    """
    P = scenario_params(scenario)
    obstacles, segments = P[P_OBSTACLES], P[P_SEGMENTS]
    w, h = scenario.workspace.width, scenario.workspace.height
    candidates = []
    for ox, oy, rad in obstacles:
        for k in range(8):
            a = k * math.pi / 4.0
            candidates.append((ox + (rad + _RING) * math.cos(a), oy + (rad + _RING) * math.sin(a)))
    for a1, b1, a2, b2 in segments:
        for end, other in (((a1, b1), (a2, b2)), ((a2, b2), (a1, b1))):
            t = np.subtract(end, other)
            t /= np.linalg.norm(t)
            for side in (1.0, -1.0):
                candidates.append(tuple(np.add(end, _PAST_END * (t + side * np.array([-t[1], t[0]])))))
    nodes = [
        (vx, vy)
        for vx, vy in candidates
        if min(vx, vy, w - vx, h - vy) >= _NODE_CLEARANCE
        and leg_clear(vx, vy, vx, vy, obstacles, segments, _NODE_CLEARANCE)
    ]
    if len(nodes) > ROUTE_NODES:
        raise ValueError(
            f"approach_route: scenario {scenario.name!r} gives {len(nodes)} via-points, more than "
            f"the {ROUTE_NODES} a route may hold"
        )
    m = len(nodes)
    V = np.array(nodes).reshape(m, 2)
    # W[k, j]: the length of the leg from via-point k to via-point j (inf: not clear)
    W = np.array(
        [[_leg_weight(V[k], V[j], obstacles, segments) if k != j else math.inf for j in range(m)] for k in range(m)]
    )
    W = W.reshape(m, m)
    rows = np.zeros((scenario.n_robots, ROUTE_SIZE))
    for i in range(scenario.n_robots):
        wp = approach[i, :2]
        cost = np.array([_leg_weight(v, wp, obstacles, segments) for v in V])
        done = np.zeros(m, dtype=bool)
        for _ in range(m):  # Dijkstra, from the waypoint back
            open_ = np.where(done, math.inf, cost)
            k = int(np.argmin(open_))
            if not np.isfinite(open_[k]):
                break
            done[k] = True
            cost = np.where(~done, np.minimum(cost, W[:, k] + cost[k]), cost)
        rows[i, 0] = m
        rows[i, 1 : 1 + 3 * m] = np.column_stack([V, np.where(np.isfinite(cost), cost, -1.0)]).ravel()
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
def _point_segment(px, py, ax, ay, bx, by):
    """Distance from the point p to the segment ab."""
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = 0.0 if den == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / den))
    return math.hypot(ax + t * dx - px, ay + t * dy - py)


@njit(**JIT_NOALLOC)
def _segment_segment(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance between the segments ab and cd (0 where they cross)."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    return min(
        min(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
        min(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)),
    )


@njit(**JIT_NOALLOC)
def leg_clear(ax, ay, bx, by, obstacles, segments, clearance):
    """The leg ab keeps ``clearance`` [m] from every obstacle's disc (rows (o1, o2, rad)) and
    every bay line (rows (a1, b1, a2, b2))."""
    for j in range(obstacles.shape[0]):
        if _point_segment(obstacles[j, 0], obstacles[j, 1], ax, ay, bx, by) < obstacles[j, 2] + clearance:
            return False
    for k in range(segments.shape[0]):
        s = segments[k]
        if _segment_segment(ax, ay, bx, by, s[0], s[1], s[2], s[3]) < clearance:
            return False
    return True


@njit(**JIT_NOALLOC)
def route_goal(x, P, i):
    """Set robot i's goal to its waypoint if the leg there from its end effector is clear
    (or it has no route), else to the via-point (farther than :data:`STALL_RADIUS`, its leg
    clear) of the shortest leg plus route to the waypoint; the waypoint if there is none."""
    target = P[P_TARGET]
    ex, ey = x[i, 0], x[i, 1]
    m = int(target[i, T_ROUTE])
    best, c_best = -1, math.inf
    # only a bay line in the way routes: round an obstacle's disc L's descent slides by
    # itself (the paper's scenarios), and routed there two robots bound for each other's
    # side of an island meet head-on (Scenario 2)
    obstacles = P[P_OBSTACLES]
    if m > 0 and not leg_clear(
        ex, ey, target[i, T_WAYPOINT], target[i, T_WAYPOINT + 1], obstacles[:0], P[P_SEGMENTS], ROUTE_CLEARANCE
    ):
        for k in range(m):
            o = T_ROUTE + 1 + 3 * k
            vx, vy, c = target[i, o], target[i, o + 1], target[i, o + 2]
            r = math.hypot(vx - ex, vy - ey)
            if c < 0.0 or r < STALL_RADIUS or r + c >= c_best:
                continue
            if leg_clear(ex, ey, vx, vy, P[P_OBSTACLES], P[P_SEGMENTS], ROUTE_CLEARANCE):
                best, c_best = k, r + c
    for k in range(_GOAL_SIZE):
        target[i, T_GOAL + k] = target[i, T_WAYPOINT + k]
    if best >= 0:
        o = T_ROUTE + 1 + 3 * best
        target[i, T_GOAL + T_P1] = target[i, o]
        target[i, T_GOAL + T_P2] = target[i, o + 1]


@njit(**JIT_NOALLOC)
def start_goals(x, P):
    """Each robot's goal at the start of an episode: its target inside its bay, else its
    waypoint or, routed, a via-point (:func:`route_goal`)."""
    target = P[P_TARGET]
    for i in range(x.shape[0]):
        if in_bay(x, P, i):
            for k in range(_GOAL_SIZE):
                target[i, T_GOAL + k] = target[i, k]
        else:
            route_goal(x, P, i)


@njit(**JIT_NOALLOC)
def _switch_due(x, target, frozen, i):
    """Robot i is not ``frozen`` and still led to its waypoint, with its end effector within
    :data:`SWITCH_RADIUS` of the waypoint's, or to a via-point, within :data:`VIA_RADIUS`;
    routed, also stalled (every speed and rate below :data:`STALL_SPEED`) within
    :data:`STALL_RADIUS` of either."""
    gx, gy = target[i, T_GOAL + T_P1], target[i, T_GOAL + T_P2]
    if frozen[i] or (gx == target[i, T_P1] and gy == target[i, T_P2]):
        return False
    via = gx != target[i, T_WAYPOINT + T_P1] or gy != target[i, T_WAYPOINT + T_P2]
    r = math.hypot(x[i, 0] - gx, x[i, 1] - gy)
    if r < (VIA_RADIUS if via else SWITCH_RADIUS):
        return True
    # routed, stalled short of it: L's minimum under this goal lies off the goal (an
    # avoidance function holds the robot back), so the goal has done what it can
    if target[i, T_ROUTE] == 0.0 or r >= STALL_RADIUS:
        return False
    return max(abs(x[i, 5]), abs(x[i, 6]), abs(x[i, 7]), abs(x[i, 8])) < STALL_SPEED


@njit(**JIT_NOALLOC)
def switch_due(x, P, frozen):
    """Some robot's goal is due to become its target (:func:`switch_goals`); no L needed."""
    for i in range(x.shape[0]):
        if _switch_due(x, P[P_TARGET], frozen, i):
            return True
    return False


@njit(**JIT_NOALLOC)
def switch_goals(x, P, frozen, terms, L_before):
    """The goal of every robot due (:func:`switch_due`) becomes its target (from its
    waypoint) or the next goal of its route (from a via-point, :func:`route_goal`). Writes
    ``L_before[i]`` = ``terms[i]`` (L_i under the goal before) for a switched robot, -1 for
    the others."""
    target = P[P_TARGET]
    for i in range(x.shape[0]):
        L_before[i] = -1.0
        if _switch_due(x, target, frozen, i):
            if target[i, T_GOAL + T_P1] != target[i, T_WAYPOINT + T_P1] or (
                target[i, T_GOAL + T_P2] != target[i, T_WAYPOINT + T_P2]
            ):
                route_goal(x, P, i)
            else:
                for k in range(_GOAL_SIZE):
                    target[i, T_GOAL + k] = target[i, k]
            L_before[i] = terms[i]
