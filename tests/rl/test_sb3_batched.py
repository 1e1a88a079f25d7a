"""The SB3 adapter over the batched multi-agent env equals the one over ParallelEnv copies."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO  # noqa: E402

import mm_envs  # noqa: E402
from mm_envs.rl.sb3 import BatchedParallelAdapter, ParallelEnvAdapter, make_vec_env  # noqa: E402


def _pair(B: int, seed: int, **kw):
    batched = make_vec_env("mm_parking_v1", n_envs=B, seed=seed, **kw)
    copies = ParallelEnvAdapter(
        [lambda: mm_envs.parallel_env(finished_agents="leave", **kw) for _ in range(B)], seed=seed
    )
    return batched, copies


def _same_infos(a: dict, b: dict, where: str) -> None:
    assert set(a) == set(b), (where, sorted(a), sorted(b))
    for key in a:
        if key == "episode":
            assert a[key]["r"] == pytest.approx(b[key]["r"], abs=1e-12) and a[key]["l"] == b[key]["l"], where
        else:
            np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=f"{where}: {key}")


@pytest.mark.parametrize(
    ("kw", "steps", "scale"),
    [
        ({"scenario": "scenario1", "action_mode": "residual", "time_limit": 22.0}, 900, 0.05),
        ({"scenario": "scenario2", "action_mode": "acceleration"}, 200, 1.0),
        ({"scenario": "random2", "action_mode": "residual", "time_limit": 5.0}, 250, 0.3),
        ({"scenario": "random4", "action_mode": "residual", "time_limit": 2.0, "robot_dropout": 0.5}, 160, 0.3),
    ],
    ids=["parking-and-time-limit", "violations", "random-starts", "robot-dropout"],
)
def test_batched_adapter_equals_the_parallel_env_adapter(kw: dict, steps: int, scale: float) -> None:
    batched, copies = _pair(3, 11, **kw)
    assert isinstance(batched, BatchedParallelAdapter) and batched.num_envs == copies.num_envs
    np.testing.assert_array_equal(batched.reset(), copies.reset())
    rng = np.random.default_rng(0)
    seen = {"done": 0, "dead": 0, "truncated": 0}
    for t in range(steps):
        actions = (scale * rng.uniform(-1, 1, (batched.num_envs, 4))).astype(np.float32)
        got = batched.step(actions)
        want = copies.step(actions)
        for k, name in enumerate(("obs", "reward", "done")):
            np.testing.assert_array_equal(got[k], want[k], err_msg=f"step {t}: {name}")
        for j, (a, b) in enumerate(zip(got[3], want[3], strict=True)):
            _same_infos(a, b, f"step {t}, slot {j}")
        seen["done"] += int(got[2].sum())
        seen["dead"] += sum("dead" in i for i in got[3])
        seen["truncated"] += sum(bool(i.get("TimeLimit.truncated")) for i in got[3])
    assert seen["done"] > 0, seen
    if kw["scenario"] == "scenario1":  # an agent parks early, then plays its dead episode
        assert seen["dead"] > 0 and seen["truncated"] > 0, seen
    if "robot_dropout" in kw:  # a dropped robot's slot is dead from the first step of its episode
        assert seen["dead"] > 0, seen


def test_batched_adapter_needs_same_step_autoreset() -> None:
    with pytest.raises(ValueError, match="needs autoreset_mode='same_step'"):
        BatchedParallelAdapter(mm_envs.batched_parallel_env(2, scenario="scenario1"))


def test_ppo_learns_on_the_batched_adapter() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, scenario="random2", action_mode="residual")
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, verbose=0)
    model.learn(256)
    assert model.num_timesteps == 256


def test_scenario_mix_is_its_parts_side_by_side() -> None:
    """make_vec_env("mm_parking_v1", scenario=[...]): the slots of one batched adapter per
    scenario, in order, each seeded as if made alone (env seeds consecutive over the list)."""
    from mm_envs.rl.sb3 import ScenarioMixAdapter

    kw = {"action_mode": "residual", "neighbour_slots": 3, "time_limit": 3.0}
    mix = make_vec_env("mm_parking_v1", n_envs=2, seed=5, scenario=["random1", "random2", "random4"], **kw)
    assert isinstance(mix, ScenarioMixAdapter) and mix.num_envs == 2 * (1 + 2 + 4)
    parts = [
        make_vec_env("mm_parking_v1", n_envs=2, seed=5 + 2 * j, scenario=sc, **kw)
        for j, sc in enumerate(["random1", "random2", "random4"])
    ]
    np.testing.assert_array_equal(mix.reset(), np.concatenate([p.reset() for p in parts]))
    rng = np.random.default_rng(1)
    done_seen = 0
    for t in range(80):  # past the 3 s time limit: every part resets on its own
        actions = rng.uniform(-1, 1, (mix.num_envs, 4)).astype(np.float32)
        obs, rew, done, infos = mix.step(actions)
        k = 0
        for p in parts:
            o, r, d, i = p.step(actions[k : k + p.num_envs])
            np.testing.assert_array_equal(obs[k : k + p.num_envs], o, err_msg=f"step {t}")
            np.testing.assert_array_equal(rew[k : k + p.num_envs], r)
            np.testing.assert_array_equal(done[k : k + p.num_envs], d)
            assert [sorted(x) for x in infos[k : k + p.num_envs]] == [sorted(x) for x in i]
            k += p.num_envs
        done_seen += int(done.sum())
    assert done_seen >= mix.num_envs
    assert len(mix.env_method("render")) == mix.num_envs


def test_scenario_mix_needs_equal_spaces() -> None:
    with pytest.raises(ValueError, match="neighbour_slots"):
        make_vec_env("mm_parking_v1", n_envs=1, scenario=["random1", "random2"])
    with pytest.raises(ValueError, match="empty list"):
        make_vec_env("mm_parking_v1", n_envs=1, scenario=[])
