"""``mm-envs train``: train a policy (:mod:`baselines.train`)."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs train``.

    :param p: the parser to add them to.
    """
    from baselines import train

    train.add_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Run the command.

    :param args: the parsed flags.
    """
    from baselines import train

    return train.run(args)
