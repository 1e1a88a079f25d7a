"""Scenario -> TOML: the file format of ``docs/scenarios.md``, read back to an equal Scenario.

:func:`scenario_to_toml` writes every value exactly (``repr`` of a float is the shortest string
that reads back to the same float), positions as ``end_effector``, angles as numbers, and a
robot's ``gains`` table only with the keys that differ from the shared ``[gains]``. So
``parse_scenario(scenario_to_toml(sc)) == sc`` for every valid ``sc`` (the ``source`` label
aside, which is not part of the data).
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from .schema import Gains, Scenario

__all__ = ["scenario_to_toml", "toml_value"]

_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:  # control characters must be escaped in TOML
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(value: Any) -> str:
    """``value`` (bool, int, finite float, str, or a list/tuple of them) as a TOML value.

    :param value: the value to write.
    :raises ValueError: for a non-finite float or a type TOML cannot hold here.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"a scenario holds finite numbers only, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} ({type(value).__name__}) as a TOML value")


def _inline(pairs: dict[str, Any]) -> str:
    return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in pairs.items()) + " }"


def _table(name: str, obj: Any) -> list[str]:
    return [f"[{name}]", *(f"{f.name} = {toml_value(getattr(obj, f.name))}" for f in fields(obj)), ""]


def scenario_to_toml(sc: Scenario) -> str:
    """The TOML text of ``sc``; :func:`~mm_envs.scenario.parse_scenario` reads it back to an equal Scenario.

    :param sc: the scenario to write.
    :return: the TOML document.
    """
    out = [f"name = {_string(sc.name)}", f"description = {_string(sc.description)}"]
    if sc.extra_bay_lines:  # a top-level key: before the first table
        out.append(f"extra_bay_lines = {toml_value(sc.extra_bay_lines)}")
    out.append("")
    out += _table("workspace", sc.workspace)
    out += _table("robot", sc.robot)
    out += _table("gains", sc.gains)
    for o in sc.obstacles:
        out += ["[[obstacles]]", f"center = {toml_value(o.center)}", f"radius = {toml_value(o.radius)}", ""]
    for r in sc.robots:
        s, t = r.start, r.target
        start = {"end_effector": s.end_effector, "angles": s.angles, "velocities": s.velocities}
        target = {
            "end_effector": t.end_effector,
            "radius": t.radius,
            "angles": t.angles,
            "antitarget_gain": t.antitarget_gain,
        }
        out += ["[[robots]]", f"name = {_string(r.name)}", f"start = {_inline(start)}", f"target = {_inline(target)}"]
        out.append(f"bay = {toml_value(r.bay)}")
        own = _gain_overrides(r.gains, sc.gains)
        if own:
            out.append(f"gains = {_inline(own)}")
        out.append("")
    if sc.random_start is not None:
        out += _table("random_start", sc.random_start)
    if sc.generator is not None:
        out += ["[generator]", f"seed = {sc.generator.seed}", *_table("generator", sc.generator.options)[1:]]
    return "\n".join(out)


def _gain_overrides(own: Gains, shared: Gains) -> dict[str, Any]:
    """The keys of a robot's gains that differ from the shared ``[gains]`` table."""
    return {f.name: getattr(own, f.name) for f in fields(own) if getattr(own, f.name) != getattr(shared, f.name)}
