"""Train one shared RLlib policy for every robot (also ``mm-envs train --backend rllib``).

    mm-envs train --backend rllib --algo ppo --env mm_parking_v0 --scenario random2 --seed 0 --out runs/rllib_ppo
    mm-envs train --backend rllib --algo ppo --num-env-runners 8 --address auto --out /shared/runs/ppo

RLlib (the ``ray`` extra, new API stack) trains PPO, APPO or SAC on the multi-agent
``mm_parking_v0`` of any bundled scenario through :class:`mm_envs.rl.rllib.MMParkingMultiAgentEnv`,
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
``train_info.json``. Validation and model selection are those of :mod:`baselines.train`:
every ``eval_every`` env steps the module runs deterministically from ``eval_episodes``
starts of suite seed ``eval_seed`` (default 1; the benchmark's held-out suite is seed 0),
scored by :func:`baselines.benchmark.evaluate`; the best is the highest success rate with no
more violations than the LbCS (:func:`baselines.benchmark.select_best`). Every module
directory and the algorithm checkpoint carry ``mm_envs_meta.json`` (what an action means),
so each is a policy that ``mm-envs benchmark`` and ``mm-envs render`` take
(:class:`baselines.policies.RLlibPolicy`).
"""

from __future__ import annotations

import csv
import json
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from baselines.benchmark import evaluate, select_best, suite_starts
from baselines.distributed import ray_session
from baselines.policies import RLLIB_META, LyapunovPolicy, RLlibPolicy, rllib_module_dir
from baselines.train import (
    RLLIB_ALGOS,
    check_settings,
    hyperparams_flags,
    load_entry,
    meaning_kwargs,
    merge_hyperparams,
    run_limits,
)
from mm_envs.core._extras import require
from mm_envs.envs.config import EnvConfig
from mm_envs.scenario import read_scenario

_ppo = require("ray.rllib.algorithms.ppo", "ray", "training with RLlib")
_appo = require("ray.rllib.algorithms.appo", "ray", "training with RLlib")
_sac = require("ray.rllib.algorithms.sac", "ray", "training with RLlib")
_rl_module = require("ray.rllib.core.rl_module.rl_module", "ray", "training with RLlib")
_multi_rl_module = require("ray.rllib.core.rl_module.multi_rl_module", "ray", "training with RLlib")
_adapter = require("mm_envs.rl.rllib", "ray", "training with RLlib")

__all__ = ["ALGOS", "MODULE_ID", "build_config", "load_hyperparams", "reproduce_command", "train_rllib"]

ALGOS = RLLIB_ALGOS
ENV_ID = "mm_parking_v0"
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


def to_shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's ``policy_mapping_fn``: every agent to :data:`MODULE_ID` (module level, so it pickles)."""
    return MODULE_ID


def load_hyperparams(algo: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """The entry of ``env_id`` in ``hyperparams/rllib_<algo>.yml``.

    :param algo: ``"ppo"``, ``"appo"`` or ``"sac"``.
    :param env_id: a key of the YAML file (``mm_parking_v0``).
    """
    return load_entry(f"rllib_{algo}.yml", env_id, _SETTINGS, "env (--env)")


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


def reproduce_command(
    algo: str,
    scenario: str,
    seed: int,
    out: str | Path,
    time_limit_s: float,
    total_timesteps: int,
    num_env_runners: int,
    n_envs: int,
    resume: str | Path | None,
    eval_every: int = 0,
    eval_episodes: int = 100,
    eval_seed: int = 1,
    checkpoint_every: int = 100_000,
    hyperparams: dict[str, Any] | None = None,
) -> str:
    """The ``python -m baselines.train`` command line that repeats a :func:`train_rllib` call
    (every resolved default spelled out; ``--address`` is where it ran, not what it did)."""
    parts = ["python", "-m", "baselines.train", "--backend", "rllib", "--algo", algo, "--env", ENV_ID]
    parts += ["--scenario", scenario, "--seed", str(seed), "--out", str(out), "--time-limit", f"{time_limit_s:g}"]
    parts += ["--total-timesteps", str(total_timesteps), "--num-env-runners", str(num_env_runners)]
    parts += ["--n-envs", str(n_envs), "--checkpoint-every", str(checkpoint_every), "--eval-every", str(eval_every)]
    if eval_every > 0:
        parts += ["--eval-episodes", str(eval_episodes), "--eval-seed", str(eval_seed)]
    if resume is not None:
        parts += ["--resume", str(resume)]
    if hyperparams:
        parts += ["--hyperparams", *hyperparams_flags(hyperparams)]
    return " ".join(shlex.quote(a) for a in parts)


def _positive(name: str, flag: str, v: Any, low: int) -> None:
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
        raise ValueError(f"{name} ({flag}) must be an integer >= {low}, got {v!r}")


def _write_meta(directory: Path, meta: dict[str, Any]) -> None:
    (directory / RLLIB_META).write_text(json.dumps(meta, indent=2) + "\n")


def _copy_module(checkpoint: Path, dest: Path, meta: dict[str, Any]) -> Path:
    """Copy the shared module of an algorithm checkpoint to ``dest`` (replaced), with its meta."""
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(rllib_module_dir(checkpoint), tmp)
    _write_meta(tmp, meta)
    shutil.rmtree(dest, ignore_errors=True)
    tmp.replace(dest)  # a reader never sees half a module
    return dest


def _agent_steps(result: dict[str, Any]) -> int:
    sampled = (result.get("env_runners") or {}).get("num_agent_steps_sampled_lifetime") or {}
    return int(sum(float(v) for v in sampled.values())) if isinstance(sampled, dict) else int(sampled or 0)


def train_rllib(
    algo: str = "ppo",
    scenario: str | None = None,
    seed: int = 0,
    out: str | Path = "runs/rllib",
    address: str | None = None,
    num_env_runners: int | None = None,
    n_envs: int | None = None,
    total_timesteps: int | None = None,
    time_limit_s: float | None = None,
    resume: str | Path | None = None,
    checkpoint_every: int = 100_000,
    eval_every: int | None = None,
    eval_episodes: int | None = None,
    eval_seed: int = 1,
    num_cpus: int | None = None,
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 1,
) -> Path:
    """Train one shared module with RLlib and keep the best validated one; returns ``OUT/policy``.

    :param algo: ``"ppo"``, ``"appo"`` or ``"sac"``.
    :param scenario: any bundled scenario (default: the YAML's ``scenario``).
    :param seed: RLlib's seed.
    :param out: output directory (on a cluster: a path every node can write, see docs/cluster.md).
    :param address: a running Ray cluster (``auto``, ``host:port``, ``ray://host:port``);
        ``None``: a local instance.
    :param num_env_runners: RLlib env runners (Ray actors of 1 CPU; 0 samples in this
        process); default from the YAML.
    :param n_envs: env copies per env runner; default from the YAML.
    :param total_timesteps: env steps (one step of every robot of one env) to train for;
        default from the YAML.
    :param time_limit_s: stop before an iteration that would end past this much wall time
        (setup and validation included; 0: none); default from the YAML.
    :param resume: an algorithm checkpoint directory (``OUT/checkpoint`` of a run) to continue.
    :param checkpoint_every: env steps between algorithm checkpoints (0: only at
        validations and at the end).
    :param eval_every: validate every this many env steps (0: never); default from the YAML.
    :param eval_episodes: validation starts; default from the YAML, else 100.
    :param eval_seed: suite seed of the validation starts (the benchmark's is 0).
    :param num_cpus: CPUs of a local Ray instance (default: all; refused with ``address``).
    :param hyperparams: overrides of the YAML entry (``--hyperparams``, a sweep's grid
        point), merged by :func:`baselines.train.merge_hyperparams`.
    :param verbose: print a line per validation (and per iteration with ``verbose >= 2``).
    """
    t_start = time.time()
    if algo not in ALGOS:
        raise ValueError(f"algo (--algo) must be one of {ALGOS} with --backend rllib, got {algo!r}")
    _positive("num_env_runners", "--num-env-runners", num_env_runners, 0)
    _positive("n_envs", "--n-envs", n_envs, 1)
    _positive("total_timesteps", "--total-timesteps", total_timesteps, 1)
    _positive("checkpoint_every", "--checkpoint-every", checkpoint_every, 0)
    if resume is not None and not (Path(resume) / "rllib_checkpoint.json").is_file():
        raise ValueError(f"resume (--resume): {str(resume)!r} is not an RLlib algorithm checkpoint directory")
    hp = merge_hyperparams(load_hyperparams(algo), hyperparams, f"rllib_{algo}.yml {ENV_ID}")
    check_settings(hp, _SETTINGS, f"hyperparams of rllib_{algo}.yml")
    eval_every, eval_episodes, time_limit_s = run_limits(hp, eval_every, eval_episodes, time_limit_s)
    scenario = str(scenario or hp.get("scenario") or "random2")
    read_scenario(scenario)  # an unknown scenario fails here, with the bundled names
    env_config = {**dict(hp.get("env_config") or {}), "scenario": scenario}
    config = EnvConfig.from_kwargs(f"rllib_{algo}.yml {ENV_ID}: env_config", **env_config)
    runners = dict(hp.get("env_runners") or {})
    if num_env_runners is not None:
        runners["num_env_runners"] = num_env_runners
    if n_envs is not None:
        runners["num_envs_per_env_runner"] = n_envs
    runners.setdefault("num_env_runners", 1)
    runners.setdefault("num_envs_per_env_runner", 1)
    total = int(hp.get("total_timesteps", 1_000_000) if total_timesteps is None else total_timesteps)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "algo": algo,
        "backend": "rllib",
        "env_id": ENV_ID,
        "module_id": MODULE_ID,
        "residual": config.action_mode == "residual",
        "env_kwargs": meaning_kwargs(config),
    }
    info: dict[str, Any] = {
        "command": reproduce_command(
            algo,
            scenario,
            seed,
            out,
            time_limit_s,
            total,
            runners["num_env_runners"],
            runners["num_envs_per_env_runner"],
            resume,
            eval_every,
            eval_episodes,
            eval_seed,
            checkpoint_every,
            hyperparams,
        ),
        "argv": sys.argv,
        "backend": "rllib",
        "algo": algo,
        "env_id": ENV_ID,
        "scenario": scenario,
        "seed": seed,
        "address": address,
        "env_config": env_config,
        "env_runners": runners,
        "training": dict(hp.get("training") or {}),
        "model": dict(hp.get("model") or {}),
        "hyperparam_overrides": hyperparams or {},
        "total_timesteps_target": total,
        "eval_every": eval_every,
        "time_limit_s": time_limit_s,
        "resumed_from": None if resume is None else str(resume),
        "status": "running",
        **{k: meta[k] for k in ("residual", "env_kwargs")},
    }
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")

    evaluations: list[dict[str, Any]] = []
    starts = reference = None
    if eval_every > 0:
        starts = suite_starts(scenario, eval_episodes, eval_seed)
        reference = evaluate(LyapunovPolicy(), scenario, starts)[0]
        if resume is not None and (out / "evaluations.json").is_file():  # the same run, continued
            evaluations = json.loads((out / "evaluations.json").read_text()).get("evaluations", [])

    with ray_session(address, num_cpus):
        rl_config = build_config(
            algo, env_config, runners, dict(hp.get("training") or {}), dict(hp.get("model") or {}), seed
        )
        algorithm = rl_config.build_algo()
        try:
            if resume is not None:
                algorithm.restore_from_path(str(Path(resume).resolve()))
            checkpoint = out / "checkpoint"

            def save() -> Path:
                algorithm.save_to_path(str(checkpoint.resolve()))
                _write_meta(checkpoint, meta)
                return checkpoint

            def validate(steps: int, agent_steps: int) -> None:
                save()
                path = _copy_module(checkpoint, out / "checkpoints" / f"step_{steps}", meta)
                m, _ = evaluate(RLlibPolicy(path), scenario, starts)
                ev = {
                    "env_steps": steps,
                    "timesteps": agent_steps,  # agent steps, as SB3 counts them
                    "wall_time_s": round(time.time() - t_start, 1),
                    "success_rate": m["success_rate"],
                    "violation_rate": m["violation_rate"],
                    "robots_parked": m["robots_parked"],
                }
                evaluations.append(ev)
                best = select_best(evaluations, reference["violation_rate"])
                if best is ev:
                    _copy_module(checkpoint, out / "best_policy", meta)
                record = {
                    "scenario": scenario,
                    "episodes": eval_episodes,
                    "suite_seed": eval_seed,
                    "lyapunov": {k: reference[k] for k in ("success_rate", "violation_rate", "robots_parked")},
                    "best": best,
                    "evaluations": evaluations,
                }
                (out / "evaluations.json").write_text(json.dumps(record, indent=2) + "\n")
                info["validation"] = {k: v for k, v in record.items() if k != "evaluations"}
                if verbose:
                    print(
                        f"eval at {steps} env steps: success {ev['success_rate']:.2f}, violations "
                        f"{ev['violation_rate']:.2f}, robots {ev['robots_parked']:.2f} "
                        f"(best {best['success_rate'] if best else None})",
                        flush=True,
                    )

            steps = agent_steps = steps0 = 0
            next_eval = eval_every
            next_ckpt = checkpoint_every
            last_iter = 0.0
            t0 = time.time()
            progress_path = out / "progress.csv"
            fields = ["iteration", "env_steps", "agent_steps", "wall_time_s", "episode_return_mean", "episode_len_mean"]
            with progress_path.open("a" if resume is not None else "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=fields)
                if resume is None:
                    writer.writeheader()
                while True:
                    now = time.time()
                    # stop before an iteration that would end past the limit (the last one's duration ahead)
                    if time_limit_s > 0 and now + last_iter - t_start >= time_limit_s:
                        info["stopped_by"] = f"time limit {time_limit_s:g} s"
                        break
                    if steps >= total:
                        info["stopped_by"] = "total timesteps"
                        break
                    result = algorithm.train()
                    last_iter = time.time() - now
                    steps = int(result.get("num_env_steps_sampled_lifetime") or 0)
                    agent_steps = _agent_steps(result)
                    if not steps0:
                        steps0 = steps - int((result.get("env_runners") or {}).get("num_env_steps_sampled") or 0)
                    runners_res = result.get("env_runners") or {}
                    row = {
                        "iteration": result.get("training_iteration"),
                        "env_steps": steps,
                        "agent_steps": agent_steps,
                        "wall_time_s": round(time.time() - t_start, 1),
                        "episode_return_mean": runners_res.get("episode_return_mean"),
                        "episode_len_mean": runners_res.get("episode_len_mean"),
                    }
                    writer.writerow(row)
                    fh.flush()
                    if verbose >= 2:
                        print(json.dumps(row), flush=True)
                    if eval_every > 0 and steps >= next_eval:
                        while next_eval <= steps:
                            next_eval += eval_every
                        validate(steps, agent_steps)
                    elif checkpoint_every > 0 and steps >= next_ckpt:
                        save()
                    while checkpoint_every > 0 and next_ckpt <= steps:
                        next_ckpt += checkpoint_every
            wall = time.time() - t0
            save()
            path = _copy_module(checkpoint, out / "policy", meta)
        finally:
            algorithm.stop()
    info.update(
        status="done",
        env_steps=steps,
        total_timesteps=agent_steps,
        wall_time_s=round(wall, 1),
        total_wall_time_s=round(time.time() - t_start, 1),
        env_steps_per_s=round((steps - steps0) / max(wall, 1e-9), 1),
    )
    (out / "train_info.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    return path
