"""``ObservationLayout.rotate_world``: random4's radial bays map onto each other by quarter turns,
and so do the observations (the basis of one teacher for every bay of random4, baselines/train/distill.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mm_envs  # noqa: F401  (registers the ids)
from mm_envs.core.domain import load_scenario, sample_starts
from mm_envs.envs.config import EnvConfig


def _turn_state(s: np.ndarray, phi: float, centre: np.ndarray) -> np.ndarray:
    """A state row (9,) turned by phi about centre: the end effector and the heading turn, the
    link angles (relative) and the rates stay."""
    out = s.copy()
    c, si = np.cos(phi), np.sin(phi)
    d = s[:2] - centre
    out[:2] = centre + [c * d[0] - si * d[1], si * d[0] + c * d[1]]
    out[2] = s[2] + phi
    return out


@pytest.mark.parametrize("observe", [{}, {"observe_target": True, "observe_guide": True, "observe_time": True}])
@pytest.mark.parametrize(("robot", "phi"), [("mm2", np.pi / 2), ("mm3", np.pi), ("mm4", -np.pi / 2)])
def test_a_robot_of_random4_seen_turned_is_robot_mm1(robot: str, phi: float, observe: dict) -> None:
    kw = {"scenario": "random4", "action_mode": "residual", "wrap_heading": "always", **observe}
    mine = gym.make("MMParkingRandom-v1", robots=[robot], **kw).unwrapped
    first = gym.make("MMParkingRandom-v1", robots=["mm1"], **kw).unwrapped
    layout = EnvConfig(**{k: v for k, v in kw.items() if k != "scenario"}).observation_layout(1)
    sc = load_scenario("random4").subset([robot])
    centre = np.array([14.0, 14.0])
    starts = sample_starts(sc, 5, 7)
    rng = np.random.default_rng(3)
    for x0 in starts:
        o_mine, _ = mine.reset(options={"state": x0})
        o_first, _ = first.reset(options={"state": _turn_state(x0[0], phi, centre)[None]})
        np.testing.assert_allclose(layout.rotate_world(o_mine, phi), o_first, atol=2e-5)
        assert not np.allclose(o_mine, o_first, atol=1e-3)  # the turn is needed: the pose differs
        for _ in range(5):  # and the same after the same actions (body-frame controls)
            a = rng.uniform(-1, 1, 4).astype(np.float32)
            o_mine, *_ = mine.step(a)
            o_first, *_ = first.step(a)
            np.testing.assert_allclose(layout.rotate_world(o_mine, phi), o_first, atol=1e-4)


def test_rotate_world_refuses_the_obstacle_blocks() -> None:
    layout = EnvConfig(observe_obstacles=2).observation_layout(1)
    with pytest.raises(ValueError, match="observe_obstacles"):
        layout.rotate_world(np.zeros(layout.own_size, dtype=np.float32), np.pi / 2)
