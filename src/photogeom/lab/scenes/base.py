"""The scene model: 3-D objects as named line layers in object space.

A :class:`Scene` is pure data (numpy arrays, read-only): line layers of shape (N, 3) in
which a row of NaN separates the parts, a centre point M and a size used for default views,
and the scene's characteristic points. Object space is X, Y, Z (the U, V, W of
Grabmaier's ITC sheets) with Z up, in metres.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.polyline import join_parts
from photogeom.core.validation import as_array, as_positive, check_choice
from photogeom.errors import InputError

__all__ = [
    "ROLES",
    "ROLE_COLORS",
    "Layer",
    "Scene",
    "coarse_grid",
    "drop_collinear",
    "grid_lines",
    "ground_xy",
    "polyline3d",
]


#: What a layer shows; renderers and sheets pick a colour from :data:`ROLE_COLORS`.
ROLES = ("terrain", "grid", "building", "road", "water", "box", "base")
#: The colour hint of each role (CSS colours).
ROLE_COLORS = {
    "terrain": "#6b8e23",
    "grid": "#1f4e79",
    "building": "#7f3f00",
    "road": "#555555",
    "water": "#1f77b4",
    "box": "#1f4e79",
    "base": "#b0b0b0",
}


def _frozen(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def polyline3d(parts: Sequence[ArrayLike]) -> FloatArray:
    """Join 3-D polylines into one array separated by NaN rows.

    Parameters
    ----------
    parts : sequence of array-like, shape (N_i, 3) or (3,)
        Polylines or single points, metres.

    Returns
    -------
    ndarray, shape (sum(N_i) + len(parts) - 1, 3)

    Raises
    ------
    InputError
        Naming a part of another shape.

    Examples
    --------
    >>> from photogeom.lab.scenes import polyline3d
    >>> polyline3d([[[0, 0, 0], [1, 0, 0]], [2, 2, 2]])
    array([[ 0.,  0.,  0.],
           [ 1.,  0.,  0.],
           [nan, nan, nan],
           [ 2.,  2.,  2.]])
    """
    return join_parts(parts, 3)


def ground_xy(x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Ground positions for a height function: finite x, y (metres) broadcast together.

    Examples
    --------
    >>> from photogeom.lab.scenes.base import ground_xy
    >>> ground_xy([0.0, 1.0], [2.0])
    (array([0., 1.]), array([2., 2.]))
    """
    xa, ya = as_array(x, "x"), as_array(y, "y")
    try:
        shape = np.broadcast_shapes(xa.shape, ya.shape)
    except ValueError:
        raise InputError(f"x and y: shapes {xa.shape} and {ya.shape} do not broadcast") from None
    return np.broadcast_to(xa, shape), np.broadcast_to(ya, shape)


def grid_lines(X: ArrayLike, Y: ArrayLike, Z: ArrayLike) -> FloatArray:
    """The lines of a regular grid: every row, then every column, NaN-separated.

    Parameters
    ----------
    X, Y, Z : array-like, shape (R, C)
        Node coordinates in metres (row index along Y, column index along X).

    Returns
    -------
    ndarray, shape (R * (C + 1) + C * (R + 1) - 1, 3)

    Examples
    --------
    >>> from photogeom.lab.scenes import grid_lines
    >>> lines = grid_lines([[0, 1], [0, 1]], [[0, 0], [1, 1]], 0.0)  # one square, 1 m
    >>> lines.shape
    (11, 3)
    >>> lines[:3]
    array([[ 0.,  0.,  0.],
           [ 1.,  0.,  0.],
           [nan, nan, nan]])
    """
    nodes = np.stack(np.broadcast_arrays(X, Y, Z), axis=-1).astype(np.float64)
    if nodes.ndim != 3 or min(nodes.shape[:2]) < 2:
        raise InputError(
            f"grid: expected node arrays of shape (R, C), R, C >= 2, got {nodes.shape[:-1]}"
        )
    gap_r = np.full((nodes.shape[0], 1, 3), np.nan)
    rows = np.concatenate([nodes, gap_r], axis=1).reshape(-1, 3)
    cols_nodes = np.swapaxes(nodes, 0, 1)
    gap_c = np.full((cols_nodes.shape[0], 1, 3), np.nan)
    cols = np.concatenate([cols_nodes, gap_c], axis=1).reshape(-1, 3)
    return np.concatenate([rows, cols[:-1]])


def drop_collinear(lines: FloatArray) -> FloatArray:
    """NaN-separated polylines (N, 3) without the interior vertices that lie on the
    straight line through their neighbours (relative tolerance 1e-9): the same picture
    under any perspective, with fewer vertices to draw.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.scenes.base import drop_collinear
    >>> drop_collinear(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0]]))
    array([[0., 0., 0.],
           [2., 0., 0.],
           [2., 1., 0.]])
    """
    prev, here, nxt = lines[:-2], lines[1:-1], lines[2:]
    a, b = here - prev, nxt - here
    with np.errstate(invalid="ignore"):
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        straight = cross <= 1e-9 * scale  # False where a neighbour is NaN
    keep = np.ones(len(lines), dtype=bool)
    keep[1:-1] = ~straight
    return lines[keep]


def _parts(lines: FloatArray) -> list[FloatArray]:
    """The NaN-separated parts of polylines (N, 3)."""
    gaps = np.flatnonzero(np.isnan(lines[:, 0]))
    bounds = np.r_[-1, gaps, len(lines)]
    return [lines[a + 1 : b] for a, b in itertools.pairwise(bounds) if b > a + 1]


def coarse_grid(lines: FloatArray) -> FloatArray:
    """A grid layer (rows then columns, as :func:`grid_lines` makes it) with every second
    row and column (first and last kept): a quarter of the vertices. Lines that are not
    such a grid come back unchanged.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.scenes.base import coarse_grid, grid_lines
    >>> X, Y = np.meshgrid(np.arange(7.0), np.arange(5.0))  # 5 rows of 7 nodes
    >>> len(grid_lines(X, Y, 0.0)), len(coarse_grid(grid_lines(X, Y, 0.0)))  # 3 x 4 nodes
    (81, 30)
    """
    parts = _parts(lines)
    n_cols = len(parts[0]) if parts else 0
    n_rows = len(parts) - n_cols
    if (
        n_rows < 5
        or n_cols < 5
        or any(len(q) != n_cols for q in parts[:n_rows])
        or any(len(q) != n_rows for q in parts[n_rows:])
    ):
        return lines
    nodes = np.stack(parts[:n_rows])  # (R, C, 3)
    if not np.array_equal(np.stack(parts[n_rows:]), np.swapaxes(nodes, 0, 1)):
        return lines  # the columns are not the rows' nodes: not a grid
    r = np.unique(np.r_[0:n_rows:2, n_rows - 1])
    c = np.unique(np.r_[0:n_cols:2, n_cols - 1])
    sub = nodes[r][:, c]
    return grid_lines(sub[..., 0], sub[..., 1], sub[..., 2])


@dataclass(frozen=True, eq=False)
class Layer:
    """One named line set of a scene.

    Attributes
    ----------
    name : str
        "terrain", "roofs", "lake", ...
    lines : ndarray, shape (N, 3)
        Object coordinates in metres; NaN rows separate the parts. Read-only.
    role : str
        One of :data:`ROLES`; the colour hint is ``ROLE_COLORS[role]``.

    Examples
    --------
    >>> from photogeom.lab.scenes import Layer
    >>> layer = Layer("edge", [[0, 0, 0], [100, 0, 0]], "road")
    >>> layer.lines.flags.writeable, layer.color
    (False, '#555555')
    """

    name: str
    lines: FloatArray
    role: str

    def __post_init__(self) -> None:
        lines = as_array(self.lines, f"layer {self.name!r} lines", (None, 3), finite=False)
        if lines.ndim != 2 or np.any(np.isinf(lines)):
            raise InputError(f"layer {self.name!r}: expected finite (N, 3) lines with NaN breaks")
        object.__setattr__(self, "lines", _frozen(lines))
        check_choice(self.role, "layer role", ROLES)

    @property
    def color(self) -> str:
        """The CSS colour of the layer's role."""
        return ROLE_COLORS[self.role]


@dataclass(frozen=True, eq=False)
class Scene:
    """A 3-D object for the lab's sheets.

    Attributes
    ----------
    name : str
        Key in :data:`photogeom.lab.scenes.SCENES`.
    title : str
        Human-readable name.
    layers : tuple of Layer
    centre : ndarray, shape (3,)
        The default view point M (metres): the middle of the object.
    size : float
        A characteristic extent (metres), for default view distances and image sizes.
    points : ndarray, shape (K, 3)
        The object's characteristic points (grid nodes, corners); may be empty.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> box = get_scene("box")
    >>> box.title, box.size, box.centre.tolist()
    ('Box of 3 x 3 x 2 points', 800.0, [0.0, 0.0, 150.0])
    >>> box.bounds()
    array([[-400., -400.,    0.],
           [ 400.,  400.,  300.]])
    """

    name: str
    title: str
    layers: tuple[Layer, ...]
    centre: FloatArray
    size: float
    points: FloatArray

    def __post_init__(self) -> None:
        if not self.layers:
            raise InputError(f"scene {self.name!r}: needs at least one layer")
        object.__setattr__(self, "centre", _frozen(as_array(self.centre, "centre", (3,))))
        object.__setattr__(self, "size", float(as_positive(self.size, "size")))
        pts = as_array(self.points, "points", (None, 3))
        object.__setattr__(self, "points", _frozen(pts.reshape(-1, 3)))

    def layer(self, name: str) -> Layer:
        """The layer called ``name``; InputError lists the layers there are."""
        for layer in self.layers:
            if layer.name == name:
                return layer
        names = ", ".join(layer.name for layer in self.layers)
        raise InputError(f"scene {self.name!r} has no layer {name!r}; its layers are {names}")

    @cached_property
    def joined_lines(self) -> FloatArray:
        """(M, 3), read-only: every layer's lines in one array, a NaN row between layers."""
        return _frozen(polyline3d([layer.lines for layer in self.layers]))

    def bounds(self) -> FloatArray:
        """(2, 3), read-only: the minimum and maximum object coordinates over all layers
        (computed once per scene)."""
        return self._bounds

    @cached_property
    def _bounds(self) -> FloatArray:
        allp = np.concatenate([layer.lines for layer in self.layers])
        return _frozen(np.stack([np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)]))
