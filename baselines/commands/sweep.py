"""``mm-envs sweep SWEEP.yml``: seeds x a hyperparameter grid as Ray Tune trials (:mod:`baselines.sweep`)."""

from __future__ import annotations

import argparse

from mm_envs.commands.argtypes import positive_int, seed

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs sweep``.

    :param p: the parser to add them to.
    """
    p.add_argument(
        "sweep",
        help="the sweep file (YAML), or the name of a bundled one (baselines/sweeps/: sac_residual_wrapped_random1)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: start a local Ray instance)",
    )
    p.add_argument("--num-cpus", type=positive_int, default=None, help="CPUs of the local Ray instance (default: all)")
    p.add_argument("--seeds", type=seed, nargs="+", default=None, help="run these seeds instead of the file's")
    p.add_argument("--out", default=None, help="output directory instead of the file's out")
    p.add_argument("--overwrite", action="store_true", help="replace the sweep that the output directory holds already")
    p.add_argument("--no-progress", action="store_true", help="no progress output")
    p.add_argument(
        "--quick",
        action="store_true",
        help="a smoke run: every trial a train --quick run, the benchmark of 10 starts per random suite",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the benchmark and Ray Tune, so it is imported here).

    :param args: the parsed flags.
    """
    from baselines import sweep

    return sweep.run(args)
