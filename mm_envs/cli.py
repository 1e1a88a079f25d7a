"""Command-line interface: ``mm-envs <command> ...`` (also ``python -m mm_envs``).

Commands (:data:`COMMANDS`; ``mm-envs COMMAND --help`` for the flags of each):

* ``simulate``, ``scenarios``: the closed-loop LbCS on a scenario, the bundled scenarios
  (:mod:`mm_envs.commands`; core install, nothing of ``baselines``);
* ``render``, ``train``, ``benchmark``, ``results``, ``plot-training``, ``roa``, ``sweep``:
  the lab (:mod:`baselines.commands`; training needs the ``rl``, ``marl`` or ``ray`` extra).

Each command is a module with ``add_arguments(parser)`` and ``run(args) -> int``. Only the
module of the command being parsed is imported (rl-baselines3-zoo's way), and it imports
numba, the kernels or torch only when it runs, so ``mm-envs --help`` and ``mm-envs
COMMAND --help`` start at once. Adding a command: write such a module and append a
:class:`Command` to :data:`COMMANDS`.

Exit codes: 0 success, 1 a simulation that ran but left some robot unparked (only with
``simulate --strict``), 2 a usage or input error (bad flag, bad scenario, failed
integration, unwritable output), reported as one message on stderr without a traceback,
130 interrupted, 141 stdout closed early.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NoReturn

from ._errors import loaded_user_errors
from .commands import EXIT_OK, EXIT_USAGE, CommandError

__all__ = ["COMMANDS", "Command", "CommandError", "build_parser", "main"]


@dataclass(frozen=True)
class Command:
    """One subcommand of ``mm-envs``.

    :param name: the subcommand.
    :param module: the module that defines ``add_arguments(parser)`` and ``run(args) -> int``.
    :param help: one line for ``mm-envs --help``.
    :param description: the text of ``mm-envs NAME --help``.
    :param user_errors: exceptions of ``run`` that are the user's mistakes (exit code 2,
        one line) besides the ones every command has (:func:`_is_user_error`).
    """

    name: str
    module: str
    help: str
    description: str
    user_errors: tuple[type[BaseException], ...] = ()


# the lab's commands report a bad value of a file or flag as ValueError / KeyError
_LAB_ERRORS = (ValueError, KeyError)

#: Every subcommand, in the order of ``mm-envs --help``.
COMMANDS: list[Command] = [
    Command(
        "simulate",
        "mm_envs.commands.simulate",
        "run the closed-loop Lyapunov controller on a scenario",
        "Run the closed-loop LbCS (2.1) + (3.11) on a scenario and print the per-robot summary.",
    ),
    Command(
        "scenarios",
        "mm_envs.commands.scenarios",
        "list the bundled scenarios",
        "List the scenarios bundled with the package.",
    ),
    Command(
        "render",
        "baselines.commands.render",
        "roll out a policy in the environment and write an animation",
        "Roll out a policy in the PettingZoo environment (mm_envs.parallel_env) and write an animation "
        "(GIF, or MP4 with imageio-ffmpeg). Policy 'lyapunov' is the LbCS itself (residual mode, zero action).",
        _LAB_ERRORS,
    ),
    Command(
        "train",
        "baselines.train.cli",
        "train an SB3 PPO/SAC, a BenchMARL MASAC/MAPPO or an RLlib PPO/APPO/SAC policy (residual on the "
        "Lyapunov controller by default)",
        "Train a stable-baselines3 PPO or SAC policy on MMParkingRandom-v1, MMParking-v1 or the multi-agent "
        "mm_parking_v1 (one shared policy; 'rl' extra), with --backend benchmarl a MASAC or MAPPO policy with a "
        "centralised critic on a BenchMARL task ('marl' extra), or with --backend rllib an RLlib PPO, APPO or SAC "
        "module shared by every robot, on a local Ray instance or a cluster ('ray' extra); hyperparameters from "
        "baselines/hyperparams/<algo>.yml (rllib_<algo>.yml). --from RUN_DIR repeats a run from its run_spec.json.",
        _LAB_ERRORS,
    ),
    Command(
        "benchmark",
        "baselines.commands.benchmark",
        "evaluate policies against the Lyapunov controller on a fixed seeded suite",
        "Evaluate policies (lyapunov, zero, random, checkpoints) on scenario1, scenario2 and random starts "
        "of 1, 2 and 4 robots; writes benchmark.json, benchmark.md and plots.",
        _LAB_ERRORS,
    ),
    Command(
        "results",
        "baselines.commands.results",
        "merge benchmark runs into one leaderboard (Markdown and a figure)",
        "Merge the benchmark.json of several runs into one leaderboard: OUT/leaderboard.md and "
        "OUT/leaderboard.png; --into FILE rewrites the generated section of FILE (docs/results.md).",
        _LAB_ERRORS,
    ),
    Command(
        "plot-training",
        "baselines.commands.plot_training",
        "learning curves of training runs (validation success against agent steps)",
        "Draw the validation success of training runs (their evaluations.json) against agent steps, "
        "one line per run, seeds of one configuration (NAME_s0, NAME_s1, ...) in one colour.",
        _LAB_ERRORS,
    ),
    Command(
        "roa",
        "baselines.commands.roa",
        "region-of-attraction map of a policy: which starts on a grid of positions and headings park",
        "Map from which starts a policy parks: a grid of one robot's platform positions x headings, the "
        "others at the scenario's start; writes roa.npz, roa.json and PNG maps (--compare B: the difference map).",
        _LAB_ERRORS,
    ),
    Command(
        "sweep",
        "baselines.commands.sweep",
        "a grid of seeds x hyperparameters, each trial a training run on Ray Tune, then a seed-aggregated benchmark",
        "Run a sweep file (baselines/sweeps/): every seed x grid point is one Ray Tune trial of the "
        "package's training function (any backend, with its time limit); then every trial's best model is "
        "benchmarked and the seeds aggregated ('ray' extra). --address joins a running Ray cluster.",
        _LAB_ERRORS,
    ),
]


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error: ``mm-envs CMD: error: argument --flag: ...``."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``: its first argument that is not an option (the
    top-level parser has no option that takes a value)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: every subcommand with its help line, and the flags of ``command``
    (imported from its module; every command's with ``"*"``).

    :param command: the subcommand whose flags to add, ``"*"`` for all, ``None`` for none.
    """
    parser = _Parser(
        prog="mm-envs",
        description="Multiple 2-link mobile manipulators parking under a Lyapunov-based controller.",
    )
    parser.add_argument("--version", action="store_true", help="print the package version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for cmd in COMMANDS:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.description)
        if command in (cmd.name, "*"):
            module = importlib.import_module(cmd.module)
            module.add_arguments(p)
            p.set_defaults(_command=cmd, _run=module.run)
    return parser


def _is_user_error(exc: BaseException, cmd: Command) -> bool:
    """Whether ``exc`` is the user's input problem (one message, exit code 2) rather than a bug."""
    return isinstance(exc, (CommandError, OSError, *cmd.user_errors, *loaded_user_errors()))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    :param argv: arguments without the program name; default ``sys.argv[1:]``.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_chosen(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0), or a usage error that argparse has printed (2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.version:
        from importlib.metadata import PackageNotFoundError, version

        try:
            print(f"mm-envs {version('mm-envs')}")
        except PackageNotFoundError:
            print("mm-envs (not installed)")
        return EXIT_OK
    cmd = getattr(args, "_command", None)
    if cmd is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args._run(args))
    except BrokenPipeError:
        # stdout closed early (e.g. "| head"): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("mm-envs: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if _is_user_error(exc, cmd):
            print(f"mm-envs {cmd.name}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        raise


if __name__ == "__main__":
    sys.exit(main())
