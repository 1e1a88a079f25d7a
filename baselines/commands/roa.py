"""``mm-envs roa SCENARIO``: region-of-attraction maps (:mod:`baselines.roa`)."""

from __future__ import annotations

import argparse

from baselines.commands import add_ray_arguments
from mm_envs.commands.argtypes import add_deprecated, positive_int, seed

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs roa``.

    :param p: the parser to add them to.
    """
    p.add_argument(
        "scenario", help="bundled scenario name (its start sets the other robots and the arm), or a layout family"
    )
    p.add_argument(
        "--layout-seed",
        type=seed,
        default=None,
        metavar="N",
        help="with a layout family as the scenario (layouts1, layouts2, layouts4, a family file): map its layout N "
        "(either split; written to OUT/layout.toml)",
    )
    p.add_argument("--robot", default=None, help="the robot whose start varies: a name or an index (default the first)")
    p.add_argument(
        "--policy",
        default="lyapunov",
        help="any policy the benchmark takes (default lyapunov); a checkpoint is unpickled, which can run code stored "
        "in it: load only files you trust",
    )
    p.add_argument(
        "--compare",
        dest="vs",
        default=None,
        metavar="POLICY",
        help="also map this policy and draw the difference (roa_vs.png)",
    )
    add_deprecated(p, "--vs", "--compare", "vs")
    p.add_argument("--grid", type=positive_int, default=64, help="cells per side, N (default 64)")
    p.add_argument("--headings", type=positive_int, default=8, help="headings per cell, K (default 8)")
    p.add_argument(
        "--batch",
        type=positive_int,
        default=8192,
        help="episodes stepped together, one Ray task each with --ray; part of the map's definition "
        "(a random policy draws per batch), the same with or without --ray (default 8192)",
    )
    p.add_argument("--out", default="runs/roa", help="output directory (default runs/roa)")
    p.add_argument("--overwrite", action="store_true", help="replace the map an --out directory holds already")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG maps")
    add_ray_arguments(p, "each batch", "roa.npz and roa.json are")


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the kernels, so it is imported here, when the command runs).

    :param args: the parsed flags.
    """
    from baselines import roa

    return roa.run(args)
