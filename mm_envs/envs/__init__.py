"""Environments: PettingZoo ``ParallelEnv`` (one agent per 2MM) and Gymnasium ``MMParking-v1``.

Importing this package is cheap; the environment modules (numba kernels, gymnasium,
pettingzoo) load on first use of a name below.

* :func:`parallel_env`, :func:`env`, :class:`raw_env` - PettingZoo factories
  (module :mod:`mm_envs.envs.mm_parking_v1`).
* :class:`MMParkingEnv` - Gymnasium env, registered as ``MMParking-v1`` and
  ``MMParkingRandom-v1`` (:mod:`mm_envs.envs.registration`).
* :class:`MMParkingVectorEnv` - its batched vector version (``gym.make_vec``).
* :func:`batched_parallel_env`, :class:`BatchedParallelEnv` - B multi-agent envs as
  arrays (B, n, ...) in one batched simulation (:mod:`mm_envs.envs.batched`).
* :class:`EnvConfig`, :class:`RewardWeights` - every option, validated.
* :class:`ParkingTask`, :class:`StepBatch` - the batched task API under every face
  (:mod:`mm_envs.envs.task`).
* :class:`ObservationLayout`, :func:`observation_slices` - where each feature sits in an
  agent's observation (:mod:`mm_envs.envs.records`).
* :class:`ThreadedCollector`, :class:`Rollout`, :func:`collect_rollout` - rollouts of a
  batched env stepped in a background thread, beside a learner (:mod:`mm_envs.envs.collector`).
"""

from __future__ import annotations

import importlib
from typing import Any

from .registration import ENV_IDS, register_envs

__all__ = [
    "ENV_IDS",
    "BatchedParallelEnv",
    "EnvConfig",
    "MMParkingEnv",
    "MMParkingVectorEnv",
    "ObservationLayout",
    "ParkingTask",
    "RewardWeights",
    "Rollout",
    "StepBatch",
    "ThreadedCollector",
    "batched_parallel_env",
    "collect_rollout",
    "env",
    "observation_slices",
    "parallel_env",
    "raw_env",
    "register_envs",
]

_LAZY = {
    "batched_parallel_env": "batched",
    "BatchedParallelEnv": "batched",
    "env": "mm_parking_v1",
    "parallel_env": "mm_parking_v1",
    "raw_env": "mm_parking_v1",
    "MMParkingEnv": "gym_env",
    "MMParkingVectorEnv": "vector",
    "EnvConfig": "config",
    "RewardWeights": "config",
    "ObservationLayout": "records",
    "observation_slices": "records",
    "ParkingTask": "task",
    "StepBatch": "task",
    "ThreadedCollector": "collector",
    "Rollout": "collector",
    "collect_rollout": "collector",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


register_envs()
