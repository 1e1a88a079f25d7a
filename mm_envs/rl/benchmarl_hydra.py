"""The BenchMARL tasks from BenchMARL's Hydra command line (the ``marl`` extra).

Run as BenchMARL's ``benchmarl/run.py`` runs, with any of its algorithm, model and
experiment configs and overrides::

    python -m mm_envs.rl.benchmarl_hydra algorithm=mappo task=mm_envs/random2 \\
        experiment.max_n_frames=12000 "experiment.loggers=[csv]" task.time_limit=40

The tasks are ``mm_envs/scenario1``, ``mm_envs/scenario2``, ``mm_envs/random1``,
``mm_envs/random2`` and ``mm_envs/random4`` (:class:`~mm_envs.rl.benchmarl.MMParkingTask`);
their Hydra configs (``task/mm_envs/<scenario>.yaml``, :data:`~mm_envs.rl.benchmarl.DEFAULT_CONFIG`)
ship in the package, in :data:`CONFIG_SEARCHPATH`. A task override ``task.KEY=VALUE`` is an
:class:`~mm_envs.envs.config.EnvConfig` keyword; a key the YAML does not list is added (the
entry point passes it to Hydra as ``++task.KEY=VALUE``), and an unknown key or a bad value is
one line on stderr and exit status 2.

BenchMARL finds a task of its Hydra configs through one dict, ``benchmarl.environments.
task_config_registry`` (``"<env>/<task>"`` -> task enum member), which it fills at import from
its own list of environments; it has no hook for tasks of other packages, so importing this
module adds its entries (one per task of MMParkingTask) to that dict, and nothing else of BenchMARL is changed.

BenchMARL's own script sees the tasks with two overrides, the search path and a Hydra callback
(:class:`MMParkingTasks`, whose import fills the registry before the job runs; it also checks
the task overrides)::

    python -m benchmarl.run algorithm=mappo task=mm_envs/random2 \\
        "hydra.searchpath=[pkg://mm_envs.rl.benchmarl_conf]" \\
        +hydra.callbacks.mm_envs._target_=mm_envs.rl.benchmarl_hydra.MMParkingTasks \\
        +task.time_limit=40

(there a key the YAML does not list needs Hydra's ``+``). This entry point adds exactly those
two overrides and runs BenchMARL's ``benchmarl.run.hydra_experiment``.
"""

from __future__ import annotations

import re
import sys
import warnings
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from mm_envs.core._extras import require
from mm_envs.envs.config import EnvConfig
from mm_envs.rl.benchmarl import MMParkingTask, MMParkingTaskClass

_omegaconf = require("omegaconf", "marl", "mm_envs.rl.benchmarl_hydra")
_callback = require("hydra.experimental.callback", "marl", "mm_envs.rl.benchmarl_hydra")
_environments = require("benchmarl.environments", "marl", "mm_envs.rl.benchmarl_hydra")
_run = require("benchmarl.run", "marl", "mm_envs.rl.benchmarl_hydra")

__all__ = [
    "CONFIG_SEARCHPATH",
    "ENV_NAME",
    "TASKS",
    "MMParkingTasks",
    "UsageError",
    "check_task",
    "hydra_arguments",
    "main",
]

ENV_NAME = "mm_envs"  # the task group's directory: task=mm_envs/<scenario>

# the package's Hydra configs (task/mm_envs/*.yaml), searched after BenchMARL's own
CONFIG_SEARCHPATH = "pkg://mm_envs.rl.benchmarl_conf"

# BenchMARL's loader splits "<env>/<task>" and looks the whole string up in the registry
TASKS: dict[str, MMParkingTask] = {f"{ENV_NAME}/{task.name.lower()}": task for task in MMParkingTask}
_environments.task_config_registry.update(TASKS)

# by its module's name, also when this module runs as __main__
_CALLBACK = f"+hydra.callbacks.{ENV_NAME}._target_=mm_envs.rl.benchmarl_hydra.MMParkingTasks"
_PROG = "python -m mm_envs.rl.benchmarl_hydra"
_OPTIONS = frozenset(f.name for f in fields(EnvConfig))
# a task override: task.KEY=..., task.KEY.SUB=..., +task.KEY=..., ++task.KEY=..., ~task.KEY
_TASK_OVERRIDE = re.compile(r"^(?P<prefix>\+{0,2}|~)task\.(?P<key>[^.=]+)(?P<rest>[.=].*)?$")


class UsageError(ValueError):
    """A command line or a task config the tasks refuse; the message is one line."""


def check_task(choice: str, config: dict[str, Any]) -> MMParkingTaskClass:
    """The task ``choice`` of ``config``, validated as the env options are.

    :param choice: the task's name on the command line (``"mm_envs/random2"``).
    :param config: the task's composed config (``EnvConfig`` keywords).
    :raises UsageError: a keyword that is no ``EnvConfig`` option or a bad value, named.
    """
    try:
        return TASKS[choice].get_task(config)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"task={choice}: {exc}") from None


class MMParkingTasks(_callback.Callback):
    """A Hydra callback: its import registers the tasks (module docstring), and before each
    job it checks an mm-envs task's config, so that a bad override is one line on stderr and
    exit status 2, not a traceback from inside BenchMARL."""

    def on_job_start(self, config: Any, **kwargs: Any) -> None:
        """Check the job's task, if it is one of :data:`TASKS`.

        :param config: the job's composed config, with its ``hydra`` node.
        :param kwargs: Hydra's other arguments (the task function).
        """
        choice = config.hydra.runtime.choices.get("task")
        if choice not in TASKS:
            return
        try:
            check_task(choice, _omegaconf.OmegaConf.to_container(config.task, resolve=True))
        except UsageError as exc:
            print(exc, file=sys.stderr)
            raise SystemExit(2) from None
        # BenchMARL warns that it has no TaskConfig dataclass to type-check the task with;
        # the check above is that type check
        warnings.filterwarnings("ignore", message="TaskConfig python dataclass not found", category=UserWarning)


def hydra_arguments(argv: Sequence[str]) -> list[str]:
    """BenchMARL's command line for ``argv``: the search path and the callback added, and the
    task overrides of an mm-envs task checked and made ``++task.KEY`` (add or override).

    :param argv: the arguments after the program's name.
    :raises UsageError: an unknown option of an mm-envs task, or a search path of the user's.
    """
    args = list(argv)
    for arg in args:
        if arg.startswith(("hydra.searchpath=", "+hydra.searchpath=", "++hydra.searchpath=")):
            raise UsageError(
                f"{arg!r}: this entry point sets hydra.searchpath to BenchMARL's configs plus {CONFIG_SEARCHPATH}; "
                "to search more directories, run python -m benchmarl.run with the overrides of docs/environments.md"
            )
    choice = next((a.split("=", 1)[1] for a in args if a.startswith("task=")), "")
    # one task, or a sweep of them (-m task=mm_envs/random1,mm_envs/random2): all of them mm-envs tasks
    ours = all(name in TASKS for name in choice.split(","))
    out = []
    for arg in args:
        match = _TASK_OVERRIDE.match(arg)
        if ours and match:
            key = match["key"]
            if key not in _OPTIONS:
                raise UsageError(f"{arg!r}: task={choice} has no option {key!r}; the options: {sorted(_OPTIONS)}")
            if match["prefix"] == "" and "=" in arg:  # task.KEY=... and task.KEY.SUB=...
                arg = "++" + arg
        out.append(arg)
    return [*out, f"hydra.searchpath=[{CONFIG_SEARCHPATH}]", _CALLBACK]


def main(argv: Sequence[str] | None = None) -> None:
    """Run BenchMARL's ``hydra_experiment`` on ``argv`` (:func:`hydra_arguments`).

    :param argv: the arguments after the program's name; ``None`` for ``sys.argv[1:]``.
    """
    args = sys.argv[1:] if argv is None else argv
    try:
        hydra_args = hydra_arguments(args)
    except UsageError as exc:
        print(f"{_PROG}: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    # hydra.main reads its command line from sys.argv
    sys.argv = [sys.argv[0], *hydra_args]
    _run.hydra_experiment()


if __name__ == "__main__":
    main()
