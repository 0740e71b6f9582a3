"""Files written whole or not at all: a temporary file beside the target, renamed over it.

Every output photogeom writes (the batch tables of ``photogeom orient``, the camera files
of ``photogeom export-camera``) goes through :func:`atomic_file`, so that an error, an
interrupt or a full disk leaves the old file as it was and no partial file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

__all__ = ["atomic_file", "new_file_mode"]


def new_file_mode(target: str | os.PathLike[str]) -> int:
    """The permissions an output gets: the old file's, else a new file's (0666 less the
    umask), never the private 0600 of a temporary file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> old = pathlib.Path(tempfile.mkdtemp()) / "old.txt"
    >>> _ = old.write_text("x"); old.chmod(0o640)
    >>> oct(new_file_mode(old))
    '0o640'
    """
    try:
        return os.stat(target).st_mode & 0o7777
    except OSError:
        umask = os.umask(0o022)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """A binary file that replaces ``path`` when the ``with`` block completes; on any
    exception (KeyboardInterrupt included) it is removed and ``path`` is left untouched.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "table.csv"
    >>> with atomic_file(out) as f:
    ...     _ = f.write(b"a,b\\n1,2\\n")
    >>> out.read_text()
    'a,b\\n1,2\\n'
    >>> try:
    ...     with atomic_file(out) as f:
    ...         _ = f.write(b"half a ro")
    ...         raise KeyboardInterrupt
    ... except KeyboardInterrupt:
    ...     pass
    >>> out.read_text(), sorted(p.name for p in out.parent.iterdir())
    ('a,b\\n1,2\\n', ['table.csv'])
    """
    target = Path(path)
    mode = new_file_mode(target)
    fd, tmp = tempfile.mkstemp(
        dir=target.resolve().parent, prefix=f".{target.name}.", suffix=".part"
    )
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)
            yield f
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
