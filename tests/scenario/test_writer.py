"""The TOML writer (``scenario_to_toml``) and bay lines of no robot (``extra_bay_lines``) in files."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mm_envs
from mm_envs import loads_scenario
from mm_envs.core.avoidance import avoidance
from mm_envs.core.kinematics import body_centers
from mm_envs.core.layout import P_SEGMENTS, scenario_params
from mm_envs.scenario import Gains, ScenarioError, parse_scenario, read_scenario, scenario_to_toml

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

# a wall across the lower left of scenario1, away from every start, target and bay
LINE = [3.0, 10.0, 3.0, 12.0]


def with_lines(value: str, name: str = "scenario1") -> str:
    """The bundled scenario ``name`` with ``extra_bay_lines = <value>`` at the top level (before ``[workspace]``)."""
    return scenario_to_toml(read_scenario(name)).replace("[workspace]", f"extra_bay_lines = {value}\n\n[workspace]", 1)


def test_extra_bay_lines_are_avoided_like_bay_lines() -> None:
    sc = loads_scenario(with_lines(f"[{LINE}]"))
    assert sc.extra_bay_lines == (tuple(float(v) for v in LINE),)
    segs = scenario_params(sc)[P_SEGMENTS]
    assert segs.shape == (5, 4)  # two bays of two walls, then the line
    np.testing.assert_array_equal(segs[4], LINE)
    x = sc.initial_state()
    ls = avoidance(sc, x)["bay_lines"]
    assert ls.shape == (2, 3, 5)
    base = avoidance(read_scenario("scenario1"), x)["bay_lines"]
    np.testing.assert_array_equal(ls[..., :4], base)
    # LS of the vertical segment x = 3, y in [10, 12]: half the squared distance minus r_m^2
    c = body_centers(sc, x)
    near = np.stack([np.full(c.shape[:2], 3.0), np.clip(c[..., 1], 10.0, 12.0)], axis=-1)
    radii = np.array(sc.robot.protective_radii)
    expected = 0.5 * (np.sum((c - near) ** 2, axis=-1) - radii**2)
    np.testing.assert_allclose(ls[..., 4], expected, rtol=1e-12)


def test_a_start_on_a_line_names_it() -> None:
    sc = read_scenario("scenario1")
    x, y = sc.robots[0].start.end_effector
    with pytest.raises(ScenarioError) as err:
        loads_scenario(with_lines(f"[[{x - 5.0}, {y}, {x + 5.0}, {y}]]"))
    msgs = [p for p in err.value.problems if "extra_bay_lines[0]" in p]
    assert msgs and all("robots[0].start" in m and "'bay_lines'" in m for m in msgs)


@pytest.mark.parametrize(
    ("value", "key", "shown"),
    [
        ("3", "extra_bay_lines", "3"),
        ("[1.0, 2.0, 3.0, 4.0]", "extra_bay_lines", "expected an array of segments"),
        ("[[1.0, 2.0, 3.0]]", "extra_bay_lines[0]", "[1.0, 2.0, 3.0]"),
        ("[[1.0, nan, 3.0, 4.0]]", "extra_bay_lines[0][1]", "nan"),
        ("[[1.0, 2.0, 1.0, 2.0]]", "extra_bay_lines[0]", "zero-length"),
        ("[[1.0, 2.0, 30.0, 2.0]]", "extra_bay_lines[0]", "30.0"),
    ],
)
def test_bad_extra_bay_lines_give_one_problem_naming_the_key(value: str, key: str, shown: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(with_lines(value))
    assert len(err.value.problems) == 1, err.value.problems
    assert err.value.problems[0].startswith(f"{key}:") and shown in err.value.problems[0]


@pytest.mark.parametrize("name", mm_envs.bundled_scenarios())
def test_writer_round_trip_of_bundled_scenarios(name: str) -> None:
    sc = read_scenario(name)
    text = scenario_to_toml(sc)
    assert parse_scenario(text) == sc
    assert tomllib.loads(text)["name"] == name


def test_writer_round_trip_keeps_lines_and_gain_overrides() -> None:
    base = loads_scenario(with_lines(f"[{LINE}]", "random2"))
    own = dataclasses.replace(base.gains, moving=0.25, convergence=(1.0, 2.0, 3.0, 4.0))
    sc = dataclasses.replace(base, robots=(dataclasses.replace(base.robots[0], gains=own), base.robots[1]))
    text = scenario_to_toml(sc)
    assert "gains = { moving = 0.25, convergence = [1.0, 2.0, 3.0, 4.0] }" in text
    back = parse_scenario(text)
    assert back == sc and back.extra_bay_lines == base.extra_bay_lines and isinstance(back.robots[0].gains, Gains)
    assert back.random_start == sc.random_start


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=40), st.floats(min_value=0.0, max_value=1e6, allow_nan=False))
def test_writer_round_trip_of_any_description_and_value(text: str, zeta: float) -> None:
    base = read_scenario("scenario1")
    target = dataclasses.replace(base.robots[0].target, antitarget_gain=zeta)
    sc = dataclasses.replace(
        base, description=text, robots=(dataclasses.replace(base.robots[0], target=target), base.robots[1])
    )
    assert parse_scenario(scenario_to_toml(sc)) == sc


def test_writer_refuses_a_non_finite_value() -> None:
    sc = read_scenario("scenario1")
    bad = dataclasses.replace(sc, workspace=dataclasses.replace(sc.workspace, width=float("inf")))
    with pytest.raises(ValueError, match="finite"):
        scenario_to_toml(bad)
