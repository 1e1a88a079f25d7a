"""Every face reports exactly the info keys of mm_envs/envs/info.py, with their dtypes and
shapes, and docs/environments.md lists the same keys."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mm_envs
from mm_envs.envs.info import AGENT_INFO, BATCHED_INFO, CENTRAL_INFO, CONCATENATED, STACKED, VIOLATION_NAME

DOCS = Path(__file__).resolve().parents[2] / "docs" / "environments.md"


def _check_array(key: str, value: np.ndarray, field, shape: tuple[int, ...]) -> None:
    assert isinstance(value, np.ndarray), key
    assert value.dtype == field.dtype and value.shape == shape, (key, value.dtype, value.shape)
    if field.bounds is not None:
        assert field.bounds[0] <= value.min() and value.max() <= field.bounds[1], key


def _check_value(key: str, value, field, shape: tuple[int, ...]) -> None:
    """A per-env or per-agent dict value: a Python number for a scalar key, else an array."""
    if shape == ():
        assert type(value) is {np.bool_: bool, np.int64: int, np.float64: float, np.object_: str}[field.dtype], key
        if field.bounds is not None:
            assert field.bounds[0] <= value <= field.bounds[1], key
    else:
        _check_array(key, value, field, shape)


@pytest.mark.parametrize("names", [False, True])
def test_parallel_env_infos(names: bool) -> None:
    env = mm_envs.parallel_env(scenario="scenario2", violation_names=names)
    schema = {**AGENT_INFO, **(VIOLATION_NAME if names else {})}
    _, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        assert set(infos) == set(env.possible_agents)
        for info in infos.values():
            assert list(info) == list(schema)
            for key, field in schema.items():
                _check_value(key, info[key], field, field.shape)
        *_, infos = env.step({a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents})


@pytest.mark.parametrize("names", [False, True])
def test_batched_env_infos(names: bool) -> None:
    B = 3
    env = mm_envs.batched_parallel_env(B, scenario="scenario2", violation_names=names)
    schema = {**BATCHED_INFO, **(VIOLATION_NAME if names else {})}
    _, infos = env.reset(seed=0)
    for _ in range(2):
        assert list(infos) == list(schema)
        for key, field in schema.items():
            _check_array(key, infos[key], field, (B, env.n, *field.shape))
        *_, infos = env.step(np.zeros((B, env.n, 4), dtype=np.float32))


def test_centralised_infos() -> None:
    env = gym.make("MMParking-v1")
    n = env.unwrapped.task.n
    _, info = env.reset(seed=0)
    for _ in range(2):
        assert list(info) == list(CENTRAL_INFO)
        for key, field in CENTRAL_INFO.items():
            _check_value(key, info[key], field, field.shape_for(n))
        *_, info = env.step(np.zeros(4 * n, dtype=np.float32))


def test_vector_env_infos() -> None:
    B = 3
    env = gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point")
    n = env.unwrapped.task.n
    _, infos = env.reset(seed=0)
    for _ in range(2):
        assert [k for k in infos if not k.startswith("_")] == list(CENTRAL_INFO)
        for key, field in CENTRAL_INFO.items():
            _check_array(key, infos[key], field, (B, *field.shape_for(n)))
            assert infos["_" + key].dtype == np.bool_ and infos["_" + key].shape == (B,)
        *_, infos = env.step(np.zeros((B, 4 * n), dtype=np.float32))


def _doc_table(section: str) -> dict[str, list[str]]:
    """key -> the other cells of the first table under ``## section``."""
    text = DOCS.read_text(encoding="utf-8").split(f"## {section}\n", 1)[1]
    rows = {}
    for line in text.splitlines():
        if not line.startswith("|"):
            if rows:
                break
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        m = re.fullmatch(r"`(\w+)`", cells[0])
        if m:
            rows[m[1]] = cells[1:]
    return rows


def _doc_shape(field, central: bool) -> str:
    if not central:
        return "(" + ", ".join(map(str, field.shape)) + ",)"
    if field.robots == STACKED:
        return "(" + ", ".join(["n", *map(str, field.shape)]) + ("," if not field.shape else "") + ")"
    if field.robots == CONCATENATED:
        return f"({int(np.prod(field.shape))}n,)"
    return ""


def test_the_documented_info_table_is_the_schema() -> None:
    rows = _doc_table("Info")
    per_agent = {**BATCHED_INFO, **VIOLATION_NAME}
    assert set(rows) == set(per_agent) | set(CENTRAL_INFO)
    for key, (agent_cell, central_cell) in rows.items():
        assert (agent_cell != "-") == (key in per_agent), key
        assert (central_cell != "-") == (key in CENTRAL_INFO), key
        if key in per_agent and per_agent[key].shape:
            assert _doc_shape(per_agent[key], False) in agent_cell, key
        if key in CENTRAL_INFO and _doc_shape(CENTRAL_INFO[key], True):
            assert _doc_shape(CENTRAL_INFO[key], True) in central_cell, key
    # the batched face's row names its keys
    batched = _doc_table("Batched multi-agent env")["infos"][0]
    assert set(re.findall(r"`(\w+)`", batched)) == set(BATCHED_INFO)


def test_if_violation_reads_right_in_every_face() -> None:
    # the v0 code -1 for "none" was truthy: `if info["violation"]:` read every step as a violation
    env = mm_envs.parallel_env(scenario="scenario2")
    zero = {a: np.zeros(4, np.float32) for a in env.possible_agents}
    _, infos = env.reset(seed=0)
    assert not any(i["violation"] for i in infos.values()) and all(i["violation_family"] == -1 for i in infos.values())
    seen = False
    for _ in range(200):
        _, _, _, _, infos = env.step(zero)
        for i in infos.values():
            assert bool(i["violation"]) == (i["violation_family"] >= 0)  # the bool says what the code says
            seen |= i["violation"]
        if not env.agents:
            break
    assert seen, "zero acceleration coasts into a region in Scenario 2"
    genv = gym.make("MMParking-v1", scenario="scenario2")
    _, info = genv.reset(seed=0)
    assert info["violation"] is False
    for _ in range(200):
        _, _, term, trunc, info = genv.step(np.zeros(genv.action_space.shape, np.float32))
        assert info["violation"] == (info["violation_family"] >= 0)
        if term or trunc:
            break
    assert info["violation"] is True
    benv = mm_envs.batched_parallel_env(num_envs=2, scenario="scenario2")
    _, binfo = benv.reset(seed=0)
    assert binfo["violation"].dtype == np.bool_ and not binfo["violation"].any()
    for _ in range(200):
        _, _, _, _, binfo = benv.step(np.zeros((2, 4, 4)))
        np.testing.assert_array_equal(binfo["violation"], binfo["violation_family"] >= 0)
        if binfo["violation"].any():
            break
    assert binfo["violation"].any()


def test_the_v0_ids_name_their_successor() -> None:
    with pytest.raises(gym.error.DeprecatedEnv, match="MMParking-v1"):
        gym.make("MMParking-v0")
