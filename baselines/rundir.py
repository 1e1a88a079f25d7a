"""The output directory of a command (``--out``): checked before any work, and never mixed
with an earlier run's files.

A command that writes a run into a directory calls :func:`prepare_out` first: a path that
cannot hold the run fails at once (not after an hour of work), and a directory that already
holds a run of that command is refused unless ``--overwrite`` is given, in which case that
run's files are removed first, so that no file of the old run is left beside the new ones.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Sequence
from pathlib import Path

from mm_envs._io import writable_dir

__all__ = ["prepare_out"]


def _previous(out: Path, artefacts: Sequence[str]) -> list[Path]:
    return sorted({p for pattern in artefacts for p in out.glob(pattern)})


def prepare_out(out: str | Path, artefacts: Sequence[str], overwrite: bool, what: str) -> Path:
    """Make ``out`` ready for a new run: created, writable, and holding none of ``artefacts``.

    :param out: the directory (``--out``).
    :param artefacts: the glob patterns of the files (or directories) a run writes there;
        the first names the file that marks a run.
    :param overwrite: remove an earlier run's artefacts instead of refusing (``--overwrite``).
    :param what: the kind of run, for the messages (``"a benchmark"``).
    :return: the directory.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: not a directory")
    old = _previous(out, artefacts) if out.is_dir() else []
    if old and not overwrite:
        raise ValueError(
            f"--out {out} holds {what} already ({', '.join(p.name for p in old[:3])}{', ...' if len(old) > 3 else ''}); "
            "pass --overwrite to replace it, or choose another --out"
        )
    writable_dir(out, f"--out {out}")
    for p in old:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    return out
