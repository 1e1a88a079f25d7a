"""RLlib adapter: the PettingZoo env as an RLlib ``MultiAgentEnv`` (the ``ray`` extra).

RLlib ends an episode on ``terminateds["__all__"]`` or ``truncateds["__all__"]``; its
generic ``ParallelPettingZooEnv`` sets ``__all__`` only when *every* agent terminated, or
every agent truncated, so an episode in which one robot parks and the other hits the time
limit on the same step was never over for RLlib. :class:`MMParkingMultiAgentEnv` sets

* ``terminateds["__all__"]``: the episode is over and every agent terminated (parked,
  or failed under ``end_on_failure``) at some step of it;
* ``truncateds["__all__"]``: the episode is over and some agent was truncated.

Exactly one of them is true on the last step of every episode, in either lifecycle
(``finished_agents="stay"``, the default, or ``"leave"``).

RLlib 2.60's multi-agent env runner vectorises only synchronously: it builds a
``SyncVectorMultiAgentEnv`` of ``num_envs_per_env_runner`` copies of this adapter
(``VectorizeMode.VECTOR_ENTRY_POINT`` is refused for ``MultiAgentEnv``), so there is no
RLlib path onto the batched :func:`mm_envs.batched_parallel_env`; each copy is one
``ParallelEnv`` and its one compiled call per step.

Usage::

    from ray.rllib.algorithms.ppo import PPOConfig
    from mm_envs.rl.rllib import MMParkingMultiAgentEnv

    config = (
        PPOConfig()
        .environment(MMParkingMultiAgentEnv, env_config={"scenario": "random2", "action_mode": "residual"})
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *a, **k: "shared")
    )
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

from mm_envs.core._extras import require
from mm_envs.envs.mm_parking_v1 import raw_env

_multi_agent_env = require("ray.rllib.env.multi_agent_env", "ray", "the RLlib adapter")

__all__ = ["MMParkingMultiAgentEnv"]


class MMParkingMultiAgentEnv(_multi_agent_env.MultiAgentEnv):
    """One :func:`mm_envs.parallel_env` as an RLlib ``MultiAgentEnv``, ``__all__`` set right.

    :param config: keyword arguments of :func:`mm_envs.parallel_env` (``scenario`` and
        any :class:`~mm_envs.envs.config.EnvConfig` field); RLlib passes its
        ``env_config`` here. ``None`` means the defaults.
    """

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        super().__init__()
        if config is not None and not isinstance(config, Mapping):
            raise TypeError(f"config must be a mapping of parallel_env keywords, got {type(config).__name__}")
        # RLlib's EnvContext is a dict subclass with worker fields as attributes, not keys
        self.par_env = raw_env(**dict(config or {}))
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = []
        self.observation_spaces = dict(self.par_env.observation_spaces)
        self.action_spaces = dict(self.par_env.action_spaces)
        # RLlib's old API stack reads the joint spaces
        self.observation_space = gym.spaces.Dict(self.observation_spaces)
        self.action_space = gym.spaces.Dict(self.action_spaces)
        self.render_mode = self.par_env.render_mode
        self.metadata = self.par_env.metadata
        self._terminated: set[str] = set()
        self._truncated: set[str] = set()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode (``seed`` and ``options`` as :meth:`raw_env.reset`)."""
        obs, infos = self.par_env.reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        self._terminated = set()
        self._truncated = set()
        return obs, infos

    def step(
        self, action_dict: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        """One control interval; ``terminateds``/``truncateds`` carry ``"__all__"``."""
        obs, rewards, terminateds, truncateds, infos = self.par_env.step(action_dict)
        self._terminated.update(a for a, t in terminateds.items() if t)
        self._truncated.update(a for a, t in truncateds.items() if t)
        self.agents = list(self.par_env.agents)
        over = not self.agents
        terminateds["__all__"] = over and not self._truncated
        truncateds["__all__"] = over and bool(self._truncated)
        return obs, rewards, terminateds, truncateds, infos

    def state(self) -> Any:
        """The centralised state (:meth:`raw_env.state`)."""
        return self.par_env.state()

    def render(self) -> Any:
        return self.par_env.render()

    def close(self) -> None:
        self.par_env.close()

    def __repr__(self) -> str:
        return f"MMParkingMultiAgentEnv({self.par_env!r})"
