"""A regular 41 x 41 DTM grid over a smooth synthetic relief."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.lab.scenes.base import Layer, Scene, grid_lines, ground_xy

__all__ = ["NODES", "SPACING", "dtm", "relief"]

NODES = 41
#: Grid spacing in metres: the grid covers 1 km x 1 km, centred at the origin.
SPACING = 25.0


def relief(x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
    """Terrain height (metres, 0 to about 150) at ground positions x, y (metres): a hill,
    a hollow and a gentle undulation, smooth everywhere.

    Examples
    --------
    >>> from photogeom.lab.scenes.dtm import relief
    >>> relief([0.0, 100.0], [0.0, 0.0]).round(3)
    array([107.375, 146.005])
    """
    x, y = ground_xy(x, y)
    hill = 110.0 * np.exp(-((x - 180.0) ** 2 + (y - 120.0) ** 2) / (2 * 210.0**2))
    hollow = -45.0 * np.exp(-((x + 230.0) ** 2 + (y + 200.0) ** 2) / (2 * 160.0**2))
    wave = 18.0 * np.sin(2 * np.pi * x / 900.0) * np.cos(2 * np.pi * y / 1300.0)
    return 50.0 + hill + hollow + wave + 0.03 * y


def dtm() -> Scene:
    """41 x 41 nodes at 25 m spacing (1 km x 1 km), heights from :func:`relief`.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> scene = get_scene("dtm")
    >>> scene.title
    'DTM grid, 41 x 41 nodes'
    >>> [layer.name for layer in scene.layers]
    ['grid']
    """
    c = SPACING * (np.arange(NODES) - (NODES - 1) / 2)
    X, Y = np.meshgrid(c, c)  # row index along Y
    Z = relief(X, Y)
    nodes = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    return Scene(
        name="dtm",
        title="DTM grid, 41 x 41 nodes",
        layers=(Layer("grid", grid_lines(X, Y, Z), "grid"),),
        centre=np.array([0.0, 0.0, float(Z.mean())]),
        size=SPACING * (NODES - 1),
        points=nodes,
    )
