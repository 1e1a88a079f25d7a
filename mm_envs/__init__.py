"""mm-envs: multiple 2-link mobile manipulators parking under a Lyapunov-based controller.

Re-exports only. Layers (docs/architecture.md): :mod:`mm_envs.scenario` (data) ->
:mod:`mm_envs.core` (model, control, simulation) -> :mod:`mm_envs.viz` ->
:mod:`mm_envs.envs` (Gymnasium and PettingZoo faces) -> :mod:`mm_envs.eval` (policies,
benchmark rollouts and metrics, torch-free) -> :mod:`mm_envs.rl`.
"""

from .core import (
    FAMILIES,
    VIOLATIONS,
    IntegrationError,
    IntegratorOptions,
    LyapunovController,
    Tolerances,
    Trajectory,
    avoidance,
    avoidance_minima,
    load_scenario,
    loads_scenario,
    parked_mask,
    posture_errors,
    sample_start,
    sample_starts,
    simulate,
    with_start,
)
from .envs import ObservationLayout, observation_slices
from .envs import register_envs as _register_envs
from .scenario import Scenario, ScenarioError, bundled_scenarios

__version__ = "0.1.0"

_register_envs()  # MMParking-v0, MMParkingRandom-v0: string entry points, no compilation
_LAZY_ENVS = ("parallel_env", "env", "raw_env", "batched_parallel_env")


def __getattr__(name: str):
    # the PettingZoo factories load pettingzoo and the env modules on first use
    if name in _LAZY_ENVS:
        from . import envs

        return getattr(envs, name)
    raise AttributeError(f"module 'mm_envs' has no attribute {name!r}")


__all__ = [
    "FAMILIES",
    "VIOLATIONS",
    "IntegrationError",
    "IntegratorOptions",
    "LyapunovController",
    "ObservationLayout",
    "Scenario",
    "ScenarioError",
    "Tolerances",
    "Trajectory",
    "avoidance",
    "avoidance_minima",
    "batched_parallel_env",
    "bundled_scenarios",
    "env",
    "load_scenario",
    "loads_scenario",
    "observation_slices",
    "parallel_env",
    "parked_mask",
    "posture_errors",
    "raw_env",
    "sample_start",
    "sample_starts",
    "simulate",
    "with_start",
]
