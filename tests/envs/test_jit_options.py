"""The compiler options every kernel shares (``mm_envs.core._jit``) and the on-disk cache
that must follow them (``mm_envs.core._kernel_cache``)."""

from __future__ import annotations

import importlib
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import mm_envs
from mm_envs.core import _jit, _kernel_cache, integrator, lyapunov, parking
from mm_envs.envs import actions, physics, task

# the kernels of one env step, outermost first: the task's single call, the world's batch
# calls, and the physics, integrator, Lyapunov and parking kernels they run
STEP_PATH = [
    task._step_kernel,
    task._bookkeeping,
    actions.prepare_controls,
    physics.step_batch,
    physics.step_batch_parallel,
    physics.step_world,
    physics._step_env,
    physics._advance_residual,
    physics._advance_open_loop,
    physics._observe,
    integrator.integrate_interval_into,
    integrator._rhs,
    lyapunov.closed_loop_rhs,
    lyapunov.lyapunov_core,
    lyapunov.controls_from_gradient,
    parking.robot_parked,
]


def _package_dispatchers() -> dict[str, CPUDispatcher]:
    """Every compiled function of the package: those of the modules the kernel cache
    hashes (every module that mentions ``njit``)."""
    root = Path(mm_envs.__file__).resolve().parent
    found = {}
    for path in _kernel_cache._kernel_sources():
        name = ".".join(("mm_envs", *path.relative_to(root).with_suffix("").parts))
        for attr, obj in vars(importlib.import_module(name)).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                found[f"{name}.{attr}"] = obj
    return found


@pytest.mark.parametrize("kernel", STEP_PATH, ids=lambda k: k.__name__)
def test_the_step_kernels_release_the_gil(kernel: CPUDispatcher) -> None:
    """A collector thread steps envs while a learner thread runs torch only if every
    kernel it calls releases the GIL (docs/performance.md)."""
    assert isinstance(kernel, CPUDispatcher)
    assert kernel.targetoptions.get("nogil") is True


def test_every_kernel_of_the_package_shares_the_options() -> None:
    kernels = _package_dispatchers()
    assert len(kernels) > 50 and {f"{k.py_func.__module__}.{k.__name__}" for k in STEP_PATH} <= set(kernels)
    for name, kernel in kernels.items():
        opts = kernel.targetoptions
        assert opts.get("nogil") is True, name
        assert opts.get("error_model") == "numpy" and opts.get("fastmath") == _jit.FASTMATH, name


def test_the_kernel_cache_follows_the_compiler_options(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Changing the options file drops the cached kernels (numba keys a cache on the
    kernel's own file only, so a changed option would otherwise load the old machine code)."""
    assert Path(_jit.__file__).resolve() in _kernel_cache._kernel_sources()
    pkg = tmp_path / "pkg"
    (pkg / "core" / "__pycache__").mkdir(parents=True)
    options = pkg / "core" / "_jit.py"
    options.write_text('JIT = {"nogil": True}\n')
    (pkg / "core" / "kernels.py").write_text("from numba import njit\n")
    cached = pkg / "core" / "__pycache__" / "kernels.f-1.py311.nbi"
    monkeypatch.setattr(_kernel_cache, "_PACKAGE", pkg)
    _kernel_cache.ensure_fresh_cache()  # records the sources' hash
    cached.write_text("index")
    _kernel_cache.ensure_fresh_cache()
    assert cached.is_file()  # unchanged sources keep the cache
    options.write_text('JIT = {"nogil": False}\n')
    _kernel_cache.ensure_fresh_cache()
    assert not cached.exists()


def test_a_step_in_another_thread_lets_this_one_run() -> None:
    """While a long env step runs in a thread, this thread keeps running: with the GIL held
    by the kernel it would stall for the whole step."""
    B = 512
    env = mm_envs.batched_parallel_env(B, scenario="random4", action_mode="residual")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (B, env.n, 4)).astype(np.float32)
    env.step(actions)  # compiled before the measurement
    worker = threading.Thread(target=env.step, args=(actions,))
    t0 = time.perf_counter()
    worker.start()
    last, gap = t0, 0.0
    while worker.is_alive():
        now = time.perf_counter()
        gap, last = max(gap, now - last), now
    step = time.perf_counter() - t0
    worker.join()
    assert step > 0.02, step  # long enough to tell (about 0.1 s on an idle core)
    assert gap < 0.5 * step, (gap, step)
