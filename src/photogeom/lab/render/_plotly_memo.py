"""What the Plotly renderer works out once per polyline while a parameter moves: the
simplified polyline (:class:`SimplifiedStore`), all the lab's frame does to a polyline
(:func:`lean_polyline`) and the extent (:func:`extent`).

While one parameter moves, most polylines of a sheet stay the same from frame to frame
(the other camera's photo, the object in the overview). The sheets keep those as the same
read-only array, frame after frame: such an array is recognised by its identity (no
hashing of its vertices); any other by a digest of its vertices. Both answers are pure
functions of the vertices, so every process builds the same payload for the same frame.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.lab.render.simplify import drop_specks, simplify_polyline

__all__ = [
    "EXTENTS",
    "LEAN",
    "SIMPLIFIED",
    "SPECK_MIN_BREAKS",
    "FrozenMemo",
    "SimplifiedStore",
    "extent",
    "is_frozen",
    "lean_polyline",
]


def is_frozen(array: Any) -> bool:
    """True for a read-only ndarray whose memory no writeable array owns (its own, or a
    read-only base's): its values cannot change while it is held."""
    if not isinstance(array, np.ndarray) or array.flags.writeable:
        return False
    base = array.base
    return base is None or (isinstance(base, np.ndarray) and not base.flags.writeable)


class FrozenMemo:
    """Values computed from frozen arrays (:func:`is_frozen`), by the array's identity
    and an extra key (LRU, bounded). Holding the array keeps its ``id`` from being reused.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render._plotly_memo import FrozenMemo
    >>> memo, a = FrozenMemo(capacity=4), np.zeros(3)
    >>> a.setflags(write=False)
    >>> memo.put(a, "sum", 0.0)
    >>> memo.get(a, "sum"), memo.get(np.zeros(3), "sum")
    (0.0, None)
    """

    def __init__(self, capacity: int = 256) -> None:
        self.capacity = capacity
        self._values: OrderedDict[tuple[int, Any], tuple[Any, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, array: Any, key: Any) -> Any:
        """The value kept for this very array and ``key``, or None."""
        with self._lock:
            hit = self._values.get((id(array), key))
            if hit is None or hit[0] is not array:
                return None
            self._values.move_to_end((id(array), key))
            return hit[1]

    def put(self, array: Any, key: Any, value: Any) -> None:
        """Keep ``value`` for ``array`` (only when it is frozen) and ``key``."""
        if not is_frozen(array):
            return
        with self._lock:
            self._values[(id(array), key)] = (array, value)
            self._values.move_to_end((id(array), key))
            while len(self._values) > self.capacity:
                self._values.popitem(last=False)


def extent(points: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """(low, high) of the finite vertices of ``points`` (N, 2), shape (2,) each, or None
    when a coordinate has no finite value; kept for frozen arrays (:data:`EXTENTS`).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render._plotly_memo import extent
    >>> low, high = extent(np.array([[0.0, 1.0], [np.nan, np.nan], [2.0, -1.0]]))
    >>> low.tolist(), high.tolist()
    ([0.0, -1.0], [2.0, 1.0])
    """
    kept = EXTENTS.get(points, None)
    if kept is not None:
        return kept[0]
    # fmax / fmin skip NaN without copying (3x faster than masking).
    with np.errstate(invalid="ignore"):
        high = np.fmax.reduce(points, axis=0)
        low = np.fmin.reduce(points, axis=0)
    out = (low, high) if np.all(np.isfinite(high)) and np.all(np.isfinite(low)) else None
    low.setflags(write=False)  # shared by every later frame of a frozen polyline
    high.setflags(write=False)
    EXTENTS.put(points, None, (out,))
    return out


#: The extents of frozen polylines (see :func:`extent`).
EXTENTS = FrozenMemo()


class SimplifiedStore:
    """Simplified polylines (:func:`photogeom.lab.render.simplify.simplify_polyline`) keyed by
    the frozen array itself or a digest of its vertices, and the tolerance (LRU, bounded).

    Hashing a polyline costs a tenth of simplifying it again; recognising a frozen one
    costs nothing. A polyline is returned whole when simplifying it cannot pay: fewer than
    ``min_vertices`` (the passes cost more than the vertices they could save cost the
    browser), or parts so short that less than a quarter of its vertices lie inside a
    part (part ends always stay: a coastline cut into pieces by the critical plane, a
    graticule of short arcs).

    Parameters
    ----------
    capacity : int
        The most polylines kept; the least recently used go first.
    min_vertices : int
        Polylines with fewer vertices are returned whole.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.plotly import SimplifiedStore
    >>> x = np.linspace(0.0, 1.0, 500)
    >>> line = np.column_stack([x, 0.0 * x])  # 500 vertices on a straight line
    >>> SimplifiedStore().get(line, (0.01, 0.01)).shape
    (2, 2)
    """

    def __init__(self, capacity: int = 128, min_vertices: int = 300) -> None:
        self.capacity = capacity
        self.min_vertices = min_vertices
        self._lines: OrderedDict[bytes, FloatArray] = OrderedDict()
        self._frozen = FrozenMemo(capacity)
        self._lock = threading.Lock()

    def get(self, points: FloatArray, tolerance: tuple[float, float]) -> FloatArray:
        """``points`` (N, 2) simplified within ``tolerance`` (x, y in their units)."""
        n = len(points)
        if n < self.min_vertices:
            return points
        tol = (float(tolerance[0]), float(tolerance[1]))
        known = self._frozen.get(points, tol)
        if known is not None:
            return known
        breaks = int(np.count_nonzero(np.isnan(points[:, 0])))
        if n - breaks - 2 * (breaks + 1) < n / 4:
            self._frozen.put(points, tol, points)
            return points
        digest = hashlib.sha256(np.ascontiguousarray(points).data)  # 2x BLAKE2b's speed here
        digest.update(np.asarray(tol, dtype=np.float64).tobytes())
        key = digest.digest()
        with self._lock:
            hit = self._lines.get(key)
            if hit is not None:
                self._lines.move_to_end(key)
        if hit is None:
            hit = simplify_polyline(points, tol)
            hit.setflags(write=False)
            with self._lock:
                self._lines[key] = hit
                while len(self._lines) > self.capacity:
                    self._lines.popitem(last=False)
        self._frozen.put(points, tol, hit)
        return hit


#: The simplified polylines of recent frames (see
#: :func:`photogeom.lab.render.plotly.frame_payload`).
SIMPLIFIED = SimplifiedStore()


#: The lean polylines of frozen arrays (see :func:`lean_polyline`).
LEAN = FrozenMemo(512)
#: Polylines of fewer NaN breaks are not rid of specks (a grid has tens of parts, the
#: parallax vectors hundreds: for a few parts the work costs the frame more than it spares
#: the browser).
SPECK_MIN_BREAKS = 16


def _has_breaks(points: FloatArray, count: int) -> bool:
    """True when ``points`` has ``count`` NaN breaks or more (not counted in a line of
    fewer rows; the simplification keeps every break, so its result has as many)."""
    return len(points) >= count and int(np.count_nonzero(np.isnan(points[:, 0]))) >= count


def lean_polyline(points: FloatArray, tolerance: tuple[float, float], speck: float) -> FloatArray:
    """What the lab's frame sends of a polyline (N, 2): simplified within ``tolerance``
    (:data:`SIMPLIFIED`) and without the parts smaller than ``speck`` times it
    (:func:`~photogeom.lab.render.simplify.drop_specks`; 0: none dropped), specks only
    for polylines of :data:`SPECK_MIN_BREAKS` breaks or more or of fewer than three
    vertices. Kept for frozen arrays (a read-only result); ``points`` itself when nothing
    changes.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render._plotly_memo import lean_polyline
    >>> nan = [np.nan, np.nan]
    >>> stairs = np.array([r for k in range(17) for r in ([k, k], [k + 1, k], [k + 1, k + 1], nan)])
    >>> lean_polyline(stairs[:-1], (0.01, 0.01), 0.2).shape  # 17 parts, all kept
    (67, 2)
    >>> dots = np.array([r for k in range(17) for r in ([k, 0.0], [k, 0.0], nan)])
    >>> lean_polyline(dots, (0.01, 0.01), 0.2).shape  # 17 points: not drawn
    (0, 2)
    """
    frozen = is_frozen(points)
    key = (tolerance, speck)
    if frozen:
        known: FloatArray | None = LEAN.get(points, key)
        if known is not None:
            return known
    out = SIMPLIFIED.get(points, tolerance)
    if speck > 0 and (len(out) < 3 or _has_breaks(out, SPECK_MIN_BREAKS)):
        out = drop_specks(out, (speck * tolerance[0], speck * tolerance[1]))
    if out is not points:
        out.setflags(write=False)
    if frozen:
        LEAN.put(points, key, out)
    return out
