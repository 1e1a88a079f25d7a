"""Keep numba's on-disk cache of the compiled kernels consistent with their sources.

numba's ``cache=True`` keys a cached kernel on the source file *of that function only*.
A kernel that calls a compiled function from another module (every kernel here calls
the model and avoidance functions) is therefore not recompiled when only the callee
changes, and silently runs stale code. Before any kernel module is imported, this
module hashes the sources of all modules that define compiled functions; when the hash
differs from the one recorded beside the cache, it deletes this package's cached
kernels (``*.nbi``/``*.nbc`` files under ``__pycache__``) so that everything is
recompiled once. Installed, unchanged packages never pay more than the hash (~1 ms).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]  # mm_envs: the kernels of every layer


def _kernel_sources() -> list[Path]:
    """Every module of the package that defines compiled functions, and ``_jit.py``
    (their compiler options)."""
    return sorted(p for p in _PACKAGE.rglob("*.py") if p.name == "_jit.py" or "njit" in p.read_text(encoding="utf-8"))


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
