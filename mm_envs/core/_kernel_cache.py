"""Keep numba's on-disk cache of the compiled kernels consistent with their sources.

numba's ``cache=True`` keys a cached kernel on the source file *of that function only*.
A kernel that calls a compiled function from another module (every kernel here calls
the model and avoidance functions) is therefore not recompiled when only the callee
changes, and silently runs stale code; nor when a module-level constant it reads (an
index of a record) changes in another module. Before any kernel module is imported, this
module hashes the sources of all modules that define compiled functions or records; when the hash
differs from the one recorded beside the cache, it deletes this package's cached
kernels (``*.nbi``/``*.nbc`` files under ``__pycache__``) so that everything is
recompiled once. Installed, unchanged packages never pay more than the hash (~1 ms).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]  # mm_envs: the kernels of every layer


# modules without compiled functions whose contents are frozen into the kernels: the
# compiler options, and the environment records (index constants and named tuples)
_FROZEN_INTO_KERNELS = ("_jit.py", "records.py")


def _kernel_sources() -> list[Path]:
    """Every module of the package that defines compiled functions, and those in
    :data:`_FROZEN_INTO_KERNELS` (compiler options, record layouts)."""
    return sorted(
        p for p in _PACKAGE.rglob("*.py") if p.name in _FROZEN_INTO_KERNELS or "njit" in p.read_text(encoding="utf-8")
    )


def _sources_hash(sources: list[Path]) -> str:
    h = hashlib.sha256()
    for p in sources:
        h.update(str(p.relative_to(_PACKAGE)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def ensure_fresh_cache() -> None:
    """Delete this package's cached kernels if any kernel source changed since they were built."""
    sources = _kernel_sources()
    digest = _sources_hash(sources)
    stamp = _PACKAGE / "__pycache__" / "kernel_sources.sha256"
    try:
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return
        for cache_dir in {p.parent / "__pycache__" for p in sources}:
            if cache_dir.is_dir():
                for f in cache_dir.iterdir():
                    if f.suffix in (".nbi", ".nbc"):
                        f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest + "\n")
    except OSError:
        # read-only install: numba then caches elsewhere, keyed on the unchanged files
        pass


ensure_fresh_cache()
