"""The export's output files: checked names, and text written whole or not at all
(:func:`photogeom._files.atomic_file`)."""

from __future__ import annotations

import os
from pathlib import Path

from photogeom._files import atomic_file
from photogeom.core.validation import quote
from photogeom.errors import InputError

__all__ = ["check_output_file", "write_text_atomically"]


def check_output_file(path: str | os.PathLike[str], suffixes: tuple[str, ...]) -> Path:
    """The output path, refused when its directory is missing, it is a directory, or its
    suffix is not one of ``suffixes`` (lower case, with the dot)."""
    out = Path(path)
    if out.suffix.lower() not in suffixes:
        raise InputError(
            f"out: expected a file name ending in {' or '.join(suffixes)}, got {quote(str(out))}"
        )
    if out.is_dir():
        raise InputError(f"out: {quote(str(out))} is a directory")
    if not out.resolve().parent.is_dir():
        raise InputError(f"out: no directory {quote(str(out.resolve().parent))}")
    return out


def write_text_atomically(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, newline "\\n") to ``path`` through a temporary file that is
    renamed when complete, so that an interrupted write leaves the old file intact.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "note.txt"
    >>> write_text_atomically(out, "hello\\n").read_text()
    'hello\\n'
    """
    out = Path(path)
    with atomic_file(out) as f:
        f.write(text.encode("utf-8"))
    return out
