"""Generated layouts: :func:`generate_scenario` draws a valid Scenario of the paper's kind per seed.

A layout (docs/scenarios.md, "Generated layouts") is the paper's 2MM in a rectangular workspace
with funnel bays against the walls, facing inwards (as in the bundled scenarios; docs/model.md,
reading 14), fixed discs between them, a target per robot in its bay with the final arm posture
of the bundled scenarios, a fixed start of the paper's kind (facing its bay from in front of it)
and a ``[random_start]`` table for :func:`~mm_envs.core.domain.sample_start`, the start and the
target posture inside D(L) by the margin. The 2MM and the gains are those of the bundled random4.
:class:`LayoutFamily` is a set of generator options without a seed: a layout per seed, and a
fixed split of the seeds into training and held-out layouts.

Determinism: every draw comes from ``numpy.random.Generator(PCG64(seed))`` in a fixed order, every
generated coordinate and angle is rounded to 1 mm / 1 mrad, and distances are compared with
thresholds half a millimetre off that grid, so no decision hinges on the last bit of a float.
"""

from __future__ import annotations

import functools
import hashlib
import math
import operator
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tomllib

from mm_envs.scenario import (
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
    funnel_bay,
    parse_family,
    parse_layout_options,
    platform_center_to_end_effector,
    read_scenario,
)

from .domain import domain_mask

__all__ = [
    "LAYOUT_CACHE",
    "LAYOUT_SEEDS",
    "LayoutFamily",
    "bundled_families",
    "family_of",
    "generate_scenario",
    "load_family",
]

# the scenario whose 2MM (Table 2) and gains (docs/model.md, reading 10) every layout uses
_GEOMETRY_FROM = "random4"
TARGET_RADIUS = 0.25  # rt, docs/model.md, reading 13
FINAL_ARM = (math.pi / 4.0, -math.pi / 2.0)  # th2, th3 at the target, as in every bundled scenario
WALL_GAP = 1.0  # [m] from the target end effector to its wall, as in random4
# walls (left, lower, right, upper) and the final heading into each (the outward normal)
_HEADINGS = (math.pi, -math.pi / 2.0, 0.0, math.pi / 2.0)
GRID = 1e-3  # [m], [rad]: generated values are rounded to it
_TOL = 0.5 * GRID  # distance thresholds sit half a grid step below the setting
_PLACE_TRIES = 20  # draws per bay or obstacle within one layout attempt
_START_BATCH = 64
_START_TRIES = 1024  # candidate starts per layout attempt
# the [random_start] box of every layout keeps the platform centre this far from the walls, as
# random4's does (its other intervals are random4's)
_START_WALL = 2.0
# the fixed start (_draw_starts): in front of the robot's bay, facing it, the arm as in Tables 1 and 3
START_CONE = math.radians(15.0)
START_DISTANCE = 4.0  # [m] from the bay's mouth, at least
START_REACH = 0.5  # at most this share of the workspace's larger side from the mouth (farther is harder)
START_HEADING = math.radians(20.0)
START_ARM = (math.pi / 3.0, -2.0 * math.pi / 3.0)
# layout seeds whose hash falls in the first fifth are held out (LayoutFamily.split)
_TEST_SHARE = 5


def _r(x: float) -> float:
    return round(float(x), 3)


@functools.cache
def _paper() -> tuple[RobotGeometry, Gains, RandomStart]:
    """The 2MM, the gains and the random starts of the bundled random4 (the one copy of Tables 2 and 4)."""
    sc = read_scenario(_GEOMETRY_FROM)
    assert sc.random_start is not None
    return sc.robot, sc.gains, sc.random_start


@dataclass(frozen=True)
class _Bay:
    """A bay against wall ``wall`` (0 left, 1 lower, 2 right, 3 upper) at ``s`` [m] along it."""

    wall: int
    s: float
    rect: tuple[float, float, float, float]  # footprint x0, y0, x1, y1 (bay + approach)


class _Geometry:
    """Sizes of a bay (:func:`funnel_bay` around the final posture, docs/model.md, reading 14)."""

    def __init__(self, geom: RobotGeometry) -> None:
        # the bay of a target at the origin, heading along +x
        walls = funnel_bay(geom, (0.0, 0.0), (0.0, *FINAL_ARM))
        self.half_width = max(abs(w[k]) for w in walls for k in (1, 3))  # at the mouth
        self.mouth = -min(w[k] for w in walls for k in (0, 2))  # [m] behind the target end effector
        # the bay and an approach of a platform length (2 r1) in front of its mouth, kept free
        # of obstacles and other bays
        self.depth = WALL_GAP + self.mouth + 2.0 * geom.protective_radii[0]


def _footprint(g: _Geometry, wall: int, s: float, W: float, H: float) -> tuple[float, float, float, float]:
    hw, d = g.half_width, g.depth
    if wall == 0:
        return (0.0, s - hw, d, s + hw)
    if wall == 2:
        return (W - d, s - hw, W, s + hw)
    if wall == 1:
        return (s - hw, 0.0, s + hw, d)
    return (s - hw, H - d, s + hw, H)


def _rect_gap(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """Distance between two axis-aligned rectangles (0 if they overlap)."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return math.hypot(dx, dy)


def _disc_gap(c: tuple[float, float], rad: float, rect: tuple[float, ...]) -> float:
    """Distance from a disc to an axis-aligned rectangle (negative if they overlap)."""
    dx = max(rect[0] - c[0], c[0] - rect[2], 0.0)
    dy = max(rect[1] - c[1], c[1] - rect[3], 0.0)
    return math.hypot(dx, dy) - rad


def _capacity_problems(o: LayoutOptions, g: _Geometry) -> list[str]:
    """Settings that no draw can satisfy, found without drawing."""
    problems = []
    W, H = o.width, o.height
    pitch = 2.0 * g.half_width + o.clearance
    # walls of length L whose bays (depth g.depth) fit across the workspace; corners make it less
    fit = sum(
        int((L + o.clearance) // pitch) for L, across in ((H, W), (W, H), (H, W), (W, H)) if across >= g.depth + GRID
    )
    if o.bays > fit:
        problems.append(
            f"bays: {o.bays} bays (a mouth {2 * g.half_width:.3f} m wide, {g.depth:.3f} m deep with the approach, "
            f"clearance {o.clearance:g} m) do not fit along the walls of a {W:g} x {H:g} workspace "
            f"(at most {fit}), got {o.bays}"
        )
    lo = o.obstacle_radius[0]
    if o.obstacles and 2.0 * (lo + o.clearance) >= min(W, H):
        problems.append(
            f"obstacle_radius: an obstacle of radius {lo:g} m with clearance {o.clearance:g} m to the walls "
            f"does not fit in a {W:g} x {H:g} workspace, got {list(o.obstacle_radius)}"
        )
    # the discs with their half-clearance cannot cover more than the workspace
    area = o.obstacles * math.pi * (lo + 0.5 * o.clearance) ** 2
    if o.obstacles and area > W * H:
        problems.append(
            f"obstacles: {o.obstacles} discs of radius >= {lo:g} m with clearance {o.clearance:g} m cover more "
            f"than the {W:g} x {H:g} workspace, got {o.obstacles}"
        )
    for k, size in (("width", W), ("height", H)):
        if size <= 2.0 * _START_WALL + GRID:
            problems.append(f"{k}: the workspace must exceed {2 * _START_WALL:g} m both ways, got {size:g}")
    return problems


def _place_bays(rng: np.random.Generator, o: LayoutOptions, g: _Geometry) -> list[_Bay] | None:
    W, H = o.width, o.height
    lengths = (H, W, H, W)
    across = (W, H, W, H)
    walls = [w for w in range(4) if across[w] >= g.depth + GRID]
    weights = np.array([lengths[w] for w in walls], dtype=np.float64)
    # rng.choice(len(walls), p=weights / weights.sum()) draw for draw (its cdf, one uniform,
    # searchsorted), without the validation of p at every call (most of a layout's time)
    cdf = (weights / weights.sum()).cumsum()
    cdf /= cdf[-1]
    bays: list[_Bay] = []
    for _ in range(o.bays):
        for _ in range(_PLACE_TRIES):
            wall = walls[int(cdf.searchsorted(rng.random(), side="right"))]
            s = _r(rng.uniform(g.half_width + GRID, lengths[wall] - g.half_width - GRID))
            rect = _footprint(g, wall, s, W, H)
            ok = all(_rect_gap(rect, b.rect) > o.clearance - _TOL for b in bays)
            if ok and not o.facing:
                # opposite walls (0-2, 1-3) whose mouths overlap along the wall face each other
                ok = all(not (b.wall == (wall + 2) % 4 and abs(b.s - s) < 2.0 * g.half_width - _TOL) for b in bays)
            if ok:
                bays.append(_Bay(wall, s, rect))
                break
        else:
            return None
    return bays


def _place_obstacles(rng: np.random.Generator, o: LayoutOptions, bays: list[_Bay]) -> list[Obstacle] | None:
    W, H, c = o.width, o.height, o.clearance
    out: list[Obstacle] = []
    for _ in range(o.obstacles):
        for _ in range(_PLACE_TRIES):
            rad = _r(rng.uniform(*o.obstacle_radius))
            lo = rad + c
            if 2.0 * lo >= min(W, H):
                continue
            ctr = (_r(rng.uniform(lo, W - lo)), _r(rng.uniform(lo, H - lo)))
            ok = all(_disc_gap(ctr, rad, b.rect) > c - _TOL for b in bays) and all(
                math.hypot(ctr[0] - q.center[0], ctr[1] - q.center[1]) - rad - q.radius > c - _TOL for q in out
            )
            if ok:
                out.append(Obstacle(ctr, rad))
                break
        else:
            return None
    return out


def _target(bay: _Bay, o: LayoutOptions) -> tuple[tuple[float, float], tuple[float, float, float]]:
    """End effector WALL_GAP from the wall at ``s``, heading into the wall, the final arm posture."""
    W, H = o.width, o.height
    e = ((WALL_GAP, bay.s), (bay.s, WALL_GAP), (W - WALL_GAP, bay.s), (bay.s, H - WALL_GAP))[bay.wall]
    return (_r(e[0]), _r(e[1])), (_HEADINGS[bay.wall], *FINAL_ARM)


def _draw_starts(rng: np.random.Generator, sc: Scenario, g: _Geometry, b: int) -> tuple[np.ndarray, np.ndarray]:
    """``b`` candidate fixed starts (b, n, 9) of the paper's kind, rounded to the grid, and
    which of them (b,) have every platform centre inside the ``[random_start]`` box.

    Each robot's platform centre lies in a cone of half-angle :data:`START_CONE` in front of its
    bay's mouth, :data:`START_DISTANCE` m to :data:`START_REACH` times the workspace's larger side
    out, and inside the ``[random_start]`` box; its
    heading is within :data:`START_HEADING` of the final one, the arm at the paper's start
    posture :data:`START_ARM`, at rest (Tables 1 and 3 start every robot so, facing its bay
    from across the workspace).
    """
    rs = sc.random_start
    assert rs is not None
    shape = (b, sc.n_robots)
    p3 = np.array([r.target.angles[0] for r in sc.robots])
    u = np.stack([np.cos(p3), np.sin(p3)], axis=-1)  # final heading, into the bay
    normal = np.stack([-u[:, 1], u[:, 0]], axis=-1)
    mouth = np.array([r.target.end_effector for r in sc.robots]) - g.mouth * u
    reach = START_REACH * max(sc.workspace.width, sc.workspace.height)
    d = rng.uniform(START_DISTANCE, reach, size=shape)
    lateral = rng.uniform(-1.0, 1.0, size=shape) * d * math.tan(START_CONE)
    out = np.zeros(shape + (9,))
    c = np.round(mouth - d[..., None] * u + lateral[..., None] * normal, 3)
    out[..., 2] = np.round(p3 + rng.uniform(-START_HEADING, START_HEADING, size=shape), 3)
    out[..., 3:5] = START_ARM
    out[..., :2] = np.round(platform_center_to_end_effector(c, out[..., 2:5], sc.robot), 3)
    (x0, x1), (y0, y1) = rs.platform_x, rs.platform_y
    inside = (c[..., 0] >= x0) & (c[..., 0] <= x1) & (c[..., 1] >= y0) & (c[..., 1] <= y1)
    return out, inside.all(axis=1)


def _as_seed(seed: Any) -> int:
    try:
        value = operator.index(seed)
    except TypeError:
        value = -1
    if isinstance(seed, bool) or value < 0:
        raise ScenarioError("generator options", [f"seed: expected an integer >= 0, got {seed!r}"])
    return value


def _generate(o: LayoutOptions, seed: int, name: str, description: str) -> Scenario:
    robot, gains, box = _paper()
    g = _Geometry(robot)
    problems = _capacity_problems(o, g)
    if problems:
        raise ScenarioError("generator options", problems)
    rng = np.random.Generator(np.random.PCG64(seed))
    W, H = o.width, o.height
    random_start = replace(
        box, platform_x=(_START_WALL, W - _START_WALL), platform_y=(_START_WALL, H - _START_WALL), margin=o.margin
    )
    failures = {"bays": 0, "obstacles": 0, "targets": 0, "starts": 0}
    for _ in range(o.max_tries):
        bays = _place_bays(rng, o, g)
        if bays is None:
            failures["bays"] += 1
            continue
        obstacles = _place_obstacles(rng, o, bays)
        if obstacles is None:
            failures["obstacles"] += 1
            continue
        robots = []
        lines = []
        for k, bay in enumerate(bays):
            e, angles = _target(bay, o)
            walls = tuple(tuple(_r(v) for v in seg) for seg in funnel_bay(robot, e, angles))
            if k >= o.robots:
                lines += walls
                continue
            target = Target(e, TARGET_RADIUS, angles, o.antitarget_gain)
            start = Start(e, angles, (0.0, 0.0, 0.0, 0.0))  # replaced by a draw below
            robots.append(Robot(f"mm{k + 1}", start, target, walls, gains))  # type: ignore[arg-type]
        sc = Scenario(
            name,
            description,
            Workspace(W, H),
            robot,
            gains,
            tuple(obstacles),
            tuple(robots),
            random_start,
            extra_bay_lines=tuple(lines),  # type: ignore[arg-type]
            generator=GeneratorRecord(seed, o),
            source=f"generate_scenario(seed={seed})",
        )
        if not domain_mask(sc, sc.target_state()[None], o.margin)[0]:
            failures["targets"] += 1
            continue
        start = None
        for _ in range(_START_TRIES // _START_BATCH):
            cand, inside = _draw_starts(rng, sc, g, _START_BATCH)
            hit = np.flatnonzero(inside & domain_mask(sc, cand, o.margin))
            if hit.size:
                start = cand[hit[0]]
                break
        if start is None:
            failures["starts"] += 1
            continue
        robots = [
            Robot(r.name, Start(tuple(x[:2]), tuple(x[2:5]), tuple(x[5:])), r.target, r.bay, r.gains)
            for r, x in zip(sc.robots, start.tolist(), strict=True)
        ]
        out = Scenario(
            sc.name,
            sc.description,
            sc.workspace,
            sc.robot,
            sc.gains,
            sc.obstacles,
            tuple(robots),  # type: ignore[arg-type]
            sc.random_start,
            extra_bay_lines=sc.extra_bay_lines,
            generator=sc.generator,
            source=sc.source,
        )
        if "params" in sc.derived:  # the kernel parameters do not depend on the starts
            out.derived["params"] = sc.derived["params"]
        return out
    why = ", ".join(f"{k}: {v}" for k, v in failures.items() if v)
    raise ScenarioError(
        "generator options",
        [
            f"max_tries: no layout with robots = {o.robots}, bays = {o.bays}, obstacles = {o.obstacles}, "
            f"obstacle_radius = {list(o.obstacle_radius)}, clearance = {o.clearance:g}, facing = {o.facing} "
            f"in a {W:g} x {H:g} workspace in {o.max_tries} attempts (failed placing {why}); lower obstacles, "
            f"bays, obstacle_radius or clearance, widen the workspace, or raise max_tries, got {o.max_tries}"
        ],
    )


def _describe(o: LayoutOptions, seed: int) -> str:
    return (
        f"Generated layout (mm_envs.generate_scenario, seed {seed}): {o.robots} robot(s), {o.bays} bay(s), "
        f"{o.obstacles} obstacle(s) in a {o.width:g} x {o.height:g} m workspace."
    )


def generate_scenario(*, robots: int, obstacles: int = 1, seed: int = 0, **options: Any) -> Scenario:
    """A random valid layout of the paper's kind, the same for the same settings on every machine.

    :param robots: number of 2MMs.
    :param obstacles: number of fixed discs.
    :param seed: the layout seed (integer >= 0); draws come from ``Generator(PCG64(seed))``.
    :param options: any other :class:`~mm_envs.scenario.LayoutOptions` field (``bays``, ``width``,
        ``height``, ``obstacle_radius``, ``clearance``, ``facing``, ``antitarget_gain``, ``margin``,
        ``max_tries``); defaults in :data:`mm_envs.scenario.LAYOUT_DEFAULTS`, docs/scenarios.md.
    :return: a Scenario that passes :func:`mm_envs.load_scenario`'s checks, with its settings in
        ``scenario.generator``.
    :raises ScenarioError: naming every unknown or bad setting, or ``max_tries`` once that many
        layouts were drawn without a valid one.
    """
    o = parse_layout_options({"robots": robots, "obstacles": obstacles, **options})
    s = _as_seed(seed)
    return _generate(o, s, f"layout-r{o.robots}-o{o.obstacles}-b{o.bays}-seed{s}", _describe(o, s))


Split = Literal["train", "test"]
#: the layout seeds :meth:`LayoutFamily.draw_seed` draws from: [0, LAYOUT_SEEDS)
LAYOUT_SEEDS = 2**31
#: layouts kept by :meth:`LayoutFamily.scenario` (an LRU over every family; a layout of 4 robots
#: is about 10 kB with its packed records)
LAYOUT_CACHE = 4096


@functools.lru_cache(maxsize=LAYOUT_CACHE)
def _generate_cached(options: LayoutOptions, seed: int, name: str, description: str) -> Scenario:
    return _generate(options, seed, f"{name}-{seed}", f"Layout {seed} of the family {name!r}. {description}")


@dataclass(frozen=True)
class LayoutFamily:
    """A family of generated layouts: generator settings without a seed (a layout per seed).

    :param name: the family's name (the bundled ``layouts1``, ``layouts2``, ``layouts4``).
    :param description: free text.
    :param options: the generator's settings, the robot count included.
    """

    name: str
    description: str
    options: LayoutOptions

    @property
    def robots(self) -> int:
        return self.options.robots

    def scenario(self, layout_seed: int) -> Scenario:
        """The family's layout number ``layout_seed`` (named ``<family>-<seed>``).

        The last :data:`LAYOUT_CACHE` layouts generated (of any family) are kept, so that an env
        that meets a layout again (a fixed ``layout_seed``, a small pool) does not generate it
        again; a cached layout is the same object, and equal to a fresh one.

        :param layout_seed: an integer >= 0; see :meth:`split` for the held-out ones.
        """
        s = _as_seed(layout_seed)
        return _generate_cached(self.options, s, self.name, self.description)

    @staticmethod
    def split(layout_seed: int) -> Split:
        """``"test"`` for the held-out layout seeds (about one in five), ``"train"`` for the rest.

        A seed is held out when the first 8 bytes of SHA-256 of ``"mm-envs layout <seed>"``, read as
        a little-endian integer, are divisible by 5: the same on every machine and in every family.

        :param layout_seed: an integer >= 0.
        """
        s = _as_seed(layout_seed)
        digest = hashlib.sha256(f"mm-envs layout {s}".encode()).digest()
        return "test" if int.from_bytes(digest[:8], "little") % _TEST_SHARE == 0 else "train"

    @classmethod
    def draw_seed(cls, rng: np.random.Generator, split: Split | Literal["all"]) -> int:
        """A layout seed of ``split`` drawn from ``rng``: uniform integers in [0, :data:`LAYOUT_SEEDS`)
        until one falls in the split (one draw for ``"all"``), the same seeds for the same
        generator state on every machine.

        :param rng: the generator (an env's, at its reset; a suite's).
        :param split: ``"train"``, ``"test"`` or ``"all"``.
        """
        if split not in ("train", "test", "all"):
            raise ValueError(f"split must be 'train', 'test' or 'all', got {split!r}")
        while True:
            s = int(rng.integers(0, LAYOUT_SEEDS))
            if split == "all" or cls.split(s) == split:
                return s

    def seeds(self, split: Split, count: int, start: int = 0) -> list[int]:
        """The first ``count`` layout seeds >= ``start`` of ``split``.

        :param split: ``"train"`` or ``"test"``.
        :param count: how many seeds (>= 0).
        :param start: the smallest seed considered.
        """
        if split not in ("train", "test"):
            raise ValueError(f"split must be 'train' or 'test', got {split!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"count must be an integer >= 0, got {count!r}")
        out: list[int] = []
        s = _as_seed(start)
        while len(out) < count:
            if self.split(s) == split:
                out.append(s)
            s += 1
        return out


def family_of(spec: Any) -> LayoutFamily | None:
    """The layout family that a scenario argument names, or None for a scenario.

    A bundled family's name (:func:`bundled_families`) and the path of a TOML file with a
    ``[generate]`` table (a family file, :func:`load_family`) name a family; anything else
    (a Scenario, a bundled scenario's name, a scenario file, an unknown name) is left to the
    scenario loader.

    :param spec: what ``EnvConfig.scenario`` holds.
    :raises ScenarioError: for a family file with a malformed key or value.
    """
    if isinstance(spec, str) and spec in bundled_families():
        return load_family(spec)
    if not isinstance(spec, (str, Path)):
        return None
    path = Path(spec)
    if path.suffix != ".toml" or not path.is_file():
        return None
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
        return None  # the scenario loader reports it
    return load_family(path) if "generate" in data else None


def bundled_families() -> list[str]:
    """Names of the layout families shipped inside the package (``mm_envs/families/*.toml``)."""
    files = resources.files("mm_envs") / "families"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_family(family: str | Path) -> LayoutFamily:
    """A bundled layout family by name (``"layouts2"``) or a family file by path.

    A family file holds ``name``, an optional ``description`` and a ``[generate]`` table of
    generator settings without a seed (docs/scenarios.md, "Layout families").

    :param family: a bundled name (:func:`bundled_families`) or a path (str or Path).
    :raises ScenarioError: naming every malformed key and value of the file.
    :raises FileNotFoundError: for an unknown name or path.
    """
    if not isinstance(family, (str, Path)):
        raise TypeError(f"family must be a bundled name or a path, got {family!r}")
    names = bundled_families()
    if isinstance(family, str) and family in names:
        text = (resources.files("mm_envs") / "families" / f"{family}.toml").read_text(encoding="utf-8")
        source = f"{family!r} (bundled)"
    else:
        path = Path(family)
        if not path.is_file():
            raise FileNotFoundError(
                f"unknown layout family {str(family)!r}: no such file, and not one of the bundled families {names}"
            )
        text, source = path.read_text(encoding="utf-8"), str(path)
    name, description, options = parse_family(text, source)
    return LayoutFamily(name, description, options)
