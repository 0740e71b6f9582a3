"""A landscape with a road, a house and a lake."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.lab.scenes.base import Layer, Scene, grid_lines, ground_xy, polyline3d

__all__ = ["LAKE_CENTRE", "lake_level", "landscape", "terrain_height"]

#: The lake: centre and semi-axes (metres); the water stands 6 m above the basin's bottom.
LAKE_CENTRE = (-220.0, 180.0)
LAKE_AXES = (150.0, 90.0)
LAKE_DEPTH = 6.0
HOUSE = (160.0, -120.0)  # centre of the house's footprint (metres)


def terrain_height(x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
    """Terrain height (metres) at x, y (metres): rolling hills and a basin that holds the
    lake.

    Examples
    --------
    >>> from photogeom.lab.scenes.landscape import terrain_height
    >>> terrain_height([0.0], [0.0]).round(3)
    array([40.869])
    """
    x, y = ground_xy(x, y)
    r2 = ((x - LAKE_CENTRE[0]) / 260.0) ** 2 + ((y - LAKE_CENTRE[1]) / 200.0) ** 2
    basin = -42.0 * np.exp(-r2)
    hills = 28.0 * np.sin(x / 170.0) * np.sin(y / 210.0 + 0.6) + 0.05 * (x - y)
    return 50.0 + basin + hills


def lake_level() -> float:
    """The lake's water level (metres): the basin's bottom plus LAKE_DEPTH.

    Examples
    --------
    >>> from photogeom.lab.scenes.landscape import lake_level
    >>> round(lake_level(), 3)
    -32.761
    """
    return float(terrain_height(*LAKE_CENTRE)) + LAKE_DEPTH


def _house(cx: float, cy: float) -> NDArray[np.float64]:
    """A 40 m x 24 m house, walls 10 m high, gable roof with a 18 m ridge along X."""
    z0 = float(terrain_height(cx, cy))
    hx, hy, wall, ridge = 20.0, 12.0, 10.0, 18.0
    c = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) + np.array([cx, cy])
    ring = np.concatenate([c, c[:1]])
    floor = np.column_stack([ring, np.full(5, z0)])
    eaves = np.column_stack([ring, np.full(5, z0 + wall)])
    verticals = [np.array([[*p, z0], [*p, z0 + wall]]) for p in c]
    r0 = np.array([cx - hx, cy, z0 + ridge])
    r1 = np.array([cx + hx, cy, z0 + ridge])
    gables = [
        np.array([eaves[0], r0, eaves[3]]),
        np.array([eaves[1], r1, eaves[2]]),
        np.array([r0, r1]),
    ]
    return polyline3d([floor, eaves, *verticals, *gables])


def landscape() -> Scene:
    """Terrain as a 21 x 21 grid at 50 m (1 km x 1 km), a winding road draped on it, a
    house with a gable roof and the shore line of a lake at its water level.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> scene = get_scene("landscape")
    >>> scene.title
    'Landscape with a road, a house and a lake'
    >>> [layer.name for layer in scene.layers]
    ['terrain', 'road', 'lake', 'house']
    """
    c = 50.0 * (np.arange(21) - 10)
    X, Y = np.meshgrid(c, c)
    Z = terrain_height(X, Y)
    s = np.linspace(0.0, 1.0, 80)
    rx = -500.0 + 1000.0 * s
    ry = -330.0 + 380.0 * s + 90.0 * np.sin(2.5 * np.pi * s)
    road = np.column_stack([rx, ry, terrain_height(rx, ry) + 0.5])
    a = np.linspace(0.0, 2 * np.pi, 61)
    lake = np.column_stack(
        [
            LAKE_CENTRE[0] + LAKE_AXES[0] * np.cos(a),
            LAKE_CENTRE[1] + LAKE_AXES[1] * np.sin(a),
            np.full(a.shape, lake_level()),
        ]
    )
    house = _house(*HOUSE)
    return Scene(
        name="landscape",
        title="Landscape with a road, a house and a lake",
        layers=(
            Layer("terrain", grid_lines(X, Y, Z), "terrain"),
            Layer("road", road, "road"),
            Layer("lake", lake, "water"),
            Layer("house", house, "building"),
        ),
        centre=np.array([0.0, 0.0, float(Z.mean())]),
        size=1000.0,
        points=np.stack([X, Y, Z], axis=-1).reshape(-1, 3),
    )
