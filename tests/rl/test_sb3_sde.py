"""gSDE (SB3 SAC ``use_sde=True``) on every face: it runs and learns, and its noise depends on the state."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import SAC  # noqa: E402

from mm_envs.envs import parallel_env  # noqa: E402
from mm_envs.rl.sb3 import ParallelEnvAdapter, make_vec_env  # noqa: E402

RESIDUAL = {"action_mode": "residual", "time_limit": 3.0, "action_filter": 0.5}
FACES: dict[str, Callable[[], object]] = {
    "gym": lambda: gym.make("MMParking-v1", max_episode_steps=60, **RESIDUAL),
    "vector": lambda: make_vec_env("MMParkingRandom-v1", n_envs=2, seed=0, **RESIDUAL),
    "batched": lambda: make_vec_env("mm_parking_v1", n_envs=2, seed=0, scenario="random2", **RESIDUAL),
    "mix": lambda: make_vec_env(
        "mm_parking_v1", n_envs=1, seed=0, scenario=["random1", "random2"], neighbour_slots=1, **RESIDUAL
    ),
    "parallel": lambda: ParallelEnvAdapter(
        [lambda: parallel_env(scenario="random2", finished_agents="leave", **RESIDUAL) for _ in range(2)], seed=0
    ),
}


def _sac(env: object) -> SAC:
    return SAC(
        "MlpPolicy",
        env,
        use_sde=True,
        sde_sample_freq=4,
        learning_starts=64,
        batch_size=32,
        train_freq=8,
        gradient_steps=1,
        policy_kwargs={"net_arch": [32, 32], "log_std_init": -2.0},
        seed=0,
        device="cpu",
    )


@pytest.mark.slow
@pytest.mark.parametrize("face", list(FACES))
def test_gsde_learns_a_few_hundred_steps_with_state_dependent_noise(face: str) -> None:
    model = _sac(FACES[face]())
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(300)
    assert model.num_timesteps >= 300 and model._n_updates > 0
    assert model.actor.use_sde
    assert any(
        not np.array_equal(a.numpy(), p.detach().numpy()) for a, p in zip(before, model.actor.parameters(), strict=True)
    )
    # two states from the env, one noise sample
    obs = model.env.reset()
    s1, s2 = obs[:1], obs[-1:] * 0.5
    model.actor.reset_noise(1)
    mean1, mean2 = (model.predict(s, deterministic=True)[0] for s in (s1, s2))
    a1, a1_again, a2 = (model.predict(s, deterministic=False)[0] for s in (s1, s1, s2))
    np.testing.assert_array_equal(a1, a1_again)  # the noise is a function of the state, not a fresh draw
    assert not np.allclose(a1 - mean1, a2 - mean2)  # ... and it depends on the state
    model.actor.reset_noise(1)
    assert not np.allclose(model.predict(s1, deterministic=False)[0], a1)  # a resample changes it
    assert np.all(np.abs(a1) <= 1.0) and np.all(np.abs(a2) <= 1.0)


def test_a_sampled_gsde_policy_draws_its_exploration_matrix_from_the_seed_at_each_reset() -> None:
    from baselines.policies import SB3Policy
    from baselines.train.common import checkpoint_metadata

    venv = make_vec_env("MMParkingRandom-v1", n_envs=1, seed=0, action_mode="residual")
    model = _sac(venv)
    meta = checkpoint_metadata("sb3", "sac", "MMParkingRandom-v1", {"action_mode": "residual"})
    pol = SB3Policy.from_model(model, meta, deterministic=False)
    obs = np.repeat(venv.reset(), 3, axis=0) * np.array([[1.0], [0.5], [-0.5]], dtype=np.float32)

    def sampled(seed: int) -> np.ndarray:
        pol.seed = seed
        pol.reset()
        return pol(obs)

    first = sampled(1)
    np.testing.assert_array_equal(first, pol(obs))  # between resets the matrix is kept (gSDE)
    np.testing.assert_array_equal(first, sampled(1))  # reproducible from the seed
    assert not np.allclose(first, sampled(2))  # another seed, another exploration matrix
