"""Bad input to the faces' API gets one message naming the argument and its value (no
message of an unrelated internal operation, no overflow)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import mm_envs


def _batched() -> object:
    return mm_envs.batched_parallel_env(num_envs=2, scenario="scenario1")


def _vector() -> object:
    return gym.make_vec("MMParking-v0", num_envs=2, vectorization_mode="vector_entry_point")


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
