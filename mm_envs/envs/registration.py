"""Registration of the Gymnasium environment ids (cheap: no numba, no env import).

Called on ``import mm_envs``; the entry points are strings, so ``gym.make`` imports the
environment modules only when an environment is made (also in subprocess vector envs,
which find the ids as ``"mm_envs:MMParking-v0"``).
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, dict[str, object]] = {
    # centralised view of the paper's Scenario 1 (two 2MMs)
    "MMParking-v0": {"scenario": "scenario1"},
    # one 2MM from random starts: the training task
    "MMParkingRandom-v0": {"scenario": "random1"},
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for env_id, kwargs in ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point="mm_envs.envs.gym_env:MMParkingEnv",
            vector_entry_point="mm_envs.envs.vector:MMParkingVectorEnv",
            kwargs=dict(kwargs),
        )
