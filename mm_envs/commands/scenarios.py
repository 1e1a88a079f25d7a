"""``mm-envs scenarios``: the bundled scenarios."""

from __future__ import annotations

import argparse

from . import EXIT_OK

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs scenarios``.

    :param p: the parser to add them to.
    """
    p.add_argument("-v", "--verbose", action="store_true", help="also print each scenario's robots and description")


def run(args: argparse.Namespace) -> int:
    import mm_envs

    for name in mm_envs.bundled_scenarios():
        if args.verbose:
            sc = mm_envs.load_scenario(name)
            print(
                f"{name}: {sc.n_robots} robots ({', '.join(sc.robot_names)}), {len(sc.obstacles)} obstacles; {sc.description}"
            )
        else:
            print(name)
    return EXIT_OK
