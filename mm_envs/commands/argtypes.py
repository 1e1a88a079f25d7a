"""argparse ``type=`` functions shared by every command: each refuses a value with a
message that argparse prefixes with the flag's name (``argument --seed: ...``); and the
deprecated spellings of renamed flags (:func:`add_deprecated`)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

__all__ = ["REMOVED_IN", "add_deprecated", "positive_float", "positive_int", "seed"]

# the release that drops the deprecated spellings (they are kept for one release)
REMOVED_IN = "0.8"

T = TypeVar("T", int, float)


def _parse(text: str, convert: Callable[[str], T], ok: Callable[[T], bool], need: str) -> T:
    """``convert(text)`` if it converts and passes ``ok``; else the argparse error saying ``need``."""
    try:
        v = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {need}, got {text!r}") from None
    if not ok(v):
        raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A positive finite number (``nan`` and ``inf`` refused)."""
    return _parse(text, float, lambda v: v > 0 and math.isfinite(v), "a positive finite number")


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _parse(text, int, lambda v: v >= 1, "a positive integer")


def seed(text: str) -> int:
    """A seed: an integer >= 0."""
    return _parse(text, int, lambda v: v >= 0, "a non-negative integer")


class _Deprecated(argparse.Action):
    """A renamed flag's old spelling: stores into the new flag's ``dest`` and says, once per
    use on stderr, which flag replaces it."""

    def __init__(self, option_strings: Sequence[str], dest: str, new: str, **kwargs: Any) -> None:
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option: str | None = None
    ) -> None:
        print(
            f"{parser.prog}: {option} is deprecated and will be removed in {REMOVED_IN}; use {self.new}",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def add_deprecated(p: argparse.ArgumentParser, old: str, new: str, dest: str, **kwargs: Any) -> None:
    """Accept ``old``, the spelling of a flag before its rename to ``new``, for one release:
    hidden from ``--help``, it sets ``dest`` as ``new`` does and warns on stderr.

    :param p: the command's parser.
    :param old: the old spelling (``"--no-plot"``).
    :param new: the flag that replaces it (``"--no-plots"``), named in the warning.
    :param dest: the attribute ``new`` stores into.
    :param kwargs: ``type=`` or ``nargs=`` as ``new`` takes them; a flag without a value
        (``store_true``) passes ``flag=True``.
    """
    if kwargs.pop("flag", False):
        kwargs.update(nargs=0, const=True)
    p.add_argument(old, action=_Deprecated, new=new, dest=dest, help=argparse.SUPPRESS, **kwargs)
