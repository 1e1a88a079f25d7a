"""Wall time of a region-of-attraction map on one core (``mm-envs roa``).

    python benchmarks/bench_roa.py [--scenario random1] [--grid 64] [--headings 8] [--policy lyapunov]

Prints the time of the map's rollouts (the feasible starts of an N x N x K grid, up to
60 s each, one thread; the starts' D(L) check and the kernel compilation are outside the
timed part) and the episodes per second, after a small warm-up map. The goal of a
64 x 64 x 8 map (32,768 grid starts) is 3 minutes.
"""

from __future__ import annotations

import argparse
import time

from baselines.policies import make_policy
from baselines.roa import roa_map


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="random1")
    p.add_argument("--grid", type=int, default=64)
    p.add_argument("--headings", type=int, default=8)
    p.add_argument("--policy", default="lyapunov")
    args = p.parse_args()
    policy = make_policy(args.policy)
    roa_map(args.scenario, policy, grid=4, headings=1)  # compile
    t0 = time.time()
    m = roa_map(args.scenario, policy, grid=args.grid, headings=args.headings)
    total = time.time() - t0
    feasible = int(m.feasible.sum())
    starts = args.grid * args.grid * args.headings
    print(
        f"roa {args.scenario} {args.grid}x{args.grid}x{args.headings} ({starts} starts, {feasible} feasible), "
        f"{policy.name}: {m.wall_time_s:.1f} s rollouts, {total:.1f} s in all "
        f"({feasible / m.wall_time_s:.0f} episodes/s)"
    )


if __name__ == "__main__":
    main()
