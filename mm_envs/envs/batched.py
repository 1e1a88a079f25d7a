"""The batched multi-agent face: B environments x n agents in one compiled call per step.

Made by :func:`batched_parallel_env` (also ``mm_envs.batched_parallel_env``). Its results
equal those of B separate :func:`~mm_envs.envs.mm_parking_v1.parallel_env` envs with
the fixed agent set, seeded ``seed + i``, each reset when its episode ends (as the
autoreset mode says). Spaces, rewards, episode ends and info keys are the
``ParallelEnv``'s (docs/environments.md), as arrays with an env axis and an agent axis.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from .actions import action_array
from .autoreset import BatchLayouts, BatchStarts, StartCurriculumHooks, check_num_envs, same_step_infos
from .autoreset import autoreset_mode as autoreset_mode_of
from .config import EnvConfig
from .info import agent_arrays, violation_name_array
from .lifecycle import ENDED_LIVE, agent_ids, fixed_agent_set, new_ended, start_episodes
from .rendering import renderer_for, robot_labels
from .task import EpisodeState, ParkingTask, StepBatch

__all__ = ["BatchedParallelEnv", "batched_parallel_env"]


class BatchedParallelEnv(StartCurriculumHooks, BatchLayouts, EpisodeState):
    r"""B multi-agent parking episodes as arrays ``(B, n, ...)``: one simulation, one call per step.

    ## Description

    The multi-agent task of :func:`mm_envs.parallel_env` (one agent per 2MM), batched:
    every array has an env axis B and an agent axis n, and the agent set is fixed
    (``finished_agents="stay"``): an agent that has finished keeps the observation of
    the step it finished, gets reward 0, its actions are ignored, and :attr:`agent_mask`
    marks it False until its env starts a new episode.

    ## Action Space

    ``actions`` (B, n, 4) in [-1, 1] (clipped), as the ``ParallelEnv``'s per agent;
    entries of finished agents are ignored (not even checked); NaN or inf of a live
    agent raises ``ValueError``.

    ## Observation Space

    ``obs`` (B, n, D) float32, each row the ``ParallelEnv`` agent's observation
    (``observation_structure``); :meth:`state` (B, n D) the centralised state.

    ## Rewards

    ``rewards`` (B, n) float64, the ``ParallelEnv``'s (docs/environments.md, Rewards).

    ## Episode End

    ``terminated`` / ``truncated`` (B, n): on an env's last step, every agent is one or
    the other (parked or failed / stopped by the time limit); False on every other step.
    ``autoreset_mode``: ``NEXT_STEP`` (default) resets an ended env on the next step
    (its first observation, reward 0, actions ignored); ``SAME_STEP`` on the ending step
    itself (``infos["final_obs"]`` (B, n, D) and ``infos["final_info"]`` hold the last
    ones, with ``infos["_final_obs"]`` (B,) marking the envs that ended); ``DISABLED``
    leaves it to ``reset(options={"reset_mask": mask})``.

    ## Info

    A dict of numeric arrays: ``is_success`` (B, n), ``violation`` (B, n) int (index
    into ``mm_envs.VIOLATIONS``, -1 none), ``avoidance_minima`` (B, n, 7), ``cost``
    (B, n), ``lyapunov`` (B, n), ``reference_action`` (B, n, 4) float32 and
    ``agent_mask`` (B, n); ``violation_names=True`` adds ``violation_name`` (B, n) str.

    ## Arguments

    :param num_envs: number of environments B.
    :param scenario: bundled scenario name, TOML path or Scenario (default ``"scenario2"``).
    :param autoreset_mode: ``NEXT_STEP``, ``SAME_STEP`` or ``DISABLED`` (Gymnasium's
        ``AutoresetMode`` or its name).
    :param parallel: split the batch over numba threads (opt-in; results do not depend on it).
    :param kwargs: any field of :class:`~mm_envs.envs.config.EnvConfig`
        (``finished_agents`` must be ``"stay"``).

    ## Version History

    * v0: initial version.
    * v1, 0.6: ``infos["violation"]`` is a bool array, the family codes are
      ``infos["violation_family"]`` (-1 none), as in :func:`mm_envs.parallel_env` v1.
    """

    metadata = {"name": "mm_parking_v1_batched", "render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Any = "scenario2",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        parallel: bool = False,
        **kwargs: Any,
    ) -> None:
        self.num_envs = B = check_num_envs(num_envs)
        if not isinstance(parallel, (bool, np.bool_)):
            raise TypeError(f"parallel must be True or False, got {parallel!r}")
        if "max_cycles" in kwargs:  # PettingZoo's name, as the ParallelEnv takes it
            if "max_episode_steps" in kwargs:
                raise TypeError("batched_parallel_env: pass max_cycles or max_episode_steps, not both")
            kwargs["max_episode_steps"] = kwargs.pop("max_cycles")
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.config = EnvConfig.from_kwargs("batched_parallel_env", scenario=scenario, **kwargs)
        if self.config.finished_agents != "stay":
            raise ValueError(
                f"batched_parallel_env keeps a fixed agent set: finished_agents must be 'stay', "
                f"got {self.config.finished_agents!r}"
            )
        if self.config.render_mode == "human":
            raise ValueError("batched_parallel_env renders only 'rgb_array' (one env per call)")
        self.render_mode = self.config.render_mode
        self.task = ParkingTask(self.config, B, parallel=bool(parallel))
        self.metadata = {
            **type(self).metadata,
            "render_fps": 1.0 / self.config.dt,
            "autoreset_mode": self.autoreset_mode,
        }
        self.n = n = self.task.n
        D = self.task.obs_dim
        self.possible_agents = agent_ids(n)
        self.single_observation_space = spaces.Box(-1.0, 1.0, (D,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (B, n, D), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (B, n, 4), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (n * D,), np.float32)
        self.observation_structure = self.task.layout.structure()
        self._starts = BatchStarts(self.task)
        self._ended = new_ended(B, n)
        self._frozen = np.zeros((B, n, D), dtype=np.float32)
        self._over = np.zeros(B, dtype=np.bool_)
        self._autoreset = np.zeros(B, dtype=np.bool_)
        self._last: StepBatch | None = None
        self._renderer: Any = None

    # ------------------------------------------------------------------ API

    @property
    def agent_mask(self) -> np.ndarray:
        """(B, n) bool: the agents still acting in their env's episode (a copy)."""
        return self._ended == ENDED_LIVE

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start episodes in every env (or those of ``options["reset_mask"]``).

        :param seed: None, an int s (env i gets s + i) or a list of B seeds/None.
        :param options: ``{"state": (n, 9) or (B, n, 9)}``, ``{"scenario": name}``,
            ``{"reset_mask": (B,) bool}`` (the other envs keep their state); with a layout
            family as the scenario ``{"layout_seed": s or (B,) ints}`` (else each env draws a
            layout of ``layout_split`` from its generator, :attr:`layout_seeds`).
        :return: ``obs`` (B, n, D) and the infos of every env (reset envs: their first).
        """
        options = self._starts.options(options)
        mask = self._starts.reset_mask(options)
        self._starts.seed(seed, mask)
        states = self._starts.reset_states(options, mask)
        present = self._starts.presence(mask)
        keep = None if self._last is None or mask.all() else ~mask
        obs_before = None if keep is None else self._last.obs
        out = self.task.reset(mask, states, present)
        start_episodes(self._ended, self._frozen, mask, out.present)
        self._over[mask] = False
        self._autoreset[mask] = False
        if keep is not None:  # the envs not reset keep their observations (frozen ones included)
            out.obs[keep] = obs_before[keep]
        self._last = out
        return out.obs, self._infos(out)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control interval in every env.

        :param actions: (B, n, 4) in [-1, 1].
        :return: ``obs`` (B, n, D), ``rewards`` (B, n), ``terminated`` (B, n),
            ``truncated`` (B, n), ``infos`` (dict of arrays).
        """
        if self._last is None:
            raise RuntimeError("step() before reset()")
        B, n = self.num_envs, self.n
        a = action_array(actions, (B, n, 4), "actions", f"num_envs, {n} agents, dv/dt, dw1/dt, dw2/dt, dw3/dt")
        resets = self._autoreset
        if resets.any():
            if self.autoreset_mode == AutoresetMode.DISABLED:
                raise RuntimeError(
                    f"env(s) {np.flatnonzero(resets).tolist()} ended at the last step: with autoreset_mode=DISABLED "
                    "reset them first, with reset(options={'reset_mask': mask})"
                )
            # NEXT_STEP: this step starts their next episode; their actions are ignored (zeroed,
            # not even checked), and the others' are checked first: a refused step changes nothing
            self.task.check_actions(a, ~resets)
            a = a.copy()
            a[resets] = 0.0
            self.task.load(resets, self._starts.starts(resets), self._starts.presence(resets))
            out = self.task.step(a, advance=~resets, observe=resets)
        else:
            out = self.task.step(a)
        fixed_agent_set(out.terminated, out.truncated, resets, self._ended, self._frozen, out.obs, self._over)
        if resets.any():
            start_episodes(self._ended, self._frozen, resets, out.present)
        self._last = out
        infos = self._infos(out)
        ended = self._over.copy()
        obs = out.obs
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            obs, infos = self._reset_same_step(ended, out, infos)
            ended[:] = False
        self._autoreset = ended
        return obs, out.rewards, out.terminated, out.truncated, infos

    def _reset_same_step(
        self, ended: np.ndarray, out: StepBatch, infos: dict[str, Any]
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """SAME_STEP: start the ended envs' next episodes now; their last observations
        and infos go to ``final_obs`` / ``final_info``."""
        final_obs = np.zeros_like(out.obs)
        final_obs[ended] = out.obs[ended]
        self.task.load(ended, self._starts.starts(ended), self._starts.presence(ended))
        fresh = self.task.step(None, advance=self._starts.none, observe=ended)
        start_episodes(self._ended, self._frozen, ended, fresh.present)
        self._over[ended] = False
        # the new episodes' first observations, also for state()
        out.obs[ended] = fresh.obs[ended]
        return out.obs.copy(), same_step_infos(infos, self._infos(fresh), ended, final_obs)

    def _infos(self, out: StepBatch) -> dict[str, Any]:
        # BATCHED_INFO (mm_envs/envs/info.py)
        info = agent_arrays(out)
        info["agent_mask"] = self.agent_mask
        if self.config.violation_names:
            info["violation_name"] = violation_name_array(out.violation)
        return info

    def state(self) -> np.ndarray:
        """The centralised state of every env (B, n D) float32: its agents' observations."""
        if self._last is None:
            raise RuntimeError("state() before reset()")
        return self._last.obs.reshape(self.num_envs, -1).copy()

    @property
    def physical_state(self) -> np.ndarray:
        """The simulated states (B, n, 9) float64 (a copy)."""
        return self.task.state.copy()

    @property
    def time(self) -> np.ndarray:
        """Simulated time of every env's episode (B,) [s]."""
        return self.task.time

    @property
    def scenario(self):
        """The current :class:`~mm_envs.scenario.Scenario`."""
        return self.task.scenario

    def render(self, env_index: int = 0) -> np.ndarray | None:
        """An RGB frame of env ``env_index`` (``render_mode="rgb_array"``), else None."""
        if not isinstance(env_index, (int, np.integer)) or isinstance(env_index, bool):
            raise TypeError(f"env_index must be an int, got {env_index!r}")
        if not 0 <= env_index < self.num_envs:
            raise ValueError(f"env_index must be in [0, {self.num_envs}), got {env_index}")
        if self.render_mode is None:
            return None
        sc = self.task.scenario_of(env_index)
        self._renderer = renderer_for(self._renderer, sc, "rgb_array", self.metadata["render_fps"])
        return self._renderer.frame(
            self.task.state[env_index],
            float(self.task.time[env_index]),
            robot_labels(self.task, env_index),
            self.task.world.present[env_index],
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        return (
            f"batched_parallel_env(num_envs={self.num_envs}, scenario={self.task.scenario.name!r}, "
            f"action_mode={self.config.action_mode!r}, agents={self.n})"
        )


def batched_parallel_env(num_envs: int = 1, scenario: Any = "scenario2", **kwargs: Any) -> BatchedParallelEnv:
    """B multi-agent parking envs in one batched simulation (:class:`BatchedParallelEnv`).

    :param num_envs: number of environments B.
    :param scenario: bundled scenario name, TOML path or Scenario.
    :param kwargs: ``autoreset_mode``, ``parallel`` and any field of
        :class:`~mm_envs.envs.config.EnvConfig`, as every other face takes them.
    """
    return BatchedParallelEnv(num_envs=num_envs, scenario=scenario, **kwargs)
