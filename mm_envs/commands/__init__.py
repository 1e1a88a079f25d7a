"""The core commands of ``mm-envs`` (``simulate``, ``scenarios``) and what every command shares.

Each command is a module with ``add_arguments(parser)`` and ``run(args) -> int``; the
command line (:mod:`mm_envs.cli`) imports a command's module only when that command is
parsed, and a module imports the package's heavy layers (numba kernels, torch) only inside
``run``, so that ``mm-envs --help`` starts at once. The core commands import nothing of
``baselines``: they work without the lab and in a folder that holds another ``baselines``.
"""

from __future__ import annotations

__all__ = ["EXIT_FAILED", "EXIT_OK", "EXIT_USAGE", "CommandError"]

EXIT_OK = 0
EXIT_FAILED = 1  # a run that worked but did not reach its goal (``simulate --strict``)
EXIT_USAGE = 2  # a usage or input error: one message on stderr, no traceback


class CommandError(Exception):
    """An error to report as one line on stderr with exit code 2."""
