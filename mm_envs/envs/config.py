"""Configuration of the parking environments: one frozen dataclass, validated once.

Every environment face (the PettingZoo ``ParallelEnv``, Gymnasium's ``MMParking-v1``
and its vector version) takes the same keyword arguments; they are gathered here into
an :class:`EnvConfig`. Unknown keywords and bad values raise errors that name the
argument and the offending value.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core.integrator import DEFAULT_RTOL
from mm_envs.core.layout import N_FAMILIES
from mm_envs.scenario import Scenario

from . import records as R
from .records import WRAP_HEADING_MODES, ObservationLayout

__all__ = [
    "ACTION_MODES",
    "DEFAULT_ACTION_SCALE",
    "DEFAULT_AVOIDANCE_SCALES",
    "LAYOUT_SPLITS",
    "POLICY",
    "POLICY_OPTIONS",
    "EnvConfig",
    "RewardWeights",
    "physics_records",
    "same_option",
    "task_record",
]

ACTION_MODES = ("acceleration", "residual")
# layout_split: the layout seeds a reset of a layout family draws from (LayoutFamily.split's
# "train" and "test", or every seed)
LAYOUT_SPLITS = ("train", "heldout", "all")
# the metadata key of every EnvConfig field: True for a policy option, one that changes what
# an action means or what a robot observes (a policy runs in the env of its training values)
POLICY = "policy"

# Per-channel acceleration limits: action a in [-1, 1]^4 -> u = scale * a
# (dv/dt [m/s^2], dw1/dt [rad/s^2], dw2/dt [rad/s^2], dw3/dt [rad/s^2]). They cover
# the 99th percentile of |u_LbCS| along Scenario 1's closed loop.
DEFAULT_ACTION_SCALE = (5.0, 10.0, 2.0, 2.0)
FINISHED_AGENTS = ("stay", "leave")
DEFAULT_SPEED_GUARD = 0.2  # residual mode's default speed guard
DEFAULT_SAFETY_KAPPA = 0.5
MAX_NEIGHBOUR_SLOTS = 64  # neighbour_slots: far above any bundled scenario, a guard against typos
MAX_OBSERVED_OBSTACLES = 64  # observe_obstacles: likewise
# integrator_rtol: the default is the core's; the range keeps the error control meaningful (below
# 1e-12 rounding dominates the error estimate, and above 1e-2 a step per interval, the floor of
# 7 evaluations, is reached long before)
INTEGRATOR_RTOL_RANGE = (1e-12, 1e-2)

# Normalisation of the per-family avoidance minima in the observation, tanh(m_f / s_f),
# in the units of each family (FAMILIES order): walls [m], obstacles, bay lines,
# antitargets, moving obstacles [m^2] (0.5 (d^2 - R^2)), singularities [rad, rad^2],
# speeds [(m/s)^2, (rad/s)^2] (0.5 (bound^2 - w^2)).
DEFAULT_AVOIDANCE_SCALES = (2.0, 5.0, 2.0, 2.0, 5.0, 0.5, 0.25)


# the longest episode a configuration may ask for, in control intervals (time_limit / dt)
MAX_STEP_LIMIT = 1_000_000


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward (the formula: docs/environments.md, Rewards).

    :param progress: weight of the decrease of log(progress_offset + L_i) over one step.
    :param parking: bonus on the step an agent reaches the parking posture.
    :param violation: penalty on the step an agent fails (enters an avoidance region,
        or the integrator cannot continue).
    :param effort: weight of the mean squared action (a in [-1, 1]^4).
    :param guide: weight [1/m] of the decrease over one step of the guide distance: the
        end effector's distance to its target around obstacles and bay lines
        (:mod:`mm_envs.envs.guide`). 0 (default) switches it off.
    :param progress_offset: eps > 0 of the progress term log(eps + L_i) (default 1); a
        small eps keeps it informative down to the parking tolerances.
    :param shaping: weight of the discounted potential-based shaping term
        gamma Phi(x_k+1) - Phi(x_k), Phi = -log(1 + L_i / eps) (0 at the target, and 0 after
        the agent's episode terminated); 0 (default) switches it off. See
        docs/environments.md (Rewards).
    :param shaping_gamma: gamma in (0, 1] of the shaping term: the learner's discount (the
        trainers set it from the algorithm's). Required with ``shaping``, refused without.
    """

    progress: float = 1.0
    parking: float = 10.0
    violation: float = 10.0
    effort: float = 0.01
    guide: float = 0.0
    progress_offset: float = 1.0
    # exploration: discounted shaping
    shaping: float = 0.0
    shaping_gamma: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "shaping_gamma" and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ValueError(f"reward_weights.{f.name} must be a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.progress_offset <= 0.0:
            raise ValueError(f"reward_weights.progress_offset must be positive, got {self.progress_offset!r}")
        g = self.shaping_gamma
        if g is not None and not (0.0 < g <= 1.0):
            raise ValueError(f"reward_weights.shaping_gamma must be a discount in (0, 1], got {g!r}")
        if self.shaping != 0.0 and g is None:
            raise ValueError(
                f"reward_weights.shaping={self.shaping} needs reward_weights.shaping_gamma, the learner's discount "
                "(the trainers set it from the algorithm's gamma)"
            )
        if self.shaping == 0.0 and g is not None:
            raise ValueError(
                f"reward_weights.shaping_gamma={g} has no effect with reward_weights.shaping 0; set shaping or "
                "drop shaping_gamma"
            )


@dataclass(frozen=True)
class EnvConfig:
    """Every option of the parking environments, one line each.

    The options that need more than a line (``action_deadband``, ``wrap_heading``,
    ``safety_filter``, ``speed_guard``, ``action_filter``), the observation, the rewards and
    the episode ends are specified in docs/environments.md.

    Every field is marked in its metadata (``POLICY``): a *policy option* changes what an
    action means or what a robot observes (action mode, scale, dead band, ``dt``,
    ``substeps``, the filters, the observation's optional features, ``neighbour_slots``,
    ``avoidance_scales``, ``wrap_heading``); a policy is evaluated with the values it was
    trained with (:meth:`policy_contract`). The others (scenario, time limit, tolerances,
    rewards, episode rules, rendering) are the task's.

    :param scenario: bundled scenario name, path to a TOML file, or a ``Scenario``; or a layout
        family (a bundled family's name, ``"layouts1"``, ``"layouts2"``, ``"layouts4"``, or the
        path of a family file with a ``[generate]`` table): a new layout at every reset
        (``layout_split``).
    :param action_mode: ``"acceleration"`` (u = scale * a, held over the control
        interval) or ``"residual"`` (u(t) = u_LbCS(x(t)) + scale * a).
    :param action_scale: per-channel acceleration limits (4,) [m/s^2, rad/s^2 x 3].
    :param action_deadband: d in [0, 1): every |a| <= d acts as exactly 0 (in residual
        mode: exactly the LbCS), +-1 stay the limits; 0 (default): off. See
        docs/environments.md.
    :param dt: control interval [s].
    :param time_limit: episode truncation time [s].
    :param max_episode_steps: optional step limit; truncation happens at the earlier of
        this and ``time_limit / dt`` steps.
    :param position_tolerance: parking: end-effector distance to its target [m].
    :param angle_tolerance: parking: each of th1, th2, th3 to its prescribed value [rad].
    :param speed_tolerance: parking: |v| [m/s] and each |w1|, |w2|, |w3| [rad/s].
    :param freeze_parked: a parked agent stays in place as a static obstacle (its
        velocities set to 0). ``False`` keeps it under the LbCS with zero residual
        (residual mode only), which is how :func:`mm_envs.simulate` runs.
    :param end_on_failure: an agent that fails (enters an avoidance region) ends the
        episode for all agents; otherwise only that agent stops (and stays as a static
        obstacle).
    :param random_start: draw starts from the scenario's ``[random_start]`` table;
        ``None`` (default) does so iff the scenario has one.
    :param observe_reference: add the normalised reference action u_LbCS / scale
        (clipped to [-1, 1]) to each observation.
    :param wrap_heading: which representative of the platform heading th1 the state
        carries: ``"off"`` (default, the paper's), ``"start"`` (shifted by 2 pi k into
        [p3 - pi, p3 + pi) at every reset) or ``"always"`` (also after every control
        interval). See docs/environments.md.
    :param observe_guide: add the three ``guide`` features (the guide distance G_i and
        its descent direction, :mod:`mm_envs.envs.guide`) to each agent's observation.
    :param neighbour_slots: K, the number of neighbour blocks in each agent's observation:
        the K nearest other robots, then empty blocks (all zeros, ``present`` 0) when
        there are fewer, so that one policy sees the same observation size D = 27 + 14 K
        on any robot count. ``None`` (default): n - 1, every other robot.
    :param safety_margin: ``info["cost"]`` is 1 while any normalised avoidance value of
        the agent, tanh(m_f / s_f), is below this number.
    :param avoidance_scales: the s_f of the observation's avoidance features (7,).
    :param substeps: Simpson panels per control interval for the end-effector position
        in acceleration mode (angles and rates are integrated exactly).
    :param reward_weights: :class:`RewardWeights` or a dict of its fields.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param safety_filter: residual mode only: the Lyapunov safety filter
        (:func:`mm_envs.core.filters.safety_filter`) restricts the residual so that L
        cannot increase. See docs/environments.md.
    :param safety_kappa: kappa in [0, 1) of the safety filter.
    :param safety_epsilon: below |h w| = safety_epsilon the filtered residual is scaled
        down linearly (the filter's continuity at w = 0). Default 1: a smaller value keeps
        more authority at low speeds but makes the filtered residual vary on a time scale
        of eps / |h u|, and the integrator's step with it (0.01 costs four times the
        evaluations per interval of 1 under random residuals).
    :param speed_guard: residual mode only: g in [0, 1]; with g > 0 residual components
        pushing a rate towards its bound fade out once |w| > sqrt(1 - g) b
        (:func:`mm_envs.core.filters.speed_guard`); 0: off. None (default): 0.2 in residual
        mode, so that random residuals explore instead of ending at a speed bound within
        the first interval (a zero residual is the LbCS exactly either way), 0 in
        acceleration mode. See docs/environments.md.
    :param finished_agents: what a PettingZoo agent whose robot has parked or stopped
        does until the episode ends. ``"stay"`` (default): it stays in ``env.agents``
        with its observation frozen, reward 0 and its action ignored, and every agent's
        episode ends on the same step (the fixed agent set that SuperSuit, TorchRL,
        BenchMARL and RLlib expect). ``"leave"``: it leaves ``env.agents`` on the step it
        finishes. See docs/environments.md.
    :param violation_names: add ``info["violation_name"]`` (the family name, ``""`` for
        none) beside the numeric ``info["violation_family"]`` code.
    :param action_filter: tau >= 0 [s], the time constant of a first-order low-pass filter
        on each clipped action channel, before the dead band (exact for an action held over
        the interval: y_k = y_(k-1) + (1 - exp(-dt / tau)) (a_k - y_(k-1)), y = 0 at every
        reset); the filter state y is observed (the ``action_filter`` block). 0 (default):
        off. See docs/environments.md.
    :param observe_time: add the ``time`` entry, 2 (remaining steps) / ``step_limit`` - 1
        (1 at a reset, -1 on the last step), to each agent's observation.
    :param observe_target: add the ``target`` block, the agent's own target (bay) in the
        workspace frame (2 p1 / width - 1, 2 p2 / height - 1, cos p3, sin p3).
    :param observe_obstacles: K_o in [0, 64]: add the ``obstacles`` blocks, the K_o
        nearest of the workspace walls, the fixed discs and every bay line (clearance,
        direction, kind), nearest first; 0 (default): none. See docs/environments.md.
    :param robots: the robots of the scenario that take part, by index and/or name
        (``(0, 2)``, ``("mm2",)``; one int or str is one robot); ``None`` (default): all.
        The env runs :meth:`Scenario.subset(robots) <mm_envs.scenario.Scenario.subset>`,
        robots in the scenario's order (agent ``mm_k`` is the k-th robot kept). See
        docs/environments.md, Robot subsets and robot dropout.
    :param robot_dropout: p in [0, 1], a training option: at every reset each robot is
        absent from the episode with probability p (drawn from the reset's generator, at
        least one present); an absent robot is no obstacle, no neighbour and not an
        agent of the episode (``info["present"]``). 0 (default): off. The benchmark
        refuses it. See docs/environments.md.
    :param integrator_rtol: residual mode only: the relative tolerance of the adaptive
        DP5(4) integrator, in [1e-12, 1e-2]; default 1e-7 (the core's, as
        :func:`mm_envs.simulate`). A relaxed value (the training presets' 1e-4) costs a
        third of the right-hand-side evaluations per interval; it is not a policy option,
        so the benchmark and validation run at the default whatever a policy was trained
        with. The absolute tolerance stays at the core's 1e-9: the state's components are
        of order 0.01-10, so the relative term sets the error scale (relaxing atol with
        rtol changes the evaluations per interval by under 5%), and a fixed atol keeps the
        rates of a robot settling on its target, near 0, as tightly controlled as at the
        default. See docs/environments.md.
    :param layout_split: with a layout family as ``scenario``, which layout seeds a reset
        draws (from the reset's generator; :meth:`mm_envs.LayoutFamily.split`): ``"train"``
        (default: the training layouts only, so that a training env never sees a held-out
        layout), ``"heldout"`` (the held-out ones only: the benchmark's) or ``"all"``. A
        reset's ``options["layout_seed"]`` outside the split is refused. Without a family it
        has no effect. See docs/scenarios.md, Layout families in an environment.
    :param approach_waypoint: d > 0 [m]: stage each robot's LbCS, first to a waypoint in
        front of its bay's mouth (the target's angles, the platform centre d before the
        mouth along p3), then to its target once the end effector is within 0.5 m of the
        waypoint's (a robot that starts inside its bay starts with its target). A sequence
        of distances, such as ``(6.0, 4.5, 3.0)``: each robot takes the first whose
        waypoint lies in D(L), so each bay gets the longest approach its surroundings
        allow. It changes the reference controller, so what a residual action means: a
        policy option. L_i (``info["lyapunov"]``, the progress reward) is that of the
        current goal; the interval of a switch counts its progress under the goal it began
        with. Every robot's bay needs two lines, and each robot needs a waypoint posture in
        D(L). None (default): the paper's LbCS. See docs/model.md, section 5.
    :param approach_route: with ``approach_waypoint``, lead a robot whose straight leg to its
        waypoint passes within 1 m of a bay line (from behind a bay wall) along via-points
        round the obstacles and past the bay lines' ends first, each the goal until its end
        effector is within 1 m of it; a routed robot stalled within 2 m of its via-point or
        waypoint has reached it. A policy option, as ``approach_waypoint`` is. False
        (default): the straight leg. A layout family whose settings allow more than 40
        via-points (8 per obstacle, 4 per bay line) is refused. See docs/model.md, section 5.
    """

    scenario: Any = field(default="scenario1", metadata={POLICY: False})
    action_mode: str = field(default="acceleration", metadata={POLICY: True})
    action_scale: tuple[float, float, float, float] = field(default=DEFAULT_ACTION_SCALE, metadata={POLICY: True})
    action_deadband: float = field(default=0.0, metadata={POLICY: True})
    dt: float = field(default=0.05, metadata={POLICY: True})
    time_limit: float = field(default=60.0, metadata={POLICY: False})
    max_episode_steps: int | None = field(default=None, metadata={POLICY: False})
    position_tolerance: float = field(default=0.1, metadata={POLICY: False})
    angle_tolerance: float = field(default=0.1, metadata={POLICY: False})
    speed_tolerance: float = field(default=0.1, metadata={POLICY: False})
    freeze_parked: bool = field(default=True, metadata={POLICY: False})
    end_on_failure: bool = field(default=True, metadata={POLICY: False})
    random_start: bool | None = field(default=None, metadata={POLICY: False})
    observe_reference: bool = field(default=True, metadata={POLICY: True})
    observe_guide: bool = field(default=False, metadata={POLICY: True})
    wrap_heading: str = field(default="off", metadata={POLICY: True})
    neighbour_slots: int | None = field(default=None, metadata={POLICY: True})
    safety_margin: float = field(default=0.1, metadata={POLICY: False})
    avoidance_scales: tuple[float, ...] = field(default=DEFAULT_AVOIDANCE_SCALES, metadata={POLICY: True})
    substeps: int = field(default=1, metadata={POLICY: True})
    reward_weights: RewardWeights = field(default_factory=RewardWeights, metadata={POLICY: False})
    render_mode: str | None = field(default=None, metadata={POLICY: False})
    safety_filter: bool = field(default=False, metadata={POLICY: True})
    safety_kappa: float = field(default=DEFAULT_SAFETY_KAPPA, metadata={POLICY: True})
    safety_epsilon: float = field(default=1.0, metadata={POLICY: True})
    speed_guard: float | None = field(default=None, metadata={POLICY: True})
    finished_agents: str = field(default="stay", metadata={POLICY: False})
    violation_names: bool = field(default=False, metadata={POLICY: False})
    # exploration (docs/environments.md, action_filter)
    action_filter: float = field(default=0.0, metadata={POLICY: True})
    # the opt-in observation blocks (docs/environments.md, Observation)
    observe_time: bool = field(default=False, metadata={POLICY: True})
    observe_target: bool = field(default=False, metadata={POLICY: True})
    observe_obstacles: int = field(default=0, metadata={POLICY: True})
    # robot subsets and dropout: which robots take part is the task's (as the scenario is),
    # not what an action means or what a robot observes (an absent neighbour is an empty block)
    robots: tuple[int | str, ...] | None = field(default=None, metadata={POLICY: False})
    robot_dropout: float = field(default=0.0, metadata={POLICY: False})
    integrator_rtol: float = field(default=DEFAULT_RTOL, metadata={POLICY: False})
    # layout families (docs/scenarios.md, Layout families in an environment)
    layout_split: str = field(default="train", metadata={POLICY: False})
    # the staged approach (docs/model.md, section 5): it changes the reference controller
    approach_waypoint: float | tuple[float, ...] | None = field(default=None, metadata={POLICY: True})
    approach_route: bool = field(default=False, metadata={POLICY: True})

    def __post_init__(self) -> None:
        sc = self.scenario
        if not isinstance(sc, (str, Path, Scenario)):
            raise TypeError(f"scenario must be a bundled name, a path to a TOML file or a Scenario, got {sc!r}")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        object.__setattr__(self, "action_scale", _positive_vector("action_scale", self.action_scale, 4))
        object.__setattr__(self, "avoidance_scales", _positive_vector("avoidance_scales", self.avoidance_scales, 7))
        for name in ("dt", "time_limit", "position_tolerance", "angle_tolerance", "speed_tolerance", "safety_epsilon"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if self.time_limit < self.dt:
            raise ValueError(f"time_limit ({self.time_limit} s) must be at least one control interval dt ({self.dt} s)")
        steps = self.time_limit / self.dt
        if self.max_episode_steps is None and steps > MAX_STEP_LIMIT:
            # bounded as simulate() bounds its samples: an episode of 6e10 steps is a typo, not a run
            raise ValueError(
                f"time_limit / dt = {self.time_limit:g} / {self.dt:g} gives {steps:.3g} control intervals per episode; "
                f"at most {MAX_STEP_LIMIT:,} (raise dt, shorten time_limit or set max_episode_steps)"
            )
        if self.max_episode_steps is not None:
            m = self.max_episode_steps
            if not _is_integer(m) or m < 1:
                raise ValueError(f"max_episode_steps must be a positive integer or None, got {m!r}")
            object.__setattr__(self, "max_episode_steps", int(m))
        for name in (
            "freeze_parked",
            "end_on_failure",
            "observe_reference",
            "observe_guide",
            "safety_filter",
            "violation_names",
            "approach_route",
        ):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {v!r}")
            object.__setattr__(self, name, bool(v))
        if self.random_start is not None:
            if not isinstance(self.random_start, (bool, np.bool_)):
                raise TypeError(f"random_start must be True, False or None, got {self.random_start!r}")
            object.__setattr__(self, "random_start", bool(self.random_start))
        if not self.freeze_parked and self.action_mode != "residual":
            raise ValueError(
                "freeze_parked=False needs action_mode='residual': in acceleration mode a parked agent that no "
                "longer acts would coast at its last velocity"
            )
        if self.safety_filter and self.action_mode != "residual":
            raise ValueError(
                "safety_filter=True needs action_mode='residual' (it filters the residual added to u_LbCS)"
            )
        if self.finished_agents not in FINISHED_AGENTS:
            raise ValueError(f"finished_agents must be one of {FINISHED_AGENTS}, got {self.finished_agents!r}")
        if self.wrap_heading not in WRAP_HEADING_MODES:
            raise ValueError(f"wrap_heading must be one of {WRAP_HEADING_MODES}, got {self.wrap_heading!r}")
        d = self.action_deadband
        if isinstance(d, bool) or not isinstance(d, numbers.Real) or not (0.0 <= d < 1.0):
            raise ValueError(f"action_deadband must be a number in [0, 1), got {d!r}")
        object.__setattr__(self, "action_deadband", float(d))
        g = self.speed_guard
        if g is None:
            g = DEFAULT_SPEED_GUARD if self.action_mode == "residual" else 0.0
        if isinstance(g, bool) or not isinstance(g, numbers.Real) or not (0.0 <= g <= 1.0):
            raise ValueError(f"speed_guard must be a number in [0, 1], got {g!r}")
        object.__setattr__(self, "speed_guard", float(g))
        if self.speed_guard > 0.0 and self.action_mode != "residual":
            raise ValueError(
                f"speed_guard={self.speed_guard} needs action_mode='residual' (it guards the residual added to u_LbCS)"
            )
        k = self.safety_kappa
        if isinstance(k, bool) or not isinstance(k, numbers.Real) or not (0.0 <= k < 1.0):
            raise ValueError(f"safety_kappa must be a number in [0, 1), got {k!r}")
        object.__setattr__(self, "safety_kappa", float(k))
        if not self.safety_filter and self.safety_kappa != DEFAULT_SAFETY_KAPPA:
            raise ValueError(
                f"safety_kappa={self.safety_kappa} has no effect without safety_filter=True "
                "(it is the kappa of the safety filter); pass safety_filter=True or drop safety_kappa"
            )
        m = self.safety_margin
        if isinstance(m, bool) or not isinstance(m, numbers.Real) or not (0.0 <= m < 1.0):
            raise ValueError(f"safety_margin must be a number in [0, 1) (normalised avoidance value), got {m!r}")
        object.__setattr__(self, "safety_margin", float(m))
        s = self.substeps
        if not _is_integer(s) or not (1 <= s <= 1000):
            raise ValueError(f"substeps must be an integer in [1, 1000], got {s!r}")
        object.__setattr__(self, "substeps", int(s))
        rw = self.reward_weights
        if isinstance(rw, dict):
            unknown = set(rw) - {f.name for f in fields(RewardWeights)}
            if unknown:
                raise TypeError(
                    f"reward_weights: unknown key(s) {sorted(unknown)}; known: {[f.name for f in fields(RewardWeights)]}"
                )
            object.__setattr__(self, "reward_weights", RewardWeights(**rw))
        elif not isinstance(rw, RewardWeights):
            raise TypeError(f"reward_weights must be a RewardWeights or a dict, got {rw!r}")
        k = self.neighbour_slots
        if k is not None:
            if not _is_integer(k) or not (0 <= k <= MAX_NEIGHBOUR_SLOTS):
                raise ValueError(f"neighbour_slots must be None or an integer in [0, {MAX_NEIGHBOUR_SLOTS}], got {k!r}")
            object.__setattr__(self, "neighbour_slots", int(k))
        if self.render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {self.render_mode!r}")
        # exploration
        tau = self.action_filter
        if isinstance(tau, bool) or not isinstance(tau, numbers.Real) or not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(f"action_filter must be a time constant [s], a finite number >= 0 (0: off), got {tau!r}")
        object.__setattr__(self, "action_filter", float(tau))
        for name in ("observe_time", "observe_target"):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {v!r}")
            object.__setattr__(self, name, bool(v))
        k = self.observe_obstacles
        if not _is_integer(k) or not (0 <= k <= MAX_OBSERVED_OBSTACLES):
            raise ValueError(f"observe_obstacles must be an integer in [0, {MAX_OBSERVED_OBSTACLES}], got {k!r}")
        object.__setattr__(self, "observe_obstacles", int(k))
        # robot subsets and dropout (the names and indices are checked against the scenario
        # by Scenario.subset when the task loads it)
        r = self.robots
        if r is not None:
            if isinstance(r, (str, numbers.Integral)) and not isinstance(r, (bool, np.bool_)):
                r = (r,)
            if not isinstance(r, (tuple, list)) or not r:
                raise ValueError(
                    f"robots must be None or a non-empty sequence of robot indices and/or names, got {self.robots!r}"
                )
            for k, v in enumerate(r):
                if not (isinstance(v, str) or _is_integer(v)):
                    raise ValueError(f"robots[{k}] must be a robot index (int) or name (str), got {v!r}")
            object.__setattr__(self, "robots", tuple(v if isinstance(v, str) else int(v) for v in r))
        p = self.robot_dropout
        if isinstance(p, bool) or not isinstance(p, numbers.Real) or not (0.0 <= p <= 1.0):
            raise ValueError(f"robot_dropout must be a number in [0, 1], got {p!r}")
        object.__setattr__(self, "robot_dropout", float(p))
        r = self.integrator_rtol
        lo, hi = INTEGRATOR_RTOL_RANGE
        if isinstance(r, bool) or not isinstance(r, numbers.Real) or not (lo <= r <= hi):  # also NaN
            raise ValueError(f"integrator_rtol must be a number in [{lo:g}, {hi:g}], got {r!r}")
        object.__setattr__(self, "integrator_rtol", float(r))
        if self.layout_split not in LAYOUT_SPLITS:
            raise ValueError(f"layout_split must be one of {LAYOUT_SPLITS}, got {self.layout_split!r}")
        if self.approach_waypoint is not None:
            object.__setattr__(self, "approach_waypoint", _distances("approach_waypoint", self.approach_waypoint))
        if self.approach_route and self.approach_waypoint is None:
            raise ValueError("approach_route=True routes the leg to a waypoint: set approach_waypoint too")
        if self.integrator_rtol != DEFAULT_RTOL and self.action_mode != "residual":
            raise ValueError(
                f"integrator_rtol={self.integrator_rtol:g} needs action_mode='residual': acceleration mode has "
                "no adaptive integrator (its angles and rates are exact, the end effector Simpson's rule over "
                "substeps); drop integrator_rtol"
            )

    def policy_contract(self) -> dict[str, Any]:
        """The policy options (:data:`POLICY_OPTIONS`) as resolved here, JSON-ready (tuples
        as lists): what a checkpoint records so that it is evaluated in the env it was
        trained in."""
        contract = {}
        for k in POLICY_OPTIONS:
            v = getattr(self, k)
            contract[k] = list(v) if isinstance(v, tuple) else v
        return contract

    @property
    def step_limit(self) -> int:
        """Number of control intervals after which an episode is truncated."""
        steps = self.time_limit / self.dt + 1e-9
        if self.max_episode_steps is not None and steps >= self.max_episode_steps:
            return self.max_episode_steps  # (time_limit / dt may be too large for an int)
        return max(1, int(math.floor(steps)))

    def observation_layout(self, n_robots: int) -> ObservationLayout:
        """Where each feature sits in an agent's observation, for ``n_robots`` robots."""
        return ObservationLayout(
            n_robots,
            self.observe_reference,
            self.observe_guide,
            self.neighbour_slots,
            observe_action_filter=self.action_filter > 0.0,
            observe_time=self.observe_time,
            observe_target=self.observe_target,
            observe_obstacles=self.observe_obstacles,
        )

    @classmethod
    def from_kwargs(cls, where: str, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments; an unknown keyword is a ``TypeError`` naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            # Python's own wording (tools such as TorchRL probe keywords by it), then the known ones
            raise TypeError(
                f"{where}() got an unexpected keyword argument {unknown[0]!r}"
                + (f" (and {unknown[1:]})" if len(unknown) > 1 else "")
                + f"; known: {sorted(known)}"
            )
        return cls(**kwargs)


# the fields marked as policy options, in field order
POLICY_OPTIONS = tuple(f.name for f in fields(EnvConfig) if f.metadata[POLICY])


def same_option(a: Any, b: Any) -> bool:
    """Two values of an option are the same (a tuple and a list of equal entries are: JSON
    reads tuples back as lists).

    :param a: one value.
    :param b: the other.
    """
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same_option(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _is_integer(v: Any) -> bool:
    """An int or a numpy integer, not a bool."""
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def _positive(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    return float(v)


def _distances(name: str, v: Any) -> float | tuple[float, ...]:
    """A positive number, or a non-empty sequence of them (a tuple)."""
    if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
        return _positive(name, v)
    vals = tuple(v)
    if not vals:
        raise ValueError(f"{name} must be a positive number or a non-empty sequence of them, got {v!r}")
    return _positive_vector(name, vals, len(vals))


def _positive_vector(name: str, v: Any, size: int) -> tuple[float, ...]:
    try:
        vals = tuple(v)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of {size} positive numbers, got {v!r}") from None
    if len(vals) != size:
        raise ValueError(f"{name} must have {size} entries, got {len(vals)}: {v!r}")
    return tuple(_positive(f"{name}[{k}]", x) for k, x in enumerate(vals))


def physics_records(config: EnvConfig, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The ``cfg`` and ``norm`` records (:mod:`mm_envs.envs.records`) of the env kernels."""
    cfg = np.empty(R.CFG_SIZE)
    cfg[R.CFG_DT] = config.dt
    cfg[R.CFG_SUBSTEPS] = config.substeps
    if config.action_mode == "acceleration":
        cfg[R.CFG_MODE] = R.PHYSICS_ACCELERATION
    else:
        cfg[R.CFG_MODE] = R.PHYSICS_FILTERED if config.safety_filter else R.PHYSICS_RESIDUAL
    cfg[R.CFG_POSITION_TOL] = config.position_tolerance
    cfg[R.CFG_ANGLE_TOL] = config.angle_tolerance
    cfg[R.CFG_SPEED_TOL] = config.speed_tolerance
    cfg[R.CFG_FREEZE_PARKED] = 1.0 if config.freeze_parked else 0.0
    cfg[R.CFG_OBSERVE_REFERENCE] = 1.0 if config.observe_reference else 0.0
    layout = config.observation_layout(scenario.n_robots)
    # the own blocks the task kernel writes after the pose: guide, action filter, time
    cfg[R.CFG_TASK_SLOTS] = float(layout.target - layout.guide)
    cfg[R.CFG_WRAP_HEADING] = float(WRAP_HEADING_MODES.index(config.wrap_heading))
    cfg[R.CFG_NEIGHBOUR_SLOTS] = float(layout.neighbour_blocks)
    cfg[R.CFG_OBSERVE_TARGET] = 1.0 if config.observe_target else 0.0
    cfg[R.CFG_OBSERVE_OBSTACLES] = float(config.observe_obstacles)
    cfg[R.CFG_APPROACH] = 0.0 if config.approach_waypoint is None else 1.0
    n = scenario.n_robots
    W, H = scenario.workspace.width, scenario.workspace.height
    # the robot of each bay line, in P_SEGMENTS order (Scenario.segments); -1: a line of no robot
    owners = [float(i) for i, r in enumerate(scenario.robots) for _ in r.bay] + [-1.0] * len(scenario.extra_bay_lines)
    norm = np.empty(R.NORM_TARGET_TRIG + R.NORM_PER_ROBOT * n + len(owners))
    norm[R.NORM_ACTION_SCALE : R.NORM_ACTION_SCALE + 4] = config.action_scale
    norm[R.NORM_AVOIDANCE_SCALES : R.NORM_AVOIDANCE_SCALES + N_FAMILIES] = config.avoidance_scales
    norm[R.NORM_DIAGONAL] = float(np.hypot(W, H))
    norm[R.NORM_WIDTH] = W
    norm[R.NORM_HEIGHT] = H
    norm[R.NORM_SPEED_BOUNDS : R.NORM_SPEED_BOUNDS + 4] = scenario.robot.speed_bounds
    tgt = scenario.target_state()[:, 2:5]
    # cos p3, sin p3, cos p4, sin p4, cos p5, sin p5 of each robot
    trig = R.NORM_TARGET_TRIG + R.NORM_PER_ROBOT * n
    norm[R.NORM_TARGET_TRIG : trig] = np.stack([np.cos(tgt), np.sin(tgt)], axis=-1).reshape(n * R.NORM_PER_ROBOT)
    norm[trig:] = owners
    return cfg, norm


def task_record(config: EnvConfig, n_robots: int) -> np.ndarray:
    """The ``tconst`` record (:mod:`mm_envs.envs.records`) of the task kernel."""
    rw = config.reward_weights
    t = np.empty(R.TC_SIZE)
    t[R.TC_ACTION_SCALE : R.TC_ACTION_SCALE + 4] = config.action_scale
    w = t[R.TC_WEIGHTS : R.TC_WEIGHTS + 6]
    w[R.W_PROGRESS] = rw.progress
    w[R.W_PARKING] = rw.parking
    w[R.W_VIOLATION] = rw.violation
    w[R.W_EFFORT] = rw.effort
    w[R.W_GUIDE] = rw.guide
    w[R.W_PROGRESS_OFFSET] = rw.progress_offset
    # raw family values m_f below which tanh(m_f / s_f) < safety_margin
    t[R.TC_COST_THRESHOLD : R.TC_COST_THRESHOLD + N_FAMILIES] = np.asarray(
        config.avoidance_scales, dtype=np.float64
    ) * math.atanh(config.safety_margin)
    t[R.TC_STEP_LIMIT] = config.step_limit
    t[R.TC_END_ON_FAILURE] = float(config.end_on_failure)
    t[R.TC_RESIDUAL] = float(config.action_mode == "residual")
    t[R.TC_DEADBAND] = config.action_deadband
    t[R.TC_OBSERVE_GUIDE] = float(config.observe_guide)
    t[R.TC_GUIDE_OFFSET] = float(config.observation_layout(n_robots).guide)
    # the action filter's coefficient alpha = 1 - exp(-dt / tau) (1: off) and its state's observation index
    tau = config.action_filter
    t[R.TC_FILTER_ALPHA] = 1.0 if tau == 0.0 else -math.expm1(-config.dt / tau)
    layout = config.observation_layout(n_robots)
    # -1: no block (a tau far below dt gives alpha = 1.0 exactly, and its block is still written)
    t[R.TC_FILTER_OFFSET] = float(layout.action_filter if layout.observe_action_filter else -1)
    # discounted shaping: weight and gamma (gamma unused with weight 0)
    t[R.TC_SHAPING] = rw.shaping
    t[R.TC_SHAPING + 1] = 1.0 if rw.shaping_gamma is None else rw.shaping_gamma
    t[R.TC_OBSERVE_TIME] = float(config.observe_time)
    t[R.TC_TIME_OFFSET] = float(layout.time)
    return t
