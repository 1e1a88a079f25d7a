"""Opt-in multi-threaded batch evaluation of the closed loop.

One thread is the default everywhere in the package. On small shared machines an
OpenMP pool with the default spin-wait policy collapses whenever another process keeps
a core busy (spinning threads wait on a core that is not theirs). Before numba starts
its thread pool this module therefore asks for a *passive* wait policy
(``OMP_WAIT_POLICY=PASSIVE``, ``KMP_BLOCKTIME=0``), unless the user set those variables,
and prefers numba's own ``workqueue`` layer, which never spins, when no layer was chosen.
``benchmarks/bench_core.py`` measures both paths, also with the other core loaded.
"""

from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("KMP_BLOCKTIME", "0")

import numba  # noqa: E402

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

from .layout import pack_params  # noqa: E402
from .lyapunov import closed_loop_rhs_batch_parallel  # noqa: E402

__all__ = ["closed_loop_rhs_parallel", "pack_params", "set_num_threads"]


def set_num_threads(n: int) -> None:
    """Use ``n`` threads (1 <= n <= numba.config.NUMBA_NUM_THREADS) for the parallel kernels."""
    if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"n must lie in [1, {numba.config.NUMBA_NUM_THREADS}], got {n!r}")
    numba.set_num_threads(n)


def closed_loop_rhs_parallel(
    flat_params: np.ndarray, X: np.ndarray, offset: np.ndarray, xdot: np.ndarray, u: np.ndarray
) -> float:
    """Closed-loop dx/dt and u for a batch X (B, n, 9) into ``xdot``/``u``, split over threads.

    ``flat_params`` comes from :func:`mm_envs.core.layout.pack_params`; every array is
    C-contiguous float64 (``offset`` (B, n, 4) is added to u_LbCS). Returns the smallest
    avoidance value of the batch.
    """
    return closed_loop_rhs_batch_parallel(X, flat_params, offset, xdot, u)
