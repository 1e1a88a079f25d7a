"""argparse ``type=`` functions shared by every command: each refuses a value with a
message that argparse prefixes with the flag's name (``argument --seed: ...``)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TypeVar

__all__ = ["positive_float", "positive_int", "seed"]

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
