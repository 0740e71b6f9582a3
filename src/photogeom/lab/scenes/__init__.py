"""photogeom.lab.scenes: the lab's 3-D objects as line layers in object space (pure data).

Object space is X, Y, Z (the U, V, W of Grabmaier's ITC sheets), Z up, metres. Every
factory returns a :class:`Scene`; scenes are immutable and built once per process.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from photogeom.errors import InputError
from photogeom.lab.scenes.base import ROLE_COLORS, ROLES, Layer, Scene, grid_lines, polyline3d
from photogeom.lab.scenes.box import box
from photogeom.lab.scenes.buildings import buildings
from photogeom.lab.scenes.dem import dem
from photogeom.lab.scenes.dtm import dtm
from photogeom.lab.scenes.landscape import landscape

__all__ = [
    "ROLES",
    "ROLE_COLORS",
    "SCENES",
    "Layer",
    "Scene",
    "get_scene",
    "grid_lines",
    "polyline3d",
    "scene_names",
]

#: Scene name -> factory (each cached: the arrays are built, or the DEM read, once).
SCENES: dict[str, Callable[[], Scene]] = {
    "box": cache(box),
    "buildings": cache(buildings),
    "landscape": cache(landscape),
    "dtm": cache(dtm),
    "dem": cache(dem),
}


def scene_names() -> tuple[str, ...]:
    """The scene names, in menu order.

    Examples
    --------
    >>> from photogeom.lab.scenes import scene_names
    >>> scene_names()
    ('box', 'buildings', 'landscape', 'dtm', 'dem')
    """
    return tuple(SCENES)


def get_scene(name: str) -> Scene:
    """The scene called ``name``, built once per process.

    Raises
    ------
    InputError
        For an unknown name; the message lists the names there are.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> [layer.name for layer in get_scene("box").layers]
    ['box']
    """
    factory = SCENES.get(name)
    if factory is None:
        raise InputError(f"unknown scene {name!r}; the scenes are {', '.join(SCENES)}")
    return factory()
