"""The scenario layer: pure data (frozen dataclasses, the TOML reader, geometry); no numba.

Loading a scenario a user can run is :func:`mm_envs.load_scenario` (stage 1 here, then the
D(L) check of :mod:`mm_envs.core.domain`).
"""

from .geometry import end_effector_to_platform_center, funnel_bay, platform_center_to_end_effector
from .loader import (
    LAYOUT_DEFAULTS,
    bundled_scenarios,
    parse_angle,
    parse_family,
    parse_layout_options,
    parse_scenario,
    read_scenario,
    read_scenario_text,
)
from .schema import (
    Gains,
    GeneratorRecord,
    LayoutOptions,
    Obstacle,
    RandomStart,
    Robot,
    RobotGeometry,
    Scenario,
    ScenarioError,
    Start,
    Target,
    Workspace,
)
from .writer import scenario_to_toml

__all__ = [
    "LAYOUT_DEFAULTS",
    "Gains",
    "GeneratorRecord",
    "LayoutOptions",
    "Obstacle",
    "RandomStart",
    "Robot",
    "RobotGeometry",
    "Scenario",
    "ScenarioError",
    "Start",
    "Target",
    "Workspace",
    "bundled_scenarios",
    "end_effector_to_platform_center",
    "funnel_bay",
    "parse_angle",
    "parse_family",
    "parse_layout_options",
    "parse_scenario",
    "platform_center_to_end_effector",
    "read_scenario",
    "read_scenario_text",
    "scenario_to_toml",
]
