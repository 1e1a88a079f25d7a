"""The BenchMARL tasks from BenchMARL's Hydra command line (mm_envs.rl.benchmarl_hydra)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("benchmarl")
pytest.importorskip("hydra")
import benchmarl  # noqa: E402
import yaml  # noqa: E402
from benchmarl.environments import task_config_registry  # noqa: E402
from benchmarl.hydra_config import load_task_config_from_hydra  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

import mm_envs  # noqa: E402
from mm_envs.envs.config import EnvConfig  # noqa: E402
from mm_envs.rl.benchmarl import DEFAULT_CONFIG, MMParkingTask  # noqa: E402
from mm_envs.rl.benchmarl_hydra import (  # noqa: E402
    TASKS,
    MMParkingTasks,
    UsageError,
    hydra_arguments,
)

BENCHMARL_CONF = str(Path(benchmarl.__file__).parent / "conf")
TASK_CONFS = Path(mm_envs.__file__).parent / "rl" / "benchmarl_conf" / "task" / "mm_envs"
# this checkout's mm_envs in the subprocesses, torch on one thread (tests/conftest.py)
ENV = {**os.environ, "PYTHONPATH": str(Path(mm_envs.__file__).parents[1]), "OMP_NUM_THREADS": "1"}
TINY = [
    "experiment.max_n_iters=1",
    "experiment.max_n_frames=null",
    "experiment.on_policy_collected_frames_per_batch=200",
    "experiment.on_policy_n_envs_per_worker=2",
    "experiment.on_policy_n_minibatch_iters=1",
    "experiment.on_policy_minibatch_size=100",
    "experiment.loggers=[]",
    "experiment.evaluation=false",
    "experiment.render=false",
]
# BenchMARL's own script, with the overrides docs/environments.md gives
BENCHMARL_RUN = [
    "-m",
    "benchmarl.run",
    "hydra.searchpath=[pkg://mm_envs.rl.benchmarl_conf]",
    "+hydra.callbacks.mm_envs._target_=mm_envs.rl.benchmarl_hydra.MMParkingTasks",
]


def _compose(*overrides: str):
    """The job's config as the entry point composes it (with its hydra node)."""
    with initialize_config_dir(config_dir=BENCHMARL_CONF, version_base=None):
        return compose(config_name="config", overrides=hydra_arguments(overrides), return_hydra_config=True)


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=900, cwd=cwd, env=ENV)


def test_the_entry_point_runs_mappo_on_random2(tmp_path: Path) -> None:
    proc = _run(["-m", "mm_envs.rl.benchmarl_hydra", "algorithm=mappo", "task=mm_envs/random2", *TINY], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Algorithm: mappo, Task: mm_envs/random2" in proc.stdout
    # Hydra wrote its outputs in the working directory, with the task's config
    (saved,) = tmp_path.glob("outputs/*/*/.hydra/config.yaml")
    assert yaml.safe_load(saved.read_text())["task"] == DEFAULT_CONFIG


def test_benchmarl_run_sees_the_tasks(tmp_path: Path) -> None:
    proc = _run([*BENCHMARL_RUN, "algorithm=ippo", "task=mm_envs/scenario2", "+task.time_limit=5", *TINY], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (saved,) = tmp_path.glob("outputs/*/*/.hydra/config.yaml")
    assert yaml.safe_load(saved.read_text())["task"] == {**DEFAULT_CONFIG, "time_limit": 5}


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["-m", "mm_envs.rl.benchmarl_hydra", "task.time_limit=-1"], "time_limit must be a positive finite number"),
        (["-m", "mm_envs.rl.benchmarl_hydra", "task.time_limt=40"], "has no option 'time_limt'"),
        (["-m", "mm_envs.rl.benchmarl_hydra", "task.action_mode=fast"], "action_mode"),
        ([*BENCHMARL_RUN, "+task.time_limt=40"], "unexpected keyword argument 'time_limt'"),
    ],
    ids=["value", "key", "choice", "benchmarl-run"],
)
def test_a_bad_override_is_one_line(args: list[str], named: str, tmp_path: Path) -> None:
    proc = _run([*args, "algorithm=mappo", "task=mm_envs/random2"], tmp_path)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and named in lines[0], proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_the_registry_and_the_shipped_configs_name_every_task() -> None:
    assert set(TASKS) == {f"mm_envs/{task.name.lower()}" for task in MMParkingTask}
    assert {p.stem for p in TASK_CONFS.glob("*.yaml")} == {task.name.lower() for task in MMParkingTask}
    for name, task in TASKS.items():
        assert task_config_registry[name] is task
        # the shipped YAML is the task's default config
        assert yaml.safe_load((TASK_CONFS / f"{name.split('/')[1]}.yaml").read_text()) == DEFAULT_CONFIG


@pytest.mark.parametrize("member", list(MMParkingTask), ids=lambda m: m.name)
def test_every_task_name_resolves_to_its_scenario(member: MMParkingTask) -> None:
    name = f"mm_envs/{member.name.lower()}"
    cfg = _compose("algorithm=mappo", f"task={name}")
    assert cfg.hydra.runtime.choices.task == name
    task = load_task_config_from_hydra(cfg.task, name)
    assert task.name == member.name
    assert task.config == {**DEFAULT_CONFIG, "scenario": member.name.lower()}
    env = task.get_env_fun(1, True, 0, "cpu")()
    assert env._env.config.scenario == member.name.lower()
    family = mm_envs.core.generate.family_of(member.name.lower())  # the layout families' tasks
    assert env._env.n == (family.robots if family else mm_envs.load_scenario(member.name.lower()).n_robots)


def test_a_task_override_reaches_the_env() -> None:
    cfg = _compose("algorithm=mappo", "task=mm_envs/random2", "task.time_limit=5", "task.action_mode=acceleration")
    MMParkingTasks().on_job_start(cfg)  # accepted
    task = load_task_config_from_hydra(cfg.task, "mm_envs/random2")
    env = task.get_env_fun(1, True, 0, "cpu")()
    assert env._env.config.time_limit == 5 and env._env.config.action_mode == "acceleration"
    assert task.max_steps(env) == env._env.config.step_limit == round(5 / env._env.config.dt)


def test_overrides_of_other_tasks_pass_unchanged() -> None:
    args = ["algorithm=mappo", "task=vmas/balance", "task.n_agents=3"]
    assert hydra_arguments(args)[:3] == args
    # an mm-envs task's override becomes add-or-override; +, ++ and ~ stay as written
    assert hydra_arguments(["task=mm_envs/random1", "task.dt=0.1", "+task.substeps=2"])[1:3] == [
        "++task.dt=0.1",
        "+task.substeps=2",
    ]
    # a sweep of mm-envs tasks (-m) takes the same overrides
    assert hydra_arguments(["task=mm_envs/random1,mm_envs/random2", "task.dt=0.1"])[1] == "++task.dt=0.1"
    with pytest.raises(UsageError, match="no option 'dtt'"):
        hydra_arguments(["task=mm_envs/random1,mm_envs/random2", "task.dtt=0.1"])
    assert hydra_arguments(["task=mm_envs/random1,vmas/balance", "task.dt=0.1"])[1] == "task.dt=0.1"
    with pytest.raises(UsageError, match="hydra.searchpath"):
        hydra_arguments(["task=mm_envs/random1", "hydra.searchpath=[file:///tmp]"])


def test_a_nested_override_reaches_the_env() -> None:
    cfg = _compose(
        "algorithm=mappo", "task=mm_envs/random1", "task.reward_weights.parking=5", "task.action_scale=[1,2,3,4]"
    )
    task = load_task_config_from_hydra(cfg.task, "mm_envs/random1")
    config = task.get_env_fun(1, True, 0, "cpu")()._env.config
    assert (
        config.reward_weights.parking == 5 and config.reward_weights.violation == EnvConfig().reward_weights.violation
    )  # the others stay
    assert config.action_scale == (1, 2, 3, 4)


def test_the_callback_refuses_a_bad_value_with_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _compose("algorithm=mappo", "task=mm_envs/random4", "task.robot_dropout=2.0")
    with pytest.raises(SystemExit) as exc:
        MMParkingTasks().on_job_start(cfg)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("task=mm_envs/random4: ") and "robot_dropout" in err and "\n" not in err
    assert OmegaConf.select(cfg, "task.robot_dropout") == 2.0


def test_without_hydra_the_import_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['hydra'] = None\n"  # Hydra not installed
        "from mm_envs.core._extras import MissingExtraError\n"
        "try:\n    import mm_envs.rl.benchmarl_hydra\n"
        "except MissingExtraError as exc:\n    print(exc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=ENV)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "mm_envs.rl.benchmarl_hydra needs hydra" in proc.stdout and 'pip install "mm-envs[marl]"' in proc.stdout
