"""Scenario files: the bundled scenarios, the loader's validation and random starts.

Bad files are built from a bundled scenario's parsed TOML: :func:`edit` changes one key
path (``"robots[0].target.angles[1]"``), :func:`dumps_toml` writes the dict back as
TOML and :func:`mm_envs.loads_scenario` must reject it with one problem per
defect that names the key path and the offending value.
"""

from __future__ import annotations

import importlib
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mm_envs
from mm_envs import loads_scenario
from mm_envs.core.avoidance import FAMILIES, avoidance
from mm_envs.core.domain import check_scenario
from mm_envs.core.kinematics import body_centers
from mm_envs.core.layout import TARGET_SIZE, scenario_params
from mm_envs.scenario import (
    Gains,
    Scenario,
    ScenarioError,
    end_effector_to_platform_center,
    funnel_bay,
    parse_angle,
    platform_center_to_end_effector,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PI = math.pi
PACKAGE_DIR = Path(mm_envs.__file__).parent / "scenarios"
USER_DIR = Path(__file__).resolve().parents[2] / "scenarios"
RANDOM = {"random1": 1, "random2": 2, "random4": 4}
BUNDLED = ["scenario1", "scenario2", *RANDOM]


# --------------------------------------------------------------------------- helpers


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        # JSON escapes control characters as \uXXXX, valid in TOML basic strings; TOML also
        # forbids a raw DEL, and non-BMP characters must stay literal (no surrogate pairs)
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def dumps_toml(data: dict[str, Any]) -> str:
    """A TOML document of ``data``: every top-level key a line, tables written inline."""
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in data.items())


def parsed(name: str) -> dict[str, Any]:
    """A fresh (mutable) dict of the bundled scenario ``name``."""
    return tomllib.loads((PACKAGE_DIR / f"{name}.toml").read_text(encoding="utf-8"))


DELETE = object()


def edit(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """Set (or, with ``DELETE``, remove) the key path ``a.b[0].c`` in ``data``; returns data."""
    tokens = [int(t[1:-1]) if t.startswith("[") else t for t in re.findall(r"\[\d+\]|[^.\[\]]+", path)]
    node = data
    for t in tokens[:-1]:
        node = node[t]
    if value is DELETE:
        del node[tokens[-1]]
    else:
        node[tokens[-1]] = value
    return data


def rejected(data: dict[str, Any]) -> ScenarioError:
    """The error of loading ``data``; every problem must start with a key path."""
    with pytest.raises(ScenarioError) as info:
        loads_scenario(dumps_toml(data), source="<test>")
    err = info.value
    assert err.problems, "a ScenarioError must list its problems"
    for p in err.problems:
        assert re.match(r"^[A-Za-z_][\w\-]*(\[\d+\])*(\.[A-Za-z_][\w\-]*(\[\d+\])*)*: \S", p), p
        assert p in str(err)
    return err


def only_problem(err: ScenarioError) -> str:
    assert len(err.problems) == 1, err.problems
    return err.problems[0]


def assert_names(problem: str, key: str, value: str) -> None:
    assert problem.startswith(f"{key}: "), problem
    assert value in problem.split(": ", 1)[1], problem


@pytest.fixture(scope="module")
def sc1() -> Scenario:
    return mm_envs.load_scenario("scenario1")


@pytest.fixture(scope="module")
def sc2() -> Scenario:
    return mm_envs.load_scenario("scenario2")


def _min_by_family(sc: Scenario, x: np.ndarray) -> dict[str, np.ndarray]:
    """Minimum of each family over everything but the leading batch axes of ``x``."""
    vals = avoidance(sc, x)
    lead = np.asarray(x).shape[:-2]
    return {f: (a.reshape(lead + (-1,)).min(axis=-1) if a.size else None) for f, a in vals.items()}


# --------------------------------------------------------------------------- bundled scenarios


def test_toml_writer_round_trips_scenario1(sc1):
    assert loads_scenario(dumps_toml(parsed("scenario1"))) == sc1


def test_bundled_scenarios_lists_them():
    names = mm_envs.bundled_scenarios()
    assert names == sorted(names)
    assert set(BUNDLED) <= set(names)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_loads_by_name_and_by_path(name):
    by_name = mm_envs.load_scenario(name)
    by_path = mm_envs.load_scenario(PACKAGE_DIR / f"{name}.toml")
    by_str_path = mm_envs.load_scenario(str(PACKAGE_DIR / f"{name}.toml"))
    assert isinstance(by_name, Scenario)
    assert by_name.name == name
    assert by_name == by_path == by_str_path
    assert mm_envs.load_scenario(by_name) is by_name


def test_a_bundled_name_wins_over_the_working_directory(tmp_path, monkeypatch):
    # a folder or a file named like a bundled scenario in the working directory shadows nothing
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenario1").mkdir()  # as left by `mm-envs simulate scenario1 --out scenario1`
    (tmp_path / "random1").write_text((PACKAGE_DIR / "random2.toml").read_text(encoding="utf-8"), encoding="utf-8")
    assert mm_envs.load_scenario("scenario1").name == "scenario1"
    assert mm_envs.load_scenario("random1").n_robots == 1
    # the local file is read when asked for as a path
    assert mm_envs.load_scenario(Path("random1")).n_robots == 2
    assert mm_envs.load_scenario("./random1").n_robots == 2


def test_each_bundled_scenario_is_kept_once():
    # the bundled files live in the package only; the top-level scenarios/ holds no copy
    bundled = {p.read_text(encoding="utf-8") for p in PACKAGE_DIR.glob("*.toml")}
    assert len(bundled) == len(BUNDLED) >= 5
    copies = [p.name for p in USER_DIR.glob("*.toml") if p.read_text(encoding="utf-8") in bundled]
    assert copies == [], copies


def test_scenario1_start_converts_platform_centre_by_2_2(sc1):
    x0 = sc1.initial_state()
    # robot 1: centre (5, 3), angles (0, pi/3, -2pi/3): e = c + l0/2 a(0) + l1 a(pi/3) + l2 a(-pi/3)
    np.testing.assert_allclose(x0[0, :2], [7.2, 3.0], atol=1e-12)
    np.testing.assert_allclose(x0[1, :2], [7.2, 25.0], atol=1e-12)
    np.testing.assert_allclose(x0[0, 2:], [0.0, PI / 3, -2 * PI / 3, 5.0, 0.3, 0.05, 0.05], atol=1e-15)
    # and the model's body centres give the platform centres of Table 1 back
    np.testing.assert_allclose(body_centers(sc1, x0)[:, 0], [[5.0, 3.0], [5.0, 25.0]], atol=1e-12)


def test_scenario2_uses_end_effector_starts_directly(sc2):
    x0 = sc2.initial_state()
    assert x0[:, :2].tolist() == [[5.0, 14.0], [14.0, 23.0], [23.0, 14.0], [14.0, 5.0]]
    np.testing.assert_allclose(x0[:, 2], [0.0, -PI / 2, PI, PI / 2])


@pytest.mark.parametrize("name", BUNDLED)
def test_initial_and_target_state_shapes(name):
    sc = mm_envs.load_scenario(name)
    n = sc.n_robots
    x0, xe = sc.initial_state(), sc.target_state()
    assert x0.shape == xe.shape == (n, 9)
    assert x0.dtype == xe.dtype == np.float64
    assert np.all(xe[:, 5:] == 0.0)
    assert len(sc.robot_names) == n


@pytest.mark.parametrize("name", BUNDLED)
def test_params_shapes(name):
    sc = mm_envs.load_scenario(name)
    n, q = sc.n_robots, len(sc.obstacles)
    K = sum(len(r.bay) for r in sc.robots)
    shapes = [a.shape for a in scenario_params(sc)]
    assert shapes == [(8,), (4,), (n, TARGET_SIZE), (n,), (n, 6), (n, 3), (n, 4), (q, 3), (K, 4), (3, 3), (6, K)]
    # the target rows: the target, the goal of L's attraction (the target's posture), no staged approach
    target = scenario_params(sc)[2]
    np.testing.assert_array_equal(target[:, 6:11], target[:, :5])
    assert not target[:, 11:].any()
    # the MDT structure of arrays: a1, b1, a2 - a1, b2 - b1, q1 = (a2 - a1) / |e|^2, q2
    seg, mdt = scenario_params(sc)[8], scenario_params(sc)[10]
    e = seg[:, 2:] - seg[:, :2]
    np.testing.assert_allclose(mdt[:2].T, seg[:, :2])
    np.testing.assert_allclose(mdt[2:4].T, e)
    np.testing.assert_allclose(mdt[4:6].T, e / np.sum(e**2, axis=1, keepdims=True))
    for a in scenario_params(sc):
        assert a.dtype == np.float64 and a.flags.c_contiguous and not a.flags.writeable
    g = sc.robot
    np.testing.assert_allclose(scenario_params(sc)[0][:3], [g.platform_length, *g.link_lengths])
    np.testing.assert_allclose(scenario_params(sc)[1], [10.0, 10.0 * math.tan(7 * PI / 18) / 2.0, 1.0, 1.0])


def test_protective_radii_of_table_2(sc1):
    r1, r2, r3 = sc1.robot.protective_radii
    assert r1 == pytest.approx(0.5 * math.hypot(2.4, 1.2))
    assert (r2, r3) == pytest.approx((0.6, 0.9))


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_bays_are_the_section_5_funnels(name):
    sc = mm_envs.load_scenario(name)
    for r in sc.robots:
        expected = funnel_bay(sc.robot, r.target.end_effector, r.target.angles)
        np.testing.assert_allclose(r.bay, expected, atol=1e-3)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_start_and_target_lie_inside_D_by_a_margin(name):
    sc = mm_envs.load_scenario(name)
    for x in (sc.initial_state(), sc.target_state()):
        for fam, m in _min_by_family(sc, x).items():
            assert m is None or float(m) > 0.0, fam


@pytest.mark.parametrize(
    ("name", "source", "robots"),
    [("random1", "scenario1", 1), ("random2", "scenario1", 2), ("random4", "scenario2", 4)],
)
def test_random_scenarios_reuse_the_paper_layouts(name, source, robots):
    sc, ref = mm_envs.load_scenario(name), mm_envs.load_scenario(source)
    assert sc.n_robots == robots
    assert (sc.workspace, sc.robot, sc.gains, sc.obstacles) == (ref.workspace, ref.robot, ref.gains, ref.obstacles)
    assert sc.robots == ref.robots[:robots]
    rs = sc.random_start
    assert rs is not None
    assert rs.heading == (-PI, PI)
    assert rs.margin == 0.05
    assert rs.link2[1] < 0.0  # th3 kept on one side of 0
    assert rs.platform_x[1] - rs.platform_x[0] >= 20.0 and rs.platform_y[1] - rs.platform_y[0] >= 20.0


# --------------------------------------------------------------------------- angles


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("-2*pi/3", -2 * PI / 3),
        ("pi", PI),
        ("-pi", -PI),
        ("3*pi/4", 3 * PI / 4),
        ("pi/3", PI / 3),
        ("7*pi/18", 7 * PI / 18),
        (" - 2 * pi / 3 ", -2 * PI / 3),
        ("0.5*pi", PI / 2),
        ("0*pi", 0.0),
        (0, 0.0),
        (1, 1.0),
        (-0.25, -0.25),
        (1.5707963267948966, PI / 2),
    ],
)
def test_valid_angles_parse(text, value):
    assert parse_angle(text) == pytest.approx(value, abs=1e-15)
    assert isinstance(parse_angle(text), float)


@given(k=st.integers(0, 50), m=st.integers(1, 50), neg=st.booleans())
def test_angle_strings_mean_k_pi_over_m(k, m, neg):
    text = f"{'-' if neg else ''}{k}*pi/{m}"
    assert parse_angle(text) == pytest.approx((-1 if neg else 1) * k * PI / m, rel=1e-15, abs=1e-15)


@pytest.mark.parametrize(
    "text", ["pi//3", "2pi", "pie", "", "pi/0", "--pi", "+pi", "pi/3x", "2*pi*3", "PI", "3.14", "pi/-3"]
)
def test_malformed_angle_strings_are_rejected_naming_key_and_value(text):
    err = rejected(edit(parsed("scenario1"), "robots[0].target.angles[1]", text))
    assert_names(only_problem(err), "robots[0].target.angles[1]", repr(text))
    with pytest.raises(ValueError, match=re.escape(repr(text))):
        parse_angle(text, "k")


def test_numbers_and_strings_give_the_same_angles(sc1):
    data = parsed("scenario1")
    edit(data, "robots[0].target.angles", [PI / 4, 0.7853981633974483, -PI / 2])
    edit(data, "robot.max_steering_angle", 7 * PI / 18)
    assert loads_scenario(dumps_toml(data)) == sc1


# --------------------------------------------------------------------------- bad keys and values


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        ("colour", "red", "colour"),
        ("workspace.depth", 3.0, "workspace.depth"),
        ("robot.wheel_base", 1.5, "robot.wheel_base"),
        ("gains.friction", 0.1, "gains.friction"),
        ("obstacles[0].height", 2.0, "obstacles[0].height"),
        ("robots[0].colour", "blue", "robots[0].colour"),
        ("robots[0].start.acceleration", [1.0, 2.0], "robots[0].start.acceleration"),
        ("robots[1].target.tolerance", 0.1, "robots[1].target.tolerance"),
        ("robots[1].gains", {"wals": 0.02}, "robots[1].gains.wals"),
    ],
)
def test_unknown_keys_are_rejected(path, value, key):
    err = rejected(edit(parsed("scenario1"), path, value))
    shown = repr(next(iter(value.values()))) if key != path else repr(value)
    assert_names(only_problem(err), key, shown)
    assert "unknown key" in err.problems[0]


def test_unknown_key_suggests_the_close_one():
    err = rejected(edit(parsed("scenario1"), "robots[0].target.raduis", 0.3))
    assert_names(only_problem(err), "robots[0].target.raduis", "0.3")
    assert "did you mean 'radius'?" in err.problems[0]


@pytest.mark.parametrize(
    "path",
    [
        "name",
        "workspace",
        "workspace.width",
        "robot.max_speed",
        "robot.link_lengths",
        "gains",
        "gains.convergence",
        "gains.walls",
        "robots",
        "robots[0].name",
        "robots[0].bay",
        "robots[0].target",
        "robots[0].target.radius",
        "robots[0].target.antitarget_gain",
        "robots[1].start.velocities",
        "robots[1].start.angles",
        "obstacles[0].radius",
    ],
)
def test_missing_keys_are_rejected(path):
    err = rejected(edit(parsed("scenario1"), path, DELETE))
    assert only_problem(err) == f"{path}: missing key"


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        ("name", 3, "name"),
        ("name", "", "name"),
        ("description", ["a"], "description"),
        ("workspace", 28.0, "workspace"),
        ("workspace.width", "28.0", "workspace.width"),
        ("workspace.height", True, "workspace.height"),
        ("robot.max_speed", False, "robot.max_speed"),
        ("robot.max_steering_angle", True, "robot.max_steering_angle"),
        ("robot.link_lengths", [1.2, 1.2, 1.2], "robot.link_lengths"),
        ("robot.link_lengths", 1.2, "robot.link_lengths"),
        ("robot.clearances", [0.2, 0.1], "robot.clearances"),
        ("robot.max_link_rates", [1.0, "1.0"], "robot.max_link_rates[1]"),
        ("gains.walls", [0.01], "gains.walls"),
        ("gains.angle_gains", [1.0, 1.0], "gains.angle_gains"),
        ("obstacles", {"center": [12.0, 15.0], "radius": 2.0}, "obstacles"),
        ("obstacles[0].center", [12.0, 15.0, 0.0], "obstacles[0].center"),
        ("robots", {"name": "mm1"}, "robots"),
        ("robots", [], "robots"),
        ("robots[0]", "mm1", "robots[0]"),
        ("robots[0].name", 1, "robots[0].name"),
        ("robots[0].start", "here", "robots[0].start"),
        ("robots[0].start.velocities", [5.0, 0.3], "robots[0].start.velocities"),
        ("robots[0].start.velocities[3]", "0.05", "robots[0].start.velocities[3]"),
        ("robots[0].start.platform_center", [5.0, True], "robots[0].start.platform_center[1]"),
        ("robots[0].start.angles", [0.0, "pi/3"], "robots[0].start.angles"),
        ("robots[0].target.end_effector", [26.4, "26.4"], "robots[0].target.end_effector[1]"),
        ("robots[0].target.radius", "0.25", "robots[0].target.radius"),
        ("robots[0].target.angles[0]", True, "robots[0].target.angles[0]"),
        ("robots[0].target.angles[0]", [1.0], "robots[0].target.angles[0]"),
        ("robots[0].target.antitarget_gain", "high", "robots[0].target.antitarget_gain"),
        ("robots[0].bay", [1.0, 2.0, 3.0, 4.0], "robots[0].bay"),
        ("robots[0].bay[0]", [19.867, 24.169, 24.817], "robots[0].bay[0]"),
        ("robots[0].bay[1][2]", "26.997", "robots[0].bay[1][2]"),
        ("robots[0].gains", 0.5, "robots[0].gains"),
    ],
)
def test_wrong_types_are_rejected(path, value, key):
    err = rejected(edit(parsed("scenario1"), path, value))
    # the offending value: the element when the key path points into the array
    shown = repr(value[int(key[-2])]) if key != path else repr(value)[:60]
    assert_names(only_problem(err), key, shown)


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("workspace.width", math.nan),
        ("workspace.height", math.inf),
        ("robot.max_speed", math.inf),
        ("robot.platform_length", -math.inf),
        ("robot.link_lengths[0]", math.nan),
        ("robot.max_steering_angle", math.nan),
        ("gains.walls", math.nan),
        ("gains.convergence[2]", math.inf),
        ("obstacles[0].radius", math.inf),
        ("obstacles[0].center[0]", math.nan),
        ("robots[0].start.velocities[0]", math.nan),
        ("robots[0].start.platform_center[1]", -math.inf),
        ("robots[0].start.angles[0]", math.nan),
        ("robots[1].target.end_effector[0]", math.inf),
        ("robots[1].target.radius", math.nan),
        ("robots[1].target.angles[2]", -math.inf),
        ("robots[1].bay[0][3]", math.nan),
    ],
)
def test_nan_and_inf_are_rejected(path, value):
    err = rejected(edit(parsed("scenario1"), path, value))
    assert_names(only_problem(err), path, repr(value))
    assert "finite" in err.problems[0]


@pytest.mark.parametrize("path", ["workspace.width", "robots[0].start.angles[2]", "obstacles[0].center[1]"])
def test_integers_too_large_for_a_float_are_rejected(path):
    err = rejected(edit(parsed("scenario1"), path, 10**400))
    p = only_problem(err)
    assert p.startswith(f"{path}: ") and "finite" in p and "1000" in p and len(p) < 250


@pytest.mark.parametrize(("path", "value"), [("robot.platform_length", 1e308), ("robot.clearances[1]", 1e308)])
def test_values_whose_derived_radii_overflow_are_rejected(path, value):
    p = only_problem(rejected(edit(parsed("scenario1"), path, value)))
    assert p.startswith("robot: ") and "1e+308" in p


def test_integers_are_accepted_where_floats_are_expected(sc1):
    data = parsed("scenario1")
    edit(data, "workspace.width", 28)
    edit(data, "robot.platform_length", 2)
    edit(data, "robot.max_link_rates", [1, 1])
    edit(data, "gains.convergence", [15, 15, 15, 15])
    edit(data, "gains.bay_lines", 1)
    edit(data, "obstacles[0].center", [12, 15])
    edit(data, "obstacles[0].radius", 2)
    edit(data, "robots[0].start.platform_center", [5, 3])
    edit(data, "robots[0].start.angles[0]", 0)
    edit(data, "robots[0].start.velocities", [5, 0.3, 0.05, 0.05])
    sc = loads_scenario(dumps_toml(data))
    assert sc == sc1
    assert isinstance(sc.workspace.width, float) and isinstance(sc.obstacles[0].radius, float)
    assert all(isinstance(v, float) for v in sc.robots[0].start.end_effector)


def test_description_is_optional():
    sc = loads_scenario(dumps_toml(edit(parsed("scenario1"), "description", DELETE)))
    assert sc.description == ""


@pytest.mark.parametrize("how", ["deleted", "empty"])
def test_obstacles_are_optional(how, sc1):
    data = parsed("scenario1")
    edit(data, "obstacles", DELETE if how == "deleted" else [])
    sc = loads_scenario(dumps_toml(data))
    assert sc.obstacles == ()
    assert scenario_params(sc)[7].shape == (0, 3)
    np.testing.assert_array_equal(sc.initial_state(), sc1.initial_state())
    vals = avoidance(sc, sc.initial_state())
    assert vals["obstacles"].shape == (2, 3, 0)
    np.testing.assert_array_equal(vals["walls"], avoidance(sc1, sc1.initial_state())["walls"])


def test_zero_length_bay_segment():
    err = rejected(edit(parsed("scenario1"), "robots[0].bay[1]", [24.0, 20.0, 24.0, 20.0]))
    assert_names(only_problem(err), "robots[0].bay[1]", "[24.0, 20.0, 24.0, 20.0]")
    assert "zero-length" in err.problems[0]


def test_empty_bay_is_allowed():
    sc = loads_scenario(dumps_toml(edit(parsed("scenario1"), "robots[1].bay", [])))
    assert sc.robots[1].bay == ()
    assert scenario_params(sc)[8].shape == (2, 4)


def test_bay_leaving_the_workspace():
    err = rejected(edit(parsed("scenario1"), "robots[1].bay[0][2]", 28.5))
    assert_names(only_problem(err), "robots[1].bay[0]", "28.5")


@pytest.mark.parametrize(
    ("path", "value", "key", "shown"),
    [
        ("obstacles[0].radius", -2.0, "obstacles[0].radius", "-2.0"),
        ("obstacles[0].radius", 0.0, "obstacles[0].radius", "0.0"),
        ("robots[0].target.radius", -0.25, "robots[0].target.radius", "-0.25"),
        ("robots[0].target.radius", 0, "robots[0].target.radius", "0"),
        ("robot.platform_width", -1.0, "robot.platform_width", "-1.0"),
        ("robot.link_lengths[1]", 0.0, "robot.link_lengths[1]", "0.0"),
        ("robot.clearances[2]", -0.3, "robot.clearances[2]", "-0.3"),
        ("robot.max_speed", 0.0, "robot.max_speed", "0.0"),
        ("robot.max_link_rates[0]", -1.0, "robot.max_link_rates[0]", "-1.0"),
        ("robot.max_steering_angle", "pi/2", "robot.max_steering_angle", "'pi/2'"),
        ("robot.max_steering_angle", 0.0, "robot.max_steering_angle", "0.0"),
        ("workspace.width", -28.0, "workspace.width", "-28.0"),
        ("gains.walls", -0.01, "gains.walls", "-0.01"),
        ("gains.angle_gains[1]", -1.0, "gains.angle_gains[1]", "-1.0"),
        ("gains.convergence[1]", 0.0, "gains.convergence[1]", "0.0"),
        ("gains.convergence[0]", -15.0, "gains.convergence[0]", "-15.0"),
        ("robots[0].gains", {"convergence": [15.0, 15.0, 15.0, 0]}, "robots[0].gains.convergence[3]", "0"),
        ("robots[1].gains", {"speeds": -0.1}, "robots[1].gains.speeds", "-0.1"),
        ("robots[0].target.antitarget_gain", -0.1, "robots[0].target.antitarget_gain", "-0.1"),
    ],
)
def test_out_of_range_values(path, value, key, shown):
    err = rejected(edit(parsed("scenario1"), path, value))
    assert_names(only_problem(err), key, shown)


def test_zero_angle_gain_is_allowed():
    sc = loads_scenario(dumps_toml(edit(parsed("scenario1"), "gains.angle_gains", [1.0, 0.0, 1.0])))
    assert sc.gains.angle_gains == (1.0, 0.0, 1.0)


def test_workspace_too_small(sc1):
    r1, r2, r3 = sc1.robot.protective_radii
    need = 2.0 * (r1 + r2 + r3)
    for width in (need, need - 0.1, 1.0):
        err = rejected(edit(parsed("scenario1"), "workspace.width", width))
        assert_names(only_problem(err), "workspace.width", repr(width))
        assert "too small" in err.problems[0]
    err = rejected(edit(edit(parsed("scenario1"), "workspace.width", 5.0), "workspace.height", 4.0))
    assert [p.split(":")[0] for p in err.problems] == ["workspace.width", "workspace.height"]


@pytest.mark.parametrize(
    ("robot", "what", "position", "key", "shown"),
    [
        (0, "start", {"end_effector": [-1.0, 3.0]}, "robots[0].start.end_effector", "[-1.0, 3.0]"),
        (1, "start", {"end_effector": [7.2, 28.5]}, "robots[1].start.end_effector", "[7.2, 28.5]"),
        (0, "start", {"platform_center": [27.5, 3.0]}, "robots[0].start.platform_center", "[29.7, 3.0]"),
        (0, "target", {"end_effector": [26.4, 28.01]}, "robots[0].target.end_effector", "[26.4, 28.01]"),
        (1, "target", {"end_effector": [-0.5, 2.0]}, "robots[1].target.end_effector", "[-0.5, 2.0]"),
    ],
)
def test_end_effector_outside_the_workspace(robot, what, position, key, shown):
    data = parsed("scenario1")
    table = data["robots"][robot][what]
    for k in ("platform_center", "end_effector"):
        table.pop(k, None)
    table.update(position)
    err = rejected(data)
    assert_names(only_problem(err), key, shown)
    assert "outside the workspace" in err.problems[0]


def test_obstacle_centre_outside_the_workspace():
    err = rejected(edit(parsed("scenario1"), "obstacles[0].center", [30.0, 15.0]))
    assert_names(only_problem(err), "obstacles[0].center", "[30.0, 15.0]")


@pytest.mark.parametrize("what", ["start", "target"])
def test_both_platform_center_and_end_effector(what):
    data = parsed("scenario1")
    table = data["robots"][1][what]
    table["platform_center"] = [5.0, 25.0]
    table["end_effector"] = [7.2, 25.0]
    err = rejected(data)
    p = only_problem(err)
    assert p.startswith(f"robots[1].{what}: ")
    assert "platform_center = [5.0, 25.0]" in p and "end_effector = [7.2, 25.0]" in p


@pytest.mark.parametrize("what", ["start", "target"])
def test_neither_platform_center_nor_end_effector(what):
    data = parsed("scenario1")
    table = data["robots"][0][what]
    table.pop("platform_center", None)
    table.pop("end_effector", None)
    p = only_problem(rejected(data))
    assert p.startswith(f"robots[0].{what}: missing key")


def test_target_may_give_the_platform_centre(sc1):
    data = parsed("scenario1")
    t = sc1.robots[1].target
    centre = end_effector_to_platform_center(t.end_effector, t.angles, sc1.robot)
    del data["robots"][1]["target"]["end_effector"]
    data["robots"][1]["target"]["platform_center"] = list(centre)
    sc = loads_scenario(dumps_toml(data))
    np.testing.assert_allclose(sc.robots[1].target.end_effector, t.end_effector, atol=1e-12)
    np.testing.assert_allclose(body_centers(sc, sc.target_state())[1, 0], centre, atol=1e-12)


def test_platform_center_conversion_is_vectorised(sc1):
    rng = np.random.default_rng(3)
    centres, angles = rng.uniform(-5, 5, (7, 2)), rng.uniform(-3, 3, (7, 3))
    batch = platform_center_to_end_effector(centres, angles, sc1.robot)
    assert batch.shape == (7, 2)
    for c, a, e in zip(centres, angles, batch, strict=True):
        np.testing.assert_allclose(platform_center_to_end_effector(tuple(c), tuple(a), sc1.robot), e, atol=1e-12)
        np.testing.assert_allclose(end_effector_to_platform_center(tuple(e), tuple(a), sc1.robot), c, atol=1e-12)


def test_duplicate_robot_names():
    p = only_problem(rejected(edit(parsed("scenario1"), "robots[1].name", "mm1")))
    assert_names(p, "robots[1].name", "'mm1'")
    assert "robots[0]" in p


# --------------------------------------------------------------------------- outside D(L)


def _start_state(sc: Scenario, robot: int, table: dict[str, Any]) -> np.ndarray:
    """The joint start of ``sc`` with robot ``robot``'s start table replaced by ``table``."""
    x = sc.initial_state()
    angles = tuple(parse_angle(a) for a in table["angles"])
    if "platform_center" in table:
        ee = platform_center_to_end_effector(tuple(table["platform_center"]), angles, sc.robot)
    else:
        ee = tuple(table["end_effector"])
    x[robot] = [*ee, *angles, *table["velocities"]]
    return x


_BASE_START = {"angles": [0.0, "pi/3", "-2*pi/3"], "velocities": [5.0, 0.3, 0.05, 0.05]}


@pytest.mark.parametrize(
    ("robot", "change", "family", "key", "detail"),
    [
        (0, {"platform_center": [12.0, 15.0]}, "obstacles", "robots[0].start", "platform vs obstacles[0]"),
        (0, {"platform_center": [0.8, 3.0]}, "walls", "robots[0].start", "platform vs the left wall"),
        (1, {"platform_center": [5.0, 27.2]}, "walls", "robots[1].start", "upper wall"),
        (0, {"platform_center": [22.342, 25.583]}, "bay_lines", "robots[0].start", "robots[0].bay[0] (its own bay)"),
        (1, {"platform_center": [5.5, 3.5]}, "moving", "robots[0].start", "of robots[1] ('mm2')"),
        (0, {"velocities": [10.0, 0.3, 0.05, 0.05]}, "speeds", "robots[0].start.velocities[0]", "|v| = 10"),
        (0, {"velocities": [-12.0, 0.3, 0.05, 0.05]}, "speeds", "robots[0].start.velocities[0]", "|v| = 12"),
        (1, {"velocities": [5.0, 0.3, -1.0, 0.05]}, "speeds", "robots[1].start.velocities[2]", "|w2| = 1"),
        (0, {"angles": [0.0, "pi/3", 0.0]}, "singularities", "robots[0].start.angles[2]", "th3 = 0"),
        (0, {"angles": [0.0, "pi/3", "-pi"]}, "singularities", "robots[0].start.angles[2]", "pi - |th3|"),
        (1, {"angles": [0.0, "pi/2", "-2*pi/3"]}, "singularities", "robots[1].start.angles[1]", "th2 = 1.5708"),
    ],
)
def test_start_outside_D_names_family_robot_and_value(sc1, robot, change, family, key, detail):
    data = parsed("scenario1")
    table = {**data["robots"][robot]["start"], **change}
    if "end_effector" in change:
        table.pop("platform_center", None)
    data["robots"][robot]["start"] = table
    err = rejected(data)
    p = only_problem(err)
    assert p.startswith(f"{key}: start state of robot ")
    assert f"avoidance family {family!r}" in p and detail in p
    owner = int(key[7])
    assert f"robot {owner} ({sc1.robots[owner].name!r})" in p
    # the value shown is the family's minimum for that robot
    x = _start_state(sc1, robot, table)
    arr = avoidance(sc1, x)[family][owner]
    assert p.endswith(f"got {float(arr.min()):.6g}"), (p, float(arr.min()))


def test_start_inside_another_robots_antitarget(sc1):
    data = parsed("scenario1")
    other = data["robots"][1]["target"]
    data["robots"][0]["start"] = {
        "end_effector": other["end_effector"],
        "angles": other["angles"],
        "velocities": [0.0, 0.0, 0.0, 0.0],
    }
    err = rejected(data)
    p = only_problem(err)
    assert p.startswith("robots[0].start: start state of robot 0 ('mm1')")
    assert "'antitargets'" in p and "the target of robots[1] ('mm2')" in p


def test_one_problem_per_object_not_per_body():
    """A platform deep in the obstacle drags every body in: still one problem."""
    data = parsed("scenario1")
    data["robots"][0]["start"]["platform_center"] = [12.0, 15.0]
    data["robots"][0]["start"]["angles"] = [0.0, 0.0, "-pi/2"]
    data["robots"][0]["start"]["velocities"] = [0.0, 0.0, 0.0, 0.0]
    assert len(rejected(data).problems) == 1


@pytest.mark.parametrize(
    ("path", "value", "family", "key"),
    [
        ("robots[0].target.end_effector", [12.0, 15.0], "obstacles", "robots[0].target"),
        ("robots[1].target.end_effector", [13.5, 16.0], "obstacles", "robots[1].target"),
        ("robots[0].target.angles[2]", 0.0, "singularities", "robots[0].target.angles[2]"),
        ("robots[0].target.angles[1]", "-pi/2", "singularities", "robots[0].target.angles[1]"),
        ("robots[0].target.end_effector", [27.8, 27.8], "walls", "robots[0].target"),
    ],
)
def test_target_outside_D(path, value, family, key):
    err = rejected(edit(parsed("scenario1"), path, value))
    hits = [p for p in err.problems if p.startswith(f"{key}: target posture") and f"{family!r}" in p]
    assert hits, err.problems


def test_two_targets_on_top_of_each_other():
    data = parsed("scenario1")
    data["robots"][1]["target"]["end_effector"] = data["robots"][0]["target"]["end_effector"]
    data["robots"][1]["target"]["angles"] = data["robots"][0]["target"]["angles"]
    err = rejected(data)
    text = str(err)
    assert "robots[0].target" in text and "robots[1].target" in text and "'antitargets'" in text


def test_several_problems_in_one_file_are_reported_together():
    data = parsed("scenario1")
    edit(data, "colour", "red")
    edit(data, "robots[0].target.angles[1]", "pi//3")
    edit(data, "obstacles[0].radius", -2.0)
    edit(data, "robots[1].start.velocities", DELETE)
    edit(data, "gains.convergence[3]", 0.0)
    edit(data, "robots[0].name", 5)
    edit(data, "workspace.height", 3.0)
    err = rejected(data)
    keys = sorted(p.split(": ")[0] for p in err.problems)
    assert keys == sorted(
        [
            "colour",
            "robots[0].target.angles[1]",
            "obstacles[0].radius",
            "robots[1].start.velocities",
            "gains.convergence[3]",
            "robots[0].name",
            "workspace.height",
        ]
    )
    assert f"{len(keys)} problem(s)" in str(err)


def test_robot_gains_are_checked_even_when_the_shared_gains_are_invalid():
    data = parsed("scenario1")
    edit(data, "gains.walls", -1.0)
    edit(data, "robots[0].gains", {"foo": 1.0, "speeds": math.nan})
    keys = sorted(p.split(": ")[0] for p in rejected(data).problems)
    assert keys == ["gains.walls", "robots[0].gains.foo", "robots[0].gains.speeds"]


def _key_paths(node: Any, prefix: str = "") -> list[str]:
    """Every key path in a parsed TOML document, tables and array elements included."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
    for k, v in items:
        path = f"{prefix}[{k}]" if isinstance(k, int) else (f"{prefix}.{k}" if prefix else k)
        out.append(path)
        out += _key_paths(v, path)
    return out


_PATHS = _key_paths(parsed("random2"))
_TOML_SCALARS = st.one_of(
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["pi", "-pi/2", "pi//3", "2pi"]),
)
_TOML_VALUES = st.recursive(
    _TOML_SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.sampled_from(["a", "radius", "center", "x"]), inner, max_size=3)
    ),
    max_leaves=6,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    edits=st.lists(st.tuples(st.sampled_from(_PATHS), st.one_of(st.just(DELETE), _TOML_VALUES)), min_size=1, max_size=3)
)
def test_any_mutation_loads_or_raises_a_scenario_error(edits):
    data = parsed("random2")
    for path, value in edits:
        try:
            edit(data, path, value)
        except (KeyError, IndexError, TypeError):
            pass  # the path no longer exists after an earlier edit
    try:
        text = dumps_toml(data)
    except TypeError:
        return
    try:
        sc = loads_scenario(text)
    except ScenarioError as err:
        assert err.problems
        for p in err.problems:
            assert re.match(r"^[A-Za-z_][\w\-]*(\[\d+\])*(\.[A-Za-z_][\w\-]*(\[\d+\])*)*: \S", p), p
    else:
        assert sc.initial_state().shape == (sc.n_robots, 9)
        assert np.all(np.isfinite(sc.initial_state()))


# --------------------------------------------------------------------------- gains overrides


def test_partial_robot_gains_override(sc1):
    data = parsed("scenario1")
    edit(data, "robots[1].gains", {"walls": 0.02, "angle_gains": [1.0, 0.0, 2]})
    sc = loads_scenario(dumps_toml(data))
    assert sc.robots[0].gains == sc.gains == sc1.gains
    g = sc.robots[1].gains
    assert isinstance(g, Gains)
    assert (g.walls, g.angle_gains) == (0.02, (1.0, 0.0, 2.0))
    assert (g.obstacles, g.bay_lines, g.moving, g.speeds, g.convergence) == (
        0.5,
        1.0,
        0.5,
        0.1,
        (15.0, 15.0, 15.0, 15.0),
    )
    np.testing.assert_allclose(scenario_params(sc)[4][1], [0.02, 0.5, 1.0, 0.5, 0.5, 0.1])
    np.testing.assert_allclose(scenario_params(sc)[5], [[1.0, 1.0, 1.0], [1.0, 0.0, 2.0]])
    np.testing.assert_array_equal(scenario_params(sc)[4][0], scenario_params(sc1)[4][0])


def test_empty_robot_gains_table_changes_nothing(sc1):
    assert loads_scenario(dumps_toml(edit(parsed("scenario1"), "robots[0].gains", {}))) == sc1


# --------------------------------------------------------------------------- random_start


def test_random_start_table_is_read():
    sc = loads_scenario(dumps_toml(parsed("random2")))
    rs = sc.random_start
    assert rs.platform_x == (2.0, 26.0) and rs.heading == (-PI, PI)
    assert rs.link2 == (-2.5, -0.3) and rs.speed == (0.0, 2.0) and rs.margin == 0.05
    data = edit(parsed("random2"), "random_start.max_tries", DELETE)
    assert loads_scenario(dumps_toml(data)).random_start.max_tries == 10000
    assert mm_envs.load_scenario("scenario1").random_start is None


@pytest.mark.parametrize(
    ("path", "value", "key", "shown"),
    [
        ("random_start.seed", 3, "random_start.seed", "3"),
        ("random_start.platform_x", [26.0, 2.0], "random_start.platform_x", "[26.0, 2.0]"),
        ("random_start.link2", [-0.3, -2.5], "random_start.link2", "[-0.3, -2.5]"),
        ("random_start.link2", ["-2.5", -0.3], "random_start.link2[0]", "'-2.5'"),
        ("random_start.heading", ["pi", "-pi"], "random_start.heading", "['pi', '-pi']"),
        ("random_start.speed", [2.0, 0.0], "random_start.speed", "[2.0, 0.0]"),
        ("random_start.platform_y", [2.0], "random_start.platform_y", "[2.0]"),
        ("random_start.heading", ["-pi", "tau"], "random_start.heading[1]", "'tau'"),
        ("random_start.link1", [-1.0, math.nan], "random_start.link1[1]", "nan"),
        ("random_start.margin", -0.05, "random_start.margin", "-0.05"),
        ("random_start.margin", "0.05", "random_start.margin", "'0.05'"),
        ("random_start.max_tries", 0, "random_start.max_tries", "0"),
        ("random_start.max_tries", 10.5, "random_start.max_tries", "10.5"),
        ("random_start.max_tries", True, "random_start.max_tries", "True"),
        ("random_start.platform_x", [-1.0, 26.0], "random_start.platform_x", "[-1.0, 26.0]"),
        ("random_start.platform_y", [2.0, 30.0], "random_start.platform_y", "[2.0, 30.0]"),
        ("random_start.speed", [0.0, 11.0], "random_start.speed", "[0.0, 11.0]"),
        ("random_start", [1, 2], "random_start", "[1, 2]"),
    ],
)
def test_random_start_is_validated(path, value, key, shown):
    err = rejected(edit(parsed("random2"), path, value))
    assert_names(only_problem(err), key, shown)


@pytest.mark.parametrize("key", ["platform_x", "platform_y", "heading", "link1", "link2", "speed", "margin"])
def test_random_start_missing_keys(key):
    err = rejected(edit(parsed("random2"), f"random_start.{key}", DELETE))
    assert only_problem(err) == f"random_start.{key}: missing key"


def test_a_point_interval_is_allowed():
    data = edit(parsed("random1"), "random_start.speed", [1.0, 1.0])
    sc = loads_scenario(dumps_toml(data))
    assert np.all(mm_envs.sample_start(sc, np.random.default_rng(0))[:, 5] == 1.0)


# --------------------------------------------------------------------------- sample_start


@pytest.mark.parametrize("name", list(RANDOM))
def test_sample_start_is_reproducible(name):
    sc = mm_envs.load_scenario(name)
    a = [mm_envs.sample_start(sc, np.random.default_rng(42)) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    rng = np.random.default_rng(42)
    seq1 = [mm_envs.sample_start(sc, rng) for _ in range(3)]
    rng = np.random.default_rng(42)
    seq2 = [mm_envs.sample_start(sc, rng) for _ in range(3)]
    np.testing.assert_array_equal(seq1, seq2)
    assert not np.array_equal(seq1[0], seq1[1])
    assert not np.array_equal(a[0], mm_envs.sample_start(sc, np.random.default_rng(43)))


@pytest.mark.parametrize("name", list(RANDOM))
def test_sample_start_lies_in_D_by_margin_and_in_the_box(name):
    sc = mm_envs.load_scenario(name)
    rs = sc.random_start
    rng = np.random.default_rng(7)
    xs = np.stack([mm_envs.sample_start(sc, rng) for _ in range(30)])
    assert xs.shape == (30, sc.n_robots, 9) and xs.dtype == np.float64
    for fam, m in _min_by_family(sc, xs).items():
        assert m is None or np.all(m > rs.margin), fam
    centres = body_centers(sc, xs)[..., 0, :]
    assert np.all((centres[..., 0] >= rs.platform_x[0]) & (centres[..., 0] <= rs.platform_x[1]))
    assert np.all((centres[..., 1] >= rs.platform_y[0]) & (centres[..., 1] <= rs.platform_y[1]))
    for col, (lo, hi) in zip((2, 3, 4, 5), (rs.heading, rs.link1, rs.link2, rs.speed), strict=True):
        assert np.all((xs[..., col] >= lo) & (xs[..., col] <= hi))
    assert np.all(xs[..., 6:] == 0.0)
    # draws spread over the box rather than sticking to one spot
    assert np.ptp(centres[..., 0]) > 8.0 and np.ptp(centres[..., 1]) > 8.0
    # a sampled start is a valid start
    assert np.array_equal(mm_envs.with_start(sc, xs[0]).initial_state(), xs[0])


def test_sample_start_checks_candidates_in_batches(monkeypatch):
    sc = mm_envs.load_scenario("random4")
    calls: list[tuple[int, ...]] = []
    module = importlib.import_module("mm_envs.core.domain")  # where sample_start looks the D(L) test up
    inside = module.inside_domain

    def counting(scenario, x, margin=0.0):
        calls.append(np.shape(x))
        return inside(scenario, x, margin)

    monkeypatch.setattr(module, "inside_domain", counting)
    rng = np.random.default_rng(5)
    for _ in range(10):
        mm_envs.sample_start(sc, rng)
    assert calls and all(len(s) == 3 and s[0] >= 64 and s[1:] == (4, 9) for s in calls), calls
    assert len(calls) <= 30


def test_sample_start_without_random_start_raises(sc1):
    with pytest.raises(ValueError, match="random_start"):
        mm_envs.sample_start(sc1, np.random.default_rng(0))


def test_sample_start_gives_up_after_max_tries():
    data = parsed("random2")
    edit(data, "random_start.margin", 1e6)
    edit(data, "random_start.max_tries", 300)
    sc = loads_scenario(dumps_toml(data))
    with pytest.raises(RuntimeError, match="300 tries"):
        mm_envs.sample_start(sc, np.random.default_rng(0))


# --------------------------------------------------------------------------- with_start and loading


def test_with_start_accepts_a_state_inside_D(sc1):
    x = sc1.initial_state()
    x[0, 5] = 1.0
    new = mm_envs.with_start(sc1, x)
    np.testing.assert_array_equal(new.initial_state(), x)
    assert sc1.initial_state()[0, 5] == 5.0  # the original is unchanged
    assert all(isinstance(v, float) for v in new.robots[0].start.velocities)


@pytest.mark.parametrize(
    ("robot", "col", "value", "family"),
    [(0, 4, 0.0, "singularities"), (1, 5, 10.5, "speeds"), (0, 0, 12.0, "obstacles"), (1, 1, 0.2, "walls")],
)
def test_with_start_outside_D_raises(sc1, robot, col, value, family):
    x = sc1.initial_state()
    x[robot, col] = value
    if family == "obstacles":
        x[robot, 1] = 15.0
    with pytest.raises(ScenarioError) as info:
        mm_envs.with_start(sc1, x)
    assert any(p.startswith(f"robots[{robot}].start") and f"{family!r}" in p for p in info.value.problems)


def test_with_start_rejects_bad_shapes_and_non_finite_states(sc1):
    with pytest.raises(ValueError, match=r"\(2, 9\)"):
        mm_envs.with_start(sc1, np.zeros((3, 9)))
    x = sc1.initial_state()
    x[1, 6] = math.nan
    with pytest.raises(ScenarioError, match=r"robots\[1\]\.start: state must be finite"):
        mm_envs.with_start(sc1, x)


def test_unknown_scenario_name():
    with pytest.raises(FileNotFoundError, match="scenario7"):
        mm_envs.load_scenario("scenario7")
    with pytest.raises(FileNotFoundError, match="no_such.toml"):
        mm_envs.load_scenario("no_such.toml")
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        mm_envs.load_scenario(Path("/nonexistent/nothing_here.toml"))
    with pytest.raises(TypeError):
        mm_envs.load_scenario(3)


def test_invalid_toml_syntax(tmp_path):
    text = (PACKAGE_DIR / "scenario1.toml").read_text().replace("width = 28.0", "width = = 28.0")
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text)
    assert only_problem(info.value).startswith("not valid TOML")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[workspace\n")
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        mm_envs.load_scenario(bad)
    assert str(bad) in str(info.value)


def test_loading_from_a_user_file_reports_the_path(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(dumps_toml(edit(parsed("scenario2"), "robots[3].target.radius", -1.0)))
    with pytest.raises(ScenarioError) as info:
        mm_envs.load_scenario(path)
    assert info.value.source == str(path)
    assert_names(only_problem(info.value), "robots[3].target.radius", "-1.0")


def test_families_cover_every_avoidance_key(sc2):
    assert set(avoidance(sc2, sc2.initial_state())) == set(FAMILIES)


# --------------------------------------------------------------------------- robot subsets


@pytest.mark.parametrize("name", ["scenario1", "scenario2", "random2", "random4"])
def test_every_single_robot_subset_is_a_valid_scenario(name):
    sc = mm_envs.load_scenario(name)
    for i in range(sc.n_robots):
        sub = check_scenario(sc.subset([i]))  # stage 2: start and target still in D(L)
        assert sub.n_robots == 1 and sub.robots[0] == sc.robots[i]
        assert sub.name == f"{name}[{sc.robots[i].name}]"
        assert sub.random_start == sc.random_start
        np.testing.assert_array_equal(sub.initial_state(), sc.initial_state()[[i]])
        # the workspace keeps every bay line: the removed robots' bays are bay lines of no robot
        assert sorted(sub.segments) == sorted(sc.segments)
        assert sub.extra_bay_lines == tuple(s for j, r in enumerate(sc.robots) if j != i for s in r.bay)
        assert scenario_params(sub)[8].shape == scenario_params(sc)[8].shape  # P_SEGMENTS


def test_subset_keeps_the_scenarios_order_and_takes_names_and_indices():
    sc = mm_envs.load_scenario("random4")
    a = sc.subset([2, "mm1"])
    assert a.robot_names == ("mm1", "mm3") and a.name == "random4[mm1,mm3]"
    assert a == sc.subset(["mm3", 0]) == sc.subset((0, 2))
    assert sc.subset(range(4)) is sc  # every robot: the scenario itself
    # a subset of a subset is the subset of the original
    assert a.subset(["mm3"]).robots == sc.subset([2]).robots
    assert sorted(a.subset(["mm3"]).segments) == sorted(sc.segments)


def test_subset_removes_the_body_and_the_target_of_a_removed_robot():
    sc = mm_envs.load_scenario("random2")
    x = mm_envs.sample_start(sc, np.random.default_rng(3))
    sub = sc.subset([1])
    full, alone = avoidance(sc, x), avoidance(sub, x[[1]])
    assert alone["moving"].size == 0 and alone["antitargets"].size == 0
    np.testing.assert_array_equal(alone["walls"][0], full["walls"][1])
    # the same segments, robot 0's bay now last: each bay line's value is unchanged
    np.testing.assert_array_equal(np.sort(alone["bay_lines"][0], axis=-1), np.sort(full["bay_lines"][1], axis=-1))


@pytest.mark.parametrize(
    ("robots", "message"),
    [
        ([], r"robots: expected at least one robot of 'random4'"),
        ("mm1", r"robots: expected a sequence of robot indices or names, got 'mm1'"),
        ([0, 4], r"robots\[1\]: robot index out of range, 'random4' has robots 0..3, got 4"),
        ([-1], r"robots\[0\]: robot index out of range"),
        (["mm9"], r"robots\[0\]: 'random4' has no robot named 'mm9'"),
        ([1, "mm2"], r"robots\[1\]: robot 1 \('mm2'\) is already robots\[0\], got 'mm2'"),
        ([True], r"robots\[0\]: expected a robot index \(int\) or name \(str\), got True"),
        ([1.0], r"robots\[0\]: expected a robot index \(int\) or name \(str\), got 1.0"),
    ],
)
def test_subset_names_the_bad_entry(robots, message):
    with pytest.raises(ValueError, match=message):
        mm_envs.load_scenario("random4").subset(robots)


def test_bay_lines_of_no_robot_load_from_a_file_and_are_checked():
    data = parsed("scenario1")
    removed = data["robots"].pop(1)
    data["extra_bay_lines"] = removed["bay"]
    sc = loads_scenario(dumps_toml(data))
    full = mm_envs.load_scenario("scenario1")
    assert sc.robots == full.subset([0]).robots and sc.extra_bay_lines == full.subset([0]).extra_bay_lines
    np.testing.assert_array_equal(scenario_params(sc)[8], scenario_params(full.subset([0]))[8])
    data["extra_bay_lines"] = [[1.0, 1.0, 99.0, 1.0]]
    with pytest.raises(ScenarioError, match=r"extra_bay_lines\[0\]: segment leaves the workspace"):
        loads_scenario(dumps_toml(data))
    data["extra_bay_lines"] = [[1.0, 1.0, 1.0, 1.0]]
    with pytest.raises(ScenarioError, match=r"extra_bay_lines\[0\]"):
        loads_scenario(dumps_toml(data))


def test_a_start_on_a_bay_line_of_no_robot_is_named():
    sc = mm_envs.load_scenario("scenario1").subset([0])
    a1, b1, a2, b2 = sc.extra_bay_lines[0]
    x = sc.initial_state()
    # put the platform centre on the removed robot's bay wall
    c = end_effector_to_platform_center(tuple(x[0, :2]), tuple(x[0, 2:5]), sc.robot)
    x[0, :2] += np.array([0.5 * (a1 + a2), 0.5 * (b1 + b2)]) - np.array(c)
    with pytest.raises(ScenarioError, match=r"platform vs extra_bay_lines\[0\]"):
        mm_envs.with_start(sc, x)
