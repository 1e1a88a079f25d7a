"""Bad input to the faces' API gets one message naming the argument and its value (no
message of an unrelated internal operation, no overflow)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mm_envs


def _batched(scenario: str = "scenario1") -> object:
    return mm_envs.batched_parallel_env(num_envs=2, scenario=scenario)


def _vector(scenario: str = "scenario1") -> object:
    return gym.make_vec("MMParking-v1", num_envs=2, vectorization_mode="vector_entry_point", scenario=scenario)


@pytest.mark.parametrize("make", [_batched, _vector], ids=["batched", "vector"])
@pytest.mark.parametrize("seed", [1.5, "3", [1, 2.5], True])
def test_a_seed_that_is_no_int_is_named(make, seed) -> None:
    env = make()
    with pytest.raises(TypeError, match=r"seed must be None, an int or a list of num_envs = 2 ints"):
        env.reset(seed=seed)
    env.reset(seed=[3, None])  # one seed or None per env is taken


@pytest.mark.parametrize("make", [_batched, _vector], ids=["batched", "vector"])
def test_options_that_are_no_mapping_are_named(make) -> None:
    env = make()
    with pytest.raises(TypeError, match=r"options must be a dict or None, got \[1, 2\]"):
        env.reset(options=[1, 2])


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"time_limit": 1e308}, "gives inf control intervals"),
        ({"dt": 1e-9}, "gives 6e\\+10 control intervals"),
    ],
)
def test_an_endless_episode_is_refused_not_overflowed(kwargs: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=f"{needle} per episode; at most 1,000,000"):
        mm_envs.parallel_env(scenario="scenario1", **kwargs)
    # a step cap makes it a finite episode: taken, and the cap is the limit
    env = mm_envs.parallel_env(scenario="scenario1", max_episode_steps=50, **kwargs)
    assert env.task.config.step_limit == 50


@pytest.mark.parametrize("make", [_batched, _vector], ids=["batched", "vector"])
def test_a_partial_reset_never_leaves_envs_without_an_episode(make) -> None:
    env = make()
    partial = np.array([True, False])
    with pytest.raises(ValueError, match=r"leaves out env\(s\) \[1\], which have no episode yet"):
        env.reset(seed=0, options={"reset_mask": partial})
    env.reset(seed=0)
    env.reset(options={"reset_mask": partial})  # now env 1 keeps its episode
    with pytest.raises(ValueError, match=r"options\['scenario'\] changes the layout of every env"):
        env.reset(options={"scenario": "scenario1", "reset_mask": partial})
    env.reset(options={"scenario": "scenario1", "reset_mask": np.array([True, True])})


@pytest.mark.parametrize("make", [_batched, _vector], ids=["batched", "vector"])
def test_a_refused_step_changes_nothing_and_ignored_entries_are_ignored(make) -> None:
    env, twin = make("random2"), make("random2")  # random starts: a second draw would show
    shape = env.action_space.shape
    push = np.zeros(shape)
    push.reshape(2, 2, 4)[0, :, 0] = 1.0  # env 0 accelerates past its speed bound; env 1 is the LbCS
    for e in (env, twin):
        e.reset(seed=0)
    for _ in range(400):
        out = [e.step(push) for e in (env, twin)][0]
        term, trunc = np.asarray(out[2]).reshape(2, -1), np.asarray(out[3]).reshape(2, -1)
        if (term | trunc)[0].all():
            break
    else:
        pytest.fail("env 0 did not end")
    nan_live = push.copy()
    nan_live.reshape(2, 2, 4)[1] = np.nan  # env 1 is live: refused, before env 0 restarts
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(nan_live)
    nan_ignored = push.copy()
    nan_ignored.reshape(2, 2, 4)[0] = np.nan  # env 0 restarts at this step: its actions are ignored
    a = env.step(nan_ignored)
    b = twin.step(push)
    for x, y in zip(a[:4], b[:4], strict=True):
        np.testing.assert_array_equal(x, y)  # the refused step left no trace: env still equals its twin
