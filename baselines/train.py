"""Train a stable-baselines3 PPO or SAC policy on a parking env (also ``mm-envs train``).

    python -m baselines.train --algo ppo --env MMParkingRandom-v0 --residual --seed 0 --out runs/ppo

Hyperparameters come from ``baselines/hyperparams/{ppo,sac}.yml``, keyed by env id
(``MMParking-v0``, ``MMParkingRandom-v0``, or ``mm_parking_v0`` for the multi-agent
``ParallelEnv`` with one shared policy, through :class:`mm_envs.rl.sb3.ParallelEnvAdapter`).
Writes ``OUT/model.zip``, periodic checkpoints ``OUT/checkpoints/``, TensorBoard logs
``OUT/tb/`` (when tensorboard is installed) and ``OUT/train_info.json`` (command,
hyperparameters, wall time, env steps/s).

Validation and model selection (``--eval-every N``, rl-baselines3-zoo's ``--eval-freq``):
every N env steps the current policy runs deterministically from ``--eval-episodes``
random starts of the training scenario drawn with suite seed ``--eval-seed`` (default
1; the benchmark's held-out suite is seed 0, so selection never sees it), scored by
:func:`baselines.benchmark.evaluate`. ``OUT/best_model.zip`` is the evaluated policy with
the highest success rate among those with no more violations than the Lyapunov
controller on the same starts (ties: the earlier one); ``OUT/evaluations.json`` lists
every evaluation. ``--time-limit S`` stops training after S seconds of wall time
(evaluations included) and saves what it has, like an end of ``--total-timesteps``.

The YAML entry of an env id may carry ``eval_every``, ``eval_episodes`` and
``time_limit_s`` (defaults of those flags), and ``residual_overrides``: keys that replace
the entry's own with ``--residual`` (e.g. a longer ``n_timesteps``), as
``residual_env_kwargs`` does for ``env_kwargs``.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.benchmark import evaluate, select_best, suite_starts
from baselines.policies import MEANING_KWARGS, LyapunovPolicy, SB3Policy
from mm_envs.core._extras import require
from mm_envs.envs.config import EnvConfig

__all__ = [
    "HYPERPARAMS_DIR",
    "checkpoint_metadata",
    "add_arguments",
    "check_settings",
    "load_entry",
    "refuse_unused",
    "load_hyperparams",
    "main",
    "meaning_kwargs",
    "merge_hyperparams",
    "parse_hyperparams",
    "reproduce_command",
    "resolve_hyperparams",
    "run_limits",
    "select_best",
    "train",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
ALGOS = ("ppo", "sac")
BENCHMARL_ALGOS = ("masac", "mappo")  # --backend benchmarl (baselines/train_benchmarl.py)
RLLIB_ALGOS = ("ppo", "appo", "sac")  # --backend rllib (baselines/train_rllib.py)
_BACKEND_ALGOS = {"sb3": ALGOS, "benchmarl": BENCHMARL_ALGOS, "rllib": RLLIB_ALGOS}
_ENV_SETTINGS = (
    "n_envs",
    "n_timesteps",
    "policy",
    "env_kwargs",
    "residual_env_kwargs",
    "residual_overrides",
    "policy_kwargs",
    "eval_every",
    "eval_episodes",
    "time_limit_s",
)
# scenario of an env id's validation episodes (the id's own; mm_parking_v0 takes env_kwargs')
_EVAL_SCENARIO = {"MMParkingRandom-v0": "random1", "MMParking-v0": "scenario1", "mm_parking_v0": "scenario1"}


def load_hyperparams(algo: str, env_id: str) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id`` from ``hyperparams/<algo>.yml``.

    :param algo: ``"ppo"`` or ``"sac"``.
    :param env_id: a key of the YAML file.
    :return: a fresh dict (``policy_kwargs`` still a string).
    """
    import yaml

    path = HYPERPARAMS_DIR / f"{algo}.yml"
    table = yaml.safe_load(path.read_text())
    if env_id not in table:
        raise KeyError(f"{path.name} has no entry for {env_id!r}; known: {sorted(table)}")
    return dict(table[env_id])


def check_settings(hp: dict[str, Any], settings: tuple[str, ...], where: str) -> None:
    """Refuse keys of a YAML entry (or of its overrides) that are not ``settings``.

    :param hp: the entry.
    :param settings: the keys it may hold.
    :param where: the entry's name, for the message.
    """
    unknown = sorted(set(hp) - set(settings))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {list(settings)}")


def load_entry(filename: str, key: str, settings: tuple[str, ...], flag: str) -> dict[str, Any]:
    """The entry ``key`` of ``hyperparams/<filename>``, its keys checked against ``settings``
    (the BenchMARL and RLlib backends' files).

    :param filename: the YAML file's name.
    :param key: the entry (a scenario or an env id).
    :param settings: the keys an entry may hold.
    :param flag: the flag that chose ``key``, for the message (``scenario (--scenario)``).
    """
    yaml = require("yaml", "rl", "training")
    table = yaml.safe_load((HYPERPARAMS_DIR / filename).read_text())
    if key not in table:
        raise ValueError(f"{flag}: {filename} has no entry for {key!r}; known: {sorted(table)}")
    hp = dict(table[key])
    check_settings(hp, settings, f"{filename} {key}")
    return hp


def refuse_unused(backend: str, checks: tuple[tuple[str, Any, Any], ...], why: str) -> None:
    """Refuse the flags a backend has no use for, rather than ignore them.

    :param backend: the backend, for the message.
    :param checks: ``(flag, value, default)`` of each flag; a value other than its default is refused.
    :param why: where the backend takes those settings from instead.
    """
    unused = [flag for flag, value, default in checks if value != default]
    if unused:
        raise ValueError(f"{', '.join(unused)}: not taken by --backend {backend} ({why})")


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
        unknown = sorted(set(overrides) & {"env_kwargs", "residual_env_kwargs", "residual_overrides"})
        if unknown:
            raise ValueError(f"{algo}.yml {env_id}: residual_overrides may not set {unknown}")
        hp.update(overrides)
        env_kwargs.update(residual_env)
    hp["env_kwargs"] = env_kwargs
    return hp


def parse_hyperparams(items: list[str] | None) -> dict[str, Any]:
    """``--hyperparams KEY=VALUE ...`` as a nested dict: each VALUE read as YAML (``3e-4``,
    ``[64, 64]``, ``true``), a dotted KEY sets a nested entry (``training.lr=1e-4``).

    :param items: the ``KEY=VALUE`` strings.
    """
    yaml = require("yaml", "rl", "training")
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key or any(not part for part in key.split(".")):
            raise ValueError(f"--hyperparams: {item!r} is not KEY=VALUE (e.g. learning_rate=1e-4 or training.lr=1e-4)")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"--hyperparams {key}: {text!r} is not a YAML value ({exc})") from None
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
    dotted keys, values in JSON (a subset of YAML).

    :param overrides: nested overrides.
    :param prefix: the dotted key of ``overrides`` itself.
    """
    flags: list[str] = []
    for key, value in (overrides or {}).items():
        if isinstance(value, dict) and value:
            flags += hyperparams_flags(value, f"{prefix}{key}.")
        else:
            flags.append(f"{prefix}{key}={json.dumps(value)}")
    return flags


def merge_hyperparams(hp: dict[str, Any], overrides: dict[str, Any] | None, where: str) -> dict[str, Any]:
    """``hp`` with ``overrides`` merged in (nested dicts merged key by key, other values
    replaced); a nested override of a key that holds no mapping is refused.

    :param hp: the YAML entry.
    :param overrides: the overrides (:func:`parse_hyperparams`, or a sweep's grid point).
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


def _pooled(metrics: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The validation figures over several scenarios: the mean over scenarios of each
    one's success, violation and robots-parked rates (each scenario weighs the same),
    with the per-scenario figures under ``per_scenario``.

    :param metrics: scenario -> the metrics of :func:`baselines.benchmark.evaluate`.
    """
    keys = ("success_rate", "violation_rate", "robots_parked")
    out: dict[str, Any] = {k: float(np.mean([m[k] for m in metrics.values()])) for k in keys}
    out["per_scenario"] = {sc: {k: m[k] for k in keys} for sc, m in metrics.items()}
    return out


def _make_callbacks(
    out: Path,
    info: dict[str, Any],
    eval_every: int,
    eval_episodes: int,
    eval_seed: int,
    eval_scenarios: list[str],
    time_limit_s: float,
    t_start: float,
    verbose: int,
) -> list[Any]:
    """The validation (best-model selection) and wall-time-limit callbacks of :func:`train`."""
    from stable_baselines3.common.callbacks import BaseCallback

    callbacks: list[Any] = []
    if eval_every > 0:
        suites = eval_scenarios
        starts = {sc: suite_starts(sc, eval_episodes, eval_seed) for sc in suites}
        reference = _pooled({sc: evaluate(LyapunovPolicy(), sc, starts[sc])[0] for sc in suites})

        class ValidationCallback(BaseCallback):
            """Every ``eval_every`` env steps: evaluate, log, keep the best policy."""

            def __init__(self) -> None:
                super().__init__(verbose)
                self.evaluations: list[dict[str, Any]] = []
                self.next_at = eval_every

            def _on_training_start(self) -> None:
                # at multiples of eval_every, also when resumed from a checkpoint
                self.next_at = (self.num_timesteps // eval_every + 1) * eval_every

            def _on_step(self) -> bool:
                if self.num_timesteps < self.next_at:
                    return True
                self.next_at += eval_every
                pol = SB3Policy.from_model(self.model, info, name=f"{self.num_timesteps}_steps")
                m = _pooled({sc: evaluate(pol, sc, starts[sc])[0] for sc in suites})
                ev = {
                    "timesteps": int(self.num_timesteps),
                    "wall_time_s": round(time.time() - t_start, 1),
                    "success_rate": m["success_rate"],
                    "violation_rate": m["violation_rate"],
                    "robots_parked": m["robots_parked"],
                }
                if len(suites) > 1:
                    ev["per_scenario"] = m["per_scenario"]
                self.evaluations.append(ev)
                self.logger.record("eval/success_rate", m["success_rate"])
                self.logger.record("eval/violation_rate", m["violation_rate"])
                best = select_best(self.evaluations, reference["violation_rate"])
                if best is ev:
                    self.model.save(str(out / "best_model.zip"))
                if self.verbose:
                    print(
                        f"eval at {ev['timesteps']} steps: success {ev['success_rate']:.2f}, "
                        f"violations {ev['violation_rate']:.2f} (best {best['success_rate'] if best else None})",
                        flush=True,
                    )
                record = {
                    "scenario": suites[0] if len(suites) == 1 else list(suites),
                    "episodes": int(eval_episodes),
                    "suite_seed": int(eval_seed),
                    "lyapunov": {k: reference[k] for k in ("success_rate", "violation_rate")},
                    "best": best,
                    "evaluations": self.evaluations,
                }
                (out / "evaluations.json").write_text(json.dumps(record, indent=2) + "\n")
                info["validation"] = {k: v for k, v in record.items() if k != "evaluations"}
                return True

        callbacks.append(ValidationCallback())
    if time_limit_s > 0:

        class WallTimeLimit(BaseCallback):
            """Stop ``learn`` once ``time_limit_s`` seconds of wall time have passed."""

            def _on_step(self) -> bool:
                if time.time() - t_start < time_limit_s:
                    return True
                info["stopped_by"] = f"time limit {time_limit_s:g} s"
                return False

        callbacks.append(WallTimeLimit())
    return callbacks


def parse_policy_kwargs(text: str | dict | None) -> dict[str, Any]:
    """The ``policy_kwargs`` of a hyperparameter entry: a dict, or its Python expression.

    :param text: the YAML value (a trusted expression of the package's own files), a dict or None.
    """
    if text is None:
        return {}
    if isinstance(text, dict):
        return dict(text)
    import torch

    return eval(text, {"dict": dict, "nn": torch.nn})  # zoo style: a trusted expression of our YAML


def train(
    algo: str = "ppo",
    env_id: str = "MMParkingRandom-v0",
    residual: bool = True,
    safety_filter: bool = False,
    seed: int = 0,
    total_timesteps: int | None = None,
    n_envs: int | None = None,
    out: str | Path = "runs/train",
    resume: str | Path | None = None,
    checkpoint_every: int = 100_000,
    progress_bar: bool = True,
    torch_threads: int = 1,
    env_overrides: dict[str, Any] | None = None,
    verbose: int = 1,
    eval_every: int | None = None,
    eval_episodes: int | None = None,
    eval_seed: int = 1,
    time_limit_s: float | None = None,
    hyperparams: dict[str, Any] | None = None,
) -> Path:
    """Train and save a model; returns the path of ``OUT/model.zip``.

    :param algo: ``"ppo"`` or ``"sac"``.
    :param env_id: ``"MMParkingRandom-v0"``, ``"MMParking-v0"`` or ``"mm_parking_v0"``
        (multi-agent ``ParallelEnv``, one shared policy).
    :param residual: residual mode (u = u_LbCS + scale a) instead of raw accelerations.
    :param safety_filter: pass the residual through the Lyapunov safety filter.
    :param seed: seed of the model and of the env resets.
    :param total_timesteps: env steps (agent steps for the multi-agent env); default
        from the YAML file.
    :param n_envs: env copies; default from the YAML file.
    :param out: output directory.
    :param resume: a checkpoint ``.zip`` to continue training from.
    :param checkpoint_every: save a checkpoint every this many env steps (0: never).
    :param progress_bar: show SB3's progress bar (tqdm + rich).
    :param torch_threads: ``torch.set_num_threads`` (1 is fastest on 2 shared cores).
    :param env_overrides: extra env keyword arguments (override the YAML's ``env_kwargs``).
    :param verbose: SB3 verbosity.
    :param eval_every: validate every this many env steps and keep ``OUT/best_model.zip``
        (0: never); default from the YAML file (``eval_every``, else 0).
    :param eval_episodes: validation starts; default from the YAML file, else 100.
    :param eval_seed: suite seed of the validation starts (the benchmark's is 0).
    :param time_limit_s: stop after this many seconds of wall time (0: no limit);
        default from the YAML file (``time_limit_s``, else 0).
    :param hyperparams: overrides of the resolved YAML entry (``--hyperparams``, a
        sweep's grid point), merged by :func:`merge_hyperparams`.
    """
    t_start = time.time()  # the time limit counts from here: setup and validation included
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    for name, flag, v, low in (
        ("total_timesteps", "--total-timesteps", total_timesteps, 1),
        ("n_envs", "--n-envs", n_envs, 1),
        ("torch_threads", "--torch-threads", torch_threads, 1),
        ("checkpoint_every", "--checkpoint-every", checkpoint_every, 0),
    ):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
            raise ValueError(f"{name} ({flag}) must be an integer >= {low}, got {v!r}")
    if resume is not None and not Path(resume).is_file():
        raise ValueError(f"resume (--resume): no such checkpoint file {str(resume)!r}")
    for module in ("torch", "stable_baselines3", "yaml"):
        require(module, "rl", "training")
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor  # noqa: F401  (SB3 is importable)

    from mm_envs.rl.sb3 import make_vec_env

    torch.set_num_threads(int(torch_threads))
    hp = merge_hyperparams(resolve_hyperparams(algo, env_id, residual), hyperparams, f"{algo}.yml {env_id}")
    n_envs = int(hp.get("n_envs", 8) if n_envs is None else n_envs)
    total = int(hp.get("n_timesteps", 100_000) if total_timesteps is None else total_timesteps)
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs["action_mode"] = "residual" if residual else "acceleration"
    if safety_filter:
        if not residual:
            raise ValueError("--safety-filter needs --residual")
        env_kwargs["safety_filter"] = True
    env_kwargs.update(env_overrides or {})
    algo_kwargs = {k: v for k, v in hp.items() if k not in _ENV_SETTINGS}
    eval_every, eval_episodes, time_limit_s = run_limits(hp, eval_every, eval_episodes, time_limit_s)
    scenario = env_kwargs.get("scenario")
    if isinstance(scenario, str) and "," in scenario:  # --scenario a,b,c: a mix (mm_parking_v0)
        scenario = env_kwargs["scenario"] = [x.strip() for x in scenario.split(",")]
    if isinstance(scenario, (list, tuple)):
        if env_id != "mm_parking_v0":
            raise ValueError(f"scenario: a list of scenarios ({list(scenario)}) needs --env mm_parking_v0")
        eval_scenarios = [str(x) for x in scenario]
    else:
        eval_scenarios = [str(scenario or _EVAL_SCENARIO.get(env_id, "random1"))]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, **env_kwargs)
    try:
        import tensorboard  # noqa: F401

        tb: str | None = str(out / "tb")
    except ImportError:
        tb = None
    cls = {"ppo": PPO, "sac": SAC}[algo]
    if resume is not None:
        try:
            model = cls.load(str(resume), env=venv, tensorboard_log=tb, device="cpu")
        except Exception as exc:  # a zip of another algorithm or no SB3 checkpoint at all
            raise ValueError(
                f"resume (--resume): {str(resume)!r} is not a {algo.upper()} checkpoint for this env "
                f"({type(exc).__name__}: {exc})"
            ) from None
        reset_num_timesteps = False
    else:
        model = cls(
            hp.get("policy", "MlpPolicy"),
            venv,
            seed=seed,
            verbose=verbose,
            tensorboard_log=tb,
            device="cpu",
            policy_kwargs=parse_policy_kwargs(hp.get("policy_kwargs")),
            **algo_kwargs,
        )
        reset_num_timesteps = True
    callbacks = []
    if checkpoint_every > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, checkpoint_every // venv.num_envs),
                save_path=str(out / "checkpoints"),
                name_prefix=algo,
            )
        )
    info: dict[str, Any] = {
        "command": reproduce_command(
            algo,
            env_id,
            residual,
            safety_filter,
            seed,
            total,
            n_envs,
            out,
            resume,
            checkpoint_every,
            torch_threads,
            env_overrides,
            eval_every,
            eval_episodes,
            eval_seed,
            time_limit_s,
            hyperparams,
        ),
        "argv": sys.argv,
        "algo": algo,
        "env_id": env_id,
        "residual": residual,
        "safety_filter": safety_filter,
        "seed": seed,
        "n_envs": n_envs,
        "slots": venv.num_envs,
        "env_kwargs": env_kwargs,
        "hyperparams": {k: v for k, v in hp.items() if k != "env_kwargs"},
        "hyperparam_overrides": hyperparams or {},
        "torch_threads": torch_threads,
        "eval_every": eval_every,
        "time_limit_s": time_limit_s,
        "status": "running",
    }
    # written now too, so that the periodic checkpoints of an unfinished run carry their settings
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    # and inside every saved zip (checkpoints, best_model, model): what its actions mean
    model.mm_envs_meta = checkpoint_metadata(info)
    callbacks += _make_callbacks(
        out, info, eval_every, eval_episodes, eval_seed, eval_scenarios, time_limit_s, t_start, verbose
    )
    t0 = time.time()
    steps0 = model.num_timesteps
    model.learn(
        total_timesteps=total,
        callback=callbacks,
        progress_bar=progress_bar,
        reset_num_timesteps=reset_num_timesteps,
        tb_log_name=algo,
    )
    wall = time.time() - t0
    info.setdefault("stopped_by", "total timesteps")
    path = out / "model.zip"
    model.save(str(path))
    info.update(
        status="done",
        total_timesteps=model.num_timesteps,
        wall_time_s=round(wall, 1),
        total_wall_time_s=round(time.time() - t_start, 1),
        env_steps_per_s=round((model.num_timesteps - steps0) / max(wall, 1e-9), 1),
    )
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    venv.close()
    return path


def reproduce_command(
    algo: str,
    env_id: str,
    residual: bool,
    safety_filter: bool,
    seed: int,
    total_timesteps: int,
    n_envs: int,
    out: str | Path,
    resume: str | Path | None,
    checkpoint_every: int,
    torch_threads: int,
    env_overrides: dict[str, Any] | None,
    eval_every: int = 0,
    eval_episodes: int = 100,
    eval_seed: int = 1,
    time_limit_s: float = 0.0,
    hyperparams: dict[str, Any] | None = None,
) -> str:
    """The ``python -m baselines.train`` command line (same flags as ``mm-envs train``) that
    repeats a :func:`train` call; every resolved default is spelled out, so the line does
    not depend on the YAML file staying the same. Env overrides other than ``scenario``
    have no flag and are marked as such.
    """
    parts = ["python", "-m", "baselines.train", "--algo", algo, "--env", env_id]
    parts.append("--residual" if residual else "--no-residual")
    if safety_filter:
        parts.append("--safety-filter")
    parts += ["--seed", str(seed), "--total-timesteps", str(total_timesteps), "--n-envs", str(n_envs)]
    parts += ["--checkpoint-every", str(checkpoint_every), "--torch-threads", str(torch_threads), "--out", str(out)]
    parts += ["--eval-every", str(eval_every)]
    if eval_every > 0:
        parts += ["--eval-episodes", str(eval_episodes), "--eval-seed", str(eval_seed)]
    parts += ["--time-limit", f"{time_limit_s:g}"]
    extra = dict(env_overrides or {})
    if extra.get("scenario") is not None:
        sc = extra.pop("scenario")
        parts += ["--scenario", ",".join(map(str, sc)) if isinstance(sc, (list, tuple)) else str(sc)]
    if resume is not None:
        parts += ["--resume", str(resume)]
    if hyperparams:
        parts += ["--hyperparams", *hyperparams_flags(hyperparams)]
    line = " ".join(shlex.quote(a) for a in parts)
    return line + (f"  # plus env overrides without a flag: {extra}" if extra else "")


_CONFIG_FIELDS = {f.name for f in dataclasses.fields(EnvConfig)}


def run_limits(
    hp: dict[str, Any], eval_every: int | None, eval_episodes: int | None, time_limit_s: float | None
) -> tuple[int, int, float]:
    """``(eval_every, eval_episodes, time_limit_s)`` of a run (either backend): the flags,
    else the YAML entry's keys (else 0, 100 and 0), validated.

    :param hp: the run's hyperparameters.
    :param eval_every: ``--eval-every`` (None: the YAML's).
    :param eval_episodes: ``--eval-episodes`` (None: the YAML's).
    :param time_limit_s: ``--time-limit`` (None: the YAML's).
    """
    eval_every = int(hp.get("eval_every", 0) if eval_every is None else eval_every)
    eval_episodes = int(hp.get("eval_episodes", 100) if eval_episodes is None else eval_episodes)
    time_limit_s = float(hp.get("time_limit_s", 0) if time_limit_s is None else time_limit_s)
    if eval_every < 0 or eval_episodes < 1 or time_limit_s < 0:
        raise ValueError(
            f"need eval_every >= 0, eval_episodes >= 1, time_limit_s >= 0; got eval_every={eval_every}, "
            f"eval_episodes={eval_episodes}, time_limit_s={time_limit_s}"
        )
    return eval_every, eval_episodes, time_limit_s


def meaning_kwargs(config: EnvConfig) -> dict[str, Any]:
    """The options of ``config`` that change what an action means
    (:data:`baselines.policies.MEANING_KWARGS`), each spelled out as resolved (so that a
    later default cannot change it), ``action_scale`` as a list (JSON).

    :param config: the run's env configuration.
    """
    resolved = {k: getattr(config, k) for k in MEANING_KWARGS}
    resolved["action_scale"] = list(resolved["action_scale"])
    return resolved


def checkpoint_metadata(info: dict[str, Any]) -> dict[str, Any]:
    """The part of a run's ``train_info.json`` that a checkpoint carries inside its zip (as
    the model attribute ``mm_envs_meta``): the algorithm, residual or not, and the env
    options that change what an action means (:data:`baselines.policies.MEANING_KWARGS`).

    :param info: the run's ``train_info.json`` contents.
    """
    env_kwargs = info.get("env_kwargs") or {}
    # (the scenario does not change what an action means, and a mix is a list)
    cfg = EnvConfig(**{k: v for k, v in env_kwargs.items() if k in _CONFIG_FIELDS and k != "scenario"})
    resolved = meaning_kwargs(cfg)
    return {
        "algo": info.get("algo"),
        "env_id": info.get("env_id"),
        "residual": info.get("residual"),
        "env_kwargs": resolved,
    }


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command-line flags of :func:`train` (shared with ``mm-envs train``).

    :param p: the parser to add them to.
    """
    p.add_argument(
        "--backend",
        choices=tuple(_BACKEND_ALGOS),
        default="sb3",
        help="sb3 (default: PPO or SAC, one shared policy for the multi-agent env), benchmarl "
        "(MASAC or MAPPO with a centralised critic, baselines/train_benchmarl.py) or rllib (PPO, APPO or SAC, "
        "one shared module, on Ray: baselines/train_rllib.py)",
    )
    p.add_argument(
        "--algo",
        choices=tuple(dict.fromkeys(ALGOS + BENCHMARL_ALGOS + RLLIB_ALGOS)),
        default=None,
        help="ppo or sac (sb3; default ppo), masac or mappo (benchmarl; default masac), ppo, appo or sac "
        "(rllib; default ppo)",
    )
    p.add_argument(
        "--env",
        default=None,
        help="MMParkingRandom-v0 (default of sb3), MMParking-v0, or mm_parking_v0 (multi-agent, shared policy; "
        "the only env of benchmarl and rllib)",
    )
    p.add_argument(
        "--residual",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="residual on the Lyapunov controller (default) or raw accelerations (--no-residual)",
    )
    p.add_argument("--safety-filter", action="store_true", help="Lyapunov safety filter on the residual")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--total-timesteps", type=int, default=None, help="env steps (default: the YAML's n_timesteps)")
    p.add_argument("--n-envs", type=int, default=None, help="env copies (default: the YAML's n_envs)")
    p.add_argument("--out", default="runs/train", help="output directory (default runs/train)")
    p.add_argument(
        "--resume",
        default=None,
        metavar="CHECKPOINT",
        help="continue from a checkpoint (sb3: a .zip; rllib: an algorithm checkpoint directory, OUT/checkpoint)",
    )
    p.add_argument("--checkpoint-every", type=int, default=100_000, help="env steps between checkpoints (0: none)")
    p.add_argument(
        "--scenario",
        default=None,
        help="override the env's scenario (e.g. random2 for mm_parking_v0; a comma-separated list trains one "
        "shared policy on a mix: random1,random2,random4)",
    )
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="validate every N env steps and keep OUT/best_model.zip (0: never; default: the YAML's eval_every, else 0)",
    )
    p.add_argument("--eval-episodes", type=int, default=None, help="validation starts (default: the YAML's, else 100)")
    p.add_argument(
        "--eval-seed", type=int, default=1, help="suite seed of the validation starts (default 1; the benchmark's is 0)"
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop after this much wall time (0: none; default: the YAML's time_limit_s, else 0)",
    )
    p.add_argument(
        "--hyperparams",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="override entries of the YAML file: a YAML value each, dotted keys for nested ones "
        "(sb3: learning_rate=1e-4; rllib: training.lr=1e-4 model.fcnet_hiddens=[64,64])",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    ray = p.add_argument_group("rllib backend (Ray)")
    ray.add_argument(
        "--num-env-runners",
        type=int,
        default=None,
        help="RLlib env runners, one CPU each (0: sample in this process; default: the YAML's)",
    )
    ray.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: start a local Ray instance)",
    )


def run(args: argparse.Namespace) -> int:
    """Run :func:`train` from parsed arguments (see :func:`add_arguments`).

    :param args: the parsed flags.
    """
    algo = args.algo or {"sb3": "ppo", "benchmarl": "masac", "rllib": "ppo"}[args.backend]
    if algo not in _BACKEND_ALGOS[args.backend]:
        others = [b for b, algos in _BACKEND_ALGOS.items() if algo in algos]
        raise ValueError(
            f"--algo {algo} needs --backend {' or '.join(others)} (the {args.backend} backend runs "
            f"{', '.join(_BACKEND_ALGOS[args.backend])})"
        )
    if args.backend != "rllib":
        given = [
            f for f, v in (("--num-env-runners", args.num_env_runners), ("--address", args.address)) if v is not None
        ]
        if given:
            raise ValueError(f"{', '.join(given)}: taken by --backend rllib only")
    if args.backend == "benchmarl":
        return _run_benchmarl(args, algo)
    if args.backend == "rllib":
        return _run_rllib(args, algo)
    path = train(
        algo=algo,
        env_id=args.env or "MMParkingRandom-v0",
        residual=args.residual,
        safety_filter=args.safety_filter,
        seed=args.seed,
        total_timesteps=args.total_timesteps,
        n_envs=args.n_envs,
        out=args.out,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        progress_bar=not args.no_progress,
        torch_threads=args.torch_threads,
        env_overrides={"scenario": args.scenario} if args.scenario else None,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        eval_seed=args.eval_seed,
        time_limit_s=args.time_limit,
        hyperparams=parse_hyperparams(args.hyperparams),
    )
    print(f"saved {path}")
    return 0


def _run_benchmarl(args: argparse.Namespace, algo: str) -> int:
    """:func:`baselines.train_benchmarl.train_benchmarl` from parsed arguments; the flags it
    has no use for are refused rather than ignored."""
    refuse_unused(
        "benchmarl",
        (
            ("--no-residual", args.residual, True),
            ("--safety-filter", args.safety_filter, False),
            ("--n-envs", args.n_envs, None),
            ("--resume", args.resume, None),
            ("--hyperparams", args.hyperparams, None),
            ("--env", args.env in (None, "mm_parking_v0"), True),
        ),
        f"its task, envs and residual mode come from baselines/hyperparams/{algo}.yml",
    )
    # imported here: the benchmarl backend needs the marl extra, the sb3 one does not
    path = importlib.import_module("baselines.train_benchmarl").train_benchmarl(
        algo=algo,
        scenario=args.scenario or "random2",
        seed=args.seed,
        out=args.out,
        time_limit_s=args.time_limit,
        max_frames=args.total_timesteps,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        eval_seed=args.eval_seed,
        torch_threads=args.torch_threads,
    )
    print(f"saved {path}")
    return 0


def _run_rllib(args: argparse.Namespace, algo: str) -> int:
    """:func:`baselines.train_rllib.train_rllib` from parsed arguments; the flags it has no
    use for are refused rather than ignored."""
    refuse_unused(
        "rllib",
        (
            ("--no-residual", args.residual, True),
            ("--safety-filter", args.safety_filter, False),
            ("--torch-threads", args.torch_threads, 1),
            ("--env " + str(args.env), args.env in (None, "mm_parking_v0"), True),
        ),
        f"it trains mm_parking_v0; residual mode and the env options come from baselines/hyperparams/rllib_{algo}.yml",
    )
    # imported here: the rllib backend needs the ray extra, the sb3 one does not
    path = importlib.import_module("baselines.train_rllib").train_rllib(
        algo=algo,
        scenario=args.scenario,
        seed=args.seed,
        out=args.out,
        address=args.address,
        num_env_runners=args.num_env_runners,
        n_envs=args.n_envs,
        total_timesteps=args.total_timesteps,
        time_limit_s=args.time_limit,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        eval_seed=args.eval_seed,
        hyperparams=parse_hyperparams(args.hyperparams),
    )
    print(f"saved {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m baselines.train``.

    :param argv: the arguments (default ``sys.argv[1:]``).
    """
    p = argparse.ArgumentParser(prog="python -m baselines.train", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
