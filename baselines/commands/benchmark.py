"""``mm-envs benchmark [POLICY ...]``: evaluate policies on the seeded suite (:mod:`baselines.benchmark`)."""

from __future__ import annotations

import argparse

from baselines.commands import add_ray_arguments
from mm_envs.commands import CommandError
from mm_envs.commands.argtypes import add_deprecated, positive_float, positive_int, seed

__all__ = ["DEFAULT_EPISODES", "MAX_EPISODES", "QUICK_EPISODES", "add_arguments", "episode_count", "run"]

# the most random starts per suite: more is hours of work, refused before any of it
MAX_EPISODES = 100_000
DEFAULT_EPISODES = 100  # the published tables'
QUICK_EPISODES = 10  # --quick


def episodes(text: str) -> int:
    """``--episodes``: a positive integer, at most :data:`MAX_EPISODES`."""
    n = positive_int(text)
    if n > MAX_EPISODES:
        raise argparse.ArgumentTypeError(f"at most {MAX_EPISODES:,} random starts per suite, got {n:,}")
    return n


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command-line flags of the benchmark (shared with ``mm-envs benchmark``).

    :param p: the parser to add them to.
    """
    p.add_argument(
        "policies",
        nargs="*",
        default=["lyapunov", "zero", "random"],
        help=(
            "lyapunov, lyapunov-wrapped, lyapunov-staged, lyapunov-routed, lyapunov-held, zero, random, random-residual, "
            "an SB3 checkpoint .zip, "
            "a TorchRL policy .pt, or a callable module:attr mapping (B, D) observations to (B, 4) actions "
            "(NAME=SPEC to label it); NAME=PATH1,PATH2,... or NAME=GLOB: one configuration of several seeds, "
            "aggregated (IQM, bootstrap CIs); a policy that cannot run a suite is skipped there, with the reason. "
            "Loading a checkpoint (.zip, .pt, RLlib directory) unpickles it, which can run code stored in the file: "
            "load only files you trust"
        ),
    )
    p.add_argument(
        "--episodes",
        type=episodes,
        default=None,
        help=f"random starts per random suite (default {DEFAULT_EPISODES}, at most {MAX_EPISODES:,})",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"a first look in seconds: {QUICK_EPISODES} random starts per random suite instead of "
        f"{DEFAULT_EPISODES} (wide intervals; the published tables use {DEFAULT_EPISODES})",
    )
    p.add_argument(
        "--suite-seed",
        type=seed,
        default=0,
        metavar="SEED",
        help="suite seed: the seed that draws the random starts (default 0, the held-out starts; training "
        "validates on 1)",
    )
    add_deprecated(p, "--seed", "--suite-seed", "suite_seed", type=seed)
    p.add_argument("--out", default="runs/benchmark", help="output directory (default runs/benchmark)")
    p.add_argument("--overwrite", action="store_true", help="replace the benchmark an --out directory holds already")
    p.add_argument(
        "--suites",
        nargs="+",
        default=None,
        help="scenarios of the suite (default: the standard suite, scenario1 scenario2 random1 random2 random4); "
        "NAME[ROBOTS] runs some of a scenario's robots alone from the suite's own starts, e.g. 'random2[mm2]'; "
        "a layout family (layouts1 layouts2 layouts4) runs a layout per episode, held-out layouts and starts "
        "for suite seed 0, training layouts with new starts for any other",
    )
    p.add_argument(
        "--time-limit", type=positive_float, default=None, help="episode time limit [s] (default: the env's 60)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--failure-modes",
        action="store_true",
        help="also count how each robot's episode ended (parked, violation, posture off, heading wound, "
        "behind a bay wall, past a bay wall's end, elsewhere)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--chunk",
        type=positive_int,
        default=None,
        metavar="N",
        help="run each suite's starts in chunks of N episodes, in order, scored together; part of the benchmark's "
        "definition (recorded in benchmark.json: the random policies draw per chunk), so compare runs of one chunk "
        "size only (default: each suite in one batch)",
    )
    add_ray_arguments(p, "each (policy, suite, chunk)", "benchmark.json is")


def episode_count(args: argparse.Namespace) -> int:
    """Random starts per random suite: ``--episodes``, ``--quick`` or the default.

    :param args: the parsed flags.
    :raises CommandError: both ``--quick`` and ``--episodes``.
    """
    if args.quick and args.episodes is not None:
        raise CommandError(
            f"--quick runs {QUICK_EPISODES} episodes per random suite; give --quick or --episodes, not both"
        )
    if args.quick:
        return QUICK_EPISODES
    return DEFAULT_EPISODES if args.episodes is None else args.episodes


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the kernels, so it is imported here, when the command runs).

    :param args: the parsed flags.
    """
    args.episodes = episode_count(args)  # before any import: a flag mistake costs nothing
    from baselines import benchmark

    return benchmark.run(args)
