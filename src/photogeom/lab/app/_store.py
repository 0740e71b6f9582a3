"""A directory of files that every process of a lab shares: the uploaded photos.

A lab served by several worker processes (``photogeom lab --workers N``) answers each
request in whichever worker is free, so a photo uploaded through one worker must be
found by the others: :class:`SharedFiles` keeps each upload as one file named by its
content key in a directory that all of them see (a temporary directory of the server,
or ``--store-dir``, which several lab hosts may share on a network file system).

- Writes are atomic: a file is written under a temporary name in the same directory and
  renamed, so a reader sees the whole file or none.
- Least recently used files go first: reading a file touches its modification time, and
  a write that takes the directory over :attr:`SharedFiles.max_bytes` removes the oldest
  files (the newest is kept even when larger). Several processes may evict at once: a
  file already gone is skipped.
- Keys are checked (letters, digits, ``-`` and ``_``, at most 64 characters), so a key from
  a URL cannot name a file elsewhere.

Examples
--------
>>> import tempfile
>>> from photogeom.lab.app._store import SharedFiles
>>> with tempfile.TemporaryDirectory() as where:
...     store = SharedFiles(where, max_bytes=10)
...     store.put("a", b"12345678")
...     store.put("b", b"1234")  # 12 bytes: "a", the oldest, goes
...     store.get("a"), store.get("b"), store.get("../etc/passwd")
(None, b'1234', None)
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

from photogeom._files import atomic_file

__all__ = ["MAX_SHARED_BYTES", "SharedFiles"]

#: The most bytes of files a shared store keeps by default (the photos' files).
MAX_SHARED_BYTES = 256 * 2**20
_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")
_SUFFIX = ".item"


class SharedFiles:
    """Files by key in ``directory``, bounded by ``max_bytes`` (see the module).

    Parameters
    ----------
    directory : str or Path
        Created when missing.
    max_bytes : int
        The most bytes the files may take together.
    """

    def __init__(self, directory: str | os.PathLike[str], max_bytes: int = MAX_SHARED_BYTES):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.max_bytes = int(max_bytes)

    def _path(self, key: object) -> Path | None:
        if not isinstance(key, str) or not _KEY.fullmatch(key):
            return None
        return self.directory / f"{key}{_SUFFIX}"

    def put(self, key: str, data: bytes) -> None:
        """Keep ``data`` under ``key`` (atomically), then evict down to the bound."""
        path = self._path(key)
        if path is None:
            raise ValueError(f"not a key of the store: {key!r}")
        with atomic_file(path) as out:  # ".<key>.item.<random>.part" until renamed
            out.write(data)
        self._evict(keep=path)

    def get(self, key: object) -> bytes | None:
        """The bytes under ``key`` (and it becomes the most recently used), else None."""
        path = self._path(key)
        if path is None:
            return None
        try:
            data = path.read_bytes()
        except OSError:
            return None
        with contextlib.suppress(OSError):
            os.utime(path)
        return data

    @property
    def nbytes(self) -> int:
        """Bytes the files take now."""
        return sum(size for _, size, _ in self._entries())

    def _entries(self) -> list[tuple[float, int, Path]]:
        entries = []
        for path in self.directory.glob(f"*{_SUFFIX}"):
            try:
                stat = path.stat()
            except OSError:
                continue  # removed by another process meanwhile
            entries.append((stat.st_mtime, stat.st_size, path))
        return entries

    def _evict(self, keep: Path) -> None:
        entries = sorted(self._entries(), key=lambda e: (e[0], e[2].name))
        total = sum(size for _, size, _ in entries)
        for _, size, path in entries:
            if total <= self.max_bytes:
                break
            if path == keep:
                continue
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
            total -= size
