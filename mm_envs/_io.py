"""Atomic writes of the package's artefacts: a reader, or a run interrupted while it writes,
never sees half a file (an interrupted in-place save once left a 22-byte checkpoint that no
longer loaded).

Every artefact is written to a temporary file beside its target (same directory, so the
same file system; same suffix, so writers that infer a format or append one, such as
``numpy.savez`` and matplotlib's ``savefig``, behave as for the target) and renamed over
the target once complete (:func:`os.replace` is atomic on POSIX and Windows).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "replace_dir", "writable_dir", "writable_parent", "write_bytes", "write_text"]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; renamed to ``path`` when the block
    ends without an error, removed otherwise.

    :param path: the artefact's final path (its directory must exist).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    :param path: the file.
    :param text: its content.
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    :param path: the file.
    :param data: its content.
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def writable_dir(directory: str | Path, what: str) -> Path:
    """Create ``directory`` and check that a file can be written in it, before any work
    whose result it will hold; a ``ValueError`` naming ``what`` otherwise.

    :param directory: the directory.
    :param what: the path's name for the message (``"--out runs/x"``).
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"{what}: cannot write there ({exc.strerror or exc})") from None
    return directory


def writable_parent(path: str | Path, what: str) -> Path:
    """:func:`writable_dir` of the directory of the file ``path`` (which must not be a directory).

    :param path: the file to be written later.
    :param what: its name for the message (``"out"``, ``"--out"``).
    """
    parent = writable_dir(Path(path).parent, f"{what} {str(path)!r}")
    if Path(path).is_dir():
        raise ValueError(f"{what} {str(path)!r}: a directory, not a file name")
    return parent


def replace_dir(tmp: str | Path, dest: str | Path) -> Path:
    """Put the complete directory ``tmp`` in the place of ``dest`` (an RLlib checkpoint, a
    module copy): the old one is renamed away first and removed last, so ``dest`` is at every
    moment either the old directory or the new one, never half of one.

    :param tmp: the new directory, written completely beside ``dest``.
    :param dest: the directory to replace (may not exist yet).
    """
    tmp, dest = Path(tmp), Path(dest)
    old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
    if dest.exists():
        os.replace(dest, old)
    os.replace(tmp, dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest
