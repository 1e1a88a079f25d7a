"""Steps per second of the mm-envs environments with random actions.

    python benchmarks/bench_env.py [--seconds 5] [--quick]

Prints, after a warm-up that compiles the numba kernels:

* the PettingZoo ParallelEnv on scenario2 (4 robots): acceleration mode; residual mode
  under its defaults (speed guard on), with the safety filter, without the speed guard
  (then every episode of random residuals fails inside its first control interval, at a
  speed bound) and with zero actions (the LbCS alone);
* Gymnasium ``MMParking-v1`` (scenario1, 2 robots) through ``gym.make``;
* ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` at B = 64 and 1024,
  in robot-steps per second (B x n robots per batch step), acceleration mode;
* the same at B = 1024 with one thread and with the opt-in threaded batch
  (``parallel=True``), idle and with the other core kept busy.

Episodes that end are reset inside the timed loop (as in training).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba
import numpy as np

import mm_envs
import mm_envs.envs  # registers the ids (also done by ``import mm_envs``)


def bench_parallel(
    scenario: str, mode: str, seconds: float, amplitude: float = 1.0, **env_kw: object
) -> tuple[float, int]:
    env = mm_envs.envs.parallel_env(scenario=scenario, action_mode=mode, **env_kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = (amplitude * rng.uniform(-1.0, 1.0, (4096, env.task.n, 4))).astype(np.float32)
    names = env.possible_agents
    # warm-up (compilation, caches)
    for k in range(200):
        env.step({a: acts[k % 4096, names.index(a)] for a in env.agents})
        if not env.agents:
            env.reset()
    steps = episodes = 0
    env.reset(seed=1)
    t0 = time.perf_counter()
    while True:
        row = acts[steps & 4095]
        env.step({a: row[int(a[3:])] for a in env.agents})
        steps += 1
        if not env.agents:
            episodes += 1
            env.reset()
        if steps % 256 == 0 and time.perf_counter() - t0 > seconds:
            break
    return steps / (time.perf_counter() - t0), episodes


def bench_gym(env_id: str, seconds: float, **kwargs) -> tuple[float, int]:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.0, 1.0, (4096, *env.action_space.shape)).astype(np.float32)
    for k in range(200):
        _, _, te, tr, _ = env.step(acts[k % 4096])
        if te or tr:
            env.reset()
    steps = episodes = 0
    t0 = time.perf_counter()
    while True:
        _, _, te, tr, _ = env.step(acts[steps & 4095])
        steps += 1
        if te or tr:
            episodes += 1
            env.reset()
        if steps % 256 == 0 and time.perf_counter() - t0 > seconds:
            break
    return steps / (time.perf_counter() - t0), episodes


def _busy(stop) -> None:
    while not stop.is_set():
        pass


def bench_vec(env_id: str, num_envs: int, seconds: float, **kwargs) -> tuple[float, float, int]:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    n = env.unwrapped.task.n
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.0, 1.0, (16, *env.action_space.shape)).astype(np.float32)
    for k in range(20):
        env.step(acts[k % 16])
    steps = 0
    ends = 0
    t0 = time.perf_counter()
    while True:
        _, _, te, tr, _ = env.step(acts[steps & 15])
        ends += int(te.sum() + tr.sum())
        steps += 1
        if steps % 8 == 0 and time.perf_counter() - t0 > seconds:
            break
    el = time.perf_counter() - t0
    return steps * num_envs * n / el, steps * num_envs / el, ends


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="timed duration of each measurement [s]")
    ap.add_argument("--quick", action="store_true", help="1 s per measurement")
    args = ap.parse_args()
    s = 1.0 if args.quick else args.seconds
    # NUMBA_NUM_THREADS, not get_num_threads(): that would start numba's pool before the
    # first parallel kernel sets its wait policy (mm_envs/core/_threads.py)
    print(
        f"mm-envs {mm_envs.__version__}, numba {numba.__version__} with {numba.config.NUMBA_NUM_THREADS} threads, "
        f"random actions, {s:g} s each"
    )
    for mode, goal in (("acceleration", 20_000), ("residual", 5_000)):
        sps, eps = bench_parallel("scenario2", mode, s)
        print(f"ParallelEnv scenario2 (4 robots) {mode:<12}: {sps:10,.0f} steps/s  ({eps} episodes; goal >= {goal:,})")
    # residual mode under its defaults (the speed guard on), with the safety filter, and
    # for context without the speed guard (random residuals then end every scenario2
    # episode inside its first interval, at a speed bound) and with zero residuals (the
    # LbCS itself)
    sps, eps = bench_parallel("scenario2", "residual", s, safety_filter=True)
    print(
        f"ParallelEnv scenario2 (4 robots) residual, safety filter: {sps:10,.0f} steps/s  ({eps} episodes; goal >= 5,000)"
    )
    sps, eps = bench_parallel("scenario2", "residual", s, speed_guard=0.0)
    print(f"ParallelEnv scenario2 (4 robots) residual, no speed guard: {sps:10,.0f} steps/s  ({eps} episodes)")
    sps, eps = bench_parallel("scenario2", "residual", s, amplitude=0.0)
    print(f"ParallelEnv scenario2 (4 robots) residual, zero actions (LbCS): {sps:10,.0f} steps/s  ({eps} episodes)")
    for mode in ("acceleration", "residual"):
        sps, eps = bench_gym("MMParking-v1", s, action_mode=mode)
        print(f"gym.make MMParking-v1 (scenario1, 2 robots) {mode:<12}: {sps:10,.0f} steps/s  ({eps} episodes)")
    for B in (64, 1024):
        rsps, esps, ends = bench_vec("MMParking-v1", B, s)
        goal = "; goal >= 1,000,000" if B == 1024 else ""
        print(
            f"make_vec MMParking-v1 B={B:<5} acceleration: {rsps:12,.0f} robot-steps/s = {esps:10,.0f} env-steps/s  ({ends} episode ends{goal})"
        )
    for B in (64, 1024):
        rsps, esps, ends = bench_vec("MMParking-v1", B, s, scenario="scenario2")
        print(
            f"make_vec scenario2 (4 robots) B={B:<5} acceleration: {rsps:12,.0f} robot-steps/s = {esps:10,.0f} env-steps/s  ({ends} episode ends)"
        )
    # the opt-in threaded batch (numba workqueue layer, passive wait), idle and with the
    # other core kept busy by another process
    import multiprocessing as mp

    for load in ("idle", "other core busy"):
        stop = mp.Event()
        procs = [] if load == "idle" else [mp.Process(target=_busy, args=(stop,))]
        for p in procs:
            p.start()
        try:
            one, _, _ = bench_vec("MMParking-v1", 1024, s)
            two, _, _ = bench_vec("MMParking-v1", 1024, s, parallel=True)
        finally:
            stop.set()
            for p in procs:
                p.join()
        print(
            f"make_vec MMParking-v1 B=1024 acceleration, {load:<15}: 1 thread {one:12,.0f}, "
            f"{numba.get_num_threads()} threads (parallel=True) {two:12,.0f} robot-steps/s"
        )


if __name__ == "__main__":
    main()
