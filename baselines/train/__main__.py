"""``python -m baselines.train ...``: the same flags as ``mm-envs train``, and the same rule for a
user's mistake (a bad value, a missing file or extra): one line naming it and exit code 2."""

from __future__ import annotations

import argparse
import sys

from baselines.train import __doc__ as _doc
from baselines.train.cli import add_arguments, run

parser = argparse.ArgumentParser(prog="python -m baselines.train", description=(_doc or "").split("\n\n")[0])
add_arguments(parser)
args = parser.parse_args()


def _user_errors() -> tuple[type, ...]:
    """A user's mistakes: bad values, missing files, and the package's own error types (looked up
    only if their modules were loaded, as ``mm-envs`` does)."""
    kinds = (
        getattr(sys.modules.get(m), n, None)
        for m, n in (("mm_envs.scenario", "ScenarioError"), ("mm_envs.core._extras", "MissingExtraError"))
    )
    return (ValueError, OSError, *(k for k in kinds if k is not None))


try:
    sys.exit(run(args))
except Exception as exc:
    if isinstance(exc, _user_errors()):
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    raise
