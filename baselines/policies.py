"""Checkpoint policies (SB3, TorchRL, RLlib: the ``rl``, ``marl`` and ``ray`` extras) and
the :func:`make_policy` of the benchmark, which knows them.

The policy interface, the reference policies and the names and callables of
:func:`make_policy` are :mod:`mm_envs.eval.policy` (torch-free); this module adds the
loaders of checkpoints. What a checkpoint's actions mean (its action mode and the policy
options of :meth:`mm_envs.envs.config.EnvConfig.policy_contract`) is read by one function,
:func:`read_checkpoint_meta`, for the three kinds, and an explicit option that contradicts
it is refused (:func:`checkpoint_options`).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from mm_envs.core._extras import require
from mm_envs.envs.config import ACTION_MODES, POLICY_OPTIONS, EnvConfig, same_option
from mm_envs.eval import policy as eval_policy
from mm_envs.eval.policy import Policy, PolicyLoader

__all__ = [
    "CHECKPOINT_LOADERS",
    "RLLIB_META",
    "TORCHRL_FORMAT",
    "CheckpointMeta",
    "RLlibPolicy",
    "SB3Policy",
    "TorchRLPolicy",
    "checkpoint_options",
    "make_policy",
    "read_checkpoint_meta",
    "rllib_module_dir",
    "save_torchrl_policy",
]

# the format tag of a TorchRL actor file (save_torchrl_policy)
TORCHRL_FORMAT = "mm_envs.torchrl_policy/1"
# the training metadata file in an RLlib checkpoint or module directory (baselines.train.rllib)
RLLIB_META = "mm_envs_meta.json"
_FIELDS = {f.name for f in fields(EnvConfig)}


@dataclass(frozen=True)
class CheckpointMeta:
    """What a checkpoint's training metadata says about its actions.

    :ivar source: where it was read (a file, or the checkpoint itself for embedded metadata).
    :ivar algo: the training algorithm (``ppo``, ``sac``, ...), if recorded.
    :ivar action_mode: the env action mode its actions are meant for.
    :ivar options: the policy options it was trained with (those recorded; vectors as tuples).
    """

    source: str
    algo: str | None
    action_mode: str
    options: dict[str, Any]


def _json_file(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except ValueError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the training metadata must be a JSON object, got {type(data).__name__}")
    return data


def _sb3_embedded(path: Path) -> dict[str, Any] | None:
    """The ``mm_envs_meta`` model attribute inside an SB3 zip (:mod:`baselines.train`)."""
    try:
        with zipfile.ZipFile(path) as z:
            embedded = json.loads(z.read("data")).get("mm_envs_meta")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    return embedded if isinstance(embedded, dict) else None


def _find_meta(path: Path) -> tuple[str, dict[str, Any]] | None:
    """(source, metadata) of a checkpoint, the first found in its kind's order."""
    if path.is_dir():  # RLlib: the directory, its module, the algorithm checkpoint above, then the run
        module_dir = rllib_module_dir(path)
        candidates = [
            path / RLLIB_META,
            module_dir / RLLIB_META,
            *(p / RLLIB_META for p in module_dir.parents[:4]),
            path.parent / "train_info.json",
        ]
    else:  # SB3: inside the zip, else beside it
        embedded = _sb3_embedded(path)
        if embedded is not None:
            return str(path), embedded
        candidates = [
            path.with_suffix(".json"),
            path.parent / "train_info.json",
            path.parent.parent / "train_info.json",
        ]
    for cand in candidates:
        if cand.is_file():
            return str(cand), _json_file(cand)
    return None


def read_checkpoint_meta(path: str | Path, embedded: dict[str, Any] | None = None) -> CheckpointMeta | None:
    """The training metadata of a checkpoint, validated, or ``None`` if it has none.

    Where it is looked for: an SB3 ``.zip``: the ``mm_envs_meta`` inside it (written by
    :mod:`baselines.train`), else ``<checkpoint>.json``, else ``train_info.json`` in its
    directory or the parent; an RLlib directory: ``mm_envs_meta.json`` in it, in its module
    directory or the algorithm checkpoint holding that, else ``train_info.json`` beside it;
    a TorchRL ``.pt``: its blob's ``meta``, passed as ``embedded`` by the loader (it is
    inside the torch file).

    The metadata is ``{"algo", "residual", "env_kwargs"}`` (``train_info.json`` has more
    keys); every key of ``env_kwargs`` must be an :class:`~mm_envs.envs.config.EnvConfig`
    option, and the policy options among them must be valid values; a problem is one
    ``ValueError`` naming the file and the key.

    :param path: the checkpoint.
    :param embedded: metadata the loader found inside the checkpoint (TorchRL).
    """
    path = Path(path)
    found = (str(path), embedded) if embedded is not None else _find_meta(path)
    if found is None:
        return None
    return _validate_meta(*found)


def _validate_meta(source: str, meta: Any) -> CheckpointMeta:
    if not isinstance(meta, dict):
        raise ValueError(f"{source}: the training metadata must be a dict, got {type(meta).__name__}")
    residual = meta.get("residual")
    if residual is not None and not isinstance(residual, bool):
        raise ValueError(f"{source}: residual must be true, false or absent, got {residual!r}")
    env_kwargs = meta.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{source}: env_kwargs must be a dict of env options, got {env_kwargs!r}")
    unknown = sorted(set(env_kwargs) - _FIELDS)
    if unknown:
        raise ValueError(f"{source}: env_kwargs: unknown option {unknown[0]!r} (not a field of EnvConfig)")
    # ("residual" absent: a residual run, as the first checkpoints were written)
    mode = "acceleration" if residual is False else "residual"
    if "action_mode" in env_kwargs:
        written = env_kwargs["action_mode"]
        if written not in ACTION_MODES:
            raise ValueError(f"{source}: env_kwargs: action_mode must be one of {ACTION_MODES}, got {written!r}")
        if residual is not None and written != mode:
            raise ValueError(f"{source}: env_kwargs: action_mode {written!r} contradicts residual={residual}")
        mode = written
    options = {
        k: tuple(v) if isinstance(v, list) else v
        for k, v in env_kwargs.items()
        if k in POLICY_OPTIONS and k != "action_mode"
    }
    try:
        EnvConfig(action_mode=mode, **options)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: env_kwargs: {exc}") from None
    algo = meta.get("algo")
    return CheckpointMeta(source, None if algo is None else str(algo), mode, options)


def checkpoint_options(
    meta: CheckpointMeta | None,
    where: str | Path,
    action_mode: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[str, dict[str, Any]]:
    """The action mode and policy options a checkpoint runs with: its metadata's, with the
    explicit ones of the caller added; an explicit value that contradicts the metadata is
    refused with both values (a policy runs in the env it was trained in). A checkpoint
    without metadata needs both ``action_mode`` and ``env_kwargs``.

    :param meta: :func:`read_checkpoint_meta` of the checkpoint.
    :param where: the checkpoint, for messages.
    :param action_mode: an explicit action mode.
    :param env_kwargs: explicit policy options (fields of
        :meth:`~mm_envs.envs.config.EnvConfig.policy_contract` but ``action_mode``).
    """
    explicit = dict(env_kwargs or {})
    for k in explicit:
        if k not in POLICY_OPTIONS or k == "action_mode":
            raise ValueError(
                f"{where}: env_kwargs: {k!r} is not a policy option (one of {[o for o in POLICY_OPTIONS if o != 'action_mode']}); "
                "other env options are the benchmark's, not the checkpoint's"
            )
    if action_mode is not None and action_mode not in ACTION_MODES:
        raise ValueError(f"{where}: action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
    if meta is None:
        if action_mode is None or env_kwargs is None:
            raise ValueError(
                f"{where}: the checkpoint carries no training metadata, so what its actions mean (action mode, "
                "action_scale, dt, filters) is unknown; pass action_mode and env_kwargs explicitly"
            )
        checked = _validate_meta(str(where), {"env_kwargs": {"action_mode": action_mode, **explicit}})
        return action_mode, checked.options
    if action_mode is not None and action_mode != meta.action_mode:
        raise ValueError(
            f"{where}: action_mode: the checkpoint was trained with {meta.action_mode!r}, the call asks for {action_mode!r}"
        )
    # an option the metadata does not name had its default in training (as the config resolves
    # it; also an option added to the package after the checkpoint was written)
    trained = EnvConfig(action_mode=meta.action_mode, **meta.options)
    for k, v in explicit.items():
        was = meta.options[k] if k in meta.options else getattr(trained, k)
        if not same_option(was, v):
            raise ValueError(f"{where}: {k}: the checkpoint was trained with {was!r}, the call asks for {v!r}")
    merged = {**meta.options, **{k: tuple(v) if isinstance(v, list) else v for k, v in explicit.items()}}
    return meta.action_mode, merged


class SB3Policy(Policy):
    """A stable-baselines3 checkpoint (deterministic ``predict``).

    Its action mode and policy options (``action_scale``, ``action_deadband``, ``dt``, the
    safety filter, the speed guard, ...) come from its training metadata
    (:func:`read_checkpoint_meta`: inside the zip, else ``<checkpoint>.json`` or
    ``train_info.json`` beside it). A checkpoint without metadata is refused (it would run
    silently in the wrong env) unless ``action_mode`` and ``env_kwargs`` are given; with
    metadata, an explicit value that contradicts it is refused (:func:`checkpoint_options`).

    :param path: the ``.zip`` checkpoint (PPO or SAC).
    :param action_mode: the action mode (must agree with the metadata's).
    :param env_kwargs: policy options (must agree with the metadata's; all of them for a
        checkpoint without metadata, with ``action_mode``).
    :param name: label (default: the file name).
    :param deterministic: the policy's mean action (default); ``False`` samples (seeded by
        ``seed`` at every :meth:`reset`; a gSDE model draws its exploration matrix there).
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
        meta = read_checkpoint_meta(self.path)
        mode, options = checkpoint_options(meta, self.path, action_mode, env_kwargs)
        cls = {"ppo": PPO, "sac": SAC}.get((meta.algo or "").lower() if meta else "")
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
        self._configure(mode, options, name or self.path.stem, deterministic, seed)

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
        checked = _validate_meta(name, meta)
        self._configure(checked.action_mode, checked.options, name, deterministic, 0)
        return self

    def _configure(self, action_mode: str, options: dict[str, Any], name: str, deterministic: bool, seed: int) -> None:
        self.obs_dim = int(self.model.observation_space.shape[0])
        shape = self.model.action_space.shape
        if len(shape) != 1 or shape[0] % 4 or self.obs_dim % (shape[0] // 4):
            raise ValueError(
                f"{self.path or name}: action space {shape} and observation size {self.obs_dim} are not those of "
                "one robot (4,) nor of a centralised MMParking-v1 policy (4n,)"
            )
        self.joint = None if shape[0] == 4 else shape[0] // 4  # a centralised MMParking-v1 policy
        if self.joint is not None:
            self.obs_dim //= self.joint  # one robot's block
        self.action_mode = action_mode
        self.env_kwargs = options
        self.name = name
        self.deterministic = bool(deterministic)
        self.seed = int(seed)

    def reset(self) -> None:
        if not self.deterministic:
            import torch

            torch.manual_seed(self.seed)
            if getattr(self.model, "use_sde", False):
                # gSDE's noise is a function of the state through an exploration matrix that only
                # reset_noise draws: without it every run would reuse the one drawn at loading
                self.model.policy.reset_noise()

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
    :param meta: ``residual`` and ``env_kwargs`` (the run's
        :meth:`~mm_envs.envs.config.EnvConfig.policy_contract`), as SB3 checkpoints carry them.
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
    :param env_kwargs: policy options the call expects (must agree with the file's metadata).
    """

    def __init__(self, path: str | Path, name: str | None = None, env_kwargs: dict[str, Any] | None = None) -> None:
        torch = require("torch", "marl", "loading a TorchRL policy")
        self._tensordict = require("tensordict", "marl", "loading a TorchRL policy")
        self._envs_utils = require("torchrl.envs.utils", "marl", "loading a TorchRL policy")
        self._torch = torch
        torch.set_num_threads(1)
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no policy file {self.path}")
        try:
            # not weights_only: the file holds the pickled actor module itself (BenchMARL's model
            # classes), which torch's weights-only loader cannot rebuild; so it can run code stored
            # in it, as SB3 zips and RLlib checkpoints can: load only trusted files (README)
            blob = torch.load(self.path, map_location="cpu", weights_only=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable file
            raise ValueError(f"{self.path}: not a TorchRL policy file ({type(exc).__name__}: {exc})") from None
        if not isinstance(blob, dict) or blob.get("format") != TORCHRL_FORMAT:
            raise ValueError(f"{self.path}: not a TorchRL policy file of this package (format {TORCHRL_FORMAT})")
        missing = [k for k in ("policy", "n_agents") if k not in blob]
        n_agents = blob.get("n_agents")
        if missing or isinstance(n_agents, bool) or not isinstance(n_agents, int) or n_agents < 1:
            raise ValueError(
                f"{self.path}: a TorchRL policy file needs 'policy' and a positive integer 'n_agents'; "
                + (f"missing {missing}" if missing else f"n_agents is {n_agents!r}")
            )
        self.module, self.n_agents = blob["policy"], n_agents
        meta = read_checkpoint_meta(self.path, embedded=blob.get("meta") or {})
        self.action_mode, self.env_kwargs = checkpoint_options(meta, self.path, env_kwargs=env_kwargs)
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
    :param env_kwargs: policy options the call expects (must agree with the metadata).
    """

    def __init__(self, path: str | Path, name: str | None = None, env_kwargs: dict[str, Any] | None = None) -> None:
        torch = require("torch", "ray", "loading an RLlib policy")
        rl_module = require("ray.rllib.core.rl_module.rl_module", "ray", "loading an RLlib policy")
        self._torch = torch
        torch.set_num_threads(1)
        self.path = Path(path)
        if not self.path.is_dir():
            raise FileNotFoundError(f"no RLlib checkpoint directory {self.path}")
        module_dir = rllib_module_dir(self.path)
        meta = read_checkpoint_meta(self.path)
        if meta is None:
            raise ValueError(
                f"{self.path}: no {RLLIB_META} or train_info.json, so what its actions mean (action mode, "
                "action_scale, dt, filters) is unknown"
            )
        self.action_mode, self.env_kwargs = checkpoint_options(meta, self.path, env_kwargs=env_kwargs)
        try:
            self.module = rl_module.RLModule.from_checkpoint(str(module_dir.resolve()))
        except Exception as exc:  # noqa: BLE001 - any unreadable directory
            raise ValueError(f"{module_dir}: not a loadable RLModule ({type(exc).__name__}: {exc})") from None
        self.module.eval()
        self._dist = self.module.get_inference_action_dist_cls()
        self.obs_dim = int(self.module.observation_space.shape[0])
        if tuple(self.module.action_space.shape) != (4,):
            raise ValueError(f"{module_dir}: action space {self.module.action_space.shape}, not one robot's (4,)")
        self.name = name or (self.path.parent.name + "/" + self.path.name)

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


def _load_sb3(spec: str, name: str | None) -> Policy | None:
    if spec.endswith(".zip") or (Path(spec).is_file() and not spec.endswith(".pt")):
        return SB3Policy(spec, name=name)
    return None


def _load_torchrl(spec: str, name: str | None) -> Policy | None:
    return TorchRLPolicy(spec, name=name) if spec.endswith(".pt") else None


def _load_rllib(spec: str, name: str | None) -> Policy | None:
    return RLlibPolicy(spec, name=name) if Path(spec).is_dir() else None


#: the checkpoint loaders of :func:`make_policy`, in the order they are tried
CHECKPOINT_LOADERS: tuple[PolicyLoader, ...] = (_load_torchrl, _load_rllib, _load_sb3)


def make_policy(spec: str | Policy, seed: int = 0, loaders: Sequence[PolicyLoader] = CHECKPOINT_LOADERS) -> Policy:
    """:func:`mm_envs.eval.policy.make_policy` with the checkpoint loaders: a name, a
    callable ``module:attr``, an SB3 ``.zip`` (single-robot, shared multi-robot or
    centralised ``MMParking-v1``), a TorchRL ``.pt`` of ``mm-envs train --backend
    benchmarl`` or an RLlib checkpoint or module directory of ``--backend rllib``;
    ``NAME=SPEC`` sets the label.

    :param spec: the name, path, or a :class:`~mm_envs.eval.policy.Policy` (returned as is).
    :param seed: seed of the random policies.
    :param loaders: the checkpoint loaders (default :data:`CHECKPOINT_LOADERS`).
    """
    return eval_policy.make_policy(spec, seed=seed, loaders=loaders)
