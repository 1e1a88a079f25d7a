"""The ``sb3`` backend: a stable-baselines3 PPO or SAC policy on a parking env (the ``rl`` extra).

    mm-envs train --algo sac --env MMParkingRandom-v1 --residual --seed 0 --out runs/sac

Hyperparameters come from ``baselines/hyperparams/{ppo,sac}.yml``, keyed by env id
(``MMParking-v1``, ``MMParkingRandom-v1``, or ``mm_parking_v1`` for the multi-agent
``ParallelEnv`` with one shared policy, through :class:`mm_envs.rl.sb3.ParallelEnvAdapter`).
An entry may carry ``eval_every``, ``eval_episodes`` and ``time_limit_s`` (defaults of those
flags), ``env_kwargs`` (any :class:`~mm_envs.envs.config.EnvConfig` field), and with
``--residual`` only ``residual_env_kwargs`` (merged into ``env_kwargs``) and
``residual_overrides`` (keys that replace the entry's own, e.g. a longer ``n_timesteps``).

Writes ``OUT/model.zip``, periodic checkpoints ``OUT/checkpoints/``, TensorBoard logs
``OUT/tb/`` (when tensorboard is installed), and with validation ``OUT/best_model.zip``
(:class:`~baselines.train.common.Validator`; the validation scenario is the env id's own, or
each scenario of a ``--scenario a,b`` mix); every zip carries what its action means
(``mm_envs_meta``).

On ``mm_parking_v1`` the learner never sees a dead slot (a robot that finished before its
env): SAC's replay buffer is :class:`~mm_envs.rl.sb3.LiveReplayBuffer`, PPO's rollout buffer
:class:`~mm_envs.rl.sb3.LiveRolloutBuffer`. ``--warm-start CHECKPOINT`` starts the shared
policy as a single-robot one (:func:`warm_start`); ``--curriculum`` sets a start curriculum
on the training envs (:mod:`mm_envs.envs.curriculum`) and the run's progress before each
rollout.
"""

from __future__ import annotations

import importlib.util
import inspect
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policies import SB3Policy, read_checkpoint_meta
from baselines.train.common import (
    RUN_SETTINGS,
    Backend,
    RunInfo,
    TimeBudget,
    Validator,
    checkpoint_metadata,
    contract_differences,
    load_entry,
    make_curriculum,
    parse_policy_kwargs,
    resolve_limits,
    resolve_shaping_gamma,
    save_model,
    shipped_path,
    training_progress,
)
from baselines.train.distill import train_dagger
from baselines.train.spec import DEFAULT_ENV, RunSpec, merge_hyperparams
from mm_envs.core._extras import require
from mm_envs.envs.config import EnvConfig
from mm_envs.eval.suites import suite_family, suite_robots

torch = require("torch", "rl", "training with stable-baselines3")
_sb3 = require("stable_baselines3", "rl", "training with stable-baselines3")
_callbacks = require("stable_baselines3.common.callbacks", "rl", "training with stable-baselines3")
_adapters = require("mm_envs.rl.sb3", "rl", "training with stable-baselines3")

__all__ = [
    "Sb3Backend",
    "load_hyperparams",
    "residual_hyperparams",
    "resolve_hyperparams",
    "shipped_checkpoint",
    "warm_start",
]

# keys of an entry that are not keywords of the SB3 algorithm
_ENV_SETTINGS = (*RUN_SETTINGS, "policy", "warm_start")
# the keys that set the env, which residual_overrides may not replace
_ENV_KEYS = ("env_kwargs", "residual_env_kwargs", "residual_overrides")
# scenario of an env id's validation episodes (the id's own; mm_parking_v1 takes env_kwargs')
_EVAL_SCENARIO = {"MMParkingRandom-v1": "random1", "MMParking-v1": "scenario1", "mm_parking_v1": "scenario1"}


def load_hyperparams(algo: str, env_id: str) -> dict[str, Any]:
    """The entry of ``env_id`` in ``hyperparams/<algo>.yml`` (``policy_kwargs`` still a string).

    :param algo: ``"ppo"`` or ``"sac"``.
    :param env_id: a key of the YAML file.
    """
    return load_entry(f"{algo}.yml", env_id, "env (--env)")


def resolve_hyperparams(algo: str, env_id: str, residual: bool) -> dict[str, Any]:
    """The hyperparameters of a run: :func:`load_hyperparams`, with ``residual_overrides``
    applied for a residual run and ``residual_env_kwargs`` merged into ``env_kwargs``
    (``residual_*`` keys removed).

    :param algo: ``"ppo"`` or ``"sac"``.
    :param env_id: a key of the YAML file.
    :param residual: a residual run (``--residual``).
    """
    hp = load_hyperparams(algo, env_id)
    overrides = hp.pop("residual_overrides", None) or {}
    residual_env = hp.pop("residual_env_kwargs", None) or {}
    env_kwargs = dict(hp.get("env_kwargs") or {})
    if residual:
        unknown = sorted(set(overrides) & set(_ENV_KEYS))
        if unknown:
            raise ValueError(f"{algo}.yml {env_id}: residual_overrides may not set {unknown}")
        hp.update(overrides)
        env_kwargs.update(residual_env)
    hp["env_kwargs"] = env_kwargs
    return hp


def residual_hyperparams(overrides: dict[str, Any] | None, residual: bool, where: str) -> dict[str, Any]:
    """``--hyperparams`` overrides in the form :func:`resolve_hyperparams` leaves an entry in: with
    ``--residual``, ``residual_env_kwargs`` merged into ``env_kwargs`` (an explicit
    ``env_kwargs`` key wins, as the YAML's ``env_kwargs`` loses to its ``residual_env_kwargs``
    otherwise) and ``residual_overrides`` into the top level, so that an override of either takes
    effect as the YAML's own do; without ``--residual`` they are refused (they would be ignored).

    :param overrides: the nested overrides.
    :param residual: a residual run.
    :param where: the run's YAML entry, for messages.
    """
    out = dict(overrides or {})
    given = {k: out.pop(k) for k in ("residual_env_kwargs", "residual_overrides") if k in out}
    for key, value in given.items():
        if not residual:
            raise ValueError(
                f"hyperparams {key}: {where}'s {key} apply to --residual runs only, and this run is "
                "--no-residual (override env_kwargs or the top-level keys instead)"
            )
        if not isinstance(value, dict):
            raise ValueError(f"hyperparams {key}: a mapping of keys to values, got {value!r}")
    top = given.get("residual_overrides") or {}
    if set(top) & set(_ENV_KEYS):
        raise ValueError(f"hyperparams residual_overrides may not set {sorted(set(top) & set(_ENV_KEYS))}")
    out = merge_hyperparams(top, out, where)
    if given.get("residual_env_kwargs"):
        env = merge_hyperparams(
            given["residual_env_kwargs"], out.get("env_kwargs") or {}, f"{where} residual_env_kwargs"
        )
        out["env_kwargs"] = env
    return out


class _Validation(_callbacks.BaseCallback):
    """Every ``eval.every`` agent steps: validate the live model, keep ``best_model.zip``."""

    def __init__(self, validator: Validator, meta: dict[str, Any]) -> None:
        super().__init__(0)
        self.validator, self.meta = validator, meta

    def _on_training_start(self) -> None:
        self.validator.start_at(self.num_timesteps)  # at multiples of eval.every, also when resumed

    def _on_step(self) -> bool:
        if self.validator.due(self.num_timesteps):
            n = int(self.num_timesteps)
            pol = SB3Policy.from_model(self.model, self.meta, name=f"{n}_steps")
            ev = self.validator.validate(
                pol, n, {"timesteps": n}, lambda: save_model(self.model, self.validator.out / "best_model.zip")
            )
            self.logger.record("eval/success_rate", ev["success_rate"])
            self.logger.record("eval/violation_rate", ev["violation_rate"])
        return True


class _Checkpoints(_callbacks.BaseCallback):
    """Every ``every`` agent steps, ``OUT/checkpoints/<algo>_<steps>_steps.zip`` (SB3's names),
    written atomically."""

    def __init__(self, every: int, directory: Path, prefix: str) -> None:
        super().__init__(0)
        self.every, self.directory, self.prefix = every, directory, prefix

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.directory.mkdir(parents=True, exist_ok=True)
            save_model(self.model, self.directory / f"{self.prefix}_{self.num_timesteps}_steps.zip")
        return True


class _TimeLimit(_callbacks.BaseCallback):
    """Stop ``learn`` before a step that would end past the wall-time limit."""

    def __init__(self, budget: TimeBudget) -> None:
        super().__init__(0)
        self.budget = budget

    def _on_step(self) -> bool:
        return not self.budget.stop_before_next()


class _Curriculum(_callbacks.BaseCallback):
    """Before each rollout, the training progress (:func:`training_progress`) to the envs'
    start curriculum."""

    def __init__(self, total: int, budget: TimeBudget) -> None:
        super().__init__(0)
        self.total, self.budget, self.steps0 = total, budget, 0

    def _on_training_start(self) -> None:
        self.steps0 = self.num_timesteps

    def _on_rollout_start(self) -> None:
        progress = training_progress(self.num_timesteps, self.steps0, self.total, self.budget)
        self.training_env.env_method("set_start_progress", progress)

    def _on_step(self) -> bool:
        return True


class Sb3Backend(Backend):
    """PPO or SAC of stable-baselines3 (``--backend sb3``, the default)."""

    name = "sb3"
    artifacts = ("best_model.zip", "model.zip")
    settings_from = "see mm-envs train --help"

    def train(self, spec: RunSpec) -> Path:
        """Train and save a model; returns ``OUT/model.zip``.

        :param spec: the run.
        """
        t_start = time.time()  # the time limit counts from here: setup and validation included
        self.accepts(spec)
        algo = spec.resolved_algo()
        # DAgger distils into the shared multi-agent policy: its env by default
        env_id = spec.env or ("mm_parking_v1" if algo == "dagger" else DEFAULT_ENV[self.name])
        if spec.resume is not None and not Path(spec.resume).is_file():
            raise ValueError(f"resume (--resume): no such checkpoint file {spec.resume!r}")
        torch.set_num_threads(spec.torch_threads)
        where = f"{algo}.yml {env_id}"
        overrides = residual_hyperparams(spec.hyperparams, spec.residual, where)
        hp = merge_hyperparams(resolve_hyperparams(algo, env_id, spec.residual), overrides, where)
        if algo == "dagger":
            return self._train_dagger(spec.replace(env=env_id), hp, t_start)
        from_yaml = spec.warm_start is None and hp.get("warm_start") is not None
        if from_yaml:  # the YAML's (null: none)
            spec = spec.replace(warm_start=shipped_checkpoint(str(hp["warm_start"])))
        flag = "the YAML's warm_start; none: --hyperparams warm_start=null" if from_yaml else "--warm-start"
        if spec.warm_start is not None and not Path(spec.warm_start).is_file():
            raise ValueError(f"warm_start ({flag}): no such checkpoint file {spec.warm_start!r}")
        spec = resolve_limits(spec, hp).replace(
            algo=algo,
            env=env_id,
            n_envs=spec.n_envs or int(hp.get("n_envs", 8)),
            total_steps=spec.total_steps or int(hp.get("n_timesteps", 100_000)),
        )
        env_kwargs, scenarios = _env_kwargs(spec, hp)
        env_kwargs = resolve_shaping_gamma(env_kwargs, _gamma(algo, hp), f"{algo}.yml {env_id} gamma, or --hyperparams")
        if spec.resume is not None:  # the checkpoint's actions mean what they meant in its training env
            env_kwargs = _resumed_env_kwargs(spec.resume, env_kwargs)
        out = Path(spec.out)
        out.mkdir(parents=True, exist_ok=True)
        source = _warm_start_source(spec, env_id, env_kwargs, flag) if spec.warm_start is not None else None
        curriculum = make_curriculum(spec.curriculum) if spec.curriculum is not None else None
        venv = _adapters.make_vec_env(env_id, n_envs=spec.n_envs, seed=spec.seed, **env_kwargs)
        if curriculum is not None:  # before the first reset, which learn makes at progress 0
            venv.env_method("set_start_curriculum", curriculum)
        model = _model(spec, hp, venv, out)
        if source is not None:
            warm_start(model, source, f"warm_start ({flag}) {spec.warm_start!r}")
        info = RunInfo(
            spec,
            env_id=env_id,
            residual=spec.residual,
            safety_filter=spec.safety_filter,
            n_envs=spec.n_envs,
            slots=venv.num_envs,
            env_kwargs=env_kwargs,
            hyperparams={k: v for k, v in hp.items() if k != "env_kwargs"},
            hyperparam_overrides=spec.hyperparams,
            torch_threads=spec.torch_threads,
        )
        # inside every saved zip (checkpoints, best_model, model): what its actions mean
        model.mm_envs_meta = meta = checkpoint_metadata(self.name, algo, env_id, env_kwargs)
        validator, budget = Validator(spec, scenarios, t_start), TimeBudget(spec.time_limit_s, t_start)
        callbacks = [_adapters.LiveRows(), _Validation(validator, meta), _TimeLimit(budget)]
        if curriculum is not None:
            callbacks.append(_Curriculum(spec.total_steps, budget))
        if spec.checkpoint_every > 0:
            callbacks.append(_Checkpoints(max(1, spec.checkpoint_every // venv.num_envs), out / "checkpoints", algo))
        t0, steps0 = time.time(), model.num_timesteps
        interrupted = False
        try:
            model.learn(
                total_timesteps=spec.total_steps,
                callback=callbacks,
                progress_bar=spec.progress,
                reset_num_timesteps=spec.resume is None,
                tb_log_name=algo,
            )
        except KeyboardInterrupt:  # Ctrl-C: keep what was learnt, then stop as asked
            interrupted = True
        wall = time.time() - t0
        path = save_model(model, out / self.artifacts[1])
        figures = {
            "total_timesteps": model.num_timesteps,
            "wall_time_s": round(wall, 1),
            "env_steps_per_s": round((model.num_timesteps - steps0) / max(wall, 1e-9), 1),
            **_dead_rows(model),
        }
        venv.close()
        if interrupted:
            info.interrupted(validator, budget, **figures)
            raise KeyboardInterrupt
        info.finish(validator, budget, "total timesteps", **figures)
        return path

    def _train_dagger(self, spec: RunSpec, hp: dict[str, Any], t_start: float) -> Path:
        """``--algo dagger``: specialists distilled into one shared policy (:mod:`baselines.train.distill`)."""
        refused = [
            flag
            for flag, on in (
                ("--no-residual", not spec.residual),
                ("--safety-filter", spec.safety_filter),
                ("--resume", spec.resume is not None),
                ("--warm-start", spec.warm_start is not None),
                ("--curriculum", spec.curriculum is not None),
            )
            if on
        ]
        if refused:
            raise ValueError(f"--algo dagger: {', '.join(refused)} not taken (the teachers are residual SAC policies)")
        if spec.env != "mm_parking_v1":
            raise ValueError(
                f"--algo dagger distils into the shared multi-agent policy: --env mm_parking_v1, got {spec.env!r}"
            )
        spec = resolve_limits(spec, hp).replace(
            algo="dagger",
            n_envs=spec.n_envs or int(hp.get("n_envs", 8)),
            total_steps=spec.total_steps or int(hp.get("n_timesteps", 1_000_000)),
        )
        env_kwargs, _ = _env_kwargs(spec, hp)
        Path(spec.out).mkdir(parents=True, exist_ok=True)
        return train_dagger(spec, hp, env_kwargs, t_start)


def _resumed_env_kwargs(checkpoint: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env options of a resumed run: the YAML's, with every policy option (what an action
    means, what a robot observes) taken from the checkpoint's own metadata; a checkpoint
    without metadata is refused (its options are unknown)."""
    meta = read_checkpoint_meta(Path(checkpoint))
    if meta is None:
        raise ValueError(
            f"resume (--resume): {checkpoint!r} carries no training metadata, so the env its actions are meant "
            "for is unknown"
        )
    trained = {**meta.options, "action_mode": meta.action_mode}
    if env_kwargs.get("action_mode") != trained["action_mode"]:
        raise ValueError(
            f"resume (--resume): {checkpoint!r} was trained in {trained['action_mode']} mode, this run asks for "
            f"{env_kwargs.get('action_mode')} ({'--residual' if trained['action_mode'] == 'residual' else '--no-residual'})"
        )
    return {**env_kwargs, **trained}


def shipped_checkpoint(name: str) -> str:
    """A YAML's ``warm_start``: the shipped checkpoint ``name`` (``baselines/checkpoints/NAME.zip``)
    when there is one, else ``name`` itself as a path.

    :param name: a shipped checkpoint's name, or a path.
    """
    shipped = shipped_path(name)
    return name if shipped is None else str(shipped)


def _warm_start_source(spec: RunSpec, env_id: str, env_kwargs: dict[str, Any], flag: str = "--warm-start") -> Any:
    """The model of ``--warm-start``, checked against the run: the same algorithm, the same
    policy contract but for the neighbour layout (``neighbour_slots``), and an observation of
    exactly the run's own features (so that the run's observation starts with it); anything
    else is refused in one message."""
    path, where = spec.warm_start, f"warm_start ({flag}) {spec.warm_start!r}"
    meta = read_checkpoint_meta(Path(path))
    if meta is None:
        raise ValueError(f"{where}: the checkpoint carries no training metadata, so its policy options are unknown")
    if meta.algo is not None and meta.algo != spec.algo:
        raise ValueError(f"{where}: a {meta.algo.upper()} checkpoint; this run trains {spec.algo.upper()}")
    differ = contract_differences(meta, env_kwargs, where)
    if differ:
        raise ValueError(
            f"{where}: its policy options differ from this run's in more than the neighbours ({'; '.join(differ)})"
        )
    cls = {"ppo": _sb3.PPO, "sac": _sb3.SAC}[spec.algo]
    try:
        source = cls.load(path, device="cpu")
    except Exception as exc:  # a zip of another algorithm or no SB3 checkpoint at all
        raise ValueError(f"{where}: not a {spec.algo.upper()} checkpoint ({type(exc).__name__}: {exc})") from None
    ours = EnvConfig.from_kwargs(where, **{k: v for k, v in env_kwargs.items() if k != "scenario"})
    own = ours.observation_layout(1).own_size  # the own features do not depend on the robot count
    have = int(source.observation_space.shape[0])
    if have != own:
        raise ValueError(
            f"{where}: its observation has {have} entries, this run's own features {own} "
            "(a single-robot policy of the same observation options is needed)"
        )
    return source


def warm_start(model: Any, source: Any, where: str = "warm_start") -> None:
    """Load ``source``'s policy (actor, critics, target critics) into ``model``, whose
    observations are ``source``'s followed by neighbour blocks: a first layer whose input is
    wider by the neighbour entries gets ``source``'s weights on the own features (and, for
    SAC's critics, which read the observation then the action, on the action) and zeros on
    the neighbour inputs, so that ``model`` acts and values as ``source`` on every agent.
    Every other tensor must have ``source``'s shape (the same network sizes). SAC's learnt
    temperature is taken over when both learn it; the optimisers start afresh.

    :param model: the new SB3 model (PPO or SAC).
    :param source: the single-robot model of the same algorithm.
    :param where: the flag and checkpoint, for messages.
    """
    own = int(source.observation_space.shape[0])
    extra = int(model.observation_space.shape[0]) - own
    if extra < 0:
        raise ValueError(f"{where}: the checkpoint observes {own} entries, more than this run's {own + extra}")
    action_dim = int(np.prod(source.action_space.shape))
    theirs, ours = source.policy.state_dict(), model.policy.state_dict()
    loaded = {}
    for name, new in ours.items():
        old = theirs.get(name)
        if old is not None and old.shape == new.shape:
            loaded[name] = old.clone()
        elif (
            old is not None
            and old.ndim == 2
            and old.shape[1] - own in (0, action_dim)  # a first layer: the observation (and the action)
            and new.shape == (old.shape[0], old.shape[1] + extra)
        ):
            # [own | neighbours | the rest (SAC's critics: the action)]: the neighbours' columns zero
            zeros = torch.zeros(old.shape[0], extra, dtype=old.dtype)
            loaded[name] = torch.cat([old[:, :own], zeros, old[:, own:]], dim=1)
        else:
            raise ValueError(
                f"{where}: the checkpoint's {name} is {None if old is None else tuple(old.shape)}, this run's "
                f"{tuple(new.shape)} (the networks must have the same sizes: policy_kwargs)"
            )
    model.policy.load_state_dict(loaded)
    if getattr(source, "log_ent_coef", None) is not None and getattr(model, "log_ent_coef", None) is not None:
        with torch.no_grad():  # SAC's learnt temperature too: the run continues the single-robot learner
            model.log_ent_coef.copy_(source.log_ent_coef)


def _env_kwargs(spec: RunSpec, hp: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """The env keywords of a resolved run (the YAML's, the action mode, the safety filter,
    ``--scenario``) and its validation scenarios."""
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs["action_mode"] = "residual" if spec.residual else "acceleration"
    if spec.safety_filter:
        env_kwargs["safety_filter"] = True
    if spec.scenario is not None:
        names = [x.strip() for x in spec.scenario.split(",")]
        env_kwargs["scenario"] = names if len(names) > 1 else names[0]  # a,b,c: a mix (mm_parking_v1)
    scenario = env_kwargs.get("scenario")
    if isinstance(scenario, (list, tuple)):
        if spec.env != "mm_parking_v1":
            raise ValueError(f"scenario: a list of scenarios ({list(scenario)}) needs --env mm_parking_v1")
        bracketed = [str(x) for x in scenario if str(x).endswith("]")]
        if bracketed or env_kwargs.get("robots") is not None:
            raise ValueError(
                f"scenario: a mix of scenarios runs every robot of each ({bracketed[0] if bracketed else 'robots'} "
                "names a subset); train a subset on one scenario"
            )
        return env_kwargs, [str(x) for x in scenario]
    name = str(scenario or _EVAL_SCENARIO.get(spec.env, "random1"))
    if suite_family(name) is not None:
        return env_kwargs, [name]
    # a subset of the robots, "random4[mm2]" or the env option robots: the env runs it, and the
    # validation runs the same subset (the suite of that name), not the whole scenario
    base, robots = suite_robots(name, env_kwargs.get("robots"))
    if robots is None:
        return env_kwargs, [name]
    env_kwargs["robots"] = list(robots)
    if scenario is not None or base != name:
        env_kwargs["scenario"] = base
    return env_kwargs, [f"{base}[{','.join(str(r) for r in robots)}]"]


def _gamma(algo: str, hp: dict[str, Any]) -> float:
    """The discount of the run's algorithm: the hyperparameters', else SB3's default."""
    if "gamma" in hp:
        return float(hp["gamma"])
    cls = {"ppo": _sb3.PPO, "sac": _sb3.SAC}[algo]
    return float(inspect.signature(cls.__init__).parameters["gamma"].default)


def _model(spec: RunSpec, hp: dict[str, Any], venv: Any, out: Path) -> Any:
    """A new PPO or SAC model of the run's hyperparameters, or the one of ``--resume``."""
    tb = str(out / "tb") if importlib.util.find_spec("tensorboard") else None  # optional: logs only
    cls = {"ppo": _sb3.PPO, "sac": _sb3.SAC}[spec.algo]
    if spec.resume is not None:
        try:
            return cls.load(spec.resume, env=venv, tensorboard_log=tb, device="cpu", **_live_buffer(spec.algo, venv))
        except Exception as exc:  # a zip of another algorithm or no SB3 checkpoint at all
            raise ValueError(
                f"resume (--resume): {spec.resume!r} is not a {spec.algo.upper()} checkpoint for this env "
                f"({type(exc).__name__}: {exc})"
            ) from None
    kwargs = {k: v for k, v in hp.items() if k not in _ENV_SETTINGS}
    _check_keywords(cls, kwargs, f"{spec.algo}.yml {spec.env} (or --hyperparams)")
    try:
        return cls(
            hp.get("policy", "MlpPolicy"),
            venv,
            seed=spec.seed,
            verbose=spec.verbose,
            tensorboard_log=tb,
            device="cpu",
            policy_kwargs=parse_policy_kwargs(hp.get("policy_kwargs"), torch.nn),
            **kwargs,
            **_live_buffer(spec.algo, venv),
        )
    except (TypeError, ValueError, AssertionError) as exc:  # a value SB3 itself refuses
        raise ValueError(f"hyperparameters of {spec.algo.upper()} {kwargs}: {type(exc).__name__}: {exc}") from None


def _live_buffer(algo: str, venv: Any) -> dict[str, Any]:
    """The buffer that keeps dead slots (agents that finished before their env, or are absent)
    out of the learner's data, for a VecEnv of one slot per agent (docs/environments.md, Dead
    slots); nothing for the single-robot envs, which have no dead slots."""
    if not hasattr(venv, "live"):
        return {}
    if algo == "sac":
        return {"replay_buffer_class": _adapters.LiveReplayBuffer}
    return {"rollout_buffer_class": _adapters.LiveRolloutBuffer}


def _dead_rows(model: Any) -> dict[str, Any]:
    """``dead_rows_dropped``: the rows of dead slots kept out of the learner's data, and their
    share of every row the env gave (train_info.json)."""
    buffer = getattr(model, "replay_buffer", None) or getattr(model, "rollout_buffer", None)
    if not isinstance(buffer, (_adapters.LiveReplayBuffer, _adapters.LiveRolloutBuffer)) or not buffer.rows_seen:
        return {}
    share = buffer.rows_dropped / buffer.rows_seen
    return {"dead_rows_dropped": {"rows": buffer.rows_dropped, "of": buffer.rows_seen, "share": round(share, 4)}}


def _check_keywords(cls: type, kwargs: dict[str, Any], where: str) -> None:
    """Refuse a hyperparameter the SB3 algorithm does not take, or a value of another kind than
    its default's (a word where SB3 wants a number), naming the key and the value."""
    params = inspect.signature(cls.__init__).parameters
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        known = sorted(k for k in params if k not in ("self", "policy", "env", "kwargs", "_init_setup_model"))
        raise ValueError(f"{where}: {', '.join(unknown)}: not a hyperparameter of SB3 {cls.__name__} (known: {known})")
    for key, value in kwargs.items():
        default = params[key].default
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ValueError(f"{where}: {key}={value!r}: a boolean (true or false)")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}: {key}={value!r}: a number, like its default {default!r}")
