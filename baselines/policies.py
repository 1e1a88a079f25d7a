"""Policies with one batched interface, for the benchmark and for rollouts.

A :class:`Policy` maps per-agent observations (B, obs_dim) float32 to actions (B, 4) in
[-1, 1] (B = every live agent of every env being evaluated), and says in which
``action_mode`` its actions are meant (``"residual"``: added to the Lyapunov controller,
``"acceleration"``: raw accelerations). Observations follow the per-agent layout of
``docs/environments.md``: the first 27 entries (own features; 30 with ``observe_guide``)
are the same for every number of robots, the neighbour blocks follow, so a policy trained
on one robot (obs_dim 27 or 30) is applied to a multi-robot agent's observation by truncating it to its
first ``obs_dim`` entries (parameter sharing, no view of the neighbours).
"""

from __future__ import annotations

import importlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core._extras import require
from mm_envs.envs.records import OBS_OPTIONAL, OBS_REFERENCE_SIZE

__all__ = [
    "MEANING_KWARGS",
    "CallablePolicy",
    "LyapunovPolicy",
    "WrappedLyapunovPolicy",
    "Policy",
    "RLlibPolicy",
    "RandomPolicy",
    "SB3Policy",
    "TorchRLPolicy",
    "ZeroPolicy",
    "make_policy",
    "rllib_module_dir",
    "save_torchrl_policy",
]

# the format tag of a TorchRL actor file (save_torchrl_policy)
TORCHRL_FORMAT = "mm_envs.torchrl_policy/1"
# the training metadata file in an RLlib checkpoint or module directory (baselines.train_rllib)
RLLIB_META = "mm_envs_meta.json"


# the reference action's entries of an observation (observe_reference, the default)
_REFERENCE = slice(OBS_OPTIONAL, OBS_OPTIONAL + OBS_REFERENCE_SIZE)

# the env options that change what a learned policy's action means: read from its training
# metadata, so that it is evaluated in the env it was trained in
MEANING_KWARGS = (
    "action_scale",
    "action_deadband",
    "dt",
    "safety_filter",
    "safety_kappa",
    "safety_epsilon",
    "speed_guard",
    "observe_reference",
    "observe_guide",
    "neighbour_slots",
    "wrap_heading",
)


def _trained_kwargs(meta: dict[str, Any]) -> dict[str, Any]:
    """The :data:`MEANING_KWARGS` of a checkpoint's training metadata (``action_scale`` a tuple)."""
    trained = meta.get("env_kwargs") or {}
    out = {k: trained[k] for k in MEANING_KWARGS if k in trained}
    if "action_scale" in out:
        out["action_scale"] = tuple(out["action_scale"])
    return out


class Policy:
    """Batched per-agent policy: ``policy(obs (B, D)) -> actions (B, 4)``.

    :ivar name: label in benchmark tables.
    :ivar action_mode: the env ``action_mode`` the actions are meant for.
    :ivar env_kwargs: extra env keyword arguments the policy needs (e.g. ``safety_filter``).
    """

    name: str = "policy"
    action_mode: str = "acceleration"
    env_kwargs: dict[str, Any] = {}
    #: robots of a centralised policy (one network for every robot at once, e.g. an SB3
    #: checkpoint of ``MMParking-v0``): it is called on (B, n, D) with n = ``joint`` and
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
    """Zero acceleration: every robot keeps its velocities (a floor).

    :param name: label.
    """

    action_mode = "acceleration"

    def __init__(self, name: str = "zero") -> None:
        self.name = name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(obs).shape[0], 4), dtype=np.float32)


class RandomPolicy(Policy):
    """Uniform random accelerations in [-1, 1]^4 (a floor); reproducible from ``seed``.

    :param seed: seed of the generator (re-seeded by :meth:`reset`).
    :param action_mode: ``"acceleration"`` (default) or ``"residual"`` (random residuals).
    :param name: label.
    """

    def __init__(self, seed: int = 0, action_mode: str = "acceleration", name: str = "random") -> None:
        self.seed = int(seed)
        self.action_mode = action_mode
        self.name = name
        self.rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (np.asarray(obs).shape[0], 4)).astype(np.float32)


class SB3Policy(Policy):
    """A stable-baselines3 checkpoint (deterministic ``predict``).

    Its action mode and the env options that change what an action means
    (:data:`MEANING_KWARGS`: ``action_scale``, ``action_deadband``, ``dt``, the safety
    filter, the speed guard, ...) are read from the zip itself (the model attribute
    ``mm_envs_meta``, written by :mod:`baselines.train`), else from ``<checkpoint>.json`` or
    ``train_info.json`` in the checkpoint's directory or its parent. A checkpoint with none
    of them is refused (it would run silently in the wrong env) unless ``action_mode`` and
    ``env_kwargs`` are given explicitly.

    :param path: the ``.zip`` checkpoint (PPO or SAC).
    :param action_mode: override the action mode.
    :param env_kwargs: the env options of a checkpoint without metadata (with ``action_mode``).
    :param name: label (default: the file name).
    :param deterministic: the policy's mean action (default); ``False`` samples (seeded by
        ``seed`` at every :meth:`reset`).
    :param seed: seed of the sampling (``deterministic=False``).
    """

    def __init__(
        self,
        path: str | Path,
        action_mode: str | None = None,
        name: str | None = None,
        deterministic: bool = True,
        seed: int = 0,
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        torch = require("torch", "rl", "loading a checkpoint")
        sb3 = require("stable_baselines3", "rl", "loading a checkpoint")
        PPO, SAC = sb3.PPO, sb3.SAC

        torch.set_num_threads(1)
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no checkpoint {self.path}")
        meta = self.metadata(self.path)
        algo = str(meta.get("algo", "")).lower()
        cls = {"ppo": PPO, "sac": SAC}.get(algo)
        if cls is None:
            for cls in (PPO, SAC):
                try:
                    self.model = cls.load(str(self.path), device="cpu")
                    break
                except Exception:  # noqa: BLE001 - try the other algorithm
                    continue
            else:
                raise ValueError(f"{self.path} is neither a PPO nor a SAC checkpoint")
        else:
            self.model = cls.load(str(self.path), device="cpu")
        if not meta:
            if action_mode is None or env_kwargs is None:
                raise ValueError(
                    f"{self.path}: the checkpoint carries no training metadata (none inside the zip, no "
                    f"{self.path.with_suffix('.json').name} or train_info.json beside it), so what its actions mean "
                    "(action mode, action_scale, dt, filters) is unknown; pass action_mode and env_kwargs explicitly"
                )
            meta = {"residual": action_mode == "residual", "env_kwargs": dict(env_kwargs)}
        self._configure(meta, action_mode, name or self.path.stem, deterministic, seed)

    @classmethod
    def from_model(
        cls,
        model: Any,
        meta: dict[str, Any],
        name: str = "model",
        deterministic: bool = True,
    ) -> SB3Policy:
        """A policy of a live SB3 model (e.g. during training), without a file.

        :param model: a PPO or SAC model with a (4,) action space.
        :param meta: its training metadata (``residual``, ``env_kwargs``), as in
            ``train_info.json``.
        :param name: label.
        :param deterministic: the policy's mean action (default).
        """
        self = cls.__new__(cls)
        self.path = None
        self.model = model
        self._configure(meta, None, name, deterministic, 0)
        return self

    def _configure(
        self, meta: dict[str, Any], action_mode: str | None, name: str, deterministic: bool, seed: int
    ) -> None:
        self.obs_dim = int(self.model.observation_space.shape[0])
        shape = self.model.action_space.shape
        if len(shape) != 1 or shape[0] % 4 or self.obs_dim % (shape[0] // 4):
            raise ValueError(
                f"{self.path or name}: action space {shape} and observation size {self.obs_dim} are not those of "
                "one robot (4,) nor of a centralised MMParking-v0 policy (4n,)"
            )
        self.joint = None if shape[0] == 4 else shape[0] // 4  # a centralised MMParking-v0 policy
        if self.joint is not None:
            self.obs_dim //= self.joint  # one robot's block
        residual = meta.get("residual")
        self.action_mode = action_mode or ("acceleration" if residual is False else "residual")
        self.env_kwargs = _trained_kwargs(meta)
        self.name = name
        self.deterministic = bool(deterministic)
        self.seed = int(seed)

    def reset(self) -> None:
        if not self.deterministic:
            import torch

            torch.manual_seed(self.seed)

    @staticmethod
    def metadata(path: Path) -> dict[str, Any]:
        """Training metadata of a checkpoint (``{}`` if none is found): the ``mm_envs_meta``
        inside the zip (written by :mod:`baselines.train`), else ``<checkpoint>.json`` or
        ``train_info.json`` in its directory or its parent.

        :param path: the checkpoint ``.zip``.
        """
        try:
            with zipfile.ZipFile(path) as z:
                embedded = json.loads(z.read("data")).get("mm_envs_meta")
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            embedded = None
        if isinstance(embedded, dict):
            return embedded
        for cand in (
            path.with_suffix(".json"),
            path.parent / "train_info.json",
            path.parent.parent / "train_info.json",
        ):
            if cand.is_file():
                return json.loads(cand.read_text())
        return {}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1] < self.obs_dim:
            raise ValueError(f"observations of size {obs.shape[-1]} are shorter than the policy's {self.obs_dim}")
        if self.joint is not None:  # (B, n, D) -> (B, n, 4), the robots' blocks concatenated
            if obs.ndim != 3 or obs.shape[1] != self.joint or obs.shape[2] != self.obs_dim:
                raise ValueError(
                    f"a centralised policy of {self.joint} robots with {self.obs_dim} observation entries each; "
                    f"this suite's observations are {obs.shape[1:] if obs.ndim == 3 else obs.shape}"
                )
            act, _ = self.model.predict(obs.reshape(obs.shape[0], -1), deterministic=self.deterministic)
            return np.clip(np.asarray(act, dtype=np.float32).reshape(obs.shape[0], self.joint, 4), -1.0, 1.0)
        act, _ = self.model.predict(obs[:, : self.obs_dim], deterministic=self.deterministic)
        return np.clip(np.asarray(act, dtype=np.float32).reshape(obs.shape[0], 4), -1.0, 1.0)


def save_torchrl_policy(path: str | Path, policy: Any, n_agents: int, meta: dict[str, Any]) -> Path:
    """Write a TorchRL actor (e.g. a BenchMARL experiment's ``experiment.policy``) as a
    ``.pt`` file that :class:`TorchRLPolicy` loads: the module itself (pickled by
    ``torch.save``), its group's agent count and the training metadata.

    :param path: the ``.pt`` file to write.
    :param policy: a ``TensorDictModule`` reading ``("agents", "observation")`` (B, n, D)
        and writing ``("agents", "action")`` (B, n, 4).
    :param n_agents: n, the agent count the actor was built for.
    :param meta: ``residual`` and ``env_kwargs`` (the :data:`MEANING_KWARGS`), as SB3
        checkpoints carry them.
    """
    torch = require("torch", "marl", "saving a TorchRL policy")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save({"format": TORCHRL_FORMAT, "policy": policy, "n_agents": int(n_agents), "meta": dict(meta)}, tmp)
    tmp.replace(path)  # a reader never sees half a file
    return path


class TorchRLPolicy(Policy):
    """A TorchRL actor saved by :func:`save_torchrl_policy` (BenchMARL's MASAC and MAPPO
    actors, ``mm-envs train --backend benchmarl``), run deterministically.

    The actor is parameter-shared and decentralised (each agent's action depends on its
    own observation only), so any number of observation rows is run by packing them into
    groups of the actor's n agents (the last group padded with zeros, its extra rows
    dropped).

    :param path: the ``.pt`` file.
    :param name: label (default: the file name).
    """

    def __init__(self, path: str | Path, name: str | None = None) -> None:
        torch = require("torch", "marl", "loading a TorchRL policy")
        self._tensordict = require("tensordict", "marl", "loading a TorchRL policy")
        self._envs_utils = require("torchrl.envs.utils", "marl", "loading a TorchRL policy")
        self._torch = torch
        torch.set_num_threads(1)
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no policy file {self.path}")
        try:
            blob = torch.load(self.path, map_location="cpu", weights_only=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable file
            raise ValueError(f"{self.path}: not a TorchRL policy file ({type(exc).__name__}: {exc})") from None
        if not isinstance(blob, dict) or blob.get("format") != TORCHRL_FORMAT:
            raise ValueError(f"{self.path}: not a TorchRL policy file of this package (format {TORCHRL_FORMAT})")
        self.module = blob["policy"]
        self.n_agents = int(blob["n_agents"])
        meta = blob["meta"]
        self.action_mode = "residual" if meta.get("residual", True) else "acceleration"
        self.env_kwargs = _trained_kwargs(meta)
        self.name = name or self.path.stem

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        torch = self._torch
        obs = np.asarray(obs, dtype=np.float32)
        m, d = obs.shape
        n = self.n_agents
        groups = -(-m // n)
        packed = np.zeros((groups * n, d), dtype=np.float32)
        packed[:m] = obs
        td = self._tensordict.TensorDict(
            {("agents", "observation"): torch.from_numpy(packed.reshape(groups, n, d))}, batch_size=[groups]
        )
        with torch.no_grad(), self._envs_utils.set_exploration_type(self._envs_utils.ExplorationType.DETERMINISTIC):
            act = self.module(td).get(("agents", "action"))
        return np.clip(act.reshape(groups * n, -1)[:m].numpy().astype(np.float32), -1.0, 1.0)


def rllib_module_dir(path: str | Path, module_id: str = "shared") -> Path:
    """The RLModule directory of an RLlib checkpoint: ``path`` itself if it is one module
    (``module_state.pkl``), else the module ``module_id`` (or the only module) of an
    algorithm checkpoint (``learner_group/learner/rl_module/<id>``).

    :param path: an algorithm checkpoint or a module directory.
    :param module_id: the module of an algorithm checkpoint with several.
    """
    path = Path(path)
    if (path / "module_state.pkl").is_file() and (path / "class_and_ctor_args.pkl").is_file():
        return path
    base = path / "learner_group" / "learner" / "rl_module"
    if (path / "rllib_checkpoint.json").is_file() and base.is_dir():
        ids = sorted(p.name for p in base.iterdir() if (p / "module_state.pkl").is_file())
        if module_id in ids:
            return base / module_id
        if len(ids) == 1:
            return base / ids[0]
        raise ValueError(f"{path}: an RLlib checkpoint of modules {ids}, none named {module_id!r}")
    raise ValueError(f"{path}: not an RLlib checkpoint (no rllib_checkpoint.json) nor an RLModule directory")


class RLlibPolicy(Policy):
    """An RLlib module (``mm-envs train --backend rllib``), run deterministically: an
    algorithm checkpoint directory (its shared module) or a module directory
    (``best_policy/``, ``policy/``, ``checkpoints/step_<N>/``). Loading needs the ``ray``
    extra, not a running Ray.

    What its actions mean comes from ``mm_envs_meta.json`` in the directory (or the
    algorithm checkpoint above a module), else ``train_info.json`` beside it; a module
    with none is refused. The module acts on each agent's own observation (parameter
    sharing); longer observations (more neighbour blocks) are cut to its size, as
    :class:`SB3Policy` does.

    :param path: the directory.
    :param name: label (default: the run directory's name and the directory's).
    """

    def __init__(self, path: str | Path, name: str | None = None) -> None:
        torch = require("torch", "ray", "loading an RLlib policy")
        rl_module = require("ray.rllib.core.rl_module.rl_module", "ray", "loading an RLlib policy")
        self._torch = torch
        torch.set_num_threads(1)
        self.path = Path(path)
        if not self.path.is_dir():
            raise FileNotFoundError(f"no RLlib checkpoint directory {self.path}")
        module_dir = rllib_module_dir(self.path)
        meta = self.metadata(self.path, module_dir)
        if not meta:
            raise ValueError(
                f"{self.path}: no {RLLIB_META} or train_info.json, so what its actions mean (action mode, "
                "action_scale, dt, filters) is unknown"
            )
        try:
            self.module = rl_module.RLModule.from_checkpoint(str(module_dir.resolve()))
        except Exception as exc:  # noqa: BLE001 - any unreadable directory
            raise ValueError(f"{module_dir}: not a loadable RLModule ({type(exc).__name__}: {exc})") from None
        self.module.eval()
        self._dist = self.module.get_inference_action_dist_cls()
        self.obs_dim = int(self.module.observation_space.shape[0])
        if tuple(self.module.action_space.shape) != (4,):
            raise ValueError(f"{module_dir}: action space {self.module.action_space.shape}, not one robot's (4,)")
        self.action_mode = "residual" if meta.get("residual", True) else "acceleration"
        self.env_kwargs = _trained_kwargs(meta)
        self.name = name or (self.path.parent.name + "/" + self.path.name)

    @staticmethod
    def metadata(path: Path, module_dir: Path) -> dict[str, Any]:
        """Training metadata (``{}`` if none): ``mm_envs_meta.json`` in ``path``, ``module_dir``
        or the algorithm checkpoint holding it, else ``train_info.json`` beside ``path``.

        :param path: the directory given.
        :param module_dir: its module directory (:func:`rllib_module_dir`).
        """
        for cand in (
            path / RLLIB_META,
            module_dir / RLLIB_META,
            *(p / RLLIB_META for p in module_dir.parents[:4]),
            path.parent / "train_info.json",
        ):
            if cand.is_file():
                return json.loads(cand.read_text())
        return {}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        torch = self._torch
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1] < self.obs_dim:
            raise ValueError(f"observations of size {obs.shape[-1]} are shorter than the policy's {self.obs_dim}")
        batch = {"obs": torch.from_numpy(np.ascontiguousarray(obs[:, : self.obs_dim]))}
        with torch.no_grad():
            logits = self.module.forward_inference(batch)["action_dist_inputs"]
            act = self._dist.from_logits(logits).to_deterministic().sample()
        return np.clip(act.numpy().astype(np.float32).reshape(obs.shape[0], 4), -1.0, 1.0)


class CallablePolicy(Policy):
    """Any Python callable as a policy: ``fn(obs (B, D) float32) -> actions (B, 4)``.

    The callable may carry ``action_mode`` (default ``"residual"``: its actions are added
    to the LbCS, so a callable returning zeros is the LbCS) and ``env_kwargs`` (the env
    options its actions need) as attributes, and a ``reset()`` method.

    :param fn: the callable.
    :param name: label.
    """

    def __init__(self, fn: Any, name: str) -> None:
        if not callable(fn):
            raise ValueError(f"{name}: {fn!r} is not callable")
        self.fn = fn
        self.name = name
        self.action_mode = str(getattr(fn, "action_mode", "residual"))
        if self.action_mode not in ("residual", "acceleration"):
            raise ValueError(f"{name}: action_mode must be 'residual' or 'acceleration', got {self.action_mode!r}")
        self.env_kwargs = dict(getattr(fn, "env_kwargs", {}) or {})

    def reset(self) -> None:
        if callable(getattr(self.fn, "reset", None)):
            self.fn.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        act = np.asarray(self.fn(obs), dtype=np.float32)
        if act.shape != (obs.shape[0], 4):
            raise ValueError(f"{self.name} returned actions of shape {act.shape} for {obs.shape[0]} observations")
        if not np.isfinite(act).all():
            raise ValueError(f"{self.name} returned non-finite actions")
        return np.clip(act, -1.0, 1.0)


def _load_callable(spec: str, name: str | None) -> Policy:
    """``module:attr`` (``attr`` may be dotted): a :class:`Policy` instance as it is, a
    :class:`Policy` subclass instantiated, any other callable wrapped in :class:`CallablePolicy`."""
    module_name, _, attr = spec.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"policy {spec!r}: cannot import module {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {spec!r}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type) and issubclass(obj, Policy):
        obj = obj()
    if isinstance(obj, Policy):
        if name:
            obj.name = name
        return obj
    return CallablePolicy(obj, name or attr)


def make_policy(spec: str | Policy, seed: int = 0) -> Policy:
    """A policy from a name (``lyapunov``, ``lyapunov-wrapped``, ``lyapunov-held``, ``zero``, ``random``,
    ``random-residual``), a checkpoint path (an SB3 ``.zip``: single-robot, shared multi-robot
    or centralised ``MMParking-v0``; a TorchRL ``.pt`` of ``mm-envs train --backend
    benchmarl``; an RLlib checkpoint or module directory of ``--backend rllib``) or a callable ``module:attr`` (:class:`CallablePolicy`); ``NAME=SPEC``
    sets the label.

    :param spec: the name, path, or a :class:`Policy` (returned as is).
    :param seed: seed of the random policies.
    """
    if isinstance(spec, Policy):
        return spec
    simple = {
        "lyapunov": LyapunovPolicy,
        "lyapunov-wrapped": WrappedLyapunovPolicy,
        "lyapunov-held": ReferencePolicy,
        "zero": ZeroPolicy,
    }
    if spec in simple:
        return simple[spec]()
    if spec == "random":
        return RandomPolicy(seed)
    if spec == "random-residual":
        return RandomPolicy(seed, action_mode="residual", name="random-residual")
    name = None
    if "=" in spec:
        name, spec = spec.split("=", 1)
    if ":" in spec and not Path(spec).exists() and not spec.endswith((".zip", ".pt")):
        return _load_callable(spec, name)
    if spec.endswith(".pt"):
        return TorchRLPolicy(spec, name=name)
    if Path(spec).is_dir():
        return RLlibPolicy(spec, name=name)
    if spec.endswith(".zip") or Path(spec).is_file():
        return SB3Policy(spec, name=name)
    raise ValueError(
        f"unknown policy {spec!r}: use lyapunov, lyapunov-wrapped, lyapunov-held, zero, random, random-residual, "
        "an SB3 checkpoint .zip, a TorchRL policy .pt, an RLlib checkpoint directory or a callable module:attr"
    )
