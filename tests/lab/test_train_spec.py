"""The run spec of ``mm-envs train``: one declaration of its flags, their validation, its file,
its command line, and the light registry of backends."""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.train import BACKENDS, RunSpec
from baselines.train.spec import ALGOS, EvalSpec, add_flags

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numba", "yaml", "torch", "stable_baselines3", "benchmarl", "torchrl", "ray", "mm_envs")
# what `import mm_envs` itself loads (the env ids' registration), the atomic writes and the
# commands' shared argument types (the standard library only): no kernels
LIGHT = ("mm_envs", "mm_envs._io", "mm_envs.envs", "mm_envs.envs.registration", "mm_envs.commands")
LIGHT += ("mm_envs.commands.argtypes",)


def _parse(*argv: str) -> RunSpec:
    p = argparse.ArgumentParser()
    add_flags(p)
    return RunSpec.from_args(p.parse_args(list(argv)))


def test_the_registry_spec_and_parser_import_nothing_heavy() -> None:
    """The command line builds its parser from baselines.train: no numba, torch, SB3,
    BenchMARL, Ray or mm_envs kernels until a run starts (numpy may load, with gymnasium's
    registration of the env ids)."""
    code = (
        "import sys, argparse, baselines.train, baselines.train.spec, baselines.train.cli as c; "
        "c.add_arguments(argparse.ArgumentParser()); "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} and m not in {LIGHT!r}))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_registry_entries_name_backend_classes() -> None:
    assert set(BACKENDS) == set(ALGOS)
    for name, entry in BACKENDS.items():
        module, _, cls = entry.partition(":")
        assert module == f"baselines.train.{name}" and cls.endswith("Backend")


def test_flags_keep_their_names_and_defaults() -> None:
    """Every flag mm-envs train had keeps its name and default (the README's commands)."""
    spec = _parse()
    assert spec == RunSpec()
    assert (spec.backend, spec.algo, spec.env, spec.residual, spec.seed, spec.out) == (
        "sb3",
        None,
        None,
        True,
        0,
        "runs/train",
    )
    assert (spec.checkpoint_every, spec.torch_threads, spec.eval, spec.time_limit_s) == (
        100_000,
        1,
        EvalSpec(None, None, 1),
        None,
    )
    spec = _parse(
        "--backend", "rllib", "--algo", "appo", "--scenario", "random4", "--seed", "3", "--total-timesteps", "500",
        "--n-envs", "2", "--out", "o", "--resume", "ck", "--checkpoint-every", "0", "--eval-every", "10",
        "--eval-episodes", "3", "--eval-seed", "5", "--wall-time", "1.5", "--no-progress",
        "--num-env-runners", "0", "--address", "auto", "--hyperparams", "training.lr=1e-4", "model.fcnet_hiddens=[64,64]",
    )  # fmt: skip
    assert spec == RunSpec(
        backend="rllib", algo="appo", scenario="random4", seed=3, total_steps=500, n_envs=2, out="o", resume="ck",
        checkpoint_every=0, eval=EvalSpec(10, 3, 5), time_limit_s=1.5, progress=False, num_env_runners=0,
        address="auto", hyperparams={"training": {"lr": 1e-4}, "model": {"fcnet_hiddens": [64, 64]}},
    )  # fmt: skip
    assert _parse("--no-residual", "--algo", "sac").residual is False


def test_to_argv_parses_back_to_the_same_spec() -> None:
    for spec in (
        RunSpec(
            algo="sac", env="mm_parking_v1", scenario="random1,random4", total_steps=9, n_envs=2, time_limit_s=0.25
        ),
        RunSpec(
            residual=False, seed=4, eval=EvalSpec(100, 7, 2), hyperparams={"learning_rate": 3e-4, "ent_coef": "auto"}
        ),
        RunSpec(backend="rllib", num_env_runners=3, address="ray://h:1", hyperparams={"training": {"lr": 0.1}}),
        RunSpec(backend="benchmarl", algo="mappo", scenario="random4", torch_threads=2, progress=False, verbose=1),
    ):
        assert _parse(*spec.to_argv()) == spec, spec.to_argv()
    argv = RunSpec(backend="benchmarl", algo="masac", scenario="random2").to_argv()
    assert argv[:6] == ["--backend", "benchmarl", "--algo", "masac", "--scenario", "random2"]
    assert "--residual" not in argv and "--checkpoint-every" not in argv  # flags benchmarl does not take


def test_to_file_and_from_file(tmp_path: Path) -> None:
    spec = RunSpec(algo="sac", out=str(tmp_path), eval=EvalSpec(5, 6, 7), hyperparams={"a": {"b": [1, 2]}})
    path = spec.to_file()
    assert path == tmp_path / "run_spec.json"
    assert RunSpec.from_file(tmp_path) == spec
    data = json.loads(path.read_text())
    assert data["eval"] == {"every": 5, "episodes": 6, "seed": 7} and set(data) == {
        f.name for f in dataclasses.fields(RunSpec)
    }
    path.write_text(json.dumps({**data, "colour": "red", "eval": {"every": 1, "often": 2}}))
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['colour', 'eval.often'\]"):
        RunSpec.from_file(tmp_path)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--wall-time", "nan"), "time_limit_s (--wall-time) must be a finite number >= 0, got nan"),
        (("--wall-time", "inf"), "time_limit_s (--wall-time) must be a finite number"),
        (("--wall-time", "-1"), "time_limit_s (--wall-time) must be a finite number >= 0, got -1.0"),
        (("--seed", "-1"), "seed (--seed) must be an integer >= 0, got -1"),
        (("--total-timesteps", "0"), "total_steps (--total-timesteps) must be an integer >= 1, got 0"),
        (("--eval-every", "-5"), "eval.every (--eval-every) must be an integer >= 0, got -5"),
        (("--eval-episodes", "0"), "eval.episodes (--eval-episodes) must be an integer >= 1"),
        (("--n-envs", "0"), "n_envs (--n-envs) must be an integer >= 1"),
        (("--out", " "), "out (--out) must be a non-empty string"),
        (("--algo", "masac"), "--algo masac needs --backend benchmarl"),
        (("--backend", "benchmarl", "--algo", "sac"), "--algo sac needs --backend sb3 or rllib"),
        (("--no-residual", "--safety-filter"), "--safety-filter needs --residual"),
        (("--hyperparams", "lr"), "--hyperparams: 'lr' is not KEY=VALUE"),
        (("--hyperparams", "lr={a: 1}"), "--hyperparams lr: '{a: 1}' is not a JSON value or a bare word"),
        (("--hyperparams", "lr=NaN"), "--hyperparams lr: 'NaN' is not a finite number"),
        (("--hyperparams", "lr=-inf"), "--hyperparams lr: '-inf' is not a finite number"),
        (("--hyperparams", "net=[1, 1e999]"), "--hyperparams net: '[1, 1e999]' holds a number that is not finite"),
        (("--backend", "rllib", "--num-cpus", "2", "--address", "auto"), "--num-cpus is for a local Ray instance"),
    ],
)
def test_a_bad_value_is_one_message_naming_the_flag(argv: tuple[str, ...], message: str) -> None:
    with pytest.raises(ValueError) as err:
        _parse(*argv)
    assert message in str(err.value)


def test_the_cli_refuses_a_nan_time_limit_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from mm_envs.cli import main

    assert main(["train", "--wall-time", "nan"]) == 2
    err = capsys.readouterr().err
    assert "--wall-time" in err and "nan" in err and "Traceback" not in err and err.count("\n") == 1


def test_a_backend_refuses_a_flag_it_does_not_take_in_one_message() -> None:
    """The flags a backend does not take are refused, each named; a flag of one backend only
    says which (the refusal is the base class's, so no backend's stack is imported here)."""
    from baselines.train.common import Backend

    class Rllib(Backend):
        name, settings_from = "rllib", "its YAML"

    class Benchmarl(Backend):
        name, settings_from = "benchmarl", "its YAML"

    with pytest.raises(ValueError) as err:
        Rllib().accepts(RunSpec(backend="rllib", safety_filter=True, torch_threads=2))
    assert str(err.value) == "--safety-filter, --torch-threads: not taken by --backend rllib (its YAML)"
    with pytest.raises(ValueError) as err:
        Benchmarl().accepts(RunSpec(backend="benchmarl", address="auto", n_envs=4))
    assert (
        str(err.value)
        == "--address: taken by --backend rllib only; --n-envs: not taken by --backend benchmarl (its YAML)"
    )
    with pytest.raises(ValueError, match="--no-residual: not taken"):
        Benchmarl().accepts(RunSpec(backend="benchmarl", residual=False))
    with pytest.raises(ValueError, match="a spec of --backend sb3 given to the rllib backend"):
        Rllib().accepts(RunSpec())
    Rllib().accepts(RunSpec(backend="rllib", num_env_runners=2, n_envs=3, hyperparams={"training": {"lr": 1.0}}))
    assert Rllib().algos == ("ppo", "appo", "sac")
