"""Opt-in multi-threaded batch evaluation of the closed loop.

One thread is the default everywhere in the package. The threading layer, the passive
wait policy and the lock that keeps concurrent launches from aborting the process are set
once for every parallel kernel in :mod:`mm_envs.core._threads`.
``benchmarks/bench_core.py`` measures both paths, also with the other core loaded.
"""

from __future__ import annotations

import numba
import numpy as np

from ._threads import prepare_threads
from .layout import pack_params
from .lyapunov import closed_loop_rhs_batch_parallel

__all__ = ["closed_loop_rhs_parallel", "pack_params", "set_num_threads"]


def set_num_threads(n: int) -> None:
    """Use ``n`` threads (1 <= n <= numba.config.NUMBA_NUM_THREADS) for the parallel kernels."""
    if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"n must lie in [1, {numba.config.NUMBA_NUM_THREADS}], got {n!r}")
    prepare_threads()
    numba.set_num_threads(n)


def closed_loop_rhs_parallel(
    flat_params: np.ndarray, X: np.ndarray, offset: np.ndarray, xdot: np.ndarray, u: np.ndarray
) -> float:
    """Closed-loop dx/dt and u for a batch X (B, n, 9) into ``xdot``/``u``, split over threads.

    ``flat_params`` comes from :func:`mm_envs.core.layout.pack_params`; every array is
    C-contiguous float64 (``offset`` (B, n, 4) is added to u_LbCS). Returns the smallest
    avoidance value of the batch.
    """
    with prepare_threads():
        return closed_loop_rhs_batch_parallel(X, flat_params, offset, xdot, u)
