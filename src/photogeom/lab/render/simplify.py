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

:func:`drop_specks` leaves out the parts of a polyline that are too small to be seen: a
part whose every vertex lies within the tolerance of its first one. plotly.js strokes
lines with butt caps, so a part of length L paints at most L times the line's width, and
a zero-length part nothing at all; yet the browser styles, lays out and paints each part
as an element of its own (the parallax vectors of a restitution without orientation
errors are hundreds of zero-length parts).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import InputError

__all__ = ["drop_specks", "simplify_polyline"]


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
    """Squared distances of the points p to the segments a-b (to a where a = b), in
    place in new temporaries (the hot loop of :func:`simplify_polyline`)."""
    dx, dy = bx - ax, by - ay
    px, py = px - ax, py - ay
    length2 = dx * dx + dy * dy
    np.maximum(length2, 1e-300, out=length2)  # a = b: dx = dy = 0, so t = 0
    t = px * dx
    t += py * dy
    t /= length2
    np.clip(t, 0.0, 1.0, out=t)
    dx *= t
    dy *= t
    px -= dx
    py -= dy
    px *= px
    py *= py
    px += py
    return px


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
    x, y = pts[:, 0] / tx, pts[:, 1] / ty  # distances in units of the tolerance
    finite = np.isfinite(pts[:, 0]) & np.isfinite(pts[:, 1])
    keep: NDArray[np.bool_] = ~finite
    keep[0] = keep[-1] = True
    keep[1:-1] |= ~(finite[:-2] & finite[2:])  # part ends (a gap or the array's end)
    # A vertex beyond the tolerance from its neighbours' chord stays: kept at once, it
    # spares the passes below (a jagged coastline keeps nearly every vertex).
    with np.errstate(invalid="ignore"):
        keep[1:-1] |= _distance2(x[1:-1], y[1:-1], x[:-2], y[:-2], x[2:], y[2:]) > 1.0
    # The vertices not decided yet, in order, each with the chord it lies under: the kept
    # vertices before and after it (their indices and coordinates, carried along).
    active = np.flatnonzero(~keep)
    if active.size:
        kept = np.flatnonzero(keep)
        pos = np.searchsorted(kept, active)
        _split_chords(x, y, keep, active, kept[pos - 1], kept[pos])
    return pts[keep]


def _split_chords(
    x: FloatArray,
    y: FloatArray,
    keep: NDArray[np.bool_],
    active: NDArray[np.intp],
    left: NDArray[np.intp],
    right: NDArray[np.intp],
) -> None:
    """The passes of Ramer-Douglas-Peucker on every chord at once: each splits every
    chord with a vertex beyond the tolerance (1 in these units) at its farthest vertex
    (the first, if there are ties), marked in ``keep``; the vertices under chords within
    the tolerance are dropped."""
    ax, ay = x[active], y[active]
    lx, ly, rx, ry = x[left], y[left], x[right], y[right]
    while True:
        dist2 = _distance2(ax, ay, lx, ly, rx, ry)
        # One group per chord: the active vertices under one chord are consecutive.
        new_chord = np.empty(len(active), dtype=bool)
        new_chord[0] = True
        np.not_equal(left[1:], left[:-1], out=new_chord[1:])
        group_max = np.maximum.reduceat(dist2, np.flatnonzero(new_chord))
        if not (group_max > 1.0).any():
            return
        group = np.cumsum(new_chord)
        group -= 1
        vertex_max = group_max[group]
        far = vertex_max > 1.0
        splits = np.flatnonzero(far & (dist2 == vertex_max))
        g = group[splits]
        if len(g) > 1 and not (g[1:] != g[:-1]).all():  # ties: the first of each chord
            first = np.empty(len(g), dtype=bool)
            first[0] = True
            np.not_equal(g[1:], g[:-1], out=first[1:])
            splits, g = splits[first], g[first]
        keep[active[splits]] = True
        at = np.zeros(len(group_max), dtype=np.intp)
        at[g] = splits
        far[splits] = False  # the split vertices are decided: kept
        stay = np.flatnonzero(far)
        if not stay.size:
            return
        at = at[group[stay]]  # the split vertex (position in active) of each one's chord
        before = stay < at
        split_index, sx, sy = active[at], ax[at], ay[at]
        active, ax, ay = active[stay], ax[stay], ay[stay]
        left = np.where(before, left[stay], split_index)
        right = np.where(before, split_index, right[stay])
        lx, ly = np.where(before, lx[stay], sx), np.where(before, ly[stay], sy)
        rx, ry = np.where(before, sx, rx[stay]), np.where(before, sy, ry[stay])


def drop_specks(points: ArrayLike, tolerance: float | Sequence[float]) -> FloatArray:
    """The polyline without its specks: the parts whose every vertex lies within
    ``tolerance`` of the part's first vertex.

    Parameters
    ----------
    points : array-like, shape (N, 2)
        Vertices; rows that are not finite (NaN) separate parts.
    tolerance : float or (float, float)
        The size below which a part is a speck, in the units of ``points`` (a pair:
        along x and y, as in :func:`simplify_polyline`).

    Returns
    -------
    ndarray, shape (M, 2)
        ``points`` itself when it has no speck; else the rows of the other parts in their
        order, one NaN row between parts (none before the first or after the last).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.simplify import drop_specks
    >>> nan = np.nan
    >>> drop_specks([[0, 0], [0, 0], [nan, nan], [0, 0], [2, 0], [nan, nan], [5, 5]], 0.1)
    array([[0., 0.],
           [2., 0.]])
    """
    pts = as_array(points, "points", (2,), finite=False)
    if pts.ndim != 2:
        raise InputError(f"points: expected an array of shape (N, 2), got shape {pts.shape}")
    tx, ty = _tolerances(tolerance)
    finite = np.isfinite(pts[:, 0]) & np.isfinite(pts[:, 1])
    # The parts' bounds: part k is pts[bounds[2k]:bounds[2k + 1]].
    changes = np.flatnonzero(finite[1:] != finite[:-1]) + 1
    bounds = np.concatenate([[0], changes]) if len(pts) and finite[0] else changes
    if not len(bounds):
        return pts  # no part at all
    starts = bounds[::2]
    # The largest and smallest x and y of each part: reduceat over the bounds reduces
    # each part (even places) and each gap after one (odd places, not used). A part is
    # far from its first vertex where max - first or first - min exceeds the tolerance,
    # which is where |vertex - first| does for some vertex (the rounding is monotone).
    first = pts[starts]
    spread = np.maximum.reduceat(pts, bounds, axis=0)[::2] - first
    np.maximum(spread, first - np.minimum.reduceat(pts, bounds, axis=0)[::2], out=spread)
    far = spread[:, 0] > tx
    far |= spread[:, 1] > ty
    if far.all():
        return pts
    if not far.any():
        return np.empty((0, 2))
    stops = np.append(bounds[1::2], len(pts))[: len(starts)]
    keep = np.zeros(len(pts), dtype=bool)
    keep[finite] = np.repeat(far, stops - starts)
    # one gap after every kept part but the last
    kept_rows = np.flatnonzero(keep)
    ends = kept_rows[np.r_[kept_rows[1:] != kept_rows[:-1] + 1, False]]
    out = np.full((len(kept_rows) + len(ends), 2), np.nan)
    at = np.arange(len(kept_rows)) + np.searchsorted(ends, kept_rows, side="left")
    out[at] = pts[kept_rows]
    return out
