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
    "load_scenario",
    "simulate",
]
