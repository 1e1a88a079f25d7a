"""mm-envs sweep: seeds x grid points as Ray Tune trials of the package's training function."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("ray.tune")
import ray  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402

from baselines.sweep import (  # noqa: E402
    _trial_resources,
    configuration_name,
    grid_points,
    load_sweep,
    trial_name,
    trial_spec,
)
from baselines.train import EvalSpec, RunSpec, get_backend, train  # noqa: E402
from mm_envs.cli import main  # noqa: E402

SWEEP = """\
name: smoke
backend: sb3
algo: sac
env: MMParkingRandom-v1
seeds: [0, 1]
total_timesteps: 2000
eval_every: 1000
eval_episodes: 4
time_limit_s: 300
grid:
  learning_starts: [500]
benchmark: {episodes: 4, suites: [random1], baselines: [lyapunov], chunk: 2}
"""


@pytest.fixture(autouse=True)
def _no_ray_left():
    yield
    ray.shutdown()


def _write(tmp_path: Path, text: str, name: str = "sweep.yml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_two_trial_sweep_is_two_training_runs_then_a_seed_aggregated_benchmark(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    path = _write(tmp_path, SWEEP + f"out: {out}\n")
    assert main(["sweep", str(path), "--num-cpus", "2", "--no-progress"]) == 0
    assert not ray.is_initialized()
    printed = capsys.readouterr().out
    assert "smoke[learning_starts:500]" in printed and "all suites" in printed  # the seed-aggregated table
    record = json.loads((out / "sweep.json").read_text())
    trials = record["trials"]
    assert [(t["seed"], t["status"]) for t in trials] == [(0, "done"), (1, "done")]
    for t in trials:
        assert t["point"] == {"learning_starts": 500} and t["stopped_by"] == "total timesteps"
        assert Path(t["policy"]).name == "best_model.zip" and Path(t["policy"]).is_file()
        assert isinstance(t["validation_success"], float)
        assert "--hyperparams learning_starts=500" in t["command"]
    bench = json.loads((out / "benchmark" / "benchmark.json").read_text())
    assert bench["configurations"] == {
        "smoke[learning_starts:500]": ["smoke[learning_starts:500][0]", "smoke[learning_starts:500][1]"]
    }
    assert bench["chunk"] == 2 and set(bench["suites"]["random1"]["policies"]) == {
        "lyapunov",
        "smoke[learning_starts:500][0]",
        "smoke[learning_starts:500][1]",
    }

    # a trial is the training function itself: the same call outside Tune gives the same run
    direct = tmp_path / "direct"
    spec = RunSpec(
        algo="sac",
        env="MMParkingRandom-v1",
        seed=1,
        total_steps=2000,
        out=str(direct),
        progress=False,
        verbose=0,
        time_limit_s=300,
        eval=EvalSpec(every=1000, episodes=4),
        hyperparams={"learning_starts": 500},
    )
    train(spec)
    trial = Path(trials[1]["run"])
    ev_direct = json.loads((direct / "evaluations.json").read_text())["evaluations"]
    ev_trial = json.loads((trial / "evaluations.json").read_text())["evaluations"]
    strip = lambda evs: [{k: v for k, v in e.items() if k not in ("wall_time_s", "cpu_time_s")} for e in evs]  # noqa: E731
    assert strip(ev_trial) == strip(ev_direct)
    a = SAC.load(trial / "model.zip", device="cpu").policy.state_dict()
    b = SAC.load(direct / "model.zip", device="cpu").policy.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_sweep_file_reports_every_problem_with_its_key_path(tmp_path: Path) -> None:
    bad = _write(
        tmp_path,
        "name: a b\nbackend: sb3\nalgo: masac\nseeds: [0, 0, -1]\ngrid: {learning_rate: 3}\nbogus: 1\n"
        "trial_cpus: 0\nbenchmark: {episodes: 0, colour: red}\n",
    )
    with pytest.raises(ValueError) as err:
        load_sweep(bad)
    msg = str(err.value)
    for part in (
        "bogus: unknown key",
        "algo: 'masac' is not one of ['ppo', 'sac', 'dagger'] (backend sb3)",
        "name: 'a b' must be",
        "seeds[2]: -1 is not an integer >= 0",
        "seeds: [0, 0, -1] repeats a seed",
        "grid.learning_rate: 3 is not a non-empty list",
        "trial_cpus: 0 is below 1",
        "benchmark.colour: unknown key",
        "benchmark.episodes: 0 is below 1",
    ):
        assert part in msg, part
    assert main(["sweep", str(bad)]) == 2
    assert main(["sweep", str(tmp_path / "missing.yml")]) == 2
    assert main(["sweep", str(_write(tmp_path, "- a list\n", "list.yml"))]) == 2
    ok = _write(tmp_path, SWEEP, "ok.yml")
    assert main(["sweep", str(ok), "--num-cpus", "0"]) == 2
    assert main(["sweep", str(ok), "--num-cpus", "2", "--address", "auto"]) == 2
    assert not ray.is_initialized()


def test_grid_points_names_and_trial_resources() -> None:
    points = grid_points({"training.lr": [1e-4, 3e-4], "model.fcnet_hiddens": [[64, 64]]})
    assert points == [
        {"training": {"lr": 1e-4}, "model": {"fcnet_hiddens": [64, 64]}},
        {"training": {"lr": 3e-4}, "model": {"fcnet_hiddens": [64, 64]}},
    ]
    assert grid_points({}) == [{}]
    name = configuration_name("ppo", points[0])
    assert name == "ppo[lr:0.0001][fcnet_hiddens:[64;64]]" and "=" not in name and "," not in name
    assert trial_name("ppo", points[0], 3) == "ppo_lr_0.0001_fcnet_hiddens_64_64_s3"
    spec = {"backend": "rllib", "trial_cpus": 1, "num_env_runners": 2}
    assert _trial_resources(spec).bundles == [{"CPU": 1}, {"CPU": 1}, {"CPU": 1}]
    assert _trial_resources({"backend": "sb3", "trial_cpus": 2}).bundles == [{"CPU": 2}]


def test_a_trial_is_a_run_spec_of_the_sweeps_keys(tmp_path: Path) -> None:
    """The sweep file's keys become the trial's RunSpec (one mapping); every backend of the
    registry sweeps, and a key its backend does not take is refused."""
    pytest.importorskip("benchmarl")
    sweep = load_sweep(
        _write(
            tmp_path,
            "name: m\nbackend: benchmarl\nalgo: mappo\nscenario: random2\nseeds: [3]\ntotal_timesteps: 8000\n"
            "eval_every: 0\ntime_limit_s: 60\ngrid: {experiment.lr: [1.0e-4]}\n",
        )
    )
    point = grid_points(sweep["grid"])[0]
    spec = trial_spec(sweep, point, 3)
    assert spec == RunSpec(
        backend="benchmarl",
        algo="mappo",
        env="mm_parking_v1",
        scenario="random2",
        seed=3,
        total_steps=8000,
        time_limit_s=60.0,
        eval=EvalSpec(every=0),
        out=str(Path(sweep["out"]) / "trials" / trial_name("m", point, 3)),
        hyperparams={"experiment": {"lr": 1e-4}},
        progress=False,
        verbose=0,
    )
    get_backend("benchmarl").accepts(spec)
    with pytest.raises(ValueError, match="residual: not taken by the rllib backend"):
        load_sweep(_write(tmp_path, "name: r\nbackend: rllib\nalgo: ppo\nresidual: false\nseeds: [0]\n", "r.yml"))
    with pytest.raises(ValueError, match="num_env_runners: not taken by the benchmarl backend"):
        load_sweep(
            _write(tmp_path, "name: b\nbackend: benchmarl\nalgo: masac\nnum_env_runners: 2\nseeds: [0]\n", "b.yml")
        )
    with pytest.raises(ValueError, match=r"time_limit_s \(--wall-time\) must be a finite number"):
        load_sweep(_write(tmp_path, "name: t\nbackend: sb3\nalgo: sac\ntime_limit_s: .nan\nseeds: [0]\n", "t.yml"))


def test_a_bundled_sweep_is_found_by_name_from_any_directory(tmp_path: Path, monkeypatch) -> None:
    from baselines.sweep import SWEEPS_DIR, load_sweep, trial_spec

    monkeypatch.chdir(tmp_path)  # not the repository root
    spec = load_sweep("sac_residual_wrapped_random1")
    assert spec == load_sweep(SWEEPS_DIR / "sac_residual_wrapped_random1.yml")
    with pytest.raises(ValueError, match=r"bundled sweeps, by name: \['sac_residual_wrapped_random1'\]"):
        load_sweep("no_such_sweep")
    # --quick: every trial a quick training run
    quick = load_sweep("sac_residual_wrapped_random1", {"quick": True})
    assert trial_spec(quick, {}, 0).quick and not trial_spec(spec, {}, 0).quick
