"""The domain D(L) at the scenario boundary: checked starts and targets, random starts.

Stage 2 of loading a scenario (stage 1, keys and values, is :mod:`mm_envs.scenario.loader`):
the target posture and the start must lie in D(L), where every avoidance function is
positive, because L and the controller are defined only there (docs/model.md, reading 9).
A start or target outside D(L) is reported per robot and offending object.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.scenario import Scenario, ScenarioError, Start, parse_scenario, read_scenario
from mm_envs.scenario.geometry import platform_center_to_end_effector

from .avoidance import avoidance, inside_domain
from .layout import FAMILIES

__all__ = [
    "SamplingError",
    "check_scenario",
    "domain_mask",
    "load_scenario",
    "loads_scenario",
    "sample_start",
    "sample_starts",
    "with_start",
]


class SamplingError(ScenarioError, RuntimeError):
    """A scenario's ``[random_start]`` table yields no start inside D(L) by its margin."""


def check_scenario(scenario: Scenario) -> Scenario:
    """Stage 2: raise :class:`ScenarioError` if the target posture or the start of a
    robot lies outside D(L) (naming the robot, the family, the object and the value)."""
    problems = _domain_problems(scenario, scenario.target_state(), "target") + _domain_problems(
        scenario, scenario.initial_state(), "start"
    )
    if problems:
        raise ScenarioError(scenario.source, problems)
    return scenario


def load_scenario(scenario: str | Path | Scenario) -> Scenario:
    """Load a bundled scenario by name (``"scenario1"``) or a TOML file by path.

    A string that names an existing file, or ends in ``.toml``, is a path; any other
    string must be a bundled name (:func:`mm_envs.bundled_scenarios`). A
    :class:`Scenario` is returned as is. Raises :class:`ScenarioError` naming every
    malformed key and value (and every start or target outside D(L)), and
    ``FileNotFoundError`` for an unknown name or path.
    """
    if isinstance(scenario, Scenario):
        return scenario
    return check_scenario(read_scenario(scenario))


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from TOML text (both stages)."""
    return check_scenario(parse_scenario(text, source))


def _floats(values: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def with_start(scenario: Scenario, state: np.ndarray) -> Scenario:
    """A copy of ``scenario`` whose start is ``state`` (n, 9), validated to lie inside D(L).

    Raises ``ValueError`` for a wrong shape and :class:`ScenarioError` for a state that
    is not finite or lies outside D(L) (naming the robot, the family and its value).
    """
    state = np.asarray(state, dtype=np.float64)
    if state.shape != (scenario.n_robots, 9):
        raise ValueError(f"start state must have shape ({scenario.n_robots}, 9), got {state.shape}")
    bad = [
        f"robots[{i}].start: state must be finite, got {[float(v) for v in row]}"
        for i, row in enumerate(state)
        if not np.all(np.isfinite(row))
    ]
    if bad:
        raise ScenarioError(scenario.source, bad)
    robots = tuple(
        replace(r, start=Start(_floats(s[:2]), _floats(s[2:5]), _floats(s[5:])))
        for r, s in zip(scenario.robots, state, strict=True)
    )
    new = replace(scenario, robots=robots)
    problems = _domain_problems(new, new.initial_state(), "start")
    if problems:
        raise ScenarioError(scenario.source, problems)
    return new


def sample_start(scenario: Scenario, rng: np.random.Generator, batch: int = 64) -> np.ndarray:
    """A random joint start state (n, 9) drawn from the scenario's ``random_start`` table.

    Candidates are drawn ``batch`` at a time (the batch doubles after every batch
    without an accepted candidate, up to 4096) and checked in one call of
    :func:`mm_envs.core.avoidance.avoidance`; the first candidate whose every avoidance
    function exceeds ``margin`` is returned. The result depends only on the state of
    ``rng``. Raises ``ValueError`` if the scenario has no ``[random_start]`` table and
    :class:`SamplingError` (a ``ScenarioError`` and a ``RuntimeError``) once ``max_tries``
    candidates have been rejected.
    """
    rs = scenario.random_start
    if rs is None:
        raise ValueError(f"scenario {scenario.name!r} has no [random_start] table: cannot sample a random start")
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch!r}")
    tried = 0
    size = int(batch)
    while tried < rs.max_tries:
        b = min(size, rs.max_tries - tried)
        cand = _draw_candidates(scenario, rng, b)
        hit = np.flatnonzero(domain_mask(scenario, cand, rs.margin))
        if hit.size:
            return cand[hit[0]]
        tried += b
        size = min(2 * size, 4096)
    raise SamplingError(
        scenario.source,
        [
            f"random_start: no random start with every avoidance function > margin = {rs.margin:g} in "
            f"{rs.max_tries} tries; widen the [random_start] box, lower the margin or raise max_tries"
        ],
    )


def domain_mask(scenario: Scenario, states: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Which joint states lie in D(L) by ``margin``: every avoidance function of every robot > margin.

    :param scenario: the scenario.
    :param states: joint states (b, n, 9).
    :param margin: the smallest value every avoidance function must exceed.
    :return: (b,) bool; a state with a NaN value is outside.
    """
    return inside_domain(scenario, states, margin)  # NaN compares False: rejected


def sample_starts(scenario: Scenario, count: int, seed: int) -> np.ndarray:
    """``count`` random starts (count, n, 9) drawn one after another by :func:`sample_start`
    from ``numpy.random.default_rng([seed, n_robots])``: a seeded suite of starts (the
    benchmark's held-out starts are seed 0, validation during training seed 1)."""
    rng = np.random.default_rng([int(seed), scenario.n_robots])
    return np.stack([np.asarray(sample_start(scenario, rng), dtype=np.float64) for _ in range(count)])


def _draw_candidates(scenario: Scenario, rng: np.random.Generator, b: int) -> np.ndarray:
    """``b`` unchecked draws (b, n, 9) from ``scenario.random_start`` (see :class:`RandomStart`)."""
    rs = scenario.random_start
    assert rs is not None
    shape = (b, scenario.n_robots)
    out = np.zeros(shape + (9,))
    center = np.stack([rng.uniform(*rs.platform_x, size=shape), rng.uniform(*rs.platform_y, size=shape)], axis=-1)
    out[..., 2] = rng.uniform(*rs.heading, size=shape)
    out[..., 3] = rng.uniform(*rs.link1, size=shape)
    out[..., 4] = rng.uniform(*rs.link2, size=shape)
    out[..., 5] = rng.uniform(*rs.speed, size=shape)
    out[..., :2] = platform_center_to_end_effector(center, out[..., 2:5], scenario.robot)
    return out


_BODIES = ("platform", "Link 1", "Link 2")
_WALL_SIDES = ("left wall (x = 0)", "lower wall (y = 0)", "right wall (x = width)", "upper wall (y = height)")
_RATES = ("v", "w1", "w2", "w3")


def _domain_problems(sc: Scenario, state: np.ndarray, what: str) -> list[str]:
    """Where ``state`` (n, 9) leaves D(L): one message per robot and offending object.

    Grouping: walls per side, obstacles per obstacle, bay lines per bay, antitargets per
    target, moving obstacles per pair of robots (reported once, under the lower index),
    singularities per angle, speeds per rate; each message gives the worst value.
    """
    n = sc.n_robots
    values = avoidance(sc, state)
    bay_owner = [(j, s) for j, r in enumerate(sc.robots) for s in range(len(r.bay))]
    bay_owner += [(-1, s) for s in range(len(sc.extra_bay_lines))]  # segments of no robot
    others = [[j for j in range(n) if j != i] for i in range(n)]
    bounds = sc.robot.speed_bounds
    worst: dict[tuple, tuple[float, str, str, str]] = {}
    for f, fam in enumerate(FAMILIES):
        arr = values[fam]
        for idx in np.argwhere(~(arr > 0.0)):
            i, rest = int(idx[0]), tuple(int(v) for v in idx[1:])
            v = float(arr[tuple(idx)])
            path = f"robots[{i}].{what}"
            if fam == "walls":
                k = rest[0]
                group, detail = k % 4, f"{_BODIES[0 if k < 4 else 2]} vs the {_WALL_SIDES[k % 4]}"
            elif fam == "obstacles":
                m, l = rest
                group, detail = l, f"{_BODIES[m]} vs obstacles[{l}]"
            elif fam == "bay_lines":
                m, k = rest
                j, s = bay_owner[k]
                own = " (its own bay)" if j == i else ""
                line = f"extra_bay_lines[{s}]" if j < 0 else f"robots[{j}].bay[{s}]"
                group, detail = ("extra", s) if j < 0 else j, f"{_BODIES[m]} vs {line}{own}"
            elif fam == "antitargets":
                m, jj = rest
                j = others[i][jj]
                group, detail = j, f"{_BODIES[m]} vs the target of robots[{j}] ({sc.robots[j].name!r})"
            elif fam == "moving":
                m, jj, u = rest
                j = others[i][jj]
                if j < i:
                    continue  # the same overlap, already reported under robot j
                group, detail = j, f"{_BODIES[m]} vs {_BODIES[u]} of robots[{j}] ({sc.robots[j].name!r})"
            elif fam == "singularities":
                p = rest[0]
                if p < 2:
                    path += ".angles[2]"
                    form = "S1 = |th3|" if p == 0 else "S2 = pi - |th3|"
                    group, detail = "th3", f"{form} with th3 = {state[i, 4]:.6g}"
                else:
                    path += ".angles[1]"
                    group, detail = "th2", f"S3 = (pi/2 - th2)(pi/2 + th2)/2 with th2 = {state[i, 3]:.6g}"
            else:  # speeds
                r = rest[0]
                path += f".velocities[{r}]"
                group = r
                detail = f"U{r + 1}: |{_RATES[r]}| = {abs(state[i, 5 + r]):.6g} must be < {bounds[r]:.6g}"
            gk = (i, f, group)
            if gk not in worst or v < worst[gk][0]:
                worst[gk] = (v, path, fam, detail)
    out = []
    noun = "posture" if what == "target" else "state"
    for (i, _, _), (v, path, fam, detail) in sorted(worst.items(), key=lambda kv: kv[0][:2]):
        out.append(
            f"{path}: {what} {noun} of robot {i} ({sc.robots[i].name!r}) lies outside D(L): "
            f"avoidance family {fam!r} is <= 0 ({detail}), got {v:.6g}"
        )
    return out
