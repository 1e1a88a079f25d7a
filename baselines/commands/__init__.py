"""The lab's commands of ``mm-envs`` (:mod:`mm_envs.cli`): each module holds a command's
flags (``add_arguments``) and its ``run``, which imports the module doing the work only
when the command runs, so that building the parser imports neither numba nor torch."""

from __future__ import annotations

import argparse

__all__ = ["add_ray_arguments"]


def add_ray_arguments(p: argparse.ArgumentParser, unit: str, identical: str) -> None:
    """``--ray`` and ``--address`` of the commands that spread their work over Ray tasks.

    :param p: the parser.
    :param unit: what one Ray task runs (``"each batch"``).
    :param identical: the files that equal the serial run's (``"roa.npz and roa.json are"``).
    """
    p.add_argument(
        "--ray",
        action="store_true",
        help=f"run {unit} as a Ray task of one CPU ('ray' extra; a local instance unless --address): "
        f"{identical} identical to the serial run's with the same flags",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --ray: the running Ray cluster to use (auto, host:port of its head, or ray://host:10001)",
    )
