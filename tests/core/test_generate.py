"""Generated layouts (mm_envs.generate_scenario) and layout families (mm_envs.load_family)."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs import LayoutFamily, ScenarioError, generate_scenario, load_family, scenario_to_toml
from mm_envs.core.domain import check_scenario, domain_mask, sample_start
from mm_envs.core.layout import P_SEGMENTS, scenario_params
from mm_envs.scenario import LAYOUT_DEFAULTS, end_effector_to_platform_center, parse_scenario

FAMILIES = ("layouts1", "layouts2", "layouts4")
ROOT = Path(__file__).resolve().parents[2]


def digest(sc: mm_envs.Scenario) -> str:
    return hashlib.sha256(scenario_to_toml(sc).encode()).hexdigest()


def _point_segment(p: np.ndarray, seg: tuple[float, float, float, float]) -> np.ndarray:
    """Distances from points (k, 2) to a segment."""
    a, b = np.array(seg[:2]), np.array(seg[2:])
    e = b - a
    t = np.clip((p - a) @ e / (e @ e), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * e), axis=1)


def approach_is_free(sc: mm_envs.Scenario, i: int) -> bool:
    """Robot i's platform can slide along its bay's axis from 2 r1 outside the mouth to its
    final platform centre with its protective circle clear of walls, obstacles and every line."""
    r1 = sc.robot.protective_radii[0]
    t = sc.robots[i].target
    c = np.array(end_effector_to_platform_center(t.end_effector, t.angles, sc.robot))
    u = np.array([math.cos(t.angles[0]), math.sin(t.angles[0])])
    path = c - np.linspace(0.0, 3.5 + 2.0 * r1, 60)[:, None] * u
    W, H = sc.workspace.width, sc.workspace.height
    if np.any(path - r1 <= 0.0) or np.any(path[:, 0] + r1 >= W) or np.any(path[:, 1] + r1 >= H):
        return False
    for o in sc.obstacles:
        if np.any(np.linalg.norm(path - np.array(o.center), axis=1) <= r1 + o.radius):
            return False
    return all(np.all(_point_segment(path, seg) > r1) for r in sc.robots for seg in r.bay) and all(
        np.all(_point_segment(path, seg) > r1) for seg in sc.extra_bay_lines
    )


# --------------------------------------------------------------------------- valid layouts


@pytest.mark.parametrize("name", FAMILIES)
def test_every_layout_of_a_family_is_a_valid_scenario(name: str) -> None:
    fam = load_family(name)
    margin = fam.options.margin
    for seed in range(200):
        sc = fam.scenario(seed)
        assert sc.n_robots == fam.robots and len(sc.obstacles) == fam.options.obstacles
        assert len(sc.extra_bay_lines) == 2 * (fam.options.bays - fam.robots)
        # both loading stages, from the file a user would save
        back = check_scenario(parse_scenario(scenario_to_toml(sc)))
        assert back == sc
        both = np.stack([sc.initial_state(), sc.target_state()])
        assert domain_mask(sc, both, margin).all(), seed
        assert all(approach_is_free(sc, i) for i in range(sc.n_robots)), seed


def test_random_starts_can_be_drawn_on_generated_layouts() -> None:
    for name in FAMILIES:
        sc = load_family(name).scenario(3)
        x = sample_start(sc, np.random.default_rng(0))
        assert domain_mask(sc, x[None], sc.random_start.margin)[0]


def test_the_lbcs_parks_single_robot_layouts_from_their_fixed_start() -> None:
    # measured: 50 of the first 50 layouts1 layouts park (benchmarks/bench_layouts.py)
    fam = load_family("layouts1")
    parked = sum(bool(mm_envs.simulate(fam.scenario(s), 60.0).parked.all()) for s in range(10))
    assert parked >= 9


def test_spare_bays_become_lines_every_robot_avoids() -> None:
    sc = generate_scenario(robots=1, obstacles=0, bays=3, seed=5)
    assert len(sc.robots[0].bay) == 2 and len(sc.extra_bay_lines) == 4
    segs = scenario_params(sc)[P_SEGMENTS]
    np.testing.assert_array_equal(segs[2:], np.array(sc.extra_bay_lines))


def test_facing_false_keeps_bays_on_opposite_walls_apart() -> None:
    def facing_pairs(sc: mm_envs.Scenario) -> int:
        out = 0
        for a in sc.robots:
            for b in sc.robots:
                ha, hb = a.target.angles[0], b.target.angles[0]
                if a is b or not math.isclose(abs(ha - hb), math.pi):
                    continue
                k = 1 if math.isclose(abs(math.cos(ha)), 1.0) else 0  # the coordinate along the wall
                out += abs(a.target.end_effector[k] - b.target.end_effector[k]) < 2 * (
                    sc.robot.protective_radii[0] + 1.7
                )
        return out

    kept = [facing_pairs(generate_scenario(robots=4, obstacles=0, seed=s, facing=False)) for s in range(40)]
    allowed = [facing_pairs(generate_scenario(robots=4, obstacles=0, seed=s)) for s in range(40)]
    assert sum(kept) == 0 and sum(allowed) > 0


def test_settings_change_the_layout_and_are_recorded() -> None:
    sc = generate_scenario(robots=2, obstacles=3, seed=11, width=32.0, obstacle_radius=(0.5, 1.0))
    assert sc.workspace.width == 32.0 and all(0.5 <= o.radius <= 1.0 for o in sc.obstacles)
    rec = sc.generator
    assert rec is not None and rec.seed == 11 and rec.options.obstacles == 3
    assert generate_scenario(seed=rec.seed, **dataclasses.asdict(rec.options)) == sc
    assert generate_scenario(robots=2, obstacles=3, seed=12, width=32.0, obstacle_radius=(0.5, 1.0)) != sc
    assert "seed 11" in sc.description and sc.name == "layout-r2-o3-b2-seed11"


# --------------------------------------------------------------------------- bad settings


@pytest.mark.parametrize(
    ("options", "key"),
    [
        ({"robots": 0}, "robots"),
        ({"robots": "2"}, "robots"),
        ({"robots": True}, "robots"),
        ({"obstacles": -1}, "obstacles"),
        ({"robots": 3, "bays": 2}, "bays"),
        ({"width": math.nan}, "width"),
        ({"width": -28.0}, "width"),
        ({"height": math.inf}, "height"),
        ({"obstacle_radius": (2.0, 1.0)}, "obstacle_radius"),
        ({"obstacle_radius": (0.0, 1.0)}, "obstacle_radius[0]"),
        ({"obstacle_radius": 1.5}, "obstacle_radius"),
        ({"clearance": -0.5}, "clearance"),
        ({"facing": "yes"}, "facing"),
        ({"antitarget_gain": -1.0}, "antitarget_gain"),
        ({"margin": math.nan}, "margin"),
        ({"max_tries": 0}, "max_tries"),
        ({"obstacle_raduis": (1.0, 2.0)}, "obstacle_raduis"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_a_bad_setting_gives_one_problem_naming_it(options: dict, key: str) -> None:
    kw = {"robots": 2, **options}
    with pytest.raises(ScenarioError) as err:
        generate_scenario(**kw)
    assert len(err.value.problems) == 1, err.value.problems
    assert err.value.problems[0].startswith(f"{key}:"), err.value.problems


@pytest.mark.parametrize(
    ("options", "key"),
    [
        ({"robots": 20}, "bays"),  # more bays than the walls hold
        ({"robots": 2, "obstacles": 200}, "obstacles"),  # more discs than the workspace holds
        ({"robots": 1, "width": 9.0, "height": 9.0}, "bays"),  # no wall with room for a bay
        ({"robots": 1, "obstacle_radius": (20.0, 20.0)}, "obstacle_radius"),
        ({"robots": 2, "obstacles": 12, "obstacle_radius": (3.0, 3.0)}, "max_tries"),  # passes the bounds
        ({"robots": 12, "obstacles": 1}, "max_tries"),
    ],
)
def test_impossible_settings_fail_quickly_naming_the_setting(options: dict, key: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as err:
        generate_scenario(**options)
    assert time.perf_counter() - t0 < 10.0
    assert any(p.startswith(f"{key}:") for p in err.value.problems), err.value.problems


def test_defaults_are_documented() -> None:
    text = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    for k, v in LAYOUT_DEFAULTS.items():
        shown = "true" if v is True else str(list(v)) if isinstance(v, tuple) else f"{v:g}"
        rows = [line for line in text.splitlines() if line.startswith(f"| `{k}` ")]
        assert rows and any(f" {shown} " in row for row in rows), (k, shown, rows)


# --------------------------------------------------------------------------- determinism

_CHILD = """
import hashlib, sys
import mm_envs
out = []
for name in ("layouts1", "layouts2", "layouts4"):
    fam = mm_envs.load_family(name)
    for s in (0, 7, 123456789):
        out.append(hashlib.sha256(mm_envs.scenario_to_toml(fam.scenario(s)).encode()).hexdigest())
        out.append(fam.split(s))
print(" ".join(out))
"""


def test_the_same_seed_gives_the_same_layout_in_another_process() -> None:
    here = []
    for name in FAMILIES:
        fam = load_family(name)
        for s in (0, 7, 123456789):
            here += [digest(fam.scenario(s)), fam.split(s)]
    env = {**os.environ, "PYTHONHASHSEED": "4321", "PYTHONPATH": str(ROOT)}
    child = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
    assert child.stdout.split() == here
    assert generate_scenario(robots=2, seed=7) == generate_scenario(robots=2, seed=7)
    assert len({digest(generate_scenario(robots=2, seed=s)) for s in range(10)}) == 10


# --------------------------------------------------------------------------- families


def test_bundled_families() -> None:
    assert mm_envs.bundled_families() == list(FAMILIES)
    for name, n in zip(FAMILIES, (1, 2, 4), strict=True):
        fam = load_family(name)
        assert fam.name == name and fam.robots == n
        assert fam.scenario(4).name == f"{name}-4" and fam.scenario(4).generator.seed == 4


def test_the_seed_split_holds_out_a_fifth_and_is_disjoint() -> None:
    fam = load_family("layouts2")
    held = [s for s in range(2000) if fam.split(s) == "test"]
    assert 0.17 < len(held) / 2000 < 0.23
    train, test = fam.seeds("train", 100), fam.seeds("test", 100)
    assert not set(train) & set(test) and len(set(test)) == 100 and test == held[:100]
    assert all(LayoutFamily.split(s) == "test" for s in test)
    # the split is of the seed alone: the same in every family
    assert load_family("layouts4").seeds("test", 100) == test
    with pytest.raises(ValueError, match="split"):
        fam.seeds("validation", 3)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "family.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_family_file_loads(tmp_path: Path) -> None:
    fam = load_family(write(tmp_path, 'name = "mine"\n[generate]\nrobots = 3\nobstacles = 0\nwidth = 30\n'))
    assert fam.name == "mine" and fam.options.width == 30.0 and fam.options.bays == 3
    assert fam.scenario(1).workspace.width == 30.0


@pytest.mark.parametrize(
    ("text", "keys"),
    [
        ("[generate]\nrobots = 1\n", ["name"]),
        ('name = "f"\n', ["generate"]),
        ('name = "f"\ngenerate = 3\n', ["generate"]),
        ('name = "f"\nextra = 1\n[generate]\nrobots = 1\n', ["extra"]),
        ('name = "f"\n[generate]\nobstacles = 1\n', ["generate.robots"]),
        ('name = "f"\n[generate]\nrobots = 1\nseed = 3\n', ["generate.seed"]),
        (
            'name = "f"\n[generate]\nrobots = 2\nbays = 1\nwidth = -1\nfacing = 1\n',
            ["generate.bays", "generate.width", "generate.facing"],
        ),
        ('name = "f"\n[generate\n', ["not valid TOML"]),
    ],
)
def test_a_bad_family_file_gives_every_problem_naming_its_key(tmp_path: Path, text: str, keys: list[str]) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_family(path)
    assert len(err.value.problems) == len(keys), err.value.problems
    assert sorted(p.split(":")[0] for p in err.value.problems) == sorted(keys)
    assert str(path) in str(err.value)


def test_an_unknown_family_is_named() -> None:
    with pytest.raises(FileNotFoundError, match="layouts3"):
        load_family("layouts3")


# --------------------------------------------------------------------------- the [generator] record, the CLI


@pytest.mark.parametrize(
    ("line", "value", "key"),
    [
        ("seed = 7", "seed = -7", "generator.seed"),
        ("seed = 7", "", "generator.seed"),
        ("obstacles = 2", "obstacles = 2.5", "generator.obstacles"),
        ("facing = true", "facing = 1", "generator.facing"),
        ("max_tries = 200", "max_tries = 200\nmax_trys = 3", "generator.max_trys"),
    ],
)
def test_a_bad_generator_record_names_its_key(line: str, value: str, key: str) -> None:
    text = scenario_to_toml(generate_scenario(robots=2, obstacles=2, seed=7))
    assert f"\n{line}\n" in text
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text.replace(f"\n{line}\n", f"\n{value}\n"))
    assert len(err.value.problems) == 1 and err.value.problems[0].startswith(f"{key}:"), err.value.problems


def test_the_scenarios_command_prints_a_layout_of_a_family() -> None:
    cmd = [sys.executable, "-m", "mm_envs", "scenarios", "--family", "layouts2", "--seed", "5"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert parse_scenario(proc.stdout) == load_family("layouts2").scenario(5)
    bad = subprocess.run([*cmd[:4], "--family", "nope"], capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2 and "unknown layout family 'nope'" in bad.stderr


def test_a_generated_layout_runs_in_the_environments() -> None:
    sc = load_family("layouts2").scenario(3)
    assert sc.extra_bay_lines  # its spare bay is in every robot's L
    env = gym.make("MMParking-v1", scenario=sc)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and np.all(np.isfinite(obs))
    for _ in range(3):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward) and not terminated


@pytest.mark.parametrize(("name", "sigma"), [("scenario1", 0.5), ("random2", 0.5), ("random4", 0.12)])
def test_inside_domain_is_the_minimum_of_every_avoidance_function(name: str, sigma: float) -> None:
    """The compiled reduction (domain_mask, the generator's and the samplers' test) says what
    the minimum over every family of ``avoidance`` says, NaN included, on states on both sides."""
    from mm_envs.core.avoidance import avoidance, inside_domain

    sc = mm_envs.load_scenario(name)
    rng = np.random.default_rng(1)
    X = sc.initial_state()[None] + rng.normal(0.0, sigma, (3000, sc.n_robots, 9))
    X[::101, -1, 4] = np.nan
    for margin in (0.0, 0.02):
        values = avoidance(sc, X)
        want = np.ones(len(X), dtype=bool)
        for arr in values.values():
            if arr[0].size:
                want &= arr.reshape(len(X), -1).min(axis=1) > margin
        got = inside_domain(sc, X, margin)
        assert 0.05 < want.mean() < 0.95  # both sides
        np.testing.assert_array_equal(got, want)
