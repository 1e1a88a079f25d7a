"""Dead slots stay out of SB3's learner data: LiveReplayBuffer stores only live rows, and
LiveRolloutBuffer's minibatches hold only live rows (docs/environments.md, Dead slots)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.buffers import ReplayBuffer  # noqa: E402

from mm_envs.rl.sb3 import LiveReplayBuffer, LiveRolloutBuffer, LiveRows, dead_rows, make_vec_env  # noqa: E402

# scenario1 under the LbCS (zero residual): robot 0 parks at step ~430, robot 1 later, so
# its slot plays a dead episode until the time limit ends the env
EARLY_PARK = {"scenario": "scenario1", "action_mode": "residual", "time_limit": 23.0}
# SAC's random actions before learning starts stay small residuals, so the LbCS still parks
SMALL_RESIDUAL = {"action_scale": [0.01, 0.01, 0.01, 0.01]}


def _lbcs_steps(venv, steps: int):
    """Step ``venv`` with zero residuals; yields (obs, next_obs, actions, rewards, dones, infos, live)."""
    obs = venv.reset()
    actions = np.zeros((venv.num_envs, 4), dtype=np.float32)
    for _ in range(steps):
        live = venv.live
        new_obs, rew, done, infos = venv.step(actions)
        next_obs = new_obs.copy()
        for k in np.flatnonzero(done):
            next_obs[k] = infos[k]["terminal_observation"]
        yield obs, next_obs, actions, rew, done, infos, live
        obs = new_obs


def test_the_dead_flag_is_the_slot_being_inactive_before_the_step() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, **EARLY_PARK)
    dead = 0
    for *_, infos, live in _lbcs_steps(venv, 700):
        np.testing.assert_array_equal(dead_rows(infos), ~live)
        dead += int((~live).sum())
    assert dead > 0  # the case has dead rows


@pytest.mark.parametrize("scenarios", ["scenario1", ["scenario1", "random2"]], ids=["batched", "mix"])
def test_live_replay_buffer_holds_exactly_the_live_rows(scenarios) -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, **{**EARLY_PARK, "scenario": scenarios})
    slots, steps = venv.num_envs, 700
    kw = {"device": "cpu", "n_envs": slots}
    plain = ReplayBuffer(steps * slots, venv.observation_space, venv.action_space, **kw)
    live_buf = LiveReplayBuffer(steps * slots, venv.observation_space, venv.action_space, **kw)
    lives = []
    for obs, next_obs, actions, rew, done, infos, live in _lbcs_steps(venv, steps):
        rng_actions = np.random.default_rng(len(lives)).uniform(-1, 1, actions.shape).astype(np.float32)
        for buf in (plain, live_buf):
            buf.add(obs, next_obs, rng_actions, rew, done, infos)
        lives.append(live)
    live = np.array(lives)  # (steps, slots)
    assert (~live).any() and live_buf.rows_dropped == int((~live).sum()) and live_buf.rows_seen == live.size
    n = int(live.sum())
    assert live_buf.pos == n and not live_buf.full
    # the live rows, in the order they came, exactly as SB3's buffer holds them
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        want = getattr(plain, name)[:steps][live]
        np.testing.assert_array_equal(getattr(live_buf, name)[:n, 0], want, err_msg=name)
    assert live_buf.timeouts[:n].any() and live_buf.dones[:n].any()  # ends of both kinds are kept
    # a sample holds stored rows only
    sample = live_buf.sample(512)
    stored = {row.tobytes() for row in live_buf.observations[:n, 0]}
    assert all(row.numpy().tobytes() in stored for row in sample.observations)


def test_live_replay_buffer_wraps_around_its_capacity() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, **EARLY_PARK)
    kw = {"device": "cpu", "n_envs": venv.num_envs}
    buf = LiveReplayBuffer(1000, venv.observation_space, venv.action_space, **kw)
    kept = []
    for obs, next_obs, actions, rew, done, infos, live in _lbcs_steps(venv, 700):
        buf.add(obs, next_obs, actions, rew, done, infos)
        kept += list(obs[live])
    assert buf.full and buf.pos == len(kept) % 1000
    last = np.array(kept[-1000:])  # the ring holds the newest 1000 live rows
    np.testing.assert_array_equal(np.roll(buf.observations[:, 0], -buf.pos, axis=0), last)


def test_live_replay_buffer_refuses_the_memory_saving_variant() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **EARLY_PARK)
    with pytest.raises(ValueError, match="optimize_memory_usage"):
        LiveReplayBuffer(
            100,
            venv.observation_space,
            venv.action_space,
            n_envs=2,
            optimize_memory_usage=True,
            handle_timeout_termination=False,
        )


def test_live_rollout_buffer_yields_only_live_rows() -> None:
    import torch

    venv = make_vec_env("mm_parking_v1", n_envs=2, seed=0, **EARLY_PARK)
    slots, steps = venv.num_envs, 700
    buf = LiveRolloutBuffer(steps, venv.observation_space, venv.action_space, device="cpu", n_envs=slots)
    lives, starts = [], np.ones(slots, dtype=np.float32)
    for t, (obs, _, actions, rew, done, infos, live) in enumerate(_lbcs_steps(venv, steps)):
        row_id = torch.as_tensor(t * slots + np.arange(slots), dtype=torch.float32)  # tags each row
        buf.mark(infos)
        buf.add(obs, actions, rew, starts, row_id, torch.zeros(slots))
        starts = done.astype(np.float32)
        lives.append(live)
    live = np.array(lives)
    np.testing.assert_array_equal(buf.live_rows, live)
    buf.compute_returns_and_advantage(torch.zeros(slots), starts)
    seen = np.concatenate([b.old_values.numpy() for b in buf.get(256)]).astype(np.int64)
    assert len(seen) == len(set(seen)) == int(live.sum()) and (~live).any()
    # row t * slots + k is slot k's step t: exactly the live ones
    np.testing.assert_array_equal(np.sort(seen), np.flatnonzero(live.reshape(-1)))


def test_live_rollout_buffer_needs_the_infos() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **EARLY_PARK)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, rollout_buffer_class=LiveRolloutBuffer, device="cpu")
    with pytest.raises(RuntimeError, match="LiveRows"):
        model.learn(16)


@pytest.mark.parametrize("scenarios", ["scenario1", ["scenario1", "random2"]], ids=["batched", "mix"])
def test_sac_learns_with_no_dead_row_in_its_replay(scenarios) -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **{**EARLY_PARK, **SMALL_RESIDUAL, "scenario": scenarios})
    model = SAC(
        "MlpPolicy",
        venv,
        replay_buffer_class=LiveReplayBuffer,
        learning_starts=100,
        batch_size=32,
        train_freq=8,
        gradient_steps=1,
        policy_kwargs={"net_arch": [16, 16]},
        seed=0,
        device="cpu",
    )
    steps = 520 * venv.num_envs
    model.learn(steps)
    buf = model.replay_buffer
    assert isinstance(buf, LiveReplayBuffer) and buf.rows_seen == model.num_timesteps >= steps
    assert buf.rows_dropped > 0 and buf.pos == buf.rows_seen - buf.rows_dropped


def test_ppo_learns_on_live_rows() -> None:
    venv = make_vec_env("mm_parking_v1", n_envs=1, seed=0, **{**EARLY_PARK, **SMALL_RESIDUAL})
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=520,
        batch_size=65,
        n_epochs=1,
        rollout_buffer_class=LiveRolloutBuffer,
        policy_kwargs={"net_arch": [16, 16]},
        seed=0,
        device="cpu",
    )
    model.learn(520 * venv.num_envs, callback=LiveRows())
    buf = model.rollout_buffer
    assert isinstance(buf, LiveRolloutBuffer) and (~buf.live_rows).any()
    assert sum(len(b.actions) for b in buf.get(65)) == int(buf.live_rows.sum())
