"""Speed of the simulation core: simulate(), the closed-loop RHS, start-up times.

Run: ``python benchmarks/bench_core.py`` (prints every figure; takes about a minute).

Figures:
* wall time of ``simulate(scenario, 60 s)`` for both paper scenarios (best of 5), and the
  first call separately (numba compilation, or loading the on-disk cache when warm);
* closed-loop right-hand-side evaluations (controller (3.11) + dynamics (2.1)) in
  robot-evaluations/s for n = 4 at batch sizes 1, 64, 1024: through the public batch
  kernel called from Python, and inside a compiled loop (no interpreter in between);
* the opt-in two-thread path at batch 1024, idle and with the other core kept busy;
* wall time of a fresh ``import mm_envs`` and of a fresh ``mm-envs simulate scenario1 --no-plot``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
import time

import numpy as np


def _busy(stop) -> None:
    while not stop.is_set():
        pass


def _states(sc, batch: int, seed: int = 0) -> np.ndarray:
    import mm_envs

    rng = np.random.default_rng(seed)
    traj = mm_envs.simulate(sc, duration=20.0)
    idx = rng.integers(0, traj.times.size, size=batch)
    return np.ascontiguousarray(traj.states[idx])


def bench_simulate() -> None:
    import mm_envs

    for name in ("scenario1", "scenario2"):
        t = time.perf_counter()
        mm_envs.simulate(name, duration=60.0)
        first = time.perf_counter() - t
        best = min(_timed(lambda: mm_envs.simulate(name, duration=60.0)) for _ in range(5))
        traj = mm_envs.simulate(name, duration=60.0)
        print(
            f"simulate({name}, 60 s): {best * 1e3:7.1f} ms wall  ({60.0 / best:6.0f}x real time; "
            f"first call {first:.2f} s; {traj.stats['accepted']} steps, {traj.stats['rhs_evaluations']} rhs evaluations)"
        )


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench_rhs() -> None:
    from numba import njit

    import mm_envs
    from mm_envs.core.layout import pack_params, scenario_params
    from mm_envs.core.lyapunov import closed_loop_rhs, closed_loop_rhs_batch, make_workspace

    @njit(cache=False)
    def compiled_loop(X, P, reps, xdot, u, offset):
        ws = make_workspace(X.shape[1])
        acc = 0.0
        for _ in range(reps):
            for b in range(X.shape[0]):
                acc += closed_loop_rhs(X[b], P, offset[b], ws, xdot[b], u[b])
        return acc

    sc = mm_envs.load_scenario("scenario2")
    flat = pack_params(scenario_params(sc))
    n = sc.n_robots
    pool = _states(sc, 1024)
    for batch in (1, 64, 1024):
        X = np.ascontiguousarray(pool[:batch])
        xdot = np.empty_like(X)
        u = np.empty((batch, n, 4))
        off = np.zeros((batch, n, 4))
        closed_loop_rhs_batch(X, flat, off, xdot, u)
        reps = max(1, 400_000 // batch)
        dt = min(_timed(lambda: [closed_loop_rhs_batch(X, flat, off, xdot, u) for _ in range(reps)]) for _ in range(3))
        py_rate = reps * batch * n / dt
        compiled_loop(X, scenario_params(sc), 1, xdot, u, off)
        dt = min(_timed(lambda: compiled_loop(X, scenario_params(sc), reps, xdot, u, off)) for _ in range(3))
        loop_rate = reps * batch * n / dt
        print(
            f"closed-loop rhs, n = {n}, batch {batch:5d}: {py_rate / 1e6:5.2f} M robot-evaluations/s per Python call, "
            f"{loop_rate / 1e6:5.2f} M in a compiled loop (1 thread)"
        )


def bench_threads() -> None:
    import mm_envs
    from mm_envs.core.layout import pack_params, scenario_params
    from mm_envs.core.lyapunov import closed_loop_rhs_batch
    from mm_envs.core.parallel import closed_loop_rhs_parallel, set_num_threads

    sc = mm_envs.load_scenario("scenario2")
    flat = pack_params(scenario_params(sc))
    X = _states(sc, 1024, seed=1)
    n = sc.n_robots
    off = np.zeros((1024, n, 4))
    xdot = np.empty_like(X)
    u = np.empty((1024, n, 4))
    reps = 300

    def serial():
        for _ in range(reps):
            closed_loop_rhs_batch(X, flat, off, xdot, u)

    def parallel():
        for _ in range(reps):
            closed_loop_rhs_parallel(flat, X, off, xdot, u)

    serial()
    set_num_threads(min(2, os.cpu_count() or 1))
    parallel()
    import numba

    layer = numba.threading_layer()
    for label in ("idle", "other core busy"):
        stop = mp.Event()
        procs = []
        if label != "idle":
            procs = [mp.Process(target=_busy, args=(stop,)) for _ in range(1)]
            for p in procs:
                p.start()
            time.sleep(0.3)
        t1 = min(_timed(serial) for _ in range(3))
        t2 = min(_timed(parallel) for _ in range(3))
        stop.set()
        for p in procs:
            p.join()
        r1 = reps * 1024 * n / t1
        r2 = reps * 1024 * n / t2
        print(
            f"batch 1024, {label:15s}: 1 thread {r1 / 1e6:5.2f} M robot-evaluations/s, "
            f"{numba.get_num_threads()} threads ({layer}) {r2 / 1e6:5.2f} M"
        )


def bench_startup() -> None:
    env = dict(os.environ)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import mm_envs"], check=True, env=env)
    imp = time.perf_counter() - t
    t = time.perf_counter()
    subprocess.run([sys.executable, "-X", "importtime", "-c", "pass"], check=True, env=env, capture_output=True)
    bare = time.perf_counter() - t
    print(f"fresh process `import mm_envs`: {imp:.2f} s wall (bare interpreter start {bare:.2f} s)")
    cmd = [sys.executable, "-m", "mm_envs", "simulate", "scenario1", "--no-plot"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    cli = time.perf_counter() - t
    print(f"fresh process `mm-envs simulate scenario1 --no-plot` (cache warm): {cli:.2f} s wall")


def main() -> None:
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores")
    bench_simulate()
    bench_rhs()
    bench_threads()
    bench_startup()


if __name__ == "__main__":
    main()
