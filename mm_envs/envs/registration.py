"""Registration of the Gymnasium environment ids (cheap: no numba, no env import).

Called on ``import mm_envs``; the entry points are strings, so ``gym.make`` imports the
environment modules only when an environment is made (also in subprocess vector envs,
which find the ids as ``"mm_envs:MMParking-v1"``).

Every id registers ``max_episode_steps=1200``, the env's own default limit (``time_limit``
60 s over ``dt`` 0.05 s), so that tools reading the horizon from the spec find it.
Gymnasium applies it: ``gym.make`` wraps the env in ``TimeLimit(1200)`` and
``gym.make_vec`` passes ``max_episode_steps=1200`` to the vector env. A configuration
with a longer horizon (a larger ``time_limit`` or a smaller ``dt``) passes its own:
``gym.make(id, time_limit=120.0, max_episode_steps=2400)``, or ``max_episode_steps=-1``
(``gym.make``) / ``max_episode_steps=None`` (``gym.make_vec``) to keep only the env's
``time_limit``.
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "register_envs"]

# EnvConfig's default step limit, time_limit / dt = 60 / 0.05 (a test holds them equal)
MAX_EPISODE_STEPS = 1200

ENV_IDS: dict[str, dict[str, object]] = {
    # centralised view of the paper's Scenario 1 (two 2MMs)
    "MMParking-v1": {"scenario": "scenario1"},
    # one 2MM from random starts: the training task
    "MMParkingRandom-v1": {"scenario": "random1"},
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
            max_episode_steps=MAX_EPISODE_STEPS,
        )
