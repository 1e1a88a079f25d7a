"""Vectorised ``MMParking-v1``: B environments stepped by one batched call of the world.

Made by ``gym.make_vec("MMParking-v1", num_envs=B, vectorization_mode="vector_entry_point")``.
Its results equal those of B separate ``MMParking-v1`` environments in a
``SyncVectorEnv`` with the same seeds (``reset(seed=s)`` seeds sub-env i with s + i),
including autoresets (``AutoresetMode.NEXT_STEP``: the step after an episode ends
resets that sub-env, returning its first observation with reward 0) and the info
dicts (gymnasium's vector format: one array per key plus a ``_key`` mask). Spaces,
rewards, episode ends and info keys are those of ``MMParking-v1``, specified in
docs/environments.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit

from mm_envs.core._jit import JIT_NOALLOC

from .actions import action_array
from .autoreset import BatchLayouts, BatchStarts, StartCurriculumHooks, check_num_envs, same_step_infos
from .autoreset import autoreset_mode as autoreset_mode_of
from .config import EnvConfig
from .info import central_arrays
from .records import PHYS_L, VIEW_ALL_PARKED, VIEW_COST, VIEW_LYAPUNOV, VIEW_SIZE, VIEW_VIOLATION
from .rendering import renderer_for, robot_labels
from .task import ParkingTask, StepBatch

__all__ = ["MMParkingVectorEnv"]


@njit(**JIT_NOALLOC)
def _centralised_view(
    violation,
    is_success,
    present,
    truncated,
    active,
    rewards,
    cost,
    phys,
    resets,
    reward,
    terminated,
    truncated_env,
    out,
):
    """Per-env results of the centralised view from the per-robot ones, in one pass
    (each numpy reduction over (B, n) costs ~20 us at B = 1024, and the view needs ten).

    Writes ``reward`` (B,) the sum over robots, ``terminated`` (B,) (any robot failed or
    all parked, not for rows just reset), ``truncated_env`` (B,) and ``out`` (B,
    VIEW_SIZE), the ``VIEW_*`` record of :mod:`mm_envs.envs.records`: all present robots
    parked (0/1), first violation code (-1 none), max cost, L = sum of L_i.
    """
    B, n = violation.shape
    for b in range(B):
        failed = False
        first = -1
        parked = True
        trunc_any = False
        live = False
        r = 0.0
        c = 0.0
        L = 0.0
        for i in range(n):
            v = violation[b, i]
            if v >= 0:
                failed = True
                if first < 0:
                    first = v
            parked = parked and (is_success[b, i] or not present[b, i])
            trunc_any = trunc_any or truncated[b, i]
            live = live or active[b, i]
            r += rewards[b, i]
            c = max(c, cost[b, i])
            L += phys[b, i, PHYS_L]
        term = failed or parked
        reward[b] = r
        truncated_env[b] = (not term) and trunc_any and not live
        terminated[b] = term and not resets[b]
        out[b, VIEW_ALL_PARKED] = 1.0 if parked else 0.0
        out[b, VIEW_VIOLATION] = first
        out[b, VIEW_COST] = c
        out[b, VIEW_LYAPUNOV] = L


class MMParkingVectorEnv(StartCurriculumHooks, BatchLayouts, VectorEnv):
    """B copies of :class:`~mm_envs.envs.gym_env.MMParkingEnv` in one batched simulation.

    Differs from B separate envs only in speed: one compiled call steps every sub-env;
    ``reset`` also takes a list of seeds, ``options["state"]`` (B, n, 9) and
    ``options["reset_mask"]``; ``render`` gives one ``"rgb_array"`` frame per sub-env
    (no ``"human"``). docs/environments.md, Vector env.

    :param num_envs: number of sub-environments B.
    :param scenario: bundled scenario name, TOML path or Scenario (default ``"scenario1"``).
    :param parallel: split the batch over numba threads (opt-in; results do not
        depend on it).
    :param autoreset_mode: Gymnasium's ``AutoresetMode`` (or its value): ``NEXT_STEP``
        (default: the step after an episode ends resets that sub-env), ``SAME_STEP`` (the
        ending step returns the first observation of the next episode; the last one is in
        ``infos["final_obs"]`` and ``infos["final_info"]``) or ``DISABLED`` (the user
        resets ended sub-envs with ``reset(options={"reset_mask": mask})``), each with
        the results of a ``SyncVectorEnv`` of the same mode.
    :param kwargs: any field of :class:`~mm_envs.envs.config.EnvConfig`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Any = "scenario1",
        parallel: bool = False,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        self._renderer: Any = None  # first: close() runs from __del__ even when a check below raises
        self.num_envs = check_num_envs(num_envs)
        if not isinstance(parallel, (bool, np.bool_)):
            raise TypeError(f"parallel must be True or False, got {parallel!r}")
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.config = EnvConfig.from_kwargs("MMParking (vector)", scenario=scenario, **kwargs)
        if self.config.render_mode == "human":
            raise ValueError("the vector env renders only 'rgb_array' (one frame per sub-env)")
        self.render_mode = self.config.render_mode
        self.task = ParkingTask(self.config, self.num_envs, parallel=bool(parallel))
        self.metadata = {
            **type(self).metadata,
            "render_fps": 1.0 / self.config.dt,
            "autoreset_mode": self.autoreset_mode,
        }
        n, D = self.task.n, self.task.obs_dim
        self.single_observation_space = spaces.Box(-1.0, 1.0, (n * D,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (4 * n,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._starts = BatchStarts(self.task)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._started = False
        self._true = np.ones(self.num_envs, dtype=np.bool_)
        self._false = np.zeros(self.num_envs, dtype=np.bool_)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env (or those of ``options["reset_mask"]``).

        :param seed: None, an int s (sub-env i gets s + i) or a list of B seeds/None.
        :param options: ``{"state": (n, 9) or (B, n, 9)}``, ``{"scenario": name}``,
            ``{"reset_mask": (B,) bool}``.
        """
        B = self.num_envs
        options = self._starts.options(options)
        mask = self._starts.reset_mask(options)
        self._starts.seed(seed, mask)
        states = self._starts.reset_states(options, mask)
        out = self.task.reset(mask, states, self._starts.presence(mask))
        self._autoreset[mask] = False
        self._started = True
        infos = self._infos(out)
        if not mask.all():  # as a SyncVectorEnv: infos of the reset sub-envs only
            for key in [k for k in infos if not k.startswith("_")]:
                infos[key] = np.where(mask.reshape((B,) + (1,) * (infos[key].ndim - 1)), infos[key], 0).astype(
                    infos[key].dtype
                )
                infos["_" + key] = mask.copy()
        return out.obs.reshape(B, -1), infos

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env; an ended sub-env is reset as ``autoreset_mode`` says."""
        if not self._started:
            raise RuntimeError("step() before reset()")
        B, n = self.num_envs, self.task.n
        a = action_array(actions, (B, 4 * n), "actions", f"num_envs, 4 channels x {n} robot(s)")
        a = a.reshape(B, n, 4)
        resets = self._autoreset
        if resets.any() and self.autoreset_mode == AutoresetMode.DISABLED:
            raise RuntimeError(
                f"sub-env(s) {np.flatnonzero(resets).tolist()} ended at the last step: with autoreset_mode=DISABLED "
                "reset them first, with reset(options={'reset_mask': mask})"
            )
        if resets.any():  # NEXT_STEP: this step resets them; a refused step changes nothing
            self.task.check_actions(a, ~resets)
            a = a.copy()
            a[resets] = 0.0  # ignored, as a SyncVectorEnv ignores them
            self.task.load(resets, self._starts.starts(resets), self._starts.presence(resets))
            out = self.task.step(a, advance=~resets, observe=resets)
        else:
            out = self.task.step(a)
        reward, terminated, truncated, view = self._view(out, resets)
        ended = terminated | truncated
        obs, infos = out.obs.reshape(B, -1), self._infos(out, view)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            obs, infos = self._reset_same_step(ended, obs, infos)
            ended = np.zeros(B, dtype=np.bool_)
        self._autoreset = ended
        return obs, reward, terminated, truncated, infos

    def _reset_same_step(
        self, ended: np.ndarray, obs: np.ndarray, infos: dict[str, Any]
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """SAME_STEP: reset the ended sub-envs now; their last observation and info go to
        ``final_obs`` / ``final_info`` in the layout of a ``SyncVectorEnv``."""
        B = self.num_envs
        final_obs = np.full(B, None, dtype=object)
        for b in np.flatnonzero(ended):
            final_obs[b] = obs[b].copy()
        self.task.load(ended, self._starts.starts(ended), self._starts.presence(ended))
        out = self.task.step(None, advance=self._false, observe=ended)
        new_obs = obs.copy()
        new_obs[ended] = out.obs.reshape(B, -1)[ended]
        merged = same_step_infos(infos, self._infos(out), ended, final_obs)
        return new_obs, merged

    def _view(self, out: StepBatch, resets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(reward, terminated, truncated, view) of :func:`_centralised_view`."""
        B = self.num_envs
        reward = np.empty(B)
        terminated = np.empty(B, dtype=np.bool_)
        truncated = np.empty(B, dtype=np.bool_)
        view = np.empty((B, VIEW_SIZE))
        _centralised_view(
            out.violation,
            out.is_success,
            out.present,
            out.truncated,
            self.task.active,
            out.rewards,
            out.cost,
            out.phys,
            resets,
            reward,
            terminated,
            truncated,
            view,
        )
        return reward, terminated, truncated, view

    def _infos(self, out: StepBatch, view: np.ndarray | None = None) -> dict[str, Any]:
        if view is None:
            view = self._view(out, self._true)[3]
        info = central_arrays(out, view)  # CENTRAL_INFO (mm_envs/envs/info.py)
        for key in list(info):
            info["_" + key] = self._true.copy()
        return info

    @property
    def physical_state(self) -> np.ndarray:
        """The simulated states (B, n, 9) float64 (a copy)."""
        return self.task.state.copy()

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame per sub-env (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        t = self.task.time
        frames = []
        for b in range(self.num_envs):
            self._renderer = renderer_for(
                self._renderer, self.task.scenario_of(b), "rgb_array", self.metadata["render_fps"]
            )
            frames.append(
                self._renderer.frame(
                    self.task.state[b], float(t[b]), robot_labels(self.task, b), self.task.world.present[b]
                )
            )
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
