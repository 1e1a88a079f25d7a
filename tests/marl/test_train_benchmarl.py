"""``mm-envs train --backend benchmarl``: MASAC and MAPPO with a centralised critic, validated
and kept like the SB3 runs; their ``.pt`` actors run in the benchmark on any robot count."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("benchmarl")

from baselines.policies import TorchRLPolicy, make_policy  # noqa: E402
from mm_envs.eval import evaluate, suite_starts  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "mm_envs", "train", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=env,
    )


@pytest.fixture(scope="module")
def masac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One iteration of MASAC (4000 frames) on random2, validated at 2000 frames on 2 starts."""
    out = tmp_path_factory.mktemp("masac") / "run"
    res = _cli(
        "--backend", "benchmarl", "--algo", "masac", "--scenario", "random2", "--seed", "3",
        "--total-timesteps", "4000", "--eval-every", "2000", "--eval-episodes", "2", "--wall-time", "0",
        "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def test_masac_run_writes_what_the_benchmark_takes(masac_run: Path) -> None:
    out = masac_run
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "done" and info["backend"] == "benchmarl" and info["algo"] == "masac"
    assert info["total_frames"] == 4000 and info["total_timesteps"] == 8000 and info["stopped_by"] == "max frames"
    assert info["command"].startswith("python -m baselines.train --backend benchmarl --algo masac --scenario random2")
    assert info["env_kwargs"]["neighbour_slots"] == 3 and info["residual"] is True
    ev = json.loads((out / "evaluations.json").read_text())
    assert [e["frames"] for e in ev["evaluations"]] == [4000]  # the first batch already passes 2000
    assert ev["suite_seed"] == 1 and ev["episodes"] == 2 and ev["best"] == ev["evaluations"][0]
    for name in ("policy.pt", "best_policy.pt", "checkpoints/policy_4000.pt"):
        pol = make_policy(str(out / name))
        assert isinstance(pol, TorchRLPolicy) and pol.action_mode == "residual" and pol.n_agents == 2
        assert pol.env_kwargs["neighbour_slots"] == 3 and pol.env_kwargs["action_scale"] == (1.0, 30.0, 0.6, 0.6)
    # the kept policy scores what validation recorded, on the same starts
    best = TorchRLPolicy(out / "best_policy.pt")
    m, _ = evaluate(best, "random2", suite_starts("random2", 2, 1))
    assert m["success_rate"] == ev["best"]["success_rate"] and m["robots_parked"] == ev["best"]["robots_parked"]


def test_torchrl_policy_is_per_agent_on_any_row_count(masac_run: Path) -> None:
    """The actor is shared and decentralised: each row's action depends on that row only,
    however the rows are packed into groups of the actor's n agents."""
    pol = TorchRLPolicy(masac_run / "policy.pt")
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (7, 27 + 3 * 14)).astype(np.float32)
    together = pol(obs)
    assert together.shape == (7, 4) and np.all(np.abs(together) <= 1)
    alone = np.concatenate([pol(obs[i : i + 1]) for i in range(7)])
    np.testing.assert_allclose(together, alone, atol=1e-6)
    assert np.ptp(together, axis=0).max() > 0  # not a constant output


def test_benchmark_cli_takes_a_pt_policy_on_other_robot_counts(masac_run: Path, tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, "-m", "mm_envs", "benchmark", f"masac={masac_run / 'policy.pt'}", "--suites", "random1",
         "random4", "--episodes", "2", "--no-plots", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=900, cwd=ROOT, env=env,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    results = json.loads((tmp_path / "benchmark.json").read_text())
    assert set(results["suites"]) == {"random1", "random4"}
    for suite in ("random1", "random4"):
        assert list(results["suites"][suite]["policies"]) == ["masac"]
        assert results["suites"][suite]["policies"]["masac"]["episodes"] == 2


def test_mappo_run_stops_at_its_time_limit(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = _cli(
        "--backend", "benchmarl", "--algo", "mappo", "--scenario", "random2", "--eval-every", "0",
        "--wall-time", "1", "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((out / "train_info.json").read_text())
    assert info["stopped_by"] == "time limit 1 s" and info["total_frames"] == 8000  # one batch, then the stop
    assert not (out / "best_policy.pt").exists() and TorchRLPolicy(out / "policy.pt").n_agents == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--backend", "benchmarl", "--n-envs", "4"), "--n-envs: not taken by --backend benchmarl"),
        (("--backend", "benchmarl", "--algo", "sac"), "--algo sac needs --backend sb3"),
        (("--algo", "masac"), "--algo masac needs --backend benchmarl"),
        (("--backend", "benchmarl", "--scenario", "scenario9"), "no entry for 'scenario9'"),
    ],
)
def test_train_backend_misuse_is_one_message(args: tuple[str, ...], message: str) -> None:
    res = _cli(*args, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    assert message in res.stderr and "Traceback" not in res.stderr


def test_shipped_masac_policy_loads_and_runs() -> None:
    path = ROOT / "baselines/checkpoints/masac_random2.pt"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["command"].startswith("python -m baselines.train --backend benchmarl --algo masac --scenario random2")
    assert meta["seed"] == 2 and meta["validation"]["best"]["frames"] == 200000
    pol = TorchRLPolicy(path)
    assert pol.n_agents == 2 and pol.env_kwargs["neighbour_slots"] == 3
    m, _ = evaluate(pol, "random4", suite_starts("random4", 2, 0), time_limit=2.0)
    assert m["n_robots"] == 4


@pytest.mark.parametrize(("algo", "scenario"), [("masac", "random2"), ("mappo", "layouts2")])
def test_a_quick_run_validates_and_leaves_a_policy_the_benchmark_takes(
    tmp_path: Path, algo: str, scenario: str
) -> None:
    """On a scenario and on a layout family alike (its YAML entry and BenchMARL task)."""
    from benchmarl.algorithms import MasacConfig

    from baselines.benchmark import run_benchmark
    from baselines.train.spec import QUICK
    from mm_envs.cli import main
    from mm_envs.rl.benchmarl import MaskedMappoConfig

    out = tmp_path / algo
    argv = ["train", "--backend", "benchmarl", "--algo", algo, "--quick", "--scenario", scenario, "--out", str(out)]
    assert main(argv) == 0
    info = json.loads((out / "train_info.json").read_text())
    assert info["status"] == "done" and info["total_frames"] >= QUICK["benchmarl"][algo]["experiment"]["max_n_frames"]
    evals = json.loads((out / "evaluations.json").read_text())
    assert evals["episodes"] == 5 and len(evals["evaluations"]) >= 1
    assert evals["scenario"] == scenario
    res, _ = run_benchmark([f"q={out / 'best_policy.pt'}"], episodes=2, out=None, suites=[scenario], progress=False)
    assert "skipped" not in res["suites"][scenario]["policies"]["q"]
    # the algorithm the run used, as BenchMARL recorded it: MAPPO is the masked one
    (config_file,) = (out / "benchmarl").glob("*/config.pkl")
    with config_file.open("rb") as fh:
        for _ in range(3):  # task, task config, algorithm config
            algorithm = pickle.load(fh)
    expected = {"masac": MasacConfig, "mappo": MaskedMappoConfig}[algo]
    assert type(algorithm) is expected
