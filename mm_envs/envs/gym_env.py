"""Gymnasium ``MMParking-v1``: the centralised single-agent view of the parking task."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from .actions import action_array
from .config import EnvConfig
from .info import central_info, central_outcome
from .lifecycle import agent_ids
from .rendering import render_task
from .task import EpisodeState, ParkingTask, StepBatch

__all__ = ["MMParkingEnv"]


class MMParkingEnv(EpisodeState, gym.Env[np.ndarray, np.ndarray], EzPickle):
    r"""Park every 2-link mobile manipulator (2MM) of a scenario, one controller for all.

    The centralised view of the PettingZoo env :class:`mm_envs.envs.mm_parking_v1.raw_env`
    (the same simulation and per-robot quantities); this docstring says how it differs.
    The specification (observation layout, reward formula, info keys, episode ends,
    options) is docs/environments.md.

    ## Description

    One agent controls all n robots: car-like platforms with 2-link arms that must bring
    their end-effectors to their targets, with prescribed final orientations, inside
    their bays, without entering any avoidance region of the Lyapunov-based control
    scheme (LbCS). ``MMParking-v1`` runs the paper's Scenario 1 (two robots);
    ``MMParkingRandom-v1`` parks one robot from random starts (``random1``).

    ## Action Space

    ``Box(-1, 1, (4 n,), float32)``: robot i's four channels are entries ``4i..4i+3``,
    each as an agent's action of the PettingZoo env (docs/environments.md, Actions). A
    wrong shape or NaN/inf raise ``ValueError``; actions of robots whose episode has
    ended are ignored.

    ## Observation Space

    ``Box(-1, 1, (n D,), float32)``: the n per-agent observations of the PettingZoo env
    concatenated (``D = 27 + 14 (n - 1)`` by default, ``27 + 14 K`` with ``neighbour_slots=K``, more with
    the opt-in blocks); ``observation_structure`` maps
    ``"mm_<i>/<feature>"`` to sizes. Layout table: docs/environments.md, Observation.

    ## Rewards

    The sum of the robots' per-agent rewards r_i (0 for a robot whose episode has
    ended). Formula and defaults: docs/environments.md, Rewards.

    ## Starting State

    As the PettingZoo env: the scenario's start or a draw of its ``[random_start]``
    table from ``self.np_random``; ``reset(options=...)``: ``"state"`` (n, 9),
    ``"scenario"``. With ``robot_dropout`` an absent robot's block of the observation is
    zeros, its actions are ignored, and success means every present robot parked
    (``info["present"]``).

    ## Episode End

    Terminated when every robot has parked (``info["is_success"] = True``) or as soon as
    any robot fails (``info["violation"]`` is True, ``info["violation_family"]`` says which); truncated after ``time_limit`` or
    ``max_episode_steps``. ``info`` holds the per-robot quantities reduced over robots
    (``lyapunov`` the sum, ``cost`` the max) plus ``parked`` and ``lyapunov_terms``:
    docs/environments.md, Episode ends and Info.

    ## Arguments

    ``scenario`` (default ``"scenario1"``) and every field of
    :class:`mm_envs.envs.config.EnvConfig`::

        gym.make("MMParking-v1", scenario="scenario2", action_mode="residual")

    ## Version History

    * v0: initial version. Options added since, all off by default: ``reward_weights``
      ``guide`` and ``progress_offset``, ``action_deadband``, ``speed_guard``,
      ``observe_guide``, ``wrap_heading``.
    * v0, 0.2: ``info["violation"]`` is an integer code (``violation_names=True`` adds
      the name); the registered ids carry ``max_episode_steps=1200``, the env's own
      default limit. Rollouts and rewards are unchanged.
    * v0, 0.4: option ``neighbour_slots`` (off by default): a fixed number of neighbour
      blocks per robot, empty ones padded.
    * v1, 0.6: ``info["violation"]`` is a bool (``if info["violation"]:`` reads it right;
      the -1 of v0 was truthy), the family's code moved to ``info["violation_family"]``
      (-1 none). Rollouts, observations and rewards are unchanged.
    * v1, unreleased: options ``observe_time``, ``observe_target``, ``observe_obstacles``
      (off by default): opt-in own observation blocks (docs/environments.md). A layout family
      as ``scenario`` (``"layouts1"``, ``"layouts2"``, ``"layouts4"``): a new layout at every
      reset (``layout_split``, ``options["layout_seed"]``, docs/scenarios.md). Option
      ``approach_waypoint`` (off by default): the staged LbCS (docs/model.md, section 5).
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
        # "mm_<i>/<feature>" -> entries, in order: robot i's observation block is the
        # ParallelEnv agent mm_<i>'s observation
        per_agent = self.task.layout.structure()
        self.observation_structure = {f"{a}/{k}": v for a in agent_ids(n) for k, v in per_agent.items()}
        self._renderer: Any = None
        self._last: StepBatch | None = None

    @property
    def scenario(self):
        """The current :class:`~mm_envs.scenario.Scenario`."""
        return self.task.scenario

    def _layout_rng(self, env: int) -> np.random.Generator:
        """The generator a reset draws its layout from (a layout family): the env's own."""
        return self.np_random

    @property
    def layout_seed(self) -> int | None:
        """The current layout's seed in the layout family of ``scenario`` (None: a fixed scenario)."""
        return None if self.task.family is None else int(self.task.layout_seeds[0])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options``: ``{"state": (n, 9)}``, ``{"scenario": name}``; with a
        layout family as the scenario ``{"layout_seed": s}`` (else a layout of ``layout_split``
        drawn from ``np_random``)."""
        super().reset(seed=seed)
        states = self.task.apply_options(options, rng=self._layout_rng)
        if states is None:
            states = self.task.start_state(self.np_random)[None]
        present = self.task.presence(self.np_random)  # robot dropout: None without
        out = self.task.reset(None, states, None if present is None else present[None])
        self._last = out
        if self.render_mode == "human":
            self.render()
        return out.obs[0].reshape(-1), self._info(out)

    def _info(self, out: StepBatch) -> dict[str, Any]:
        return central_info(out, 0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance every robot by one control interval ``dt``."""
        if self._last is None:
            raise RuntimeError("step() before reset()")
        n = self.task.n
        a = action_array(action, (4 * n,), "action", f"4 channels per robot, {n} robot(s)")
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
        return self.task.state[0].copy()

    def render(self) -> np.ndarray | None:
        """An RGB frame (``"rgb_array"``), or show it (``"human"``)."""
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

    Terminated when every present robot has parked or any robot has failed; truncated
    when the step limit ended the episode otherwise. ``active`` (n,) after the step.
    """
    every_parked, family = central_outcome(out, b)
    if family >= 0 or every_parked:
        return True, False
    if any(out.truncated[b].tolist()) and not any(active.tolist()):
        return False, True
    return False, False
