"""Adapters from the package's environments to stable-baselines3's ``VecEnv``.

Needs the ``rl`` extra (stable-baselines3); ``import mm_envs`` never imports this module.

* :class:`VectorEnvAdapter`: a Gymnasium ``VectorEnv`` (the package's batched
  ``gym.make_vec(id, num_envs=B, vectorization_mode="vector_entry_point")``, or any
  vector env with ``AutoresetMode.NEXT_STEP``) as an SB3 ``VecEnv``: B slots.
* :class:`BatchedParallelAdapter`: the batched multi-agent env
  (:func:`mm_envs.batched_parallel_env`, B envs x n agents in one compiled call per
  step) as one SB3 ``VecEnv`` with one slot per agent (B n slots), for training one
  shared policy (parameter sharing). ``make_vec_env("mm_parking_v1", ...)`` makes it.
* :class:`ScenarioMixAdapter`: several batched adapters (one per scenario, e.g. random1,
  random2 and random4) as one ``VecEnv`` whose slots are theirs in order, for one shared
  policy trained across robot counts and bays (``neighbour_slots`` gives every scenario
  the same observation size). ``make_vec_env("mm_parking_v1", scenario=[...])`` makes it.
* :class:`ParallelEnvAdapter`: the same over C separate PettingZoo ``ParallelEnv``
  copies (:func:`mm_envs.envs.parallel_env`), stepped one after the other in Python: for
  envs that only exist as a ``ParallelEnv``. Both give equal results.

Reset options follow SB3's ``VecEnv.set_options`` (applied by the next ``reset()``, not by
the autoresets, as in ``DummyVecEnv``), one dict per slot; an env whose agents fill several
slots takes its first slot's. A layout family's ``{"layout_seed": s}`` fixes each env's next
layout; in a batched env only ``layout_seed`` may differ between envs.

All follow SB3's conventions: a slot whose episode ended returns ``done = True``, the
first observation of its next episode, ``infos[k]["terminal_observation"]`` (the last
observation of the finished episode), ``infos[k]["TimeLimit.truncated"]`` (the episode was
cut by the time limit, so the learner bootstraps from the terminal observation),
``infos[k]["is_success"]`` and ``infos[k]["episode"] = {"r", "l", "t"}`` (return, length,
wall time, as SB3's ``Monitor`` writes it; read by the loggers).

Agents that finish before the others (a robot parks and is frozen as a static obstacle
while the others still drive) are ended in their slot at once (``done``, with their
terminal observation). Until their copy's episode ends, such a slot plays a *dead*
episode: it observes the agent's last observation, its actions are ignored, its reward
is 0 and it is not reported as an episode. When the copy ends, the dead slot reports
``done = True`` (not truncated: a finished agent has no future reward) and starts the
next episode with every other slot of the copy. Every step of a dead episode carries
``infos[k]["dead"] = True`` (and :attr:`BatchedParallelAdapter.live`, also of the mix and
of :class:`ParallelEnvAdapter`, marks the slots whose agent acts on the next step): a slot
is dead because its agent is inactive (finished, or absent from its env), not because of
how it finished.

A dead step is no transition of any agent, so the learner must not see it
(docs/environments.md, Dead slots): :class:`LiveReplayBuffer` (SAC, TD3) stores only the
rows not flagged dead, and :class:`LiveRolloutBuffer` (PPO, A2C) keeps the dead rows out
of every minibatch (with the :class:`LiveRows` callback). The training command wires
them; with SB3's own buffers 23% of the shipped shared SAC's replay rows on its mix of
scenarios would be dead (benchmarks/bench_dead_slots.py). A robot dropped at the reset
(``robot_dropout``, ``infos[k]["present"]`` False) plays a dead episode from the first
step.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import RolloutBufferSamples
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from mm_envs.envs import ENV_IDS, BatchedParallelEnv, batched_parallel_env
from mm_envs.envs.info import AGENT_INFO

__all__ = [
    "BatchedParallelAdapter",
    "LiveReplayBuffer",
    "LiveRolloutBuffer",
    "LiveRows",
    "ParallelEnvAdapter",
    "ScenarioMixAdapter",
    "VectorEnvAdapter",
    "batched_options",
    "dead_rows",
    "make_vec_env",
]

# the per-agent info keys a slot reports (the ParallelEnv's infos[agent])
_AGENT_INFO_KEYS = tuple(AGENT_INFO)


class _EpisodeStats:
    """Per-slot return/length counters for the ``"episode"`` info."""

    def __init__(self, n: int) -> None:
        self.ret = np.zeros(n)
        self.len = np.zeros(n, dtype=np.int64)
        self.t0 = time.time()

    def add(self, rewards: np.ndarray, live: np.ndarray | None = None) -> None:
        if live is None:
            self.ret += rewards
            self.len += 1
        else:
            self.ret[live] += rewards[live]
            self.len[live] += 1

    def pop(self, k: int) -> dict[str, float]:
        ep = {"r": float(self.ret[k]), "l": int(self.len[k]), "t": round(time.time() - self.t0, 6)}
        self.ret[k] = 0.0
        self.len[k] = 0
        return ep


_MISSING = object()


def batched_options(options: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """Per-env reset options (SB3's ``set_options``, one dict per env) as one batched env's
    ``reset(options=...)``: equal values as they are, a ``layout_seed`` that differs between
    envs as (B,) ints (which the package's batched faces take).

    :param options: one dict per env of the batched env.
    :raises ValueError: for a ``layout_seed`` given for some envs only, or another option
        that differs between envs (one batched reset takes one value of it).
    """
    if not any(options):
        return None
    out: dict[str, Any] = {}
    for key in dict.fromkeys(k for o in options for k in o):
        values = [o.get(key, _MISSING) for o in options]
        if key == "layout_seed":
            if any(v is _MISSING for v in values):
                missing = [b for b, v in enumerate(values) if v is _MISSING]
                raise ValueError(
                    f"set_options: 'layout_seed' must be given for every env of a batched env or for none, "
                    f"missing for env(s) {missing}"
                )
            # one value for every env as it is (what any vector env takes), else (B,) ints
            out[key] = values[0] if all(v == values[0] for v in values) else np.asarray(values)
        elif any(v is _MISSING or v != values[0] for v in values):
            raise ValueError(
                f"set_options: option {key!r} must be the same for every env of a batched env (only "
                f"'layout_seed' may differ), got {values!r}"
            )
        else:
            out[key] = values[0]
    return out


class _BaseAdapter(VecEnv):
    """The parts of SB3's ``VecEnv`` interface that both adapters share: attributes,
    rendering (``render_mode`` of the wrapped envs, frames per slot, so that
    ``VecVideoRecorder`` records) and ``env_method`` (called on the env behind each slot)."""

    _seed: int | None = None

    def _wrapped_render_mode(self) -> str | None:
        raise NotImplementedError

    def _slot_owner(self, k: int) -> Any:
        """The object whose methods serve slot ``k``."""
        raise NotImplementedError

    def seed(self, seed: int | None = None) -> Sequence[None | int]:  # SB3 < 2.2 API
        self._seed = seed
        return [None if seed is None else seed + k for k in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [self._wrapped_render_mode() for _ in self._get_indices(indices)]
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list[Any]:
        """``method_name(*args, **kwargs)`` of the env behind each slot (called once per env)."""
        results: dict[int, Any] = {}
        out = []
        for k in self._get_indices(indices):
            owner = self._slot_owner(k)
            if id(owner) not in results:
                results[id(owner)] = getattr(owner, method_name)(*args, **kwargs)
            out.append(self._slot_result(k, results[id(owner)]))
        return out

    def _slot_result(self, k: int, result: Any) -> Any:
        return result

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)


class VectorEnvAdapter(_BaseAdapter):
    """A Gymnasium ``VectorEnv`` with next-step autoreset as an SB3 ``VecEnv``.

    The sub-envs whose episode ended are reset in the same step (through
    ``reset(options={"reset_mask": mask})``, which the package's vector env supports;
    other vector envs are reset by stepping them once more with zero actions, which their
    next-step autoreset turns into a reset).

    :param venv: the vector env (its ``single_observation_space`` and
        ``single_action_space`` become the slots' spaces).
    :param seed: seed of the first reset (sub-env i gets seed + i); ``None``: unseeded.
    """

    def __init__(self, venv: gym.vector.VectorEnv, seed: int | None = None) -> None:
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None
        self._stats = _EpisodeStats(self.num_envs)
        self._mask_reset = hasattr(venv, "task")  # the package's MMParkingVectorEnv
        self.metadata["render_fps"] = venv.metadata.get("render_fps", 30)

    def _wrapped_render_mode(self) -> str | None:
        return self.venv.render_mode

    def _slot_owner(self, k: int) -> Any:
        return self.venv

    def _slot_result(self, k: int, result: Any) -> Any:
        # a vector env's method gives one result per sub-env (render: a tuple of frames)
        if isinstance(result, (tuple, list)) and len(result) == self.num_envs:
            return result[k]
        return result

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    def reset(self) -> VecEnvObs:
        obs, _ = self.venv.reset(seed=self._seed, options=batched_options(self._options))
        self._reset_options()
        self._seed = None
        self._stats = _EpisodeStats(self.num_envs)
        return np.array(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        obs = np.array(obs)
        rew = np.asarray(rew, dtype=np.float32)
        done = np.logical_or(term, trunc)
        self._stats.add(rew)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k in range(self.num_envs):
            infos[k]["is_success"] = bool(info["is_success"][k])
            infos[k]["violation"] = bool(info["violation"][k])
            infos[k]["violation_family"] = int(info["violation_family"][k])
            infos[k]["lyapunov"] = float(info["lyapunov"][k])
        if done.any():
            for k in np.flatnonzero(done):
                infos[k]["terminal_observation"] = obs[k].copy()
                infos[k]["TimeLimit.truncated"] = bool(trunc[k] and not term[k])
                infos[k]["episode"] = self._stats.pop(k)
            if self._mask_reset:
                new_obs, _ = self.venv.reset(options={"reset_mask": done.copy()})
            else:
                new_obs, *_ = self.venv.step(np.zeros_like(self._actions))
            obs[done] = np.asarray(new_obs)[done]
        return obs, rew, done, infos

    def close(self) -> None:
        self.venv.close()


class ParallelEnvAdapter(_BaseAdapter):
    """C copies of a PettingZoo ``ParallelEnv`` as one SB3 ``VecEnv`` (one slot per agent).

    Slot ``c * n + i`` is agent ``possible_agents[i]`` of copy c. Every agent must have
    the same observation and action spaces (parameter sharing). A copy is reset when its
    last agent has finished; see the module docstring for agents that finish early.

    :param env_fns: one callable per copy that makes the ``ParallelEnv``.
    :param seed: seed of the first reset (copy c gets seed + c); ``None``: unseeded.
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], seed: int | None = None) -> None:
        self.envs = [fn() for fn in env_fns]
        if not self.envs:
            raise ValueError("env_fns must make at least one ParallelEnv")
        for e in self.envs:
            if getattr(getattr(e, "config", None), "finished_agents", "leave") != "leave":
                raise ValueError(
                    "ParallelEnvAdapter plays a finished agent's dead episode in its slot: make the envs with "
                    "finished_agents='leave' (make_vec_env does)"
                )
        agents = list(self.envs[0].possible_agents)
        self.agents = agents
        self.n = len(agents)
        obs_space = self.envs[0].observation_space(agents[0])
        act_space = self.envs[0].action_space(agents[0])
        for e in self.envs:
            for a in e.possible_agents:
                if e.observation_space(a) != obs_space or e.action_space(a) != act_space:
                    raise ValueError(
                        f"agent {a!r} has other spaces than {agents[0]!r}: one shared policy needs equal spaces"
                    )
        super().__init__(len(self.envs) * self.n, obs_space, act_space)
        self._seed = seed
        self._obs = np.zeros((self.num_envs, *obs_space.shape), dtype=obs_space.dtype)
        self._live = np.ones(self.num_envs, dtype=np.bool_)
        self._actions: np.ndarray | None = None
        self._stats = _EpisodeStats(self.num_envs)
        self.metadata["render_fps"] = self.envs[0].metadata.get("render_fps", 30)

    def _wrapped_render_mode(self) -> str | None:
        return self.envs[0].render_mode

    def _slot_owner(self, k: int) -> Any:
        return self.envs[k // self.n]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per slot: the frame of the slot's copy (its agents share it)."""
        frames = [e.render() if e.render_mode == "rgb_array" else None for e in self.envs]
        return [frames[k // self.n] for k in range(self.num_envs)]

    @property
    def live(self) -> np.ndarray:
        """(num_envs,) bool: the slots whose agent acts on the next step (False: a dead slot)."""
        return self._live.copy()

    def _reset_copy(self, c: int, seed: int | None, options: dict[str, Any] | None = None) -> None:
        obs, _ = self.envs[c].reset(seed=seed, options=options or None)
        for i, a in enumerate(self.agents):
            # a robot dropped at the reset is not in the episode: a dead slot from the start
            live = a in obs
            self._obs[c * self.n + i] = obs[a] if live else 0.0
            self._live[c * self.n + i] = live

    def reset(self) -> VecEnvObs:
        for c in range(len(self.envs)):
            self._reset_copy(c, None if self._seed is None else self._seed + c, self._options[c * self.n])
        self._reset_options()
        self._seed = None
        self._stats = _EpisodeStats(self.num_envs)
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        n = self.n
        rew = np.zeros(self.num_envs, dtype=np.float32)
        done = np.zeros(self.num_envs, dtype=np.bool_)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        live_before = self._live.copy()
        for c, env in enumerate(self.envs):
            acts = {a: self._actions[c * n + i] for i, a in enumerate(self.agents) if self._live[c * n + i]}
            obs, r, term, trunc, inf = env.step(acts)
            for i, a in enumerate(self.agents):
                k = c * n + i
                if not live_before[k]:
                    infos[k]["dead"] = True
                if a not in obs:
                    continue
                self._obs[k] = obs[a]
                rew[k] = r[a]
                infos[k].update(inf[a])
                if term[a] or trunc[a]:
                    done[k] = True
                    self._live[k] = False
                    infos[k]["terminal_observation"] = obs[a].copy()
                    infos[k]["TimeLimit.truncated"] = bool(trunc[a] and not term[a])
            sl = np.zeros(self.num_envs, dtype=np.bool_)
            sl[c * n : (c + 1) * n] = live_before[c * n : (c + 1) * n]
            self._stats.add(rew, sl)
            for i in range(n):
                k = c * n + i
                if done[k]:
                    infos[k]["episode"] = self._stats.pop(k)
            if not env.agents:  # the copy's episode is over: dead slots end too, then reset
                for i in range(n):
                    k = c * n + i
                    if not done[k]:
                        done[k] = True
                        infos[k]["terminal_observation"] = self._obs[k].copy()
                        infos[k]["TimeLimit.truncated"] = False
                self._reset_copy(c, None)
        return self._obs.copy(), rew, done, infos

    def close(self) -> None:
        for e in self.envs:
            e.close()


class BatchedParallelAdapter(_BaseAdapter):
    """The batched multi-agent env as one SB3 ``VecEnv``: slot ``b * n + i`` is agent i of env b.

    Equal, slot for slot, to a :class:`ParallelEnvAdapter` over B ``ParallelEnv`` copies
    with the same seeds (tested): an agent that finishes before its env's episode ends is
    ``done`` in its slot at once (terminated: only the time limit truncates, and it
    stops every live agent of the env on one step), then plays the dead episode of the
    module docstring until its env ends. The env runs with ``SAME_STEP`` autoreset, so an
    env's next episode starts on the step the last one ended.

    :param benv: a :class:`~mm_envs.envs.batched.BatchedParallelEnv` made with
        ``autoreset_mode="same_step"``.
    :param seed: seed of the first reset (env b gets seed + b); ``None``: unseeded.
    """

    def __init__(self, benv: BatchedParallelEnv, seed: int | None = None) -> None:
        if benv.autoreset_mode != gym.vector.AutoresetMode.SAME_STEP:
            raise ValueError(
                f"BatchedParallelAdapter needs autoreset_mode='same_step', got {benv.autoreset_mode.name} "
                "(make_vec_env sets it)"
            )
        self.benv = benv
        self.n = benv.n
        self.agents = list(benv.possible_agents)
        super().__init__(benv.num_envs * benv.n, benv.single_observation_space, benv.single_action_space)
        self._seed = seed
        self._live = np.ones(self.num_envs, dtype=np.bool_)
        self._obs = np.zeros((self.num_envs, *self.observation_space.shape), dtype=np.float32)
        self._actions: np.ndarray | None = None
        self._stats = _EpisodeStats(self.num_envs)
        self.metadata["render_fps"] = benv.metadata.get("render_fps", 30)

    def _wrapped_render_mode(self) -> str | None:
        return self.benv.render_mode

    def _slot_owner(self, k: int) -> Any:
        return self.benv

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per slot: the frame of the slot's env (its agents share it)."""
        if self.benv.render_mode != "rgb_array":
            return [None] * self.num_envs
        frames = [self.benv.render(b) for b in range(self.benv.num_envs)]
        return [frames[k // self.n] for k in range(self.num_envs)]

    @property
    def live(self) -> np.ndarray:
        """(num_envs,) bool: the slots whose agent acts on the next step (False: a dead slot)."""
        return self._live.copy()

    def reset(self) -> VecEnvObs:
        options = batched_options(self._options[:: self.benv.n])  # each env's first slot
        obs, info = self.benv.reset(seed=self._seed, options=options)
        self._reset_options()
        self._seed = None
        self._stats = _EpisodeStats(self.num_envs)
        self._live = info["agent_mask"].reshape(-1).copy()  # an agent absent at reset is dead from the start
        self._obs[:] = obs.reshape(self._obs.shape)
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        B, n = self.benv.num_envs, self.n
        obs, rew, term, trunc, info = self.benv.step(self._actions.reshape(B, n, -1))
        over = info.get("_final_obs")
        if over is not None and over.any():  # the envs whose episode ended: their last step
            last_obs = np.where(over[:, None, None], info["final_obs"], obs)
            last = {
                k: np.where(_expand(over, v), info["final_info"][k], v)
                for k, v in info.items()
                if k in info["final_info"]
            }
            slot_over = np.repeat(over, n)
        else:
            last_obs, last, slot_over = obs, info, np.zeros(self.num_envs, dtype=np.bool_)
        last_obs = last_obs.reshape(self._obs.shape)
        live_before = self._live
        finished = live_before & ~last["agent_mask"].reshape(-1)  # on this step
        truncated = (trunc & ~term).reshape(-1)
        rewards = rew.reshape(-1).astype(np.float32)
        self._stats.add(rewards, live_before)
        columns = {k: (last[k].reshape(self.num_envs, *last[k].shape[2:])) for k in _AGENT_INFO_KEYS}
        lists = {k: (v.tolist() if v.ndim == 1 else list(v)) for k, v in columns.items()}
        infos: list[dict[str, Any]] = [
            {k: lists[k][j] for k in _AGENT_INFO_KEYS} if live_before[j] else {"dead": True}
            for j in range(self.num_envs)
        ]
        done = finished | slot_over
        for j in np.flatnonzero(done):
            infos[j]["terminal_observation"] = last_obs[j].copy()
            if finished[j]:
                infos[j]["TimeLimit.truncated"] = bool(truncated[j])
                infos[j]["episode"] = self._stats.pop(j)
            else:  # a dead slot, ended with its env
                infos[j]["TimeLimit.truncated"] = False
        self._live = info["agent_mask"].reshape(-1).copy()
        self._obs[:] = obs.reshape(self._obs.shape)
        return self._obs.copy(), rewards, done, infos

    def close(self) -> None:
        self.benv.close()


class ScenarioMixAdapter(_BaseAdapter):
    """Several :class:`BatchedParallelAdapter` s as one ``VecEnv``: their slots in order
    (the first adapter's slots, then the second's, ...), stepped one after the other.

    Every part must have the same observation and action spaces: scenarios of different
    robot counts agree when they are made with the same ``neighbour_slots``.

    :param parts: the adapters, e.g. one per scenario.
    """

    def __init__(self, parts: Sequence[BatchedParallelAdapter]) -> None:
        if not parts:
            raise ValueError("ScenarioMixAdapter needs at least one adapter")
        first = parts[0]
        for p in parts[1:]:
            if p.observation_space != first.observation_space or p.action_space != first.action_space:
                raise ValueError(
                    f"the scenarios' spaces differ ({first.observation_space} and {p.observation_space}); "
                    "give every scenario the same neighbour_slots"
                )
        self.parts = list(parts)
        self._bounds = np.cumsum([0] + [p.num_envs for p in self.parts])
        super().__init__(int(self._bounds[-1]), first.observation_space, first.action_space)
        self._actions: np.ndarray | None = None
        self.metadata["render_fps"] = first.metadata.get("render_fps", 30)

    def _wrapped_render_mode(self) -> str | None:
        return self.parts[0]._wrapped_render_mode()

    def _part(self, k: int) -> tuple[BatchedParallelAdapter, int]:
        j = int(np.searchsorted(self._bounds, k, side="right")) - 1
        return self.parts[j], k - int(self._bounds[j])

    def _slot_owner(self, k: int) -> Any:
        part, local = self._part(k)
        return part._slot_owner(local)

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [img for p in self.parts for img in p.get_images()]

    @property
    def live(self) -> np.ndarray:
        """(num_envs,) bool: the slots whose agent acts on the next step (False: a dead slot)."""
        return np.concatenate([p.live for p in self.parts])

    def reset(self) -> VecEnvObs:
        for j, p in enumerate(self.parts):
            p.set_options(self._options[self._bounds[j] : self._bounds[j + 1]])
        self._reset_options()
        return np.concatenate([p.reset() for p in self.parts])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        out = []
        for j, p in enumerate(self.parts):
            p.step_async(self._actions[self._bounds[j] : self._bounds[j + 1]])
            out.append(p.step_wait())
        obs, rew, done, infos = zip(*out, strict=True)
        return np.concatenate(obs), np.concatenate(rew), np.concatenate(done), [i for part in infos for i in part]

    def close(self) -> None:
        for p in self.parts:
            p.close()


def dead_rows(infos: Sequence[dict[str, Any]]) -> np.ndarray:
    """(num_envs,) bool: the slots whose step was a dead one (``infos[k]["dead"]``).

    :param infos: the infos of one ``VecEnv.step``.
    """
    return np.fromiter((bool(info.get("dead", False)) for info in infos), dtype=np.bool_, count=len(infos))


class LiveReplayBuffer(ReplayBuffer):
    """SB3's ``ReplayBuffer`` that stores only live rows: a slot's step flagged
    ``infos[k]["dead"]`` (its agent had finished, or was absent, before the step) is dropped.

    The rows of every slot go into one ring of ``buffer_size`` transitions (SB3's buffer keeps
    ``buffer_size // n_envs`` steps of every slot, the same number of transitions), so the
    capacity holds live transitions only. A live row is stored as SB3's buffer stores it
    (the terminal observation of a finished agent, ``TimeLimit.truncated`` as timeout), and
    sampling is SB3's, uniform over the stored rows. Pass it as ``replay_buffer_class`` of
    SAC or TD3.

    :param buffer_size: transitions kept (over all slots).
    :param observation_space: the slots' observation space.
    :param action_space: the slots' action space.
    :param device: the torch device of the samples.
    :param n_envs: the ``VecEnv``'s slots.
    :param optimize_memory_usage: must be False (the memory-saving variant reads a row's next
        observation from the next row, which is another slot's here).
    :param handle_timeout_termination: a truncated episode bootstraps (SB3's default).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: Any = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
    ) -> None:
        if optimize_memory_usage:
            raise ValueError(
                "LiveReplayBuffer: optimize_memory_usage=True reads a row's next observation from the next row, "
                "which holds another slot's transition here; set optimize_memory_usage=False"
            )
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=1,
            optimize_memory_usage=False,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.slots = n_envs
        #: rows offered by the VecEnv so far, and how many of them were dead (dropped)
        self.rows_seen = 0
        self.rows_dropped = 0

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store the live rows of one ``VecEnv.step`` (arguments as SB3's ``ReplayBuffer.add``).

        :param obs: (slots, ...) observations before the step.
        :param next_obs: (slots, ...) observations after it (terminal ones where done).
        :param action: (slots, action_dim) actions.
        :param reward: (slots,) rewards.
        :param done: (slots,) ends of episode.
        :param infos: the step's infos (``"dead"``, ``"TimeLimit.truncated"``).
        """
        live = ~dead_rows(infos)
        self.rows_seen += len(infos)
        self.rows_dropped += int(len(infos) - live.sum())
        m = int(live.sum())
        if m == 0:
            return
        rows = (self.pos + np.arange(m)) % self.buffer_size
        self.observations[rows, 0] = np.asarray(obs).reshape((self.slots, *self.obs_shape))[live]
        self.next_observations[rows, 0] = np.asarray(next_obs).reshape((self.slots, *self.obs_shape))[live]
        self.actions[rows, 0] = np.asarray(action).reshape((self.slots, self.action_dim))[live]
        self.rewards[rows, 0] = np.asarray(reward)[live]
        self.dones[rows, 0] = np.asarray(done)[live]
        if self.handle_timeout_termination:
            timeouts = np.array([info.get("TimeLimit.truncated", False) for info in infos])
            self.timeouts[rows, 0] = timeouts[live]
        if self.pos + m >= self.buffer_size:
            self.full = True
        self.pos = (self.pos + m) % self.buffer_size


class LiveRolloutBuffer(RolloutBuffer):
    """SB3's ``RolloutBuffer`` whose minibatches hold live rows only (PPO, A2C).

    The rollout is stored whole, (n_steps, slots), so that returns and advantages are SB3's
    (a dead episode starts after its agent's ``done`` and ends with its env, so no live
    row's advantage reads a dead one); :meth:`get` then yields only the rows not flagged
    ``infos[k]["dead"]``. SB3's ``add`` receives no infos: the :class:`LiveRows` callback
    hands each step's infos to :meth:`mark` before the row is added. Pass it as
    ``rollout_buffer_class`` and train with ``callback=LiveRows()``.

    :param buffer_size: steps per rollout (``n_steps``).
    :param observation_space: the slots' observation space.
    :param action_space: the slots' action space.
    :param device: the torch device of the samples.
    :param gae_lambda: GAE's lambda.
    :param gamma: the discount.
    :param n_envs: the ``VecEnv``'s slots.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: Any = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
    ) -> None:
        self._dead: np.ndarray | None = None
        #: rows offered by the VecEnv so far (over every rollout), and how many of them were dead
        self.rows_seen = 0
        self.rows_dropped = 0
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            gae_lambda=gae_lambda,
            gamma=gamma,
            n_envs=n_envs,
        )

    def reset(self) -> None:
        super().reset()
        #: (n_steps, slots) bool: the rows that go into the minibatches
        self.live_rows = np.zeros((self.buffer_size, self.n_envs), dtype=np.bool_)
        self._dead = None

    def mark(self, infos: Sequence[dict[str, Any]]) -> None:
        """The infos of the step whose row :meth:`add` stores next.

        :param infos: the infos of one ``VecEnv.step``.
        """
        self._dead = dead_rows(infos)

    def add(self, *args: Any, **kwargs: Any) -> None:
        """SB3's ``RolloutBuffer.add``, the row's live slots (from :meth:`mark`) recorded beside it.

        :param args: as ``RolloutBuffer.add`` (obs, action, reward, episode_start, value, log_prob).
        :param kwargs: as ``RolloutBuffer.add``.
        """
        if self._dead is None:
            raise RuntimeError(
                "LiveRolloutBuffer: no infos for this row; train with callback=LiveRows() (mm_envs.rl.sb3), "
                "which passes each step's infos to the buffer"
            )
        self.live_rows[self.pos] = ~self._dead
        self.rows_seen += len(self._dead)
        self.rows_dropped += int(self._dead.sum())
        self._dead = None
        super().add(*args, **kwargs)

    def get(self, batch_size: int | None = None) -> Generator[RolloutBufferSamples, None, None]:
        """Minibatches of ``batch_size`` live rows (the last one smaller), in random order.

        :param batch_size: rows per minibatch (``None``: every live row at once).
        """
        assert self.full, "the rollout is not complete"
        if not self.generator_ready:  # (n_steps, slots, ...) -> (slots * n_steps, ...), as SB3's get does
            for name in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])
            self.generator_ready = True
        live = np.flatnonzero(self.live_rows.swapaxes(0, 1).reshape(-1))  # swap_and_flatten's order
        # numpy's global generator, as SB3's buffers: the model's seed (set_random_seed) fixes the order
        indices = live[np.random.permutation(len(live))]  # noqa: NPY002
        batch_size = len(indices) if batch_size is None else batch_size
        for start in range(0, len(indices), batch_size):
            yield self._get_samples(indices[start : start + batch_size])


class LiveRows(BaseCallback):
    """Hands every step's infos to a :class:`LiveRolloutBuffer` (SB3 calls a callback's
    ``on_step`` after ``env.step`` and before the row is added); does nothing for other
    buffers, so it may be passed to any algorithm."""

    def __init__(self) -> None:
        super().__init__(0)

    def _on_step(self) -> bool:
        buffer = getattr(self.model, "rollout_buffer", None)
        if isinstance(buffer, LiveRolloutBuffer):
            buffer.mark(self.locals["infos"])
        return True


def _expand(mask: np.ndarray, value: np.ndarray) -> np.ndarray:
    """``mask`` (B,) broadcast against ``value`` (B, ...)."""
    return mask.reshape(mask.shape + (1,) * (value.ndim - 1))


def make_vec_env(
    env_id: str,
    n_envs: int = 8,
    seed: int | None = None,
    multi_agent: bool = False,
    **env_kwargs: Any,
) -> VecEnv:
    """An SB3 ``VecEnv`` for a package env id or the multi-agent ``ParallelEnv``.

    :param env_id: ``"MMParking-v1"``, ``"MMParkingRandom-v1"`` (batched vector env) or
        ``"mm_parking_v1"`` (the batched multi-agent env, one slot per agent; pass
        ``scenario``, or a list of scenarios for a :class:`ScenarioMixAdapter` with
        ``n_envs`` envs of each, env seeds consecutive across the list).
    :param n_envs: number of envs (each of n agents for ``"mm_parking_v1"``; per scenario
        for a list).
    :param seed: seed of the first reset.
    :param multi_agent: use the ``ParallelEnv`` (one slot per agent) for a Gymnasium id's
        scenario instead of the centralised view.
    :param env_kwargs: keyword arguments of the env (:class:`mm_envs.envs.config.EnvConfig`).
    """
    if env_id == "mm_parking_v1" or multi_agent:
        kw = dict(env_kwargs)
        if env_id in ENV_IDS:
            kw.setdefault("scenario", ENV_IDS[env_id]["scenario"])
        kw.setdefault("autoreset_mode", "same_step")
        scenarios = kw.get("scenario")
        if isinstance(scenarios, (list, tuple)):
            if not scenarios:
                raise ValueError("scenario: an empty list of scenarios")
            parts = []
            for j, sc in enumerate(scenarios):
                part_seed = None if seed is None else seed + j * n_envs
                parts.append(BatchedParallelAdapter(batched_parallel_env(n_envs, **{**kw, "scenario": sc}), part_seed))
            return ScenarioMixAdapter(parts)
        return BatchedParallelAdapter(batched_parallel_env(n_envs, **kw), seed=seed)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    return VectorEnvAdapter(venv, seed=seed)
