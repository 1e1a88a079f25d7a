"""The benchmark of the reference policies on the core install: no torch, SB3, tqdm or yaml."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import mm_envs
from baselines.benchmark import run_benchmark
from mm_envs.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_benchmark_tiny_suite_writes_every_field(tmp_path: Path) -> None:
    kw = dict(episodes=2, seed=3, suites=("scenario1", "random1", "random2"), progress=False, time_limit=3.0)
    res, _ = run_benchmark(["lyapunov", "zero", "random"], out=tmp_path, **kw)
    for f in ("benchmark.json", "benchmark.md", "success_rates.png", "trajectories_random1.png"):
        assert (tmp_path / f).stat().st_size > 0, f
    data = json.loads((tmp_path / "benchmark.json").read_text())
    fields = {
        "episodes",
        "n_robots",
        "successes",
        "success_rate",
        "success_ci",
        "robots_parked",
        "violation_rate",
        "violations",
        "time_to_park",
        "position_error",
        "angle_error",
        "min_clearance",
        "control_effort",
    }
    for suite in kw["suites"]:
        for name in ("lyapunov", "zero", "random"):
            m = data["suites"][suite]["policies"][name]
            assert fields <= set(m), fields - set(m)
            assert set(m["violations"]) == {*mm_envs.FAMILIES, "integration"}
    assert data["suites"]["random2"]["policies"]["lyapunov"]["n_robots"] == 2
    # same seeds, same numbers
    again, _ = run_benchmark(["lyapunov", "zero", "random"], out=None, **kw)
    assert json.dumps(again["suites"]) == json.dumps(res["suites"])
    other, _ = run_benchmark(["lyapunov"], out=None, **{**kw, "seed": 4})
    a = res["suites"]["random1"]["policies"]["lyapunov"]
    b = other["suites"]["random1"]["policies"]["lyapunov"]
    assert a["position_error"] != b["position_error"]
    md = (tmp_path / "benchmark.md").read_text()
    assert "| random2 (n=2, 2 ep.) | lyapunov |" in md


def test_benchmark_cli(tmp_path: Path) -> None:
    code = main(
        [
            "benchmark",
            "lyapunov",
            "--episodes",
            "1",
            "--suites",
            "random1",
            "--time-limit",
            "1",
            "--no-plots",
            "--no-progress",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    assert (tmp_path / "benchmark.json").is_file()
    assert main(["benchmark", "no-such-policy", "--no-progress", "--out", str(tmp_path)]) == 2


def test_benchmark_takes_a_python_callable(tmp_path: Path) -> None:
    """``module:attr``: a function of (B, D) observations (zeros: the LbCS in residual
    mode), a Policy subclass, or a callable with a wrong output, skipped with the reason."""
    (tmp_path / "my_policies.py").write_text(
        "import numpy as np\n"
        "from mm_envs.eval.policy import ZeroPolicy\n"
        "def lbcs(obs):\n    return np.zeros((obs.shape[0], 4))\n"
        "def wrong(obs):\n    return np.zeros((obs.shape[0], 3))\n"
        "class Coast(ZeroPolicy):\n    pass\n"
    )
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    cmd = [sys.executable, "-m", "mm_envs", "benchmark", "lyapunov", "my_policies:lbcs", "bad=my_policies:wrong"]
    cmd += ["my_policies:Coast", "--suites", "scenario1", "--no-plots", "--no-progress", "--out", str(tmp_path / "b")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "and plots" not in res.stdout
    pols = json.loads((tmp_path / "b" / "benchmark.json").read_text())["suites"]["scenario1"]["policies"]
    assert pols["lbcs"] == pols["lyapunov"]
    assert pols["bad"] == {"skipped": "ValueError: bad returned actions of shape (2, 3) for 2 observations"}
    assert pols["zero"]["action_mode"] == "acceleration"  # the Policy subclass, its own name
    bad = subprocess.run(
        [sys.executable, "-m", "mm_envs", "benchmark", "my_policies:missing", "--suites", "scenario1"],
        capture_output=True, text=True, timeout=600, cwd=ROOT, env=env,
    )  # fmt: skip
    assert bad.returncode == 2 and "has no attribute 'missing'" in bad.stderr and "Traceback" not in bad.stderr


def test_render_refuses_an_unknown_policy_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["render", "scenario1", "--policy", "no_such_policy", "--out", "x.gif"]) == 2
    err = capsys.readouterr().err
    assert "--policy no_such_policy: unknown policy" in err and "Traceback" not in err


def test_a_benchmark_of_the_reference_policies(tmp_path: Path) -> None:
    """lyapunov, lyapunov-held, zero and random on a small suite: the LbCS parks both robots
    of scenario1 without a violation, its held version and the floors do not park it, the
    random policy collides, and the zero policy applies no control."""
    res, info = run_benchmark(
        ["lyapunov", "lyapunov-held", "zero", "random"],
        episodes=3,
        seed=0,
        out=tmp_path,
        suites=["scenario1", "random2"],
        plots=False,
        progress=False,
    )
    s1 = res["suites"]["scenario1"]["policies"]
    assert s1["lyapunov"]["success_rate"] == 1.0 and s1["lyapunov"]["robots_parked"] == 1.0
    assert s1["lyapunov"]["violation_rate"] == 0.0 and 0.0 < s1["lyapunov"]["time_to_park"] < 60.0
    assert s1["lyapunov"]["position_error"] < 0.1
    for name in ("lyapunov-held", "zero", "random"):
        assert s1[name]["success_rate"] == 0.0, name
    r2 = res["suites"]["random2"]["policies"]
    assert r2["random"]["violation_rate"] > 0.0 and s1["random"]["violation_rate"] > 0.0
    assert r2["zero"]["control_effort"] == 0.0 and r2["random"]["control_effort"] > 0.0
    assert {m["action_mode"] for m in r2.values()} == {"residual", "acceleration"}
    assert r2["lyapunov"]["action_mode"] == "residual" and r2["lyapunov-held"]["action_mode"] == "acceleration"
    assert info["execution"] == "serial" and info["tasks"] == 4 * 2
    assert json.loads((tmp_path / "benchmark.json").read_text()) == res
    assert "| scenario1 (n=2, 1 ep.) | lyapunov | 100% " in (tmp_path / "benchmark.md").read_text()


def test_the_benchmark_refuses_env_options_that_contradict_a_policy() -> None:
    """An env option of the benchmark is added to every policy's own; one that changes a
    policy's (its action mode) is refused before anything runs, naming both values."""
    with pytest.raises(
        ValueError,
        match="'lyapunov': action_mode: the policy's actions are meant for 'residual', the call asks for 'acceleration'",
    ):
        run_benchmark(
            ["zero", "lyapunov"], episodes=1, out=None, suites=["scenario1"], progress=False, action_mode="acceleration"
        )


# the extras' modules that the evaluation and the reference benchmark must not need
_EXTRAS = ("torch", "stable_baselines3", "torchrl", "tensordict", "ray", "tqdm", "yaml")


def test_the_evaluation_imports_no_extra() -> None:
    """Importing mm_envs.eval and evaluating a policy with it loads none of the extras, and
    runs with every one of them unimportable (yaml is loaded when installed: numba reads
    its configuration file with it, so it is only checked unimportable)."""
    run = (
        "import mm_envs.eval as ev\n"
        "m, _ = ev.evaluate(ev.make_policy('lyapunov'), 'random1', ev.suite_starts('random1', 2, 0), time_limit=1.0)\n"
        "assert m['episodes'] == 2\n"
    )
    loaded = f"import sys\n{run}bad = [k for k in {_EXTRAS[:-1]!r} if k in sys.modules]\nassert not bad, bad\n"
    blocked = f"import sys\nfor k in {_EXTRAS!r}:\n    sys.modules[k] = None\n{run}"
    for code in (loaded, blocked):
        res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr[-3000:]


def test_the_benchmark_of_the_reference_policies_runs_without_the_extras(tmp_path: Path) -> None:
    """baselines.benchmark with the extras made unimportable (as on the core install): the
    reference policies run, without a progress bar, and write their results."""
    code = (
        "import sys\n"
        f"for k in {_EXTRAS!r}:\n"
        "    sys.modules[k] = None  # import k raises ImportError\n"
        "from mm_envs.cli import main\n"
        "sys.exit(main(['benchmark', 'lyapunov', 'lyapunov-held', 'zero', 'random', '--episodes', '1', '--suites', 'random1',\n"
        f"    '--time-limit', '1', '--no-plots', '--out', {str(tmp_path)!r}]))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    data = json.loads((tmp_path / "benchmark.json").read_text())
    assert set(data["suites"]["random1"]["policies"]) == {"lyapunov", "lyapunov-held", "zero", "random"}


def _loose_tolerance(obs):
    return obs[:, :4] * 0.0


_loose_tolerance.env_kwargs = {"position_tolerance": 5.0}  # would park every robot that comes near


def test_a_policy_cannot_change_the_test_it_is_scored_on() -> None:
    with pytest.raises(ValueError, match=r"env_kwargs sets position_tolerance, which define\(s\) the task"):
        run_benchmark([f"{__name__}:_loose_tolerance"], episodes=1, suites=["random1"], out=None, progress=False)


def test_each_policy_s_options_are_recorded(tmp_path: Path) -> None:
    kw = dict(episodes=1, suites=("random1",), progress=False, plots=False, time_limit=1.0)
    res = run_benchmark(["lyapunov", "lyapunov-wrapped", "zero"], out=tmp_path, **kw).results
    opts = json.loads((tmp_path / "benchmark.json").read_text())["policy_options"]
    assert opts == res["policy_options"] and set(opts) == {"lyapunov", "lyapunov-wrapped", "zero"}
    assert opts["lyapunov-wrapped"]["wrap_heading"] == "always" and opts["lyapunov"]["wrap_heading"] == "off"
    assert opts["zero"]["action_mode"] == "acceleration" and opts["lyapunov"]["action_mode"] == "residual"
    assert opts["lyapunov"]["speed_guard"] == mm_envs.envs.EnvConfig(action_mode="residual").speed_guard


def test_the_out_directory_is_checked_first_and_never_mixed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["benchmark", "lyapunov", "--episodes", "1", "--suites", "random1", "random2", "--time-limit", "1"]
    argv += ["--no-progress"]
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main([*argv, "--out", str(blocker)]) == 2  # at once, before any episode
    assert "--out" in capsys.readouterr().err
    out = tmp_path / "bench"
    assert main([*argv, "--out", str(out)]) == 0
    assert (out / "trajectories_random2.png").is_file()
    assert main([*argv, "--out", str(out)]) == 2
    assert "holds a benchmark already" in capsys.readouterr().err
    argv1 = ["benchmark", "lyapunov", "--episodes", "1", "--suites", "random1", "--time-limit", "1", "--no-progress"]
    assert main([*argv1, "--out", str(out), "--overwrite"]) == 0
    assert not (out / "trajectories_random2.png").exists(), "the old run's files are gone"
    assert set(json.loads((out / "benchmark.json").read_text())["suites"]) == {"random1"}


def test_a_run_of_skipped_policies_fails_and_sys_exit_is_a_skip(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "quitter.py").write_text("import sys\n\ndef steer(obs):\n    sys.exit(0)\n")
    code = (  # as the console script runs: the working directory is not on sys.path
        "import os, sys\nsys.path[:] = [p for p in sys.path if p not in ('', os.getcwd())]\n"
        "from mm_envs.cli import main\n"
        "sys.exit(main(['benchmark', 'quitter:steer', '--episodes', '1', '--suites', 'random1', '--no-plots', "
        "'--no-progress', '--out', 'bench']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's mm_envs; quitter is found in the cwd
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 1, res.stderr[-2000:]
    assert "every policy was skipped on every suite" in res.stderr
    reason = json.loads((tmp_path / "bench" / "benchmark.json").read_text())["suites"]["random1"]["policies"]["steer"]
    assert reason == {"skipped": "RuntimeError: steer called sys.exit(0)"}


def test_a_skip_reason_of_several_lines_stays_in_its_table_cell() -> None:
    from baselines.report import markdown_table

    res = {
        "seed": 0,
        "episodes": 1,
        "chunk": None,
        "suites": {"random1": {"policies": {"x": {"skipped": "E: a\nb | c"}}}},
    }
    row = [line for line in markdown_table(res).splitlines() if line.startswith("| random1 | x |")]
    assert row == ["| random1 | x | skipped: E: a b / c |" + " |" * 7]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--episodes", "100000000"], "at most 100,000 random starts"),
        (["--time-limit", "1e9"], "at most 1,000,000"),
        (["--time-limit", "nan"], "--time-limit"),
    ],
)
def test_work_is_bounded_before_it_starts(tmp_path: Path, capsys, argv: list[str], needle: str) -> None:
    assert main(["benchmark", "lyapunov", *argv, "--no-progress", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err, err


def test_the_benchmark_runs_a_bay_alone_and_refuses_dropout(tmp_path: Path) -> None:
    kw = dict(episodes=2, seed=0, progress=False, time_limit=2.0)
    res, _ = run_benchmark(["lyapunov"], out=tmp_path, suites=("random2", "random2[mm2]"), **kw)
    alone = res["suites"]["random2[mm2]"]
    assert alone["episodes"] == 2 and alone["policies"]["lyapunov"]["n_robots"] == 1
    assert "random2[mm2]" in (tmp_path / "benchmark.md").read_text()
    with pytest.raises(ValueError, match="robot_dropout=0.3: evaluation runs every robot of a suite"):
        run_benchmark(["lyapunov"], out=None, suites=("random2",), robot_dropout=0.3, **kw)
