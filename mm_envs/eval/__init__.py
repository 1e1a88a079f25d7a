"""Evaluation of policies, torch-free: policies, suites, batched rollouts, metrics, seed
statistics and rollout videos (docs/architecture.md).

* :mod:`~mm_envs.eval.policy`: :class:`Policy`, the reference policies (``lyapunov``,
  ``lyapunov-wrapped``, ``lyapunov-staged``, ``lyapunov-routed``, ``lyapunov-held``, ``zero``, ``random``,
  ``random-residual``),
  :class:`CallablePolicy` and :func:`make_policy` (checkpoints through loaders the caller
  passes: ``baselines.policies``).
* :mod:`~mm_envs.eval.suites`: the benchmark's suites and their seeded starts.
* :mod:`~mm_envs.eval.rollout`: :func:`run_episodes` on the batched task API.
* :mod:`~mm_envs.eval.metrics`: :func:`score`, :func:`evaluate`, :func:`wilson_interval`.
* :mod:`~mm_envs.eval.stats`: IQM, stratified-bootstrap intervals, performance profiles,
  probability of improvement.
* :mod:`~mm_envs.eval.video`: :func:`render_rollout` (the ``plot`` extra).

Only numpy and the layers below (envs, viz, core, scenario) are imported: no torch, SB3,
tqdm or yaml.
"""

from __future__ import annotations

from .metrics import evaluate, score, wilson_interval
from .policy import (
    POLICY_NAMES,
    CallablePolicy,
    LyapunovPolicy,
    Policy,
    PolicyError,
    PolicyLoader,
    RandomPolicy,
    ReferencePolicy,
    WrappedLyapunovPolicy,
    ZeroPolicy,
    load_callable,
    make_policy,
)
from .rollout import Episodes, check_policy_options, concat_episodes, episode_end_modes, policy_config, run_episodes
from .stats import iqm, performance_profile, probability_of_improvement, stratified_bootstrap_ci
from .suites import (
    FAMILY_SUITES,
    FIXED_SUITES,
    RANDOM_SUITES,
    chunk_starts,
    suite_family,
    suite_layouts,
    suite_options,
    suite_robots,
    suite_scenario,
    suite_starts,
)
from .video import VIDEO_SUFFIXES, render_rollout

__all__ = [
    "FAMILY_SUITES",
    "FIXED_SUITES",
    "POLICY_NAMES",
    "RANDOM_SUITES",
    "VIDEO_SUFFIXES",
    "CallablePolicy",
    "Episodes",
    "LyapunovPolicy",
    "Policy",
    "PolicyError",
    "PolicyLoader",
    "RandomPolicy",
    "ReferencePolicy",
    "WrappedLyapunovPolicy",
    "ZeroPolicy",
    "check_policy_options",
    "chunk_starts",
    "concat_episodes",
    "episode_end_modes",
    "evaluate",
    "iqm",
    "load_callable",
    "make_policy",
    "performance_profile",
    "policy_config",
    "probability_of_improvement",
    "render_rollout",
    "run_episodes",
    "score",
    "stratified_bootstrap_ci",
    "suite_robots",
    "suite_family",
    "suite_layouts",
    "suite_options",
    "suite_scenario",
    "suite_starts",
    "wilson_interval",
]
