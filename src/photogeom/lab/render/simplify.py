"""Visually lossless decimation of polylines, for the renderers' hot paths.

:func:`simplify_polyline` is Ramer-Douglas-Peucker run on every NaN-separated part of a
polyline at once: each pass splits every open interval of every part at its vertex
farthest from the interval's chord, until every dropped vertex lies within the tolerance
of the chord that replaces it. So the simplified polyline stays within the tolerance of
the original everywhere (Hausdorff distance, both ways); part ends and NaN breaks stay
where they were, and straight runs shrink to their ends.

The Plotly renderer applies it at the edge of the lab's frame payload with a tolerance of
a fraction of a pixel of the panel as displayed (``photogeom.lab.render.plotly``); exports
(matplotlib, SVG) draw every vertex. Plotly itself simplifies every line it draws with a
tolerance of 0.75 px (``baseTolerance`` in plotly.js's ``line_points.js``), so vertices
closer than that to their neighbours' chord were never drawn anyway.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import InputError

__all__ = ["simplify_polyline"]


def _tolerances(tolerance: float | Sequence[float]) -> tuple[float, float]:
    try:
        pair = tuple(float(t) for t in tolerance) if isinstance(tolerance, Sequence) else ()
        tx, ty = pair if pair else (float(tolerance), float(tolerance))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        tx = ty = math.nan
    if not (math.isfinite(tx) and math.isfinite(ty) and tx > 0 and ty > 0):
        raise InputError(f"tolerance: expected one or two positive numbers, got {tolerance!r}")
    return tx, ty


def _distance2(
    px: FloatArray, py: FloatArray, ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray
) -> FloatArray:
    """Squared distances of the points p to the segments a-b (to a where a = b)."""
    dx, dy = bx - ax, by - ay
    px, py = px - ax, py - ay
    length2 = dx * dx + dy * dy
    t = np.divide(px * dx + py * dy, length2, out=np.zeros_like(px), where=length2 > 0)
    np.clip(t, 0.0, 1.0, out=t)
    px -= t * dx
    py -= t * dy
    return px * px + py * py


def simplify_polyline(points: ArrayLike, tolerance: float | Sequence[float]) -> FloatArray:
    """The polyline without the vertices whose removal moves it by at most ``tolerance``.

    Parameters
    ----------
    points : array-like, shape (N, 2)
        Vertices; rows that are not finite (NaN) separate parts and are kept as they are.
    tolerance : float or (float, float)
        The largest distance a dropped vertex may have from the chord that replaces it, in
        the units of ``points``; a pair (tx, ty) measures along x in units of tx and along
        y in units of ty (for axes of different scales: the tolerance in pixels times the
        units per pixel of each axis).

    Returns
    -------
    ndarray, shape (M, 2)
        A subset of the rows of ``points`` in their order (M <= N): every non-finite row,
        the first and last vertex of every part, and the vertices needed to keep every
        dropped vertex within the tolerance of the segment that replaces it.

    Examples
    --------
    >>> from photogeom.lab.render.simplify import simplify_polyline
    >>> simplify_polyline([[0, 0], [1, 0.01], [2, 0], [2, 1]], 0.05)
    array([[0., 0.],
           [2., 0.],
           [2., 1.]])
    """
    pts = as_array(points, "points", (2,), finite=False)
    if pts.ndim != 2:
        raise InputError(f"points: expected an array of shape (N, 2), got shape {pts.shape}")
    tx, ty = _tolerances(tolerance)
    n = len(pts)
    if n < 3:
        return pts.copy()
    finite = np.all(np.isfinite(pts), axis=1, keepdims=False).astype(bool)
    x, y = pts[:, 0] / tx, pts[:, 1] / ty  # distances in units of the tolerance
    keep: NDArray[np.bool_] = ~finite
    keep[0] = keep[-1] = True
    keep[1:-1] |= ~(finite[:-2] & finite[2:])  # part ends (a gap or the array's end)
    # A vertex beyond the tolerance from its neighbours' chord stays: kept at once, it
    # spares the passes below (a jagged coastline keeps nearly every vertex).
    with np.errstate(invalid="ignore"):
        keep[1:-1] |= _distance2(x[1:-1], y[1:-1], x[:-2], y[:-2], x[2:], y[2:]) > 1.0
    # The vertices not decided yet, in order, each with the chord it lies under: the kept
    # vertices before and after it.
    active = np.flatnonzero(~keep)
    kept = np.flatnonzero(keep)
    pos = np.searchsorted(kept, active)
    left, right = kept[pos - 1], kept[pos]
    while active.size:
        dist2 = _distance2(x[active], y[active], x[left], y[left], x[right], y[right])
        # One group per chord: the active vertices under one chord are consecutive.
        new_chord = np.empty(len(active), dtype=bool)
        new_chord[0] = True
        np.not_equal(left[1:], left[:-1], out=new_chord[1:])
        group = np.cumsum(new_chord) - 1
        group_max = np.maximum.reduceat(dist2, np.flatnonzero(new_chord))[group]
        far = group_max > 1.0
        if not far.any():
            break
        # Split each far chord at its farthest vertex (the first, if there are ties).
        candidates = np.flatnonzero(far & (dist2 == group_max))
        g = group[candidates]
        first = np.empty(len(candidates), dtype=bool)
        first[0] = True
        np.not_equal(g[1:], g[:-1], out=first[1:])
        splits = candidates[first]
        keep[active[splits]] = True
        at = np.zeros(group[-1] + 1, dtype=np.intp)
        at[g[first]] = active[splits]
        at = at[group]  # the split vertex of each active vertex's chord
        stay = far & (active != at)
        active, at, left, right = active[stay], at[stay], left[stay], right[stay]
        before = active < at
        left = np.where(before, left, at)
        right = np.where(before, at, right)
    return pts[keep]
