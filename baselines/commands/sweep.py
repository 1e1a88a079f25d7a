"""``mm-envs sweep SWEEP.yml``: seeds x a hyperparameter grid as Ray Tune trials (:mod:`baselines.sweep`)."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs sweep``.

    :param p: the parser to add them to.
    """
    from baselines import sweep

    sweep.add_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Run the command.

    :param args: the parsed flags.
    """
    from baselines import sweep

    return sweep.run(args)
