"""The one set of numba options every compiled kernel of the package uses.

* ``cache=True``: compiled once, then loaded from ``__pycache__`` (kept consistent with
  the sources by :mod:`mm_envs._kernel_cache`).
* ``error_model="numpy"``: a float division by zero gives +-inf or NaN, as in numpy,
  instead of raising ``ZeroDivisionError`` (and without a zero test before every
  division). An avoidance function that is exactly 0 at a trial state then makes the
  domain test fail and the step is rejected, rather than aborting the integration.
* ``fastmath``: reassociation (vectorised sums and minima) and fused multiply-add are
  allowed; NaN and inf keep their IEEE meaning (the domain guard relies on them).
  Results may differ from strict left-to-right evaluation in the last bits.
* ``nogil=True``: a compiled call releases the GIL for its duration, so a thread stepping
  envs runs beside a thread in torch (a learner) instead of taking turns with it
  (docs/performance.md, overlap). The kernels touch no Python object, which is what nogil
  requires; a kernel's result does not depend on it.

:data:`JIT_NOALLOC` adds ``_nrt=False`` for the kernels that never allocate (everything
on the closed loop's hot path): numba's runtime (NRT) otherwise increfs every array
argument on entry and decrefs it on exit, a large share of a right-hand-side evaluation
over the parameter and workspace tuples (docs/performance.md). Such a kernel cannot
create arrays, nor call a function that does.
"""

from __future__ import annotations

FASTMATH = {"reassoc", "contract", "nsz"}
JIT = {"cache": True, "error_model": "numpy", "fastmath": FASTMATH, "nogil": True}
JIT_NOALLOC = {**JIT, "_nrt": False}
