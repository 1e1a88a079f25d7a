"""--curriculum: the training run calls the envs' start curriculum with its progress."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from baselines.train import EvalSpec, RunSpec
from baselines.train.common import TimeBudget, make_curriculum, training_progress
from mm_envs.envs.curriculum import CURRICULA

# a StartCurriculum of a user's module (module:attr), recording what it is called with
CALLS: list[float] = []


def recording(scenario, start: np.ndarray, progress: float) -> np.ndarray:
    CALLS.append(progress)
    return start


class Recording:
    def __call__(self, scenario, start: np.ndarray, progress: float) -> np.ndarray:
        return start


def test_make_curriculum_takes_names_and_module_attrs() -> None:
    assert make_curriculum("toward-target") is CURRICULA["toward-target"]
    assert make_curriculum(f"{__name__}:recording") is recording
    assert isinstance(make_curriculum(f"{__name__}:Recording"), Recording)  # a class: instantiated
    with pytest.raises(ValueError, match="neither a curriculum of \\['toward-target'\\] nor module:attr"):
        make_curriculum("closer")
    with pytest.raises(ValueError, match="has no attribute 'nothing'"):
        make_curriculum(f"{__name__}:nothing")
    with pytest.raises(ValueError, match="cannot import module"):
        make_curriculum("no_such_module_here:x")
    with pytest.raises(ValueError, match="is not callable"):
        make_curriculum(f"{__name__}:CALLS")


def test_curriculum_is_a_run_spec_field() -> None:
    spec = RunSpec(algo="sac", env="mm_parking_v1", curriculum="toward-target")
    argv = spec.to_argv()
    assert argv[argv.index("--curriculum") + 1] == "toward-target"
    assert RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert "--curriculum" not in RunSpec().to_argv()
    assert "--curriculum" in RunSpec(backend="rllib", curriculum="toward-target").unused_flags()


def test_training_progress_is_the_further_of_steps_and_time() -> None:
    none = TimeBudget(0, time.time())
    assert training_progress(150, 100, 200, none) == 0.25
    assert training_progress(500, 100, 200, none) == 1.0
    half_time = TimeBudget(100, time.time() - 50)
    assert training_progress(110, 100, 200, half_time) == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize(("env", "slots"), [("mm_parking_v1", 2), ("MMParkingRandom-v1", 1)])
def test_sac_learn_calls_the_curriculum_with_increasing_progress(tmp_path: Path, env: str, slots: int) -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.train import train

    CALLS.clear()
    spec = RunSpec(
        algo="sac", env=env, scenario=env == "mm_parking_v1" and "random2" or None, total_steps=200 * slots,
        n_envs=2, out=str(tmp_path / "run"),
        checkpoint_every=0, curriculum=f"{__name__}:recording", progress=False, verbose=0,
        hyperparams={
            "learning_starts": 50,
            "env_kwargs": {"time_limit": 0.5},
            "policy_kwargs": "dict(net_arch=[8])",
            "warm_start": None,  # the shared preset's warm start needs its own network sizes
        },
        eval=EvalSpec(every=0),
    )  # fmt: skip
    train(spec)
    # every env's start (the first reset, then each autoreset of its 10-step episodes: 100 steps
    # of each of the 2 envs) went through it
    assert len(CALLS) >= 2 + 2 * (100 // 10 - 1)
    assert CALLS[0] == 0.0 and CALLS == sorted(CALLS) and 0.5 < CALLS[-1] <= 1.0
