"""Layout families as scenarios: a layout per reset, per env in the batched faces.

Each env of a batched family equals the same env run alone on its layout (a fixed scenario
made by ``family.scenario(seed)``), step for step; the reset option fixes the layout; the
split keeps training and held-out layouts apart; bad values are refused naming the field.
"""

from __future__ import annotations

import functools
import inspect
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from _rows import agent_rows, assert_row  # tests/envs/_rows.py
from gymnasium.vector import AutoresetMode

import mm_envs
from mm_envs.envs.config import EnvConfig
from mm_envs.envs.gym_env import MMParkingEnv
from mm_envs.envs.task import ParkingTask
from mm_envs.envs.vector import MMParkingVectorEnv
from mm_envs.envs.world import World

INFO_KEYS = ("is_success", "violation", "violation_family", "avoidance_minima", "cost", "lyapunov", "present")
# the opt-in blocks that read each layout's records: the own bay (targets, workspace) and the
# nearest obstacles (walls, discs, every bay line and its owner)
BLOCKS = {"observe_target": True, "observe_obstacles": 6, "observe_time": True}


def _single(scenario, state, **kw):
    """A ParallelEnv on one layout, started from ``state``."""
    env = mm_envs.parallel_env(scenario=scenario, **kw)
    obs, infos = env.reset(seed=0, options={"state": state})
    return env, obs, infos


_rows = functools.partial(agent_rows, info_keys=INFO_KEYS)
_compare = assert_row


GUIDED = {"observe_guide": True, "reward_weights": {"guide": 1.0}}


@pytest.mark.parametrize(
    ("family", "mode", "scale", "extra"),
    [("layouts2", "residual", 0.5, {}), ("layouts1", "acceleration", 1.0, {}), ("layouts2", "residual", 0.5, GUIDED)],
    ids=["layouts2-residual", "layouts1-acceleration", "layouts2-guided"],
)
def test_each_env_of_a_batched_family_equals_its_layout_run_alone(
    family: str, mode: str, scale: float, extra: dict
) -> None:
    """Through next-step autoresets (each a new layout in that row only), every row equals a
    ParallelEnv on ``family.scenario(seed)`` from the same start: observations (with the
    blocks that read the layout, and the guide features of each layout's own guide field),
    rewards (with the guide term), ends and infos."""
    B = 3
    kw = {"action_mode": mode, "max_episode_steps": 12, **BLOCKS, **extra}
    benv = mm_envs.batched_parallel_env(B, scenario=family, autoreset_mode=AutoresetMode.NEXT_STEP, **kw)
    fam = mm_envs.load_family(family)
    obs, infos = benv.reset(seed=21)
    seeds = benv.layout_seeds
    assert len(set(seeds.tolist())) == B  # a layout of its own in every env
    singles = []
    for b in range(B):
        sc = fam.scenario(int(seeds[b]))
        assert benv.scenario_of(b) == sc
        env, o, inf = _single(sc, benv.physical_state[b], **kw)
        _compare({"obs": obs, **infos}, b, _rows(env, o, infos=inf), f"reset, env {b}")
        singles.append(env)
    rng = np.random.default_rng(4)
    pending = np.zeros(B, dtype=bool)
    layouts_seen = set(seeds.tolist())
    events = {"resets": 0, "ended": 0}
    for t in range(40):
        actions = (scale * rng.uniform(-1, 1, (B, benv.n, 4))).astype(np.float32)
        obs, rew, term, trunc, infos = benv.step(actions)
        got = {"obs": obs, "rew": rew, "term": term, "trunc": trunc, **infos}
        for b in range(B):
            where = f"step {t}, env {b}"
            if pending[b]:  # reset on this step: a new layout, and the row's first observation
                seed = int(benv.layout_seeds[b])
                assert seed not in layouts_seen
                layouts_seen.add(seed)
                sc = fam.scenario(seed)
                assert benv.scenario_of(b) is sc  # the family's cached layout
                env, o, inf = _single(sc, benv.physical_state[b], **kw)
                _compare(got, b, _rows(env, o, infos=inf), where + " (reset)")
                singles[b] = env
                pending[b] = False
                events["resets"] += 1
                continue
            env = singles[b]
            single = _rows(env, *env.step({a: actions[b, i] for i, a in enumerate(env.possible_agents)}))
            _compare(got, b, single, where)
            if not env.agents:
                pending[b] = True
                events["ended"] += 1
    assert events["resets"] >= B and events["ended"] >= B


def test_the_vector_env_of_a_family_equals_the_gym_env_on_each_layout() -> None:
    B = 2
    kw = {"action_mode": "residual", "max_episode_steps": 6, **BLOCKS}
    venv = MMParkingVectorEnv(B, scenario="layouts2", **kw)
    fam = mm_envs.load_family("layouts2")
    obs, _ = venv.reset(seed=8)
    rng = np.random.default_rng(1)
    singles = []
    for b in range(B):
        env = MMParkingEnv(scenario=fam.scenario(int(venv.layout_seeds[b])), **kw)
        o, _ = env.reset(options={"state": venv.physical_state[b]})
        np.testing.assert_array_equal(obs[b], o)
        singles.append(env)
    for t in range(5):
        a = rng.uniform(-0.5, 0.5, (B, 8)).astype(np.float32)
        obs, rew, term, trunc, _ = venv.step(a)
        for b, env in enumerate(singles):
            o, r, te, tr, _ = env.step(a[b])
            np.testing.assert_array_equal(obs[b], o, err_msg=f"step {t}, env {b}")
            assert (rew[b], term[b], trunc[b]) == (r, te, tr)


def test_rows_of_different_obstacle_and_line_counts_equal_their_worlds_alone() -> None:
    """The padded records: one world whose rows hold layouts of different q and K (a family
    layout and random2) steps each row as a world of that scenario alone."""
    cfg = EnvConfig(scenario="random2", action_mode="residual", **BLOCKS)
    a = mm_envs.load_family("layouts2").scenario(3)
    b = mm_envs.load_scenario("random2")
    assert (len(a.obstacles), len(a.segments)) != (len(b.obstacles), len(b.segments))
    alone = [World(sc, cfg, 1) for sc in (a, b)]
    size = max(w.params.shape[1] for w in alone) + 7, max(w.norm.shape[1] for w in alone) + 5
    both = World(a, cfg, 2, capacity=size)
    both.set_scenario(np.array([1]), b)
    assert both.params[1, 0:3].tolist() == [2, len(b.obstacles), len(b.segments)]
    assert not both.params[0, alone[0].params.shape[1] :].any()  # zero padding
    rng = np.random.default_rng(0)
    starts = [mm_envs.sample_start(sc, rng) for sc in (a, b)]
    both.load(None, np.stack(starts))
    for k, w in enumerate(alone):
        w.load(None, starts[k][None])
    both.step(np.zeros(2, dtype=bool), np.ones(2, dtype=bool))
    for w in alone:
        w.step(np.zeros(1, dtype=bool), np.ones(1, dtype=bool))
    for t in range(4):
        u = rng.uniform(-1, 1, (2, 2, 4))
        both.controls[:] = u
        both.step(np.ones(2, dtype=bool))
        for k, w in enumerate(alone):
            w.controls[:] = u[k]
            w.step(np.ones(1, dtype=bool))
            for name in ("state", "obs", "phys", "event"):
                np.testing.assert_array_equal(getattr(both, name)[k], getattr(w, name)[0], err_msg=f"{t} {k} {name}")


def test_the_reset_option_fixes_the_layout_in_every_face() -> None:
    fam = mm_envs.load_family("layouts1")
    s = fam.seeds("train", 3)[2]
    env = gym.make("MMParking-v1", scenario="layouts1")
    env.reset(seed=1, options={"layout_seed": s})
    assert env.unwrapped.layout_seed == s and env.unwrapped.scenario == fam.scenario(s)
    env.reset(seed=2)  # the next reset draws again
    assert env.unwrapped.layout_seed != s
    penv = mm_envs.parallel_env(scenario="layouts1")
    penv.reset(seed=5, options={"layout_seed": s})
    assert penv.layout_seed == s and penv.scenario.name == f"layouts1-{s}"
    benv = mm_envs.batched_parallel_env(3, scenario="layouts1")
    benv.reset(seed=0, options={"layout_seed": s})
    assert benv.layout_seeds.tolist() == [s] * 3
    per_env = fam.seeds("train", 3)
    benv.reset(seed=0, options={"layout_seed": np.array(per_env)})
    assert benv.layout_seeds.tolist() == per_env
    # a masked reset changes only the masked env's layout
    benv.reset(options={"layout_seed": s, "reset_mask": np.array([False, True, False])})
    assert benv.layout_seeds.tolist() == [per_env[0], s, per_env[2]]


def test_the_same_seed_draws_the_same_layouts_and_starts() -> None:
    a = mm_envs.batched_parallel_env(2, scenario="layouts2")
    b = mm_envs.batched_parallel_env(2, scenario="layouts2")
    oa, _ = a.reset(seed=9)
    ob, _ = b.reset(seed=9)
    np.testing.assert_array_equal(oa, ob)
    assert a.layout_seeds.tolist() == b.layout_seeds.tolist()
    # env i of a batch is the single env reset with seed + i
    single = mm_envs.parallel_env(scenario="layouts2")
    single.reset(seed=10)
    assert single.layout_seed == int(a.layout_seeds[1])
    np.testing.assert_array_equal(single.physical_state, a.physical_state[1])


@pytest.mark.parametrize(("split", "want"), [("train", "train"), ("heldout", "test")])
def test_a_split_only_ever_draws_its_own_layouts(split: str, want: str) -> None:
    task = ParkingTask(EnvConfig(scenario="layouts1", layout_split=split), 1)
    rng = np.random.default_rng(0)
    drawn = [task.draw_layout_seed(rng) for _ in range(3000)]
    assert {mm_envs.LayoutFamily.split(s) for s in drawn} == {want}
    assert len(set(drawn)) == len(drawn)
    # and through the env's resets, autoresets included
    env = mm_envs.batched_parallel_env(4, scenario="layouts1", layout_split=split, max_episode_steps=1)
    env.reset(seed=3)
    seen = set(env.layout_seeds.tolist())
    for _ in range(30):
        env.step(np.zeros((4, 1, 4), dtype=np.float32))
        seen |= set(env.layout_seeds.tolist())
    assert len(seen) > 30 and {mm_envs.LayoutFamily.split(s) for s in seen} == {want}


def test_all_draws_both_splits() -> None:
    task = ParkingTask(EnvConfig(scenario="layouts1", layout_split="all"), 1)
    rng = np.random.default_rng(0)
    kinds = [mm_envs.LayoutFamily.split(task.draw_layout_seed(rng)) for _ in range(500)]
    assert 0.1 < kinds.count("test") / len(kinds) < 0.3


@pytest.mark.parametrize(
    ("kwargs", "options", "match"),
    [
        ({}, {"layout_seed": -1}, r"options\['layout_seed'\] must be an integer >= 0, got -1"),
        ({}, {"layout_seed": "3"}, r"options\['layout_seed'\] must be an integer >= 0, got '3'"),
        ({}, {"layout_seed": True}, r"options\['layout_seed'\] must be an integer >= 0, got True"),
        ({}, {"layout_seed": 1}, r"options\['layout_seed'\]: layout 1 of 'layouts1' is a heldout layout"),
        ({"layout_split": "heldout"}, {"layout_seed": 0}, r"layout 0 of 'layouts1' is a train layout"),
        ({"scenario": "scenario1"}, {"layout_seed": 0}, r"options\['layout_seed'\]: a layout seed needs a layout"),
        ({}, {"scenario": "random1"}, r"options\['scenario'\]: this env draws the layouts of the family"),
    ],
)
def test_bad_layout_options_are_refused_naming_the_field(kwargs: dict, options: dict, match: str) -> None:
    assert mm_envs.LayoutFamily.split(1) == "test" and mm_envs.LayoutFamily.split(0) == "train"
    kw = {"scenario": "layouts1", **kwargs}
    env = gym.make("MMParking-v1", **kw)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_bad_split_family_and_per_env_seeds_are_refused() -> None:
    with pytest.raises(ValueError, match=r"layout_split must be one of \('train', 'heldout', 'all'\), got 'test'"):
        mm_envs.parallel_env(scenario="layouts1", layout_split="test")
    with pytest.raises(ValueError, match=r"scenario: unknown scenario 'layouts3'.*bundled layout families"):
        mm_envs.parallel_env(scenario="layouts3")
    with pytest.raises(FileNotFoundError):  # also an OSError, as the scenario loader's
        mm_envs.parallel_env(scenario="layouts3")
    env = mm_envs.batched_parallel_env(2, scenario="layouts1")
    with pytest.raises(ValueError, match=r"options\['layout_seed'\] must be an integer >= 0 or 2 of them"):
        env.reset(seed=0, options={"layout_seed": [0, 2, 3]})
    with pytest.raises(ValueError, match=r"options\['layout_seed'\]\[1\]: layout 1 of 'layouts1' is a heldout"):
        env.reset(seed=0, options={"layout_seed": [0, 1]})
    # each env holds its layout's guide fields: refused, before they are made, past 2 GiB
    with pytest.raises(
        ValueError, match=r"observe_guide: the guide fields of 5000 envs of the layout family 'layouts4' take 3\.0 GiB"
    ):
        mm_envs.batched_parallel_env(5000, scenario="layouts4", observe_guide=True)


def test_a_family_file_is_a_scenario_too(tmp_path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\n[generate]\nrobots = 1\nbays = 2\nobstacles = 0\n', encoding="utf-8")
    env = mm_envs.parallel_env(scenario=str(path))
    env.reset(seed=0)
    assert env.scenario.name == f"mine-{env.layout_seed}" and not env.scenario.obstacles


def test_the_layouts_of_a_reset_seed_are_the_same_in_another_process() -> None:
    code = (
        "import json, mm_envs; e = mm_envs.batched_parallel_env(3, scenario='layouts4'); e.reset(seed=123); "
        "print(json.dumps([e.layout_seeds.tolist(), e.physical_state.round(12).tolist()]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    seeds, states = json.loads(out.strip().splitlines()[-1])
    env = mm_envs.batched_parallel_env(3, scenario="layouts4")
    env.reset(seed=123)
    assert seeds == env.layout_seeds.tolist()
    np.testing.assert_array_equal(np.array(states), env.physical_state.round(12))


def test_the_non_counting_unpack_is_a_copy_of_unpack_params() -> None:
    """The env kernels read a parameter row per env with ``unpack_params_view`` (no reference
    counting), a copy of ``unpack_params``'s body under its own name (sharing the Python function
    would share its cache entries, and a counting caller could run the non-counting code)."""
    from mm_envs.core import layout

    body = [inspect.getsource(f.py_func).split('"""')[-1] for f in (layout.unpack_params, layout.unpack_params_view)]
    assert body[0] == body[1] and layout.unpack_params.py_func is not layout.unpack_params_view.py_func
    assert layout.unpack_params_view.targetoptions.get("_nrt") is False


def test_a_start_curriculum_moves_each_env_toward_its_own_layouts_target() -> None:
    from mm_envs.envs.curriculum import TowardTarget

    plain = mm_envs.batched_parallel_env(3, scenario="layouts1")
    moved = mm_envs.batched_parallel_env(3, scenario="layouts1")
    moved.set_start_curriculum(TowardTarget(begin=0.3))
    plain.reset(seed=2)
    moved.reset(seed=2)
    assert plain.layout_seeds.tolist() == moved.layout_seeds.tolist()  # the curriculum draws nothing
    weights = []
    for b in range(3):
        # x_e + w (x_s - x_e) with x_e this env's own target state, the same w in every coordinate
        target = moved.scenario_of(b).target_state()
        d_moved = (moved.physical_state[b] - target).ravel()
        d_plain = (plain.physical_state[b] - target).ravel()
        w = float(d_moved @ d_plain / (d_plain @ d_plain))
        np.testing.assert_allclose(d_moved, w * d_plain, atol=1e-9)
        assert 0.0 < w <= 1.0
        weights.append(w)
    assert min(weights) < 1.0  # moved at all


def test_a_forked_child_generates_the_layouts_its_parent_prefetched() -> None:
    """A batched family env copied into a forked process (as multiprocessing does) steps
    through its autoresets there: the parent's background thread is not in the child, so the
    child generates the prefetched layouts itself (it would wait forever otherwise)."""
    import multiprocessing as mp

    env = mm_envs.batched_parallel_env(2, scenario="layouts1", max_episode_steps=2)
    env.reset(seed=4)
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_in_child, args=(env, queue))  # fork: the env itself, not a pickled copy
    child.start()
    got = queue.get(timeout=120)
    child.join(timeout=30)
    assert got == _autoreset_layouts(env)


def _in_child(env, queue) -> None:
    queue.put(_autoreset_layouts(env))


def _autoreset_layouts(env) -> list[list[int]]:
    seen = []
    for _ in range(6):
        env.step(np.zeros((2, 1, 4), dtype=np.float32))
        seen.append(env.layout_seeds.tolist())
    return seen
