"""Scenario files: TOML -> :class:`~mm_envs.scenario.schema.Scenario`, every problem reported.

A scenario is a TOML file (``docs/scenarios.md``). :func:`read_scenario` parses it, checks
every key and value, and returns a :class:`Scenario`. Every problem is reported with
the key that holds it and the offending value; the problems of one file are gathered
into a single :class:`ScenarioError` so that a user can fix them in one pass. This module
is stage 1: keys, types, values and placement in the workspace (all together). Stage 2,
whether the start and the target posture lie in D(L), needs the avoidance functions and
is :func:`mm_envs.core.domain.load_scenario`, which users call as
:func:`mm_envs.load_scenario`.

Decisions where the paper is silent (``docs/model.md``, decisions):

* Gains are one scalar per family (every wall, obstacle, bay line ... of a robot shares
  it); a robot's ``[robots.gains]`` table may override any subset of them.
* Every robot avoids every bay line, its own included (docs/model.md, reading 5); the bay segments are
  stored per robot only to keep the file readable.
* The target posture ``x_e`` (every robot at rest at its target) must lie in D(L), as
  the paper's Assumption requires; a target inside an obstacle, a wall or another
  robot's antitarget is therefore rejected.
* A start or a target may give the ``platform_center`` instead of the ``end_effector``
  (exactly one of them); it is converted by (2.2) with the table's angles.
* A robot's ``bay`` is any number of segments (the paper's robots have two; none is
  allowed); each must have non-zero length and lie in the workspace. The optional
  top-level ``extra_bay_lines`` holds segments of no robot (what :meth:`Scenario.subset` leaves
  of a removed robot's bay, a generated layout's spare bays), checked the same way.
* The random start distribution (``[random_start]``) samples the platform centre
  uniformly in a box and each angle/velocity uniformly in an interval, and rejects a
  draw until every avoidance function of the joint state exceeds ``margin``
  (:func:`mm_envs.core.domain.sample_start`).
* Messages read ``<key path>: <what is wrong>, got <value>``; a start or target outside
  D(L) names the robot, the avoidance family, the object it meets and the value.
"""

from __future__ import annotations

import difflib
import math
import re
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from .geometry import platform_center_to_end_effector
from .schema import (
    Gains,
    GeneratorRecord,
    LayoutOptions,
    Obstacle,
    RandomStart,
    Robot,
    RobotGeometry,
    Scenario,
    ScenarioError,
    Start,
    Target,
    Workspace,
)

__all__ = [
    "LAYOUT_DEFAULTS",
    "bundled_scenarios",
    "parse_angle",
    "parse_family",
    "parse_layout_options",
    "parse_scenario",
    "read_scenario",
    "read_scenario_text",
]


# --------------------------------------------------------------------------- angles

_NUM = r"(?:\d+(?:\.\d*)?|\.\d+)"
_ANGLE_RE = re.compile(rf"^\s*(-)?\s*(?:({_NUM})\s*\*\s*)?pi\s*(?:/\s*({_NUM}))?\s*$")
_ANGLE_GRAMMAR = "a number or a string '[-][k*]pi[/m]' such as '-2*pi/3'"


def parse_angle(value: Any, key: str = "angle") -> float:
    """An angle [rad] from a number or a string ``[-][k*]pi[/m]`` such as ``"-2*pi/3"``.

    ``k`` and ``m`` are non-negative decimal numbers (``m`` not zero); spaces are allowed
    around the tokens. Raises ``ValueError`` whose message names ``key`` and the value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{key}: expected an angle ({_ANGLE_GRAMMAR}), got {_show(value)}")
    if isinstance(value, (int, float)):
        x = _finite_float(value)
        if x is None:
            raise ValueError(f"{key}: angle must be finite, got {_short(value)}")
        return x
    m = _ANGLE_RE.match(value)
    if m is None:
        raise ValueError(f"{key}: malformed angle string (expected {_ANGLE_GRAMMAR}), got {value!r}")
    sign, k, d = m.groups()
    den = float(d) if d else 1.0
    if den == 0.0:
        raise ValueError(f"{key}: malformed angle string (division by zero), got {value!r}")
    out = (float(k) if k else 1.0) * math.pi / den
    return -out if sign else out


def _finite_float(v: int | float) -> float | None:
    """``float(v)``, or None if it is nan, infinite or an integer too large for a float."""
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _short(v: Any, limit: int = 100) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --------------------------------------------------------------------------- parsing

_TYPE_NAMES = {bool: "boolean", str: "string", int: "integer", float: "float", list: "array", dict: "table"}


def _show(v: Any, limit: int = 100) -> str:
    """``repr(v)`` (shortened) and its TOML type, for messages."""
    text = _short(v, limit)
    kind = _TYPE_NAMES.get(type(v), type(v).__name__)
    return f"{text} ({kind})"


def _join(key: str, k: str) -> str:
    return f"{key}.{k}" if key else k


class _Reader:
    """Reads typed values from nested TOML tables and records every problem."""

    def __init__(self) -> None:
        self.problems: list[str] = []

    def add(self, msg: str) -> None:
        self.problems.append(msg)

    def table(self, data: Any, key: str) -> dict[str, Any] | None:
        if not isinstance(data, dict):
            self.add(f"{key}: expected a table, got {_show(data)}")
            return None
        return data

    def keys(self, data: dict[str, Any], key: str, required: set[str], optional: set[str] = frozenset()) -> None:
        allowed = set(required) | set(optional)
        for k in sorted(set(data) - allowed):
            close = difflib.get_close_matches(k, sorted(allowed), n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(sorted(allowed))}"
            self.add(f"{_join(key, k)}: unknown key ({hint}), got {_show(data[k])}")
        for k in sorted(set(required) - set(data)):
            self.add(f"{_join(key, k)}: missing key")

    def check_number(
        self, v: Any, full: str, low: float | None = None, low_open: bool = False, high: float | None = None
    ) -> float | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.add(f"{full}: expected a number, got {_show(v)}")
            return None
        x = _finite_float(v)
        if x is None:
            self.add(f"{full}: must be finite, got {_short(v)}")
            return None
        if low is not None and (x < low or (low_open and x == low)):
            self.add(f"{full}: must be {'>' if low_open else '>='} {low:g}, got {v!r}")
            return None
        if high is not None and x > high:
            self.add(f"{full}: must be <= {high:g}, got {v!r}")
            return None
        return x

    def number(self, data: dict[str, Any], k: str, key: str, *, low: float | None = None, low_open: bool = False):
        if k not in data:
            return None
        return self.check_number(data[k], _join(key, k), low, low_open)

    def vector(
        self,
        data: dict[str, Any],
        k: str,
        key: str,
        size: int,
        *,
        low: float | None = None,
        low_open: bool = False,
        angles: bool = False,
    ) -> tuple[float, ...] | None:
        """A list of ``size`` numbers (or angles); one problem per bad element."""
        if k not in data:
            return None
        full = _join(key, k)
        v = data[k]
        if not isinstance(v, list) or len(v) != size:
            what = "angles" if angles else "numbers"
            self.add(f"{full}: expected an array of {size} {what}, got {_show(v)}")
            return None
        out: list[float | None] = []
        for idx, item in enumerate(v):
            if angles:
                try:
                    out.append(parse_angle(item, f"{full}[{idx}]"))
                except ValueError as exc:
                    self.add(str(exc))
                    out.append(None)
            else:
                out.append(self.check_number(item, f"{full}[{idx}]", low, low_open))
        if any(x is None for x in out):
            return None
        return tuple(out)  # type: ignore[arg-type]

    def angle(self, data: dict[str, Any], k: str, key: str) -> float | None:
        if k not in data:
            return None
        try:
            return parse_angle(data[k], _join(key, k))
        except ValueError as exc:
            self.add(str(exc))
            return None

    def string(self, data: dict[str, Any], k: str, key: str, *, nonempty: bool = False) -> str | None:
        if k not in data:
            return None
        v = data[k]
        if not isinstance(v, str):
            self.add(f"{_join(key, k)}: expected a string, got {_show(v)}")
            return None
        if nonempty and not v.strip():
            self.add(f"{_join(key, k)}: must not be empty, got {v!r}")
            return None
        return v


_TOP_REQUIRED = {"name", "workspace", "robot", "gains", "robots"}
_TOP_OPTIONAL = {"description", "obstacles", "random_start", "extra_bay_lines", "generator"}
_SCALAR_GAINS = ("walls", "obstacles", "bay_lines", "moving", "singularities", "speeds")
_GAIN_KEYS = {*_SCALAR_GAINS, "angle_gains", "convergence"}
_ROBOT_KEYS = {
    "platform_length",
    "platform_width",
    "link_lengths",
    "clearances",
    "max_speed",
    "max_steering_angle",
    "max_link_rates",
}
_ROBOTS_KEYS = {"name", "start", "target", "bay"}
_RANDOM_KEYS = {"platform_x", "platform_y", "heading", "link1", "link2", "speed", "margin"}
_POSITION_KEYS = ("platform_center", "end_effector")
_DEFAULT_MAX_TRIES = 10000


def _read_gains(rd: _Reader, data: dict[str, Any], key: str, defaults: Gains | None, partial: bool) -> Gains | None:
    """Gains from ``data``; ``partial`` (a robot's override) makes every key optional.

    Missing keys of a partial table come from ``defaults``; with ``defaults`` None (the
    shared ``[gains]`` table is itself invalid) the table is still checked.
    """
    rd.keys(data, key, set() if partial else set(_GAIN_KEYS), _GAIN_KEYS)
    vals: dict[str, Any] = {k: rd.number(data, k, key, low=0.0) for k in _SCALAR_GAINS}
    vals["angle_gains"] = rd.vector(data, "angle_gains", key, 3, low=0.0)
    vals["convergence"] = rd.vector(data, "convergence", key, 4, low=0.0, low_open=True)
    if partial:
        if defaults is None:
            return None
        vals = {k: (v if k in data else getattr(defaults, k)) for k, v in vals.items()}
    if any(v is None for v in vals.values()):
        return None
    return Gains(**vals)


def _read_workspace(rd: _Reader, data: Any) -> dict[str, float | None]:
    """``{"width": ..., "height": ...}``, ``None`` for a missing or invalid dimension."""
    key = "workspace"
    if (t := rd.table(data, key)) is None:
        return {"width": None, "height": None}
    rd.keys(t, key, {"width", "height"})
    return {k: rd.number(t, k, key, low=0.0, low_open=True) for k in ("width", "height")}


def _read_robot_geometry(rd: _Reader, data: Any) -> RobotGeometry | None:
    key = "robot"
    if (t := rd.table(data, key)) is None:
        return None
    rd.keys(t, key, _ROBOT_KEYS)
    vals = {
        "platform_length": rd.number(t, "platform_length", key, low=0.0, low_open=True),
        "platform_width": rd.number(t, "platform_width", key, low=0.0, low_open=True),
        "link_lengths": rd.vector(t, "link_lengths", key, 2, low=0.0, low_open=True),
        "clearances": rd.vector(t, "clearances", key, 3, low=0.0),
        "max_speed": rd.number(t, "max_speed", key, low=0.0, low_open=True),
        "max_steering_angle": rd.angle(t, "max_steering_angle", key),
        "max_link_rates": rd.vector(t, "max_link_rates", key, 2, low=0.0, low_open=True),
    }
    phi = vals["max_steering_angle"]
    if phi is not None and not (0.0 < phi < math.pi / 2):
        rd.add(f"robot.max_steering_angle: must lie in (0, pi/2), got {t['max_steering_angle']!r} = {phi:.6g} rad")
        vals["max_steering_angle"] = None
    if any(v is None for v in vals.values()):
        return None
    geom = RobotGeometry(**vals)
    try:
        derived = (*geom.protective_radii, *geom.speed_bounds)
    except (OverflowError, ZeroDivisionError):
        derived = (math.inf,)
    if not all(math.isfinite(v) and v > 0.0 for v in derived):
        shown = ", ".join(f"{k} = {t[k]!r}" for k in sorted(_ROBOT_KEYS))
        rd.add(
            f"robot: the protective radii and rate bounds derived from it are not finite positive numbers, got {shown}"
        )
        return None
    return geom


def _read_position(rd: _Reader, t: dict[str, Any], key: str) -> tuple[str | None, tuple[float, float] | None]:
    """Exactly one of ``platform_center`` / ``end_effector``: (the key used, its value)."""
    given = [k for k in _POSITION_KEYS if k in t]
    values = {k: rd.vector(t, k, key, 2) for k in given}
    if len(given) == 0:
        rd.add(f"{key}: missing key, give exactly one of platform_center or end_effector")
        return None, None
    if len(given) == 2:
        rd.add(
            f"{key}: give exactly one of platform_center or end_effector, got both "
            f"platform_center = {t['platform_center']!r} and end_effector = {t['end_effector']!r}"
        )
        return None, None
    return given[0], values[given[0]]


def _read_start(rd: _Reader, data: Any, key: str, geom: RobotGeometry | None) -> tuple[Start | None, str | None]:
    if (t := rd.table(data, key)) is None:
        return None, None
    rd.keys(t, key, {"angles", "velocities"}, set(_POSITION_KEYS))
    which, pos = _read_position(rd, t, key)
    angles = rd.vector(t, "angles", key, 3, angles=True)
    vel = rd.vector(t, "velocities", key, 4)
    if angles is None or vel is None or pos is None:
        return None, which
    if which == "platform_center":
        if geom is None:
            return None, which
        pos = platform_center_to_end_effector(pos, angles, geom)
    return Start(pos, angles, vel), which


def _read_target(rd: _Reader, data: Any, key: str, geom: RobotGeometry | None) -> tuple[Target | None, str | None]:
    if (t := rd.table(data, key)) is None:
        return None, None
    rd.keys(t, key, {"radius", "angles", "antitarget_gain"}, set(_POSITION_KEYS))
    which, pos = _read_position(rd, t, key)
    radius = rd.number(t, "radius", key, low=0.0, low_open=True)
    angles = rd.vector(t, "angles", key, 3, angles=True)
    zeta = rd.number(t, "antitarget_gain", key, low=0.0)
    if pos is None or radius is None or angles is None or zeta is None:
        return None, which
    if which == "platform_center":
        if geom is None:
            return None, which
        pos = platform_center_to_end_effector(pos, angles, geom)
    return Target(pos, radius, angles, zeta), which


def _read_bay(rd: _Reader, data: Any, key: str) -> tuple[tuple[float, float, float, float], ...] | None:
    if not isinstance(data, list) or (data and not any(isinstance(seg, list) for seg in data)):
        # a flat [a1, b1, a2, b2] is one problem (a missing level of brackets), not four
        rd.add(f"{key}: expected an array of segments [[a1, b1, a2, b2], ...], got {_show(data)}")
        return None
    segs = []
    ok = True
    for s, seg in enumerate(data):
        full = f"{key}[{s}]"
        if not isinstance(seg, list) or len(seg) != 4:
            rd.add(f"{full}: expected a segment [a1, b1, a2, b2] of 4 numbers, got {_show(seg)}")
            ok = False
            continue
        vals = [rd.check_number(v, f"{full}[{c}]") for c, v in enumerate(seg)]
        if any(v is None for v in vals):
            ok = False
            continue
        a1, b1, a2, b2 = vals
        if math.hypot(a2 - a1, b2 - b1) <= 1e-9:
            rd.add(f"{full}: zero-length bay segment (both end points coincide), got {seg!r}")
            ok = False
            continue
        segs.append((a1, b1, a2, b2))
    return tuple(segs) if ok else None


def _read_obstacles(rd: _Reader, data: Any) -> list[Obstacle | None]:
    if not isinstance(data, list):
        rd.add(f"obstacles: expected an array of tables [[obstacles]], got {_show(data)}")
        return []
    out: list[Obstacle | None] = []
    for l, od in enumerate(data):
        key = f"obstacles[{l}]"
        if (t := rd.table(od, key)) is None:
            out.append(None)
            continue
        rd.keys(t, key, {"center", "radius"})
        c = rd.vector(t, "center", key, 2)
        r = rd.number(t, "radius", key, low=0.0, low_open=True)
        out.append(Obstacle(c, r) if c is not None and r is not None else None)
    return out


def _read_interval(rd: _Reader, data: dict[str, Any], k: str, key: str, angles: bool) -> tuple[float, float] | None:
    v = rd.vector(data, k, key, 2, angles=angles)
    if v is not None and v[0] > v[1]:
        rd.add(f"{key}.{k}: interval must have low <= high, got {data[k]!r}")
        return None
    return v


def _read_random_start(rd: _Reader, data: Any) -> RandomStart | None:
    key = "random_start"
    if (t := rd.table(data, key)) is None:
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
        "max_tries": _DEFAULT_MAX_TRIES,
    }
    if "max_tries" in t:
        mt = t["max_tries"]
        if isinstance(mt, bool) or not isinstance(mt, int) or mt < 1:
            rd.add(f"{key}.max_tries: expected a positive integer, got {_show(mt)}")
            vals["max_tries"] = None
        else:
            vals["max_tries"] = mt
    if any(v is None for v in vals.values()):
        return None
    return RandomStart(**vals)


# the layout generator's settings (LayoutOptions) that may be left out, and their values;
# ``bays`` defaults to ``robots``. The bundled scenarios' workspace, obstacle radius (2 m) and
# antitarget gain (Scenario 2's 0.2); a 3 m clearance lets a platform (2 r1 = 2.68 m) through
# every gap; docs/scenarios.md, "Generated layouts"
LAYOUT_DEFAULTS: dict[str, Any] = {
    "obstacles": 1,
    "width": 28.0,
    "height": 28.0,
    "obstacle_radius": (1.0, 2.0),
    "clearance": 3.0,
    "facing": True,
    "antitarget_gain": 0.2,
    "margin": 0.05,
    "max_tries": 200,
}
_LAYOUT_KEYS = {"robots", "bays", *LAYOUT_DEFAULTS}


def _count(rd: _Reader, data: dict[str, Any], k: str, key: str, low: int) -> int | None:
    v = data[k]
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        rd.add(f"{_join(key, k)}: expected an integer >= {low}, got {_show(v)}")
        return None
    return v


def _read_layout_options(rd: _Reader, data: dict[str, Any], key: str, extra: set[str]) -> LayoutOptions | None:
    """The generator's settings from ``data`` (``extra`` names further allowed keys, read by the caller)."""
    rd.keys(data, key, {"robots"}, (_LAYOUT_KEYS - {"robots"}) | extra)
    t = {**LAYOUT_DEFAULTS, **{k: v for k, v in data.items() if k in _LAYOUT_KEYS}}
    # a Python caller may pass a tuple where a TOML file has an array
    t = {k: list(v) if isinstance(v, tuple) else v for k, v in t.items()}
    vals: dict[str, Any] = {
        "robots": _count(rd, t, "robots", key, 1) if "robots" in t else None,
        "obstacles": _count(rd, t, "obstacles", key, 0),
        "width": rd.number(t, "width", key, low=0.0, low_open=True),
        "height": rd.number(t, "height", key, low=0.0, low_open=True),
        "obstacle_radius": rd.vector(t, "obstacle_radius", key, 2, low=0.0, low_open=True),
        "clearance": rd.number(t, "clearance", key, low=0.0),
        "antitarget_gain": rd.number(t, "antitarget_gain", key, low=0.0),
        "margin": rd.number(t, "margin", key, low=0.0),
        "max_tries": _count(rd, t, "max_tries", key, 1),
        "facing": t["facing"] if isinstance(t["facing"], bool) else None,
    }
    if vals["facing"] is None:
        rd.add(f"{_join(key, 'facing')}: expected a boolean, got {_show(t['facing'])}")
    r = vals["obstacle_radius"]
    if r is not None and r[0] > r[1]:
        rd.add(f"{_join(key, 'obstacle_radius')}: interval must have low <= high, got {t['obstacle_radius']!r}")
        vals["obstacle_radius"] = None
    vals["bays"] = vals["robots"]
    if "bays" in t:
        vals["bays"] = _count(rd, t, "bays", key, 1)
        if vals["bays"] is not None and vals["robots"] is not None and vals["bays"] < vals["robots"]:
            rd.add(f"{_join(key, 'bays')}: must be >= robots = {vals['robots']} (a bay per robot), got {t['bays']!r}")
            vals["bays"] = None
    if any(v is None for v in vals.values()):
        return None
    return LayoutOptions(**vals)


def parse_layout_options(options: dict[str, Any], source: str = "generator options") -> LayoutOptions:
    """Check the layout generator's settings and fill in the defaults (:data:`LAYOUT_DEFAULTS`).

    :param options: ``robots`` (required) and any of the other :class:`LayoutOptions` fields.
    :param source: the label of the error message.
    :raises ScenarioError: naming every unknown key and bad value.
    """
    rd = _Reader()
    out = _read_layout_options(rd, dict(options), "", set())
    if rd.problems:
        raise ScenarioError(source, rd.problems)
    assert out is not None
    return out


def _read_generator(rd: _Reader, data: Any) -> GeneratorRecord | None:
    key = "generator"
    if (t := rd.table(data, key)) is None:
        return None
    opts = _read_layout_options(rd, t, key, {"seed"})
    seed = _count(rd, t, "seed", key, 0) if "seed" in t else None
    if "seed" not in t:
        rd.add("generator.seed: missing key")
    return GeneratorRecord(seed, opts) if seed is not None and opts is not None else None


def parse_family(text: str, source: str = "<string>") -> tuple[str, str, LayoutOptions]:
    """A layout-family file: ``name``, optional ``description`` and a ``[generate]`` table.

    :param text: the TOML text.
    :param source: the label of the error message.
    :return: ``(name, description, options)``.
    :raises ScenarioError: naming every malformed key and value of the file.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, [f"not valid TOML: {exc}"]) from None
    rd = _Reader()
    rd.keys(data, "", {"name", "generate"}, {"description"})
    name = rd.string(data, "name", "", nonempty=True)
    description = rd.string(data, "description", "") if "description" in data else ""
    opts = None
    if "generate" in data and (t := rd.table(data["generate"], "generate")) is not None:
        if "seed" in t:
            rd.add(f"generate.seed: a family draws a layout per seed, it has none, got {_show(t['seed'])}")
        opts = _read_layout_options(rd, t, "generate", {"seed"})
    if rd.problems:
        raise ScenarioError(source, rd.problems)
    assert name is not None and description is not None and opts is not None
    return name, description, opts


@dataclass
class _Parsed:
    """Pieces of a scenario as read, ``None`` where a piece is invalid (index = file index)."""

    workspace: Workspace | None = None
    dims: dict[str, float | None] = field(default_factory=dict)
    geom: RobotGeometry | None = None
    obstacles: list[Obstacle | None] = field(default_factory=list)
    robots: list[Robot | None] = field(default_factory=list)
    # per robot: {"start"/"target": (key used, its value as read)}
    position_keys: list[dict[str, tuple[str | None, Any]]] = field(default_factory=list)
    random_start: RandomStart | None = None
    random_start_data: dict[str, Any] = field(default_factory=dict)
    extra_bay_lines: tuple[tuple[float, float, float, float], ...] | None = ()


def _parse(data: dict[str, Any], source: str) -> Scenario:
    """Stage 1: keys, types, values and placement, every problem gathered."""
    rd = _Reader()
    rd.keys(data, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = rd.string(data, "name", "", nonempty=True)
    description = rd.string(data, "description", "") if "description" in data else ""

    p = _Parsed()
    if "workspace" in data:
        p.dims = _read_workspace(rd, data["workspace"])
        if p.dims["width"] is not None and p.dims["height"] is not None:
            p.workspace = Workspace(p.dims["width"], p.dims["height"])
    if "robot" in data:
        p.geom = _read_robot_geometry(rd, data["robot"])
    gains = None
    if "gains" in data and (t := rd.table(data["gains"], "gains")) is not None:
        gains = _read_gains(rd, t, "gains", None, partial=False)
    if "obstacles" in data:
        p.obstacles = _read_obstacles(rd, data["obstacles"])
    if "extra_bay_lines" in data:
        p.extra_bay_lines = _read_bay(rd, data["extra_bay_lines"], "extra_bay_lines")
    generator = _read_generator(rd, data["generator"]) if "generator" in data else None

    rob_data = data.get("robots", [])
    if "robots" in data and (not isinstance(rob_data, list) or len(rob_data) == 0):
        rd.add(f"robots: expected a non-empty array of tables [[robots]], got {_show(rob_data)}")
        rob_data = []
    for i, rdata in enumerate(rob_data):
        key = f"robots[{i}]"
        p.position_keys.append({"start": (None, None), "target": (None, None)})
        if (t := rd.table(rdata, key)) is None:
            p.robots.append(None)
            continue
        rd.keys(t, key, _ROBOTS_KEYS, {"gains"})
        rname = rd.string(t, "name", key, nonempty=True)
        start = target = bay = None
        if "start" in t:
            start, used = _read_start(rd, t["start"], f"{key}.start", p.geom)
            p.position_keys[i]["start"] = (used, t["start"][used] if used else None)
        if "target" in t:
            target, used = _read_target(rd, t["target"], f"{key}.target", p.geom)
            p.position_keys[i]["target"] = (used, t["target"][used] if used else None)
        if "bay" in t:
            bay = _read_bay(rd, t["bay"], f"{key}.bay")
        rgains = gains
        if "gains" in t:
            gt = rd.table(t["gains"], f"{key}.gains")
            rgains = _read_gains(rd, gt, f"{key}.gains", gains, partial=True) if gt is not None else None
        ok = None not in (rname, start, target, bay, rgains)
        p.robots.append(Robot(rname, start, target, bay, rgains) if ok else None)
    seen: dict[str, int] = {}
    for i, r in enumerate(p.robots):
        if r is None:
            continue
        if r.name in seen:
            rd.add(f"robots[{i}].name: duplicate robot name (robots[{seen[r.name]}] has it too), got {r.name!r}")
        else:
            seen[r.name] = i

    if "random_start" in data:
        p.random_start = _read_random_start(rd, data["random_start"])
        if isinstance(data["random_start"], dict):
            p.random_start_data = data["random_start"]

    rd.problems += _placement_problems(p)
    if rd.problems:
        raise ScenarioError(source, rd.problems)
    assert name is not None and description is not None and gains is not None
    assert p.workspace is not None and p.geom is not None
    assert p.extra_bay_lines is not None
    return Scenario(
        name,
        description,
        p.workspace,
        p.geom,
        gains,
        tuple(p.obstacles),  # type: ignore[arg-type]
        tuple(p.robots),  # type: ignore[arg-type]
        p.random_start,
        extra_bay_lines=p.extra_bay_lines,
        generator=generator,
        source=source,
    )


def _placement_problems(p: _Parsed) -> list[str]:
    """Impossible geometry visible without the avoidance functions.

    The workspace must exceed 2 (r1 + r2 + r3) both ways; start and target end-effectors,
    bay end points, obstacle centres and the random-start box must lie in the workspace.
    Checked on whatever pieces parsed, so these problems join the parsing ones.
    """
    if p.geom is None:
        return []
    problems: list[str] = []
    r1, r2, r3 = p.geom.protective_radii
    need = 2.0 * (r1 + r2 + r3)
    for k, eta in p.dims.items():
        if eta is not None and eta <= need:
            problems.append(
                f"workspace.{k}: workspace too small, it must exceed 2 (r1 + r2 + r3) = {need:.6g} m, got {eta!r}"
            )
    if problems or p.workspace is None:
        return problems  # everything else would be a consequence
    W, H = p.workspace.width, p.workspace.height
    box = f"[0, {W:g}] x [0, {H:g}]"

    def inside(x: float, y: float) -> bool:
        return 0.0 <= x <= W and 0.0 <= y <= H

    for i, r in enumerate(p.robots):
        if r is None:
            continue
        for what, ee in (("start", r.start.end_effector), ("target", r.target.end_effector)):
            if inside(*ee):
                continue
            used, pos = p.position_keys[i][what]
            shown = [round(v, 6) for v in ee]
            if used == "platform_center":
                problems.append(
                    f"robots[{i}].{what}.platform_center: the end-effector computed from it by (2.2), {shown}, "
                    f"lies outside the workspace {box}, got {list(pos)}"
                )
            else:
                problems.append(f"robots[{i}].{what}.end_effector: lies outside the workspace {box}, got {shown}")
        for s, seg in enumerate(r.bay):
            if not (inside(seg[0], seg[1]) and inside(seg[2], seg[3])):
                problems.append(f"robots[{i}].bay[{s}]: segment leaves the workspace {box}, got {list(seg)}")
    for s, seg in enumerate(p.extra_bay_lines or ()):
        if not (inside(seg[0], seg[1]) and inside(seg[2], seg[3])):
            problems.append(f"extra_bay_lines[{s}]: segment leaves the workspace {box}, got {list(seg)}")
    for l, o in enumerate(p.obstacles):
        if o is not None and not inside(*o.center):
            problems.append(f"obstacles[{l}].center: lies outside the workspace {box}, got {list(o.center)}")
    rs = p.random_start
    if rs is not None:
        for k, (lo, hi), size in (("platform_x", rs.platform_x, W), ("platform_y", rs.platform_y, H)):
            if lo < 0.0 or hi > size:
                problems.append(
                    f"random_start.{k}: interval leaves the workspace [0, {size:g}], got {p.random_start_data[k]!r}"
                )
        vmax = p.geom.max_speed
        if rs.speed[0] < -vmax or rs.speed[1] > vmax:
            problems.append(
                f"random_start.speed: interval must lie within [-max_speed, max_speed] = [{-vmax:g}, {vmax:g}], "
                f"got {p.random_start_data['speed']!r}"
            )
    return problems


# --------------------------------------------------------------------------- reading


def bundled_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    files = resources.files("mm_envs") / "scenarios"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def read_scenario_text(scenario: str | Path) -> tuple[str, str]:
    """The TOML text of a bundled scenario (by name) or a file (by path), and its source label.

    A string that is a bundled name (:func:`bundled_scenarios`) is that scenario, whatever
    the working directory holds (a folder left by ``simulate scenario1 --out scenario1``
    must not shadow it; a local file of that name is read as ``./scenario1`` or a
    :class:`~pathlib.Path`). Any other string that names an existing file, or ends in
    ``.toml``, is a path, and a :class:`~pathlib.Path` always is. Raises
    ``FileNotFoundError`` for an unknown name or path.
    """
    if not isinstance(scenario, (str, Path)):
        raise TypeError(f"scenario must be a bundled name, a path or a Scenario, got {scenario!r}")
    path = Path(scenario)
    if isinstance(scenario, str) and (
        scenario in bundled_scenarios() or not (scenario.endswith(".toml") or path.exists())
    ):
        names = bundled_scenarios()
        if scenario not in names:
            raise FileNotFoundError(
                f"unknown scenario {scenario!r}: no such file, and not one of the bundled scenarios {names}"
            )
        res = resources.files("mm_envs") / "scenarios" / f"{scenario}.toml"
        return res.read_text(encoding="utf-8"), f"{scenario!r} (bundled)"
    if not path.is_file():
        raise FileNotFoundError(f"scenario file {str(path)!r} does not exist or is not a file")
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            str(path),
            [
                f"not UTF-8 text (a TOML file must be UTF-8): byte {exc.start} is {exc.object[exc.start : exc.start + 1]!r}"
            ],
        ) from None


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Stage 1 of loading: parse TOML text and check keys, types, values and placement.

    Raises :class:`ScenarioError` naming every malformed key and value. Whether the start
    and target lie in D(L) is stage 2 (:func:`mm_envs.core.domain.check_scenario`).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, [f"not valid TOML: {exc}"]) from None
    return _parse(data, source)


def read_scenario(scenario: str | Path | Scenario) -> Scenario:
    """Stage 1 of loading a bundled scenario (by name) or a TOML file (by path); see
    :func:`read_scenario_text` and :func:`parse_scenario`. A :class:`Scenario` is returned as is."""
    if isinstance(scenario, Scenario):
        return scenario
    text, source = read_scenario_text(scenario)
    return parse_scenario(text, source)
