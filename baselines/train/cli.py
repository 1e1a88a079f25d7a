"""``mm-envs train`` (and ``python -m baselines.train``): the flags of :class:`~baselines.train.spec.RunSpec`.

Only the standard library is imported here; :func:`run` imports the backend when the run starts.
"""

from __future__ import annotations

import argparse

from baselines.train import train
from baselines.train.spec import RunSpec, add_flags

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs train``.

    :param p: the parser to add them to.
    """
    add_flags(p)
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run an --out directory holds already (refused otherwise; --resume continues one in place)",
    )


def run(args: argparse.Namespace) -> int:
    """Train from parsed flags (:meth:`RunSpec.from_args`); prints the saved policy's path.

    :param args: the parsed flags.
    """
    path = train(RunSpec.from_args(args), overwrite=args.overwrite)
    print(f"saved {path}")
    return 0
