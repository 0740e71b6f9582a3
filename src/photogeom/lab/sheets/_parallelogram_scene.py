"""The scene of sheet "parallelogram": a parallelogram on the ground Z = 0 and a frame
camera aimed at its centre, from the sheet's parameters (metres, degrees, pixels), and
what each focal-length source tells :func:`photogeom.orient_parallelogram`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.sheets.base import ParamValue

__all__ = [
    "GEOMETRY_KEYS",
    "Scene",
    "camera_rotation",
    "diagonal_ratio",
    "known_shape_text",
    "parallelogram_corners",
    "problem_fields",
    "scene_from_params",
]

#: The parameters the noise-free geometry of the sheet depends on.
GEOMETRY_KEYS = (
    "pg_width",
    "pg_height",
    "pg_angle",
    "cam_focal",
    "cam_distance",
    "cam_tilt",
    "cam_azimuth",
    "cam_roll",
)


# --------------------------------------------------------------------------------------
# the scene
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Scene:
    """The true configuration (metres, radians, pixels).

    Attributes
    ----------
    corners : ndarray, shape (4, 3)
        P1..P4 in object space (Z = 0), metres.
    camera : FrameCamera
        Principal distance in pixels, photo coordinates in pixels.
    photo : ndarray, shape (4, 2)
        True photo coordinates of P1..P4 (pixels, y up, origin at the principal point).
    width, height, angle_deg : float
        |P1P2|, |P1P4| (m) and the angle at P1 (degrees).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params
    >>> scene = scene_from_params(get_sheet("parallelogram").resolve())
    >>> scene.width, scene.height, scene.focal_length, scene.rectangle
    (4.0, 3.0, 1200.0, True)
    """

    corners: FloatArray
    camera: FrameCamera
    photo: FloatArray
    width: float
    height: float
    angle_deg: float

    @property
    def focal_length(self) -> float:
        return float(self.camera.principal_distance)

    @property
    def rectangle(self) -> bool:
        return abs(self.angle_deg - 90.0) < 1e-9


def camera_rotation(tilt: float, azimuth: float, roll: float) -> FloatArray:
    """R (photo frame -> object) of a camera whose axis makes ``tilt`` with the vertical.

    The camera looks from azimuth ``azimuth`` (0: from -Y towards +Y) down at the target;
    its x axis is horizontal ``(cos a, sin a, 0)`` before the roll about the axis, so the
    rotation is continuous through tilt 0 (looking straight down).
    """
    z = np.array(
        [math.sin(tilt) * math.sin(azimuth), -math.sin(tilt) * math.cos(azimuth), math.cos(tilt)]
    )
    x = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    y = np.cross(z, x)
    cr, sr = math.cos(roll), math.sin(roll)
    x, y = cr * x + sr * y, -sr * x + cr * y
    return np.stack([x, y, z], axis=-1)


def scene_from_params(params: Mapping[str, ParamValue]) -> Scene:
    """The true parallelogram and camera for the sheet's parameter values.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params
    >>> scene_from_params(get_sheet("parallelogram").resolve()).photo.shape  # the 4 corners, px
    (4, 2)
    """
    return _scene(tuple(float(params[k]) for k in GEOMETRY_KEYS))


def parallelogram_corners(width: float, height: float, angle_deg: float) -> FloatArray:
    """P1..P4 (4, 3) on the ground Z = 0: P1 at the origin, P1P2 along X (``width``),
    P1P4 at ``angle_deg`` from it (``height``).

    Examples
    --------
    >>> from photogeom.lab.sheets._parallelogram_scene import parallelogram_corners
    >>> parallelogram_corners(4.0, 3.0, 90.0).round(12).tolist()[2]
    [4.0, 3.0, 0.0]
    """
    a = math.radians(angle_deg)
    p2 = np.array([width, 0.0, 0.0])
    p4 = np.array([height * math.cos(a), height * math.sin(a), 0.0])
    return np.stack([np.zeros(3), p2, p2 + p4, p4])


@lru_cache(maxsize=64)
def _scene(key: tuple[float, ...]) -> Scene:
    """:func:`scene_from_params` of ``key`` (GEOMETRY_KEYS' order), once; read-only."""
    params = dict(zip(GEOMETRY_KEYS, key, strict=True))
    w, h = float(params["pg_width"]), float(params["pg_height"])
    angle = float(params["pg_angle"])
    corners = parallelogram_corners(w, h, angle)
    centre = corners.mean(axis=0)
    R = camera_rotation(
        math.radians(float(params["cam_tilt"])),
        math.radians(float(params["cam_azimuth"])),
        math.radians(float(params["cam_roll"])),
    )
    X0 = centre + float(params["cam_distance"]) * R[:, 2]
    camera = FrameCamera(float(params["cam_focal"]), X0, R)
    if np.any(camera.depth(corners) <= 0):
        raise DegenerateConfigurationError(
            "the camera is too close: a corner of the parallelogram lies behind it"
        )
    scene = Scene(corners, camera, camera.project(corners), w, h, angle)
    for a in (corners, scene.photo, X0, *vars(camera).values()):
        a.flags.writeable = False
    return scene


def diagonal_ratio(scene: Scene) -> float:
    """|P1P3| / |P2P4|, the ratio of the diagonals (1 for a rectangle).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params
    >>> from photogeom.lab.sheets._parallelogram_scene import diagonal_ratio
    >>> round(diagonal_ratio(scene_from_params(get_sheet("parallelogram").resolve())), 12)
    1.0
    """
    P = scene.corners
    return float(np.linalg.norm(P[2] - P[0]) / np.linalg.norm(P[3] - P[1]))


def known_shape_text(scene: Scene, source: str) -> str:
    """The known shape parameter a focal-length source uses, as the read-out says it."""
    return {
        "rectangle": "angle at P1 = 90°",
        "ratio": f"|P1P2| / |P1P4| = {scene.width / scene.height:.4f}",
        "angle": f"angle at P1 = {scene.angle_deg:g}°",
        "diagonal": f"|P1P3| / |P2P4| = {diagonal_ratio(scene):.4f}",
        "given": "none (c given)",
    }[source]


def problem_fields(scene: Scene, source: str) -> dict[str, Any]:
    """orient_parallelogram's focal_length / shape for a focal-length source."""
    if source == "rectangle":
        return {"focal_length": None, "shape": "rectangle"}
    if source == "ratio":
        return {"focal_length": None, "shape": {"width_height_ratio": scene.width / scene.height}}
    if source == "angle":  # any known angle at P1, eq. (18)
        return {"focal_length": None, "shape": {"angle_deg": scene.angle_deg}}
    if source == "diagonal":  # the known ratio of the diagonals, eq. (17) for P1P3 / P2P4
        ratio = {"numerator": "P1P3", "denominator": "P2P4", "value": diagonal_ratio(scene)}
        return {"focal_length": None, "shape": {"segment_ratio": ratio}}
    return {
        "focal_length": scene.focal_length,
        "shape": "rectangle" if scene.rectangle else "parallelogram",
    }
