"""How a robot's episode ended: the multi-robot mode "blocked by another robot"."""

from __future__ import annotations

import numpy as np

import mm_envs
from mm_envs.core.parking import END_MODES, end_modes

SC = mm_envs.load_scenario("random2")  # 28 x 28 m, one obstacle disc at (12, 15), r = 2


def _pair(gap_y: float, v1: float = 0.0) -> np.ndarray:
    """Two stopped robots in the open lower-right area, robot 1 ``gap_y`` m above robot 0."""
    x = SC.initial_state().copy()
    x[:, 5:] = 0.0
    x[0, :2] = (21.0, 8.0)
    x[1, :2] = (21.0, 8.0 + gap_y)
    x[1, 5] = v1
    return x[None]


def _modes(x, parked=(False, False), violation=(-1, -1)):
    return end_modes(SC, x, np.array([parked]), np.array([violation]))[0]


def test_two_stopped_robots_that_are_each_others_nearest_obstacle_are_blocked() -> None:
    assert "blocked by another robot" in END_MODES
    assert _modes(_pair(3.2)) == ["blocked by another robot"] * 2


def test_a_moving_parked_failed_or_distant_partner_is_no_block() -> None:
    assert "blocked by another robot" not in _modes(_pair(3.2, v1=0.5))  # one still moves
    assert _modes(_pair(3.2), parked=(True, False))[1] != "blocked by another robot"
    assert _modes(_pair(3.2), violation=(4, -1))[1] != "blocked by another robot"
    assert "blocked by another robot" not in _modes(_pair(16.0))  # the disc at (12, 15) is nearer


def test_a_fixed_obstacle_nearer_than_the_other_robot_is_no_block() -> None:
    assert _modes(_pair(4.5)) == ["blocked by another robot"] * 2  # in the open
    x = _pair(4.5)
    x[0, :, 0] = 18.2  # platforms at x = 16: robot 0's platform 0.66 m from the disc at (12, 15)
    x[0, 0, 1], x[0, 1, 1] = 15.0, 19.5  # robot 1 is 1.82 m from robot 0, robot 0 nearer the disc
    assert "blocked by another robot" not in _modes(x)


def test_walls_do_not_count_as_obstacles() -> None:
    # the bays lie along the walls: two robots stopped there still block each other
    x = _pair(3.2)
    x[0, :, 0] = 3.6  # platforms 0.06 m from the left wall
    assert _modes(x) == ["blocked by another robot"] * 2


def test_single_robot_episodes_are_never_blocked() -> None:
    sc = mm_envs.load_scenario("random1")
    x = sc.initial_state()[None].copy()
    x[..., 5:] = 0.0
    assert end_modes(sc, x, np.zeros((1, 1), bool), -np.ones((1, 1), int))[0] != ["blocked by another robot"]


def _one_robot_at(sc, end_effector: tuple[float, float]) -> list[str]:
    x = sc.initial_state()[None].copy()
    x[..., 5:] = 0.0
    x[0, 0, :2] = end_effector
    x[0, 0, 2] = sc.robots[0].target.angles[0]  # heading at its target's: not wound
    return end_modes(sc, x, np.zeros((1, 1), bool), -np.ones((1, 1), int))[0]


def test_the_gap_between_a_bay_line_and_the_wall_behind_the_target() -> None:
    """random4's bay lines end 1.7 m short of the wall behind the target (mm1's at x = 26.3,
    the wall at x = 28): an end effector stopped in that gap, above or below the bay, is
    past a bay wall's end; inside the bay, behind a line within its extent, or far from
    the end it is not."""
    sc = mm_envs.load_scenario("random4").subset(["mm1"])
    assert "past a bay wall's end" in END_MODES
    assert _one_robot_at(sc, (27.1, 16.0)) == ["past a bay wall's end"]  # above the upper line's end
    assert _one_robot_at(sc, (27.1, 11.5)) == ["past a bay wall's end"]  # below the lower one's
    assert _one_robot_at(sc, (27.1, 14.9)) == ["elsewhere"]  # inside the bay, 0.9 m from the target
    assert _one_robot_at(sc, (24.0, 16.6)) == ["behind a bay wall"]  # outside the line, within its extent
    assert _one_robot_at(sc, (27.5, 17.6)) == ["elsewhere"]  # 2.4 m from the end: beyond a platform length
    assert _one_robot_at(sc, (18.0, 16.0)) == ["elsewhere"]  # before the mouth end (the outer one)
