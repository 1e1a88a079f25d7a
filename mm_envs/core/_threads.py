"""One threading setup for every parallel kernel of the package (all of them opt-in).

* A passive wait (``OMP_WAIT_POLICY=PASSIVE``, ``KMP_BLOCKTIME=0``) unless the user set
  those variables: on small shared machines a pool that spin-waits collapses whenever
  another process keeps a core busy. Set by :func:`prepare_threads`, before numba starts
  its thread pool, and only then: the variables reach every OpenMP runtime loaded later
  in the process (torch's too), so importing the package or using its serial kernels
  leaves them alone.
* numba's ``omp`` layer where an OpenMP runtime loads, else ``workqueue`` (which never
  spins), unless the user chose one (``NUMBA_THREADING_LAYER``): with the passive wait it
  is the fastest idle and holds up with the other core busy (figures in
  docs/performance.md).
* ``workqueue`` is not thread-safe: a second Python thread that launches a parallel kernel
  while another one runs makes numba abort the process. Every parallel launch of the
  package therefore holds :data:`PARALLEL_LOCK`; threads then take turns, and never abort
  (whatever the layer).
"""

from __future__ import annotations

import os
import threading

import numba

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

PARALLEL_LOCK = threading.Lock()
_prepared = False

__all__ = ["PARALLEL_LOCK", "prepare_threads"]


def prepare_threads() -> threading.Lock:
    """Call before anything starts numba's thread pool (a parallel kernel,
    ``numba.get_num_threads``, ``numba.set_num_threads``): sets the passive wait unless the
    user chose a policy. Returns :data:`PARALLEL_LOCK`, which every launch holds."""
    global _prepared
    if not _prepared:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        os.environ.setdefault("KMP_BLOCKTIME", "0")
        _prepared = True
    return PARALLEL_LOCK
