"""The camera of an orientation result, ready to be written for another program.

:func:`camera_from_result` reads the output JSON of ``photogeom orient`` (van den Heuvel
1997: the exterior orientation of eqs. 21-26) and returns a :class:`CameraModel`: one
pinhole camera in pixels (photogeom's pixel frame: the centre of the top-left pixel at
(0, 0), u right, v down), its pose (``X - X0 = lambda R (x, y, -c)``, R from the photo
frame to object space) and the object corners of the parallelogram(s). The writers
(:mod:`~photogeom.export.blender`, :mod:`~photogeom.export.colmap`,
:mod:`~photogeom.export.opencv`) turn it into each program's conventions.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.camera import OPENCV_FLIP, FrameCamera, photo_to_pixel
from photogeom.core.rotation import check_rotation_matrix, matrix_from_opk
from photogeom.core.validation import as_array, quote
from photogeom.errors import InputError

__all__ = ["MAX_IMAGE_SIDE", "MAX_RESULT_BYTES", "NO_POSE", "CameraModel", "camera_from_result"]

#: The largest image side accepted, pixels.
MAX_IMAGE_SIDE = 1_000_000
#: The largest pixel coordinate of a corner written (far beyond any image).
MAX_PIXEL_COORDINATE = 1e12
#: The largest result JSON read from a file.
MAX_RESULT_BYTES = 20_000_000

# rotation_matrix and omega_phi_kappa_deg (rounded in the JSON) agree to this (radians)
_ROTATION_AGREEMENT = 1e-6
# a principal point given beside the result's must be the same, to this (pixels)
_PRINCIPAL_POINT_AGREEMENT = 1e-6

NO_POSE = (
    "this result has no exterior orientation: give object_points (at least 7 known "
    "coordinates) to photogeom orient, so that the camera is placed in object space"
)


@dataclass(frozen=True, eq=False)
class CameraModel:
    """One pinhole camera in pixels with its pose and the object corners it saw.

    Attributes
    ----------
    focal_length : float
        c, pixels.
    principal_point : ndarray, shape (2,)
        (u0, v0) in photogeom's pixel frame (centre of the top-left pixel at (0, 0)).
    image_size : (int, int)
        (width, height), pixels.
    projection_centre : ndarray, shape (3,)
        X0, object units (object frame: right-handed, Z up).
    rotation_matrix : ndarray, shape (3, 3)
        R: photo-frame vectors (x right, y up, the camera looking along -z) into object space.
    points : ndarray, shape (N, 3)
        The object corners, object units (N may be 0).
    point_names : tuple of str
        One name per point ("P1" ... or "parallelogram 2 P1" ...).
    faces : tuple of tuple of int
        Indices into ``points`` of each parallelogram's corners, in cyclic order.
    warnings : tuple of str
        What looks wrong but was not refused (a corner outside the image, ...).

    Examples
    --------
    >>> import numpy as np
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> model.project([[1.0, 0.5, 0.0]])  # 10 m below a nadir camera
    array([[740., 430.]])
    """

    focal_length: float
    principal_point: FloatArray
    image_size: tuple[int, int]
    projection_centre: FloatArray
    rotation_matrix: FloatArray
    points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    point_names: tuple[str, ...] = ()
    faces: tuple[tuple[int, ...], ...] = ()
    warnings: tuple[str, ...] = ()

    def frame_camera(self) -> FrameCamera:
        """The camera as :class:`photogeom.core.FrameCamera` (photo frame in pixels)."""
        return FrameCamera(self.focal_length, self.projection_centre, self.rotation_matrix)

    def project(self, points: ArrayLike | None = None) -> FloatArray:
        """Pixel coordinates (N, 2), photogeom's pixel frame, of object points (N, 3)
        (default: :attr:`points`), by the collinearity equations."""
        xyz = self.points if points is None else as_array(points, "points", (None, 3))
        xy = self.frame_camera().project(xyz)
        return photo_to_pixel(xy, self.principal_point)

    def camera_matrix(self) -> FloatArray:
        """K (3, 3) = [[c, 0, u0], [0, c, v0], [0, 0, 1]]: OpenCV's, whose pixel centres
        are at integer coordinates like photogeom's."""
        u0, v0 = (float(v) for v in self.principal_point)
        c = self.focal_length
        return np.array([[c, 0.0, u0], [0.0, c, v0], [0.0, 0.0, 1.0]])

    def cam_from_world(self) -> tuple[FloatArray, FloatArray]:
        """(R_cv (3, 3), t_cv (3,)): ``x_cam = R_cv X + t_cv`` in OpenCV's camera frame (x
        right, y down, z forward); ``R_cv = D R^T``, ``t_cv = -D R^T X0``, D = diag(1, -1, -1)."""
        R_cv = OPENCV_FLIP @ self.rotation_matrix.T
        return R_cv, -R_cv @ self.projection_centre


def camera_from_result(
    result: Mapping[str, Any] | str | os.PathLike[str],
    *,
    image_size: Sequence[int],
    principal_point: ArrayLike | None = None,
) -> CameraModel:
    """The camera of an orientation result (the output JSON of ``photogeom orient``).

    Parameters
    ----------
    result : dict or path
        The result JSON (parsed, or a file name). Its ``camera`` block {focal_length,
        principal_point, projection_centre, rotation_matrix} is used when present, else
        the top-level ``focal_length`` (pixels) and ``exterior_orientation``.
    image_size : (int, int)
        (width, height) of the photo, pixels.
    principal_point : (float, float), optional
        (u0, v0), photogeom's pixel frame; required when the result holds none.

    Returns
    -------
    CameraModel
        With the object corners (``model_points`` placed by the exterior orientation,
        X = X0 + scale R m, eq. 21) of the result and of each of its ``parallelograms``.

    Raises
    ------
    InputError
        A result that failed, has no pose, or misses a number (one sentence).

    Examples
    --------
    >>> result = {"status": "ok", "camera": {
    ...     "focal_length": 1000.0, "principal_point": [640.0, 480.0],
    ...     "projection_centre": [0.0, -10.0, 0.0],
    ...     "rotation_matrix": [[1, 0, 0], [0, 0, -1], [0, 1, 0]]}}  # looking along +Y
    >>> model = camera_from_result(result, image_size=(1280, 960))
    >>> model.project([[1.0, 0.0, 0.5]])
    array([[740., 430.]])
    """
    data = _read_result(result)
    _check_status(data)
    size = _image_size(image_size)
    block = data.get("camera")
    source = block if isinstance(block, Mapping) else data
    focal = _focal_length(source)
    X0, R = _pose(block if isinstance(block, Mapping) else data.get("exterior_orientation"))
    pp = _principal_point(source.get("principal_point"), principal_point)
    points, names, faces = _corners(data)
    model = CameraModel(focal, pp, size, X0, R, points, names, faces)
    _check_finite(model)
    return dataclasses.replace(model, warnings=_warnings(model))


def _read_result(result: Mapping[str, Any] | str | os.PathLike[str]) -> Mapping[str, Any]:
    if isinstance(result, Mapping):
        return result
    if not isinstance(result, str | os.PathLike):
        raise InputError(f"result: expected a JSON object or a file name, got {quote(result)}")
    with open(result, "rb") as f:
        raw = f.read(MAX_RESULT_BYTES + 1)
    name = quote(os.fspath(result))
    if len(raw) > MAX_RESULT_BYTES:
        raise InputError(f"{name}: larger than {MAX_RESULT_BYTES:,} bytes")
    try:
        data = json.loads(raw)
    except (ValueError, RecursionError) as exc:  # bad UTF-8 or JSON, a 5,000-digit number
        raise InputError(f"{name}: not a JSON file ({exc})") from None
    if not isinstance(data, Mapping):
        raise InputError(f"{name}: expected a JSON object, got {type(data).__name__}")
    return data


def _check_status(data: Mapping[str, Any]) -> None:
    status = data.get("status", "ok")
    if status != "ok":
        why = data.get("message") or "no message"
        raise InputError(f"this result's status is {quote(status)}: {quote(str(why), 120)}")
    if data.get("frame", "pixel") != "pixel":
        raise InputError(
            f"this result is in the frame {quote(data.get('frame'))}, not in pixels: orient "
            'with "frame": "pixel" to export the camera'
        )


def _image_size(image_size: Sequence[int]) -> tuple[int, int]:
    try:
        w, h = image_size
        ok = all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) and v >= 1 for v in (w, h)
        )
    except (TypeError, ValueError):
        ok = False
    if not ok or max(int(w), int(h)) > MAX_IMAGE_SIDE:
        raise InputError(
            f"image_size: expected (width, height), whole pixels from 1 to {MAX_IMAGE_SIDE:,}, "
            f"got {quote(image_size)}"
        )
    return int(w), int(h)


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{name}: expected a number, got {quote(value)}")
    try:
        number = float(value)
    except OverflowError:  # a JSON integer of 400 digits
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"{name}: expected a finite number, got {quote(value)}")
    return number


def _focal_length(source: Mapping[str, Any]) -> float:
    if source.get("focal_length") is None:
        raise InputError("this result has no focal_length")
    c = _number(source["focal_length"], "focal_length")
    if c <= 0:
        raise InputError(f"focal_length: must be positive, got {c:g}")
    return c


def _pose(part: Any) -> tuple[FloatArray, FloatArray]:
    """(X0, R) of a camera block or an exterior_orientation."""
    if not isinstance(part, Mapping) or part.get("projection_centre") is None:
        raise InputError(NO_POSE)
    X0 = _numbers(part["projection_centre"], "projection_centre", (3,))
    R = None
    if part.get("omega_phi_kappa_deg") is not None:
        opk = _numbers(part["omega_phi_kappa_deg"], "omega_phi_kappa_deg", (3,))
        R = matrix_from_opk(np.radians(opk))
    if part.get("rotation_matrix") is not None:
        matrix = check_rotation_matrix(
            _numbers(part["rotation_matrix"], "rotation_matrix", (3, 3)), "rotation_matrix"
        )
        if R is not None and np.abs(matrix - R).max() > _ROTATION_AGREEMENT:
            raise InputError("rotation_matrix and omega_phi_kappa_deg disagree")
        R = matrix
    if R is None:
        raise InputError(NO_POSE)
    return X0, R


def _numbers(value: Any, name: str, shape: tuple[int, ...]) -> FloatArray:
    """JSON numbers of one exact shape (null, text or a wrong shape refused)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, got {quote(value)}") from None
    except OverflowError:  # a JSON integer of 400 digits
        raise InputError(f"{name}: contains a number too large for a double") from None
    if arr.shape != shape:
        raise InputError(f"{name}: expected shape {shape}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name}: contains null, NaN or inf")
    return arr


def _principal_point(stored: Any, given: ArrayLike | None) -> FloatArray:
    if stored is None and given is None:
        raise InputError(
            "this result holds no principal point (was its input in the photo frame?): give "
            "it in pixels (u0 v0); the focal length must be in pixels too"
        )
    if stored is None:
        return _numbers(given, "principal_point", (2,))
    held = _numbers(stored, "principal_point", (2,))
    if given is not None:
        other = _numbers(given, "the principal point given", (2,))
        if np.abs(other - held).max() > _PRINCIPAL_POINT_AGREEMENT:
            raise InputError(
                f"the result holds the principal point ({held[0]:g}, {held[1]:g}) px, the one "
                f"given ({other[0]:g}, {other[1]:g}) differs: leave it out"
            )
    return held


def _corners(
    data: Mapping[str, Any],
) -> tuple[FloatArray, tuple[str, ...], tuple[tuple[int, ...], ...]]:
    """The object corners of the result and of each of its ``parallelograms``."""
    items: list[tuple[str, Mapping[str, Any]]] = [("", data)]
    several = data.get("parallelograms")
    if isinstance(several, list):
        items += [
            (f"parallelogram {k + 1} ", p) for k, p in enumerate(several) if isinstance(p, Mapping)
        ]
    points: list[FloatArray] = []
    names: list[str] = []
    faces: list[tuple[int, ...]] = []
    for prefix, item in items:
        corners = _placed_corners(item)
        if corners is None or any(np.allclose(corners, p, rtol=0, atol=0) for p in points):
            continue  # none, or the same corners repeated in the list
        start = len(names)
        points.append(corners)
        names += [f"{prefix}P{i + 1}" for i in range(4)]
        faces.append(tuple(range(start, start + 4)))
    stacked = np.concatenate(points) if points else np.zeros((0, 3))
    return stacked, tuple(names), tuple(faces)


def _placed_corners(item: Mapping[str, Any]) -> FloatArray | None:
    """The item's ``object_points`` when all 12 coordinates are numbers (the output of
    several parallelograms), else X = X0 + scale R m (van den Heuvel 1997, eq. 21) for its
    four model points m; None when it has neither."""
    given = item.get("object_points")
    if isinstance(given, list) and len(given) == 4:
        try:
            points = np.array(given, dtype=np.float64)
        except (TypeError, ValueError):
            points = np.full(1, np.nan)
        if points.shape == (4, 3) and np.isfinite(points).all():
            return points
    eo = item.get("exterior_orientation")
    if not isinstance(eo, Mapping) or eo.get("scale") is None or item.get("model_points") is None:
        return None
    m = _numbers(item["model_points"], "model_points", (4, 3))
    X0, R = _pose(eo)
    scale = _number(eo["scale"], "scale")
    with np.errstate(all="ignore"):  # an overflow is refused by _check_finite
        return X0 + scale * m @ R.T


def _check_finite(model: CameraModel) -> None:
    """Refuse corners or pixels that overflow (absurd numbers) or are at infinity (a corner
    in the plane of the projection centre parallel to the image)."""
    with np.errstate(all="ignore"):
        uv = model.project()
        placed = np.isfinite(model.points).all(axis=-1)
        imaged = np.isfinite(uv).all(axis=-1) & (np.abs(uv) < MAX_PIXEL_COORDINATE).all(axis=-1)
    good: list[bool] = np.asarray(placed & imaged).tolist()
    bad = [n for n, ok in zip(model.point_names, good, strict=True) if not ok]
    if bad:
        raise InputError(
            f"{bad[0]}: its object coordinates or its pixels are not finite numbers below "
            f"{MAX_PIXEL_COORDINATE:g} (an overflow, or a corner in the camera's plane)"
        )


def _warnings(model: CameraModel) -> tuple[str, ...]:
    """Signs of a wrong image size or principal point (not refused: they may be meant)."""
    w, h = model.image_size
    out = []
    u0, v0 = model.principal_point
    if not (-0.5 <= u0 <= w - 0.5 and -0.5 <= v0 <= h - 0.5):
        out.append(
            f"the principal point ({u0:g}, {v0:g}) lies outside the {w} x {h} image: is the "
            "image size right?"
        )
    if len(model.points):
        depth = model.frame_camera().depth(model.points)
        uv = model.project()
        inside = (
            (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5)
        )
        bad = [
            n for n, ok, d in zip(model.point_names, inside, depth, strict=True) if not ok or d <= 0
        ]
        if bad:
            names = ", ".join(bad[:4]) + (f" and {len(bad) - 4} more" if len(bad) > 4 else "")
            out.append(f"{names} project outside the {w} x {h} image: is the image size right?")
    return tuple(out)
