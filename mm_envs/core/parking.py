"""The one definition of "parked", of the wrapped angle error and of the posture error.

A robot is **parked** when (docs/model.md, parked)

* its end effector is within the position tolerance of its target: |e_i - p_i| <= tol_p;
* each of th1, th2, th3 is within the angle tolerance of its prescribed value, the error
  wrapped to (-pi, pi] (a heading one full turn away is the same physical posture);
* each of |v|, |w1|, |w2|, |w3| is within the speed tolerance (at rest, not passing by).

The compiled scalars here are the single implementation: the env kernel calls
:func:`robot_parked` per robot, and :func:`posture_errors`, :func:`parked_mask` (used by
:func:`mm_envs.simulate`, the benchmark and the failure-mode analysis) run the same
scalars over batches. :func:`end_modes` sorts how an episode ended for a robot that did not
park.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from mm_envs.scenario import Scenario

from ._batch import as_state_batch
from ._jit import JIT, JIT_NOALLOC
from .kinematics import body_centers
from .layout import P_TARGET, T_ANGLES, T_P1, T_P2, T_P3, VIOLATIONS, scenario_params

__all__ = [
    "ANGLE_TOLERANCE",
    "DEFAULT_TOLERANCES",
    "END_MODES",
    "POSITION_TOLERANCE",
    "SPEED_TOLERANCE",
    "Tolerances",
    "angle_error",
    "behind_bay_wall",
    "past_bay_wall_end",
    "blocked_pairs",
    "end_modes",
    "parked_mask",
    "posture_errors",
    "robot_parked",
]

POSITION_TOLERANCE = 0.1  # [m] end-effector distance to its target
ANGLE_TOLERANCE = 0.1  # [rad] each of th1, th2, th3 to its prescribed value (wrapped)
SPEED_TOLERANCE = 0.1  # [m/s, rad/s] each of |v|, |w1|, |w2|, |w3|


@dataclass(frozen=True)
class Tolerances:
    """The parking tolerances (defaults: 0.1 m, 0.1 rad, 0.1 m/s and rad/s)."""

    position: float = POSITION_TOLERANCE
    angle: float = ANGLE_TOLERANCE
    speed: float = SPEED_TOLERANCE


DEFAULT_TOLERANCES = Tolerances()


@njit(**JIT_NOALLOC)
def angle_error(angle: float, prescribed: float) -> float:
    """angle - prescribed wrapped to (-pi, pi] [rad]."""
    return math.pi - (math.pi - (angle - prescribed)) % (2.0 * math.pi)


@njit(**JIT_NOALLOC)
def robot_parked(x, i, target, pos_tol, ang_tol, speed_tol):
    """Is robot i of the state ``x`` (n, 9) parked at its ``target`` row (``P[P_TARGET]``)?"""
    dx = x[i, 0] - target[i, T_P1]
    dy = x[i, 1] - target[i, T_P2]
    if dx * dx + dy * dy > pos_tol * pos_tol:
        return False
    for k in range(3):
        if abs(angle_error(x[i, 2 + k], target[i, T_ANGLES + k])) > ang_tol:
            return False
    for k in range(4):
        if abs(x[i, 5 + k]) > speed_tol:
            return False
    return True


@njit(**JIT)
def _posture_batch(X, target, pos, ang):
    for b in range(X.shape[0]):
        for i in range(X.shape[1]):
            pos[b, i] = math.hypot(X[b, i, 0] - target[i, T_P1], X[b, i, 1] - target[i, T_P2])
            for k in range(3):
                ang[b, i, k] = angle_error(X[b, i, 2 + k], target[i, T_ANGLES + k])


@njit(**JIT)
def _parked_batch(X, target, pos_tol, ang_tol, speed_tol, out):
    for b in range(X.shape[0]):
        for i in range(X.shape[1]):
            out[b, i] = robot_parked(X[b], i, target, pos_tol, ang_tol, speed_tol)


def posture_errors(scenario: Scenario, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(end-effector distance to the target (..., n) [m], wrapped angle errors (..., n, 3) [rad]).

    :param scenario: the scenario (its targets).
    :param x: states (..., n, 9).
    """
    X, lead = as_state_batch(x, scenario.n_robots)
    pos = np.empty(X.shape[:2])
    ang = np.empty(X.shape[:2] + (3,))
    _posture_batch(X, scenario_params(scenario)[P_TARGET], pos, ang)
    n = scenario.n_robots
    return pos.reshape(lead + (n,)), ang.reshape(lead + (n, 3))


def parked_mask(scenario: Scenario, x: np.ndarray, tolerances: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """(..., n) bool: which robots of the states ``x`` (..., n, 9) are parked.

    :param scenario: the scenario (its targets).
    :param x: states (..., n, 9).
    :param tolerances: the parking tolerances.
    """
    X, lead = as_state_batch(x, scenario.n_robots)
    out = np.empty(X.shape[:2], dtype=np.bool_)
    t = tolerances
    _parked_batch(X, scenario_params(scenario)[P_TARGET], float(t.position), float(t.angle), float(t.speed), out)
    return out.reshape(lead + (scenario.n_robots,))


# how a robot's episode ended, the first that applies (the violations follow as
# "violation:<family>")
END_MODES = (
    "parked",
    "at target, posture off",
    "heading wound",
    "blocked by another robot",
    "behind a bay wall",
    "past a bay wall's end",
    "elsewhere",
)


def blocked_pairs(scenario: Scenario, x: np.ndarray, free: np.ndarray, tolerances: Tolerances = DEFAULT_TOLERANCES):
    """Robots held up by one another: (E, n) bool, True for robot i when i and some j

    * are both ``free`` (neither parked nor failed) and neither moves (|v| and every |w|
      within the speed tolerance);
    * are each other's nearest obstacle, in the paper's sense of obstacles (the fixed
      discs and the moving ones, the other robots): the clearance between their
      protective circles (body-centre distance less the radii, the least over their
      bodies) is smaller than each one's clearance to every other robot and every fixed
      obstacle.

    Walls and bay lines bound the robots rather than obstruct them, and the bays lie
    along the walls, so they are left out (a robot stopped behind a bay line is
    ``behind a bay wall``).

    :param scenario: the scenario.
    :param x: final states (E, n, 9).
    :param free: (E, n) bool, the robots neither parked nor failed.
    :param tolerances: the speed tolerance of "not moving".
    """
    x = np.asarray(x, dtype=np.float64)
    E, n = x.shape[0], x.shape[1]
    blocked = np.zeros((E, n), dtype=np.bool_)
    if n < 2:
        return blocked
    c = body_centers(scenario, x)  # (E, n, 3, 2)
    r = np.asarray(scenario.robot.protective_radii)  # (3,)
    # robot-robot clearance: the least over body pairs (E, n, n), inf on the diagonal
    d = np.linalg.norm(c[:, :, None, :, None, :] - c[:, None, :, None, :, :], axis=-1)
    rr = (d - (r[:, None] + r[None, :])).min(axis=(-2, -1))
    rr[:, np.arange(n), np.arange(n)] = np.inf
    partner = rr.argmin(axis=-1)
    nearest_robot = rr.min(axis=-1)
    # clearance to the fixed obstacles (E, n); the paper's obstacles are the fixed discs
    # and the moving ones (the other robots), the walls bound the workspace
    other = np.full((E, n), np.inf)
    if scenario.obstacles:
        o = np.array([ob.center for ob in scenario.obstacles])
        orad = np.array([ob.radius for ob in scenario.obstacles])
        do = np.linalg.norm(c[:, :, :, None, :] - o, axis=-1) - (r[:, None] + orad)  # (E, n, 3, L)
        other = do.min(axis=(-2, -1))
    still = (np.abs(x[..., 5:9]) <= tolerances.speed).all(axis=-1)
    candidate = free & still & (nearest_robot < other)
    rows = np.arange(E)[:, None]
    mutual = partner[rows, partner] == np.arange(n)
    blocked = candidate & mutual & candidate[rows, partner]
    return blocked


def _across_bay_lines(p: np.ndarray, target: np.ndarray, bay: tuple[tuple[float, float, float, float], ...]):
    """For each non-degenerate ``bay`` line whose outer side (away from the ``target`` (2,)) the
    point ``p`` (2,) is on: (t, inner), with t the projection of ``p`` along the line from its
    outer end (0) to its inner end (1; the end nearer the target) and ``inner`` that end."""
    for a1, b1, a2, b2 in bay:
        inner, outer = np.array([a1, b1]), np.array([a2, b2])
        if np.linalg.norm(outer - target) < np.linalg.norm(inner - target):
            inner, outer = outer, inner
        d = inner - outer
        ll = float(d @ d)
        if ll == 0.0:
            continue
        side_p = d[0] * (p[1] - outer[1]) - d[1] * (p[0] - outer[0])
        side_t = d[0] * (target[1] - outer[1]) - d[1] * (target[0] - outer[0])
        if side_p * side_t < 0.0:
            yield float((p - outer) @ d) / ll, inner


def behind_bay_wall(p: np.ndarray, target: np.ndarray, bay: tuple[tuple[float, float, float, float], ...]) -> bool:
    """The point ``p`` (2,) lies on the other side of one of the ``bay`` lines than the
    ``target`` (2,), within the line's extent."""
    return any(0.0 <= t <= 1.0 for t, _ in _across_bay_lines(p, target, bay))


def past_bay_wall_end(
    p: np.ndarray, target: np.ndarray, bay: tuple[tuple[float, float, float, float], ...], reach: float
) -> bool:
    """The point ``p`` (2,) lies past the inner end (the end nearer the ``target`` (2,)) of
    one of the ``bay`` lines, on the line's outer side (away from the target), within
    ``reach`` [m] of that end: the gap between a bay line and the wall behind its target,
    which L draws the end effector into from outside the bay."""
    return any(t > 1.0 and np.linalg.norm(p - inner) <= reach for t, inner in _across_bay_lines(p, target, bay))


def end_modes(
    scenario: Scenario,
    x: np.ndarray,
    parked: np.ndarray,
    violation: np.ndarray,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> list[list[str]]:
    """How each robot's episode ended, per episode: the first mode that applies of

    * ``parked``: it parked (``parked``, e.g. the env's ``is_success``);
    * ``violation:<family>``: it entered an avoidance region (``violation`` >= 0, a code
      of :data:`~mm_envs.core.layout.VIOLATIONS`);
    * ``at target, posture off``: its end effector within the position tolerance of the
      target (:func:`posture_errors`), some angle or rate outside its tolerance;
    * ``heading wound``: the heading th1 more than pi from p3, unwrapped: L of (3.12)
      penalises (th1 - p3)^2 unwrapped, so the LbCS unwinds a turn that parking (wrapped
      angles) does not need;
    * ``blocked by another robot``: it and another robot, both stopped and unparked, are
      each other's nearest obstacle (:func:`blocked_pairs`);
    * ``behind a bay wall``: the end effector on the outer side of one of its bay lines,
      within the line's extent (where L has a local minimum);
    * ``past a bay wall's end``: the end effector past the inner end of one of its bay
      lines, on its outer side, within a platform length of that end
      (:func:`past_bay_wall_end`: the gap between the line and the wall behind the target,
      such as random4's, where L has another);
    * ``elsewhere``: anything else (typically still moving at the time limit).

    :param scenario: the scenario.
    :param x: final states (E, n, 9).
    :param parked: (E, n) bool.
    :param violation: (E, n) int violation codes (-1 none).
    :param tolerances: the parking tolerances.
    :return: E lists of n mode names.
    """
    x = np.asarray(x, dtype=np.float64)
    pos, _ = posture_errors(scenario, x)
    target = scenario_params(scenario)[P_TARGET]
    parked = np.asarray(parked, dtype=np.bool_)
    violation = np.asarray(violation)
    blocked = blocked_pairs(scenario, x, ~parked & (violation < 0), tolerances)
    out = []
    for k in range(x.shape[0]):
        modes = []
        for i, robot in enumerate(scenario.robots):
            if parked[k, i]:
                modes.append("parked")
            elif violation[k, i] >= 0:
                modes.append(f"violation:{VIOLATIONS[int(violation[k, i])]}")
            elif pos[k, i] <= tolerances.position:
                modes.append("at target, posture off")
            elif abs(x[k, i, 2] - target[i, T_P3]) > math.pi:
                modes.append("heading wound")
            elif blocked[k, i]:
                modes.append("blocked by another robot")
            elif behind_bay_wall(x[k, i, :2], target[i, :2], robot.bay):
                modes.append("behind a bay wall")
            elif past_bay_wall_end(x[k, i, :2], target[i, :2], robot.bay, scenario.robot.platform_length):
                modes.append("past a bay wall's end")
            else:
                modes.append("elsewhere")
        out.append(modes)
    return out
