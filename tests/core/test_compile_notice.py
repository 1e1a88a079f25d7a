"""A first run says once, on stderr, that the kernels are compiling; a cached run says nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mm_envs.core._compile_notice import NOTICE

# two kernels of the package, each compiled on a cold cache
CODE = "from mm_envs.core.avoidance import disc, speed\nprint(disc(0.0, 0.0, 1.0, 1.0, 0.5), speed(0.5, 1.0))\n"


def _run(cache: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=600)


def test_the_notice_is_given_once_when_compiling_and_never_from_the_cache(tmp_path: Path) -> None:
    first = _run(tmp_path)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(NOTICE) == 1 and first.stderr.strip() == NOTICE, first.stderr
    second = _run(tmp_path)  # the kernels load from the cache just written
    assert second.returncode == 0 and second.stderr == "", second.stderr
    assert second.stdout == first.stdout
