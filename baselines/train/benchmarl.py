"""The ``benchmarl`` backend: MASAC or MAPPO with a centralised critic (the ``marl`` extra).

    mm-envs train --backend benchmarl --algo masac --scenario random2 --seed 0 --out runs/masac

One BenchMARL experiment on the task :class:`mm_envs.rl.benchmarl.MMParkingTask` of the scenario
(the native batched TorchRL env): one actor shared by every robot (parameter sharing) and a
critic that sees the centralised ``state`` (every agent's observation): MASAC's Q(state, every
action), MAPPO's V(state). MAPPO is :class:`mm_envs.rl.benchmarl.MaskedMappo` (dead agents out
of every loss term; docs/environments.md, Dead slots). Hyperparameters come from ``baselines/hyperparams/{masac,mappo}.yml``,
keyed by scenario:

* ``task``: :class:`~mm_envs.envs.config.EnvConfig` keywords of the task;
* ``experiment``: fields of BenchMARL's ``ExperimentConfig`` over its YAML defaults;
* ``algorithm``: fields of ``MasacConfig`` / ``MappoConfig`` (``MaskedMappoConfig``) over theirs;
* ``model``: fields of ``MlpConfig`` (actor and critic) over its defaults;
* ``time_limit_s``, ``eval_every`` (frames: steps of one env), ``eval_episodes``.

``--total-timesteps`` counts frames (``experiment.max_n_frames``); ``--hyperparams`` overrides
entries (``experiment.lr=1e-4``). Validation (:class:`~baselines.train.common.Validator`) every
``eval.every`` frames keeps ``OUT/best_policy.pt``, and ``OUT/checkpoints/policy_<frames>.pt``
each evaluated actor; ``OUT/policy.pt`` is the last one. A ``.pt`` file is a policy that
``mm-envs benchmark`` and ``mm-envs render`` take (:class:`baselines.policies.TorchRLPolicy`).
BenchMARL's own logs (CSV) go to ``OUT/benchmarl/``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

from baselines.policies import TorchRLPolicy, save_torchrl_policy
from baselines.train.common import (
    Backend,
    RunInfo,
    TimeBudget,
    Validator,
    activation,
    check_settings,
    checkpoint_metadata,
    load_entry,
    resolve_limits,
    resolve_shaping_gamma,
    scenario_robots,
)
from baselines.train.spec import DEFAULT_ENV, RunSpec, merge_hyperparams
from mm_envs.core._extras import require

torch = require("torch", "marl", "training with BenchMARL")
_algorithms = require("benchmarl.algorithms", "marl", "training with BenchMARL")
_callback = require("benchmarl.experiment.callback", "marl", "training with BenchMARL")
_experiment = require("benchmarl.experiment", "marl", "training with BenchMARL")
_mlp = require("benchmarl.models.mlp", "marl", "training with BenchMARL")
_tasks = require("mm_envs.rl.benchmarl", "marl", "training with BenchMARL")
_utils = require("benchmarl.utils", "marl", "training with BenchMARL")

__all__ = ["BenchmarlBackend", "ValidationCallback"]

_SETTINGS = ("task", "experiment", "algorithm", "model", "time_limit_s", "eval_every", "eval_episodes")
# MAPPO: the task's masked MAPPO, every loss term a mean over live agents (BenchMARL's own
# averages its critic and entropy terms over dead agents too)
_ALGO_CONFIGS = {"masac": _algorithms.MasacConfig, "mappo": _tasks.MaskedMappoConfig}


class _TimeUp(Exception):
    """Raised by the validation callback once the wall-time limit is reached."""


class BenchmarlBackend(Backend):
    """MASAC or MAPPO of BenchMARL (``--backend benchmarl``)."""

    name = "benchmarl"
    artifacts = ("best_policy.pt", "policy.pt")
    settings_from = "its task, envs and residual mode come from baselines/hyperparams/<algo>.yml"

    def accepts(self, spec: RunSpec) -> None:
        """See :meth:`Backend.accepts`; the env is the multi-agent one only."""
        super().accepts(spec)
        if spec.env not in (None, DEFAULT_ENV[self.name]):
            raise ValueError(f"--env {spec.env}: not taken by --backend benchmarl (its task is mm_parking_v1)")

    def train(self, spec: RunSpec) -> Path:
        """Train with BenchMARL and keep the best validated actor; returns ``OUT/policy.pt``.

        :param spec: the run.
        """
        t_start = time.time()
        self.accepts(spec)
        algo, scenario = spec.resolved_algo(), spec.scenario or "random2"
        torch.set_num_threads(spec.torch_threads)
        hp = load_entry(f"{algo}.yml", scenario, "scenario (--scenario)", _SETTINGS)
        hp = merge_hyperparams(hp, spec.hyperparams, f"{algo}.yml {scenario}")
        check_settings(hp, _SETTINGS, f"hyperparams of {algo}.yml")
        frames = spec.total_steps or int((hp.get("experiment") or {}).get("max_n_frames", 0)) or None
        spec = resolve_limits(spec, hp).replace(algo=algo, scenario=scenario, total_steps=frames)
        out = Path(spec.out)
        (out / "checkpoints").mkdir(parents=True, exist_ok=True)
        exp_config, exp_over = _experiment_config(spec, hp, out)
        task_kwargs = {**(hp.get("task") or {}), "scenario": scenario}
        task_kwargs = resolve_shaping_gamma(task_kwargs, exp_config.gamma, f"{algo}.yml experiment.gamma")
        try:
            task = _tasks.MMParkingTask[scenario.upper()].get_task(task_kwargs)
        except KeyError:
            known = [t.name for t in _tasks.MMParkingTask]
            raise ValueError(f"scenario (--scenario): no BenchMARL task {scenario.upper()!r}; known: {known}") from None
        meta = checkpoint_metadata(self.name, algo, DEFAULT_ENV[self.name], task_kwargs)
        info = RunInfo(
            spec,
            scenario=scenario,
            task=task_kwargs,
            experiment=exp_over,
            algorithm=dict(hp.get("algorithm") or {}),
            model=dict(hp.get("model") or {}),
            residual=meta["residual"],
            env_kwargs=meta["env_kwargs"],
        )
        n_agents = scenario_robots(scenario)
        validator, budget = Validator(spec, [scenario], t_start, unit="frames"), TimeBudget(spec.time_limit_s, t_start)
        model_config = _replace(_mlp.MlpConfig.get_from_yaml(), _model_fields(hp, algo), f"{algo}.yml: model")
        experiment = _Experiment(
            task=task,
            algorithm_config=_replace(
                _ALGO_CONFIGS[algo].get_from_yaml(), dict(hp.get("algorithm") or {}), f"{algo}.yml: algorithm"
            ),
            model_config=model_config,
            critic_model_config=model_config,
            seed=spec.seed,
            config=exp_config,
            callbacks=[ValidationCallback(validator, budget, meta, n_agents)],
        )
        t0 = time.time()
        interrupted = False
        try:
            experiment.run()
        except KeyboardInterrupt:  # Ctrl-C: keep the last actor, record it, then stop
            interrupted = True
        wall = time.time() - t0
        path = out / self.artifacts[1]
        save_torchrl_policy(path, experiment.policy, n_agents, meta)
        frames = int(experiment.total_frames)
        if interrupted:
            info.interrupted(validator, budget, total_frames=frames, total_timesteps=frames * n_agents)
            raise KeyboardInterrupt
        info.finish(
            validator,
            budget,
            "max frames",
            total_frames=frames,
            total_timesteps=frames * n_agents,
            wall_time_s=round(wall, 1),
            frames_per_s=round(frames / max(wall, 1e-9), 1),
        )
        return path


def _replace(config: Any, overrides: dict[str, Any], what: str) -> Any:
    """``dataclasses.replace`` with an error naming an unknown field."""
    known = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"{what}: unknown field(s) {unknown}")
    return dataclasses.replace(config, **overrides)


def _experiment_config(spec: RunSpec, hp: dict[str, Any], out: Path) -> tuple[Any, dict[str, Any]]:
    """BenchMARL's ``ExperimentConfig`` of a resolved run, and the fields set over its defaults."""
    exp_over = dict(hp.get("experiment") or {})
    if spec.total_steps is not None:
        exp_over["max_n_frames"] = spec.total_steps
    exp_over.update(
        loggers=["csv"],  # no network service
        save_folder=str(out / "benchmarl"),
        evaluation=False,  # validation by the callback, on the benchmark's own starts
        render=False,
        checkpoint_interval=0,
    )
    (out / "benchmarl").mkdir(exist_ok=True)
    where = f"{spec.algo}.yml {spec.scenario}: experiment"
    return _replace(_experiment.ExperimentConfig.get_from_yaml(), exp_over, where), exp_over


def _model_fields(hp: dict[str, Any], algo: str) -> dict[str, Any]:
    """The ``MlpConfig`` fields of the entry, its ``torch.nn.ReLU``-style names turned into classes."""
    fields = dict(hp.get("model") or {})
    for key in ("activation_class", "layer_class"):
        if isinstance(fields.get(key), str):
            fields[key] = (
                activation(fields[key], torch.nn, f"{algo}.yml model.{key}")
                if key == "activation_class"
                else _linear(fields[key], f"{algo}.yml model.{key}")
            )
    return fields


def _linear(name: str, where: str) -> Any:
    """``torch.nn.Linear``, the one layer class an MLP here may name."""
    if name.rsplit(".", 1)[-1] != "Linear":
        raise ValueError(f"{where}: {name!r} is not torch.nn.Linear")
    return torch.nn.Linear


class ValidationCallback(_callback.Callback):
    """After each collected batch: every ``eval.every`` frames validate the actor (keeping
    ``best_policy.pt``), then stop if the next batch would end past the time limit.

    :param validator: the run's validation.
    :param budget: its time limit.
    :param meta: the policy files' training metadata.
    :param n_agents: the task's agent count.
    """

    def __init__(self, validator: Validator, budget: TimeBudget, meta: dict[str, Any], n_agents: int) -> None:
        super().__init__()
        self.validator, self.budget, self.meta, self.n_agents = validator, budget, dict(meta), int(n_agents)

    def __getstate__(self) -> dict[str, Any]:
        # BenchMARL pickles its callbacks with the experiment's config: not the experiment
        return {k: v for k, v in self.__dict__.items() if k != "experiment"}

    def on_batch_collected(self, batch: Any) -> None:
        frames = int(self.experiment.total_frames)
        if self.validator.due(frames):
            out = self.validator.out
            path = out / "checkpoints" / f"policy_{frames}.pt"
            save_torchrl_policy(path, self.experiment.policy, self.n_agents, self.meta)
            counts = {"frames": frames, "timesteps": frames * self.n_agents}  # agent steps, as SB3 counts them

            def keep_best() -> None:
                save_torchrl_policy(out / "best_policy.pt", self.experiment.policy, self.n_agents, self.meta)

            self.validator.validate(TorchRLPolicy(path), frames, counts, keep_best)
        if self.budget.stop_before_next():
            raise _TimeUp


class _Experiment(_experiment.Experiment):
    """BenchMARL's experiment, ended cleanly at the wall-time limit."""

    def run(self) -> None:
        """:meth:`Experiment.run`, with the wall-time limit a normal end: the collector and the
        loggers closed as at the last iteration, without BenchMARL's "Experiment failed" message
        (its ``run`` treats every exception of the loop as a failure)."""
        try:
            _utils.seed_everything(self.seed)
            self._collection_loop()
        except _TimeUp:
            self.close()
        except KeyboardInterrupt:
            self.close()
            raise
        except Exception:
            print("\n\nExperiment failed and is closing gracefully\n\n")
            self.close()
            raise
