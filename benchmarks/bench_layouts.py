"""How often the LbCS parks every robot on generated layouts, from each layout's fixed start.

    python benchmarks/bench_layouts.py [--families layouts1 layouts2 layouts4] [--layouts 50] [--duration 60]
                                       [--split train|test|all] [--set KEY=VALUE ...]

For each family (``mm_envs.load_family``), the first ``--layouts`` layout seeds of ``--split``
(``all``: 0, 1, 2, ...) are generated and simulated (``mm_envs.simulate``, ``--duration`` s);
a layout counts as parked when every robot is parked at the end. ``--set KEY=VALUE``
overrides one of the families' generator settings (``--set obstacles=3 --set facing=false``). Prints one line
per family: layouts parked, robots parked, integration failures, and the wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import tomllib

import mm_envs
from mm_envs.core.generate import LayoutFamily
from mm_envs.scenario import parse_layout_options


def measure(family: LayoutFamily, layouts: int, duration: float, split: str) -> dict[str, float]:
    seeds = list(range(layouts)) if split == "all" else family.seeds(split, layouts)
    parked_layouts = parked_robots = failed = 0
    t0 = time.perf_counter()
    for s in seeds:
        sc = family.scenario(s)
        try:
            tr = mm_envs.simulate(sc, duration)
        except mm_envs.IntegrationError:
            failed += 1
            continue
        final = tr.parked
        parked_layouts += int(final.all())
        parked_robots += int(final.sum())
    return {
        "layouts": len(seeds),
        "parked_layouts": parked_layouts,
        "robots": len(seeds) * family.robots,
        "parked_robots": parked_robots,
        "integration_failures": failed,
        "wall_time": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["layouts1", "layouts2", "layouts4"])
    ap.add_argument("--layouts", type=int, default=50)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--split", choices=("train", "test", "all"), default="all")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a generator setting (TOML value)")
    args = ap.parse_args()
    extra = tomllib.loads("\n".join(args.set))
    for name in args.families:
        fam = mm_envs.load_family(name)
        if extra:
            opts = parse_layout_options({**dataclasses.asdict(fam.options), **extra})
            fam = dataclasses.replace(fam, options=opts)
        r = measure(fam, args.layouts, args.duration, args.split)
        print(
            f"{name} ({fam.options.robots} robots, {fam.options.obstacles} obstacles, {fam.options.bays} bays): "
            f"{r['parked_layouts']}/{r['layouts']} layouts parked, {r['parked_robots']}/{r['robots']} robots, "
            f"{r['integration_failures']} integration failures, {r['wall_time']:.0f} s"
        )


if __name__ == "__main__":
    main()
