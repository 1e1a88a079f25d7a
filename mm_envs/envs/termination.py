"""Episode ends: the one place that decides when an agent's episode is over.

For an agent that is still active after a control interval (specified in
docs/environments.md, Episode ends):

* **parked** (the physics reported :data:`~mm_envs.core.layout.EVENT_PARKED`, the
  definition of :mod:`mm_envs.core.parking`): terminated, a success;
* **violation** (an avoidance region entered, event 0..6, or the integrator could not
  continue, event 7): terminated, a failure; with ``end_on_failure`` a failure of any
  agent of the env terminates every agent of it;
* **time limit** (``step_limit`` intervals): truncated, unless terminated.

An agent whose episode ended is inactive from then on.
"""

from __future__ import annotations

from numba import njit

from mm_envs.core._jit import JIT_NOALLOC
from mm_envs.core.layout import EVENT_INTEGRATION, EVENT_PARKED

__all__ = ["agent_failed", "agent_parked", "episode_end", "env_failed"]


@njit(**JIT_NOALLOC)
def agent_parked(event: int) -> bool:
    """The agent reached the parking posture in this interval."""
    return event == EVENT_PARKED


@njit(**JIT_NOALLOC)
def agent_failed(event: int) -> bool:
    """The agent entered an avoidance region, or the integrator could not continue."""
    return 0 <= event <= EVENT_INTEGRATION


@njit(**JIT_NOALLOC)
def env_failed(event, active, b):
    """Some active agent of env b failed in this interval (``event``, ``active`` (B, n))."""
    for i in range(event.shape[1]):
        if active[b, i] and agent_failed(event[b, i]):
            return True
    return False


@njit(**JIT_NOALLOC)
def episode_end(event: int, env_fail: bool, end_on_failure: bool, at_limit: bool) -> tuple[bool, bool]:
    """(terminated, truncated) of an active agent after an interval."""
    term = agent_parked(event) or agent_failed(event) or (end_on_failure and env_fail)
    return term, (not term) and at_limit
