"""Nine high-rise flat-roof buildings with a road along them."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from photogeom.core.validation import as_array
from photogeom.errors import InputError
from photogeom.lab.scenes.base import Layer, Scene, polyline3d

__all__ = ["buildings", "prism_edges"]

#: Building footprint side, grid spacing of the blocks, and the heights (metres).
FOOTPRINT = 80.0
BLOCK = 220.0
HEIGHTS = (120.0, 80.0, 165.0, 100.0, 145.0, 90.0, 110.0, 175.0, 70.0)


def prism_edges(corners: NDArray[np.float64], base: float, top: float) -> NDArray[np.float64]:
    """The 12 edges of a vertical prism over a quadrilateral footprint.

    Parameters
    ----------
    corners : ndarray, shape (4, 2)
        Footprint corners (X, Y) in metres, in order around the footprint.
    base, top : float
        Heights of the floor and the flat roof (metres).

    Returns
    -------
    ndarray, shape (N, 3), NaN-separated: floor loop, roof loop and four verticals.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.scenes.buildings import prism_edges
    >>> square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    >>> edges = prism_edges(square, 0.0, 30.0)
    >>> float(np.nanmax(edges[:, 2])), int(np.isnan(edges[:, 0]).sum())
    (30.0, 5)
    """
    corners = as_array(corners, "corners", (4, 2))
    if corners.ndim != 2:
        raise InputError(f"corners: expected shape (4, 2), got {corners.shape}")
    base, top = float(as_array(base, "base")), float(as_array(top, "top"))
    if top < base:
        raise InputError(f"top: the roof ({top:g} m) lies below the floor ({base:g} m)")
    ring = np.concatenate([corners, corners[:1]])
    floor = np.column_stack([ring, np.full(5, base)])
    roof = np.column_stack([ring, np.full(5, top)])
    verticals = [np.array([[*c, base], [*c, top]]) for c in corners]
    return polyline3d([floor, roof, *verticals])


def buildings() -> Scene:
    """Nine 80 m x 80 m towers (70 m to 175 m high) on a 3 x 3 block pattern, a two-lane
    road along their south side and the outline of the ground plot.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> scene = get_scene("buildings")
    >>> scene.title
    'Nine high-rise buildings and a road'
    >>> [layer.name for layer in scene.layers]
    ['ground', 'road', 'buildings']
    """
    half = FOOTPRINT / 2
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    towers, roofs, corners = [], [], []
    for k, h in enumerate(HEIGHTS):
        centre = BLOCK * np.array([k % 3 - 1, k // 3 - 1], dtype=float)
        fp = square + centre
        towers.append(prism_edges(fp, 0.0, h))
        roofs.append(np.column_stack([fp, np.full(4, h)]))
        corners.append(np.column_stack([fp, np.zeros(4)]))
    y_road = -BLOCK - 110.0
    road = polyline3d(
        [
            [[-450.0, y_road - 8.0, 0.0], [450.0, y_road - 8.0, 0.0]],
            [[-450.0, y_road + 8.0, 0.0], [450.0, y_road + 8.0, 0.0]],
        ]
    )
    plot = np.array([[-450, -360, 0], [450, -360, 0], [450, 360, 0], [-450, 360, 0]], float)
    base = np.concatenate([plot, plot[:1]])
    return Scene(
        name="buildings",
        title="Nine high-rise buildings and a road",
        layers=(
            Layer("ground", base, "base"),
            Layer("road", road, "road"),
            Layer("buildings", polyline3d(towers), "building"),
        ),
        centre=np.array([0.0, -40.0, 60.0]),
        size=900.0,
        points=np.concatenate([*corners, *roofs]),
    )
