"""A training run's directory: never overwritten by accident, continued in place, interrupted
cleanly, and resumed in the env its checkpoint was trained in."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from baselines.train import RunSpec, train  # noqa: E402
from baselines.train.spec import EvalSpec  # noqa: E402
from mm_envs.cli import main  # noqa: E402

TINY = ["--algo", "ppo", "--total-timesteps", "128", "--n-envs", "2", "--checkpoint-every", "64", "--no-progress"]
TINY += ["--hyperparams", "n_steps=64", "batch_size=64"]


def _spec(out: Path, **kw) -> RunSpec:
    base = dict(algo="ppo", env="MMParkingRandom-v1", total_steps=128, n_envs=2, out=str(out), checkpoint_every=0)
    base.update(progress=False, verbose=0, eval=EvalSpec(every=0), time_limit_s=0.0)
    base["hyperparams"] = {"n_steps": 64, "batch_size": 64}
    return RunSpec(**{**base, **kw})


def test_a_directory_holding_a_run_is_refused_unless_overwrite(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["train", *TINY, "--out", str(out)]) == 0
    model = (out / "model.zip").read_bytes()
    assert main(["train", *TINY, "--seed", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a training run already" in err and "--overwrite" in err and "Traceback" not in err
    assert (out / "model.zip").read_bytes() == model, "the refused run wrote nothing"
    (out / "evaluations.json").write_text("{}")  # a file of the old run the new one does not write
    assert main(["train", *TINY, "--seed", "1", "--out", str(out), "--overwrite"]) == 0
    assert not (out / "evaluations.json").exists() and (out / "model.zip").read_bytes() != model
    assert json.loads((out / "run_spec.json").read_text())["seed"] == 1
    assert not list(out.rglob(".*partial*")), "no temporary file is left behind"


def test_resuming_in_place_keeps_a_better_old_best_model(tmp_path: Path) -> None:
    out = tmp_path / "run"
    train(_spec(out, eval=EvalSpec(every=64, episodes=2)))
    best = (out / "best_model.zip").read_bytes()
    record = json.loads((out / "evaluations.json").read_text())
    for ev in record["evaluations"]:  # an old evaluation no new one can beat
        ev["success_rate"], ev["violation_rate"] = 1.0, 0.0
    (out / "evaluations.json").write_text(json.dumps(record))
    train(_spec(out, eval=EvalSpec(every=64, episodes=2), resume=str(out / "model.zip"), total_steps=256))
    assert (out / "best_model.zip").read_bytes() == best
    evs = json.loads((out / "evaluations.json").read_text())["evaluations"]
    assert len(evs) > len(record["evaluations"])  # the history goes on


def test_ctrl_c_saves_the_last_model_and_records_it(tmp_path: Path, monkeypatch) -> None:
    from baselines.train import sb3

    calls = {"n": 0}

    def interrupt(self) -> bool:
        calls["n"] += 1
        if calls["n"] == 100:
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(sb3._TimeLimit, "_on_step", interrupt)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train(_spec(out, total_steps=100_000))
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "interrupted" and info["stopped_by"] == "interrupted (Ctrl-C)"
    assert 0 < info["total_timesteps"] < 100_000
    assert sb3._sb3.PPO.load(out / "model.zip").num_timesteps == info["total_timesteps"]


def test_resume_continues_in_the_checkpoint_s_env(tmp_path: Path) -> None:
    first = tmp_path / "first"
    train(_spec(first, hyperparams={"n_steps": 64, "batch_size": 64, "env_kwargs": {"action_deadband": 0.3}}))
    again = tmp_path / "again"
    train(_spec(again, resume=str(first / "model.zip")))  # the YAML's env has no dead band
    env = json.loads((again / "train_info.json").read_text())["env_kwargs"]
    assert env["action_deadband"] == 0.3
    assert json.loads((first / "train_info.json").read_text())["env_kwargs"]["action_deadband"] == 0.3
    with pytest.raises(ValueError, match="was trained in residual mode, this run asks for acceleration"):
        train(_spec(tmp_path / "x", resume=str(first / "model.zip"), residual=False))


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        ("n_steps=abc", "n_steps='abc': a number, like its default 2048"),
        ("nosuchkey=1", "nosuchkey: not a hyperparameter of SB3 PPO"),
        ("n_steps=-5", "hyperparameters of PPO"),
    ],
)
def test_a_bad_hyperparameter_is_one_line_naming_it(tmp_path: Path, capsys, item: str, needle: str) -> None:
    argv = ["train", "--algo", "ppo", "--total-timesteps", "64", "--no-progress", "--hyperparams", item]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1, err
    assert not (tmp_path / "run" / "run_spec.json").exists()


def test_python_m_baselines_train_reports_a_mistake_in_one_line_with_exit_code_2(tmp_path: Path) -> None:
    """The module entry is the CLI's twin (it trains the specialists of --algo dagger): a value SB3
    refuses is one line naming it, not a traceback."""
    import subprocess
    import sys

    argv = ["--algo", "sac", "--quick", "--out", str(tmp_path / "x"), "--hyperparams", "learning_rate=-1"]
    proc = subprocess.run([sys.executable, "-m", "baselines.train", *argv], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("python -m baselines.train: error: hyperparameters of SAC")
    assert "Traceback" not in proc.stderr


def test_an_override_of_the_residual_env_reaches_the_env(tmp_path: Path, capsys) -> None:
    """``--hyperparams residual_env_kwargs.KEY=...`` (and ``residual_overrides.KEY``) take effect
    as the YAML's own entries do; they used to be merged after the YAML's residual keys had been
    folded in, and were silently ignored."""
    out = tmp_path / "run"
    extra = ["residual_env_kwargs.speed_guard=0.3", "residual_env_kwargs.reward_weights.parking=7.0"]
    assert main(["train", *TINY, *extra, "--out", str(out)]) == 0
    info = json.loads((out / "train_info.json").read_text())
    env = info["env_kwargs"]
    assert env["speed_guard"] == 0.3
    # merged key by key into the YAML's reward weights
    assert env["reward_weights"]["parking"] == 7.0 and env["reward_weights"]["progress"] == 1.0
    both = ["residual_env_kwargs.action_deadband=0.2", "env_kwargs.action_deadband=0.3"]
    assert main(["train", *TINY, *both, "--out", str(tmp_path / "both")]) == 0
    assert json.loads((tmp_path / "both" / "train_info.json").read_text())["env_kwargs"]["action_deadband"] == 0.3
    argv = ["train", *TINY, "residual_env_kwargs.speed_guard=0.3", "--no-residual", "--out", str(tmp_path / "x")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "residual_env_kwargs" in err and "--no-residual" in err and "Traceback" not in err
