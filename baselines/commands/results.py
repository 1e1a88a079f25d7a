"""``mm-envs results RUN...``: merge benchmark runs into one leaderboard (:mod:`baselines.results`)."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs results``.

    :param p: the parser to add them to.
    """
    p.add_argument("runs", nargs="+", help="benchmark output directories (or benchmark.json files)")
    p.add_argument("--out", default="runs/leaderboard", help="output directory (default runs/leaderboard)")
    p.add_argument("--into", default=None, metavar="FILE", help="also rewrite the generated section of FILE")
    p.add_argument(
        "--section",
        default=None,
        metavar="NAME",
        help="with --into: rewrite the section between <!-- results:NAME:begin --> and <!-- results:NAME:end -->",
    )
    p.add_argument("--no-plots", action="store_true", help="skip leaderboard.png")


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the kernels, so it is imported here, when the command runs).

    :param args: the parsed flags.
    """
    from baselines import results

    return results.run(args)
