"""The real terrain: matplotlib's sample DEM of the Jacksboro fault (Tennessee).

``jacksboro_fault_dem.npz`` ships with matplotlib (``matplotlib.cbook.get_sample_data``):
344 x 403 heights in metres on a 3-arc-second grid (dx, dy in degrees). Following
matplotlib's own hill-shading example, the spacings become metres with
``dy_m = 111200 * dy`` and ``dx_m = 111200 * dx * cos(ymin)``. Row 0 is the northern edge.
Object coordinates are local: X east and Y north from the DEM's centre, Z the height.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.lab.scenes.base import Layer, Scene, grid_lines

__all__ = ["dem", "load_dem"]

#: Keep every STEP-th row and column: about 39 x 45 grid lines.
STEP = 9
METRES_PER_DEGREE = 111200.0


@cache
def load_dem() -> tuple[NDArray[np.float64], float, float]:
    """(heights (344, 403) in metres, dx_m, dy_m), loaded once per process."""
    from matplotlib.cbook import get_sample_data

    data: Any = get_sample_data("jacksboro_fault_dem.npz")
    z = np.asarray(data["elevation"], dtype=np.float64)
    dx = METRES_PER_DEGREE * float(data["dx"]) * np.cos(np.radians(float(data["ymin"])))
    dy = METRES_PER_DEGREE * float(data["dy"])
    z.flags.writeable = False
    return z, float(dx), float(dy)


def dem() -> Scene:
    """The Jacksboro DEM subsampled every 9th node (about 670 m x 830 m cells over
    30 km x 32 km), true heights (236 m to 1,076 m), no vertical exaggeration.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> scene = get_scene("dem")
    >>> scene.title
    'Real terrain: Jacksboro fault DEM (matplotlib sample)'
    >>> [layer.name for layer in scene.layers]
    ['terrain']
    """
    z, dx, dy = load_dem()
    sub = z[::STEP, ::STEP]
    rows, cols = sub.shape
    x = dx * STEP * (np.arange(cols) - (cols - 1) / 2)
    y = dy * STEP * ((rows - 1) / 2 - np.arange(rows))
    X, Y = np.meshgrid(x, y)
    return Scene(
        name="dem",
        title="Real terrain: Jacksboro fault DEM (matplotlib sample)",
        layers=(Layer("terrain", grid_lines(X, Y, sub), "terrain"),),
        centre=np.array([0.0, 0.0, float(sub.mean())]),
        size=float(max(np.ptp(x), np.ptp(y))),
        points=np.stack([X, Y, sub], axis=-1).reshape(-1, 3),
    )
