"""The sb3 backend of ``mm-envs train``: short runs, validation, the time limit, resume, scenario mixes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytestmark = pytest.mark.slow  # training runs in subprocesses

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, module: str = "mm_envs", command: tuple[str, ...] = ("train",)) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", module, *command, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)


def _train(tmp_path: Path, *args: str, name: str = "run") -> Path:
    out = tmp_path / name
    res = _cli(
        *args,
        "--total-timesteps",
        "256",
        "--n-envs",
        "2",
        "--checkpoint-every",
        "128",
        "--out",
        str(out),
        "--no-progress",
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert (out / "model.zip").is_file()
    info = json.loads((out / "train_info.json").read_text())
    assert info["total_timesteps"] >= 256
    # the recorded command repeats the run with every default spelled out
    cmd_line = info["command"]
    assert cmd_line.startswith("python -m baselines.train --algo ")
    assert "--total-timesteps 256" in cmd_line and "--n-envs 2" in cmd_line and f"--out {out}" in cmd_line
    assert ("--no-residual" in cmd_line) == ("--no-residual" in args)
    assert list((out / "checkpoints").glob("*.zip"))
    return out


@pytest.mark.parametrize(
    "args",
    [
        ("--algo", "ppo", "--env", "MMParkingRandom-v1", "--eval-every", "128", "--eval-episodes", "2"),
        ("--algo", "sac", "--env", "MMParkingRandom-v1", "--no-residual"),
        ("--algo", "ppo", "--env", "mm_parking_v1", "--scenario", "random2", "--safety-filter"),
        ("--algo", "sac", "--env", "mm_parking_v1", "--scenario", "random2"),
    ],
    ids=["ppo-single", "sac-single-accel", "ppo-multi-filter", "sac-multi"],
)
def test_train_smoke_and_checkpoint_roundtrip(tmp_path: Path, args: tuple[str, ...]) -> None:
    """A few hundred steps of training in a subprocess; the checkpoint loads, evaluates
    on a tiny suite, and resumes."""
    from baselines.policies import SB3Policy
    from mm_envs.eval import evaluate, suite_starts

    out = _train(tmp_path, *args)
    pol = SB3Policy(out / "model.zip")
    assert pol.action_mode == ("acceleration" if "--no-residual" in args else "residual")
    assert pol.env_kwargs.get("safety_filter", False) == ("--safety-filter" in args)
    obs = np.zeros((5, pol.obs_dim + 14), dtype=np.float32)  # longer obs: neighbours ignored
    act = pol(obs)
    assert act.shape == (5, 4) and np.all(np.abs(act) <= 1)
    np.testing.assert_array_equal(act, pol(obs))  # deterministic
    m, paths = evaluate(pol, "random2", suite_starts("random2", 2, 0), time_limit=2.0)
    assert m["episodes"] == 2 and paths[0].shape[1:] == (2, 2)
    info = json.loads((out / "train_info.json").read_text())
    # one slot per agent: the live buffer counted every row the env gave (the dead ones kept out)
    dead = info.get("dead_rows_dropped")
    if "mm_parking_v1" in args:
        assert dead["of"] == info["total_timesteps"] and 0 <= dead["rows"] <= dead["of"], dead
    else:
        assert dead is None  # the single-robot envs have no dead slots
    # the residual presets train at the relaxed integrator tolerance, recorded with the run;
    # the checkpoint does not carry it (evaluation runs at the default)
    assert info["env_kwargs"].get("integrator_rtol") == (None if "--no-residual" in args else 1e-4)
    assert "integrator_rtol" not in pol.env_kwargs
    if "--eval-every" in args:
        # validation every 128 steps (PPO ends at a full rollout) on 2 starts of suite seed 1;
        # the best policy is kept
        ev = json.loads((out / "evaluations.json").read_text())
        assert [e["timesteps"] for e in ev["evaluations"]] == list(range(128, info["total_timesteps"] + 1, 128))
        assert ev["suite_seed"] == 1 and ev["episodes"] == 2 and ev["scenario"] == "random1"
        assert ev["best"] in ev["evaluations"] and info["validation"]["best"] == ev["best"]
        # the run's CPU time, not the interpreter's since it started: rising, and at most the whole run's
        cpu = [e["cpu_time_s"] for e in ev["evaluations"]]
        assert 0 < cpu[0] and cpu == sorted(cpu) and cpu[-1] <= info["total_cpu_time_s"]
        assert info["total_cpu_time_s"] <= 2 * info["total_wall_time_s"] + 1  # at most two cores' worth
        assert "--eval-every 128 --eval-episodes 2 --eval-seed 1" in info["command"]
        best = SB3Policy(out / "best_model.zip")
        assert best.action_mode == pol.action_mode and best.obs_dim == pol.obs_dim
    else:
        # the YAML's own eval_every (0, or more steps than this run takes)
        from baselines.train.sb3 import resolve_hyperparams

        algo, env_id = args[1], args[3]
        every = resolve_hyperparams(algo, env_id, "--no-residual" not in args).get("eval_every", 0)
        assert every == 0 or every > info["total_timesteps"]
        assert not (out / "best_model.zip").exists() and f"--eval-every {every}" in info["command"]
    assert info["stopped_by"] == "total timesteps"


def test_from_a_run_dir_repeats_its_spec(tmp_path: Path) -> None:
    """``--from RUN_DIR`` repeats a run from its run_spec.json: the repeat's spec is the same
    except its --out, and --out is required (the repeat would write over the run)."""
    first = _train(tmp_path, "--algo", "sac", "--hyperparams", "learning_starts=100", "gamma=0.98")
    spec = json.loads((first / "run_spec.json").read_text())
    assert spec["total_steps"] == 256 and spec["n_envs"] == 2 and spec["env"] == "MMParkingRandom-v1"
    # the YAML's defaults, spelled out
    from baselines.train.sb3 import resolve_hyperparams

    hp = resolve_hyperparams("sac", "MMParkingRandom-v1", residual=True)
    assert spec["time_limit_s"] == hp["time_limit_s"] and spec["eval"] == {
        "every": hp["eval_every"],
        "episodes": 100,
        "seed": 1,
    }
    assert spec["hyperparams"] == {"learning_starts": 100, "gamma": 0.98}
    again = tmp_path / "again"
    res = _cli("--from", str(first), "--out", str(again))
    assert res.returncode == 0, res.stderr[-3000:]
    repeat = json.loads((again / "run_spec.json").read_text())
    assert repeat.pop("out") == str(again) and spec.pop("out") == str(first)
    assert repeat == spec
    # the same command otherwise
    info, info2 = (json.loads((d / "train_info.json").read_text()) for d in (first, again))
    assert info2["command"] == info["command"].replace(str(first), str(again))
    assert "--hyperparams learning_starts=100 gamma=0.98" in info["command"]
    res = _cli("--from", str(first))
    assert res.returncode == 2 and "give --out" in res.stderr and "Traceback" not in res.stderr
    res = _cli("--from", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x"))
    assert res.returncode == 2 and "no run_spec.json there" in res.stderr


def test_select_best_keeps_the_most_successful_policy_within_the_violation_bound() -> None:
    from baselines.train.common import select_best

    evs = [
        {"success_rate": 0.4, "violation_rate": 0.0},
        {"success_rate": 0.7, "violation_rate": 0.05},  # more violations than the LbCS
        {"success_rate": 0.5, "violation_rate": 0.0},
        {"success_rate": 0.5, "violation_rate": 0.0},  # a tie: the earlier stays
    ]
    assert select_best(evs, 0.0) is evs[2]
    assert select_best(evs, 0.05) is evs[1]
    assert select_best(evs[1:2], 0.0) is None


def test_train_stops_at_its_wall_time_limit(tmp_path: Path) -> None:
    """With a time limit that has passed at the first step, training stops there and
    still saves its model; the record says why it stopped."""
    from baselines.train import RunSpec, train
    from baselines.train.spec import EvalSpec

    spec = RunSpec(
        algo="ppo",
        env="MMParkingRandom-v1",
        total_steps=100_000,
        n_envs=2,
        out=str(tmp_path / "run"),
        checkpoint_every=0,
        progress=False,
        verbose=0,
        eval=EvalSpec(every=0),
        time_limit_s=1e-3,
    )
    path = train(spec)
    assert path.is_file()
    info = json.loads((tmp_path / "run" / "train_info.json").read_text())
    assert info["stopped_by"] == "time limit 0.001 s"
    assert info["total_timesteps"] < 100_000
    assert "--wall-time 0.001" in info["command"]
    with pytest.raises(ValueError, match="--eval-episodes"):
        RunSpec(out=str(tmp_path / "bad"), eval=EvalSpec(episodes=0))


def test_train_resume(tmp_path: Path) -> None:
    out = _train(tmp_path, "--algo", "ppo")
    ck = sorted((out / "checkpoints").glob("*.zip"))[-1]
    out2 = tmp_path / "resumed"
    res = _cli(
        "--resume", str(ck), "--total-timesteps", "256", "--n-envs", "2", "--out", str(out2), "--no-progress",
        "--checkpoint-every", "0", module="baselines.train", command=(),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((out2 / "train_info.json").read_text())
    assert info["total_timesteps"] > 256  # continued from the checkpoint's count
    assert json.loads((out2 / "run_spec.json").read_text())["resume"] == str(ck)


def test_train_shared_policy_on_a_scenario_mix(tmp_path: Path) -> None:
    """--scenario a,b: one shared SAC policy over a mix of robot counts (K = 3 neighbour
    slots), validated on each scenario; the checkpoint runs on any robot count."""
    from baselines.policies import SB3Policy
    from mm_envs.eval import evaluate, suite_starts

    out = _train(
        tmp_path, "--algo", "sac", "--env", "mm_parking_v1", "--scenario", "random1,random4",
        "--eval-every", "128", "--eval-episodes", "2",
    )  # fmt: skip
    info = json.loads((out / "train_info.json").read_text())
    assert info["env_kwargs"]["scenario"] == ["random1", "random4"] and info["env_kwargs"]["neighbour_slots"] == 3
    assert info["slots"] == 2 * (1 + 4) and "--scenario random1,random4" in info["command"]
    ev = json.loads((out / "evaluations.json").read_text())
    assert ev["scenario"] == ["random1", "random4"] and len(ev["evaluations"]) == 2
    for e in ev["evaluations"]:
        per = e["per_scenario"]
        assert set(per) == {"random1", "random4"}
        assert e["success_rate"] == pytest.approx(np.mean([p["success_rate"] for p in per.values()]))
        assert e["robots_parked"] == pytest.approx(np.mean([p["robots_parked"] for p in per.values()]))
    pol = SB3Policy(out / "best_model.zip")
    assert pol.obs_dim == 27 + 3 * 14 and pol.env_kwargs["neighbour_slots"] == 3
    for suite in ("random1", "random2", "random4"):  # 0, 1 and 3 neighbours: the same network
        m, _ = evaluate(pol, suite, suite_starts(suite, 2, 0), time_limit=1.0)
        assert m["episodes"] == 2


def test_a_scenario_list_needs_the_multi_agent_env(tmp_path: Path) -> None:
    from baselines.train import RunSpec, train

    spec = RunSpec(algo="sac", env="MMParkingRandom-v1", scenario="random1,random2", total_steps=10, out=str(tmp_path))
    with pytest.raises(ValueError, match="needs --env mm_parking_v1"):
        train(spec)


EXPLORE = (
    "use_sde=true",
    "sde_sample_freq=4",
    "env_kwargs.action_filter=0.5",
    "env_kwargs.reward_weights.progress=0",
    "env_kwargs.reward_weights.shaping=0.5",
)


def test_the_exploration_override_reaches_the_model_the_env_and_the_records(tmp_path: Path) -> None:
    """The override the README gives for exploration (gSDE, the action filter, the discounted
    shaping with the learner's gamma) trains, and every part of it lands where it acts."""
    from stable_baselines3 import SAC

    from baselines.policies import SB3Policy

    out = _train(tmp_path, "--algo", "sac", "--env", "MMParkingRandom-v1", "--hyperparams", *EXPLORE)
    model = SAC.load(str(out / "model.zip"), device="cpu")
    assert model.use_sde is True and model.sde_sample_freq == 4 and model.actor.use_sde
    info = json.loads((out / "train_info.json").read_text())
    assert info["env_kwargs"]["action_filter"] == 0.5
    rw = info["env_kwargs"]["reward_weights"]
    assert rw["shaping"] == 0.5 and rw["progress"] == 0 and rw["shaping_gamma"] == info["hyperparams"]["gamma"] == 0.99
    spec = json.loads((out / "run_spec.json").read_text())
    assert spec["hyperparams"]["env_kwargs"]["reward_weights"]["shaping"] == 0.5
    assert spec["hyperparams"]["use_sde"] is True
    pol = SB3Policy(out / "model.zip")
    assert pol.env_kwargs["action_filter"] == 0.5 and "reward_weights" not in pol.env_kwargs


def test_a_policy_trained_with_the_observation_blocks_is_evaluated_with_them(tmp_path: Path) -> None:
    """observe_time, observe_target and observe_obstacles are policy options: the
    checkpoint's contract carries them, and the benchmark builds its env with them (a
    policy of 27 + 1 + 4 + 4 x 6 entries could not run on the default observation)."""
    from baselines.benchmark import run_benchmark
    from baselines.policies import SB3Policy, read_checkpoint_meta

    out = _train(
        tmp_path, "--algo", "sac", "--env", "MMParkingRandom-v1",
        "--hyperparams", "env_kwargs.observe_time=true", "env_kwargs.observe_target=true",
        "env_kwargs.observe_obstacles=6",
    )  # fmt: skip
    blocks = {"observe_time": True, "observe_target": True, "observe_obstacles": 6}
    meta = read_checkpoint_meta(out / "model.zip")  # the metadata inside the zip
    assert meta is not None and {k: meta.options[k] for k in blocks} == blocks
    info = json.loads((out / "train_info.json").read_text())
    assert {k: info["env_kwargs"][k] for k in blocks} == blocks
    pol = SB3Policy(out / "model.zip")
    assert pol.obs_dim == 27 + 1 + 4 + 4 * 6
    assert pol.env_kwargs["observe_obstacles"] == 6 and pol.env_kwargs["observe_time"] is True
    res, _ = run_benchmark([f"blocks={out / 'model.zip'}"], episodes=2, out=None, suites=["random1"], progress=False)
    options = res["policy_options"]["blocks"]
    assert (options["observe_time"], options["observe_target"], options["observe_obstacles"]) == (True, True, 6)
    assert res["suites"]["random1"]["policies"]["blocks"]["episodes"] == 2
    with pytest.raises(ValueError, match="observe_obstacles: the checkpoint was trained with 6, the call asks for 0"):
        SB3Policy(out / "model.zip", env_kwargs={"observe_obstacles": 0})
