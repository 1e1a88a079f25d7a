"""The benchmark's metrics of a suite's episodes (an episode succeeds when every robot parks).

* ``success_rate`` with its 95% Wilson interval ``success_ci`` (:func:`wilson_interval`);
* ``violation_rate``: fraction of episodes in which some robot entered an avoidance
  region, and ``violations`` per family (and ``integration``);
* ``robots_parked``: fraction of robots parked;
* ``time_to_park``: mean time [s] until the last robot parked, successful episodes;
* ``position_error`` [m] / ``angle_error`` [rad]: final end-effector distance to the
  target and largest wrapped |angle - prescribed angle| of th1..th3
  (:func:`mm_envs.core.parking.posture_errors`), mean over robots and episodes (parked
  robots keep their parked posture);
* ``min_clearance``: smallest normalised avoidance value tanh(m_f / s_f) of the
  geometric families (walls, obstacles, bay lines, antitargets, moving obstacles) seen
  by any robot during the episode, mean over episodes (0: touching a region);
* ``control_effort``: the median over episodes of each episode's mean over its live
  robot-steps of |clip(u / (5, 10, 2, 2), -1, 1)|^2 / 4, in [0, 1], u the acceleration
  the task applied at the start of each interval (acceleration mode: the scaled action
  after the dead band; residual mode: u_LbCS plus the residual after the dead band, the
  safety filter and the speed guard), normalised by the default acceleration limits
  whatever the policy's ``action_scale``. Clipping at the limits keeps the LbCS's
  unbounded start spikes (1518 m/s^2 at Scenario 2's start) from dominating, and the
  median keeps a few such episodes from moving the figure as episodes are added (an
  unclipped mean read 2.7, 14.1 and 83.7 for the LbCS on random2 at 20, 50 and 100
  episodes);
* ``end_modes`` (``failure_modes``): how each robot's episode ended, counted by mode
  (:func:`mm_envs.core.parking.end_modes`: parked, violation by family, at target with
  the posture off, heading wound, blocked by another robot, behind a bay wall, past a bay
  wall's end, elsewhere).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mm_envs.core.layout import VIOLATIONS
from mm_envs.core.parking import END_MODES, posture_errors

from .policy import Policy
from .rollout import Episodes, concat_episodes, episode_end_modes, run_episodes
from .suites import chunk_starts

__all__ = ["evaluate", "score", "wilson_interval"]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion.

    :param successes: number of successes.
    :param n: number of trials (0 gives (0, 1)).
    :param z: normal quantile (default: 95%).
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def score(ep: Episodes, failure_modes: bool = False) -> dict[str, Any]:
    """The metrics of a suite's episodes (see the module docstring).

    :param ep: the episodes (:func:`~mm_envs.eval.rollout.run_episodes`, or chunks merged
        by :func:`~mm_envs.eval.rollout.concat_episodes`).
    :param failure_modes: add ``end_modes``, the count of each robot's end mode.
    """
    E, n = ep.state.shape[0], ep.state.shape[1]
    if ep.scenarios is None:
        pos_err, dang = posture_errors(ep.scenario, ep.state)
    else:  # a layout family's suite: each episode's own targets
        per = [posture_errors(sc, ep.state[e : e + 1]) for e, sc in enumerate(ep.scenarios)]
        pos_err, dang = np.concatenate([p[0] for p in per]), np.concatenate([p[1] for p in per])
    ang_err = np.abs(dang).max(axis=2)
    success = ep.is_success.all(axis=1)
    viol = ep.violation
    s = int(success.sum())
    lo, hi = wilson_interval(s, E)
    t_park = ep.park_step.max(axis=1)[success] * ep.config.dt
    metrics = {
        "episodes": E,
        "n_robots": n,
        "successes": s,
        "success_rate": s / E,
        "success_ci": [lo, hi],
        "robots_parked": float(ep.is_success.mean()),
        "violation_rate": float((viol >= 0).any(axis=1).mean()),
        "violations": {f: float((viol == c).any(axis=1).mean()) for c, f in enumerate(VIOLATIONS)},
        "time_to_park": float(t_park.mean()) if t_park.size else None,
        "position_error": float(pos_err.mean()),
        "angle_error": float(ang_err.mean()),
        "min_clearance": float(ep.min_clearance.mean()),
        # the median over episodes of each episode's mean over robot-steps (see the module docstring)
        "control_effort": float(np.median(ep.effort)),
        "action_mode": ep.config.action_mode,
    }
    if failure_modes:
        modes = [m for e in episode_end_modes(ep) for m in e]
        keys = [*END_MODES, *sorted({m for m in modes if m not in END_MODES})]
        metrics["end_modes"] = {k: modes.count(k) for k in keys}
    return metrics


def evaluate(
    policy: Policy,
    scenario: str,
    starts: np.ndarray,
    record: int = 1,
    progress: Any = None,
    failure_modes: bool = False,
    chunk: int | None = None,
    layout_seeds: np.ndarray | None = None,
    **env_kwargs: Any,
) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Run ``policy`` from every start (:func:`~mm_envs.eval.rollout.run_episodes`, chunk
    by chunk) and score it (:func:`score`).

    :param policy: the policy (its ``action_mode`` and ``env_kwargs`` set the env).
    :param scenario: bundled scenario name.
    :param starts: start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are returned (of the first chunk).
    :param progress: optional progress bar (``update(k)``), advanced by one per control interval.
    :param failure_modes: add ``end_modes``, the count of each robot's end mode.
    :param chunk: episodes per batch (:func:`~mm_envs.eval.suites.chunk_starts`; default
        every start in one batch).
    :param layout_seeds: a layout family's suite: each start's layout (E,)
        (:func:`~mm_envs.eval.suites.suite_layouts`).
    :param env_kwargs: other env options (:func:`~mm_envs.eval.rollout.policy_config`).
    :return: (metrics dict, list of (T, n, 2) end-effector paths).
    """
    layouts = [None] * len(chunk_starts(starts, chunk)) if layout_seeds is None else chunk_starts(layout_seeds, chunk)
    parts = [
        run_episodes(policy, scenario, c, record if k == 0 else 0, progress, layouts[k], **env_kwargs)
        for k, c in enumerate(chunk_starts(starts, chunk))
    ]
    ep = concat_episodes(parts)
    return score(ep, failure_modes), ep.paths
