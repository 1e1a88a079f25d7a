"""One declaration of a training run: :class:`RunSpec`, from which ``mm-envs train``'s flags are built.

Each field carries its flag, its help and the backends that take it (field metadata, in the
style of CleanRL's ``Args``), so that the command line (:func:`add_flags`, :meth:`RunSpec.from_args`),
the repeat command (:meth:`RunSpec.to_argv`), the file of a run (``OUT/run_spec.json``,
:meth:`RunSpec.to_file` / :meth:`RunSpec.from_file`) and a backend's refusal of flags it does not
take (:meth:`RunSpec.unused_flags`) all read the same table. A field left ``None`` is resolved by
the backend at the start of a run (from its YAML file); the run writes the resolved spec, so a
later change of the YAML's defaults does not change the repeat.

Only the standard library is imported here: the command line builds its parser from this module.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mm_envs._io import write_text
from mm_envs.commands.argtypes import add_deprecated

__all__ = [
    "ALGOS",
    "DEFAULT_ENV",
    "RUN_SPEC",
    "EvalSpec",
    "RunSpec",
    "QUICK",
    "STEPS",
    "add_flags",
    "flag_of",
    "hyperparams_flags",
    "merge_hyperparams",
    "parse_hyperparams",
]

#: the algorithms of each backend; the first is the backend's default
ALGOS: dict[str, tuple[str, ...]] = {
    "sb3": ("ppo", "sac", "dagger"),
    "benchmarl": ("masac", "mappo"),
    "rllib": ("ppo", "appo", "sac"),
}
#: the env of each backend when --env is not given (benchmarl's task is always the multi-agent env)
DEFAULT_ENV = {"sb3": "MMParkingRandom-v1", "benchmarl": "mm_parking_v1", "rllib": "mm_parking_v1"}
#: the file a run writes its resolved spec to, in its output directory
RUN_SPEC = "run_spec.json"
_RLLIB_GROUP = "rllib backend (Ray)"
#: what a step of --total-timesteps, --eval-every and --checkpoint-every is, per backend
STEPS = (
    "sb3: SB3's timesteps, an agent step on mm_parking_v1 (a step of one robot's slot), an env step on the "
    "Gymnasium ids; benchmarl: frames (env steps); rllib: env steps"
)
_QUICK_EVAL = {"eval_episodes": 5, "time_limit_s": 0}
#: ``--quick``: the hyperparameter overrides of a smoke run of about a minute per backend and
#: algorithm (a few thousand steps, one validation of 5 starts at the end, so the run keeps a
#: best model the benchmark takes); ``--hyperparams`` given beside ``--quick`` win over them
QUICK: dict[str, dict[str, dict[str, Any]]] = {
    "sb3": {
        "sac": {"n_timesteps": 3000, "eval_every": 3000, "learning_starts": 500, **_QUICK_EVAL},
        # the specialists run --quick too (each sac's quick run above)
        "dagger": {
            "n_envs": 2,
            "n_timesteps": 2800,
            "eval_every": 2800,
            "round_steps": 1400,
            "gradient_steps": 20,
            "batch_size": 256,
            **_QUICK_EVAL,
        },
        "ppo": {
            "n_timesteps": 2048,
            "eval_every": 2048,
            "n_steps": 128,
            "batch_size": 256,
            "n_epochs": 2,
            **_QUICK_EVAL,
        },
    },
    "benchmarl": {
        "masac": {
            "eval_every": 1200,
            "experiment": {
                "max_n_frames": 1200,
                "off_policy_collected_frames_per_batch": 600,
                "off_policy_n_envs_per_worker": 4,
                "off_policy_n_optimizer_steps": 10,
                "off_policy_train_batch_size": 128,
            },
            **_QUICK_EVAL,
        },
        "mappo": {
            "eval_every": 1200,
            "experiment": {
                "max_n_frames": 1200,
                "on_policy_collected_frames_per_batch": 600,
                "on_policy_n_envs_per_worker": 4,
                "on_policy_n_minibatch_iters": 2,
                "on_policy_minibatch_size": 200,
            },
            **_QUICK_EVAL,
        },
    },
    "rllib": {
        algo: {
            "total_timesteps": 400,
            "eval_every": 400,
            "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
            "training": train,
            **_QUICK_EVAL,
        }
        for algo, train in (
            ("ppo", {"train_batch_size_per_learner": 200, "minibatch_size": 100, "num_epochs": 1}),
            ("appo", {"train_batch_size_per_learner": 200}),
            ("sac", {"train_batch_size_per_learner": 64, "num_steps_sampled_before_learning_starts": 100}),
        )
    },
}


def _meta(flag: str | None, help: str, *, backends: tuple[str, ...] | None = None, spell: bool = False, **kw: Any):
    """The metadata of a spec field.

    :param flag: its command-line flag (``None``: no flag, e.g. ``verbose``).
    :param help: the flag's help.
    :param backends: the backends that take it (``None``: every backend).
    :param spell: written by :meth:`RunSpec.to_argv` even at its default (a default that may
        change later would otherwise change the repeat).
    :param kw: argparse keywords of the flag (``type``, ``choices``, ``metavar``, ``group``, ``low``).
    """
    return {"flag": flag, "help": help, "backends": backends, "spell": spell, **kw}


def _f(default: Any, flag: str | None, help: str, **kw: Any) -> Any:
    if isinstance(default, dict):
        return field(default_factory=dict, metadata=_meta(flag, help, **kw))
    return field(default=default, metadata=_meta(flag, help, **kw))


@dataclass(frozen=True)
class EvalSpec:
    """Validation of a run: every ``every`` steps, ``episodes`` starts of suite seed ``seed``
    (the benchmark holds out seed 0); ``None``: the YAML's value (else 0 and 100)."""

    every: int | None = _f(
        None,
        "--eval-every",
        "validate every N steps (as --total-timesteps counts them) and keep the best model (0: never; default: "
        "the YAML's eval_every, else 0)",
        type=int,
        low=0,
        spell=True,
    )
    episodes: int | None = _f(
        None, "--eval-episodes", "validation starts (default: the YAML's, else 100)", type=int, low=1, spell=True
    )
    seed: int = _f(
        1,
        "--eval-seed",
        "suite seed of the validation starts (default 1; the benchmark's is 0)",
        type=int,
        low=0,
        spell=True,
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check(self, f, f"eval.{f.name}")


@dataclass(frozen=True)
class RunSpec:
    """A training run: which backend, algorithm and env, where, how long, how validated.

    :param backend: ``sb3``, ``benchmarl`` or ``rllib`` (the registry of :mod:`baselines.train`).
    :param algo: an algorithm of the backend (:data:`ALGOS`); ``None``: its first.
    :param env: the env id (sb3: ``MMParkingRandom-v1``, ``MMParking-v1``, ``mm_parking_v1``;
        rllib: ``mm_parking_v1``); ``None``: :data:`DEFAULT_ENV`.
    :param scenario: the env's scenario (a comma-separated list: a mix, sb3's ``mm_parking_v1``).
    :param residual: residual on the LbCS (sb3; the other backends' YAML says).
    :param safety_filter: the Lyapunov safety filter on the residual (sb3).
    :param seed: the run's seed.
    :param quick: a smoke run (``--quick``): the overrides :data:`QUICK` under
        ``hyperparams``, merged by :meth:`quick_run` when the run starts.
    :param total_steps: steps to train for, ``--total-timesteps`` (:data:`STEPS`: sb3 counts
        SB3's timesteps, an agent step on ``mm_parking_v1``; benchmarl frames; rllib env steps).
    :param n_envs: env copies (rllib: per env runner).
    :param out: the output directory.
    :param resume: a checkpoint to continue (sb3: a ``.zip``; rllib: ``OUT/checkpoint``).
    :param warm_start: a single-robot SB3 checkpoint (``.zip``) the shared multi-robot policy
        starts as, its first layers zero-padded over the neighbour inputs (sb3).
    :param curriculum: a start curriculum (sb3): a name of
        :data:`mm_envs.envs.curriculum.CURRICULA` or ``module:attr``
        (:func:`baselines.train.common.make_curriculum`).
    :param checkpoint_every: steps between checkpoints, as ``total_steps`` counts them (0: none).
    :param torch_threads: ``torch.set_num_threads``.
    :param eval: validation (:class:`EvalSpec`).
    :param time_limit_s: wall-time limit [s], setup and validation included (0: none), ``--wall-time``.
    :param num_env_runners: RLlib env runners.
    :param address: a running Ray cluster.
    :param num_cpus: CPUs of a local Ray instance.
    :param progress: SB3's progress bar.
    :param verbose: print a line per validation (sb3: SB3's verbosity).
    :param hyperparams: overrides of the backend's YAML entry (nested; ``--hyperparams``).
    """

    backend: str = _f("sb3", "--backend", "sb3 (default), benchmarl or rllib", choices=tuple(ALGOS))
    algo: str | None = _f(
        None,
        "--algo",
        "ppo, sac or dagger (sb3; default ppo), masac or mappo (benchmarl; default masac), ppo, appo or sac (rllib; default ppo)",
        choices=tuple(dict.fromkeys(a for algos in ALGOS.values() for a in algos)),
        spell=True,
    )
    env: str | None = _f(
        None,
        "--env",
        "MMParkingRandom-v1 (default of sb3), MMParking-v1, or mm_parking_v1 (multi-agent, shared policy; "
        "the only env of benchmarl and rllib)",
        spell=True,
    )
    scenario: str | None = _f(
        None,
        "--scenario",
        "override the env's scenario (e.g. random2 for mm_parking_v1; a comma-separated list trains one "
        "shared policy on a mix: random1,random2,random4)",
        spell=True,
    )
    residual: bool = _f(
        True,
        "--residual",
        "residual on the Lyapunov controller (default) or raw accelerations (--no-residual)",
        backends=("sb3",),
        spell=True,
    )
    safety_filter: bool = _f(False, "--safety-filter", "Lyapunov safety filter on the residual", backends=("sb3",))
    seed: int = _f(0, "--seed", "seed (default 0)", type=int, low=0, spell=True)
    quick: bool = _f(
        False,
        "--quick",
        "a smoke run of about a minute: a few thousand steps and one validation of 5 starts, leaving a best "
        "model the benchmark takes (not a result); the overrides are baselines.train.spec.QUICK",
    )
    total_steps: int | None = _f(
        None,
        "--total-timesteps",
        f"steps to train for ({STEPS}; default: the YAML's)",
        type=int,
        low=1,
        metavar="N",
        spell=True,
    )
    n_envs: int | None = _f(
        None, "--n-envs", "env copies (default: the YAML's)", type=int, low=1, backends=("sb3", "rllib"), spell=True
    )
    out: str = _f("runs/train", "--out", "output directory (default runs/train)", spell=True)
    resume: str | None = _f(
        None,
        "--resume",
        "continue from a checkpoint (sb3: a .zip; rllib: an algorithm checkpoint directory, OUT/checkpoint)",
        metavar="CHECKPOINT",
        backends=("sb3", "rllib"),
    )
    warm_start: str | None = _f(
        None,
        "--warm-start",
        "start the shared policy as a single-robot checkpoint of the same algorithm and policy options (a .zip; "
        "its first layers zero-padded over the neighbour inputs, so every agent acts as it does)",
        metavar="CHECKPOINT",
        backends=("sb3",),
    )
    curriculum: str | None = _f(
        None,
        "--curriculum",
        "a start curriculum: toward-target (starts near the targets early, the scenario's own from half the run "
        "on) or module:attr of a StartCurriculum (default: none)",
        metavar="NAME",
        backends=("sb3",),
    )
    checkpoint_every: int = _f(
        100_000,
        "--checkpoint-every",
        "steps between checkpoints, as --total-timesteps counts them (0: none)",
        type=int,
        low=0,
        backends=("sb3", "rllib"),
        spell=True,
    )
    torch_threads: int = _f(
        1, "--torch-threads", "torch threads (default 1)", type=int, low=1, backends=("sb3", "benchmarl"), spell=True
    )
    eval: EvalSpec = field(default_factory=EvalSpec)
    time_limit_s: float | None = _f(
        None,
        "--wall-time",
        "stop after this much wall time [s], setup and validation included (0: none; default: the YAML's "
        "time_limit_s, else 0)",
        type=float,
        low=0,
        metavar="SECONDS",
        spell=True,
    )
    num_env_runners: int | None = _f(
        None,
        "--num-env-runners",
        "RLlib env runners, one CPU each (0: sample in this process; default: the YAML's)",
        type=int,
        low=0,
        backends=("rllib",),
        group=_RLLIB_GROUP,
        spell=True,
    )
    address: str | None = _f(
        None,
        "--address",
        "a running Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: start a local Ray instance)",
        backends=("rllib",),
        group=_RLLIB_GROUP,
    )
    num_cpus: int | None = _f(
        None,
        "--num-cpus",
        "CPUs of the local Ray instance (default: all; not with --address)",
        type=int,
        low=1,
        backends=("rllib",),
        group=_RLLIB_GROUP,
    )
    progress: bool = _f(True, "--no-progress", "no progress bar")
    verbose: int = _f(1, None, "", type=int, low=0)
    # last: --hyperparams takes every word after it
    hyperparams: dict[str, Any] = _f(
        {},
        "--hyperparams",
        "override entries of the YAML file: a JSON value (or a bare word) each, dotted keys for nested ones "
        "(sb3: learning_rate=1e-4; rllib: training.lr=1e-4 model.fcnet_hiddens=[64,64])",
        metavar="KEY=VALUE",
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check(self, f, f.name)
        if not isinstance(self.eval, EvalSpec):
            raise ValueError(f"eval must be an EvalSpec, got {self.eval!r}")
        if self.algo is not None and self.algo not in ALGOS[self.backend]:
            others = [b for b, algos in ALGOS.items() if self.algo in algos]
            raise ValueError(
                f"--algo {self.algo} needs --backend {' or '.join(others)} (the {self.backend} backend runs "
                f"{', '.join(ALGOS[self.backend])})"
            )
        if self.warm_start is not None and self.resume is not None:
            raise ValueError(
                "--warm-start starts a new run from a single-robot policy; --resume continues a run: not both"
            )
        if self.safety_filter and not self.residual:
            raise ValueError("--safety-filter needs --residual")
        if self.address is not None and self.num_cpus is not None:
            raise ValueError("--num-cpus is for a local Ray instance; a cluster at --address has its own CPUs")
        _check_overrides(self.hyperparams, "hyperparams (--hyperparams)")

    # ------------------------------------------------------------------ derived

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with ``changes``; ``eval`` may be a dict of :class:`EvalSpec` fields (merged).

        :param changes: fields and their new values (validated).
        """
        if isinstance(changes.get("eval"), dict):
            changes["eval"] = dataclasses.replace(self.eval, **changes["eval"])
        return dataclasses.replace(self, **changes)

    def quick_run(self) -> RunSpec:
        """The spec of a ``--quick`` run: :data:`QUICK`'s overrides of its backend and algorithm
        under this spec's own ``hyperparams`` (which win), so that the run records, and
        ``--from`` repeats, what it ran. Unchanged without ``quick``."""
        if not self.quick:
            return self
        algo = self.resolved_algo()
        return self.replace(hyperparams=merge_hyperparams(QUICK[self.backend][algo], self.hyperparams, "--quick"))

    def resolved_algo(self) -> str:
        """The algorithm (the backend's first when none is given)."""
        return self.algo or ALGOS[self.backend][0]

    def unused_flags(self) -> dict[str, tuple[str, ...] | None]:
        """The flags this spec sets (away from their defaults) that its backend does not take;
        for a flag of another backend's own group (``--num-env-runners``), the backends that
        take it, else ``None``."""
        unused = {}
        for path, f in _flags():
            backends = f.metadata["backends"]
            if backends is not None and self.backend not in backends and _get(self, path) != _default(f):
                unused[flag_of(path)] = backends if f.metadata.get("group") else None
        return unused

    def to_argv(self) -> list[str]:
        """The command-line arguments of ``python -m baselines.train`` (same as ``mm-envs train``)
        that repeat this spec: the flags its backend takes, every set or spelled-out value."""
        argv: list[str] = []
        for path, f in _flags():
            m, value = f.metadata, _get(self, path)
            if value is None or (m["backends"] is not None and self.backend not in m["backends"]):
                continue
            if value == _default(f) and not m["spell"]:
                continue
            if path == "residual":
                argv.append("--residual" if value else "--no-residual")
            elif path == "progress":
                argv.append("--no-progress")
            elif isinstance(value, bool):
                argv.append(m["flag"])
            elif path == "hyperparams":
                argv += [m["flag"], *hyperparams_flags(value)]
            elif isinstance(value, float):
                argv += [m["flag"], f"{value:g}"]
            else:
                argv += [m["flag"], str(value)]
        return argv

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON-able data (``eval`` nested)."""
        return dataclasses.asdict(self)

    def to_file(self, out: str | Path | None = None) -> Path:
        """Write the spec to ``OUT/run_spec.json``; returns the path.

        :param out: the directory (default: the spec's ``out``).
        """
        path = Path(self.out if out is None else out) / RUN_SPEC
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "run spec") -> RunSpec:
        """The spec of :meth:`to_dict`'s data; unknown keys refused.

        :param data: the data.
        :param where: its origin, for messages.
        """
        if not isinstance(data, dict):
            raise ValueError(f"{where}: not a mapping of RunSpec fields")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        ev = data.get("eval", {})
        if not isinstance(ev, dict):
            raise ValueError(f"{where}: eval must be a mapping of {[f.name for f in dataclasses.fields(EvalSpec)]}")
        unknown += [f"eval.{k}" for k in sorted(set(ev) - {f.name for f in dataclasses.fields(EvalSpec)})]
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}")
        return cls(**{**data, "eval": EvalSpec(**ev)})

    @classmethod
    def from_file(cls, run_dir: str | Path) -> RunSpec:
        """The spec a run wrote (``RUN_DIR/run_spec.json``).

        :param run_dir: the run's output directory (or the file itself).
        """
        path = Path(run_dir)
        path = path if path.suffix == ".json" else path / RUN_SPEC
        if not path.is_file():
            raise ValueError(f"--from {run_dir}: no {RUN_SPEC} there (not the output directory of a run)")
        try:
            data = json.loads(path.read_text())
        except ValueError as exc:
            raise ValueError(f"--from {run_dir}: {path} is not JSON ({exc})") from None
        return cls.from_dict(data, str(path))

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RunSpec:
        """The spec of parsed :func:`add_flags` arguments: the flags given, over the defaults or,
        with ``--from RUN_DIR``, over that run's spec.

        :param args: the parsed flags (only the given ones are set, see :func:`add_flags`).
        """
        given = vars(args)
        base = cls.from_file(given["from_dir"]) if given.get("from_dir") else cls()
        changes: dict[str, Any] = {}
        for path, _ in _flags():
            dest = path.replace(".", "_")
            if dest not in given:
                continue
            value = parse_hyperparams(given[dest]) if path == "hyperparams" else given[dest]
            if path.startswith("eval."):
                changes.setdefault("eval", {})[path[5:]] = value
            else:
                changes[path] = value
        spec = base.replace(**changes)
        if given.get("from_dir") and "out" not in changes:
            if Path(spec.out).resolve() == Path(given["from_dir"]).resolve():
                raise ValueError(f"--from {given['from_dir']}: give --out (the repeat would write over that run)")
        return spec


def flag_of(path: str) -> str:
    """The flag of a field (``eval.every``: ``--eval-every``); ``residual``'s is named as set
    away from its default, ``--no-residual``.

    :param path: the field's name, ``eval.<name>`` for the validation's.
    """
    if path == "residual":
        return "--no-residual"
    return dict(_flags())[path].metadata["flag"]


def _flags() -> list[tuple[str, dataclasses.Field]]:
    """``(path, field)`` of every field with a flag, in declaration order (``eval.*`` in place)."""
    out = []
    for f in dataclasses.fields(RunSpec):
        if f.name == "eval":
            out += [(f"eval.{g.name}", g) for g in dataclasses.fields(EvalSpec)]
        elif f.metadata.get("flag"):
            out.append((f.name, f))
    return out


def _get(spec: RunSpec, path: str) -> Any:
    return getattr(spec.eval, path[5:]) if path.startswith("eval.") else getattr(spec, path)


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def _check(obj: Any, f: dataclasses.Field, path: str) -> None:
    """Validate one field's value against its declared type and bound; the message names the flag."""
    m = f.metadata
    if not m:
        return
    value = getattr(obj, f.name)
    flag = m["flag"]
    name = f"{path} ({flag})" if flag else path
    default = _default(f)
    if value is None and default is None:
        return
    kind = m.get("type")
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int) or value < m.get("low", value):
            raise ValueError(f"{name} must be an integer >= {m.get('low')}, got {value!r}")
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number >= {m.get('low')}, got {value!r}")
        if value < m.get("low", value):
            raise ValueError(f"{name} must be a finite number >= {m.get('low')}, got {value!r}")
        object.__setattr__(obj, f.name, float(value))
    elif isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
    elif isinstance(default, dict):
        if not isinstance(value, dict):
            raise ValueError(f"{name} must be a mapping, got {value!r}")
    elif not isinstance(value, str) or not value.strip():
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    elif m.get("choices") and value not in m["choices"]:
        raise ValueError(f"{name} must be one of {list(m['choices'])}, got {value!r}")


def _check_overrides(overrides: dict[str, Any], where: str, prefix: str = "") -> None:
    for key, value in overrides.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"{where}: {prefix}{key!r} is not a key of the YAML entry")
        if isinstance(value, dict):
            _check_overrides(value, where, f"{prefix}{key}.")


# ---------------------------------------------------------------------- --hyperparams grammar

_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    return True


def _value(key: str, text: str) -> Any:
    """A ``--hyperparams`` VALUE: JSON (numbers, ``true``, ``null``, lists, quoted strings), else a
    bare word as a string (``auto``, ``tanh``); anything else, and a non-finite number, is refused
    rather than guessed."""
    if text.strip().lstrip("+-") in ("NaN", "Infinity", "nan", "inf", "Inf"):
        raise ValueError(f"--hyperparams {key}: {text!r} is not a finite number")
    try:
        value = json.loads(text)
    except ValueError:
        pass
    else:
        if not _finite(value):
            raise ValueError(f"--hyperparams {key}: {text!r} holds a number that is not finite")
        return value
    if _BARE_WORD.fullmatch(text):
        return text
    raise ValueError(
        f"--hyperparams {key}: {text!r} is not a JSON value or a bare word "
        '(e.g. 1e-4, true, [64, 64], ["a", "b"], auto)'
    )


def parse_hyperparams(items: list[str] | None) -> dict[str, Any]:
    """``--hyperparams KEY=VALUE ...`` as a nested dict: a dotted KEY sets a nested entry
    (``training.lr=1e-4``); each VALUE is JSON or a bare word (:func:`_value`).

    :param items: the ``KEY=VALUE`` strings.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key or any(not part for part in key.split(".")):
            raise ValueError(f"--hyperparams: {item!r} is not KEY=VALUE (e.g. learning_rate=1e-4 or training.lr=1e-4)")
        value = _value(key, text)
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"--hyperparams: {key!r} sets inside a value already set")
        node[leaf] = value
    return out


def hyperparams_flags(overrides: dict[str, Any] | None, prefix: str = "") -> list[str]:
    """The ``--hyperparams`` arguments of ``overrides`` (the inverse of :func:`parse_hyperparams`):
    dotted keys, JSON values.

    :param overrides: nested overrides.
    :param prefix: the dotted key of ``overrides`` itself.
    """
    flags: list[str] = []
    for key, value in (overrides or {}).items():
        if isinstance(value, dict) and value:
            flags += hyperparams_flags(value, f"{prefix}{key}.")
        else:
            flags.append(f"{prefix}{key}={json.dumps(value, separators=(',', ':'))}")
    return flags


def merge_hyperparams(hp: dict[str, Any], overrides: dict[str, Any] | None, where: str) -> dict[str, Any]:
    """``hp`` with ``overrides`` merged in (nested dicts merged key by key, other values
    replaced); a nested override of a key that holds no mapping is refused.

    :param hp: the YAML entry.
    :param overrides: the overrides (``--hyperparams``, or a sweep's grid point).
    :param where: the YAML entry's name, for messages.
    """
    out = dict(hp)
    for key, value in (overrides or {}).items():
        if isinstance(value, dict) and key in out:
            if not isinstance(out[key], dict):
                raise ValueError(f"hyperparams {key}: {where} holds {out[key]!r} there, not a mapping")
            out[key] = merge_hyperparams(out[key], value, f"{where} {key}")
        else:
            out[key] = value
    return out


# ---------------------------------------------------------------------- the command line


def add_flags(p: argparse.ArgumentParser) -> None:
    """Add the flags of every :class:`RunSpec` field (and ``--from RUN_DIR``) to ``p``. Flags not
    given stay out of the parsed namespace (``argparse.SUPPRESS``), so that
    :meth:`RunSpec.from_args` tells a given flag from a default.

    :param p: the parser.
    """
    p.add_argument(
        "--from",
        dest="from_dir",
        metavar="RUN_DIR",
        default=argparse.SUPPRESS,
        help="repeat the run of RUN_DIR (its run_spec.json); other flags given override its values (e.g. --out)",
    )
    groups: dict[str, Any] = {}
    for path, f in _flags():
        m = f.metadata
        group = groups.setdefault(m["group"], p.add_argument_group(m["group"])) if m.get("group") else p
        kw: dict[str, Any] = {"dest": path.replace(".", "_"), "default": argparse.SUPPRESS, "help": m["help"]}
        if path == "residual":
            kw["action"] = argparse.BooleanOptionalAction
        elif path == "progress":
            kw["action"] = "store_false"
        elif isinstance(_default(f), bool):
            kw["action"] = "store_true"
        elif path == "hyperparams":
            kw["nargs"] = "+"
        for key in ("type", "choices", "metavar"):
            if key in m:
                kw[key] = m[key]
        group.add_argument(m["flag"], **kw)
    # the old spelling of --wall-time, which benchmark and render use for an episode's limit
    add_deprecated(p, "--time-limit", "--wall-time", "time_limit_s", type=float)
