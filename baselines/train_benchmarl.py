"""Train a centralised-critic MARL policy with BenchMARL (also ``mm-envs train --backend benchmarl``).

    python -m baselines.train --backend benchmarl --algo masac --scenario random2 --seed 0 --out runs/masac

One BenchMARL experiment on the task :class:`mm_envs.benchmarl.MMParkingTask` of the
scenario (the native batched TorchRL env): one actor shared by every robot (parameter
sharing) and a critic that sees the centralised ``state`` (every agent's observation):
MASAC's Q(state, every action), MAPPO's V(state). Hyperparameters come from
``baselines/hyperparams/{masac,mappo}.yml``, keyed by scenario:

* ``task``: :class:`~mm_envs.envs.config.EnvConfig` keywords of the task;
* ``experiment``: fields of BenchMARL's ``ExperimentConfig`` over its YAML defaults;
* ``algorithm``: fields of ``MasacConfig`` / ``MappoConfig`` over theirs;
* ``model``: fields of ``MlpConfig`` (actor and critic) over its defaults;
* ``time_limit_s``, ``eval_every`` (frames: steps of one env), ``eval_episodes``.

Validation and model selection are those of :mod:`baselines.train`: every ``eval_every``
frames the actor runs deterministically from ``eval_episodes`` starts of suite seed
``eval_seed`` (default 1; the benchmark's held-out suite is seed 0), scored by
:func:`baselines.benchmark.evaluate`; ``OUT/best_policy.pt`` is the evaluated actor with the
highest success rate among those with no more violations than the Lyapunov controller
(:func:`baselines.benchmark.select_best`), ``OUT/evaluations.json`` lists every evaluation,
``OUT/checkpoints/policy_<frames>.pt`` keeps each evaluated actor and ``OUT/policy.pt``
the last one. A ``.pt`` file is a policy that ``mm-envs benchmark`` and ``mm-envs render``
take (:class:`baselines.policies.TorchRLPolicy`). BenchMARL's own logs (CSV) go to
``OUT/benchmarl/``; ``OUT/train_info.json`` records the command and the figures.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from baselines.benchmark import evaluate, select_best, suite_starts
from baselines.policies import LyapunovPolicy, TorchRLPolicy, save_torchrl_policy
from baselines.train import BENCHMARL_ALGOS, load_entry, meaning_kwargs, run_limits
from mm_envs.core._extras import require
from mm_envs.envs.config import EnvConfig
from mm_envs.scenario import read_scenario

torch = require("torch", "marl", "training with BenchMARL")
_algorithms = require("benchmarl.algorithms", "marl", "training with BenchMARL")
_callback = require("benchmarl.experiment.callback", "marl", "training with BenchMARL")
_experiment = require("benchmarl.experiment", "marl", "training with BenchMARL")
_mlp = require("benchmarl.models.mlp", "marl", "training with BenchMARL")
_tasks = require("mm_envs.benchmarl", "marl", "training with BenchMARL")

__all__ = ["ValidationCallback", "load_hyperparams", "reproduce_command", "train_benchmarl"]

ALGOS = BENCHMARL_ALGOS
_SETTINGS = ("task", "experiment", "algorithm", "model", "time_limit_s", "eval_every", "eval_episodes")


class _TimeUp(Exception):
    """Raised by the validation callback once the wall-time limit has passed."""


def load_hyperparams(algo: str, scenario: str) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``scenario`` from ``hyperparams/<algo>.yml``.

    :param algo: ``"masac"`` or ``"mappo"``.
    :param scenario: a key of the YAML file (a bundled scenario name).
    """
    return load_entry(f"{algo}.yml", scenario, _SETTINGS, "scenario (--scenario)")


def reproduce_command(
    algo: str, scenario: str, seed: int, out: str | Path, time_limit_s: float, max_frames: int | None
) -> str:
    """The ``python -m baselines.train`` command line that repeats a :func:`train_benchmarl` call."""
    parts = ["python", "-m", "baselines.train", "--backend", "benchmarl", "--algo", algo, "--scenario", scenario]
    parts += ["--seed", str(seed), "--out", str(out), "--time-limit", f"{time_limit_s:g}"]
    if max_frames is not None:
        parts += ["--total-timesteps", str(max_frames)]
    return " ".join(shlex.quote(a) for a in parts)


def _replace(config: Any, overrides: dict[str, Any], what: str) -> Any:
    """``dataclasses.replace`` with an error naming an unknown field."""
    known = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"{what}: unknown field(s) {unknown}")
    return dataclasses.replace(config, **overrides)


def train_benchmarl(
    algo: str = "masac",
    scenario: str = "random2",
    seed: int = 0,
    out: str | Path = "runs/benchmarl",
    time_limit_s: float | None = None,
    max_frames: int | None = None,
    eval_every: int | None = None,
    eval_episodes: int | None = None,
    eval_seed: int = 1,
    torch_threads: int = 1,
    verbose: int = 1,
) -> Path:
    """Train with BenchMARL and keep the best validated actor; returns ``OUT/policy.pt``.

    :param algo: ``"masac"`` or ``"mappo"``.
    :param scenario: the task's scenario, a key of the YAML file (``random2``, ``random4``).
    :param seed: the experiment's seed.
    :param out: output directory.
    :param time_limit_s: stop after this many seconds of wall time (setup and validation
        included; 0: none); default from the YAML file.
    :param max_frames: stop after this many frames (steps of one env); default: the
        YAML's ``experiment.max_n_frames``.
    :param eval_every: validate every this many frames (0: never); default from the YAML.
    :param eval_episodes: validation starts; default from the YAML, else 100.
    :param eval_seed: suite seed of the validation starts (the benchmark's is 0).
    :param torch_threads: ``torch.set_num_threads``.
    :param verbose: print each validation.
    """
    t_start = time.time()
    if algo not in ALGOS:
        raise ValueError(f"algo (--algo) must be one of {ALGOS} with --backend benchmarl, got {algo!r}")
    torch.set_num_threads(int(torch_threads))
    hp = load_hyperparams(algo, scenario)
    eval_every, eval_episodes, time_limit_s = run_limits(hp, eval_every, eval_episodes, time_limit_s)
    task_kwargs = dict(hp.get("task") or {})
    task_kwargs["scenario"] = scenario
    try:
        member = _tasks.MMParkingTask[scenario.upper()]
    except KeyError:
        raise ValueError(
            f"scenario (--scenario): no BenchMARL task {scenario.upper()!r}; known: {[t.name for t in _tasks.MMParkingTask]}"
        ) from None
    task = member.get_task(task_kwargs)
    out = Path(out)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)

    exp_over = dict(hp.get("experiment") or {})
    if max_frames is not None:
        exp_over["max_n_frames"] = int(max_frames)
    exp_over.update(
        loggers=["csv"],  # no network service
        save_folder=str(out / "benchmarl"),
        evaluation=False,  # validation below, on the benchmark's own starts
        render=False,
        checkpoint_interval=0,
    )
    (out / "benchmarl").mkdir(exist_ok=True)
    exp_config = _replace(_experiment.ExperimentConfig.get_from_yaml(), exp_over, f"{algo}.yml {scenario}: experiment")
    algo_cls = {"masac": _algorithms.MasacConfig, "mappo": _algorithms.MappoConfig}[algo]
    algo_config = _replace(algo_cls.get_from_yaml(), dict(hp.get("algorithm") or {}), f"{algo}.yml: algorithm")
    model_over = dict(hp.get("model") or {})
    for key in ("activation_class", "layer_class"):
        if isinstance(model_over.get(key), str):  # "torch.nn.ReLU" in the YAML
            model_over[key] = getattr(torch.nn, model_over[key].rsplit(".", 1)[-1])
    model_config = _replace(_mlp.MlpConfig.get_from_yaml(), model_over, f"{algo}.yml: model")

    config = EnvConfig.from_kwargs(f"{algo}.yml {scenario}: task", **task_kwargs)
    meta = {
        "algo": algo,
        "backend": "benchmarl",
        "env_id": "mm_parking_v0",
        "residual": config.action_mode == "residual",
        "env_kwargs": meaning_kwargs(config),
    }
    info: dict[str, Any] = {
        "command": reproduce_command(algo, scenario, seed, out, time_limit_s, max_frames),
        "argv": sys.argv,
        "backend": "benchmarl",
        "algo": algo,
        "scenario": scenario,
        "seed": seed,
        "task": task_kwargs,
        "experiment": {k: v for k, v in exp_over.items()},
        "algorithm": dict(hp.get("algorithm") or {}),
        "model": dict(hp.get("model") or {}),
        "eval_every": eval_every,
        "time_limit_s": time_limit_s,
        "status": "running",
        **{k: meta[k] for k in ("residual", "env_kwargs")},
    }
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")

    n_agents = read_scenario(scenario).n_robots

    validation = ValidationCallback(
        out, info, meta, scenario, n_agents, eval_every, eval_episodes, eval_seed, t_start, time_limit_s, verbose
    )
    experiment = _Experiment(
        task=task,
        algorithm_config=algo_config,
        model_config=model_config,
        critic_model_config=model_config,
        seed=seed,
        config=exp_config,
        callbacks=[validation],
    )
    t0 = time.time()
    experiment.run()
    wall = time.time() - t0
    info.update(validation.info)
    info.setdefault("stopped_by", "max frames")
    path = out / "policy.pt"
    save_torchrl_policy(path, experiment.policy, n_agents, meta)
    frames = int(experiment.total_frames)
    info.update(
        status="done",
        total_frames=frames,
        total_timesteps=frames * n_agents,
        wall_time_s=round(wall, 1),
        total_wall_time_s=round(time.time() - t_start, 1),
        frames_per_s=round(frames / max(wall, 1e-9), 1),
    )
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    return path


class ValidationCallback(_callback.Callback):
    """Every ``eval_every`` frames: validate the actor on the benchmark's starts of suite
    seed ``eval_seed``, keep the best one (``best_policy.pt``); stop at the time limit.

    :param out: the run's directory.
    :param info: the run's ``train_info.json`` contents (``validation`` and
        ``stopped_by`` are added to a copy, :attr:`info`).
    :param meta: the policy files' training metadata.
    :param scenario: the validation scenario (the task's).
    :param n_agents: the task's agent count.
    :param eval_every: frames between validations (0: never).
    :param eval_episodes: validation starts.
    :param eval_seed: their suite seed.
    :param t_start: the run's start (``time.time()``).
    :param time_limit_s: the wall-time limit (0: none).
    :param verbose: print each validation.
    """

    def __init__(
        self,
        out: Path,
        info: dict[str, Any],
        meta: dict[str, Any],
        scenario: str,
        n_agents: int,
        eval_every: int,
        eval_episodes: int,
        eval_seed: int,
        t_start: float,
        time_limit_s: float,
        verbose: int,
    ) -> None:
        super().__init__()
        self.out, self.info, self.meta = Path(out), {}, dict(meta)
        self.scenario, self.n_agents = scenario, int(n_agents)
        self.eval_every, self.eval_episodes, self.eval_seed = int(eval_every), int(eval_episodes), int(eval_seed)
        self.t_start, self.time_limit_s, self.verbose = float(t_start), float(time_limit_s), int(verbose)
        self.evaluations: list[dict[str, Any]] = []
        self.next_at = self.eval_every
        self._last: float | None = None  # time of the previous batch
        if self.eval_every > 0:
            self.starts = suite_starts(scenario, self.eval_episodes, self.eval_seed)
            self.reference = evaluate(LyapunovPolicy(), scenario, self.starts)[0]

    def __getstate__(self) -> dict[str, Any]:
        # BenchMARL pickles its callbacks with the experiment's config: not the experiment
        return {k: v for k, v in self.__dict__.items() if k != "experiment"}

    def on_batch_collected(self, batch: Any) -> None:
        frames = int(self.experiment.total_frames)
        if self.eval_every > 0 and frames >= self.next_at:
            self.next_at += self.eval_every
            self._validate(frames)
        now = time.time()
        # stop before an iteration that would end past the limit (the last one's duration ahead)
        ahead = now - self._last if self._last is not None else 0.0
        self._last = now
        if self.time_limit_s > 0 and now + ahead - self.t_start >= self.time_limit_s:
            self.info["stopped_by"] = f"time limit {self.time_limit_s:g} s"
            raise _TimeUp

    def _validate(self, frames: int) -> None:
        path = self.out / "checkpoints" / f"policy_{frames}.pt"
        save_torchrl_policy(path, self.experiment.policy, self.n_agents, self.meta)
        m, _ = evaluate(TorchRLPolicy(path), self.scenario, self.starts)
        ev = {
            "frames": frames,
            "timesteps": frames * self.n_agents,  # agent steps, as SB3 counts them
            "wall_time_s": round(time.time() - self.t_start, 1),
            "success_rate": m["success_rate"],
            "violation_rate": m["violation_rate"],
            "robots_parked": m["robots_parked"],
        }
        self.evaluations.append(ev)
        best = select_best(self.evaluations, self.reference["violation_rate"])
        if best is ev:
            save_torchrl_policy(self.out / "best_policy.pt", self.experiment.policy, self.n_agents, self.meta)
        if self.verbose:
            print(
                f"eval at {frames} frames: success {ev['success_rate']:.2f}, violations "
                f"{ev['violation_rate']:.2f}, robots {ev['robots_parked']:.2f} "
                f"(best {best['success_rate'] if best else None})",
                flush=True,
            )
        record = {
            "scenario": self.scenario,
            "episodes": self.eval_episodes,
            "suite_seed": self.eval_seed,
            "lyapunov": {k: self.reference[k] for k in ("success_rate", "violation_rate", "robots_parked")},
            "best": best,
            "evaluations": self.evaluations,
        }
        (self.out / "evaluations.json").write_text(json.dumps(record, indent=2) + "\n")
        self.info["validation"] = {k: v for k, v in record.items() if k != "evaluations"}


class _Experiment(_experiment.Experiment):
    """BenchMARL's experiment, ended cleanly at the wall-time limit."""

    def run(self) -> None:
        try:
            super().run()
        except _TimeUp:
            pass  # Experiment.run has closed the collector and the loggers
