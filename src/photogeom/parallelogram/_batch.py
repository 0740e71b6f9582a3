"""Per-problem status of a batch of parallelogram problems: a bad problem fails alone.

A failure of LAPACK inside a stage (``LinAlgError``) counts as a degenerate problem.

With ``errors="raise"`` the first bad problem raises, its index in the message; with
``errors="status"`` it gets a status ("invalid_input" for an InputError, "degenerate" for a
DegenerateConfigurationError) and the message, and the others are solved. A stage of
van den Heuvel's (1997) method that fails on a block of rows (e.g. step 2, eqs. 22-26, on
collinear object points) is bisected down to the rows that fail.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError

__all__ = ["Batch", "RowWarnings", "flat", "warning_texts"]

#: below this many rows, warnings given for many rows at once are kept row by row
_FEW_ROWS = 16


class RowWarnings(defaultdict[int, list[str]]):
    """The warnings of the rows of a batch: row -> its texts, and texts given to many rows
    at once (:meth:`add_rows`: a list of (rows, texts), one text per row, kept as they are
    until :func:`warning_texts` builds the result's array)."""

    def __init__(self) -> None:
        super().__init__(list)
        self.bulk: list[tuple[NDArray[np.intp], list[str]]] = []

    def add_rows(self, rows: NDArray[np.intp], texts: list[str]) -> None:
        """The warning ``texts[k]`` for row ``rows[k]``, after the warnings each row has."""
        if rows.size <= _FEW_ROWS or any(self.values()) or self.bulk:
            for row, text in zip(rows.tolist(), texts, strict=True):
                self[row].append(text)
            return
        self.bulk.append((rows, texts))


def warning_texts(n: int, warnings: Mapping[int, list[str]]) -> NDArray[np.object_]:
    """The (n,) array of each row's warnings as a tuple, repeated texts dropped: the texts
    given to many rows at once (``RowWarnings.bulk``) first, then those given row by row."""
    texts = np.empty(n, dtype=object)
    texts.fill(())
    for rows, found in getattr(warnings, "bulk", ()):
        texts[rows] = np.fromiter(((text,) for text in found), dtype=object, count=len(found))
    for row, found in warnings.items():
        if found:
            texts[row] = tuple(dict.fromkeys((*texts[row], *found)))
    return texts


class Batch:
    """Per-problem status of a flattened batch of n problems of leading shape ``shape``."""

    def __init__(self, n: int, errors: str, shape: tuple[int, ...]) -> None:
        self.n = n
        self.errors = errors
        self.shape = shape
        self.ok = np.ones(n, dtype=bool)
        self.failures: dict[int, tuple[str, str]] = {}  # row -> (status, message)
        self.warnings = RowWarnings()  # rows with warnings

    @property
    def good(self) -> NDArray[np.intp]:
        """The rows that have not failed."""
        return np.flatnonzero(self.ok)

    def fail(self, i: int, exc: PhotogeomError) -> None:
        """Row ``i`` failed with ``exc`` (raised at once with errors="raise")."""
        if self.errors == "raise":
            pos = tuple(int(k) for k in np.unravel_index(i, self.shape))
            where = "" if not pos else f" (problem {pos[0] if len(pos) == 1 else pos})"
            raise type(exc)(f"{exc}{where}") from None
        self.ok[i] = False
        self.failures[i] = (
            "invalid_input" if isinstance(exc, InputError) else "degenerate",
            str(exc),
        )

    def run(
        self, stage: Callable[[NDArray[np.intp]], dict[str, Any]], idx: NDArray[np.intp]
    ) -> tuple[NDArray[np.intp], dict[str, Any]]:
        """Run ``stage`` on the rows ``idx`` at once; if it fails, bisect so that only the
        bad rows fail (a few bad rows cost O(log n) extra calls, not n). Returns the rows
        that succeeded and their stacked outputs."""
        if idx.size == 0:
            return idx, {}
        try:
            return idx, stage(idx)
        except (PhotogeomError, np.linalg.LinAlgError) as exc:
            if idx.size == 1:
                self.fail(int(idx[0]), _package_error(exc))
                return idx[:0], {}
        half = idx.size // 2
        ia, a = self.run(stage, idx[:half])
        ib, b = self.run(stage, idx[half:])
        if not a:
            return ib, b
        if not b:
            return ia, a
        return np.concatenate([ia, ib]), {k: np.concatenate([a[k], b[k]]) for k in a}


def _package_error(exc: Exception) -> PhotogeomError:
    """A LAPACK failure (an SVD that did not converge, ...) as the problem's failure."""
    if isinstance(exc, PhotogeomError):
        return exc
    return DegenerateConfigurationError(f"numerical failure of the solution ({exc})")


def flat(
    a: FloatArray,
    shape: tuple[int, ...],
    n: int,
    trailing: tuple[int, ...],
    *,
    copy: bool = True,
) -> FloatArray:
    """``a`` broadcast to the batch ``shape`` and flattened to (n, *trailing): a copy, or
    with ``copy=False`` a view of ``a`` when it has that shape already as C-contiguous
    float64 (for inputs that the stages only read: no pass over a large array)."""
    try:
        b = np.broadcast_to(a, (*shape, *trailing))
    except ValueError:
        raise InputError(
            f"inputs: an argument of shape {a.shape} does not broadcast to the batch {shape}"
        ) from None
    if not copy and b.shape == np.shape(a):
        return np.ascontiguousarray(a, dtype=np.float64).reshape(n, *trailing)
    return np.array(b, dtype=np.float64).reshape(n, *trailing)
