"""One threading setup for every parallel kernel of the package (all of them opt-in).

* A passive wait (``OMP_WAIT_POLICY=PASSIVE``, ``KMP_BLOCKTIME=0``) unless the user set
  those variables: on small shared machines a pool that spin-waits collapses whenever
  another process keeps a core busy. Set here, before numba starts any thread pool.
* numba's ``omp`` layer where an OpenMP runtime loads, else ``workqueue`` (which never
  spins), unless the user chose one (``NUMBA_THREADING_LAYER``). With the passive wait,
  ``omp`` measured 1.30 M robot-steps/s idle and 0.84 M with the other core busy
  (``make_vec`` B = 1024, ``parallel=True``), ``workqueue`` 1.09 M / 0.94 M, and ``omp``
  spinning (its default) 1.51 M / 0.50 M.
* ``workqueue`` is not thread-safe: a second Python thread that launches a parallel kernel
  while another one runs makes numba abort the process. Every parallel launch of the
  package therefore holds :data:`PARALLEL_LOCK`; threads then take turns, and never abort
  (whatever the layer).
"""

from __future__ import annotations

import os
import threading

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("KMP_BLOCKTIME", "0")

import numba  # noqa: E402  (after the wait policy)

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

PARALLEL_LOCK = threading.Lock()

__all__ = ["PARALLEL_LOCK"]
