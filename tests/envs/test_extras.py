"""Without an extra, each path that needs it says which one to install (one line, exit 2)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest


def _run(blocked: tuple[str, ...], body: str) -> subprocess.CompletedProcess:
    # a module set to None in sys.modules cannot be imported: as if it were not installed
    code = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in blocked) + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)


def test_import_needs_no_extra() -> None:
    res = _run(
        ("matplotlib", "torch", "stable_baselines3", "imageio", "tqdm", "yaml"),
        """
        import mm_envs, numpy as np
        env = mm_envs.parallel_env(scenario="scenario1")
        env.reset(seed=0)
        env.step({a: np.zeros(4) for a in env.agents})
        print("ok", "matplotlib" in sys.modules and sys.modules["matplotlib"] is not None)
        """,
    )
    assert res.returncode == 0 and res.stdout.split() == ["ok", "False"], res.stderr


def test_render_without_the_plot_extra_names_it() -> None:
    res = _run(
        ("matplotlib",),
        """
        import mm_envs
        from mm_envs.core._extras import MissingExtraError
        env = mm_envs.parallel_env(scenario="scenario1", render_mode="rgb_array")
        env.reset(seed=0)
        try:
            env.render()
        except MissingExtraError as exc:
            print(exc)
        """,
    )
    assert 'pip install "mm-envs[plot]"' in res.stdout, res.stdout + res.stderr


@pytest.mark.parametrize(
    ("blocked", "argv", "extra"),
    [
        (("matplotlib",), ["render", "scenario1", "--out", "OUT/x.gif"], "plot"),
        (("imageio",), ["render", "scenario1", "--out", "OUT/x.gif"], "plot"),
        (("torch",), ["train", "--out", "OUT/run", "--total-timesteps", "10"], "rl"),
    ],
)
def test_cli_without_an_extra_exits_2_naming_it(
    tmp_path, blocked: tuple[str, ...], argv: list[str], extra: str
) -> None:
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    res = _run(blocked, f"from mm_envs.cli import main\nsys.exit(main({argv!r}))\n")
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and f'pip install "mm-envs[{extra}]"' in res.stderr, res.stderr


def test_the_benchmark_of_the_reference_policies_needs_no_extra(tmp_path) -> None:
    """Without tqdm (the rl extra) the benchmark runs without a progress bar."""
    argv = ["benchmark", "zero", "--episodes", "1", "--suites", "random1", "--no-plots", "--out", str(tmp_path)]
    res = _run(("tqdm", "torch", "stable_baselines3"), f"from mm_envs.cli import main\nsys.exit(main({argv!r}))\n")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "benchmark.json").is_file()


@pytest.mark.parametrize(
    ("blocked", "module", "extra"),
    [
        (("benchmarl",), "mm_envs.rl.benchmarl", "marl"),
        (("torchrl",), "mm_envs.rl.benchmarl", "marl"),
        (("ray",), "mm_envs.rl.rllib", "ray"),
    ],
)
def test_stack_adapters_without_their_extra_name_it(blocked: tuple[str, ...], module: str, extra: str) -> None:
    res = _run(
        blocked,
        f"""
        from mm_envs.core._extras import MissingExtraError
        try:
            import {module}
        except MissingExtraError as exc:
            print(exc)
        """,
    )
    assert f'pip install "mm-envs[{extra}]"' in res.stdout, res.stdout + res.stderr


def test_import_mm_envs_does_not_import_torch() -> None:
    code = (
        "import sys, gymnasium as gym, mm_envs, mm_envs.cli; mm_envs.cli.build_parser(); "
        "gym.make('MMParkingRandom-v1').reset(seed=0); mm_envs.envs.parallel_env().reset(); "
        "sys.exit(int('torch' in sys.modules or 'stable_baselines3' in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=300).returncode == 0
