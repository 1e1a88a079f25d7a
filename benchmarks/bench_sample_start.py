"""Speed and acceptance of mm_envs.sample_start on the randomised bundled scenarios.

Run: ``python benchmarks/bench_sample_start.py``. Prints, per scenario, the mean time per
draw, the acceptance rate of raw candidates and the smallest avoidance value of the
accepted draws (which must exceed the scenario's margin).
"""

from __future__ import annotations

import time

import numpy as np

import mm_envs
from mm_envs.core.avoidance import avoidance


def _minima(sc: mm_envs.Scenario, xs: np.ndarray) -> np.ndarray:
    vals = [a.reshape(len(xs), -1) for a in avoidance(sc, xs).values() if a.size]
    return np.concatenate(vals, axis=1).min(axis=1)


def main(draws: int = 500) -> None:
    for name in ("random1", "random2", "random4"):
        sc = mm_envs.load_scenario(name)
        rng = np.random.default_rng(0)
        mm_envs.sample_start(sc, rng)  # compile / warm up
        t0 = time.perf_counter()
        xs = np.stack([mm_envs.sample_start(sc, rng) for _ in range(draws)])
        per_draw = (time.perf_counter() - t0) / draws
        cand = sc._draw_candidates(np.random.default_rng(1), 20000)
        acceptance = float(np.mean(_minima(sc, cand) > sc.random_start.margin))
        print(
            f"{name}: {per_draw * 1e3:.2f} ms/draw, candidate acceptance {acceptance:.3f}, "
            f"min avoidance of draws {_minima(sc, xs).min():.3f} (margin {sc.random_start.margin:g})"
        )


if __name__ == "__main__":
    main()
