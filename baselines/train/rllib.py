"""The ``rllib`` backend: one shared RLlib policy for every robot (the ``ray`` extra).

    mm-envs train --backend rllib --algo ppo --env mm_parking_v1 --scenario random2 --seed 0 --out runs/rllib_ppo
    mm-envs train --backend rllib --algo ppo --num-env-runners 8 --address auto --out /shared/runs/ppo

RLlib (the ``ray`` extra, new API stack) trains PPO, APPO or SAC on the multi-agent
``mm_parking_v1`` of any bundled scenario through :class:`mm_envs.rl.rllib.MMParkingMultiAgentEnv`,
every agent mapped to one module ``"shared"`` (parameter sharing: one network for every
robot, each acting on its own observation; its critic sees the same observation). RLlib's
multi-agent env runner vectorises copies of the adapter only (no path onto the batched
:func:`mm_envs.batched_parallel_env`, see :mod:`mm_envs.rl.rllib`), so each of
``num_envs_per_env_runner`` copies runs one ``ParallelEnv``, one compiled call per step.

A centralised critic over :meth:`~mm_envs.rl.rllib.MMParkingMultiAgentEnv.state` is not
built in: the shipped centralised-critic learners are BenchMARL's MASAC and MAPPO
(``--backend benchmarl``). With RLlib it takes a custom ``RLModule`` whose value head reads
the state, and a connector that adds ``state()`` to each agent's batch; docs/cluster.md
says where.

Hyperparameters come from ``baselines/hyperparams/rllib_<algo>.yml``, keyed by env id:

* ``scenario``: the default scenario (``--scenario`` overrides it);
* ``env_config``: :class:`~mm_envs.envs.config.EnvConfig` keywords of the env;
* ``env_runners``: keywords of ``AlgorithmConfig.env_runners`` (``num_env_runners``,
  ``num_envs_per_env_runner``, ...); ``--num-env-runners`` and ``--n-envs`` override them;
* ``training``: keywords of the algorithm's ``.training()``;
* ``model``: the ``RLModuleSpec`` ``model_config`` (``fcnet_hiddens``, ...);
* ``total_timesteps`` (env steps), ``time_limit_s``, ``eval_every`` (env steps),
  ``eval_episodes``.

Ray: ``--address ADDR`` joins a running cluster (env runners are placed on its nodes),
none starts a local instance (:func:`baselines.distributed.ray_session`).

Writes to ``OUT``: ``checkpoint/`` (the whole algorithm, RLlib's checkpoint format, after
every ``--checkpoint-every`` env steps, every validation and at the end; ``--resume
OUT/checkpoint`` continues it), ``policy/`` (the shared module at the end),
``best_policy/`` (the best validated module), ``checkpoints/step_<N>/`` (each validated
module), ``evaluations.json``, ``progress.csv`` (one line per iteration) and
``train_info.json``. Validation and model selection (:class:`~baselines.train.common.Validator`)
count env steps; the time limit stops before an iteration that would end past it. Every module
directory and the algorithm checkpoint carry ``mm_envs_meta.json`` (what an action means),
so each is a policy that ``mm-envs benchmark`` and ``mm-envs render`` take
(:class:`baselines.policies.RLlibPolicy`).
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from baselines.distributed import ray_session
from baselines.policies import RLLIB_META, RLlibPolicy, read_checkpoint_meta, rllib_module_dir
from baselines.train.common import (
    Backend,
    RunInfo,
    TimeBudget,
    Validator,
    check_settings,
    checkpoint_metadata,
    load_entry,
    resolve_limits,
    resolve_shaping_gamma,
    scenario_robots,
)
from baselines.train.spec import DEFAULT_ENV, RunSpec, merge_hyperparams
from mm_envs._io import replace_dir, write_text
from mm_envs.core._extras import require

_ppo = require("ray.rllib.algorithms.ppo", "ray", "training with RLlib")
_appo = require("ray.rllib.algorithms.appo", "ray", "training with RLlib")
_sac = require("ray.rllib.algorithms.sac", "ray", "training with RLlib")
_rl_module = require("ray.rllib.core.rl_module.rl_module", "ray", "training with RLlib")
_multi_rl_module = require("ray.rllib.core.rl_module.multi_rl_module", "ray", "training with RLlib")
_adapter = require("mm_envs.rl.rllib", "ray", "training with RLlib")

__all__ = ["ENV_ID", "MODULE_ID", "RllibBackend", "build_config", "load_hyperparams"]

ENV_ID = DEFAULT_ENV["rllib"]
#: the one module every agent maps to
MODULE_ID = "shared"
_SETTINGS = (
    "scenario",
    "env_config",
    "env_runners",
    "training",
    "model",
    "total_timesteps",
    "time_limit_s",
    "eval_every",
    "eval_episodes",
)
_CONFIGS = {"ppo": _ppo.PPOConfig, "appo": _appo.APPOConfig, "sac": _sac.SACConfig}
# seconds of wall time between two progress lines on stderr
PROGRESS_EVERY_S = 10.0
_PROGRESS = ["iteration", "env_steps", "agent_steps", "wall_time_s", "episode_return_mean", "episode_len_mean"]


def to_shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's ``policy_mapping_fn``: every agent to :data:`MODULE_ID` (module level, so it pickles)."""
    return MODULE_ID


def load_hyperparams(algo: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """The entry of ``env_id`` in ``hyperparams/rllib_<algo>.yml``.

    :param algo: ``"ppo"``, ``"appo"`` or ``"sac"``.
    :param env_id: a key of the YAML file (``mm_parking_v1``).
    """
    return load_entry(f"rllib_{algo}.yml", env_id, "env (--env)", _SETTINGS)


def build_config(
    algo: str, env_config: dict[str, Any], env_runners: dict[str, Any], training: dict[str, Any], model: dict, seed: int
) -> Any:
    """The RLlib ``AlgorithmConfig``: the adapter of ``env_config``, every agent on :data:`MODULE_ID`.

    :param algo: ``"ppo"``, ``"appo"`` or ``"sac"``.
    :param env_config: keyword arguments of :func:`mm_envs.parallel_env`.
    :param env_runners: keywords of ``AlgorithmConfig.env_runners``.
    :param training: keywords of the algorithm's ``.training()``.
    :param model: the module's ``model_config``.
    :param seed: RLlib's seed (``.debugging(seed=...)``).
    """
    spec = _multi_rl_module.MultiRLModuleSpec(rl_module_specs={MODULE_ID: _rl_module.RLModuleSpec(model_config=model)})
    config = (
        _CONFIGS[algo]()
        .environment(_adapter.MMParkingMultiAgentEnv, env_config=env_config)
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=to_shared)
        .rl_module(rl_module_spec=spec)
        .env_runners(**env_runners)
        .debugging(seed=int(seed))
    )
    try:
        return config.training(**training)
    except TypeError as exc:  # an unknown key of the YAML's `training`
        raise ValueError(f"rllib_{algo}.yml training: {exc}") from None


class _Checkpoints:
    """The algorithm checkpoint ``OUT/checkpoint`` of a run and copies of its shared module,
    each with the run's ``mm_envs_meta.json``."""

    def __init__(self, algorithm: Any, out: Path, meta: dict[str, Any]) -> None:
        self.algorithm, self.path, self.meta = algorithm, out / "checkpoint", meta

    def _write_meta(self, directory: Path) -> None:
        write_text(directory / RLLIB_META, json.dumps(self.meta, indent=2) + "\n")

    def save(self) -> Path:
        """Save the algorithm to ``OUT/checkpoint`` (written beside it, then swapped in whole)."""
        tmp = self.path.with_name(self.path.name + ".partial")
        shutil.rmtree(tmp, ignore_errors=True)
        self.algorithm.save_to_path(str(tmp.resolve()))
        self._write_meta(tmp)
        return replace_dir(tmp, self.path)

    def module(self, dest: Path) -> Path:
        """Copy the last saved checkpoint's shared module to ``dest`` (replaced).

        :param dest: the module directory to write.
        """
        tmp = dest.with_name(dest.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(rllib_module_dir(self.path), tmp)
        self._write_meta(tmp)
        return replace_dir(tmp, dest)  # a reader never sees half a module


def _agent_steps(result: dict[str, Any]) -> int:
    sampled = (result.get("env_runners") or {}).get("num_agent_steps_sampled_lifetime") or {}
    return int(sum(float(v) for v in sampled.values())) if isinstance(sampled, dict) else int(sampled or 0)


class RllibBackend(Backend):
    """PPO, APPO or SAC of RLlib, one module shared by every robot (``--backend rllib``)."""

    name = "rllib"
    artifacts = ("best_policy", "policy")
    settings_from = (
        "it trains mm_parking_v1; residual mode and the env options come from baselines/hyperparams/rllib_<algo>.yml"
    )

    def accepts(self, spec: RunSpec) -> None:
        """See :meth:`Backend.accepts`; the env is the multi-agent one only."""
        super().accepts(spec)
        if spec.env not in (None, ENV_ID):
            raise ValueError(f"--env {spec.env}: not taken by --backend rllib ({self.settings_from})")

    def train(self, spec: RunSpec) -> Path:
        """Train one shared module and keep the best validated one; returns ``OUT/policy``.

        :param spec: the run (``out`` on a cluster: a path every node can write, docs/cluster.md).
        """
        t_start = time.time()
        self.accepts(spec)
        algo = spec.resolved_algo()
        if spec.resume is not None and not (Path(spec.resume) / "rllib_checkpoint.json").is_file():
            raise ValueError(f"resume (--resume): {spec.resume!r} is not an RLlib algorithm checkpoint directory")
        hp = merge_hyperparams(load_hyperparams(algo), spec.hyperparams, f"rllib_{algo}.yml {ENV_ID}")
        check_settings(hp, _SETTINGS, f"hyperparams of rllib_{algo}.yml")
        runners = {"num_env_runners": 1, "num_envs_per_env_runner": 1, **(hp.get("env_runners") or {})}
        if spec.num_env_runners is not None:
            runners["num_env_runners"] = spec.num_env_runners
        if spec.n_envs is not None:
            runners["num_envs_per_env_runner"] = spec.n_envs
        spec = resolve_limits(spec, hp).replace(
            algo=algo,
            env=ENV_ID,
            scenario=str(spec.scenario or hp.get("scenario") or "random2"),
            total_steps=spec.total_steps or int(hp.get("total_timesteps", 1_000_000)),
            num_env_runners=int(runners["num_env_runners"]),
            n_envs=int(runners["num_envs_per_env_runner"]),
        )
        scenario_robots(spec.scenario)  # an unknown scenario fails here, with the bundled names
        env_config = {**(hp.get("env_config") or {}), "scenario": spec.scenario}
        if spec.resume is not None:  # the checkpoint's actions mean what they meant in its training env
            meta = read_checkpoint_meta(Path(spec.resume))
            if meta is None:
                raise ValueError(f"resume (--resume): {spec.resume!r} has no {RLLIB_META}, so its env is unknown")
            env_config = {**env_config, **meta.options, "action_mode": meta.action_mode}
        training, model = dict(hp.get("training") or {}), dict(hp.get("model") or {})
        gamma = float(training.get("gamma", _CONFIGS[algo]().gamma))  # the YAML's, else RLlib's default
        env_config = resolve_shaping_gamma(env_config, gamma, f"rllib_{algo}.yml training.gamma")
        meta = checkpoint_metadata(self.name, algo, ENV_ID, env_config, module_id=MODULE_ID)
        out = Path(spec.out)
        out.mkdir(parents=True, exist_ok=True)
        info = RunInfo(
            spec,
            env_id=ENV_ID,
            scenario=spec.scenario,
            address=spec.address,
            env_config=env_config,
            env_runners=runners,
            training=training,
            model=model,
            hyperparam_overrides=spec.hyperparams,
            total_timesteps_target=spec.total_steps,
            resumed_from=spec.resume,
            residual=meta["residual"],
            env_kwargs=meta["env_kwargs"],
        )
        validator = Validator(spec, [spec.scenario], t_start, unit="env steps")
        budget = TimeBudget(spec.time_limit_s, t_start)
        with ray_session(spec.address, spec.num_cpus):
            algorithm = build_config(algo, env_config, runners, training, model, spec.seed).build_algo()
            try:
                if spec.resume is not None:
                    algorithm.restore_from_path(str(Path(spec.resume).resolve()))
                checkpoints = _Checkpoints(algorithm, out, meta)
                try:
                    figures = _iterate(algorithm, spec, validator, budget, checkpoints)
                except KeyboardInterrupt:  # Ctrl-C: keep the last module, record it, then stop
                    checkpoints.save()
                    checkpoints.module(out / self.artifacts[1])
                    info.interrupted(validator, budget)
                    raise
                path = checkpoints.module(out / self.artifacts[1])
            finally:
                algorithm.stop()
        info.finish(validator, budget, "total timesteps", **figures)
        return path


def _progress_line(row: dict[str, Any], total_steps: int, budget: TimeBudget) -> str:
    """One line of a run's progress: iteration, env steps of the target, wall time of the limit,
    the mean episode return of the iteration's sampling."""
    steps, wall = row["env_steps"], row["wall_time_s"]
    limit = f" of {budget.limit_s:.0f}" if budget.limit_s > 0 else ""  # 0: no wall-time limit
    ret = row["episode_return_mean"]
    return (
        f"iteration {row['iteration']}: {steps:,} / {total_steps:,} env steps ({min(steps / total_steps, 1.0):.0%}), "
        f"{wall:.0f}{limit} s" + (f", episode return {ret:.2f}" if ret is not None else "")
    )


def _iterate(algorithm: Any, spec: RunSpec, validator: Validator, budget: TimeBudget, ckpt: _Checkpoints) -> dict:
    """RLlib's training iterations until the step count or the time limit, validating and
    checkpointing on the way, one line of ``OUT/progress.csv`` each; returns the run's figures."""
    out, every_ckpt = Path(spec.out), spec.checkpoint_every
    steps = agent_steps = steps0 = 0
    next_ckpt = every_ckpt
    t0 = next_line = time.time()
    with (out / "progress.csv").open("a" if spec.resume is not None else "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=_PROGRESS)
        if spec.resume is None:
            writer.writeheader()
        while not budget.stop_before_next() and steps < spec.total_steps:
            result = algorithm.train()
            runners = result.get("env_runners") or {}
            steps, agent_steps = int(result.get("num_env_steps_sampled_lifetime") or 0), _agent_steps(result)
            if not steps0:
                steps0 = steps - int(runners.get("num_env_steps_sampled") or 0)
            row = {
                "iteration": result.get("training_iteration"),
                "env_steps": steps,
                "agent_steps": agent_steps,
                "wall_time_s": round(time.time() - budget.t_start, 1),
                "episode_return_mean": runners.get("episode_return_mean"),
                "episode_len_mean": runners.get("episode_len_mean"),
            }
            writer.writerow(row)
            fh.flush()
            if spec.verbose >= 2:
                print(json.dumps(row), flush=True)
            elif spec.progress and (time.time() >= next_line or steps >= spec.total_steps):
                print(_progress_line(row, spec.total_steps, budget), file=sys.stderr, flush=True)
                next_line = time.time() + PROGRESS_EVERY_S
            if validator.due(steps):
                ckpt.save()
                path = ckpt.module(out / "checkpoints" / f"step_{steps}")
                counts = {"env_steps": steps, "timesteps": agent_steps}  # agent steps, as SB3 counts them
                validator.validate(RLlibPolicy(path), steps, counts, lambda: ckpt.module(out / "best_policy"))
            elif every_ckpt > 0 and steps >= next_ckpt:
                ckpt.save()
            while every_ckpt > 0 and next_ckpt <= steps:
                next_ckpt += every_ckpt
    wall = time.time() - t0
    ckpt.save()
    return {
        "env_steps": steps,
        "total_timesteps": agent_steps,
        "wall_time_s": round(wall, 1),
        "env_steps_per_s": round((steps - steps0) / max(wall, 1e-9), 1),
    }
