"""Bounded numeric options of the command line, checked by argparse before any work.

Every numeric option of every command has a range stated in its ``--help`` text; a value
outside it (or not a number, or ``1e400``, or 5,000 digits) is one line and exit 2.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from pathlib import Path

from photogeom.core.validation import quote

__all__: list[str] = []

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_INTEGER = re.compile(r"[+-]?\d+", re.ASCII)


def file_name(path: str) -> str:
    """A file named in a message: the path as given, or ``.../name`` when it is long."""
    if len(path) <= 60:
        return path
    name = Path(path).name
    return f".../{name}" if len(name) <= 56 else quote(name)


def bounded_int(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer from lo to hi (ASCII digits only)."""

    def convert(text: str) -> int:
        s = text.strip()
        if len(s) > 20 or not _INTEGER.fullmatch(s) or not lo <= int(s) <= hi:
            raise argparse.ArgumentTypeError(
                f"expected an integer from {lo} to {hi}, got {quote(text)}"
            )
        return int(s)

    return convert


def bounded_float(lo: float, hi: float) -> Callable[[str], float]:
    """An argparse ``type``: a finite number from lo to hi (ASCII digits only)."""

    def convert(text: str) -> float:
        s = text.strip()
        value = float(s) if len(s) <= 40 and _NUMBER.fullmatch(s) else math.nan
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(
                f"expected a number from {lo:g} to {hi:g}, got {quote(text)}"
            )
        return value

    return convert
