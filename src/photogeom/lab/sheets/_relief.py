"""Relief and tilt displacement in the photos of sheet "cameras" (Grabmaier (ITC), sheet
"Camera(s) above the object": the DTM under the cameras "to show the relief- and
tilt-displacement").

- *Relief displacement*: for each ground point P, the vector in the photo from the image
  of its vertical projection onto the reference plane (the horizontal plane of the sheet's
  grey vertical projection, Z = the object's centre height + ``plane_height``) to the image
  of P itself. In a vertical photo it points radially away from the nadir point, of length
  ``r h / H`` (r the radial distance of the image of P from the nadir, h the height of P
  above the plane, H the flying height above it).
- *Tilt displacement*: for each ground point, the vector from its image in a vertical
  photo taken from the same projection centre (same c, principal point and kappa, omega =
  phi = 0) to its image in the camera's photo; zero for a vertical camera.

Both by the collinearity equations (:meth:`photogeom.core.camera.FrameCamera.project`),
at the scene's characteristic points (about 80 of them: a regular grid is thinned to
nine rows and columns), photo coordinates in mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.lab.drawing import Item, Points, Polyline, Style
from photogeom.lab.scenes import get_scene
from photogeom.lab.sheets.base import Parameter

__all__ = [
    "RELIEF_PARAMETERS",
    "Displacements",
    "displacement_items",
    "displacements",
    "ground_points",
    "vertical_camera",
]

_GROUP = "displacement"
#: About this many ground points carry a vector.
_TARGET_POINTS = 81

RELIEF_PARAMETERS = (
    Parameter(
        "relief_show",
        "relief displacement vectors",
        False,
        kind="bool",
        group=_GROUP,
        help="In each photo: from the image of each ground point's vertical projection on "
        "the reference plane (the grey one) to the image of the point.",
    ),
    Parameter(
        "tilt_show",
        "tilt displacement vectors",
        False,
        kind="bool",
        group=_GROUP,
        help="In each photo: from each point's image in a vertical photo of the same centre "
        "(same c and kappa) to its image in this photo.",
    ),
    Parameter(
        "displacement_factor",
        "displacement vectors drawn magnified",
        1.0,
        "x",
        1.0,
        1000.0,
        1.0,
        group=_GROUP,
        help="1: true length in the photo (mm); the read-out gives the true lengths.",
    ),
)

RELIEF_STYLE = Style(color="#ff7f0e", width=1.4)
TILT_STYLE = Style(color="#9467bd", width=1.4)


@lru_cache(maxsize=8)
def ground_points(scene_name: str) -> FloatArray:
    """About 80 of the scene's characteristic points (N, 3), metres, read-only: a square
    grid of points thinned to nine rows and columns, other sets to every k-th point.

    Examples
    --------
    >>> from photogeom.lab.sheets._relief import ground_points
    >>> ground_points("dtm").shape  # the 41 x 41 DTM nodes, every 5th row and column
    (81, 3)
    """
    pts = np.asarray(get_scene(scene_name).points, dtype=float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    n = len(pts)
    side = math.isqrt(n)
    if n > _TARGET_POINTS and side * side == n and side > 1:
        keep = np.unique(np.linspace(0, side - 1, math.isqrt(_TARGET_POINTS)).round().astype(int))
        out = pts.reshape(side, side, 3)[keep][:, keep].reshape(-1, 3)
    else:
        out = pts[:: max(1, math.ceil(n / _TARGET_POINTS))]
    out = np.ascontiguousarray(out)
    out.setflags(write=False)
    return out


def vertical_camera(camera: FrameCamera) -> FrameCamera:
    """The vertical camera of the same centre, principal distance, principal point and
    kappa (omega = phi = 0).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.camera import FrameCamera
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> from photogeom.lab.sheets._relief import vertical_camera
    >>> tilted = FrameCamera(153.0, [0, 0, 900], matrix_from_opk(np.radians([3, -2, 10])))
    >>> np.degrees(np.arccos(vertical_camera(tilted).rotation_matrix[2, 2])).round(9)
    np.float64(0.0)
    """
    kappa = float(opk_from_matrix(camera.rotation_matrix)[2])
    return FrameCamera(
        float(camera.principal_distance),
        camera.projection_centre,
        matrix_from_opk([0.0, 0.0, kappa]),
        tuple(float(v) for v in camera.principal_point),
    )


@dataclass(frozen=True, eq=False)
class Displacements:
    """Start and end (N, 2) of a camera's displacement vectors in photo mm (NaN where a
    point is behind either camera), and the largest length (mm, NaN if none)."""

    start: FloatArray
    end: FloatArray

    @property
    def lengths(self) -> FloatArray:
        return np.linalg.norm(self.end - self.start, axis=-1)

    @property
    def largest(self) -> float:
        lengths = self.lengths
        good = np.isfinite(lengths)
        return float(lengths[good].max()) if good.any() else math.nan


def displacements(
    camera: FrameCamera, points: FloatArray, plane_height: float
) -> tuple[Displacements, Displacements]:
    """The relief and the tilt displacement vectors of ``points`` (N, 3) in the photo of
    ``camera`` (mm), the reference plane at Z = ``plane_height`` (m).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.camera import FrameCamera
    >>> from photogeom.lab.sheets._relief import displacements
    >>> cam = FrameCamera(150.0, [0.0, 0.0, 1000.0], np.eye(3))
    >>> relief, tilt = displacements(cam, np.array([[100.0, 0.0, 100.0]]), 0.0)
    >>> relief.start.round(3).tolist(), relief.end.round(3).tolist()  # r h / H = 16.667 / 10
    ([[15.0, 0.0]], [[16.667, 0.0]])
    >>> float(tilt.largest)  # a vertical camera: no tilt displacement
    0.0
    """
    foot = points.copy()
    foot[:, 2] = plane_height
    vertical = vertical_camera(camera)
    in_front = camera.depth(points) > 0
    relief_ok = in_front & (camera.depth(foot) > 0)
    tilt_ok = in_front & (vertical.depth(points) > 0)
    image = camera.project(points)

    def masked(xy: FloatArray, ok: NDArray[np.bool_]) -> FloatArray:
        return np.where(ok[:, None], xy, np.nan)

    relief = Displacements(masked(camera.project(foot), relief_ok), masked(image, relief_ok))
    tilt = Displacements(masked(vertical.project(points), tilt_ok), masked(image, tilt_ok))
    return relief, tilt


def displacement_items(
    vectors: Displacements, factor: float, style: Style, name: str, tips: bool = True
) -> tuple[Item, ...]:
    """The vectors (start -> start + factor x (end - start)) as one polyline, and (with
    ``tips``) a dot at each tip, which is the image of the point when the factor is 1."""
    ends = vectors.start + factor * (vectors.end - vectors.start)
    gap = np.full_like(ends, np.nan)
    lines = np.stack([vectors.start, ends, gap], axis=1).reshape(-1, 2)
    label = name if factor == 1 else f"{name} x {factor:g}"
    out: tuple[Item, ...] = (Polyline(lines, style, label),)
    good = np.all(np.isfinite(ends), axis=1)
    if tips and good.any():
        dot = Style(color=style.color, marker="circle", width=0.0, size=2.5)
        out += (Points(ends[good], dot, f"{name}: tips"),)
    return out
