"""The integrator tolerance of residual mode (``integrator_rtol``): speed at the training
presets' relaxed value against the default, side by side.

    python benchmarks/bench_tolerance.py [--scenario random4] [--num-envs 256] [--rtol 1e-4] [--rounds 5] [--steps 200]

Residual mode with random residuals (uniform in [-1, 1]^4, the env's default speed guard) on
the batched multi-agent env, B envs, episodes reset inside the timed loop as in training.
The two tolerances run in interleaved rounds (default, relaxed, relaxed, default, ...), so a
drift of the machine's speed does not favour one; each figure is the best of the rounds.
Prints, for each tolerance, env steps/s, robot-steps/s and the right-hand-side evaluations
per control interval of one env (DP5(4): 6 per step tried, plus one after a reset; the
floor is 7, one accepted step per interval), then the ratios.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import mm_envs
from mm_envs.core.integrator import DEFAULT_RTOL
from mm_envs.core.layout import ST_EVALS


def measure(env: mm_envs.envs.BatchedParallelEnv, actions: np.ndarray, steps: int) -> tuple[float, float]:
    """(env steps/s, evaluations per interval) over ``steps`` batch steps of ``env``."""
    stats = env.task.world.stats
    evals = intervals = 0.0
    t0 = time.perf_counter()
    for k in range(steps):
        before = stats[:, ST_EVALS].copy()
        env.step(actions[k % actions.shape[0]])
        grown = stats[:, ST_EVALS] - before
        counted = grown >= 0  # a row reset by this step restarts its counter: left out
        evals += float(grown[counted].sum())
        intervals += float(np.count_nonzero(counted))
    wall = time.perf_counter() - t0
    return steps * env.num_envs / wall, evals / max(intervals, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="random4")
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--rtol", type=float, default=1e-4, help="the relaxed tolerance (default 1e-4)")
    ap.add_argument("--rounds", type=int, default=5, help="measured rounds of each tolerance (best of them)")
    ap.add_argument("--steps", type=int, default=200, help="batch steps per round")
    ap.add_argument("--quick", action="store_true", help="3 rounds of 60 steps")
    args = ap.parse_args()
    rounds, steps = (3, 60) if args.quick else (args.rounds, args.steps)
    B = args.num_envs
    rtols = (DEFAULT_RTOL, args.rtol)
    envs = {
        r: mm_envs.batched_parallel_env(B, scenario=args.scenario, action_mode="residual", integrator_rtol=r)
        for r in rtols
    }
    n = envs[DEFAULT_RTOL].n
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (256, B, n, 4)).astype(np.float32)
    for env in envs.values():
        env.reset(seed=0)
        measure(env, actions, 10)  # compiles the kernels (cached after the first run)
    best = {r: 0.0 for r in rtols}
    evals = {r: [] for r in rtols}
    for k in range(rounds):
        for r in rtols if k % 2 == 0 else rtols[::-1]:
            rate, e = measure(envs[r], actions, steps)
            best[r] = max(best[r], rate)
            evals[r].append(e)
    print(f"{args.scenario}, residual mode, random residuals, B = {B}, best of {rounds} rounds of {steps} steps")
    for r in rtols:
        print(
            f"rtol {r:g}: {best[r]:,.0f} env-steps/s, {best[r] * n:,.0f} robot-steps/s, "
            f"{np.mean(evals[r]):.1f} evals/interval"
        )
    d, x = rtols
    print(f"speed-up rtol {x:g} vs {d:g}: {best[x] / best[d]:.2f} x")
    print(f"evaluations rtol {x:g} / {d:g}: {np.mean(evals[x]) / np.mean(evals[d]):.2f} x")


if __name__ == "__main__":
    main()
