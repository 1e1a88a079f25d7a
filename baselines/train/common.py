"""What every training backend shares: hyperparameter files, validation and best-model
selection, the wall-time limit, the run's records and the checkpoints' metadata.

* Hyperparameters: ``baselines/hyperparams/<file>.yml``, one entry per env id or scenario
  (:func:`load_entry`), overrides merged key by key (:func:`~baselines.train.spec.merge_hyperparams`; the
  ``--hyperparams`` grammar is :func:`baselines.train.spec.parse_hyperparams`), and SB3's
  ``policy_kwargs`` read by a small grammar, never ``eval`` (:func:`parse_policy_kwargs`).
* Validation (:class:`Validator`): every ``eval.every`` steps the policy runs
  deterministically from ``eval.episodes`` starts of suite seed ``eval.seed`` (the benchmark
  holds out seed 0), scored by :func:`baselines.benchmark.evaluate`; the kept policy is the
  one of highest success among those with no more violations than the LbCS on the same
  starts (:func:`select_best`); ``OUT/evaluations.json`` lists every evaluation.
* The wall-time limit (:class:`TimeBudget`): a run stops before an iteration that would end
  past it, the last iteration's duration taken as the next one's.
* Records: ``OUT/run_spec.json`` (the resolved :class:`~baselines.train.spec.RunSpec`) and
  ``OUT/train_info.json`` (:class:`RunInfo`: the command, the settings, the figures).
* What a checkpoint's action means (:func:`checkpoint_metadata`), carried by every saved policy.
* A start curriculum by name or ``module:attr`` (:func:`make_curriculum`) and the progress
  it is called with (:func:`training_progress`).
"""

from __future__ import annotations

import ast
import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.train.spec import ALGOS, RunSpec
from mm_envs._io import atomic_path, write_text
from mm_envs.core._extras import require
from mm_envs.core.generate import family_of
from mm_envs.envs.config import EnvConfig, same_option
from mm_envs.envs.curriculum import CURRICULA, StartCurriculum
from mm_envs.eval import LyapunovPolicy, evaluate, suite_family, suite_layouts, suite_options, suite_starts
from mm_envs.eval.policy import import_attr
from mm_envs.scenario import read_scenario

__all__ = [
    "ACTIVATIONS",
    "HYPERPARAMS_DIR",
    "RUN_SETTINGS",
    "SHIPPED_CHECKPOINTS",
    "Backend",
    "RunInfo",
    "TimeBudget",
    "Validator",
    "activation",
    "check_settings",
    "checkpoint_metadata",
    "contract_differences",
    "load_entry",
    "make_curriculum",
    "parse_policy_kwargs",
    "resolve_limits",
    "resolve_shaping_gamma",
    "save_model",
    "select_best",
    "shipped_path",
    "training_progress",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
#: the package's shipped checkpoints: a YAML may name one (``warm_start``, a teacher) without its path
SHIPPED_CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"
#: the keys of an sb3 YAML entry that set the run, not the algorithm (each algorithm adds its own)
RUN_SETTINGS = (
    "n_envs",
    "n_timesteps",
    "env_kwargs",
    "residual_env_kwargs",
    "residual_overrides",
    "policy_kwargs",
    "eval_every",
    "eval_episodes",
    "time_limit_s",
)


def contract_differences(meta: Any, env_kwargs: dict[str, Any], where: str) -> list[str]:
    """The policy options in which a checkpoint's training env differs from a run's env, but for
    the neighbour layout (``neighbour_slots``: a single-robot policy reads the first entries of a
    multi-robot observation), each as ``"key: theirs there, ours here"``.

    :param meta: the checkpoint's :class:`~baselines.policies.CheckpointMeta`.
    :param env_kwargs: the run's env keywords (the scenario left out).
    :param where: the run's options, for messages.
    """
    theirs = EnvConfig(action_mode=meta.action_mode, **meta.options).policy_contract()
    ours = EnvConfig.from_kwargs(where, **{k: v for k, v in env_kwargs.items() if k != "scenario"}).policy_contract()
    return [
        f"{k}: {theirs[k]!r} there, {ours[k]!r} here"
        for k in theirs
        if k != "neighbour_slots" and not same_option(theirs[k], ours[k])
    ]


def save_model(model: Any, path: Path) -> Path:
    """``model.save`` (an SB3 model) to a temporary file beside ``path``, then renamed: never half a zip.

    :param model: the model.
    :param path: the ``.zip`` to write.
    """
    with atomic_path(path) as tmp:
        model.save(str(tmp))
    return path


def shipped_path(name: str) -> Path | None:
    """The shipped checkpoint ``baselines/checkpoints/NAME.zip``, or ``None`` when ``name`` is a
    path or names none.

    :param name: a shipped checkpoint's name, or anything else.
    """
    shipped = SHIPPED_CHECKPOINTS / f"{name}.zip"
    return shipped if "/" not in name and shipped.is_file() else None


def scenario_robots(scenario: str) -> int:
    """The number of robots of a scenario, or of every layout of a layout family.

    :param scenario: a bundled scenario or family name, or a file's path.
    :raises FileNotFoundError: for an unknown name (the message names the bundled ones).
    """
    family = family_of(scenario)
    return family.robots if family is not None else read_scenario(scenario).n_robots


# ---------------------------------------------------------------------- hyperparameters


def check_settings(hp: dict[str, Any], settings: Sequence[str], where: str) -> None:
    """Refuse keys of a YAML entry (or of its overrides) that are not ``settings``.

    :param hp: the entry.
    :param settings: the keys it may hold.
    :param where: the entry's name, for the message.
    """
    unknown = sorted(set(hp) - set(settings))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {list(settings)}")


def load_entry(filename: str, key: str, flag: str, settings: Sequence[str] | None = None) -> dict[str, Any]:
    """The entry ``key`` of ``hyperparams/<filename>`` (a fresh dict), its keys checked against
    ``settings`` when given.

    :param filename: the YAML file's name.
    :param key: the entry (a scenario or an env id).
    :param flag: the flag that chose ``key``, for the message (``scenario (--scenario)``).
    :param settings: the keys an entry may hold (``None``: any, e.g. an SB3 algorithm's keywords).
    """
    yaml = require("yaml", "rl", "training")
    table = yaml.safe_load((HYPERPARAMS_DIR / filename).read_text())
    if key not in table:
        raise ValueError(f"{flag}: {filename} has no entry for {key!r}; known: {sorted(table)}")
    hp = dict(table[key])
    if settings is not None:
        check_settings(hp, settings, f"{filename} {key}")
    return hp


def resolve_limits(spec: RunSpec, hp: dict[str, Any]) -> RunSpec:
    """``spec`` with its validation and time limit resolved: the flags, else the YAML entry's
    ``eval_every``, ``eval_episodes`` and ``time_limit_s`` (else 0, 100 and 0), validated.

    :param spec: the run.
    :param hp: its hyperparameters.
    """
    ev = spec.eval
    return spec.replace(
        eval={
            "every": int(hp.get("eval_every", 0)) if ev.every is None else ev.every,
            "episodes": int(hp.get("eval_episodes", 100)) if ev.episodes is None else ev.episodes,
        },
        time_limit_s=float(hp.get("time_limit_s", 0)) if spec.time_limit_s is None else spec.time_limit_s,
    )


def resolve_shaping_gamma(env_kwargs: dict[str, Any], gamma: float, where: str) -> dict[str, Any]:
    """``env_kwargs`` with ``reward_weights.shaping_gamma`` set to the learner's discount when the
    discounted shaping is on (``reward_weights.shaping`` nonzero; docs/environments.md,
    Rewards): shaping with another gamma than the learner's changes which policies are optimal,
    so an env gamma that differs from the algorithm's is refused, naming both.

    :param env_kwargs: the run's env keywords (``reward_weights`` a dict, if present).
    :param gamma: the algorithm's discount.
    :param where: where the algorithm's gamma is set, for the message.
    """
    rw = env_kwargs.get("reward_weights")
    if not isinstance(rw, dict) or not rw.get("shaping"):
        return env_kwargs
    env_gamma = rw.get("shaping_gamma")
    if env_gamma is not None and float(env_gamma) != float(gamma):
        raise ValueError(
            f"reward_weights.shaping_gamma={env_gamma} differs from the learner's gamma={gamma} ({where}): the "
            "shaping term is policy-invariant only with the learner's discount; drop shaping_gamma (the learner's "
            "is used) or set the two equal"
        )
    return {**env_kwargs, "reward_weights": {**rw, "shaping_gamma": float(gamma)}}


#: the ``torch.nn`` activations a hyperparameter file may name
ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SELU", "GELU", "SiLU", "Mish", "Sigmoid", "Softplus", "Identity")


def activation(name: str, nn: Any, where: str) -> Any:
    """The class ``nn.<name>`` of an activation of :data:`ACTIVATIONS` (``torch.nn.ReLU`` or
    ``nn.ReLU`` or ``ReLU``).

    :param name: the name in the YAML file.
    :param nn: the ``torch.nn`` module.
    :param where: the YAML key, for the message.
    """
    short = name.removeprefix("torch.").removeprefix("nn.")
    if short not in ACTIVATIONS:
        raise ValueError(f"{where}: {name!r} is not an activation of torch.nn; known: {list(ACTIVATIONS)}")
    return getattr(nn, short)


def parse_policy_kwargs(text: str | dict | None, nn: Any) -> dict[str, Any]:
    """The ``policy_kwargs`` of an SB3 entry: a dict, or its Python expression in a small grammar
    (``dict(...)`` with keywords, ``{...}``, lists, tuples, numbers, strings, ``True``/``False``/
    ``None`` and ``nn.<Activation>`` of :data:`ACTIVATIONS`); anything else (a call, a name, an
    attribute) is refused, so a hyperparameter file cannot run code.

    :param text: the YAML value, a dict or None.
    :param nn: the ``torch.nn`` module (for ``nn.ReLU`` and the like).
    """
    if text is None:
        return {}
    if isinstance(text, dict):
        return dict(text)
    where = f"policy_kwargs {text!r}"
    try:
        tree = ast.parse(text, mode="eval").body
    except SyntaxError as exc:
        raise ValueError(f"{where}: not an expression ({exc.msg})") from None

    def value(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool, type(None))):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = value(node.operand)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, (ast.List, ast.Tuple)):
            items = [value(e) for e in node.elts]
            return items if isinstance(node, ast.List) else tuple(items)
        if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
            return {value(k): value(v) for k, v in zip(node.keys, node.values, strict=True)}
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "dict"
            and not node.args
            and all(kw.arg is not None for kw in node.keywords)
        ):
            return {kw.arg: value(kw.value) for kw in node.keywords}
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
            return activation(node.attr, nn, where)
        raise ValueError(
            f"{where}: {ast.unparse(node)!r} is not allowed (only literals, dict(...) and nn.<Activation>)"
        )

    out = value(tree)
    if not isinstance(out, dict):
        raise ValueError(f"{where}: not a dict")
    return out


# ---------------------------------------------------------------------- validation


def select_best(evaluations: list[dict[str, Any]], reference_violation_rate: float) -> dict[str, Any] | None:
    """The evaluation whose policy a run keeps: the highest success rate among those with a
    violation rate no higher than ``reference_violation_rate`` (the Lyapunov controller's on
    the same starts), the earlier one on ties; ``None`` if none qualifies.

    :param evaluations: dicts with ``success_rate`` and ``violation_rate``, in training order.
    :param reference_violation_rate: the largest violation rate a selected policy may have.
    """
    best = None
    for ev in evaluations:
        if ev["violation_rate"] > reference_violation_rate + 1e-12:
            continue
        if best is None or ev["success_rate"] > best["success_rate"]:
            best = ev
    return best


_RATES = ("success_rate", "violation_rate", "robots_parked")


def _pooled(metrics: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The validation figures over several scenarios: the mean over scenarios of each one's
    rates (each scenario weighs the same), the per-scenario ones under ``per_scenario``.

    :param metrics: scenario -> the metrics of :func:`baselines.benchmark.evaluate`.
    """
    out: dict[str, Any] = {k: float(np.mean([m[k] for m in metrics.values()])) for k in _RATES}
    out["per_scenario"] = {sc: {k: m[k] for k in _RATES} for sc, m in metrics.items()}
    return out


class Validator:
    """Validation and best-model selection of a run (``OUT/evaluations.json``).

    :param spec: the resolved run (``eval``, ``out``, ``verbose``, ``resume``).
    :param scenarios: the validation scenarios (several: figures pooled, each weighing the same).
    :param t_start: the run's start (``time.time()``), for the evaluations' wall times.
    :param unit: the step counter's name in the printed lines (``steps``, ``frames``).
    """

    def __init__(self, spec: RunSpec, scenarios: Sequence[str], t_start: float, unit: str = "steps") -> None:
        self.out, self.verbose = Path(spec.out), spec.verbose
        self.every, self.episodes, self.seed = spec.eval.every, spec.eval.episodes, spec.eval.seed
        self.scenarios, self.t_start, self.unit = [str(s) for s in scenarios], t_start, unit
        # the CPU time counts from here: the run's envs and model are built, the training starts
        self.cpu_start = time.process_time()
        self.evaluations: list[dict[str, Any]] = []
        self.record: dict[str, Any] | None = None  # evaluations.json without its evaluations
        self.next_at = self.every
        if self.every > 0:
            families = [sc for sc in self.scenarios if suite_family(sc) is not None]
            if families and self.seed == 0:
                raise ValueError(
                    f"eval.seed 0 draws the benchmark's held-out layouts of {families[0]!r}; validate on another "
                    "suite seed (the default 1 draws training layouts with new starts)"
                )
            self.starts = {sc: suite_starts(sc, self.episodes, self.seed) for sc in self.scenarios}
            # a layout family's validation: training layouts (suite seed != 0), checked against the split
            self.layouts = {sc: suite_layouts(sc, self.episodes, self.seed) for sc in self.scenarios}
            self.options = {sc: suite_options(sc, self.seed) for sc in self.scenarios}
            self.reference = _pooled({sc: self._evaluate(LyapunovPolicy(), sc) for sc in self.scenarios})
            path = self.out / "evaluations.json"
            if spec.resume is not None and path.is_file():  # the same run, continued
                self.evaluations = json.loads(path.read_text()).get("evaluations", [])

    def _evaluate(self, policy: Any, scenario: str) -> dict[str, Any]:
        """The metrics of ``policy`` on the validation starts (and layouts) of ``scenario``."""
        return evaluate(
            policy, scenario, self.starts[scenario], layout_seeds=self.layouts[scenario], **self.options[scenario]
        )[0]

    def start_at(self, steps: int) -> None:
        """Validate next at the first multiple of ``every`` past ``steps``.

        :param steps: the run's step counter now (a resumed run's is not 0).
        """
        if self.every > 0:
            self.next_at = (steps // self.every + 1) * self.every

    def due(self, steps: int) -> bool:
        """Whether a validation is due.

        :param steps: the run's step counter now.
        """
        return self.every > 0 and steps >= self.next_at

    def validate(self, policy: Any, steps: int, counts: dict[str, int], keep_best: Callable[[], Any]) -> dict:
        """Evaluate ``policy``, record it, and call ``keep_best`` if it is the best so far.

        :param policy: a policy of :mod:`baselines.policies`.
        :param steps: the run's step counter (the one ``every`` counts).
        :param counts: the counters of the evaluation's record (``timesteps``: agent steps, as SB3 counts).
        :param keep_best: saves the current policy as the run's best.
        :return: the evaluation.
        """
        self.start_at(steps)
        m = _pooled({sc: self._evaluate(policy, sc) for sc in self.scenarios})
        ev = {
            **counts,
            "wall_time_s": round(time.time() - self.t_start, 1),
            # this run's CPU time in this process, every thread: the budget of runs that share the machine
            "cpu_time_s": round(time.process_time() - self.cpu_start, 1),
            **{k: m[k] for k in _RATES},
        }
        if len(self.scenarios) > 1:
            ev["per_scenario"] = m["per_scenario"]
        self.evaluations.append(ev)
        best = select_best(self.evaluations, self.reference["violation_rate"])
        if best is ev:
            keep_best()
        if self.verbose:
            print(
                f"eval at {steps} {self.unit}: success {ev['success_rate']:.2f}, violations "
                f"{ev['violation_rate']:.2f}, robots {ev['robots_parked']:.2f} "
                f"(best {best['success_rate'] if best else None})",
                flush=True,
            )
        self.record = {
            "scenario": self.scenarios[0] if len(self.scenarios) == 1 else self.scenarios,
            "episodes": self.episodes,
            "suite_seed": self.seed,
            "lyapunov": {k: self.reference[k] for k in _RATES},
            "best": best,
        }
        write_text(
            self.out / "evaluations.json", json.dumps({**self.record, "evaluations": self.evaluations}, indent=2) + "\n"
        )
        return ev


class TimeBudget:
    """The wall-time limit of a run, counted from its start (setup and validation included).

    :param limit_s: the limit [s] (0: none).
    :param t_start: the run's start (``time.time()``).
    """

    def __init__(self, limit_s: float, t_start: float) -> None:
        self.limit_s, self.t_start = float(limit_s), float(t_start)
        self._last: float | None = None
        self.stopped = False

    def stop_before_next(self) -> bool:
        """Call before each iteration: whether the next one, lasting as long as the time since
        the previous call, would end past the limit (then :attr:`stopped` is set)."""
        now = time.time()
        ahead = now - self._last if self._last is not None else 0.0
        self._last = now
        self.stopped = self.limit_s > 0 and now + ahead - self.t_start >= self.limit_s
        return self.stopped

    @property
    def reason(self) -> str:
        """The run's ``stopped_by`` when the limit stopped it."""
        return f"time limit {self.limit_s:g} s"


# ---------------------------------------------------------------------- records


class RunInfo:
    """``OUT/train_info.json`` of a run (and its ``OUT/run_spec.json``): written at the start, so
    that the checkpoints of an unfinished run carry their settings, and at the end.

    :param spec: the resolved run.
    :param fields: the backend's settings (algorithm, env options, hyperparameters, ...).
    """

    def __init__(self, spec: RunSpec, **fields: Any) -> None:
        self.path = Path(spec.out) / "train_info.json"
        spec.to_file()
        self.data: dict[str, Any] = {
            "command": shlex.join(["python", "-m", "baselines.train", *spec.to_argv()]),
            "argv": sys.argv,
            "backend": spec.backend,
            "algo": spec.resolved_algo(),
            "seed": spec.seed,
            **fields,
            "eval_every": spec.eval.every,
            "time_limit_s": spec.time_limit_s,
            "status": "running",
        }
        self.write()

    def write(self) -> None:
        """Write the record as it stands."""
        write_text(self.path, json.dumps(self.data, indent=2, default=str) + "\n")

    def finish(self, validator: Validator, budget: TimeBudget, default_stop: str, **figures: Any) -> None:
        """Record the end of the run: why it stopped, its validation, its figures (status ``done``).

        :param validator: the run's validation.
        :param budget: its time limit.
        :param default_stop: ``stopped_by`` when the time limit did not stop it.
        :param figures: counters and speeds (``total_timesteps``, ``wall_time_s``, ...).
        """
        if validator.record is not None:
            self.data["validation"] = validator.record
        self.data["stopped_by"] = budget.reason if budget.stopped else default_stop
        self.data.update(
            status="done",
            **figures,
            total_wall_time_s=round(time.time() - budget.t_start, 1),
            total_cpu_time_s=round(time.process_time() - validator.cpu_start, 1),
        )
        self.write()

    def interrupted(self, validator: Validator, budget: TimeBudget, **figures: Any) -> None:
        """Record a run stopped by Ctrl-C (status ``interrupted``), after its last model was saved.

        :param validator: the run's validation.
        :param budget: its time limit.
        :param figures: counters (``total_timesteps``, ...).
        """
        self.finish(validator, budget, "interrupted (Ctrl-C)", **figures)
        self.data["status"] = "interrupted"
        self.write()


def checkpoint_metadata(backend: str, algo: str, env_id: str, env_kwargs: dict[str, Any], **extra: Any) -> dict:
    """What a saved policy carries (an SB3 zip's ``mm_envs_meta``, a ``.pt``'s metadata, an RLlib
    directory's ``mm_envs_meta.json``): its algorithm, residual or not, and the env options that
    change what an action means or what a robot observes (:meth:`EnvConfig.policy_contract`,
    every one spelled out as resolved, so that a later default cannot change it).

    :param backend: the backend.
    :param algo: the algorithm.
    :param env_id: the env id.
    :param env_kwargs: the run's env keywords (:class:`~mm_envs.envs.config.EnvConfig` fields;
        the scenario, which does not change what an action means, is left out).
    :param extra: more keys (RLlib's ``module_id``).

    A run on a subset of a scenario's robots or with robot dropout also records them
    (``robots``, ``robot_dropout``; task options, not part of the contract): what the policy
    was trained on, for the record.
    """
    config = EnvConfig.from_kwargs(
        f"{backend} {algo} env options",
        **{k: v for k, v in env_kwargs.items() if k != "scenario"},
    )
    meta = {"algo": algo, "backend": backend, "env_id": env_id, "residual": config.action_mode == "residual"}
    if config.robots is not None or config.robot_dropout:
        meta["robots"] = None if config.robots is None else list(config.robots)
        meta["robot_dropout"] = config.robot_dropout
    return {**meta, "env_kwargs": config.policy_contract(), **extra}


# ---------------------------------------------------------------------- start curricula


def make_curriculum(spec: str) -> StartCurriculum:
    """The start curriculum of ``--curriculum``: a name of :data:`~mm_envs.envs.curriculum.CURRICULA`,
    or ``module:attr`` (``attr`` may be dotted) of a callable ``(scenario, start, progress) ->
    start``, or of a class of one (instantiated without arguments).

    :param spec: the name or ``module:attr``.
    """
    where = f"curriculum (--curriculum) {spec!r}"
    if spec in CURRICULA:
        return CURRICULA[spec]
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"{where}: neither a curriculum of {sorted(CURRICULA)} nor module:attr")
    obj = import_attr(spec, where)
    if isinstance(obj, type):
        obj = obj()
    if not callable(obj):
        raise ValueError(f"{where}: {obj!r} is not callable as (scenario, start, progress) -> start")
    return obj


def training_progress(steps: int, steps0: int, total: int, budget: TimeBudget) -> float:
    """The share of a run done, in [0, 1]: of its steps (``total`` from ``steps0``) or, with a
    wall-time limit, of its time, whichever is further (a run stops at the first of the two).

    :param steps: the step counter now.
    :param steps0: the counter at the run's start (a resumed run's is not 0).
    :param total: the steps the run takes.
    :param budget: its time limit.
    """
    share = (steps - steps0) / max(total, 1)
    if budget.limit_s > 0:
        share = max(share, (time.time() - budget.t_start) / budget.limit_s)
    return float(min(max(share, 0.0), 1.0))


# ---------------------------------------------------------------------- backends


class Backend:
    """A training backend: the algorithms it runs, the files it keeps, the flags it takes.

    Subclasses set :attr:`name`, :attr:`artifacts` and :attr:`settings_from` and implement
    :meth:`train`; which flags a backend takes is declared on the fields of
    :class:`~baselines.train.spec.RunSpec`.
    """

    #: the backend's name (``--backend``)
    name: str = ""
    #: ``(best, last)``: the files of the best validated policy and of the last one, in ``OUT``
    artifacts: tuple[str, str] = ("", "")
    #: where the backend takes the settings of the flags it refuses from, for the message
    settings_from: str = ""

    @property
    def algos(self) -> tuple[str, ...]:
        """The algorithms of this backend (the first is its default)."""
        return ALGOS[self.name]

    def accepts(self, spec: RunSpec) -> None:
        """Refuse a spec of another backend, or one that sets flags this backend does not take
        (rather than ignore them), in one message naming the flags.

        :param spec: the run.
        """
        if spec.backend != self.name:
            raise ValueError(f"backend: a spec of --backend {spec.backend} given to the {self.name} backend")
        unused = spec.unused_flags()
        # a flag of another backend's own group says which; the rest say where this backend takes them from
        parts = [f"{flag}: taken by --backend {' or '.join(b)} only" for flag, b in unused.items() if b]
        rest = [flag for flag, b in unused.items() if not b]
        if rest:
            parts.append(f"{', '.join(rest)}: not taken by --backend {self.name} ({self.settings_from})")
        if parts:
            raise ValueError("; ".join(parts))

    def train(self, spec: RunSpec) -> Path:
        """Train; returns the path of the last policy (``OUT/<artifacts[1]>``).

        :param spec: the run.
        """
        raise NotImplementedError(f"the {self.name or type(self).__name__} backend defines no train")

    def kept_policy(self, run_dir: str | Path) -> Path:
        """The policy a run of this backend keeps: its best validated one, else its last.

        :param run_dir: the run's output directory.
        """
        best, last = (Path(run_dir) / name for name in self.artifacts)
        return best if best.exists() else last
