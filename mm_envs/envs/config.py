"""Configuration of the parking environments: one frozen dataclass, validated once.

Every environment face (the PettingZoo ``ParallelEnv``, Gymnasium's ``MMParking-v0``
and its vector version) takes the same keyword arguments; they are gathered here into
an :class:`EnvConfig`. Unknown keywords and bad values raise errors that name the
argument and the offending value.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

__all__ = ["ACTION_MODES", "DEFAULT_ACTION_SCALE", "DEFAULT_AVOIDANCE_SCALES", "EnvConfig", "RewardWeights"]

ACTION_MODES = ("acceleration", "residual")

# Per-channel acceleration limits: action a in [-1, 1]^4 -> u = scale * a
# (dv/dt [m/s^2], dw1/dt [rad/s^2], dw2/dt [rad/s^2], dw3/dt [rad/s^2]). They cover
# the 99th percentile of |u_LbCS| along Scenario 1's closed loop.
DEFAULT_ACTION_SCALE = (5.0, 10.0, 2.0, 2.0)
WRAP_HEADING_MODES = ("off", "start", "always")

# Normalisation of the per-family avoidance minima in the observation, tanh(m_f / s_f),
# in the units of each family (FAMILIES order): walls [m], obstacles, bay lines,
# antitargets, moving obstacles [m^2] (0.5 (d^2 - R^2)), singularities [rad, rad^2],
# speeds [(m/s)^2, (rad/s)^2] (0.5 (bound^2 - w^2)).
DEFAULT_AVOIDANCE_SCALES = (2.0, 5.0, 2.0, 2.0, 5.0, 0.5, 0.25)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward (see :mod:`mm_envs.envs.rewards` for the formula).

    :param progress: weight of the decrease of log(progress_offset + L_i) over one step.
    :param parking: bonus on the step an agent reaches the parking posture.
    :param violation: penalty on the step an agent enters an avoidance region.
    :param effort: weight of the mean squared action (a in [-1, 1]^4).
    :param guide: weight [1/m] of the decrease over one step of the guide distance: the
        end effector's distance to its target around obstacles and bay lines
        (:mod:`mm_envs.envs.guide`). 0 (default) switches it off.
    :param progress_offset: eps > 0 of the progress term log(eps + L_i) (default 1). A
        small eps (e.g. 0.01) keeps the progress term informative down to the parking
        tolerances, where L_i is of order 0.01.
    """

    progress: float = 1.0
    parking: float = 10.0
    violation: float = 10.0
    effort: float = 0.01
    guide: float = 0.0
    progress_offset: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ValueError(f"reward_weights.{f.name} must be a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if self.progress_offset <= 0.0:
            raise ValueError(f"reward_weights.progress_offset must be positive, got {self.progress_offset!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Every option of the parking environments.

    :param scenario: bundled scenario name, path to a TOML file, or a ``Scenario``.
    :param action_mode: ``"acceleration"`` (u = scale * a, held over the control
        interval) or ``"residual"`` (u(t) = u_LbCS(x(t)) + scale * a).
    :param action_scale: per-channel acceleration limits (4,) [m/s^2, rad/s^2 x 3].
    :param action_deadband: d in [0, 1): each action channel is mapped
        a -> sign(a) max(|a| - d, 0) / (1 - d) before scaling, so a policy can command
        exactly zero (in residual mode: exactly the LbCS) over a band of outputs; 0
        (default) leaves actions unchanged.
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
    :param end_on_failure: an agent entering an avoidance region ends the episode for
        all agents; otherwise only that agent stops (and stays as a static obstacle).
    :param random_start: draw starts from the scenario's ``[random_start]`` table;
        ``None`` (default) does so iff the scenario has one.
    :param observe_reference: add the normalised reference action u_LbCS / scale
        (clipped to [-1, 1]) to each observation.
    :param wrap_heading: which representative of the platform heading th1 (an angle) the
        state carries. L of (3.12) penalises (th1 - p3)^2 unwrapped (in F_i, (3.10)), so
        from a heading more than pi from p3 the LbCS turns the platform the long way round,
        and parking (which checks the wrapped angle) then needs the turn undone (about 13%
        of random1's starts start so; more wind up on the way). ``"off"`` (default): the
        paper's, th1 as given and integrated. ``"start"``: at every reset th1 is shifted by
        a multiple of 2 pi into [p3 - pi, p3 + pi) (the same pose), then integrated as
        usual: every episode runs the LbCS exactly, with the target heading's
        representative nearest the start. ``"always"``: also after every control interval
        a robot whose |th1 - p3| > pi is shifted back into that range. Only F_i's term
        rho_i1 (th1 - p3)^2 / 2 changes, and it drops, so L only jumps down: along an
        episode L is still non-increasing under the LbCS (dL/dt = -sum delta w^2 between
        shifts), but after a shift zero residual is the LbCS of the heading error modulo
        2 pi, sampled every interval, no longer (3.11) of the unwrapped state. The
        observation does not change (it sees angles through sin and cos), except through
        the reference action.
    :param observe_guide: add three guide features to each agent's own observation
        (after the absolute pose, before the neighbour blocks): tanh(G_i / diagonal) and
        the unit direction of -grad G_i in the target frame, G_i the end effector's
        shortest-path distance to its target around obstacles, bay lines and walls
        (:mod:`mm_envs.envs.guide`); the direction is (0, 0) where the gradient vanishes.
    :param safety_margin: ``info["cost"]`` is 1 while any normalised avoidance value of
        the agent, tanh(m_f / s_f), is below this number.
    :param avoidance_scales: the s_f of the observation's avoidance features (7,).
    :param substeps: Simpson panels per control interval for the end-effector position
        in acceleration mode (angles and rates are integrated exactly).
    :param reward_weights: :class:`RewardWeights` or a dict of its fields.
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :param safety_filter: residual mode only: project each robot's residual r, at every
        integrator stage, onto the half-space sum_v h_v r_v w_v <= kappa sum_v delta_v w_v^2
        (the Lyapunov safety filter, :func:`mm_envs.lyapunov.safety_filter`), so that
        dL/dt <= -(1 - kappa) sum delta w^2 <= 0 whatever the policy does.
    :param safety_kappa: kappa in [0, 1) of the safety filter.
    :param speed_guard: residual mode only: g in [0, 1]. With g > 0, at every integrator
        stage each residual component that pushes a rate (v, w1, w2, w3) towards its
        bound fades out once |w| > sqrt(1 - g) b and is 0 near the bound
        (:func:`mm_envs.lyapunov.speed_guard`): no residual can carry a rate across its
        bound, while the residual stays free elsewhere (L may increase). 0 (default): off.
    """

    scenario: Any = "scenario1"
    action_mode: str = "acceleration"
    action_scale: tuple[float, float, float, float] = DEFAULT_ACTION_SCALE
    action_deadband: float = 0.0
    dt: float = 0.05
    time_limit: float = 60.0
    max_episode_steps: int | None = None
    position_tolerance: float = 0.1
    angle_tolerance: float = 0.1
    speed_tolerance: float = 0.1
    freeze_parked: bool = True
    end_on_failure: bool = True
    random_start: bool | None = None
    observe_reference: bool = True
    observe_guide: bool = False
    wrap_heading: str = "off"
    safety_margin: float = 0.1
    avoidance_scales: tuple[float, ...] = DEFAULT_AVOIDANCE_SCALES
    substeps: int = 1
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    render_mode: str | None = None
    safety_filter: bool = False
    safety_kappa: float = 0.5
    speed_guard: float = 0.0

    def __post_init__(self) -> None:
        from mm_envs.scenario import Scenario

        sc = self.scenario
        if not isinstance(sc, (str, Path, Scenario)):
            raise TypeError(f"scenario must be a bundled name, a path to a TOML file or a Scenario, got {sc!r}")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        object.__setattr__(self, "action_scale", _positive_vector("action_scale", self.action_scale, 4))
        object.__setattr__(self, "avoidance_scales", _positive_vector("avoidance_scales", self.avoidance_scales, 7))
        for name in ("dt", "time_limit", "position_tolerance", "angle_tolerance", "speed_tolerance"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if self.time_limit < self.dt:
            raise ValueError(f"time_limit ({self.time_limit} s) must be at least one control interval dt ({self.dt} s)")
        if self.max_episode_steps is not None:
            m = self.max_episode_steps
            if isinstance(m, bool) or not isinstance(m, int) or m < 1:
                raise ValueError(f"max_episode_steps must be a positive integer or None, got {m!r}")
        for name in (
            "freeze_parked",
            "end_on_failure",
            "observe_reference",
            "observe_guide",
            "safety_filter",
        ):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.random_start is not None and not isinstance(self.random_start, bool):
            raise TypeError(f"random_start must be True, False or None, got {self.random_start!r}")
        if not self.freeze_parked and self.action_mode != "residual":
            raise ValueError(
                "freeze_parked=False needs action_mode='residual': in acceleration mode a parked agent that no "
                "longer acts would coast at its last velocity"
            )
        if self.safety_filter and self.action_mode != "residual":
            raise ValueError(
                "safety_filter=True needs action_mode='residual' (it filters the residual added to u_LbCS)"
            )
        if self.wrap_heading not in WRAP_HEADING_MODES:
            raise ValueError(f"wrap_heading must be one of {WRAP_HEADING_MODES}, got {self.wrap_heading!r}")
        d = self.action_deadband
        if isinstance(d, bool) or not isinstance(d, numbers.Real) or not (0.0 <= d < 1.0):
            raise ValueError(f"action_deadband must be a number in [0, 1), got {d!r}")
        object.__setattr__(self, "action_deadband", float(d))
        g = self.speed_guard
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
        m = self.safety_margin
        if isinstance(m, bool) or not isinstance(m, numbers.Real) or not (0.0 <= m < 1.0):
            raise ValueError(f"safety_margin must be a number in [0, 1) (normalised avoidance value), got {m!r}")
        object.__setattr__(self, "safety_margin", float(m))
        s = self.substeps
        if isinstance(s, bool) or not isinstance(s, int) or not (1 <= s <= 1000):
            raise ValueError(f"substeps must be an integer in [1, 1000], got {s!r}")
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
        if self.render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {self.render_mode!r}")

    @property
    def step_limit(self) -> int:
        """Number of control intervals after which an episode is truncated."""
        steps = max(1, int(math.floor(self.time_limit / self.dt + 1e-9)))
        return steps if self.max_episode_steps is None else min(steps, self.max_episode_steps)

    @classmethod
    def from_kwargs(cls, where: str, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments; an unknown keyword is a ``TypeError`` naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise TypeError(f"{where}: unknown keyword argument(s) {unknown}; known: {sorted(known)}")
        return cls(**kwargs)


def _positive(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    return float(v)


def _positive_vector(name: str, v: Any, size: int) -> tuple[float, ...]:
    try:
        vals = tuple(v)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of {size} positive numbers, got {v!r}") from None
    if len(vals) != size:
        raise ValueError(f"{name} must have {size} entries, got {len(vals)}: {v!r}")
    return tuple(_positive(f"{name}[{k}]", x) for k, x in enumerate(vals))
