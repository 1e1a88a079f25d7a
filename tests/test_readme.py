"""The README runs as written: every ``bash`` and ``python`` block, in order, from a directory
that holds what the repository root does (its ``baselines/`` files), with two rules:

* the install and the test run (``pip install``, ``python -m pytest``) are what CI does
  itself, so they are left out (the test would run itself);
* ``mm-envs train``, ``mm-envs benchmark`` and ``mm-envs sweep`` run with ``--quick``, the
  smoke run the README names for them (without it they take the minutes to hours it says).

Python blocks run as scripts outside that directory, so they import the installed package
(whose kernels are compiled) and not a copy.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```(bash|python)\n(.*?)^```", re.S | re.M)
LEFT_OUT = ("pip install", "python -m pytest")  # CI runs these itself
QUICK = re.compile(r"(^|;\s*)mm-envs (train|benchmark|sweep)\b", re.M)


def readme_blocks(text: str) -> list[tuple[str, str]]:
    """The README's ``(language, code)`` blocks, in order."""
    return [(m.group(1), m.group(2)) for m in BLOCK.finditer(text)]


def runnable_bash(code: str) -> str:
    """A bash block as the test runs it: continuation lines joined, the install and the tests left
    out of every ``&&`` chain, ``--quick`` after the long commands."""
    lines = []
    for line in code.replace("\\\n", " ").splitlines():
        if line.strip().startswith("#") or not line.strip():
            continue
        parts = [p for p in line.split("&&") if not p.strip().startswith(LEFT_OUT)]
        if parts:
            lines.append(QUICK.sub(r"\1mm-envs \2 --quick", "&&".join(parts).strip()))
    return "set -euo pipefail\n" + "\n".join(lines) + "\n"


def test_the_rules_leave_out_only_the_install_and_add_quick_only_to_the_long_commands() -> None:
    code = 'pip install -e ".[all]" && mm-envs simulate scenario1 --out runs/s && python -m pytest -q\n'
    code += "mm-envs train --algo sac \\\n  --out runs/t  # 30 min\nmm-envs results runs/b; mm-envs benchmark zero\n"
    assert runnable_bash(code).splitlines()[1:] == [
        "mm-envs simulate scenario1 --out runs/s",
        "mm-envs train --quick --algo sac    --out runs/t  # 30 min",
        "mm-envs results runs/b; mm-envs benchmark --quick zero",
    ]


def test_every_block_of_the_readme_runs_as_written(tmp_path: Path) -> None:
    blocks = readme_blocks((ROOT / "README.md").read_text())
    assert len(blocks) >= 5 and {lang for lang, _ in blocks} == {"bash", "python"}
    work = tmp_path / "root"
    work.mkdir()
    (work / "baselines").symlink_to(ROOT / "baselines")  # the files the commands name
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}
    for k, (lang, code) in enumerate(blocks):
        if lang == "bash":
            cmd = ["bash", "-c", runnable_bash(code)]
        else:
            script = scripts / f"block_{k}.py"
            script.write_text(code)
            cmd = [sys.executable, str(script)]
        res = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=2400)
        assert res.returncode == 0, f"README block {k} ({lang}) failed:\n{code}\n--- stderr:\n{res.stderr[-4000:]}"
    # what the commands promised to write
    for path in ("runs/scenario2/summary.json", "runs/cmp.gif", "runs/bench/benchmark.json", "runs/roa/roa.npz"):
        assert (work / path).is_file(), path
