"""Batched rollouts of a policy on the task API: every episode of a suite stepped together.

Episodes run on :class:`mm_envs.envs.task.ParkingTask` (the per-agent interface under every
env face): each live agent's observation is one row of the policy's batch, so a policy
trained on one robot runs on every suite (parameter sharing, :mod:`mm_envs.eval.policy`).
The env is the policy's: its ``action_mode`` and its policy options (``env_kwargs``); other
env options may be added, never changed (:func:`policy_config`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mm_envs.core.layout import N_GEOMETRIC
from mm_envs.core.parking import Tolerances, end_modes
from mm_envs.envs.config import DEFAULT_ACTION_SCALE, POLICY_OPTIONS, EnvConfig, same_option
from mm_envs.envs.records import OBS_AVOIDANCE
from mm_envs.envs.task import ParkingTask

from .policy import Policy, call_policy
from .suites import suite_robots

__all__ = ["Episodes", "check_policy_options", "concat_episodes", "episode_end_modes", "policy_config", "run_episodes"]

# observation entries of the geometric families (walls .. moving obstacles)
GEOMETRIC = slice(OBS_AVOIDANCE, OBS_AVOIDANCE + N_GEOMETRIC)


@dataclass
class Episodes:
    """The raw outcome of :func:`run_episodes`: every episode's end, per robot.

    :ivar config: the env options the episodes ran with.
    :ivar scenario: the loaded scenario.
    :ivar state: final states (E, n, 9).
    :ivar is_success: (E, n) parked.
    :ivar violation: (E, n) violation codes (-1: none; :data:`~mm_envs.core.layout.VIOLATIONS`).
    :ivar park_step: (E, n) the control interval at which each robot parked (-1: never).
    :ivar min_clearance: (E,) smallest normalised geometric avoidance value seen.
    :ivar effort: (E,) each episode's mean over live robot-steps of |clip(u / unit)|^2 / 4,
        u the accelerations the task applied (:meth:`mm_envs.envs.world.World.applied_controls`).
    :ivar paths: end-effector paths (T, n, 2) of the first ``record`` episodes.
    :ivar scenarios: a layout family's suite: each episode's layout (E,); None: every episode
        ran ``scenario``.
    """

    config: EnvConfig
    scenario: Any
    state: np.ndarray
    is_success: np.ndarray
    violation: np.ndarray
    park_step: np.ndarray
    min_clearance: np.ndarray
    effort: np.ndarray
    paths: list[np.ndarray]
    scenarios: list[Any] | None = None

    def scenario_of(self, episode: int) -> Any:
        """The scenario (the layout, of a family's suite) of episode ``episode``.

        :param episode: the episode's index.
        """
        return self.scenario if self.scenarios is None else self.scenarios[episode]


def check_policy_options(policy: Policy, env_kwargs: dict[str, Any]) -> None:
    """Refuse a policy whose ``env_kwargs`` set anything but policy options (the tolerances,
    the time limit or the rewards would change the test it is scored on), and env options
    that contradict the policy's own (its action mode and policy options): a policy runs in
    the env its actions are meant for.

    :param policy: the policy.
    :param env_kwargs: env options asked for besides the policy's.
    """
    task_options = sorted(set(policy.env_kwargs) - set(POLICY_OPTIONS))
    if task_options:
        # a policy states what its actions and observations mean, never the test it is scored on
        raise ValueError(
            f"policy {policy.name!r}: env_kwargs sets {', '.join(task_options)}, which define(s) the task, not what "
            f"the policy's actions or observations mean; a policy may set only its policy options "
            f"({', '.join(o for o in POLICY_OPTIONS if o != 'action_mode')})"
        )
    own = {"action_mode": policy.action_mode, **policy.env_kwargs}
    for key, value in env_kwargs.items():
        if key in own and not same_option(own[key], value):
            raise ValueError(
                f"policy {policy.name!r}: {key}: the policy's actions are meant for {own[key]!r}, "
                f"the call asks for {value!r}"
            )


def policy_config(policy: Policy, scenario: str, **env_kwargs: Any) -> EnvConfig:
    """The env of ``policy`` on ``scenario``: its action mode and policy options, plus the
    other env options ``env_kwargs`` (:func:`check_policy_options`).

    :param policy: the policy (``action_mode``, ``env_kwargs``).
    :param scenario: bundled scenario name, optionally with ``[robots]``
        (:func:`~mm_envs.eval.suites.suite_robots`).
    :param env_kwargs: other env options (:class:`mm_envs.envs.config.EnvConfig`;
        ``robot_dropout`` is refused: evaluation never drops a robot).
    """
    check_policy_options(policy, env_kwargs)
    if env_kwargs.get("robot_dropout"):
        # the suite's robots are the test: evaluation never drops one (a subset is a suite of its own)
        raise ValueError(
            f"robot_dropout={env_kwargs['robot_dropout']!r}: evaluation runs every robot of a suite (dropout is a "
            "training option); evaluate a subset of robots as a suite such as 'random2[mm2]' or with robots=..."
        )
    own = {"action_mode": policy.action_mode, **policy.env_kwargs}
    kw = {**own, **env_kwargs}
    base, robots = suite_robots(scenario, kw.pop("robots", None))
    return EnvConfig(scenario=base, random_start=False, robots=robots, **kw)


def run_episodes(
    policy: Policy,
    scenario: str,
    starts: np.ndarray,
    record: int = 1,
    progress: Any = None,
    layout_seeds: np.ndarray | None = None,
    **env_kwargs: Any,
) -> Episodes:
    """Run ``policy`` from every start, all episodes stepped together on the batched task
    API, until every robot's episode has ended.

    :param policy: the policy (its ``action_mode`` and ``env_kwargs`` set the env).
    :param scenario: bundled scenario name, or a layout family.
    :param starts: start states (E, n, 9).
    :param record: number of episodes whose end-effector paths are kept.
    :param progress: optional progress bar (``update(k)``), advanced by one per control interval.
    :param layout_seeds: a layout family's suite: the layout of each episode (E,), of the
        env's ``layout_split`` (:func:`~mm_envs.eval.suites.suite_layouts`); needed there, refused otherwise.
    :param env_kwargs: other env options (:func:`policy_config`).
    """
    cfg = policy_config(policy, scenario, **env_kwargs)
    E, n = starts.shape[0], starts.shape[1]
    if policy.joint is not None and policy.joint != n:
        raise ValueError(f"a centralised policy of {policy.joint} robots cannot run {n}-robot episodes")
    task = ParkingTask(cfg, E)
    if task.family is not None:
        if layout_seeds is None or np.shape(layout_seeds) != (E,):
            raise ValueError(
                f"suite {scenario!r}: a layout family's {E} episodes need their {E} layout seeds "
                f"(mm_envs.eval.suites.suite_layouts), got {layout_seeds!r}"
            )
        task.set_layouts(np.arange(E), [int(s) for s in layout_seeds])
    elif layout_seeds is not None:
        raise ValueError(f"layout_seeds: {scenario!r} is a scenario, not a layout family")
    rows = np.ones(E, dtype=np.bool_)
    out = task.reset(rows, starts)
    policy.reset()
    unit = np.asarray(DEFAULT_ACTION_SCALE)
    park_step = np.full((E, n), -1, dtype=np.int64)
    min_clear = out.obs[:, :, GEOMETRIC].min(axis=(1, 2)).astype(np.float64)
    effort_sum = np.zeros(E)
    effort_cnt = np.zeros(E)
    paths = [[task.state[k, :, :2].copy()] for k in range(min(record, E))]
    actions = np.zeros((E, n, 4))
    step = 0
    while task.active.any():
        act = task.active.copy()
        actions[:] = 0.0
        if policy.joint is not None:  # centralised: every robot of each live env at once
            live = act.any(axis=1)
            actions[live] = np.asarray(call_policy(policy, out.obs[live]), dtype=np.float64)
            actions[~act] = 0.0  # finished robots' actions are ignored
        elif act.any():
            actions[act] = np.asarray(call_policy(policy, out.obs[act]), dtype=np.float64)
        start = task.state.copy()
        # only the envs with a robot still running: an ended episode's final state stays as it ended
        advance = act.any(axis=1)
        out = task.step(actions, advance=advance)
        # the effort of what the task applied (dead band, speed guard, safety filter), at the
        # start of the interval, normalised by the default limits whatever the policy's scale
        u = np.clip(task.world.applied_controls(start, advance) / unit, -1.0, 1.0)
        effort_sum += np.where(act, (u**2).sum(axis=2) / 4.0, 0.0).sum(axis=1)
        effort_cnt += act.sum(axis=1)
        step += 1
        newly = out.is_success & (park_step < 0)
        park_step[newly] = step
        clear = np.where(act[:, :, None], out.obs[:, :, GEOMETRIC], 1.0).min(axis=(1, 2))
        min_clear = np.minimum(min_clear, clear)
        for k in range(len(paths)):
            paths[k].append(task.state[k, :, :2].copy())
        if progress is not None:
            progress.update(1)
    return Episodes(
        config=cfg,
        scenario=task.scenario,
        state=task.state.copy(),
        is_success=task.is_success.copy(),
        violation=task.violation.copy(),
        park_step=park_step,
        min_clearance=min_clear,
        effort=effort_sum / np.maximum(effort_cnt, 1.0),
        paths=[np.stack(p) for p in paths],
        scenarios=None if task.family is None else list(task.scenarios),
    )


def episode_end_modes(ep: Episodes) -> list[list[str]]:
    """How each robot's episode ended (:func:`mm_envs.core.parking.end_modes`), per episode.

    :param ep: the output of :func:`run_episodes`.
    """
    cfg = ep.config
    tol = Tolerances(cfg.position_tolerance, cfg.angle_tolerance, cfg.speed_tolerance)
    if ep.scenarios is None:
        return end_modes(ep.scenario, ep.state, ep.is_success, ep.violation, tol)
    return [
        end_modes(sc, ep.state[e : e + 1], ep.is_success[e : e + 1], ep.violation[e : e + 1], tol)[0]
        for e, sc in enumerate(ep.scenarios)
    ]


def concat_episodes(chunks: Sequence[Episodes]) -> Episodes:
    """The episodes of several chunks of one suite as one :class:`Episodes`, in the chunks'
    order (the paths are those the chunks recorded, in practice the first chunk's).

    :param chunks: the :func:`run_episodes` outputs of consecutive chunks, same env options.
    """
    if not chunks:
        raise ValueError("no chunk of episodes to concatenate")
    first = chunks[0]
    for c in chunks[1:]:
        if c.config != first.config:
            raise ValueError(f"chunks of different env options: {first.config} and {c.config}")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(c, name) for c in chunks], axis=0)

    return Episodes(
        config=first.config,
        scenario=first.scenario,
        state=cat("state"),
        is_success=cat("is_success"),
        violation=cat("violation"),
        park_step=cat("park_step"),
        min_clearance=cat("min_clearance"),
        effort=cat("effort"),
        paths=[p for c in chunks for p in c.paths],
        scenarios=None if first.scenarios is None else [sc for c in chunks for sc in (c.scenarios or [])],
    )
