"""Scenario files: typed, frozen configuration of a workspace, its 2MMs and the gains.

A scenario is a TOML file (SPEC.md section 4). :func:`load_scenario` parses it, checks
every key and value, and returns a :class:`Scenario`. Every problem is reported with
the key that holds it and the offending value; all problems of one file are gathered
into a single :class:`ScenarioError` so that a user can fix them in one pass.

Decisions where the paper and SPEC.md are silent (documented here once):

* Gains are one scalar per family (every wall, obstacle, bay line ... of a robot shares
  it); a robot's ``[robots.gains]`` table may override any subset of them.
* Every robot avoids every bay line, its own included (erratum 5); the bay segments are
  stored per robot only to keep the file readable.
* The target posture ``x_e`` (every robot at rest at its target) must lie in D(L), as
  the paper's Assumption requires; a target inside an obstacle, a wall or another
  robot's antitarget is therefore rejected.
* The random start distribution (``[random_start]``) samples the platform centre
  uniformly in a box and each angle/velocity uniformly in an interval, and rejects a
  draw until every avoidance function of the joint state exceeds ``margin``.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "Gains",
    "Obstacle",
    "RandomStart",
    "Robot",
    "RobotGeometry",
    "Scenario",
    "ScenarioError",
    "Start",
    "Target",
    "Workspace",
    "bundled_scenarios",
    "load_scenario",
    "parse_angle",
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


# --------------------------------------------------------------------------- dataclasses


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
    sampler raises an error rather than return an infeasible start.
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
class Scenario:
    """A validated scenario. Build one with :func:`load_scenario`."""

    name: str
    description: str
    workspace: Workspace
    robot: RobotGeometry
    gains: Gains  # defaults before per-robot overrides
    obstacles: tuple[Obstacle, ...]
    robots: tuple[Robot, ...]
    random_start: RandomStart | None = None
    source: str = field(default="<memory>", compare=False)

    @property
    def n_robots(self) -> int:
        return len(self.robots)

    @property
    def robot_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots)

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

    @cached_property
    def params(self) -> tuple[np.ndarray, ...]:
        """The scenario packed into contiguous float64 arrays for the compiled kernels.

        ``(geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef)``:

        * ``geom``: (l0, l1, l2, r1, r2, r3, eta1, eta2)
        * ``bounds``: (v_max, w1max, w2max, w3max)
        * ``target``: (n, 6) rows (p1, p2, p3, p4, p5, rt)
        * ``zeta``: (n,) antitarget gain of each robot's target
        * ``gains``: (n, 6) rows (alpha, gamma, varphi, psi, xi, beta)
        * ``rho``: (n, 3); ``delta``: (n, 4)
        * ``obstacles``: (q, 3) rows (o1, o2, rad)
        * ``segments``: (2n, 4) rows (a1, b1, a2, b2), every robot's bay lines
        * ``coef``: (3, 3) centre coefficients K of (2.2), see :mod:`mm_envs.model`
        """
        from .model import center_coefficients

        g = self.robot
        r1, r2, r3 = g.protective_radii
        geom = np.array(
            [g.platform_length, *g.link_lengths, r1, r2, r3, self.workspace.width, self.workspace.height]
        )
        bounds = np.array(g.speed_bounds)
        target = np.array([[*r.target.end_effector, *r.target.angles, r.target.radius] for r in self.robots])
        zeta = np.array([r.target.antitarget_gain for r in self.robots])
        gains = np.array(
            [
                [r.gains.walls, r.gains.obstacles, r.gains.bay_lines, r.gains.moving, r.gains.singularities, r.gains.speeds]
                for r in self.robots
            ]
        )
        rho = np.array([r.gains.angle_gains for r in self.robots])
        delta = np.array([r.gains.convergence for r in self.robots])
        obstacles = np.array([[*o.center, o.radius] for o in self.obstacles], dtype=np.float64).reshape(-1, 3)
        segments = np.array([s for r in self.robots for s in r.bay], dtype=np.float64).reshape(-1, 4)
        coef = center_coefficients(g.platform_length, *g.link_lengths)
        out = tuple(
            np.ascontiguousarray(a, dtype=np.float64)
            for a in (geom, bounds, target, zeta, gains, rho, delta, obstacles, segments, coef)
        )
        for a in out:
            a.setflags(write=False)
        return out

    def with_start(self, state: np.ndarray) -> Scenario:
        """A copy whose start is ``state`` (n, 9), validated to lie inside D(L)."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.n_robots, 9):
            raise ValueError(f"start state must have shape ({self.n_robots}, 9), got {state.shape}")
        robots = tuple(
            replace(r, start=Start(tuple(s[:2]), tuple(s[2:5]), tuple(s[5:]))) for r, s in zip(self.robots, state)
        )
        new = replace(self, robots=robots)
        problems = _domain_problems(new, new.initial_state(), "start")
        if problems:
            raise ScenarioError(self.source, problems)
        return new


# --------------------------------------------------------------------------- angles

_ANGLE_RE = re.compile(r"^\s*(-)?\s*(?:(\d+(?:\.\d*)?|\.\d+)\s*\*\s*)?pi\s*(?:/\s*(\d+(?:\.\d*)?|\.\d+))?\s*$")


def parse_angle(value: Any, key: str = "angle") -> float:
    """An angle [rad] from a number or a string ``[-][k*]pi[/m]`` such as ``"-2*pi/3"``."""
    if isinstance(value, bool):
        raise ValueError(f"{key}: expected an angle (number or '[-][k*]pi[/m]'), got {value!r}")
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ValueError(f"{key}: angle must be finite, got {value!r}")
        return float(value)
    if isinstance(value, str):
        m = _ANGLE_RE.match(value)
        if m is None:
            raise ValueError(f"{key}: malformed angle string {value!r} (expected a number or '[-][k*]pi[/m]')")
        sign, k, d = m.groups()
        den = float(d) if d else 1.0
        if den == 0.0:
            raise ValueError(f"{key}: malformed angle string {value!r} (division by zero)")
        out = (float(k) if k else 1.0) * math.pi / den
        return -out if sign else out
    raise ValueError(f"{key}: expected an angle (number or '[-][k*]pi[/m]'), got {value!r}")


# --------------------------------------------------------------------------- parsing


class _Reader:
    """Reads typed values from nested TOML tables and records every problem."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def table(self, data: Any, key: str) -> dict[str, Any] | None:
        if not isinstance(data, dict):
            self.problems.append(f"{key}: expected a table, got {data!r}")
            return None
        return data

    def keys(self, data: dict[str, Any], key: str, required: set[str], optional: set[str] = frozenset()) -> None:
        prefix = f"{key}." if key else ""
        for k in sorted(set(data) - required - set(optional)):
            self.problems.append(f"{prefix}{k}: unknown key (value {data[k]!r})")
        for k in sorted(required - set(data)):
            self.problems.append(f"{prefix}{k}: missing key")

    def number(self, data: dict[str, Any], k: str, key: str, *, low: float | None = None, low_open: bool = False, high: float | None = None, high_open: bool = False) -> float | None:
        if k not in data:
            return None
        return self._check_number(data[k], f"{key}.{k}" if key else k, low, low_open, high, high_open)

    def _check_number(self, v: Any, full: str, low: float | None, low_open: bool, high: float | None = None, high_open: bool = False) -> float | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.problems.append(f"{full}: expected a number, got {v!r}")
            return None
        v = float(v)
        if not math.isfinite(v):
            self.problems.append(f"{full}: must be finite, got {v!r}")
            return None
        if low is not None and (v < low or (low_open and v == low)):
            rel = ">" if low_open else ">="
            self.problems.append(f"{full}: must be {rel} {low:g}, got {v!r}")
            return None
        if high is not None and (v > high or (high_open and v == high)):
            rel = "<" if high_open else "<="
            self.problems.append(f"{full}: must be {rel} {high:g}, got {v!r}")
            return None
        return v

    def vector(self, data: dict[str, Any], k: str, key: str, size: int, *, low: float | None = None, low_open: bool = False, angles: bool = False) -> tuple[float, ...] | None:
        if k not in data:
            return None
        full = f"{key}.{k}" if key else k
        v = data[k]
        if not isinstance(v, list) or len(v) != size:
            self.problems.append(f"{full}: expected a list of {size} {'angles' if angles else 'numbers'}, got {v!r}")
            return None
        out = []
        for idx, item in enumerate(v):
            if angles:
                try:
                    out.append(parse_angle(item, f"{full}[{idx}]"))
                except ValueError as exc:
                    self.problems.append(str(exc))
                    return None
            else:
                x = self._check_number(item, f"{full}[{idx}]", low, low_open)
                if x is None:
                    return None
                out.append(x)
        return tuple(out)

    def angle(self, data: dict[str, Any], k: str, key: str) -> float | None:
        if k not in data:
            return None
        try:
            return parse_angle(data[k], f"{key}.{k}")
        except ValueError as exc:
            self.problems.append(str(exc))
            return None

    def string(self, data: dict[str, Any], k: str, key: str) -> str | None:
        if k not in data:
            return None
        v = data[k]
        if not isinstance(v, str):
            self.problems.append(f"{key + '.' if key else ''}{k}: expected a string, got {v!r}")
            return None
        return v


_GAIN_KEYS = {"walls", "obstacles", "bay_lines", "moving", "singularities", "speeds", "angle_gains", "convergence"}
_ROBOT_KEYS = {"platform_length", "platform_width", "link_lengths", "clearances", "max_speed", "max_steering_angle", "max_link_rates"}
_RANDOM_KEYS = {"platform_x", "platform_y", "heading", "link1", "link2", "speed", "margin"}


def _read_gains(rd: _Reader, data: dict[str, Any], key: str, defaults: Gains | None) -> Gains | None:
    rd.keys(data, key, set() if defaults is not None else set(_GAIN_KEYS), _GAIN_KEYS)
    vals: dict[str, Any] = {}
    for k in ("walls", "obstacles", "bay_lines", "moving", "singularities", "speeds"):
        vals[k] = rd.number(data, k, key, low=0.0)
    vals["angle_gains"] = rd.vector(data, "angle_gains", key, 3, low=0.0)
    vals["convergence"] = rd.vector(data, "convergence", key, 4, low=0.0, low_open=True)
    if defaults is not None:
        vals = {k: (v if k in data else getattr(defaults, k)) for k, v in vals.items()}
    if any(v is None for v in vals.values()):
        return None
    return Gains(**vals)


def _read_robot_geometry(rd: _Reader, data: dict[str, Any]) -> RobotGeometry | None:
    key = "robot"
    rd.keys(data, key, _ROBOT_KEYS)
    vals = {
        "platform_length": rd.number(data, "platform_length", key, low=0.0, low_open=True),
        "platform_width": rd.number(data, "platform_width", key, low=0.0, low_open=True),
        "link_lengths": rd.vector(data, "link_lengths", key, 2, low=0.0, low_open=True),
        "clearances": rd.vector(data, "clearances", key, 3, low=0.0, low_open=True),
        "max_speed": rd.number(data, "max_speed", key, low=0.0, low_open=True),
        "max_steering_angle": rd.angle(data, "max_steering_angle", key),
        "max_link_rates": rd.vector(data, "max_link_rates", key, 2, low=0.0, low_open=True),
    }
    phi = vals["max_steering_angle"]
    if phi is not None and not (0.0 < phi < math.pi / 2):
        rd.problems.append(f"robot.max_steering_angle: must lie in (0, pi/2), got {data['max_steering_angle']!r} = {phi:.6g} rad")
        vals["max_steering_angle"] = None
    if any(v is None for v in vals.values()):
        return None
    return RobotGeometry(**vals)


def _read_start(rd: _Reader, data: Any, key: str, geom: RobotGeometry | None) -> Start | None:
    t = rd.table(data, key)
    if t is None:
        return None
    rd.keys(t, key, {"angles", "velocities"}, {"platform_center", "end_effector"})
    has_pc, has_ee = "platform_center" in t, "end_effector" in t
    if has_pc == has_ee:
        rd.problems.append(f"{key}: give exactly one of platform_center or end_effector, got {sorted(k for k in t if k in ('platform_center', 'end_effector'))}")
    angles = rd.vector(t, "angles", key, 3, angles=True)
    vel = rd.vector(t, "velocities", key, 4)
    pos = rd.vector(t, "platform_center" if has_pc else "end_effector", key, 2)
    if angles is None or vel is None or pos is None or has_pc == has_ee:
        return None
    if has_pc:
        if geom is None:
            return None
        pos = platform_center_to_end_effector(pos, angles, geom)
    return Start(tuple(pos), angles, vel)


def platform_center_to_end_effector(center: tuple[float, float], angles: tuple[float, float, float], geom: RobotGeometry) -> tuple[float, float]:
    """End-effector position from the platform centre (2.2 inverted; erratum 12)."""
    l0 = geom.platform_length
    l1, l2 = geom.link_lengths
    t1 = angles[0]
    tq = t1 + angles[1]
    tt = tq + angles[2]
    x = center[0] + 0.5 * l0 * math.cos(t1) + l1 * math.cos(tq) + l2 * math.cos(tt)
    y = center[1] + 0.5 * l0 * math.sin(t1) + l1 * math.sin(tq) + l2 * math.sin(tt)
    return (x, y)


def _read_target(rd: _Reader, data: Any, key: str) -> Target | None:
    t = rd.table(data, key)
    if t is None:
        return None
    rd.keys(t, key, {"end_effector", "radius", "angles", "antitarget_gain"})
    vals = {
        "end_effector": rd.vector(t, "end_effector", key, 2),
        "radius": rd.number(t, "radius", key, low=0.0, low_open=True),
        "angles": rd.vector(t, "angles", key, 3, angles=True),
        "antitarget_gain": rd.number(t, "antitarget_gain", key, low=0.0),
    }
    if any(v is None for v in vals.values()):
        return None
    return Target(**vals)


def _read_bay(rd: _Reader, data: Any, key: str) -> tuple[tuple[float, float, float, float], ...] | None:
    if not isinstance(data, list):
        rd.problems.append(f"{key}: expected a list of segments [a1, b1, a2, b2], got {data!r}")
        return None
    segs = []
    ok = True
    for s, seg in enumerate(data):
        full = f"{key}[{s}]"
        if not isinstance(seg, list) or len(seg) != 4:
            rd.problems.append(f"{full}: expected a segment [a1, b1, a2, b2], got {seg!r}")
            ok = False
            continue
        vals = [rd._check_number(v, f"{full}[{c}]", None, False) for c, v in enumerate(seg)]
        if any(v is None for v in vals):
            ok = False
            continue
        a1, b1, a2, b2 = vals
        if math.hypot(a2 - a1, b2 - b1) <= 1e-9:
            rd.problems.append(f"{full}: zero-length bay segment {seg!r}")
            ok = False
            continue
        segs.append((a1, b1, a2, b2))
    return tuple(segs) if ok else None


def _read_interval(rd: _Reader, data: dict[str, Any], k: str, key: str, angles: bool) -> tuple[float, float] | None:
    v = rd.vector(data, k, key, 2, angles=angles)
    if v is not None and v[0] > v[1]:
        rd.problems.append(f"{key}.{k}: interval must have low <= high, got {data[k]!r}")
        return None
    return v


def _read_random_start(rd: _Reader, data: Any) -> RandomStart | None:
    key = "random_start"
    t = rd.table(data, key)
    if t is None:
        return None
    rd.keys(t, key, _RANDOM_KEYS, {"max_tries"})
    vals: dict[str, Any] = {
        "platform_x": _read_interval(rd, t, "platform_x", key, False),
        "platform_y": _read_interval(rd, t, "platform_y", key, False),
        "heading": _read_interval(rd, t, "heading", key, True),
        "link1": _read_interval(rd, t, "link1", key, True),
        "link2": _read_interval(rd, t, "link2", key, True),
        "speed": _read_interval(rd, t, "speed", key, False),
        "margin": rd.number(t, "margin", key, low=0.0),
        "max_tries": 10000,
    }
    if "max_tries" in t:
        mt = t["max_tries"]
        if isinstance(mt, bool) or not isinstance(mt, int) or mt < 1:
            rd.problems.append(f"{key}.max_tries: expected a positive integer, got {mt!r}")
            vals["max_tries"] = None
        else:
            vals["max_tries"] = mt
    if any(v is None for v in vals.values()):
        return None
    return RandomStart(**vals)


def _parse(data: dict[str, Any], source: str) -> Scenario:
    rd = _Reader()
    rd.keys(data, "", {"name", "workspace", "robot", "gains", "robots"}, {"description", "obstacles", "random_start"})
    name = rd.string(data, "name", "")
    description = rd.string(data, "description", "") if "description" in data else ""

    workspace = None
    if "workspace" in data and (t := rd.table(data["workspace"], "workspace")) is not None:
        rd.keys(t, "workspace", {"width", "height"})
        w = rd.number(t, "width", "workspace", low=0.0, low_open=True)
        h = rd.number(t, "height", "workspace", low=0.0, low_open=True)
        if w is not None and h is not None:
            workspace = Workspace(w, h)

    geom = None
    if "robot" in data and (t := rd.table(data["robot"], "robot")) is not None:
        geom = _read_robot_geometry(rd, t)

    gains = None
    if "gains" in data and (t := rd.table(data["gains"], "gains")) is not None:
        gains = _read_gains(rd, t, "gains", None)

    obstacles: list[Obstacle] = []
    obs_data = data.get("obstacles", [])
    if not isinstance(obs_data, list):
        rd.problems.append(f"obstacles: expected an array of tables [[obstacles]], got {obs_data!r}")
        obs_data = []
    for l, od in enumerate(obs_data):
        key = f"obstacles[{l}]"
        if (t := rd.table(od, key)) is None:
            continue
        rd.keys(t, key, {"center", "radius"})
        c = rd.vector(t, "center", key, 2)
        r = rd.number(t, "radius", key, low=0.0, low_open=True)
        if c is not None and r is not None:
            obstacles.append(Obstacle(c, r))

    robots: list[Robot] = []
    rob_data = data.get("robots", [])
    if not isinstance(rob_data, list) or ("robots" in data and len(rob_data) == 0):
        rd.problems.append(f"robots: expected a non-empty array of tables [[robots]], got {rob_data!r}")
        rob_data = []
    for i, rdata in enumerate(rob_data):
        key = f"robots[{i}]"
        if (t := rd.table(rdata, key)) is None:
            continue
        rd.keys(t, key, {"name", "start", "target", "bay"}, {"gains"})
        rname = rd.string(t, "name", key)
        start = _read_start(rd, t["start"], f"{key}.start", geom) if "start" in t else None
        target = _read_target(rd, t["target"], f"{key}.target") if "target" in t else None
        bay = _read_bay(rd, t["bay"], f"{key}.bay") if "bay" in t else None
        rgains = gains
        if "gains" in t and (gt := rd.table(t["gains"], f"{key}.gains")) is not None and gains is not None:
            rgains = _read_gains(rd, gt, f"{key}.gains", gains)
        if None not in (rname, start, target, bay, rgains):
            robots.append(Robot(rname, start, target, bay, rgains))
    names = [r.name for r in robots]
    for dup in sorted({x for x in names if names.count(x) > 1}):
        rd.problems.append(f"robots.name: duplicate robot name {dup!r}")

    random_start = _read_random_start(rd, data["random_start"]) if "random_start" in data else None

    if rd.problems:
        raise ScenarioError(source, rd.problems)
    assert name is not None and workspace is not None and geom is not None and gains is not None
    sc = Scenario(name, description, workspace, geom, gains, tuple(obstacles), tuple(robots), random_start, source)
    _check_geometry(sc)
    return sc


def _check_geometry(sc: Scenario) -> None:
    """Impossible geometry: workspace too small, points outside it, x0 or x_e outside D(L)."""
    problems: list[str] = []
    r1, r2, r3 = sc.robot.protective_radii
    need = 2.0 * (r1 + r2 + r3)
    for k, eta in (("width", sc.workspace.width), ("height", sc.workspace.height)):
        if eta <= need:
            problems.append(f"workspace.{k}: workspace too small, got {eta!r} m but it must exceed 2(r1 + r2 + r3) = {need:.6g} m")
    if problems:
        raise ScenarioError(sc.source, problems)
    W, H = sc.workspace.width, sc.workspace.height
    for i, r in enumerate(sc.robots):
        for what, p in (("start", r.start.end_effector), ("target", r.target.end_effector)):
            if not (0.0 <= p[0] <= W and 0.0 <= p[1] <= H):
                problems.append(f"robots[{i}].{what}: end-effector {list(p)} lies outside the workspace [0, {W:g}] x [0, {H:g}]")
        for s, seg in enumerate(r.bay):
            for e, (a, b) in enumerate(((seg[0], seg[1]), (seg[2], seg[3]))):
                if not (0.0 <= a <= W and 0.0 <= b <= H):
                    problems.append(f"robots[{i}].bay[{s}]: end point {e} ({a:g}, {b:g}) lies outside the workspace")
    for l, o in enumerate(sc.obstacles):
        if not (0.0 <= o.center[0] <= W and 0.0 <= o.center[1] <= H):
            problems.append(f"obstacles[{l}].center: {list(o.center)} lies outside the workspace")
    if problems:
        raise ScenarioError(sc.source, problems)
    problems += _domain_problems(sc, sc.target_state(), "target")
    problems += _domain_problems(sc, sc.initial_state(), "start")
    if problems:
        raise ScenarioError(sc.source, problems)


def _domain_problems(sc: Scenario, state: np.ndarray, what: str) -> list[str]:
    """One message per robot and avoidance family whose value is <= 0 at ``state``."""
    from .avoidance import avoidance  # local: avoidance needs a built Scenario

    problems = []
    values = avoidance(sc, state)
    for fam, arr in values.items():
        flat = arr.reshape(sc.n_robots, -1)
        for i in range(sc.n_robots):
            if flat.shape[1] and (m := float(np.min(flat[i]))) <= 0.0:
                idx = np.unravel_index(int(np.argmin(arr[i])), arr.shape[1:])
                problems.append(
                    f"robots[{i}] ({sc.robots[i].name}): {what} state outside D(L): "
                    f"avoidance family {fam!r} at index {tuple(int(v) for v in idx)} has value {m:.6g} <= 0"
                )
    return problems


# --------------------------------------------------------------------------- loading


def bundled_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    files = resources.files("mm_envs") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_scenario(scenario: str | Path | Scenario) -> Scenario:
    """Load a bundled scenario by name (``"scenario1"``) or a TOML file by path.

    Raises :class:`ScenarioError` naming every malformed key and value, and
    ``FileNotFoundError`` for an unknown name or path.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if not isinstance(scenario, (str, Path)):
        raise TypeError(f"scenario must be a bundled name, a path or a Scenario, got {scenario!r}")
    path = Path(scenario)
    if isinstance(scenario, str) and not scenario.endswith(".toml") and not path.exists():
        res = resources.files("mm_envs") / "scenarios" / f"{scenario}.toml"
        if not res.is_file():
            raise FileNotFoundError(f"unknown scenario {scenario!r}: not a file, and not one of the bundled scenarios {bundled_scenarios()}")
        return loads_scenario(res.read_text(encoding="utf-8"), source=f"{scenario!r} (bundled)")
    if not path.is_file():
        raise FileNotFoundError(f"scenario file {str(path)!r} does not exist")
    return loads_scenario(path.read_text(encoding="utf-8"), source=str(path))


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, [f"not valid TOML: {exc}"]) from None
    return _parse(data, source)
