"""Rectification of a plane: the fronto-parallel image of a parallelogram seen in a photo.

Given the four pixel corners P1..P4 of a parallelogram (cyclic order) and its shape — the
width/height ratio ``|P1P2| / |P1P4|`` and the angle at P1, e.g. from van den Heuvel's
eqs. (17)-(18) (:func:`photogeom.orient_parallelogram`) — the plane is resampled so that
the parallelogram appears with its true shape, as if photographed head-on. The mapping
between the plane and the photo is the homography fixed by the four corner pairs
(:class:`photogeom.imaging.ProjectiveTransform`, DLT with Hartley normalisation); the
resampling is output-driven and bilinear (:func:`photogeom.imaging.warp`: the numpy
reference, or OpenCV's ``warpPerspective`` when available — the benchmark
``benchmarks/parallelogram_sheet.py`` compares both with OpenCV).

The rectified picture keeps the handedness of the photo: P1 -> P2 runs to the right and
P1 -> P4 runs down when the corners run that way round in the photo (clockwise on the
screen), else up, so the plane is never shown mirrored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.quadrilateral import check_quadrilateral
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.imaging._transforms import ProjectiveTransform
from photogeom.imaging._warp import warp

__all__ = ["MAX_RECTIFIED_PIXELS", "Rectification", "rectified_corners", "rectify_parallelogram"]


#: The largest rectified image (pixels) that is made; larger requests are scaled down.
MAX_RECTIFIED_PIXELS = 4_000_000


@dataclass(frozen=True, eq=False)
class Rectification:
    """A rectified image and its geometry.

    Attributes
    ----------
    image : ndarray of uint8, shape (rows, columns) or (rows, columns, C)
        The fronto-parallel picture of the plane (outside the photo: 0).
    corners : ndarray, shape (4, 2)
        P1..P4 in the rectified image, pixels (u right, v down).
    transform : ProjectiveTransform
        Photo pixel (u, v) -> rectified pixel.
    pixels_per_unit : float
        Rectified pixels per unit of the plane, with ``|P1P4| = 1`` unit.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.imaging import rectify_parallelogram
    >>> photo = np.full((60, 80), 200, dtype=np.uint8)
    >>> corners = [[10, 10], [70, 14], [66, 50], [12, 46]]
    >>> rect = rectify_parallelogram(photo, corners, 1.5, backend="numpy")
    >>> rect.image.shape, rect.image.dtype, round(rect.pixels_per_unit, 3)
    ((42, 62), dtype('uint8'), 40.089)
    >>> rect.corners.round(2)
    array([[ 0.  ,  0.  ],
           [60.13,  0.  ],
           [60.13, 40.09],
           [ 0.  , 40.09]])
    """

    image: NDArray[np.uint8]
    corners: FloatArray
    transform: ProjectiveTransform
    pixels_per_unit: float


def rectified_corners(
    width_height_ratio: float,
    angle_deg: float = 90.0,
    *,
    height: float = 1.0,
    clockwise: bool = True,
    margin: float = 0.0,
) -> FloatArray:
    """The corners (4, 2) of the true-shape parallelogram in a rectified pixel frame.

    Parameters
    ----------
    width_height_ratio : float
        ``|P1P2| / |P1P4|``, positive.
    angle_deg : float
        Interior angle at P1, degrees, in (0, 180).
    height : float
        ``|P1P4|`` in rectified pixels.
    clockwise : bool
        True: P1 -> P2 right, P1 -> P4 downwards (v grows); False: P1 -> P4 upwards.
    margin : float
        Pixels left free around the parallelogram's bounding box.

    Returns
    -------
    ndarray, shape (4, 2)
        (u, v) of P1..P4, the bounding box starting at (margin, margin).

    Raises
    ------
    InputError
        A ratio or height that is not positive, an angle outside (0, 180), a negative margin.

    Examples
    --------
    >>> from photogeom.imaging import rectified_corners
    >>> rectified_corners(2.0, 90.0, height=10.0).round(9) + 0.0
    array([[ 0.,  0.],
           [20.,  0.],
           [20., 10.],
           [ 0., 10.]])
    >>> rectified_corners(1.0, 60.0, height=2.0, clockwise=False).round(3)
    array([[0.   , 1.732],
           [2.   , 1.732],
           [3.   , 0.   ],
           [1.   , 0.   ]])
    """
    r = float(as_positive(width_height_ratio, "width_height_ratio"))
    h = float(as_positive(height, "height"))
    if not (math.isfinite(angle_deg) and 0.0 < angle_deg < 180.0):
        raise InputError(f"angle_deg: expected an angle between 0 and 180 degrees, got {angle_deg}")
    if not (math.isfinite(margin) and margin >= 0.0):
        raise InputError(f"margin: expected a non-negative number of pixels, got {margin}")
    a = math.radians(angle_deg)
    s = 1.0 if clockwise else -1.0
    p2 = np.array([r * h, 0.0])
    p4 = np.array([h * math.cos(a), s * h * math.sin(a)])
    pts = np.stack([np.zeros(2), p2, p2 + p4, p4])
    return pts - pts.min(axis=0) + margin


def _check_photo(
    image: ArrayLike, pixel_corners: ArrayLike, max_side: int, margin: int
) -> tuple[NDArray[np.uint8], FloatArray]:
    """The photo and its corners (4, 2), checked; raises InputError or Degenerate..."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or min(img.shape[:2]) < 2:
        raise InputError(
            f"image: expected an 8-bit image of shape (H, W) or (H, W, C), got {img.dtype} "
            f"of shape {img.shape}"
        )
    uv = as_array(pixel_corners, "pixel_corners", (4, 2))
    if uv.shape != (4, 2):
        raise InputError(f"pixel_corners: expected shape (4, 2), got {uv.shape}")
    check_quadrilateral(uv)
    if not isinstance(max_side, int | np.integer) or max_side < 8:
        raise InputError(f"max_side: expected an integer of at least 8 pixels, got {max_side!r}")
    if not isinstance(margin, int | np.integer) or margin < 0:
        raise InputError(f"margin: expected a non-negative integer, got {margin!r}")
    return img, uv


def _rectified_frame(
    uv: FloatArray,
    width_height_ratio: float,
    angle_deg: float,
    max_side: int,
    margin: int,
) -> tuple[FloatArray, int, int, float]:
    """Corners (4, 2), rows, columns and pixels per unit of the rectified image."""
    d = np.diff(np.vstack([uv, uv[:1]]), axis=0)
    # Orientation of P1, P2, P4 in the photo (v down): positive cross product = clockwise
    # on the screen; keep it so that the plane is not mirrored.
    cross = d[0, 0] * (uv[3, 1] - uv[0, 1]) - d[0, 1] * (uv[3, 0] - uv[0, 0])
    unit = rectified_corners(width_height_ratio, angle_deg, height=1.0, clockwise=cross > 0)
    span = unit.max(axis=0)  # bounding box of the unit-height parallelogram
    longest_photo = float(np.max(np.hypot(d[:, 0], d[:, 1])))
    longest_unit = max(float(width_height_ratio), 1.0)
    scale = longest_photo / longest_unit
    limit = (max_side - 2 * margin - 1) / float(span.max())
    limit = min(limit, math.sqrt(MAX_RECTIFIED_PIXELS / float(span[0] * span[1])))
    if limit <= 0:
        raise InputError(f"margin: {margin} pixels leave no room in max_side {max_side}")
    scale = max(min(scale, limit), 1.0)
    corners = unit * scale + margin
    cols = math.ceil(span[0] * scale) + 2 * margin + 1
    rows = math.ceil(span[1] * scale) + 2 * margin + 1
    return corners, rows, cols, float(scale)


def rectify_parallelogram(
    image: ArrayLike,
    pixel_corners: ArrayLike,
    width_height_ratio: float,
    angle_deg: float = 90.0,
    *,
    max_side: int = 1024,
    margin: int = 0,
    backend: str = "auto",
) -> Rectification:
    """Resample the plane of a parallelogram into its true (fronto-parallel) shape.

    Parameters
    ----------
    image : array-like of uint8, shape (H, W) or (H, W, C)
        The photo; pixel centres at integers, row 0 at the top.
    pixel_corners : array-like, shape (4, 2)
        P1..P4 in the photo, pixels (u right, v down), cyclic order, a convex quadrilateral.
    width_height_ratio : float
        ``|P1P2| / |P1P4|`` of the parallelogram in object space.
    angle_deg : float
        Its interior angle at P1, degrees.
    max_side : int
        The longest side of the rectified image, pixels. The parallelogram's resolution
        follows the longest side it has in the photo, capped so that the image's longer
        side is at most ``max_side``.
    margin : int
        Pixels of the surrounding plane kept around the parallelogram.
    backend : {"auto", "numpy", "opencv"}
        Who resamples, as in :func:`photogeom.imaging.warp`: OpenCV when it is installed
        (default), or always the numpy reference, or always OpenCV.

    Returns
    -------
    Rectification

    Raises
    ------
    InputError
        Not an 8-bit image, wrong corner shape, NaN, bad sizes.
    DegenerateConfigurationError
        Corners on one line, self-intersecting or not convex.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.imaging import rectify_parallelogram
    >>> photo = np.zeros((60, 80), dtype=np.uint8)
    >>> photo[20:40, 30:50] = 255  # a bright patch inside the quadrilateral
    >>> corners = [[10, 10], [70, 14], [66, 50], [12, 46]]
    >>> rect = rectify_parallelogram(photo, corners, 1.5, max_side=32, backend="numpy")
    >>> rect.image.shape, int(rect.image.max())
    ((22, 32), 255)
    """
    img, uv = _check_photo(image, pixel_corners, max_side, margin)
    corners, rows, cols, scale = _rectified_frame(
        uv, width_height_ratio, angle_deg, max_side, margin
    )
    try:
        transform = ProjectiveTransform.estimate(uv, corners)
    except DegenerateConfigurationError as exc:
        raise DegenerateConfigurationError(f"pixel_corners: {exc}") from None
    if not isinstance(transform, ProjectiveTransform):  # pragma: no cover - estimate's type
        raise DegenerateConfigurationError("pixel_corners: no projective transformation")
    out = warp(img, transform, (rows, cols), method="bilinear", cval=0.0, backend=backend)
    rect = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    return Rectification(image=rect, corners=corners, transform=transform, pixels_per_unit=scale)
