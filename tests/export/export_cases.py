"""Orientation results of synthetic cameras, written as ``photogeom orient`` writes them.

Each case is a camera (core.FrameCamera in pixels) that photographs a facade rectangle
8 m x 6 m (Z up); its four corners are projected into the pixel frame (the centre of the
top-left pixel at (0, 0)), solved by :func:`photogeom.parallelogram.orient_parallelogram`
with object points, and the result is written as JSON (``OrientationResult.to_json``).
The exporters must give back the measured pixels through each program's own reader.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.parallelogram import orient_parallelogram

FACADE = np.array([[0.0, 0.0, 0.0], [8.0, 0.0, 0.0], [8.0, 0.0, 6.0], [0.0, 0.0, 6.0]])  # m
GROUND = np.array([[0.0, -1.0, 0.0], [0.0, -5.0, 0.0], [6.0, -5.0, 0.0], [6.0, -1.0, 0.0]])  # m


@dataclass(frozen=True)
class Shot:
    """A synthetic photo: the camera, the image size, and the measured corner pixels."""

    name: str
    camera: FrameCamera  # photo frame in pixels
    principal_point: np.ndarray  # (u0, v0), pixel frame
    image_size: tuple[int, int]
    object_points: np.ndarray  # (4, 3)
    pixels: np.ndarray  # (4, 2)

    def pixels_of(self, points: np.ndarray) -> np.ndarray:
        return photo_to_pixel(self.camera.project(points), self.principal_point)


def make_shot(name, focal, centre, opk_deg, pp, size, points=FACADE) -> Shot:
    cam = FrameCamera(focal, centre, matrix_from_opk(np.radians(opk_deg)))
    pp = np.asarray(pp, float)
    pixels = photo_to_pixel(cam.project(points), pp)
    return Shot(name, cam, pp, size, points, pixels)


SHOTS = {
    # landscape, principal point off the image centre
    "landscape": make_shot(
        "landscape", 1150.0, [2.0, -14.0, 1.8], [95.0, -15.0, 4.0], [652.25, 471.5], (1280, 960)
    ),
    # portrait (sensor fitted to the height in Blender), a longer lens, strong tilt
    "portrait": make_shot(
        "portrait", 1400.0, [-3.0, -12.0, 7.5], [65.5, -28.3, -6.4], [470.2, 655.9], (960, 1280)
    ),
}


def orient_result(shot: Shot, *, focal_length: float | None = None) -> dict[str, Any]:
    """The result JSON of ``photogeom orient`` for the shot (noise-free corners)."""
    res = orient_parallelogram(
        shot.pixels,
        frame="pixel",
        principal_point=shot.principal_point,
        focal_length=focal_length,
        shape="rectangle",
        object_points=shot.object_points,
        sigma=0.5,
    )
    return json.loads(json.dumps(res.to_json()))


def camera_block_result(shot: Shot) -> dict[str, Any]:
    """A hand-made result with a ``camera`` block and two ``parallelograms`` (the facade and
    a ground rectangle), each with its model points (|P1| = 1) and exterior orientation."""
    cam = shot.camera
    items = []
    for points in (FACADE, GROUND):
        local = cam.to_camera_frame(points)
        d1 = float(np.linalg.norm(local[0]))
        eo = {
            "projection_centre": cam.projection_centre.tolist(),
            "rotation_matrix": cam.rotation_matrix.tolist(),
            "scale": d1,
        }
        items.append(
            {"status": "ok", "model_points": (local / d1).tolist(), "exterior_orientation": eo}
        )
    return {
        "status": "ok",
        "message": "",
        "camera": {
            "focal_length": float(cam.principal_distance),
            "principal_point": shot.principal_point.tolist(),
            "projection_centre": cam.projection_centre.tolist(),
            "rotation_matrix": cam.rotation_matrix.tolist(),
            "omega_phi_kappa_deg": np.degrees(opk_from_matrix(cam.rotation_matrix)).tolist(),
        },
        "parallelograms": items,
    }
