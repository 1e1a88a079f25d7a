"""The integrator tolerance of training (``integrator_rtol``): relaxed in the residual presets,
recorded with the run, never carried into validation or the benchmark."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from baselines.train.common import HYPERPARAMS_DIR, Validator, checkpoint_metadata
from baselines.train.spec import EvalSpec, RunSpec
from mm_envs.core.integrator import DEFAULT_RTOL
from mm_envs.envs.task import ParkingTask

TRAINING_RTOL = 1e-4
SHIPPED = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


@pytest.fixture
def built_rtols(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The ``integrator_rtol`` of every ParkingTask the evaluation path builds."""
    seen: list[float] = []

    class Recording(ParkingTask):
        def __init__(self, config: Any, *args: Any, **kwargs: Any) -> None:
            seen.append(config.integrator_rtol)
            super().__init__(config, *args, **kwargs)

    monkeypatch.setattr("mm_envs.eval.rollout.ParkingTask", Recording)
    return seen


def test_every_residual_preset_trains_at_the_relaxed_tolerance() -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.train.sb3 import resolve_hyperparams

    for algo in ("ppo", "sac"):
        for env_id in yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text()):
            assert resolve_hyperparams(algo, env_id, residual=True)["env_kwargs"]["integrator_rtol"] == TRAINING_RTOL
            # acceleration mode has no integrator to relax (EnvConfig refuses the option there)
            assert "integrator_rtol" not in resolve_hyperparams(algo, env_id, residual=False)["env_kwargs"]
    for name, key in [("masac.yml", "task"), ("mappo.yml", "task")] + [
        (f"rllib_{a}.yml", "env_config") for a in ("ppo", "appo", "sac")
    ]:
        for entry in yaml.safe_load((HYPERPARAMS_DIR / name).read_text()).values():
            assert entry[key]["action_mode"] == "residual" and entry[key]["integrator_rtol"] == TRAINING_RTOL, name


def test_a_checkpoint_does_not_carry_its_training_tolerance() -> None:
    env_kwargs = {"action_mode": "residual", "integrator_rtol": TRAINING_RTOL, "time_limit": 40.0}
    meta = checkpoint_metadata("sb3", "sac", "MMParkingRandom-v1", env_kwargs)
    assert "integrator_rtol" not in meta["env_kwargs"]


def test_a_checkpoint_trained_relaxed_is_benchmarked_at_the_default(tmp_path: Path, built_rtols: list[float]) -> None:
    """Metadata that mentions the training tolerance (a ``train_info.json`` beside the zip
    records the run's env_kwargs, the tolerance among them) loads without it, and the
    benchmark's episodes run at the default."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import SAC

    from baselines.benchmark import run_benchmark
    from baselines.policies import SB3Policy, read_checkpoint_meta

    model = SAC.load(str(SHIPPED), device="cpu")
    trained = dict(model.mm_envs_meta["env_kwargs"])
    del model.mm_envs_meta  # the metadata is then read from train_info.json
    path = tmp_path / "model.zip"
    model.save(str(path))
    info = {"algo": "sac", "residual": True, "env_kwargs": {**trained, "integrator_rtol": TRAINING_RTOL}}
    (tmp_path / "train_info.json").write_text(json.dumps(info))
    meta = read_checkpoint_meta(path)
    assert meta.source == str(tmp_path / "train_info.json") and "integrator_rtol" not in meta.options
    assert "integrator_rtol" not in SB3Policy(path).env_kwargs
    res, _ = run_benchmark([str(path)], episodes=2, out=None, suites=["random1"], progress=False, plots=False)
    assert res["suites"]["random1"]["policies"]["model"]["episodes"] == 2
    assert built_rtols and set(built_rtols) == {DEFAULT_RTOL}


def test_validation_runs_at_the_benchmarks_default(tmp_path: Path, built_rtols: list[float]) -> None:
    """The Validator of a run of the SAC residual preset (trained at the relaxed tolerance)
    scores the live policy, and the LbCS reference, at the default, so that the kept policy
    is the one the benchmark would choose."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import SAC

    from baselines.policies import SB3Policy
    from baselines.train.sb3 import resolve_hyperparams

    env_kwargs = {**resolve_hyperparams("sac", "MMParkingRandom-v1", residual=True)["env_kwargs"]}
    env_kwargs["action_mode"] = "residual"
    assert env_kwargs["integrator_rtol"] == TRAINING_RTOL
    model = SAC.load(str(SHIPPED), device="cpu")
    policy = SB3Policy.from_model(model, checkpoint_metadata("sb3", "sac", "MMParkingRandom-v1", env_kwargs))
    spec = RunSpec(out=str(tmp_path), eval=EvalSpec(every=1, episodes=2))
    validator = Validator(spec, ["random2"], 0.0)
    validator.validate(policy, 1, {"timesteps": 1}, lambda: None)
    assert len(built_rtols) == 2 and set(built_rtols) == {DEFAULT_RTOL}  # the reference, then the policy
    assert json.loads((tmp_path / "evaluations.json").read_text())["evaluations"][0]["timesteps"] == 1
