"""The command line: ``python -m mm_envs.cli`` / ``python -m mm_envs`` / ``mm-envs``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mm_envs
from mm_envs import cli

TIMEOUT = 180  # a fresh process may compile the numba kernels first (~20 s)
PNGS = ("trajectory.png", "lyapunov.png", "controls.png", "angles.png")


def run(*args: str, module: str = "mm_envs.cli") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=TIMEOUT)


def table_rows(stdout: str, names: tuple[str, ...]) -> dict[str, list[str]]:
    """The rows of the per-robot table, keyed by robot name."""
    rows = {}
    for line in stdout.splitlines():
        fields = line.split()
        if fields and fields[0] in names:
            rows[fields[0]] = fields
    return rows


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path_factory.mktemp("cli") / "run1"
    proc = run("simulate", "scenario1", "--duration", "30", "--out", str(out))
    return proc, out


def test_simulate_exit_code_and_table(simulated: tuple[subprocess.CompletedProcess, Path]) -> None:
    proc, _ = simulated
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    rows = table_rows(proc.stdout, ("mm1", "mm2"))
    assert set(rows) == {"mm1", "mm2"}, proc.stdout
    for name, fields in rows.items():
        assert fields[1] == "yes", f"{name} not reported parked: {fields}"
        assert 0.0 < float(fields[2]) < 30.0  # parking time [s]


def test_simulate_writes_files(simulated: tuple[subprocess.CompletedProcess, Path]) -> None:
    proc, out = simulated
    assert proc.returncode == 0, proc.stderr
    for name in ("trajectory.npz", "summary.json", *PNGS):
        f = out / name
        assert f.is_file() and f.stat().st_size > 0, name
        assert f"wrote {f}" in proc.stdout, f"path of {name} not printed"
    for name in PNGS:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["all_parked"] is True
    assert summary["scenario"] == "scenario1"
    assert [r["name"] for r in summary["robots"]] == ["mm1", "mm2"]
    assert summary["duration"] == pytest.approx(30.0)
    data = np.load(out / "trajectory.npz")
    assert data["states"].shape == (601, 2, 9)  # 30 s at the default dt = 0.05 s
    assert np.all(np.isfinite(data["states"]))


def test_bad_scenario_path_exit_code_2(tmp_path: Path) -> None:
    missing = tmp_path / "no_such_dir" / "nothing.toml"
    proc = run("simulate", str(missing), "--duration", "1")
    assert proc.returncode == 2
    assert str(missing) in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0, "expected a one-line message"


def test_unknown_bundled_name_exit_code_2() -> None:
    proc = run("simulate", "scenario_that_does_not_exist", "--duration", "1")
    assert proc.returncode == 2
    assert "scenario_that_does_not_exist" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_malformed_scenario_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    text = (Path(mm_envs.__file__).parent / "scenarios" / "scenario1.toml").read_text()
    bad.write_text(text.replace("width = 28.0", "width = -28.0"))
    assert cli.main(["simulate", str(bad), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "workspace.width" in err and str(bad) in err


def test_integration_error_exit_code_2(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def fail(scenario, duration, dt):
        raise mm_envs.IntegrationError(1, 3.25, np.zeros((2, 9)), "test")

    monkeypatch.setattr(mm_envs, "simulate", fail)
    assert cli.main(["simulate", "scenario1"]) == 2
    err = capsys.readouterr().err
    assert "integration failed at t = 3.25" in err


def test_no_plot_and_options_in_process(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "np"
    assert cli.main(["simulate", "scenario1", "--duration", "2", "--dt", "0.1", "--out", str(out), "--no-plots"]) == 0
    stdout = capsys.readouterr().out
    assert (out / "trajectory.npz").is_file() and (out / "summary.json").is_file()
    assert not any((out / p).exists() for p in PNGS)
    assert np.load(out / "trajectory.npz")["times"].shape == (21,)
    rows = table_rows(stdout, ("mm1", "mm2"))
    assert rows["mm1"][1] == "no"  # 2 s is far too short to park
    # --strict turns "not every robot parked" into exit code 1
    assert cli.main(["simulate", "scenario1", "--duration", "2", "--strict"]) == 1


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "scenario1", "--duration", "-5"],
        ["simulate", "scenario1", "--dt", "abc"],
        ["simulate"],
        ["no-such-command"],
        [],
    ],
)
def test_usage_errors_exit_code_2(args: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        code = cli.main(args)
        raise SystemExit(code)
    assert exc.value.code == 2


def test_dt_larger_than_duration(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["simulate", "scenario1", "--duration", "1", "--dt", "2"]) == 2
    assert "--dt" in capsys.readouterr().err


def test_scenarios_command_via_python_m_mm_envs() -> None:
    proc = run("scenarios", module="mm_envs")
    assert proc.returncode == 0, proc.stderr
    listed = proc.stdout.split()
    assert "scenario1" in listed and "scenario2" in listed
    assert listed == mm_envs.bundled_scenarios()


def test_help_is_light() -> None:
    proc = run("--help")
    assert proc.returncode == 0
    assert "simulate" in proc.stdout and "scenarios" in proc.stdout
    code = "import sys, mm_envs.cli; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=TIMEOUT).returncode == 0


def test_subcommands_are_extensible(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "hello_command.py").write_text(
        "def add_arguments(p):\n    p.add_argument('--who', default='world')\n\n"
        "def run(args):\n    print(f'hello {args.who}')\n    return 0\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    hello = cli.Command("hello", "hello_command", "say hello", "Say hello.")
    monkeypatch.setattr(cli, "COMMANDS", [*cli.COMMANDS, hello])
    assert cli.main(["hello", "--who", "2MM"]) == 0
    assert capsys.readouterr().out.strip() == "hello 2MM"


def _modules_after(code: str, cwd: Path | None = None) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``code`` (SystemExit caught)."""
    probe = (
        "import sys\ntry:\n" + "".join(f"    {line}\n" for line in code.splitlines()) + "except SystemExit:\n    pass\n"
        "print('MODULES ' + ' '.join(sorted(sys.modules)))"
    )
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return set(proc.stdout.rsplit("MODULES ", 1)[1].split())  # (after a --help text)


HEAVY = ("numba", "torch", "stable_baselines3", "matplotlib", "ray", "benchmarl")


@pytest.mark.parametrize("argv", [["--help"], [], ["--version"], *([c.name, "--help"] for c in cli.COMMANDS)])
def test_help_imports_no_kernels_nor_torch(argv: list[str]) -> None:
    loaded = _modules_after(f"from mm_envs.cli import main\nmain({argv!r})")
    assert not [m for m in loaded if m.split(".")[0] in HEAVY], argv
    if argv[:1] not in (["--help"], [], ["--version"]):
        others = {c.module for c in cli.COMMANDS if c.name != argv[0]}
        assert not others & loaded, "only the chosen command's module is imported"


def test_core_commands_never_import_baselines(tmp_path: Path) -> None:
    # a project folder named baselines/ (OpenAI Baselines has the name) must not break them
    (tmp_path / "baselines").mkdir()
    (tmp_path / "baselines" / "__init__.py").write_text("raise ImportError('a foreign baselines package')\n")
    env = {**os.environ, "PYTHONPATH": str(Path(mm_envs.__file__).parents[1])}  # this checkout's mm_envs
    proc = subprocess.run(
        [sys.executable, "-m", "mm_envs", "scenarios"],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=tmp_path,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == mm_envs.bundled_scenarios()
    loaded = _modules_after("from mm_envs.cli import main\nmain(['simulate', 'scenario1', '--duration', '0.5'])")
    assert "mm_envs.core" in loaded and not [m for m in loaded if m.split(".")[0] == "baselines"]


def test_unwritable_out_exit_code_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    assert cli.main(["simulate", "scenario1", "--duration", "1", "--out", str(blocker), "--no-plots"]) == 2
    captured = capsys.readouterr()
    assert str(blocker) in captured.err
    assert "mm1" in captured.out  # the table is still printed


# ---------------------------------------------------------------- user errors: one line, exit 2


def _user_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run the CLI in-process; it must exit 2 with one message on stderr (a scenario's
    problems one per line under it) and no traceback."""
    code = cli.main(list(argv))
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and lines[0].startswith(f"mm-envs {argv[0]}: error: "), err
    assert all(line.startswith("  - ") for line in lines[1:]), err
    return err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (("simulate", "scenario1", "--dt", "1e-7"), "at most 1,000,000"),
        (("simulate", "scenario1", "--dt", "1e-300"), "at most 1,000,000"),
        (("simulate", "scenario1", "--duration", "1e300"), "at most 1,000,000"),
        (("render", "scenario1", "--out", "out/x"), "--out"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], argv: tuple[str, ...], needle: str):
    assert needle in _user_error(capsys, *argv)


def test_simulate_of_a_non_utf8_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "x.toml"
    p.write_bytes(b"name = '\xff'\n")
    assert "not UTF-8" in _user_error(capsys, "simulate", str(p))


def test_render_with_a_negative_seed_exits_2() -> None:
    proc = run("render", "random1", "--seed", "-1")
    assert proc.returncode == 2 and "--seed" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_render_of_an_unsampleable_random_start_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (Path(mm_envs.__file__).parent / "scenarios" / "random1.toml").read_text(encoding="utf-8")
    text = text.replace("max_tries = 100000", "max_tries = 3").replace("margin = 0.05", "margin = 1e6")
    p = tmp_path / "hopeless.toml"
    p.write_text(text, encoding="utf-8")
    assert "no random start" in _user_error(capsys, "render", str(p), "--out", str(tmp_path / "x.gif"))


@pytest.mark.parametrize("command", ["benchmark", "render", "roa"])
def test_the_help_of_checkpoint_loaders_says_they_run_code(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "can run code stored in" in text and "trust" in text


@pytest.mark.parametrize(
    ("command", "old", "new", "dest", "value"),
    [
        (["simulate", "scenario1"], ["--no-plot"], "--no-plots", "no_plots", True),
        (["roa", "random1"], ["--vs", "zero"], "--compare", "vs", "zero"),
        (["render", "random1"], ["--duration", "2.5"], "--time-limit", "time_limit", 2.5),
        (["benchmark", "lyapunov"], ["--seed", "3"], "--suite-seed", "suite_seed", 3),
    ],
)
def test_a_renamed_flags_old_spelling_still_works_and_says_which_replaces_it(
    command: list[str], old: list[str], new: str, dest: str, value: object, capsys
) -> None:
    parser = cli.build_parser(command[0])
    args = parser.parse_args([*command, *old])
    err = capsys.readouterr().err
    assert getattr(args, dest) == value
    assert f"{old[0]} is deprecated and will be removed in 0.8; use {new}" in err
    # the new spelling sets the same value, silently; the old one is not in --help
    new_args = parser.parse_args([*command, new, *old[1:]])
    assert getattr(new_args, dest) == value and capsys.readouterr().err == ""
    with pytest.raises(SystemExit):
        parser.parse_args([*command, "--help"])
    shown = capsys.readouterr().out
    assert new in shown and f"{old[0]} " not in shown.replace(new, "")
