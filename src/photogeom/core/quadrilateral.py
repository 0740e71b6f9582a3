"""Image quadrilaterals: are four corners, in cyclic order, the image of a parallelogram in
front of the camera? The classifier behind every method that starts from four corners (the
orientation of van den Heuvel (1997), the rectification of a plane).

Corners ``(..., 4, 2)`` in any 2-D frame (pixel or photo); the test is scale-free.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError

__all__ = [
    "COLLINEAR_TOLERANCE",
    "QuadrilateralStatus",
    "check_quadrilateral",
    "quadrilateral_status",
]


#: Three corners count as "on one line" when twice their triangle's area is below this
#: fraction of the squared longest side of the quadrilateral (a sine of about 1e-9).
COLLINEAR_TOLERANCE = 1e-9


class QuadrilateralStatus:
    """Status codes of :func:`quadrilateral_status` (0 is good).

    Examples
    --------
    >>> from photogeom.core.quadrilateral import QuadrilateralStatus, quadrilateral_status
    >>> status, messages = quadrilateral_status([[0, 0], [4, 0], [1, 1], [0, 4]])  # a dart
    >>> int(status) == QuadrilateralStatus.NON_CONVEX
    True
    """

    OK = 0
    COLLINEAR = 1
    SELF_INTERSECTING = 2
    NON_CONVEX = 3


def _triangle_dets(xy: FloatArray) -> FloatArray:
    """2-D determinants of the triangles (P_{m+1}, P_{m+2}, P_{m+3}), m = 0..3; (..., 4)."""
    out = []
    for m in range(4):
        a, b, c = xy[..., (m + 1) % 4, :], xy[..., (m + 2) % 4, :], xy[..., (m + 3) % 4, :]
        u, v = b - a, c - a
        out.append(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    return np.stack(out, axis=-1)


def quadrilateral_status(photo_points: ArrayLike) -> tuple[NDArray[np.int_], list[str]]:
    """Classify image quadrilaterals; never raises for bad geometry.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
        Finite corners in cyclic order.

    Returns
    -------
    status : ndarray of int, shape (...)
        A :class:`QuadrilateralStatus` code per quadrilateral.
    messages : list of str
        One sentence per quadrilateral in C order ("" where the status is OK).

    Examples
    --------
    >>> from photogeom.core.quadrilateral import quadrilateral_status
    >>> status, messages = quadrilateral_status([[[0, 0], [2, 0], [2, 1], [0, 1]],
    ...                                          [[0, 0], [1, 1], [2, 2], [0, 1]]])
    >>> status.tolist(), messages[0]
    ([0, 1], '')
    >>> messages[1]
    'photo_points: three corners (P1, P2, P3) lie on or near one line'
    """
    xy = as_array(photo_points, "photo_points", (4, 2))
    # The test is scale-free; centring and scaling first keeps squares of huge coordinates
    # finite (no overflow), and leaves the signs of the determinants as they are.
    xy = xy - xy.mean(axis=-2, keepdims=True)
    scale = np.max(np.abs(xy), axis=(-2, -1), keepdims=True)
    xy = xy / np.where(scale > 0, scale, 1.0)
    dets = _triangle_dets(xy)
    diff = xy[..., :, None, :] - xy[..., None, :, :]
    longest2 = np.max(np.sum(diff * diff, axis=-1), axis=(-2, -1))
    near = np.abs(dets) <= COLLINEAR_TOLERANCE * longest2[..., None]
    positive = np.sum(dets > 0, axis=-1)
    odd = np.minimum(positive, 4 - positive)
    status = np.where(
        np.any(near, axis=-1) | (longest2 == 0),
        QuadrilateralStatus.COLLINEAR,
        np.where(
            odd == 2,
            QuadrilateralStatus.SELF_INTERSECTING,
            np.where(odd == 1, QuadrilateralStatus.NON_CONVEX, QuadrilateralStatus.OK),
        ),
    ).astype(np.int_)
    messages = [""] * status.size
    flat_status = status.reshape(-1)
    flat_dets = dets.reshape(-1, 4)
    flat_near = near.reshape(-1, 4)
    for n in np.flatnonzero(flat_status):
        code = flat_status[n]
        if code == QuadrilateralStatus.COLLINEAR:
            m = int(np.argmax(flat_near[n]))
            names = ", ".join(f"P{(m + k) % 4 + 1}" for k in (1, 2, 3))
            messages[n] = f"photo_points: three corners ({names}) lie on or near one line"
        elif code == QuadrilateralStatus.SELF_INTERSECTING:
            messages[n] = (
                "photo_points: the quadrilateral is self-intersecting (corners not in "
                "cyclic order): two corners would lie behind the camera"
            )
        else:
            signs = flat_dets[n] > 0
            minority = signs if signs.sum() == 1 else ~signs
            m = int(np.argmax(minority))  # the triangle without corner m has the odd sign
            r = (m + 2) % 4  # ... so the corner opposite m is the reflex one
            messages[n] = (
                f"photo_points: the quadrilateral is not convex (reflex corner P{r + 1}): no "
                f"parallelogram in front of the camera projects to it (P{m + 1} would lie "
                "behind the camera)"
            )
    return status, messages


def check_quadrilateral(photo_points: ArrayLike) -> FloatArray:
    """Return the corners (..., 4, 2) as float64, or raise for a bad quadrilateral.

    Raises
    ------
    InputError
        Wrong shape, NaN or inf.
    DegenerateConfigurationError
        Three corners on (or near) one line, a self-intersecting or a non-convex
        quadrilateral (which no parallelogram in front of the camera projects to).

    Examples
    --------
    >>> from photogeom.core.quadrilateral import check_quadrilateral
    >>> check_quadrilateral([[0, 0], [2, 0], [2, 1], [0, 1]]).shape
    (4, 2)
    >>> check_quadrilateral([[0, 0], [2, 1], [2, 0], [0, 1]])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    photogeom.errors.DegenerateConfigurationError: ...
    """
    xy = as_array(photo_points, "photo_points", (4, 2))
    status, messages = quadrilateral_status(xy)
    bad = np.flatnonzero(status.reshape(-1))
    if bad.size:
        where = "" if status.ndim == 0 else f" (problem {np.unravel_index(bad[0], status.shape)})"
        raise DegenerateConfigurationError(messages[bad[0]] + where)
    return xy
