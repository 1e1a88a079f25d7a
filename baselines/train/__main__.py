"""``python -m baselines.train ...``: the same flags as ``mm-envs train``, and the same rule for a
user's mistake (a bad value, a missing file or extra): one line naming it and exit code 2."""

from __future__ import annotations

import argparse
import sys

from baselines.train import __doc__ as _doc
from baselines.train.cli import add_arguments, run
from mm_envs._errors import loaded_user_errors

parser = argparse.ArgumentParser(prog="python -m baselines.train", description=(_doc or "").split("\n\n")[0])
add_arguments(parser)
args = parser.parse_args()

try:
    sys.exit(run(args))
except Exception as exc:
    if isinstance(exc, (ValueError, OSError, *loaded_user_errors())):
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    raise
