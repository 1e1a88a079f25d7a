"""Optional dependencies (the package's extras), imported where they are needed.

``import mm_envs`` needs numpy, numba, gymnasium and pettingzoo only. Drawing needs the
``plot`` extra (matplotlib, imageio, moviepy), learning the ``rl`` extra (torch,
stable-baselines3, PyYAML, tqdm). :func:`require` imports one of them or raises
:class:`MissingExtraError`, one line that names the extra to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra."""


def require(module: str, extra: str, what: str) -> ModuleType:
    """``import module``, or raise :class:`MissingExtraError` naming ``extra``.

    :param module: the module to import (e.g. ``"matplotlib.figure"``).
    :param extra: the package extra that installs it (``"plot"`` or ``"rl"``).
    :param what: what needs it, for the message (e.g. ``"rendering"``).
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        raise MissingExtraError(
            f'{what} needs {top}, which is not installed ({exc}); install the {extra} extra: pip install "mm-envs[{extra}]"'
        ) from None
