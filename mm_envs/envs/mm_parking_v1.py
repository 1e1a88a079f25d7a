"""PettingZoo ``ParallelEnv``: several 2-link mobile manipulators park in their bays.

Factories in PettingZoo's pattern: :func:`parallel_env` (the native parallel API),
:func:`env` (AEC, via ``parallel_to_aec``) and :class:`raw_env` (the class itself).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .actions import action_array
from .config import EnvConfig
from .info import agent_infos
from .lifecycle import agent_ids, fixed_agent_set, new_ended, start_episodes
from .rendering import render_task
from .task import EpisodeState, ParkingTask, StepBatch

__all__ = ["env", "parallel_env", "raw_env"]


class raw_env(EpisodeState, ParallelEnv, EzPickle):
    r"""Multi-agent parking of 2-link mobile manipulators (2MMs), one agent per 2MM.

    The specification (observation layout, reward formula, info keys, episode ends,
    options) is docs/environments.md; this docstring summarises it.

    ## Description

    Each 2MM is a car-like platform carrying a 2-link arm; its state is
    ``(x, y, th1, th2, th3, v, w1, w2, w3)`` with ``(x, y)`` the end-effector, th1 the
    platform heading, th2/th3 the link angles, v the platform speed and w1..w3 the
    angular rates (docs/model.md, state). Every agent must bring its end-effector to its
    target with a prescribed orientation, inside its parking bay, without entering any
    avoidance region of the Lyapunov-based control scheme (LbCS) of the paper: walls,
    fixed obstacles, bay lines, other robots' targets (antitargets), other robots
    (moving obstacles), arm singularities and speed bounds. The dynamics are
    ``dq/dt = J(q) w, dw/dt = u`` (2.1); the domain D(L) where every avoidance function
    is positive is where the LbCS is defined.

    ## Action Space

    ``Box(-1, 1, (4,), float32)`` per agent: clipped, scaled by ``action_scale`` to
    ``(dv/dt, dw1/dt, dw2/dt, dw3/dt)``; NaN/inf raise ``ValueError``.
    ``action_mode="acceleration"``: u = scale * a, held over dt; ``"residual"``:
    u(t) = u_LbCS(x(t)) + scale * a (zero actions are the LbCS). docs/environments.md,
    Actions.

    ## Observation Space

    ``Box(-1, 1, (D,), float32)`` per agent, ``D = 27 + 14 (n - 1)`` by default (``27 + 14 K`` with ``neighbour_slots=K``).
    ``observation_structure`` maps feature names to sizes
    (:func:`mm_envs.observation_slices` gives the slices); ``state()`` concatenates all
    agents' observations (``state_space``). Layout table: docs/environments.md,
    Observation.

    ## Rewards

    Per agent over one control interval: progress in log(eps + L_i), a parking bonus, a
    failure penalty, an effort cost and an optional guide term (``reward_weights``).
    Formula and defaults: docs/environments.md, Rewards.

    ## Starting State

    The scenario's start, or a draw of its ``[random_start]`` table from ``np_random``
    (reproducible from ``reset(seed=...)``). ``reset(options=...)``: ``"state"`` (n, 9)
    an exact start, ``"scenario"`` a scenario with as many robots. With
    ``robot_dropout=p`` each robot is absent from the episode with probability p (drawn
    next from ``np_random``): not in ``agents`` with ``finished_agents="leave"``, an agent
    finished from the start (zero observation, reward 0) with ``"stay"``;
    ``infos[agent]["present"]`` says which.

    ## Episode End

    An agent that parks, or fails (``end_on_failure``: every agent then), is
    terminated; all are truncated after ``time_limit`` or ``max_episode_steps``. Rules
    and ``infos[agent]`` keys: docs/environments.md, Episode ends and Info.

    ## Arguments

    ``scenario`` (default ``"scenario2"``) and every field of
    :class:`mm_envs.envs.config.EnvConfig` as keywords (an unknown keyword is a
    ``TypeError``)::

        mm_envs.parallel_env(scenario="scenario2", action_mode="residual", time_limit=30.0)

    ## Version History

    * v0: initial version. Options added since, all off by default: ``reward_weights``
      ``guide`` and ``progress_offset``, ``action_deadband``, ``speed_guard``,
      ``observe_guide``, ``wrap_heading``.
    * v0, 0.2: finished agents stay in ``env.agents`` until the episode ends
      (``finished_agents="stay"``; ``"leave"`` is the earlier behaviour); ``violation`` is
      an integer code (``violation_names=True`` adds the name); unknown reset options are
      ignored, as Gymnasium envs do. Rollouts and rewards are unchanged.
    * v0, 0.3: ``state()`` holds a finished agent's frozen observation, as ``step``
      returns it (it held the current one); the fixed agent set is one compiled kernel
      (``mm_envs/envs/lifecycle.py``) shared with :func:`mm_envs.batched_parallel_env`.
    * v0, 0.4: option ``neighbour_slots`` (off by default): a fixed number K of neighbour
      blocks, empty ones padded, so that one policy runs on any robot count.
    * v1, 0.6: ``infos[agent]["violation"]`` is a bool (``if info["violation"]:`` reads it
      right; the -1 of v0 was truthy), the family's code moved to ``"violation_family"``
      (-1 none); the module and ``metadata["name"]`` are ``mm_parking_v1``. Rollouts,
      observations and rewards are unchanged.
    * v1, unreleased: options ``observe_time``, ``observe_target``, ``observe_obstacles``
      (off by default): opt-in own observation blocks (docs/environments.md). A layout family
      as ``scenario`` (``"layouts1"``, ``"layouts2"``, ``"layouts4"``): a new layout at every
      reset (``layout_split``, ``options["layout_seed"]``, docs/scenarios.md). Option
      ``approach_waypoint`` (off by default): the staged LbCS (docs/model.md, section 5).
    """

    metadata = {
        "name": "mm_parking_v1",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(self, scenario: Any = "scenario2", **kwargs: Any) -> None:
        """:param scenario: bundled scenario name, TOML path or Scenario.
        :param kwargs: any field of :class:`~mm_envs.envs.config.EnvConfig`.
        """
        EzPickle.__init__(self, scenario, **kwargs)
        if "max_cycles" in kwargs:  # PettingZoo's name of the step limit
            if "max_episode_steps" in kwargs:
                raise TypeError("mm_parking_v1: pass max_cycles or max_episode_steps, not both (they are one limit)")
            kwargs["max_episode_steps"] = kwargs.pop("max_cycles")
        self.config = EnvConfig.from_kwargs("mm_parking_v1", scenario=scenario, **kwargs)
        self.task = ParkingTask(self.config, 1)
        self.render_mode = self.config.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.config.dt}
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._renderer: Any = None
        self._build_spaces()
        self.agents: list[str] = []
        self._last: StepBatch | None = None
        self._buf = np.zeros((1, self.task.n, 4))
        self._stay_mode = self.config.finished_agents == "stay"
        self._fresh = np.zeros(1, dtype=np.bool_)
        self._all = np.ones(1, dtype=np.bool_)
        self._over = np.zeros(1, dtype=np.bool_)
        self._new_episode()

    def _new_episode(self) -> None:
        # the fixed agent set's record (finished_agents="stay"): who has finished, how
        self._ended = new_ended(1, self.task.n)
        self._frozen = np.zeros((1, self.task.n, self.task.obs_dim), dtype=np.float32)
        self._any_ended = False
        self._over[:] = False

    def _build_spaces(self) -> None:
        n, D = self.task.n, self.task.obs_dim
        self.possible_agents = agent_ids(n)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.observation_spaces = {a: spaces.Box(-1.0, 1.0, (D,), np.float32) for a in self.possible_agents}
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (4,), np.float32) for a in self.possible_agents}
        self.state_space = spaces.Box(-1.0, 1.0, (n * D,), np.float32)
        # feature name -> entries of an agent's observation, in order (Gymnasium's MuJoCo
        # convention); mm_envs.observation_slices gives the slices
        self.observation_structure = self.task.layout.structure()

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

    @property
    def np_random(self) -> np.random.Generator:
        """The env's random generator (seeded by ``reset(seed=...)``)."""
        if self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random()
        return self._np_random

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ API

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode. ``options``: ``{"state": (n, 9)}``, ``{"scenario": name}``; with a
        layout family as the scenario ``{"layout_seed": s}`` (else a layout of ``layout_split``
        drawn from ``np_random``)."""
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        n_before = self.task.n
        states = self.task.apply_options(options, rng=self._layout_rng)
        if self.task.n != n_before:  # pragma: no cover - set_scenario refuses this
            self._build_spaces()
        if states is None:
            states = self.task.start_state(self.np_random)[None]
        present = self.task.presence(self.np_random)  # robot dropout: None without
        out = self.task.reset(None, states, None if present is None else present[None])
        self._last = out
        self._new_episode()
        if present is None:
            self.agents = self.possible_agents[:]
        elif self._stay_mode:  # an absent agent has finished before the first step
            self.agents = self.possible_agents[:]
            start_episodes(self._ended, self._frozen, self._all, out.present)
            self._any_ended = not present.all()
        else:  # finished_agents="leave": an absent agent is not in the episode
            self.agents = [a for a, p in zip(self.possible_agents, present.tolist(), strict=True) if p]
        obs_rows = out.obs[0]
        obs = {a: obs_rows[self._index[a]] for a in self.agents}
        infos = self._infos(out, self.agents)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _infos(self, out: StepBatch, agents: list[str]) -> dict[str, dict[str, Any]]:
        return agent_infos(out, agents, self._index, self.config.violation_names)

    def _gather_actions(self, actions: dict[str, Any]) -> None:
        """Validate ``actions`` and write the live agents' rows of the action buffer."""
        buf = self._buf
        active = self.task.active[0]
        index = self._index
        for a, act in actions.items():
            i = index.get(a)
            if i is None:
                raise KeyError(f"unknown agent {a!r}; the agents are {self.possible_agents}")
            if not active[i]:
                continue  # an agent that has already finished: its action is ignored
            buf[0, i] = self._action_array(a, act)
        missing = [a for a in self.agents if active[index[a]] and a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}")

    @staticmethod
    def _action_array(agent: str, act: Any) -> np.ndarray:
        return action_array(act, (4,), f"action of agent {agent!r}", "dv/dt, dw1/dt, dw2/dt, dw3/dt in [-1, 1]")

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        """Advance every live agent by one control interval ``dt``."""
        agents = self.agents
        if not agents:
            raise RuntimeError(
                "step() called with no live agents: the episode has ended (or reset() was not called); call reset()"
            )
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: action (4,)}}, got {type(actions).__name__}")
        buf = self._buf
        index = self._index
        # fast path: exactly one action per live agent, each an array of shape (4,);
        # anything else goes through the validating path (actions of finished agents
        # are ignored there, unknown agents and missing actions raise)
        fast = len(actions) == len(agents) and not self._any_ended
        if fast:
            for a in agents:
                act = actions.get(a)
                if act is None:
                    fast = False
                    break
                if type(act) is not np.ndarray or act.shape != (4,) or act.dtype.kind != "f":
                    act = self._action_array(a, act)
                buf[0, index[a]] = act
        if not fast:
            self._gather_actions(actions)
        out = self.task.step(buf)
        self._last = out
        if self._stay_mode and (self._any_ended or out.terminated.any() or out.truncated.any()):
            # the fixed agent set (mm_envs/envs/lifecycle.py): a finished agent keeps its
            # observation; every agent's end is reported on the episode's last step
            fixed_agent_set(out.terminated, out.truncated, self._fresh, self._ended, self._frozen, out.obs, self._over)
            self._any_ended = True
        rew = out.rewards[0].tolist()
        term = out.terminated[0].tolist()
        trunc = out.truncated[0].tolist()
        obs_rows = out.obs[0]
        obs = {}
        rewards = {}
        terminations = {}
        truncations = {}
        for a in agents:
            i = index[a]
            obs[a] = obs_rows[i]
            rewards[a] = rew[i]
            terminations[a] = term[i]
            truncations[a] = trunc[i]
        if not self._stay_mode:
            live = [a for a in agents if not (terminations[a] or truncations[a])]
        else:
            live = [] if self._over[0] else agents
        infos = self._infos(out, agents)
        self.agents = live
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state: every agent's observation, concatenated (n D,) float32."""
        if self._last is None:
            raise RuntimeError("state() before reset()")
        return self._last.obs[0].reshape(-1).copy()

    @property
    def physical_state(self) -> np.ndarray:
        """The simulated state (n, 9) float64 (a copy): rows (x, y, th1, th2, th3, v, w1, w2, w3)."""
        return self.task.state[0].copy()

    @property
    def time(self) -> float:
        """Simulated time of the episode [s]."""
        return float(self.task.time[0])

    def render(self) -> np.ndarray | None:
        """An RGB frame (``"rgb_array"``), or show it (``"human"``); None without a render_mode."""
        self._renderer, frame = render_task(
            self._renderer, self.task, self.render_mode, self.metadata["render_fps"], self.time
        )
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return f"mm_parking_v1(scenario={self.task.scenario.name!r}, action_mode={self.config.action_mode!r}, agents={len(self.possible_agents)})"


def parallel_env(scenario: Any = "scenario2", **kwargs: Any) -> raw_env:
    """The ParallelEnv (see :class:`raw_env` for every argument)."""
    return raw_env(scenario=scenario, **kwargs)


class _ParallelToAEC(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` that checks each agent's action at that agent's own
    ``step`` (the parallel env only sees the actions once the last agent has acted)."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            arr = raw_env._action_array(agent, action)
            if not np.isfinite(arr).all():
                raise ValueError(f"action of agent {agent!r} contains NaN or inf: {arr.tolist()}")
        super().step(action)


def env(scenario: Any = "scenario2", **kwargs: Any) -> AECEnv:
    """The AEC version: :func:`parallel_env` through PettingZoo's ``parallel_to_aec``
    conversion (with each action checked at its agent's own step)."""
    return OrderEnforcingWrapper(_ParallelToAEC(raw_env(scenario=scenario, **kwargs)))
