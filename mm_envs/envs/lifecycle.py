"""The fixed agent set (``finished_agents="stay"``): one definition for every face.

The task reports an agent's end on the step it happens (``terminated`` / ``truncated``
per robot, then the robot is inactive). With the fixed agent set the faces hold that
back until the whole episode is over: an agent that has finished keeps the observation
of the step it finished, gets reward 0 (the task's, for an inactive robot) and its
action is ignored; on the step on which the last agent finishes, every agent is
``terminated`` (it parked or failed) or ``truncated`` (the time limit stopped it), each
by how it finished. docs/environments.md, Episode ends.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mm_envs.core._jit import JIT_NOALLOC

__all__ = [
    "ENDED_LIVE",
    "ENDED_TERMINATED",
    "ENDED_TRUNCATED",
    "agent_ids",
    "fixed_agent_set",
    "new_ended",
    "start_episodes",
]


def agent_ids(n: int) -> list[str]:
    """The agent ids of a scenario of ``n`` robots: ``mm_<i>`` for robot i, the scenario's
    i-th (PettingZoo's ``<kind>_<index>`` style; the scenario's own names label the robots
    in what the command line prints).

    :param n: the robots.
    """
    return [f"mm_{i}" for i in range(n)]


ENDED_LIVE, ENDED_TERMINATED, ENDED_TRUNCATED = 0, 1, 2


def new_ended(num_envs: int, n: int) -> np.ndarray:
    """The per-agent end record (B, n) int8: ``ENDED_*`` codes, all live."""
    return np.zeros((num_envs, n), dtype=np.int8)


def start_episodes(ended: np.ndarray, frozen: np.ndarray, rows: np.ndarray, present: np.ndarray) -> None:
    """The fixed agent set's record of new episodes in ``rows``: a present agent is live; an
    absent one (robot dropout) has finished before the first step, as an agent that
    finished does: it keeps the empty observation (zeros), its action is ignored, and it
    is ``terminated`` on the episode's last step with every other agent.

    :param ended: (B, n) int8 ``ENDED_*``, updated.
    :param frozen: (B, n, D) the kept observations, updated.
    :param rows: (B,) bool, the rows that start new episodes.
    :param present: (B, n) bool, the robots of each row's new episode.
    """
    ended[rows] = ENDED_LIVE
    absent = rows[:, None] & ~present
    if absent.any():
        ended[absent] = ENDED_TERMINATED
        frozen[absent] = 0.0


@njit(**JIT_NOALLOC)
def fixed_agent_set(terminated, truncated, fresh, ended, frozen, obs, over):
    """Turn the task's per-step ends into the fixed agent set's, in place.

    ``terminated``, ``truncated`` (B, n) bool: the task's, this step; rewritten to the
    episode-level flags (true only on the episode's last step). ``fresh`` (B,) bool: rows
    just reset (their record is cleared, nothing else changes). ``ended`` (B, n) int8:
    ``ENDED_*`` per agent, updated. ``frozen`` (B, n, D): an agent's observation on the
    step it finished, kept. ``obs`` (B, n, D): overwritten with ``frozen`` for agents that
    finished on an earlier step. ``over`` (B,) bool: written, the episode ended this step.
    """
    B, n = terminated.shape
    D = obs.shape[2]
    for b in range(B):
        if fresh[b]:
            for i in range(n):
                ended[b, i] = ENDED_LIVE
            over[b] = False
            continue
        live = False
        changed = False
        for i in range(n):
            if ended[b, i] != ENDED_LIVE:
                for k in range(D):  # element loops: views would need numba's allocator
                    obs[b, i, k] = frozen[b, i, k]
            elif terminated[b, i] or truncated[b, i]:
                ended[b, i] = ENDED_TERMINATED if terminated[b, i] else ENDED_TRUNCATED
                for k in range(D):
                    frozen[b, i, k] = obs[b, i, k]
                changed = True
            else:
                live = True
        over[b] = changed and not live
        for i in range(n):
            terminated[b, i] = over[b] and ended[b, i] == ENDED_TERMINATED
            truncated[b, i] = over[b] and ended[b, i] == ENDED_TRUNCATED
