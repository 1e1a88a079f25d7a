"""``mm-envs plot-training RUN...``: learning curves of training runs (:mod:`baselines.results`)."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs plot-training``.

    :param p: the parser to add them to.
    """
    p.add_argument("runs", nargs="+", help="training run directories (with evaluations.json)")
    p.add_argument("--out", default="runs/learning_curves.png", help="output PNG (default runs/learning_curves.png)")
    p.add_argument("--key", choices=("success_rate", "robots_parked"), default="success_rate", help="figure plotted")


def run(args: argparse.Namespace) -> int:
    """Run the command (its module imports the kernels, so it is imported here, when the command runs).

    :param args: the parsed flags.
    """
    from baselines import results

    return results.run_plot(args)
