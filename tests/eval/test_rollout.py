"""Batched rollouts: ended episodes, and the control effort of what the task applied."""

from __future__ import annotations

import numpy as np
import pytest

from mm_envs.eval.metrics import evaluate
from mm_envs.eval.policy import LyapunovPolicy, Policy, ZeroPolicy
from mm_envs.eval.rollout import run_episodes
from mm_envs.eval.suites import suite_starts


def test_an_ended_episode_keeps_its_final_state_while_its_batch_runs() -> None:
    """Episodes run together end as each would alone: an episode ended by a violation is
    not stepped on (its robots drifting) while the rest of the batch runs, so the final
    states, and the posture errors and end modes read from them, are its own."""
    starts = suite_starts("random2", 8, 0)
    together = run_episodes(ZeroPolicy(), "random2", starts, record=0, time_limit=6.0)
    ended_early = (together.violation >= 0).any(axis=1)
    assert ended_early.any() and not ended_early.all()  # some end before the others
    for k in range(starts.shape[0]):
        alone = run_episodes(ZeroPolicy(), "random2", starts[k : k + 1], record=0, time_limit=6.0)
        np.testing.assert_array_equal(together.state[k], alone.state[0])
        np.testing.assert_array_equal(together.violation[k], alone.violation[0])


def test_control_effort_is_stable_in_the_number_of_episodes() -> None:
    """The effort metric (median over episodes of the clipped normalised |u|^2) barely moves
    as episodes are added, and stays in [0, 1] under the LbCS's start spikes (the former
    unclipped mean read 2.7, 14.1 and 83.7 on random2 at 20, 50 and 100 episodes)."""
    starts = suite_starts("random2", 100, 0)
    e = [evaluate(LyapunovPolicy(), "random2", starts[:k])[0]["control_effort"] for k in (20, 50, 100)]
    assert all(0.0 < x <= 1.0 for x in e)
    assert max(e) / min(e) < 1.1, e
    spike = evaluate(LyapunovPolicy(), "scenario2", suite_starts("scenario2", 1, 0))[0]["control_effort"]
    assert 0.0 < spike <= 1.0


class _Constant(Policy):
    """The same action for every agent, under the given policy options."""

    def __init__(self, action: list[float], action_mode: str = "residual", **env_kwargs: object) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        self.action_mode = action_mode
        self.env_kwargs = env_kwargs
        self.name = "constant"

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.action, (np.asarray(obs).shape[0], 4)).copy()


def test_effort_counts_actions_inside_the_dead_band_as_zero() -> None:
    """Actions inside action_deadband act as exactly 0: in residual mode the episodes and the
    effort are the LbCS's, in acceleration mode the effort is 0 (the clipped action times the
    scale, the former reading, was not)."""
    starts = suite_starts("random1", 3, 0)
    kw = {"time_limit": 3.0}
    lbcs = run_episodes(LyapunovPolicy(), "random1", starts, **kw)
    inside = run_episodes(_Constant([0.3, -0.3, 0.3, -0.3], action_deadband=0.5), "random1", starts, **kw)
    np.testing.assert_array_equal(inside.state, lbcs.state)
    np.testing.assert_array_equal(inside.effort, lbcs.effort)
    outside = run_episodes(_Constant([0.3, -0.3, 0.3, -0.3]), "random1", starts, **kw)
    assert not np.array_equal(outside.effort, lbcs.effort)  # the same residual without the dead band counts
    held = _Constant([0.3, -0.3, 0.3, -0.3], action_mode="acceleration", action_deadband=0.5)
    coast = run_episodes(held, "random1", starts, **kw)
    assert np.all(coast.effort == 0.0)
    np.testing.assert_array_equal(coast.state, run_episodes(ZeroPolicy(), "random1", starts, **kw).state)


def test_effort_is_what_the_speed_guard_lets_through() -> None:
    """The speed guard fades a residual that pushes a rate towards its bound: with g = 1 and
    w3 at half its bound, to 1.25 (1 - 0.25) - 0.25 = 0.6875 of it. The effort of that
    interval is u_LbCS + 0.6875 r, the effort of an unguarded 0.6875 r, not of u_LbCS + r."""
    starts = suite_starts("scenario1", 1, 0).copy()
    starts[0, :, 8] = 0.5  # both robots' w3 at half its bound (scenario1: 1 rad/s)
    scale = (5.0, 10.0, 2.0, 0.5)  # a small dw3/dt limit: nothing saturates at 2 rad/s^2
    kw = {"time_limit": 0.05}  # one interval

    def effort(push: float, guard: float) -> float:
        pol = _Constant([0.0, 0.0, 0.0, push], speed_guard=guard, action_scale=scale)
        return float(run_episodes(pol, "scenario1", starts, **kw).effort[0])

    assert effort(1.0, 1.0) == effort(0.6875, 0.0)
    assert effort(1.0, 0.0) > effort(1.0, 1.0) > effort(0.0, 0.0)


def test_env_options_that_contradict_the_policy_are_refused() -> None:
    starts = suite_starts("random1", 1, 0)
    pol = _Constant([0.0] * 4, action_deadband=0.1)
    with pytest.raises(
        ValueError, match=r"action_deadband: the policy's actions are meant for 0.1, the call asks for 0.2"
    ):
        run_episodes(pol, "random1", starts, action_deadband=0.2, time_limit=1.0)
    with pytest.raises(ValueError, match="action_mode: the policy's actions are meant for 'residual'"):
        run_episodes(pol, "random1", starts, action_mode="acceleration", time_limit=1.0)
    # the same values, and options of the task, are the caller's to add
    ep = run_episodes(pol, "random1", starts, action_deadband=0.1, time_limit=1.0)
    assert ep.config.action_deadband == 0.1 and ep.config.time_limit == 1.0


def test_a_subset_suite_runs_its_robots_from_the_full_suite_s_starts() -> None:
    full = suite_starts("random2", 4, 0)
    alone = suite_starts("random2[mm2]", 4, 0)
    np.testing.assert_array_equal(alone, full[:, [1]])  # the same held-out starts, robot mm2's column
    np.testing.assert_array_equal(suite_starts("random2[1]", 4, 0), alone)
    np.testing.assert_array_equal(suite_starts("random2", 4, 0, robots=("mm2",)), alone)
    ep = run_episodes(LyapunovPolicy(), "random2[mm2]", alone, record=0, time_limit=3.0)
    assert ep.scenario.name == "random2[mm2]" and ep.config.robots == ("mm2",) and ep.state.shape == (4, 1, 9)
    # the env option robots does the same to a plain suite
    opt = run_episodes(LyapunovPolicy(), "random2", alone, record=0, time_limit=3.0, robots=("mm2",))
    np.testing.assert_array_equal(opt.state, ep.state)
    with pytest.raises(ValueError, match=r"suite 'random2\[mm2\]' names its robots: drop the env option robots"):
        run_episodes(LyapunovPolicy(), "random2[mm2]", alone, robots=("mm2",))
    with pytest.raises(ValueError, match=r"robots\[0\]: 'random2' has no robot named 'mm7'"):
        suite_starts("random2[mm7]", 4, 0)


def test_evaluation_never_drops_a_robot() -> None:
    starts = suite_starts("random2", 2, 0)
    with pytest.raises(ValueError, match=r"robot_dropout=0.5: evaluation runs every robot of a suite"):
        run_episodes(LyapunovPolicy(), "random2", starts, robot_dropout=0.5)
    with pytest.raises(ValueError, match=r"robot_dropout=0.5: evaluation runs every robot"):
        evaluate(LyapunovPolicy(), "random2", starts, robot_dropout=0.5)
