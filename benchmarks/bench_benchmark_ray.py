"""Wall time of the standard benchmark, serial and on a local 2-CPU Ray instance, in one run.

    python benchmarks/bench_benchmark_ray.py [--episodes 100] [--chunk 25] [--rounds 2] [--no-sb3] [--out DIR]

The default suites (scenario1, scenario2, random1, random2, random4) with ``--episodes``
random starts each, the policies lyapunov, zero, random and the shipped SB3 checkpoint
``baselines/checkpoints/sac_residual_wrapped_random1.zip`` (``--no-sb3``: without it), each
suite cut in chunks of ``--chunk`` episodes in both runs (the chunk is part of the result,
so both must use the same one; 25 gives 4 tasks per random suite and policy, enough to keep
2 cores busy to the end): ``mm-envs benchmark --chunk N`` serially, then ``--ray`` on a
local Ray instance of 2 CPUs. The Ray figure is given with the instance's start and stop
(what a user of ``--ray`` waits for) and without them (the tasks only: the workers'
imports and kernel loads stay in). A small serial warm-up first compiles the numba kernels
into their on-disk cache, which the Ray workers load. The two runs alternate over
``--rounds`` rounds (the machine's speed drifts; the first of a round swaps each round).
Asserts that every run's ``benchmark.json`` is the same file and prints each round's wall
times, then the speed-ups of the fastest of each.
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
import time
from pathlib import Path
from typing import Any

from baselines.benchmark import run_benchmark
from baselines.distributed import ray_session
from mm_envs.eval.suites import FIXED_SUITES, RANDOM_SUITES, chunk_starts, suite_starts

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "baselines" / "checkpoints" / "sac_residual_wrapped_random1.zip"


def _serial(policies: list[str], out: Path, kw: dict[str, Any]) -> float:
    """Wall time of the serial run."""
    t0 = time.perf_counter()
    run_benchmark(policies, out=out, **kw)
    return time.perf_counter() - t0


def _on_ray(policies: list[str], out: Path, kw: dict[str, Any]) -> tuple[float, float, float]:
    """Wall times of the Ray run: with the instance's start and stop, its start, the tasks alone."""
    t0 = time.perf_counter()
    with ray_session(num_cpus=2):
        t1 = time.perf_counter()
        run_benchmark(policies, out=out, ray=True, **kw)
        t2 = time.perf_counter()
    return time.perf_counter() - t0, t1 - t0, t2 - t1


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--chunk", type=int, default=25)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--no-sb3", action="store_true", help="leave out the shipped SB3 checkpoint")
    p.add_argument("--out", default=None, help="keep the runs' outputs here (default: a temporary directory)")
    args = p.parse_args()
    policies = ["lyapunov", "zero", "random"] + ([] if args.no_sb3 else [str(CHECKPOINT)])
    suites = [*FIXED_SUITES, *RANDOM_SUITES]
    kw: dict[str, Any] = dict(episodes=args.episodes, suites=suites, chunk=args.chunk, plots=False, progress=False)
    names = " ".join(Path(s).stem for s in policies)
    tasks = sum(len(chunk_starts(suite_starts(s, args.episodes, 0), args.chunk)) for s in suites) * len(policies)
    print(
        f"benchmark: {len(suites)} suites, {args.episodes} episodes per random suite, chunk {args.chunk}, "
        f"policies {names}: {tasks} tasks; ray: a local instance of 2 CPUs",
        flush=True,
    )
    serial: list[float] = []
    ray: list[tuple[float, float, float]] = []
    files: set[bytes] = set()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        run_benchmark(policies, out=None, **{**kw, "episodes": 2, "time_limit": 1.0})  # compile, cache
        for r in range(args.rounds):
            for which in ("serial", "ray") if r % 2 == 0 else ("ray", "serial"):
                d = out / f"{which}{r}"
                if which == "serial":
                    serial.append(_serial(policies, d, kw))
                else:
                    ray.append(_on_ray(policies, d, kw))
                files.add((d / "benchmark.json").read_bytes())
            total, start, alone = ray[-1]
            print(
                f"round {r + 1}: serial {serial[-1]:.1f} s; ray {total:.1f} s with start-up and shut-down "
                f"(start {start:.1f} s), {alone:.1f} s without",
                flush=True,
            )
    assert len(files) == 1, f"benchmark.json differs between the runs ({len(files)} versions)"
    best_s, best_r, best_alone = min(serial), min(t[0] for t in ray), min(t[2] for t in ray)
    print(f"fastest: serial {best_s:.1f} s, ray {best_r:.1f} s with start-up, {best_alone:.1f} s without")
    print(f"speed-up: {best_s / best_r:.2f}x with start-up, {best_s / best_alone:.2f}x without")
    text = files.pop()
    print(f"benchmark.json identical in all {2 * args.rounds} runs: sha256 {hashlib.sha256(text).hexdigest()[:16]}")


if __name__ == "__main__":
    main()
