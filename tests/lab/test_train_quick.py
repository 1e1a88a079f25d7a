"""``mm-envs train --quick``: a smoke run of about a minute that validates once and leaves a best
model the benchmark takes; its overrides are recorded, and --from repeats them."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from baselines.benchmark import run_benchmark  # noqa: E402
from baselines.train.spec import ALGOS, QUICK, RunSpec  # noqa: E402
from mm_envs.cli import main  # noqa: E402


def test_quick_is_its_overrides_under_the_users_own() -> None:
    spec = RunSpec(quick=True, algo="sac", hyperparams={"learning_starts": 100, "gamma": 0.98}).quick_run()
    assert spec.hyperparams == {**QUICK["sb3"]["sac"], "learning_starts": 100, "gamma": 0.98}
    assert spec.quick_run() == spec  # a recorded quick run's spec repeats as it is
    assert RunSpec(algo="sac").quick_run() == RunSpec(algo="sac")
    assert {b: set(a) for b, a in QUICK.items()} == {b: set(a) for b, a in ALGOS.items()}  # every algorithm


@pytest.mark.parametrize(("algo", "scenario"), [("sac", "random1"), ("ppo", "layouts1")])
def test_a_quick_sb3_run_validates_and_leaves_a_model_the_benchmark_takes(
    tmp_path: Path, algo: str, scenario: str
) -> None:
    """On a scenario and on a layout family alike (validated on the family's training layouts)."""
    out = tmp_path / algo
    t0 = time.time()
    flags = [] if scenario == "random1" else ["--scenario", scenario]
    assert main(["train", "--quick", "--algo", algo, "--residual", *flags, "--no-progress", "--out", str(out)]) == 0
    wall = time.time() - t0
    info = json.loads((out / "train_info.json").read_text())
    steps = QUICK["sb3"][algo]["n_timesteps"]
    assert info["status"] == "done" and info["total_timesteps"] >= steps
    evals = json.loads((out / "evaluations.json").read_text())
    assert evals["episodes"] == 5 and len(evals["evaluations"]) == 1
    spec = json.loads((out / "run_spec.json").read_text())
    assert spec["quick"] is True and spec["hyperparams"]["n_timesteps"] == steps
    assert "--quick" in info["command"]
    assert evals["scenario"] == scenario
    res, _ = run_benchmark([f"quick={out / 'best_model.zip'}"], episodes=2, out=None, suites=[scenario], progress=False)
    assert "skipped" not in res["suites"][scenario]["policies"]["quick"]
    assert wall < 300, f"a quick run took {wall:.0f} s"  # about a minute; generous for a busy machine


def test_the_old_spelling_of_wall_time_still_sets_it(capsys) -> None:
    from mm_envs.cli import build_parser

    args = build_parser("train").parse_args(["train", "--time-limit", "30"])
    assert args.time_limit_s == 30.0
    assert "--time-limit is deprecated and will be removed in 0.8; use --wall-time" in capsys.readouterr().err
