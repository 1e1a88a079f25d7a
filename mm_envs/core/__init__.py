"""The core layer: the compiled model and control of the paper, over ``(..., n, 9)`` arrays.

Kinematics (2.1)-(2.2), avoidance (3.2)-(3.9), the Lyapunov function and controller
(3.10)-(3.12), the residual filters, the integrator, the domain checks and start
sampling, the parking definition and :func:`simulate`. Imports the scenario layer only.
"""

from . import (
    _compile_notice,  # noqa: F401  (says once when the kernels compile: a first run is long)
    _kernel_cache,  # noqa: F401  (first: drops stale compiled kernels)
    _threads,  # noqa: F401  (before any kernel: the threading layer and wait policy)
)
from .avoidance import avoidance
from .domain import check_scenario, load_scenario, loads_scenario, sample_start, sample_starts, with_start
from .generate import LayoutFamily, bundled_families, generate_scenario, load_family
from .integrator import IntegrationError, IntegratorOptions
from .layout import FAMILIES, VIOLATIONS
from .lyapunov import LyapunovController, avoidance_minima
from .parking import Tolerances, parked_mask, posture_errors
from .simulate import Trajectory, simulate

__all__ = [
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
    "check_scenario",
    "generate_scenario",
    "load_scenario",
    "load_family",
    "loads_scenario",
    "parked_mask",
    "posture_errors",
    "sample_start",
    "sample_starts",
    "simulate",
    "with_start",
]
