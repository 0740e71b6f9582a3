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

:func:`chain_parts` joins the parts of a polyline into fewer, where the next part begins
at the end of the chain so far or one segment away from it along a segment the polyline
draws anyway: a grid of rows and columns becomes one or two chains, serpentine along its
border, drawing the same segments. The frame does this before the simplification
(``photogeom.lab.render._plotly_memo.lean_polyline``).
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
    if not finite.any():
        return pts
    if finite.all():  # one part
        size = np.abs(pts - pts[0]).max(axis=0)
        return pts if size[0] > tx or size[1] > ty else np.empty((0, 2))
    # Each finite row's part, numbered from 0, and the part's first row.
    starts = finite & ~np.r_[False, finite[:-1]]
    part = np.cumsum(starts) - 1
    first = np.flatnonzero(starts)[part[finite]]
    far = np.zeros(int(starts.sum()), dtype=bool)
    with np.errstate(invalid="ignore"):
        out_x = np.abs(pts[finite, 0] - pts[first, 0]) > tx
        out_y = np.abs(pts[finite, 1] - pts[first, 1]) > ty
    far[part[finite][out_x | out_y]] = True
    if far.all():
        return pts
    if not far.any():
        return np.empty((0, 2))
    keep = np.zeros(len(pts), dtype=bool)
    keep[finite] = far[part[finite]]
    # one gap after every kept part but the last
    kept_rows = np.flatnonzero(keep)
    ends = kept_rows[np.r_[kept_rows[1:] != kept_rows[:-1] + 1, False]]
    out = np.full((len(kept_rows) + len(ends), 2), np.nan)
    at = np.arange(len(kept_rows)) + np.searchsorted(ends, kept_rows, side="left")
    out[at] = pts[kept_rows]
    return out


_KEY = np.array([1.0, math.pi])  # a vertex's search key (x + pi y)


def chain_parts(points: ArrayLike) -> FloatArray:
    """The polyline with each part joined to the one before it wherever the picture
    stays the same: where the next part (or the next part reversed) starts at the end of
    the chain so far, or starts one edge away from it along a segment that the polyline
    draws anyway (a grid's rows, one after the other, joined along its border column).

    Vertices are compared exactly: round the coordinates first as they will be sent.
    A stroked path covers the union of its segments, so a segment drawn twice within one
    part looks as it did drawn once; the joins are drawn where the parts' ends were, inside
    the stroke of the segment they meet. Fewer parts are fewer SVG paths for the browser
    to style, lay out and paint (a DTM grid of 41 x 41 nodes: 82 parts, 2 chains).

    Parameters
    ----------
    points : array-like, shape (N, 2)
        Vertices; rows that are not finite (NaN) separate parts.

    Returns
    -------
    ndarray, shape (M, 2)
        ``points`` itself when no two parts join; else the chains, one NaN row between
        them, every segment of ``points`` among their segments and no other.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.simplify import chain_parts
    >>> nan = np.nan
    >>> rows = [[0, 0], [1, 0], [2, 0], [nan, nan], [0, 1], [1, 1], [2, 1], [nan, nan]]
    >>> rows += [[0, 2], [1, 2], [2, 2]]
    >>> cols = [[nan, nan], [0, 0], [0, 1], [0, 2], [nan, nan], [1, 0], [1, 1], [1, 2]]
    >>> cols += [[nan, nan], [2, 0], [2, 1], [2, 2]]
    >>> chain_parts(rows + cols).T  # two chains: along the rows, then the columns
    array([[ 0.,  1.,  2.,  2.,  1.,  0.,  0.,  1.,  2., nan,  0.,  0.,  0.,
             1.,  1.,  1.,  2.,  2.,  2.],
           [ 0.,  0.,  0.,  1.,  1.,  1.,  2.,  2.,  2., nan,  0.,  1.,  2.,
             2.,  1.,  0.,  0.,  1.,  2.]])
    """
    pts = as_array(points, "points", (2,), finite=False)
    if pts.ndim != 2:
        raise InputError(f"points: expected an array of shape (N, 2), got shape {pts.shape}")
    finite = np.isfinite(pts[:, 0]) & np.isfinite(pts[:, 1])
    bounds = np.flatnonzero(np.diff(np.r_[0, finite.astype(np.int8), 0]))
    starts, stops = bounds[::2], bounds[1::2]  # part k: pts[starts[k]:stops[k]]
    if len(starts) < 2:
        return pts
    heads, lasts = pts[starts], pts[stops - 1]
    drawn = _segments_between_ends(pts, starts, stops, heads, lasts)
    if drawn is None:
        return pts  # no part begins or ends where the one before it does
    head_of, last_of = list(map(tuple, heads.tolist())), list(map(tuple, lasts.tolist()))
    # How each part follows the chain before it: 1 joined as it is, -1 joined reversed,
    # 0 a new chain; "same" where its first vertex is the chain's last (not repeated).
    way, same = [0] * len(head_of), [False] * len(head_of)
    tail = last_of[0]
    for k in range(1, len(head_of)):
        head, last = head_of[k], last_of[k]
        if head == tail or last == tail:
            way[k], same[k] = (1 if head == tail else -1), True
        elif tail + head in drawn:
            way[k] = 1
        elif tail + last in drawn:
            way[k] = -1
        if way[k] < 0:
            last = head
        tail = last
    if not any(way):
        return pts
    return _reordered(pts, starts, stops, np.array(way), np.array(same, dtype=np.intp))


def _reordered(
    pts: FloatArray,
    starts: NDArray[np.intp],
    stops: NDArray[np.intp],
    direction: NDArray[np.intp],
    skip: NDArray[np.intp],
) -> FloatArray:
    """The rows of ``pts`` in their chained order (see :func:`chain_parts`): part k
    (``pts[starts[k]:stops[k]]``) forwards (``direction`` 1 or 0) or backwards (-1),
    without its first vertex where ``skip`` (the chain's last already), a NaN row before
    each new chain (direction 0, the index len(pts) of a NaN row appended)."""
    gap = (direction == 0).astype(np.intp)
    gap[0] = 0
    first = np.where(direction >= 0, starts + skip, stops - 1 - skip)
    step = np.where(direction >= 0, 1, -1)
    rows = stops - starts - skip + gap
    offset = np.arange(int(rows.sum())) - np.repeat(np.cumsum(rows) - rows, rows)
    part = np.repeat(np.arange(len(rows)), rows)
    index = first[part] + step[part] * (offset - gap[part])
    index[(offset == 0) & (gap[part] == 1)] = len(pts)
    return np.vstack([pts, np.full((1, 2), np.nan)])[index]


def _segments_between_ends(
    pts: FloatArray,
    starts: NDArray[np.intp],
    stops: NDArray[np.intp],
    heads: FloatArray,
    lasts: FloatArray,
) -> set[tuple[float, ...]] | None:
    """The segments drawn between two part ends (the only ones a join can run along;
    not the parts of two vertices), both ways, as (x0, y0, x1, y1); None when no part
    can join the one before it (no such segment, no end where one of the part before
    is)."""
    # Which vertices are part ends: found by a key (sorted), confirmed exactly.
    ends = np.concatenate([heads, lasts])
    end_keys = ends @ _KEY
    order = np.argsort(end_keys)
    pos = np.searchsorted(end_keys[order], pts @ _KEY).clip(0, len(order) - 1)
    match = ends[order[pos]]
    at_end = (match[:, 0] == pts[:, 0]) & (match[:, 1] == pts[:, 1])
    whole = np.zeros(len(pts) + 1, dtype=bool)
    whole[starts[stops - starts == 2]] = True
    between = np.flatnonzero(at_end[:-1] & at_end[1:] & ~whole[:-2])
    if not len(between):
        touch = [(a[1:] == b[:-1]).all(axis=1) for a in (heads, lasts) for b in (heads, lasts)]
        if not np.logical_or.reduce(touch).any():
            return None
    pairs = np.hstack([pts[between], pts[between + 1]]).tolist()
    return {tuple(q) for q in pairs} | {(q[2], q[3], q[0], q[1]) for q in pairs}
