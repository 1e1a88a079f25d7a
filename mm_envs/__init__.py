"""mm-envs: multiple 2-link mobile manipulators parking under a Lyapunov-based controller.

Public API (SPEC.md section 6): :func:`load_scenario`, :class:`Scenario`,
:class:`LyapunovController`, :func:`avoidance`, :func:`simulate`.
"""

from . import _kernel_cache  # noqa: F401  (first: drops stale compiled kernels)
from .avoidance import FAMILIES, avoidance, avoidance_minima
from .integrate import IntegrationError, IntegratorOptions
from .lyapunov import LyapunovController
from .scenario import Scenario, ScenarioError, bundled_scenarios, load_scenario
from .simulate import Trajectory, simulate

__version__ = "0.1.0"

from .envs.registration import register_envs as _register_envs  # noqa: E402

_register_envs()  # MMParking-v0, MMParkingRandom-v0: string entry points, no compilation


def __getattr__(name: str):
    # PettingZoo factories, imported on first use: mm_envs.parallel_env(...), mm_envs.env(...)
    if name in ("parallel_env", "env", "raw_env"):
        from .envs import mm_parking_v0

        return getattr(mm_parking_v0, name)
    raise AttributeError(f"module 'mm_envs' has no attribute {name!r}")


__all__ = [
    "FAMILIES",
    "IntegrationError",
    "IntegratorOptions",
    "LyapunovController",
    "Scenario",
    "ScenarioError",
    "Trajectory",
    "avoidance",
    "avoidance_minima",
    "bundled_scenarios",
    "env",
    "parallel_env",
    "raw_env",
    "load_scenario",
    "simulate",
]
