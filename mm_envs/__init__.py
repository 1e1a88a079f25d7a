"""mm-envs: multiple 2-link mobile manipulators parking under a Lyapunov-based controller.

Re-exports only. Layers (docs/architecture.md): :mod:`mm_envs.scenario` (data) ->
:mod:`mm_envs.core` (model, control, simulation) -> :mod:`mm_envs.viz` ->
:mod:`mm_envs.envs` (Gymnasium and PettingZoo faces) -> :mod:`mm_envs.eval` (policies,
benchmark rollouts and metrics, torch-free) -> :mod:`mm_envs.rl`.
"""

import importlib

from . import envs  # noqa: F401  (cheap: registers MMParking-v1 and MMParkingRandom-v1 (string entry points))

__version__ = "0.6.0"

# every public name, with the module that defines it: loaded on first use (PEP 562), so that
# ``import mm_envs`` and the command line's start need neither numba nor the kernels
_LAZY = {
    **dict.fromkeys(
        (
            "FAMILIES",
            "VIOLATIONS",
            "IntegrationError",
            "IntegratorOptions",
            "LayoutFamily",
            "LyapunovController",
            "Tolerances",
            "Trajectory",
            "avoidance",
            "avoidance_minima",
            "bundled_families",
            "generate_scenario",
            "load_family",
            "load_scenario",
            "loads_scenario",
            "parked_mask",
            "posture_errors",
            "sample_start",
            "sample_starts",
            "simulate",
            "with_start",
        ),
        "mm_envs.core",
    ),
    **dict.fromkeys(("Scenario", "ScenarioError", "bundled_scenarios", "scenario_to_toml"), "mm_envs.scenario"),
    **dict.fromkeys(
        ("parallel_env", "env", "raw_env", "batched_parallel_env", "ObservationLayout", "observation_slices"),
        "mm_envs.envs",
    ),
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mm_envs' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = sorted(_LAZY)
