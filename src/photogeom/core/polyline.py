"""Polylines as arrays: parts joined by NaN rows, so that one array (one plot trace) can
carry a whole wire frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array

__all__ = ["join_parts"]


def join_parts(parts: Sequence[ArrayLike], dim: int) -> FloatArray:
    """Join parts of shape (N_i, dim) — or single points, shape (dim,) — into one array of
    shape (N, dim) with a row of NaN between consecutive parts; empty parts are skipped.

    Raises
    ------
    InputError
        Naming the first part of another shape.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.polyline import join_parts
    >>> join_parts([[[0, 0], [1, 0]], np.empty((0, 2)), [2, 2]], 2)  # the empty part is skipped
    array([[ 0.,  0.],
           [ 1.,  0.],
           [nan, nan],
           [ 2.,  2.]])
    """
    arrays = [
        a
        for a in (
            as_array(p, f"part {k}", (dim,), finite=False).reshape(-1, dim)
            for k, p in enumerate(parts)
        )
        if a.size
    ]
    if not arrays:
        return np.empty((0, dim))
    gap = np.full((1, dim), np.nan)
    pieces: list[FloatArray] = [gap] * (2 * len(arrays) - 1)
    pieces[::2] = arrays
    return np.concatenate(pieces)
