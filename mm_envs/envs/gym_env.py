"""Gymnasium ``MMParking-v0``: the centralised single-agent view of the parking task."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from .config import EnvConfig
from .task import VIOLATIONS, ParkingTask, StepBatch

__all__ = ["MMParkingEnv"]


class MMParkingEnv(gym.Env[np.ndarray, np.ndarray], EzPickle):
    r"""Park every 2-link mobile manipulator (2MM) of a scenario, one controller for all.

    ## Description

    The same simulation as the PettingZoo env :mod:`mm_envs.envs.mm_parking_v0`, seen by
    one centralised agent that controls all n robots: car-like platforms with 2-link
    arms that must bring their end-effectors to their targets, with prescribed final
    orientations, inside their bays, without entering any avoidance region of the
    Lyapunov-based control scheme (walls, obstacles, bay lines, other targets, other
    robots, arm singularities, speed bounds). ``MMParking-v0`` runs the paper's
    Scenario 1 (two robots); ``MMParkingRandom-v0`` parks one robot from random starts
    (``random1``).

    ## Action Space

    ``Box(-1, 1, (4 n,), float32)``: robot i's four channels are entries ``4i..4i+3``,
    scaled by ``action_scale`` (default (5 m/s^2, 10 rad/s^2, 2 rad/s^2, 2 rad/s^2)) to
    ``(dv/dt, dw1/dt, dw2/dt, dw3/dt)``. ``action_mode="acceleration"``: u = scale * a
    held over dt; ``"residual"``: u(t) = u_LbCS(x(t)) + scale * a. Values outside
    [-1, 1] are clipped; NaN/inf or a wrong shape raise ``ValueError``. Actions of
    robots that have parked are ignored.

    ## Observation Space

    ``Box(-1, 1, (n D,), float32)``: the n per-robot observations of the PettingZoo env
    concatenated (``D = 27 + 14 (n - 1)``, 3 more with ``observe_guide``; see
    :class:`mm_envs.envs.mm_parking_v0.raw_env` for the layout): pose relative to the target (sin/cos angles), normalised
    velocities, normalised avoidance minima per family, the normalised reference action,
    the absolute pose and the other robots' body centres and velocities.

    ## Rewards

    The sum over the robots that are still active of::

        r_i = w_progress  * [log(eps + L_i(x_k)) - log(eps + L_i(x_k+1))]
            + w_parking   * 1[parked in this step] - w_violation * 1[failed in this step]
            - w_effort    * |a_i|^2 / 4 + w_guide * [G_i(x_k) - G_i(x_k+1)]

    (defaults 1, 10, 10, 0.01, 0, eps = ``progress_offset`` 1; ``L_i = H_i + F_i R_i``,
    the robot's term of (3.12);
    ``G_i`` the guide distance [m] to the target around obstacles and bay lines,
    :mod:`mm_envs.envs.guide`).

    ## Starting State

    The scenario's start, or a draw of its ``[random_start]`` distribution from
    ``self.np_random``; ``reset(options={"state": (n, 9)})`` sets an exact start
    (validated inside D(L)).

    ## Episode End

    * Terminated when every robot has parked (end-effector within 0.1 m, angles within
      0.1 rad, speeds within 0.1; each parked robot then stays in place) -
      ``info["is_success"] = True`` - or as soon as any robot enters an avoidance region
      (``info["violation"]`` names the family).
    * Truncated after ``time_limit`` (60 s) or ``max_episode_steps``.

    ``info``: ``is_success``, ``violation`` (first failing robot's family or None),
    ``parked`` (n,) bool, ``cost`` (1.0 while any robot is within the safety margin of a
    region), ``lyapunov`` (L, the sum of the L_i), ``lyapunov_terms`` (n,),
    ``avoidance_minima`` (n, 7), ``reference_action`` (4 n,) float32 (the action that
    follows the LbCS).

    ## Arguments

    ``scenario`` (default ``"scenario1"``) and every field of
    :class:`mm_envs.envs.config.EnvConfig`::

        gym.make("MMParking-v0", scenario="scenario2", action_mode="residual")

    ## Version History

    * v0: initial version. Options added since, each off by default (defaults give the
      same rollouts and rewards): ``reward_weights`` ``guide`` and ``progress_offset``,
      ``action_deadband``, ``speed_guard``, ``observe_guide``,
      ``wrap_heading``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, scenario: Any = "scenario1", **kwargs: Any) -> None:
        """:param scenario: bundled scenario name, TOML path or Scenario.
        :param kwargs: any field of :class:`~mm_envs.envs.config.EnvConfig`.
        """
        EzPickle.__init__(self, scenario, **kwargs)
        self.config = EnvConfig.from_kwargs("MMParking", scenario=scenario, **kwargs)
        self.task = ParkingTask(self.config, 1)
        self.render_mode = self.config.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.config.dt}
        n, D = self.task.n, self.task.obs_dim
        self.observation_space = spaces.Box(-1.0, 1.0, (n * D,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (4 * n,), np.float32)
        self._renderer: Any = None
        self._last: StepBatch | None = None

    @property
    def scenario(self):
        """The current :class:`~mm_envs.scenario.Scenario`."""
        return self.task.scenario

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options``: ``{"state": (n, 9)}``, ``{"scenario": name}``."""
        super().reset(seed=seed)
        states = self.task.apply_options(options)
        if states is None:
            states = self.task.start_state(self.np_random)[None]
        out = self.task.reset(None, states)
        self._last = out
        if self.render_mode == "human":
            self.render()
        return out.obs[0].reshape(-1), self._info(out)

    def _info(self, out: StepBatch) -> dict[str, Any]:
        return episode_info(out, 0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance every robot by one control interval ``dt``."""
        if self._last is None:
            raise RuntimeError("step() before reset()")
        n = self.task.n
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4 * n,):
            raise ValueError(
                f"action must have shape ({4 * n},) (4 channels per robot, {n} robot(s)), got shape {a.shape}"
            )
        if not self.task.active[0].any():
            raise RuntimeError("step() after the episode ended; call reset()")
        out = self.task.step(a.reshape(1, n, 4))
        self._last = out
        reward = float(out.rewards[0].sum())
        terminated, truncated = episode_end(out, 0, self.task.active[0])
        if self.render_mode == "human":
            self.render()
        return out.obs[0].reshape(-1), reward, terminated, truncated, self._info(out)

    @property
    def physical_state(self) -> np.ndarray:
        """The simulated state (n, 9) float64 (a copy)."""
        return self.task.world.state[0].copy()

    def render(self) -> np.ndarray | None:
        """An RGB frame (``"rgb_array"``), or show it (``"human"``)."""
        from .rendering import render_task

        self._renderer, frame = render_task(
            self._renderer, self.task, self.render_mode, self.metadata["render_fps"], float(self.task.time[0])
        )
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def episode_end(out: StepBatch, b: int, active: np.ndarray) -> tuple[bool, bool]:
    """(terminated, truncated) of env ``b`` of the centralised view.

    Terminated when every robot has parked or any robot has failed; truncated when the
    step limit ended the episode otherwise. ``active`` (n,) after the step.
    """
    failed = bool((out.violation[b] >= 0).any())
    if failed or bool(out.is_success[b].all()):
        return True, False
    if bool(out.truncated[b].any()) and not active.any():
        return False, True
    return False, False


def episode_info(out: StepBatch, b: int) -> dict[str, Any]:
    """The info dict of env ``b`` of the centralised view (fresh arrays)."""
    viol = out.violation[b]
    failed = np.flatnonzero(viol >= 0)
    return {
        "is_success": bool(out.is_success[b].all()),
        "violation": VIOLATIONS[int(viol[failed[0]])] if failed.size else None,
        "parked": out.is_success[b],
        "cost": float(out.cost[b].max()),
        "lyapunov": float(out.phys[b, :, 0].sum()),
        "lyapunov_terms": out.phys[b, :, 0],
        "avoidance_minima": out.phys[b, :, 1:8],
        "reference_action": out.reference[b].reshape(-1),
    }
