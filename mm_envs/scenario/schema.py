"""The scenario as data: frozen, validated dataclasses (no numerical code).

A :class:`Scenario` is what :mod:`mm_envs.scenario.loader` reads from a TOML file
(``docs/scenarios.md``): the workspace, the robots' shared geometry, the gains, the fixed
obstacles and each robot's start, target and bay. Every field is immutable; the layers
above derive their packed arrays from it (:func:`mm_envs.core.layout.scenario_params`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

__all__ = [
    "Gains",
    "GeneratorRecord",
    "LayoutOptions",
    "Obstacle",
    "RandomStart",
    "Robot",
    "RobotGeometry",
    "Scenario",
    "ScenarioError",
    "Start",
    "Target",
    "Workspace",
]


class ScenarioError(ValueError):
    """A scenario file or configuration is malformed or physically impossible.

    ``problems`` lists one message per problem; ``str(err)`` joins them.
    """

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"invalid scenario {source}: {len(self.problems)} problem(s)\n{lines}")


@dataclass(frozen=True)
class Workspace:
    """The rectangle [0, width] x [0, height] of Section 3.2.1."""

    width: float  # eta_1 [m]
    height: float  # eta_2 [m]


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions and bounds shared by every 2MM (Table 2)."""

    platform_length: float  # l0 [m]
    platform_width: float  # b0 [m]
    link_lengths: tuple[float, float]  # l1, l2 [m]
    clearances: tuple[float, float, float]  # eps1, eps2, eps3 [m]
    max_speed: float  # v_max [m/s]
    max_steering_angle: float  # phi_max [rad]
    max_link_rates: tuple[float, float]  # w2max, w3max [rad/s]

    @property
    def protective_radii(self) -> tuple[float, float, float]:
        """(r1, r2, r3) [m]: platform, Link 1 and Link 2 protective circles (Section 3)."""
        l0, b0 = self.platform_length, self.platform_width
        l1, l2 = self.link_lengths
        e1, e2, e3 = self.clearances
        r1 = 0.5 * math.sqrt((l0 + 2.0 * e1) ** 2 + (b0 + 2.0 * e2) ** 2)
        return (r1, 0.5 * l1, 0.5 * l2 + e3)

    @property
    def min_turning_radius(self) -> float:
        """rho_min = l0 / tan(phi_max) [m] (Section 3.3.2)."""
        return self.platform_length / math.tan(self.max_steering_angle)

    @property
    def speed_bounds(self) -> tuple[float, float, float, float]:
        """(v_max, w1max, w2max, w3max): bounds of |v|, |w1|, |w2|, |w3| (3.9)."""
        return (
            self.max_speed,
            self.max_speed / self.min_turning_radius,
            self.max_link_rates[0],
            self.max_link_rates[1],
        )


@dataclass(frozen=True)
class Gains:
    """Tuning parameters of (3.12) and convergence parameters of (3.11)."""

    walls: float  # alpha_is, every s = 1..8
    obstacles: float  # gamma_iml
    bay_lines: float  # varphi_imk
    moving: float  # psi_imju
    singularities: float  # xi_ip, p = 1..3
    speeds: float  # beta_ir, r = 1..4
    angle_gains: tuple[float, float, float]  # rho_i1..rho_i3 (>= 0; 0 switches one off)
    convergence: tuple[float, float, float, float]  # delta_i1..delta_i4 (> 0)


@dataclass(frozen=True)
class Obstacle:
    """A fixed disc O_l (Section 3.2.2)."""

    center: tuple[float, float]  # (o_l1, o_l2) [m]
    radius: float  # rad_l [m]


@dataclass(frozen=True)
class Start:
    """Initial state of one 2MM, stored with the end-effector position (state layout)."""

    end_effector: tuple[float, float]  # (x, y) [m]
    angles: tuple[float, float, float]  # th1, th2, th3 [rad]
    velocities: tuple[float, float, float, float]  # v [m/s], w1, w2, w3 [rad/s]


@dataclass(frozen=True)
class Target:
    """Target T_i of the end-effector and the prescribed final orientation (3.1)."""

    end_effector: tuple[float, float]  # (p_i1, p_i2) [m]
    radius: float  # rt_i [m]
    angles: tuple[float, float, float]  # (p_i3, p_i4, p_i5) [rad]
    antitarget_gain: float  # zeta used by every other robot to avoid this target (3.6)


@dataclass(frozen=True)
class Robot:
    """One 2MM: its start, target, parking bay and (resolved) gains."""

    name: str
    start: Start
    target: Target
    bay: tuple[tuple[float, float, float, float], ...]  # segments [a1, b1, a2, b2] [m]
    gains: Gains


@dataclass(frozen=True)
class RandomStart:
    """Distribution of random starts: uniform boxes, rejected until inside D(L) by ``margin``.

    Each robot's platform centre is drawn uniformly in ``platform_x`` x ``platform_y``, its
    heading in ``heading``, Link angles in ``link1``/``link2`` and the platform speed in
    ``speed``; the angular rates start at zero. A joint draw is accepted once every
    avoidance function (walls, obstacles, bay lines, antitargets, moving obstacles,
    singularities, speeds) exceeds ``margin``; after ``max_tries`` rejected draws the
    sampler raises an error rather than return an infeasible start. ``max_tries`` counts
    single candidates and defaults to 10000. See :func:`mm_envs.core.domain.sample_start`.
    """

    platform_x: tuple[float, float]  # [m]
    platform_y: tuple[float, float]  # [m]
    heading: tuple[float, float]  # th1 [rad]
    link1: tuple[float, float]  # th2 [rad]
    link2: tuple[float, float]  # th3 [rad]
    speed: tuple[float, float]  # v [m/s]
    margin: float  # minimum value of every avoidance function at the start
    max_tries: int


@dataclass(frozen=True)
class LayoutOptions:
    """The settings of the layout generator (:func:`mm_envs.generate_scenario`, docs/scenarios.md).

    Build one with :func:`mm_envs.scenario.parse_layout_options`, which checks every value; the
    generator places ``bays`` funnel bays against the walls, facing inwards, ``obstacles`` discs,
    a target per robot in the first ``robots`` bays, and the starts.

    :param robots: number of 2MMs (>= 1).
    :param obstacles: number of fixed discs (>= 0).
    :param bays: number of bays (>= robots); the bays without a robot become static ``lines``.
    :param width: workspace width eta_1 [m].
    :param height: workspace height eta_2 [m].
    :param obstacle_radius: ``(low, high)`` of the discs' radii [m], drawn uniformly.
    :param clearance: the smallest gap [m] between two obstacles, an obstacle and a wall, an
        obstacle and a bay's footprint, and two bays' footprints (a footprint includes the
        approach in front of the bay's mouth).
    :param facing: whether bays on opposite walls may face each other (overlap along the wall).
    :param antitarget_gain: zeta of every target.
    :param margin: every avoidance function at the target posture and at the fixed start must
        exceed this; also the ``[random_start]`` margin.
    :param max_tries: layouts drawn before the generator gives up with a ScenarioError.
    """

    robots: int
    obstacles: int
    bays: int
    width: float
    height: float
    obstacle_radius: tuple[float, float]
    clearance: float
    facing: bool
    antitarget_gain: float
    margin: float
    max_tries: int


@dataclass(frozen=True)
class GeneratorRecord:
    """How a generated scenario was made: ``generate_scenario(seed=seed, **options)`` makes it again.

    :param seed: the layout seed (a non-negative integer).
    :param options: the generator's settings.
    """

    seed: int
    options: LayoutOptions


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build one with :func:`mm_envs.load_scenario` or :func:`mm_envs.generate_scenario`."""

    name: str
    description: str
    workspace: Workspace
    robot: RobotGeometry
    gains: Gains  # defaults before per-robot overrides
    obstacles: tuple[Obstacle, ...]
    robots: tuple[Robot, ...]
    random_start: RandomStart | None = None
    source: str = field(default="<memory>", compare=False)
    # bay segments [a1, b1, a2, b2] of no robot (the bays of robots removed by subset(), a
    # generated layout's spare bays): every robot avoids them, as it avoids every robot's bay lines
    extra_bay_lines: tuple[tuple[float, float, float, float], ...] = ()
    generator: GeneratorRecord | None = None  # set on a layout made by mm_envs.generate_scenario

    # values derived from the data by the layers above (the packed kernel parameters),
    # cached per instance; not part of the data: excluded from equality and repr, and
    # fresh in every copy made by dataclasses.replace
    derived: dict[str, Any] = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def robot_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots)

    @property
    def segments(self) -> tuple[tuple[float, float, float, float], ...]:
        """Every bay line of the workspace, as L sums them (docs/model.md, reading 5): each
        robot's bay in robot order, then :attr:`extra_bay_lines`."""
        return tuple(s for r in self.robots for s in r.bay) + self.extra_bay_lines

    def robot_indices(self, robots: Sequence[int | str]) -> tuple[int, ...]:
        """The indices of ``robots`` (indices and/or names), sorted into the scenario's order.

        :param robots: a non-empty sequence of robot indices (0..n-1) and/or names.
        :raises ValueError: naming the entry that is not a robot of this scenario (an unknown
            name, an index out of range, a repeated robot) or an empty or malformed sequence.
        """
        names = self.robot_names
        if isinstance(robots, (str, bytes)) or not isinstance(robots, Sequence):
            raise ValueError(f"robots: expected a sequence of robot indices or names, got {robots!r}")
        if len(robots) == 0:
            raise ValueError(f"robots: expected at least one robot of {self.name!r} ({list(names)}), got []")
        picked: dict[int, int] = {}
        for k, r in enumerate(robots):
            if isinstance(r, str):
                if r not in names:
                    raise ValueError(f"robots[{k}]: {self.name!r} has no robot named {r!r} (robots: {list(names)})")
                i = names.index(r)
            elif isinstance(r, (int, np.integer)) and not isinstance(r, (bool, np.bool_)):
                i = int(r)
                if not 0 <= i < len(names):
                    raise ValueError(
                        f"robots[{k}]: robot index out of range, {self.name!r} has robots 0..{len(names) - 1}, got {r!r}"
                    )
            else:
                raise ValueError(f"robots[{k}]: expected a robot index (int) or name (str), got {r!r}")
            if i in picked:
                raise ValueError(f"robots[{k}]: robot {i} ({names[i]!r}) is already robots[{picked[i]}], got {r!r}")
            picked[i] = k
        return tuple(sorted(picked))

    def subset(self, robots: Sequence[int | str]) -> Scenario:
        """The scenario with only ``robots`` (indices and/or names), in the scenario's order.

        A removed robot leaves nothing but its bay: its body (a moving obstacle of the others)
        and its target (their antitarget) are gone, its bay segments stay as
        :attr:`extra_bay_lines` that every kept robot avoids, so the workspace is physically the
        same. Kept robots keep their names, starts, targets, bays and gains; the
        ``[random_start]`` table (one distribution for every robot) stays. The name records
        the subset, ``"random2[mm2]"``. The kept starts and targets meet fewer avoidance
        terms than before; :func:`mm_envs.core.domain.check_scenario` checks them (the
        environments do). docs/scenarios.md, Robot subsets.

        :param robots: robot indices (0..n-1) and/or names, each once, at least one.
        :raises ValueError: as :meth:`robot_indices`.
        """
        keep = self.robot_indices(robots)
        if len(keep) == self.n_robots:
            return self
        gone = [r for i, r in enumerate(self.robots) if i not in keep]
        kept = tuple(self.robots[i] for i in keep)
        return replace(
            self,
            name=f"{self.name}[{','.join(r.name for r in kept)}]",
            robots=kept,
            extra_bay_lines=self.extra_bay_lines + tuple(s for r in gone for s in r.bay),
            generator=None,  # the generator's record would re-make the whole layout, not this subset
        )

    def initial_state(self) -> np.ndarray:
        """The start state, shape (n, 9): rows (x, y, th1, th2, th3, v, w1, w2, w3)."""
        return np.array(
            [[*r.start.end_effector, *r.start.angles, *r.start.velocities] for r in self.robots],
            dtype=np.float64,
        )

    def target_state(self) -> np.ndarray:
        """x_e: every robot at rest at its target posture, shape (n, 9)."""
        return np.array(
            [[*r.target.end_effector, *r.target.angles, 0.0, 0.0, 0.0, 0.0] for r in self.robots],
            dtype=np.float64,
        )
