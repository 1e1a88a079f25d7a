"""Policies with one batched interface, for the benchmark and for rollouts.

A :class:`Policy` maps per-agent observations (B, obs_dim) float32 to actions (B, 4) in
[-1, 1] (B = every live agent of every env being evaluated), and says in which
``action_mode`` its actions are meant (``"residual"``: added to the Lyapunov controller,
``"acceleration"``: raw accelerations) and under which policy options
(``env_kwargs``, the fields of :meth:`mm_envs.envs.config.EnvConfig.policy_contract`).
Observations follow the per-agent layout of docs/environments.md: the first 27 entries
(own features; 30 with ``observe_guide``, more with the opt-in ``time``, ``target`` and
``obstacles`` blocks) are the same for every number of robots, the neighbour blocks
follow, so a policy trained on one robot (obs_dim its own features) is applied to
a multi-robot agent's observation by truncating it to its first ``obs_dim`` entries
(parameter sharing, no view of the neighbours).

This module holds the reference policies and :func:`make_policy` for names and Python
callables; checkpoints (SB3, TorchRL, RLlib: torch and the ``rl``/``marl``/``ray`` extras)
are built by loaders that the caller passes (``baselines.policies``).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.envs.config import ACTION_MODES
from mm_envs.envs.records import OBS_OPTIONAL, OBS_REFERENCE_SIZE

__all__ = [
    "CallablePolicy",
    "LyapunovPolicy",
    "POLICY_NAMES",
    "Policy",
    "PolicyError",
    "PolicyLoader",
    "RandomPolicy",
    "ReferencePolicy",
    "RoutedLyapunovPolicy",
    "StagedLyapunovPolicy",
    "WrappedLyapunovPolicy",
    "ZeroPolicy",
    "call_policy",
    "import_attr",
    "load_callable",
    "make_policy",
]

# the reference action's entries of an observation (observe_reference, the default)
_REFERENCE = slice(OBS_OPTIONAL, OBS_OPTIONAL + OBS_REFERENCE_SIZE)


class Policy:
    """Batched per-agent policy: ``policy(obs (B, D)) -> actions (B, 4)``.

    :ivar name: label in benchmark tables.
    :ivar action_mode: the env ``action_mode`` the actions are meant for.
    :ivar env_kwargs: the policy options its actions need (e.g. ``action_scale``,
        ``safety_filter``; fields of :meth:`~mm_envs.envs.config.EnvConfig.policy_contract`).
    """

    name: str = "policy"
    action_mode: str = "acceleration"
    env_kwargs: dict[str, Any] = {}  # noqa: RUF012 - read only; instances set their own
    #: robots of a centralised policy (one network for every robot at once, e.g. an SB3
    #: checkpoint of ``MMParking-v1``): it is called on (B, n, D) with n = ``joint`` and
    #: returns (B, n, 4); ``None`` for per-agent policies
    joint: int | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (B, 4) float32 in [-1, 1] for observations (B, D).

        :param obs: per-agent observations, one row per agent.
        """
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any internal state (called before each batch of episodes)."""


class LyapunovPolicy(Policy):
    """The Lyapunov controller (LbCS) exactly: zero residual in residual mode.

    :param name: label.
    """

    action_mode = "residual"

    def __init__(self, name: str = "lyapunov") -> None:
        self.name = name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(obs).shape[0], 4), dtype=np.float32)


class WrappedLyapunovPolicy(LyapunovPolicy):
    """The Lyapunov controller with the platform heading kept within pi of its target
    (env option ``wrap_heading="always"``): zero residual, the heading error taken
    modulo 2 pi, so the LbCS turns the short way round.

    :param name: label.
    """

    env_kwargs = {"wrap_heading": "always"}  # noqa: RUF012 - read only

    def __init__(self, name: str = "lyapunov-wrapped") -> None:
        self.name = name


class StagedLyapunovPolicy(WrappedLyapunovPolicy):
    """The Lyapunov controller led first to a waypoint in front of each bay's mouth (env
    option ``approach_waypoint`` = (6, 4.5, 3) m: the longest of these the bay's surroundings
    allow; docs/model.md, section 5), then to the target, with the heading kept within pi of
    its target (``wrap_heading="always"``): zero residual.

    :param name: label.
    """

    env_kwargs = {"approach_waypoint": (6.0, 4.5, 3.0), **WrappedLyapunovPolicy.env_kwargs}  # noqa: RUF012 - read only

    def __init__(self, name: str = "lyapunov-staged") -> None:
        self.name = name


class RoutedLyapunovPolicy(StagedLyapunovPolicy):
    """:class:`StagedLyapunovPolicy` with the leg to the waypoint routed (env option
    ``approach_route``): a robot whose straight leg passes a bay line is led round the
    line's end by via-points first (docs/model.md, section 5): zero residual.

    :param name: label.
    """

    env_kwargs = {**StagedLyapunovPolicy.env_kwargs, "approach_route": True}  # noqa: RUF012 - read only

    def __init__(self, name: str = "lyapunov-routed") -> None:
        self.name = name


class ReferencePolicy(Policy):
    """The LbCS from the observation in acceleration mode (``lyapunov-held``): the
    reference action ``clip(u_LbCS / scale, -1, 1)`` (the observation's
    ``"reference_action"`` entries, ``observe_reference``), sampled at the start of each
    control interval and held over it, clipped to the acceleration limits: the LbCS
    through a pure policy's interface, the like-for-like baseline of pure policies. It is
    not :class:`LyapunovPolicy` (continuous time, unbounded): it fails both paper
    scenarios (docs/results.md).

    :param name: label.
    """

    action_mode = "acceleration"

    def __init__(self, name: str = "lyapunov-held") -> None:
        self.name = name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs, dtype=np.float32)[:, _REFERENCE].copy()


class ZeroPolicy(Policy):
    """Zero action: in acceleration mode (default) every robot keeps its velocities (a
    floor); in residual mode it is the LbCS.

    :param name: label.
    :param action_mode: the env action mode of its zeros.
    """

    def __init__(self, name: str = "zero", action_mode: str = "acceleration") -> None:
        self.name = name
        self.action_mode = _action_mode(name, action_mode)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(obs).shape[0], 4), dtype=np.float32)


class RandomPolicy(Policy):
    """Uniform random actions in [-1, 1]^4 (a floor); reproducible from ``seed``.

    :param seed: seed of the generator (re-seeded by :meth:`reset`).
    :param action_mode: ``"acceleration"`` (default) or ``"residual"`` (random residuals).
    :param name: label.
    """

    def __init__(self, seed: int = 0, action_mode: str = "acceleration", name: str = "random") -> None:
        self.seed = int(seed)
        self.action_mode = _action_mode(name, action_mode)
        self.name = name
        self.rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (np.asarray(obs).shape[0], 4)).astype(np.float32)


class CallablePolicy(Policy):
    """Any Python callable as a policy: ``fn(obs (B, D) float32) -> actions (B, 4)``.

    The callable may carry ``action_mode`` (default ``"residual"``: its actions are added
    to the LbCS, so a callable returning zeros is the LbCS) and ``env_kwargs`` (the policy
    options its actions need) as attributes, and a ``reset()`` method.

    :param fn: the callable.
    :param name: label.
    """

    def __init__(self, fn: Any, name: str) -> None:
        if not callable(fn):
            raise ValueError(f"{name}: {fn!r} is not callable")
        self.fn = fn
        self.name = name
        self.action_mode = _action_mode(name, str(getattr(fn, "action_mode", "residual")))
        self.env_kwargs = dict(getattr(fn, "env_kwargs", {}) or {})

    def reset(self) -> None:
        if callable(getattr(self.fn, "reset", None)):
            self.fn.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        try:
            act = np.asarray(self.fn(obs), dtype=np.float32)
        except SystemExit as exc:  # the user's code must not end the benchmark silently, with rc 0
            raise RuntimeError(f"{self.name} called sys.exit({exc.code!r})") from None
        if act.shape != (obs.shape[0], 4):
            raise ValueError(f"{self.name} returned actions of shape {act.shape} for {obs.shape[0]} observations")
        if not np.isfinite(act).all():
            raise ValueError(f"{self.name} returned non-finite actions")
        return np.clip(act, -1.0, 1.0)


class PolicyError(ValueError):
    """A policy failed while it was being run (its own error, named with the policy)."""


def call_policy(policy: Policy, obs: np.ndarray) -> np.ndarray:
    """``policy(obs)``, with an error of the policy's own code raised as :class:`PolicyError`
    naming the policy (one line for the command line, not a traceback of its internals).

    :param policy: the policy.
    :param obs: its batch of observations.
    """
    try:
        return policy(obs)
    except (KeyboardInterrupt, PolicyError):
        raise
    except Exception as exc:  # noqa: BLE001 - any error of the user's policy
        raise PolicyError(f"policy {policy.name!r} failed: {type(exc).__name__}: {exc}") from exc


def _action_mode(name: str, mode: str) -> str:
    if mode not in ACTION_MODES:
        raise ValueError(f"{name}: action_mode must be one of {ACTION_MODES}, got {mode!r}")
    return mode


def _import_user_module(name: str) -> Any:
    """Import the user's module ``name`` (named at run time); one not found on the import
    path is looked for in the working directory too, as ``python -m`` and ``python -c``
    find it (the ``mm-envs`` console script does not put the working directory on the path)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        cwd = os.getcwd()
        if exc.name != name.split(".")[0] or any(p in ("", cwd) for p in sys.path):
            raise
    sys.path.insert(0, cwd)
    return importlib.import_module(name)


def import_attr(spec: str, where: str) -> Any:
    """The object that ``module:attr`` names (``attr`` may be dotted; the module is imported
    as Python would, then from the current directory): the one reader of the package's
    ``module:attr`` specs (policies, start curricula).

    :param spec: ``module:attr``.
    :param where: what the spec is, for the messages (``policy 'm:f'``).
    :raises ValueError: the module does not import, or has no such attribute.
    """
    module_name, _, attr = spec.partition(":")
    try:
        obj: Any = _import_user_module(module_name)
    except ImportError as exc:
        raise ValueError(f"{where}: cannot import module {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{where}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def load_callable(spec: str, name: str | None = None) -> Policy:
    """``module:attr`` (``attr`` may be dotted): a :class:`Policy` instance as it is, a
    :class:`Policy` subclass instantiated, any other callable wrapped in :class:`CallablePolicy`.

    :param spec: ``module:attr``.
    :param name: label (default: the attribute's name, or the policy's own).
    """
    attr = spec.partition(":")[2]
    obj = import_attr(spec, f"policy {spec!r}")
    if isinstance(obj, type) and issubclass(obj, Policy):
        obj = obj()
    if isinstance(obj, Policy):
        if name:
            obj.name = name
        return obj
    return CallablePolicy(obj, name or attr)


#: a checkpoint loader: ``loader(spec, name)`` builds the policy of a path it knows, or
#: returns ``None`` for a spec that is not its kind of checkpoint
PolicyLoader = Callable[[str, "str | None"], "Policy | None"]

# the named policies: name -> a factory of (seed)
_NAMED: dict[str, Callable[[int], Policy]] = {
    "lyapunov": lambda seed: LyapunovPolicy(),
    "lyapunov-wrapped": lambda seed: WrappedLyapunovPolicy(),
    "lyapunov-staged": lambda seed: StagedLyapunovPolicy(),
    "lyapunov-routed": lambda seed: RoutedLyapunovPolicy(),
    "lyapunov-held": lambda seed: ReferencePolicy(),
    "zero": lambda seed: ZeroPolicy(),
    "random": lambda seed: RandomPolicy(seed),
    "random-residual": lambda seed: RandomPolicy(seed, action_mode="residual", name="random-residual"),
}
POLICY_NAMES = tuple(_NAMED)


def make_policy(spec: str | Policy, seed: int = 0, loaders: Sequence[PolicyLoader] = ()) -> Policy:
    """A policy from a name (:data:`POLICY_NAMES`: ``lyapunov``, ``lyapunov-wrapped``,
    ``lyapunov-held``, ``zero``, ``random``, ``random-residual``), a callable
    ``module:attr`` (:func:`load_callable`), or a checkpoint path that one of ``loaders``
    builds (``baselines.policies.make_policy`` passes the SB3, TorchRL and RLlib
    loaders); ``NAME=SPEC`` sets the label.

    :param spec: the name, ``module:attr``, path, or a :class:`Policy` (returned as is).
    :param seed: seed of the random policies.
    :param loaders: checkpoint loaders, tried in order.
    """
    if isinstance(spec, Policy):
        return spec
    if not isinstance(spec, str):
        raise TypeError(f"policy must be a name, a path, module:attr or a Policy, got {spec!r}")
    if spec in _NAMED:
        return _NAMED[spec](seed)
    name = None
    if "=" in spec:
        name, spec = spec.split("=", 1)
    if ":" in spec and not Path(spec).exists() and not spec.endswith((".zip", ".pt")):
        return load_callable(spec, name)
    for loader in loaders:
        pol = loader(spec, name)
        if pol is not None:
            return pol
    known = ", ".join(POLICY_NAMES)
    kinds = (
        "an SB3 checkpoint .zip, a TorchRL policy .pt, an RLlib checkpoint directory or a callable module:attr"
        if loaders
        else "or a callable module:attr (checkpoints need baselines.policies.make_policy)"
    )
    raise ValueError(f"unknown policy {spec!r}: use {known}, {kinds}")
