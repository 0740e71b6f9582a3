"""The box of Grabmaier (ITC), "Perspective View": 3 x 3 x 2 points connected in a
rectangular pattern."""

from __future__ import annotations

import numpy as np

from photogeom.lab.scenes.base import Layer, Scene

__all__ = ["box"]

#: Node spacing along X and Y, and the box height (metres).
SPACING = 400.0
HEIGHT = 300.0


def box() -> Scene:
    """18 points on a 3 x 3 x 2 lattice (800 m x 800 m x 300 m), joined to their neighbours.

    Every line runs between lattice neighbours: 6 lines along X, 6 along Y (each through
    3 points) and 9 verticals.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> scene = get_scene("box")
    >>> scene.title
    'Box of 3 x 3 x 2 points'
    >>> [layer.name for layer in scene.layers]
    ['box']
    """
    c = np.array([-SPACING, 0.0, SPACING])
    z = np.array([0.0, HEIGHT])
    X, Y, Z = np.meshgrid(c, c, z, indexing="ij")  # (3, 3, 2)
    nodes = np.stack([X, Y, Z], axis=-1)
    gap = np.full((1, 3), np.nan)
    along_x = np.moveaxis(nodes, 0, 2).reshape(-1, 3, 3)  # (y, z) fixed: 6 lines of 3
    along_y = np.moveaxis(nodes, 1, 2).reshape(-1, 3, 3)  # (x, z) fixed
    vertical = nodes.reshape(-1, 2, 3)  # (x, y) fixed: 9 lines of 2
    parts = [*along_x, *along_y, *vertical]
    lines = np.concatenate([np.concatenate([p, gap]) for p in parts])[:-1]
    return Scene(
        name="box",
        title="Box of 3 x 3 x 2 points",
        layers=(Layer("box", lines, "box"),),
        centre=np.array([0.0, 0.0, HEIGHT / 2]),
        size=2 * SPACING,
        points=nodes.reshape(-1, 3),
    )
