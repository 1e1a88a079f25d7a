"""The named records of the environment kernels, declared once.

The environment kernels (:mod:`mm_envs.envs.physics`, :mod:`mm_envs.envs.task` and the
faces' helpers) take plain float64/int64 arrays and tuples of them; this module says what
each position means (the core's own records, state slots, parameters, workspace and
integrator options, are in :mod:`mm_envs.core.layout`). numba freezes module-level
integers as compile-time constants, so a name costs nothing over a literal.

Records:

* built from :class:`mm_envs.envs.config.EnvConfig`: ``cfg`` (physics switches, ``CFG_*``),
  ``norm`` (normalisation, ``NORM_*``) and ``tconst`` (task constants, ``TC_*``, with the
  reward weights ``W_*``);
* the world record ``WR_*`` (:class:`mm_envs.envs.world.World`) and ``phys`` (physical
  outputs per robot, ``PHYS_*``);
* the named tuples of the kernels: :class:`PhysicsScratch`, :class:`TaskRec`,
  :class:`OutRec`; the vector env's centralised view ``VIEW_*``;
* the per-agent observation: :class:`ObservationLayout` (published to users as
  ``observation_structure`` and by :func:`observation_slices`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mm_envs.core.layout import N_FAMILIES

# cfg (float64): the physics switches of an env, built by mm_envs.envs.config.physics_records
(
    CFG_DT,
    CFG_SUBSTEPS,  # Simpson panels per interval (acceleration mode)
    CFG_MODE,  # one of PHYSICS_*
    CFG_POSITION_TOL,
    CFG_ANGLE_TOL,
    CFG_SPEED_TOL,
    CFG_FREEZE_PARKED,  # 0/1
    CFG_OBSERVE_REFERENCE,  # 0/1
    CFG_TASK_SLOTS,  # own observation slots the task fills after the pose (guide, time)
    CFG_WRAP_HEADING,  # one of WRAP_*
    CFG_NEIGHBOUR_SLOTS,  # neighbour blocks per observation (K, or n - 1)
    CFG_OBSERVE_TARGET,  # 0/1: the own-bay block
    CFG_OBSERVE_OBSTACLES,  # K_o nearest obstacle blocks (0: none)
    CFG_APPROACH,  # 0/1: a staged approach (mm_envs.core.approach)
) = range(14)
CFG_SIZE = 14
PHYSICS_ACCELERATION, PHYSICS_RESIDUAL, PHYSICS_FILTERED = range(3)
WRAP_HEADING_MODES = ("off", "start", "always")
WRAP_OFF, WRAP_START, WRAP_ALWAYS = range(3)

# the world record: the tuple of a World's arrays that the env kernels take
# (mm_envs.envs.physics.step_world), in this order
(
    WR_STATE,
    WR_CONTROLS,
    WR_FROZEN,
    WR_PARAMS,
    WR_CFG,
    WR_NORM,
    WR_OPTS,
    WR_H,
    WR_K1,
    WR_STATS,
    WR_PHYS,
    WR_EVENT,
    WR_OBS,
    WR_PRESENT,  # (B, n) bool: the robots that exist in each env (robot dropout)
) = range(14)

# the world's integrator options (2, OPT_SIZE): one OPT_* record per row
OPTS_EXACT = 0  # as simulate runs: no event location
OPTS_EVENTS = 1  # a step leaving D(L) ends the interval once it shrinks below h_event

# norm (float64): normalisation of the observation
NORM_ACTION_SCALE = 0  # (4,)
NORM_AVOIDANCE_SCALES = 4  # (7,) s_f of tanh(m_f / s_f)
NORM_DIAGONAL = 11
NORM_WIDTH = 12
NORM_HEIGHT = 13
NORM_SPEED_BOUNDS = 14  # (4,)
NORM_TARGET_TRIG = 18  # per robot i at NORM_TARGET_TRIG + 6 i: cos p3, sin p3, cos p4, sin p4, cos p5, sin p5
NORM_PER_ROBOT = 6
# then, at NORM_TARGET_TRIG + 6 n + k, the robot owning bay segment k (P_SEGMENTS row k), as a float

# phys (B, n, PHYS_SIZE) float64: the physical outputs of a robot after a step
PHYS_L = 0  # L_i = H_i + F_i R_i
PHYS_FAMILY_MIN = 1  # (7,) minimum of each family, FAMILIES order
PHYS_U_LBCS = 8  # (4,) u_LbCS (0 for a frozen robot)
# L_i at the end of the interval under the goal it began with: PHYS_L, except on the interval
# in which a staged approach switched the robot's goal to its target (the progress reward's)
PHYS_L_END = 12
PHYS_SIZE = 13
PHYS_MINIMA = slice(PHYS_FAMILY_MIN, PHYS_FAMILY_MIN + N_FAMILIES)  # for numpy readers
PHYS_CONTROLS = slice(PHYS_U_LBCS, PHYS_U_LBCS + 4)

# tconst (float64): the task's constants, built by mm_envs.envs.config.task_record
TC_ACTION_SCALE = 0  # (4,)
TC_WEIGHTS = 4  # (6,) reward weights, W_* order
TC_COST_THRESHOLD = 10  # (7,) raw family values below which the cost is 1
TC_STEP_LIMIT = 17
TC_END_ON_FAILURE = 18
TC_RESIDUAL = 19
TC_DEADBAND = 20
TC_OBSERVE_GUIDE = 21
TC_GUIDE_OFFSET = 22  # observation index of the guide features
TC_FILTER_ALPHA = 23  # the action filter's 1 - exp(-dt / tau); 1.0: off
TC_FILTER_OFFSET = 24  # observation index of the action-filter state; -1: not observed (filter off)
TC_SHAPING = 25  # (2,) discounted shaping: weight, gamma
TC_OBSERVE_TIME = 27
TC_TIME_OFFSET = 28  # observation index of the time-remaining entry
TC_SIZE = 29
W_PROGRESS, W_PARKING, W_VIOLATION, W_EFFORT, W_GUIDE, W_PROGRESS_OFFSET = range(6)

# --------------------------------------------------------------------------- kernel tuples

# A tuple of arrays crosses from Python into numba as a plain tuple (a NamedTuple argument
# costs microseconds per call to unbox) and is named on entry inside the kernel, e.g.
# ``t = TaskRec(*task)`` then ``t.active``: numba builds the named tuple at no cost.


class PhysicsScratch(NamedTuple):
    """The scratch arrays of one env step (:func:`mm_envs.envs.physics.make_scratch`),
    built inside the kernels, for n robots."""

    ws: tuple  # the Lyapunov workspace (mm_envs.core.lyapunov.make_workspace, WS_*)
    x_start: np.ndarray  # (n, 9) x at the start of a residual interval; open loop: the states between checks
    x_end: np.ndarray  # (n, 9) the end of an open-loop interval
    velocities: np.ndarray  # (n, 3, 2) body centre velocities
    neighbour_dist: np.ndarray  # (n,) squared platform-centre distances to the other robots
    neighbour_order: np.ndarray  # (n,) int64 the other robots, nearest first
    flipped: np.ndarray  # (n,) bool: a singularity level (th3 = 0, |th3| = pi, |th2| = pi/2) crossed in the interval
    u_lbcs: np.ndarray  # (n, 4) u_LbCS at the observed state
    integrator: tuple  # mm_envs.core.integrator.make_integrator_scratch (residual mode)
    obstacles: np.ndarray  # (C, 4) one robot's obstacle candidates, OC_* columns (C = 0 without observe_obstacles)


class TaskRec(NamedTuple):
    """The task record of the task kernel (built by :class:`mm_envs.envs.task.ParkingTask`;
    every array is the task's own, updated in place)."""

    active: np.ndarray  # (B, n) bool: the agent's episode goes on
    clipped: np.ndarray  # (B, n, 4) the actions as applied (clipped, filtered, dead band)
    filtered: np.ndarray  # (B, n, 4) the action filter's state y (clipped, filtered; 0 at a reset)
    L_prev: np.ndarray  # (B, n) L_i after the previous step
    G_prev: np.ndarray  # (B, n) guide distance after the previous step
    steps: np.ndarray  # (B,) int64 control intervals of the episode
    is_success: np.ndarray  # (B, n) bool: parked during this episode
    violation: np.ndarray  # (B, n) int64 violation code, -1 none
    tconst: np.ndarray  # the TC_* record


class OutRec(NamedTuple):
    """The out record of the task kernel: the fresh arrays of one
    :class:`mm_envs.envs.task.StepBatch`, same names."""

    obs: np.ndarray  # (B, n, D) float32
    phys: np.ndarray  # (B, n, PHYS_SIZE)
    rewards: np.ndarray  # (B, n)
    terminated: np.ndarray  # (B, n) bool
    truncated: np.ndarray  # (B, n) bool
    cost: np.ndarray  # (B, n)
    reference: np.ndarray  # (B, n, 4) float32
    is_success: np.ndarray  # (B, n) bool
    violation: np.ndarray  # (B, n) int64
    present: np.ndarray  # (B, n) bool


# the centralised view of the vector env (B, VIEW_SIZE) float64, per env
# (mm_envs.envs.vector._centralised_view)
VIEW_ALL_PARKED = 0  # 1.0 when every present robot has parked, else 0.0
VIEW_VIOLATION = 1  # the first failing robot's violation code, -1 none
VIEW_COST = 2  # max cost over robots
VIEW_LYAPUNOV = 3  # L = sum of the L_i
VIEW_SIZE = 4

# --------------------------------------------------------------------------- observation

# own features of an agent, in order; the fixed part first
OBS_TARGET_OFFSET = 0  # (2,) end effector minus target, target frame, / diagonal
OBS_ANGLE_ERRORS = 2  # (6,) sin, cos of th1 - p3, th2 - p4, th3 - p5
OBS_RATES = 8  # (4,) v / v_max, w1 / w1max, w2 / w2max, w3 / w3max
OBS_AVOIDANCE = 12  # (7,) tanh(m_f / s_f), FAMILIES order; 1 for a family without terms
OBS_OPTIONAL = 19  # the reference action (if observed), then the pose
OBS_REFERENCE_SIZE = 4  # clip(u_LbCS / scale, -1, 1)
OBS_POSE_SIZE = 4  # 2x / width - 1, 2y / height - 1, cos th1, sin th1
OBS_GUIDE_SIZE = 3  # tanh(G / diagonal), unit direction of -grad G in the target frame
OBS_FILTER_SIZE = 4  # the action filter's state y (4,) in [-1, 1], before the dead band
# the opt-in own blocks after the guide, in this order (docs/environments.md, Observation)
OBS_TIME_SIZE = 1  # 2 (remaining steps) / (step limit) - 1
OBS_TARGET_SIZE = 4  # 2 p1 / width - 1, 2 p2 / height - 1, cos p3, sin p3 (the own bay, world frame)
# an obstacle block: one of the K_o nearest obstacles (walls, fixed discs, bay lines)
OB_CLEARANCE = 0  # tanh(clearance / OBSTACLE_DISTANCE_SCALE); 1 for an empty block
OB_DIRECTION = 1  # (2,) unit direction from the nearest protective disc's centre to the nearest point, target frame
OB_KIND = 3  # OBSTACLE_KIND_* code; 0 for an empty block
OBS_PER_OBSTACLE = 4
OBSTACLE_DISTANCE_SCALE = 2.0  # [m]
OBSTACLE_KIND_WALL = -1.0
OBSTACLE_KIND_DISC = -1.0 / 3.0
OBSTACLE_KIND_BAY_LINE = 1.0 / 3.0  # a line of another robot's bay
OBSTACLE_KIND_OWN_BAY_LINE = 1.0
N_WALLS = 4  # left, lower, right, upper side of the workspace
# columns of PhysicsScratch.obstacles: the candidate's clearance [m], unit direction (world frame), kind
OC_CLEARANCE, OC_UX, OC_UY, OC_KIND = range(4)
# a neighbour block: the k-th nearest other robot by platform centre
NB_PRESENT = 0
NB_STOPPED = 1
NB_POSITIONS = 2  # (6,) its 3 body centres relative to this agent's platform centre / diagonal
NB_VELOCITIES = 8  # (6,) their velocities relative to it / (2 v_max)
OBS_PER_NEIGHBOUR = 14


@dataclass(frozen=True)
class ObservationLayout:
    """Where each feature sits in one agent's observation vector.

    The own features come first, then the neighbour blocks; the opt-in own blocks
    (``guide``, ``action_filter``, ``time``, ``target``, ``obstacles``) follow the pose in
    that order (the task kernel writes the first three, the observe kernel the others), so
    that the own features do not depend on n and a single-robot observation is a prefix
    of a multi-robot one with the same options.

    :param n_robots: robots of the scenario.
    :param observe_reference: the reference action is observed.
    :param observe_guide: the guide features are observed.
    :param neighbour_slots: K neighbour blocks (the K nearest other robots, then empty
        blocks); ``None``: n - 1.
    :param observe_action_filter: the action filter's state is observed (with
        ``action_filter`` > 0).
    :param observe_time: the time-remaining entry is observed.
    :param observe_target: the own-bay block (the target in the workspace frame) is observed.
    :param observe_obstacles: K_o obstacle blocks (the K_o nearest walls, fixed discs and
        bay lines); 0: none.
    """

    n_robots: int
    observe_reference: bool = True
    observe_guide: bool = False
    neighbour_slots: int | None = None
    observe_action_filter: bool = False
    observe_time: bool = False
    observe_target: bool = False
    observe_obstacles: int = 0

    @property
    def neighbour_blocks(self) -> int:
        """Number of neighbour blocks: ``neighbour_slots``, or n - 1."""
        return self.n_robots - 1 if self.neighbour_slots is None else self.neighbour_slots

    @property
    def pose(self) -> int:
        """Index of the pose features."""
        return OBS_OPTIONAL + (OBS_REFERENCE_SIZE if self.observe_reference else 0)

    @property
    def guide(self) -> int:
        """Index of the guide features (meaningful with ``observe_guide``)."""
        return self.pose + OBS_POSE_SIZE

    @property
    def action_filter(self) -> int:
        """Index of the action filter's state (meaningful with ``observe_action_filter``)."""
        return self.guide + (OBS_GUIDE_SIZE if self.observe_guide else 0)

    @property
    def time(self) -> int:
        """Index of the time-remaining entry (meaningful with ``observe_time``)."""
        return self.action_filter + (OBS_FILTER_SIZE if self.observe_action_filter else 0)

    @property
    def target(self) -> int:
        """Index of the own-bay block (meaningful with ``observe_target``)."""
        return self.time + (OBS_TIME_SIZE if self.observe_time else 0)

    @property
    def obstacles(self) -> int:
        """Index of the first obstacle block (meaningful with ``observe_obstacles`` > 0)."""
        return self.target + (OBS_TARGET_SIZE if self.observe_target else 0)

    @property
    def own_size(self) -> int:
        """Length of the agent's own features (before the neighbour blocks)."""
        return self.obstacles + OBS_PER_OBSTACLE * self.observe_obstacles

    @property
    def size(self) -> int:
        """Length of one agent's observation."""
        return self.own_size + OBS_PER_NEIGHBOUR * self.neighbour_blocks

    def slices(self) -> dict[str, slice]:
        """Feature name -> slice of the observation, in order (absent features omitted)."""
        out = {
            "target_offset": slice(OBS_TARGET_OFFSET, OBS_TARGET_OFFSET + 2),
            "angle_errors": slice(OBS_ANGLE_ERRORS, OBS_ANGLE_ERRORS + 6),
            "rates": slice(OBS_RATES, OBS_RATES + 4),
            "avoidance": slice(OBS_AVOIDANCE, OBS_AVOIDANCE + N_FAMILIES),
        }
        if self.observe_reference:
            out["reference_action"] = slice(OBS_OPTIONAL, OBS_OPTIONAL + OBS_REFERENCE_SIZE)
        out["pose"] = slice(self.pose, self.pose + OBS_POSE_SIZE)
        if self.observe_guide:
            out["guide"] = slice(self.guide, self.guide + OBS_GUIDE_SIZE)
        if self.observe_action_filter:
            out["action_filter"] = slice(self.action_filter, self.action_filter + OBS_FILTER_SIZE)
        if self.observe_time:
            out["time"] = slice(self.time, self.time + OBS_TIME_SIZE)
        if self.observe_target:
            out["target"] = slice(self.target, self.target + OBS_TARGET_SIZE)
        if self.observe_obstacles:
            out["obstacles"] = slice(self.obstacles, self.own_size)
        out["neighbours"] = slice(self.own_size, self.size)
        return out

    def rotate_world(self, obs: np.ndarray, phi: float) -> np.ndarray:
        """The own features of ``obs`` (..., >= own_size) for the situation turned by ``phi``
        [rad] about the centre of a square workspace: the world-frame entries are rotated (the
        end effector's normalised position and the heading of ``pose``, and of the ``target``
        block); the others are unchanged, being in the target's frame (offsets, the neighbour
        blocks), angle differences, rates, distances or the reference action in the body frame.
        Used to run a policy of one bay on the bay that ``phi`` maps onto it (a layout that the
        turn maps onto itself; the caller checks that).

        :param obs: observations, own features first.
        :param phi: the turn [rad].
        :return: (..., own_size) float32.
        :raises ValueError: with ``observe_obstacles`` (its blocks' frame is not turned here).
        """
        if self.observe_obstacles:
            raise ValueError("rotate_world: the obstacle blocks (observe_obstacles) are not turned; observe none")
        out = np.array(obs[..., : self.own_size], dtype=np.float32, copy=True)
        c, s = np.cos(phi), np.sin(phi)
        starts = [self.pose] + ([self.target] if self.observe_target else [])
        for k in starts:  # (x, y) centred in [-1, 1], then (cos, sin) of a heading: both turn by phi
            for j in (k, k + 2):
                a, b = out[..., j].copy(), out[..., j + 1].copy()
                out[..., j], out[..., j + 1] = c * a - s * b, s * a + c * b
        return out

    def structure(self) -> dict[str, int]:
        """Feature name -> number of entries (Gymnasium's ``observation_structure``)."""
        return {k: s.stop - s.start for k, s in self.slices().items()}


def observation_slices(
    n_robots: int,
    observe_reference: bool = True,
    observe_guide: bool = False,
    neighbour_slots: int | None = None,
    *,
    observe_action_filter: bool = False,
    observe_time: bool = False,
    observe_target: bool = False,
    observe_obstacles: int = 0,
) -> dict[str, slice]:
    """Feature name -> slice of one agent's observation (see :class:`ObservationLayout`).

    ``"avoidance"`` holds one entry per family in :data:`~mm_envs.core.layout.FAMILIES` order; the first
    :data:`~mm_envs.core.layout.N_GEOMETRIC` of them are the geometric families. ``"obstacles"`` holds
    ``observe_obstacles`` blocks of :data:`OBS_PER_OBSTACLE` entries (``OB_*`` offsets), nearest first.
    ``"neighbours"`` holds ``neighbour_slots`` (default ``n_robots - 1``) blocks of :data:`OBS_PER_NEIGHBOUR`
    entries.

    :param n_robots: robots of the scenario.
    :param observe_reference: the env option of that name.
    :param observe_guide: the env option of that name.
    :param neighbour_slots: the env option of that name.
    :param observe_action_filter: ``action_filter`` > 0 (its state is observed).
    :param observe_time: the env option of that name.
    :param observe_target: the env option of that name.
    :param observe_obstacles: the env option of that name.
    """
    return ObservationLayout(
        n_robots,
        observe_reference,
        observe_guide,
        neighbour_slots,
        observe_action_filter,
        observe_time,
        observe_target,
        observe_obstacles,
    ).slices()


def _check() -> None:
    # the records are consecutive and complete (a cheap guard against an edited offset)
    assert NORM_SPEED_BOUNDS + 4 == NORM_TARGET_TRIG
    assert NORM_AVOIDANCE_SCALES + N_FAMILIES == NORM_DIAGONAL
    assert PHYS_FAMILY_MIN + N_FAMILIES == PHYS_U_LBCS and PHYS_U_LBCS + 4 == PHYS_L_END == PHYS_SIZE - 1
    assert TC_WEIGHTS + 6 == TC_COST_THRESHOLD and TC_COST_THRESHOLD + N_FAMILIES == TC_STEP_LIMIT
    assert OBS_AVOIDANCE + N_FAMILIES == OBS_OPTIONAL
    assert NB_VELOCITIES + 6 == OBS_PER_NEIGHBOUR
    assert OB_KIND + 1 == OBS_PER_OBSTACLE and OC_KIND + 1 == OBS_PER_OBSTACLE
    assert len(WRAP_HEADING_MODES) == 3


_check()
