"""One notice on stderr when numba compiles this package's kernels.

Compilation happens once after an install or an update of a kernel source (then the
kernels load from numba's cache, :mod:`mm_envs.core._kernel_cache`), and it is long: on an
idle 2-core machine about 40 s before the first :func:`~mm_envs.core.simulate.simulate`
and 70 s more before the first environment step (several minutes on a busy one). Without
a word it looks like a hang, so the first compilation of a package kernel in a process
says so, once.

The notice is a ``logging`` warning of the ``mm_envs`` logger: with no logging configured
Python prints just its text on stderr; an application that configures logging routes it
(pytest captures it as a log record). numba reports a compilation through its event API
(``numba:compile``), which a load from the cache does not trigger.
"""

from __future__ import annotations

import logging
from typing import Any

from numba.core import event

__all__ = ["NOTICE"]

NOTICE = (
    "mm-envs: compiling the numba kernels. This happens once after an install or an update (they are "
    "cached in the package's __pycache__): about 40 s before the first simulate() and 70 s more before "
    "the first environment step on an idle 2-core machine, longer on a busy one."
)

_LOG = logging.getLogger("mm_envs")


class _FirstCompilation(event.Listener):
    """Logs :data:`NOTICE` at the first compilation of a function of this package."""

    def __init__(self) -> None:
        self.told = False

    def on_start(self, ev: Any) -> None:
        if self.told:
            return
        func = getattr(ev.data.get("dispatcher"), "py_func", None)
        if getattr(func, "__module__", "").startswith("mm_envs."):
            self.told = True
            _LOG.warning(NOTICE)

    def on_end(self, ev: Any) -> None:
        pass


event.register("numba:compile", _FirstCompilation())
