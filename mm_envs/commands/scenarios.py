"""``mm-envs scenarios``: the bundled scenarios; ``--family``: a generated layout of a family as TOML."""

from __future__ import annotations

import argparse

from . import EXIT_OK
from .argtypes import seed

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``mm-envs scenarios``.

    :param p: the parser to add them to.
    """
    p.add_argument("-v", "--verbose", action="store_true", help="also print each scenario's robots and description")
    p.add_argument(
        "--family",
        metavar="NAME_OR_PATH",
        help="print layout --seed of this layout family (layouts1, layouts2, layouts4 or a family file) as a "
        "scenario file, instead of the list; --verbose lists the bundled families",
    )
    p.add_argument("--seed", type=seed, default=0, help="the layout seed of --family (default 0)")


def run(args: argparse.Namespace) -> int:
    import mm_envs

    if args.family is not None:
        print(mm_envs.scenario_to_toml(mm_envs.load_family(args.family).scenario(args.seed)), end="")
        return EXIT_OK
    for name in mm_envs.bundled_scenarios():
        if args.verbose:
            sc = mm_envs.load_scenario(name)
            print(
                f"{name}: {sc.n_robots} robots ({', '.join(sc.robot_names)}), {len(sc.obstacles)} obstacles; {sc.description}"
            )
        else:
            print(name)
    if args.verbose:
        for name in mm_envs.bundled_families():
            fam = mm_envs.load_family(name)
            print(f"{name} (layout family, --family {name} --seed N): {fam.description}")
    return EXIT_OK
