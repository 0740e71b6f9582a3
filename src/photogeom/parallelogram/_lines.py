"""Image lines as measurements: segments, their homogeneous lines, the corners of a
parallelogram from its sides, vanishing points from any number of segments, and the focal
length and rotation from two vanishing points.

van den Heuvel (1997) measures lines: the corners of the parallelogram are the
intersections of image lines (section 2), and every line parallel to a side shares its
vanishing point ``r1 = (x1 x x2) x (x4 x x3)`` (eq. 6). Here any number of segments
refines a vanishing point by least squares.

Frames and units. Everything below works in the photo frame (origin at the principal
point, x right, y up), in the image units (usually pixels); :func:`segments_to_photo` and
:func:`vanishing_point_to_pixel` convert from and to the pixel frame (u right, v down):
``x = u - u0``, ``y = -(v - v0)``. A segment is ``[x1, y1, x2, y2]``; a point is
homogeneous ``p = (x, y, 1)``; a vanishing point is a unit-norm homogeneous vector
``V = (x, y, w)`` (``w = 0``: the point at infinity of the image direction (x, y)). The
object direction of a vanishing point in the photo camera frame is ``(V_x, V_y, -c V_w)``
(the image vector ``(x, y, -c)`` times w).

The vanishing-point fit is the maximum-likelihood estimate for independent endpoint
errors of equal standard deviation sigma: it minimises the sum of the squared distances
of the endpoints from lines through the vanishing point (one line per segment), by
Gauss-Newton from the linear homogeneous estimate. The unknowns are V (two parameters on
the unit sphere) and one offset per line; the observations are the 2N endpoint distances,
so the redundancy is N - 2 and ``sum(d^2) / sigma^2`` is chi-square with N - 2 degrees of
freedom when the segments are parallel in object space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.rotation import skew
from photogeom.core.statistics import chi2_sf
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._camera_vanishing import (
    _cross3,
    _gauss_newton,
    _linear_vanishing_point,
    direction_of_vanishing_point,
    focal_length_from_vanishing_points,
    rotation_from_vanishing_points,
)

__all__ = [
    "VanishingPoint",
    "check_segments",
    "corner_points",
    "corners_from_sides",
    "direction_of_vanishing_point",
    "fit_vanishing_point",
    "focal_length_from_vanishing_points",
    "linear_vanishing_point",
    "oriented_like",
    "rotation_from_vanishing_points",
    "segment_lines",
    "segments_to_photo",
    "vanishing_point_to_pixel",
]


# --------------------------------------------------------------------------------------
# segments
# --------------------------------------------------------------------------------------
def check_segments(segments: ArrayLike, name: str, *, minimum: int = 1) -> FloatArray:
    """Segments ``[x1, y1, x2, y2]`` (..., N, 4) as float64, finite and of non-zero length.

    Parameters
    ----------
    segments : array-like, shape (..., N, 4)
    name : str
        The field, named in the message with the segment's index (``sides[2]``,
        ``lines.direction_1[4]``).
    minimum : int
        The fewest segments accepted.

    Raises
    ------
    InputError
        One sentence naming the field and the bad segment.

    Examples
    --------
    >>> from photogeom.parallelogram._lines import check_segments
    >>> check_segments([[0, 0, 10, 0], [0, 5, 10, 5]], "lines.direction_1").shape
    (2, 4)
    >>> check_segments([[0, 0, 10, 0], [3, 3, 3, 3]], "lines.direction_1")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: lines.direction_1[1]: the segment has zero length (both endpoints are (3, 3))
    """  # noqa: E501
    s = as_array(segments, name, (None, 4), finite=False)
    if s.shape[-2] < minimum:
        raise InputError(
            f"{name}: at least {minimum} segment{'s' if minimum > 1 else ''} "
            f"[u1, v1, u2, v2] needed, got {s.shape[-2]}"
        )
    bad = ~np.isfinite(s).all(axis=-1)
    if bad.any():
        k = _index_text(np.argwhere(bad)[0])
        raise InputError(f"{name}[{k}]: contains NaN or inf")
    length = np.hypot(s[..., 2] - s[..., 0], s[..., 3] - s[..., 1])
    scale = np.maximum(np.abs(s).max(axis=-1), 1.0)
    short = length <= 1e-12 * scale
    if short.any():
        idx = np.argwhere(short)[0]
        x, y = s[tuple(idx)][:2]
        raise InputError(
            f"{name}[{_index_text(idx)}]: the segment has zero length "
            f"(both endpoints are ({x:g}, {y:g}))"
        )
    return s


def _index_text(idx: ArrayLike) -> str:
    """``2`` for a segment index, ``3, 2`` for problem 3's segment 2 in a batch."""
    return ", ".join(str(int(i)) for i in np.atleast_1d(idx))


def segments_to_photo(
    segments: ArrayLike, frame: str, principal_point: ArrayLike | None, name: str
) -> FloatArray:
    """Segments (..., N, 4) from the pixel frame (u right, v down) to the photo frame.

    ``x = u - u0``, ``y = -(v - v0)`` for both endpoints; with frame "photo" the segments
    are returned as they are (less an optional principal point offset).

    Examples
    --------
    >>> from photogeom.parallelogram._lines import segments_to_photo
    >>> segments_to_photo([[0, 0, 640, 480]], "pixel", [320, 240], "sides")
    array([[-320.,  240.,  320., -240.]])
    """
    s = check_segments(segments, name)
    if frame not in ("pixel", "photo"):
        raise InputError(f"frame: unknown value {frame!r}; valid choices are pixel, photo")
    if principal_point is None:
        if frame == "pixel":
            raise InputError('principal_point: required with frame "pixel" (u0, v0 in pixels)')
        return s
    pp = as_array(principal_point, "principal_point", (2,))
    u0, v0 = pp[..., None, 0], pp[..., None, 1]
    if frame == "photo":
        return s - np.stack([u0, v0, u0, v0], axis=-1)
    return np.stack([s[..., 0] - u0, v0 - s[..., 1], s[..., 2] - u0, v0 - s[..., 3]], axis=-1)


def segment_lines(segments: ArrayLike, sigma: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Homogeneous lines ``l = p1 x p2`` of segments and their covariances.

    Parameters
    ----------
    segments : array-like, shape (..., 4)
        ``[x1, y1, x2, y2]``, photo frame.
    sigma : float
        Standard deviation of each endpoint coordinate (independent).

    Returns
    -------
    lines : ndarray, shape (..., 3)
        ``(y1 - y2, x2 - x1, x1 y2 - x2 y1)``: ``l . (x, y, 1) = 0`` on the line, and
        ``l . p / hypot(l0, l1)`` is the signed distance of p from it.
    covariance : ndarray, shape (..., 3, 3)
        ``sigma^2 J J^T`` with ``J = dl / d(x1, y1, x2, y2)`` (exact: l is bilinear).

    Examples
    --------
    >>> from photogeom.parallelogram._lines import segment_lines
    >>> l, cov = segment_lines([0.0, 1.0, 2.0, 1.0], sigma=0.5)  # the line y = 1
    >>> l, float(cov[0, 0])  # d l0 / d(y1, y2) = (1, -1): 0.25 * 2
    (array([ 0.,  2., -2.]), 0.5)
    """
    s = as_array(segments, "segments", (4,))
    x1, y1, x2, y2 = (s[..., i] for i in range(4))
    lines = np.stack([y1 - y2, x2 - x1, x1 * y2 - x2 * y1], axis=-1)
    J = _line_jacobian(s)
    return lines, float(sigma) ** 2 * J @ np.swapaxes(J, -1, -2)


def _line_jacobian(s: FloatArray) -> FloatArray:
    """``dl / d(x1, y1, x2, y2)`` (..., 3, 4) of ``l = p1 x p2`` for segments (..., 4)."""
    x1, y1, x2, y2 = (s[..., i] for i in range(4))
    one, zero = np.ones_like(x1), np.zeros_like(x1)
    return np.stack(
        [
            np.stack([zero, one, zero, -one], axis=-1),
            np.stack([-one, zero, one, zero], axis=-1),
            np.stack([y2, -x2, -y1, x1], axis=-1),
        ],
        axis=-2,
    )


# --------------------------------------------------------------------------------------
# corners from the sides
# --------------------------------------------------------------------------------------
def corners_from_sides(sides: ArrayLike, sigma: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """The corners P1..P4 as intersections of the four sides, with their covariance.

    ``P1 = side P4P1 x side P1P2``, ``P2 = P1P2 x P2P3``, ``P3 = P2P3 x P3P4``,
    ``P4 = P3P4 x P4P1`` (homogeneous lines, section 2 of van den Heuvel 1997).

    Parameters
    ----------
    sides : array-like, shape (..., 4, 4)
        Segments on P1P2, P2P3, P3P4, P4P1 (any stretch of each side), photo frame.
    sigma : float
        Standard deviation of each endpoint coordinate.

    Returns
    -------
    corners : ndarray, shape (..., 4, 2)
    covariance : ndarray, shape (..., 8, 8)
        Of ``(x1, y1, ..., x4, y4)``, first order (neighbouring corners share a side, so
        they are correlated).

    Raises
    ------
    DegenerateConfigurationError
        When two neighbouring sides are parallel in the image (their corner is at
        infinity).

    Examples
    --------
    >>> from photogeom.parallelogram._lines import corners_from_sides
    >>> sides = [[1, 0, 3, 0], [4, 1, 4, 2], [3, 3, 2, 3], [0, 2, 0, 1]]  # a 4 x 3 box
    >>> corners, cov = corners_from_sides(sides, sigma=0.1)
    >>> corners + 0.0
    array([[0., 0.],
           [4., 0.],
           [4., 3.],
           [0., 3.]])
    >>> cov.shape
    (8, 8)
    """
    s = as_array(sides, "sides", (4, 4))
    sig = float(as_positive(sigma, "sigma"))
    lines, _ = segment_lines(s)
    J_line = _line_jacobian(s)  # (..., 4 sides, 3, 4 endpoint coordinates)
    lead = s.shape[:-2]
    corners = np.empty((*lead, 4, 2))
    J = np.zeros((*lead, 8, 16))
    for i in range(4):
        a, b = (i + 3) % 4, i  # corner P_{i+1} = side before it x side after it
        P = _cross3(lines[..., a, :], lines[..., b, :])
        w = P[..., 2]
        scale = np.linalg.norm(P[..., :2], axis=-1)
        if np.any(~(np.abs(w) > 1e-12 * scale)):
            raise DegenerateConfigurationError(
                f"sides: sides {a + 1} and {b + 1} are parallel in the image, so corner "
                f"P{i + 1} (their intersection) is at infinity"
            )
        corners[..., i, :] = P[..., :2] / w[..., None]
        dE = np.zeros((*lead, 2, 3))  # d(x, y) / dP
        dE[..., 0, 0] = dE[..., 1, 1] = 1.0 / w
        dE[..., :, 2] = -corners[..., i, :] / w[..., None]
        dPa = -skew(lines[..., b, :])  # d(la x lb)/dla = -[lb]x
        dPb = skew(lines[..., a, :])
        J[..., 2 * i : 2 * i + 2, 4 * a : 4 * a + 4] = dE @ dPa @ J_line[..., a, :, :]
        J[..., 2 * i : 2 * i + 2, 4 * b : 4 * b + 4] = dE @ dPb @ J_line[..., b, :, :]
    return corners, sig**2 * J @ np.swapaxes(J, -1, -2)


def corner_points(sides: FloatArray) -> FloatArray:
    """The corners (4, 2) of :func:`corners_from_sides` without their covariance, for
    checked sides (4, 4): the same products written by components (start values call it
    on every solve); the same refusal of parallel neighbouring sides.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._lines import corner_points
    >>> corner_points(np.array([[1, 0, 3, 0], [4, 1, 4, 2], [3, 3, 2, 3], [0, 2, 0, 1.0]])) + 0.0
    array([[0., 0.],
           [4., 0.],
           [4., 3.],
           [0., 3.]])
    """
    x1, y1, x2, y2 = sides[:, 0], sides[:, 1], sides[:, 2], sides[:, 3]
    lines = np.empty((4, 3))  # l = p1 x p2 = (y1 - y2, x2 - x1, x1 y2 - x2 y1)
    lines[:, 0], lines[:, 1], lines[:, 2] = y1 - y2, x2 - x1, x1 * y2 - x2 * y1
    P = _cross3(lines[[3, 0, 1, 2]], lines)  # corner P_{i+1} = side before it x side after
    w = P[:, 2]
    scale = np.hypot(P[:, 0], P[:, 1])
    for i in np.flatnonzero(~(np.abs(w) > 1e-12 * scale))[:1]:
        raise DegenerateConfigurationError(
            f"sides: sides {(i + 3) % 4 + 1} and {i + 1} are parallel in the image, so "
            f"corner P{i + 1} (their intersection) is at infinity"
        )
    return P[:, :2] / w[:, None]


# The focal length and rotation from two vanishing points are in _camera_vanishing
# (re-exported here): direction_of_vanishing_point, focal_length_from_vanishing_points,
# rotation_from_vanishing_points.


# --------------------------------------------------------------------------------------
# vanishing points
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VanishingPoint:
    """A vanishing point fitted to N >= 2 segments (:func:`fit_vanishing_point`).

    Attributes
    ----------
    point : ndarray, shape (3,)
        Unit-norm homogeneous ``(x, y, w)`` in the photo frame, ``w >= 0``.
    covariance : ndarray, shape (3, 3)
        Of ``point`` (rank 2: in the tangent plane of the unit sphere), from the stated
        sigma of the endpoints.
    residuals : ndarray, shape (N, 2)
        Signed distances of the two endpoints of each segment from its fitted line through
        the vanishing point (image units, pixels in the pixel frame).
    chi2 : float
        ``sum(residuals^2) / sigma^2``.
    dof : int
        N - 2 (0: no test).
    p_value : float or None
        ``P(chi2(dof) >= chi2)``; None when dof is 0.
    iterations : int
        Gauss-Newton iterations.
    """

    point: FloatArray
    covariance: FloatArray
    residuals: FloatArray
    chi2: float
    dof: int
    p_value: float | None
    iterations: int

    @property
    def sigma0(self) -> float | None:
        """The a-posteriori factor ``sqrt(chi2 / dof)`` (None when dof is 0)."""
        return math.sqrt(self.chi2 / self.dof) if self.dof else None


def _conditioning(points: FloatArray) -> FloatArray:
    """Hartley's normalising similarity T (3, 3): centroid to 0, rms distance sqrt(2)."""
    m = points.mean(axis=0)
    rms = math.sqrt(float(np.mean(np.sum((points - m) ** 2, axis=-1))))
    s = math.sqrt(2.0) / rms
    return np.array([[s, 0.0, -s * m[0]], [0.0, s, -s * m[1]], [0.0, 0.0, 1.0]])


def linear_vanishing_point(segments: ArrayLike, name: str = "segments") -> FloatArray:
    """The linear estimate of the vanishing point of two or more segments: the unit V
    minimising ``sum (l_k . V)^2`` over their normalised lines, in Hartley-normalised
    coordinates (the start of :func:`fit_vanishing_point`, for callers that adjust V
    themselves, as orient_camera does with its axes), ``w >= 0``.

    Examples
    --------
    >>> from photogeom.parallelogram._lines import linear_vanishing_point
    >>> V = linear_vanishing_point([[0, 0, 50, 10], [0, 40, 50, 30], [0, -30, 50, -5]])
    >>> (V[:2] / V[2]).round(9)  # the three lines meet at (100, 20)
    array([100.,  20.])
    """
    s = check_segments(segments, name, minimum=2)
    ends = s.reshape(-1, 2, 2)
    T = _conditioning(ends.reshape(-1, 2))
    V = np.linalg.solve(T, _linear_vanishing_point(ends * T[0, 0] + T[:2, 2]))
    V = V / np.linalg.norm(V)
    flip = V[2] < 0 or (V[2] == 0 and V[np.argmax(np.abs(V))] < 0)
    return np.asarray(-V if flip else V, dtype=np.float64)


def fit_vanishing_point(
    segments: ArrayLike, sigma: float = 1.0, *, name: str = "segments"
) -> VanishingPoint:
    """The vanishing point of two or more image segments of parallel object lines.

    Maximum likelihood for independent endpoint errors of standard deviation ``sigma``:
    the point V and one line through V per segment minimising the sum of the squared
    endpoint distances from the lines. Gauss-Newton from the linear estimate (the unit V
    minimising ``sum (l_k . V)^2``), in Hartley-normalised coordinates, with V on the unit
    sphere, so that a vanishing point at infinity (parallel image lines) is an ordinary
    point ``w = 0``. With two segments the fit is their intersection (redundancy 0).

    Parameters
    ----------
    segments : array-like, shape (N, 4)
        ``[x1, y1, x2, y2]``, photo frame (:func:`segments_to_photo`), N >= 2.
    sigma : float
        Standard deviation of each endpoint coordinate (image units).
    name : str
        The field named in messages (``lines.direction_1``).

    Returns
    -------
    VanishingPoint

    Raises
    ------
    InputError
        Fewer than two segments, or a bad segment.
    DegenerateConfigurationError
        All segments on one image line.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._lines import fit_vanishing_point
    >>> segs = [[0, 0, 50, 10], [0, 40, 50, 30], [0, -30, 50, -5]]  # meet at (100, 20)
    >>> vp = fit_vanishing_point(segs, sigma=0.5)
    >>> (vp.point[:2] / vp.point[2]).round(9), vp.dof, vp.residuals.shape
    (array([100.,  20.]), 1, (3, 2))
    >>> vp = fit_vanishing_point([[0, 0, 10, 0], [0, 5, 10, 5]])  # parallel in the image
    >>> vp.point.round(12) + 0.0
    array([1., 0., 0.])
    """
    s = check_segments(segments, name, minimum=2)
    if s.ndim != 2:
        raise InputError(f"{name}: expected an array of shape (N, 4), got shape {s.shape}")
    sig = float(as_positive(sigma, "sigma"))
    ends = s.reshape(-1, 2, 2)
    T = _conditioning(ends.reshape(-1, 2))
    scale = T[0, 0]
    ends_c = ends * scale + T[:2, 2]
    with np.errstate(all="ignore"):
        try:
            Vc, Qc, r, _, iterations = _gauss_newton(ends_c, name)
        except np.linalg.LinAlgError:
            Vc = Qc = r = np.array([np.nan])
            iterations = 0
    if not (np.isfinite(Vc).all() and np.isfinite(Qc).all() and np.isfinite(r).all()):
        raise DegenerateConfigurationError(
            f"{name}: the vanishing point fit failed: the segments are far from meeting in "
            "one point (look for a segment of another direction)"
        )
    # back to the photo frame: V = T^-1 Vc, normalised (first-order covariance)
    Ti = np.linalg.inv(T)
    V = Ti @ Vc
    norm = float(np.linalg.norm(V))
    V = V / norm
    J = (np.eye(3) - np.outer(V, V)) @ Ti / norm
    cov = (scale * sig) ** 2 * J @ Qc @ J.T
    if V[2] < 0 or (V[2] == 0 and V[np.argmax(np.abs(V))] < 0):
        V = -V
    residuals = r / scale
    chi2 = float(np.sum(residuals**2) / sig**2)
    dof = len(s) - 2
    p = float(chi2_sf(chi2, dof)) if dof > 0 else None
    return VanishingPoint(V, 0.5 * (cov + cov.T), residuals, chi2, dof, p, iterations)


def vanishing_point_to_pixel(
    point: ArrayLike, covariance: ArrayLike, principal_point: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """A vanishing point and its covariance from the photo frame to the pixel frame.

    ``(u w, v w, w) = H (x, y, w)`` with ``H = [[1, 0, u0], [0, -1, v0], [0, 0, 1]]``
    (``u = x + u0``, ``v = v0 - y``), normalised to unit norm with ``w >= 0``; the
    covariance by the first-order propagation ``J C J^T``,
    ``J = (I - n n^T) H / |H V|``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._lines import vanishing_point_to_pixel
    >>> V = np.array([100.0, 20.0, 1.0]) / np.linalg.norm([100.0, 20.0, 1.0])
    >>> n, cov = vanishing_point_to_pixel(V, np.zeros((3, 3)), [320.0, 240.0])
    >>> (n[:2] / n[2]).round(9)
    array([420., 220.])
    """
    V = as_array(point, "point", (3,))
    C = as_array(covariance, "covariance", (3, 3))
    u0, v0 = as_array(principal_point, "principal_point", (2,))
    H = np.array([[1.0, 0.0, u0], [0.0, -1.0, v0], [0.0, 0.0, 1.0]])
    HV = H @ V
    norm = float(np.linalg.norm(HV))
    n = HV / norm
    J = (np.eye(3) - np.outer(n, n)) @ H / norm
    if n[2] < 0:
        n, J = -n, -J
    return n, J @ C @ J.T


def oriented_like(point: ArrayLike, segment: ArrayLike) -> FloatArray:
    """``point`` or ``-point``: the sign for which the object direction
    ``(V_x, V_y, -c V_w)`` runs from the segment's first endpoint to its second.

    In the image, a point moving along the object direction moves towards
    ``V_xy - p V_w`` (for any c > 0 and a point p in front of the camera), so the sign
    is that of ``(V_xy - p1 V_w) . (p2 - p1)``.

    Examples
    --------
    >>> from photogeom.parallelogram._lines import oriented_like
    >>> oriented_like([1.0, 0.0, 0.0], [5.0, 0.0, 0.0, 0.0])  # the segment runs to -x
    array([-1., -0., -0.])
    """
    V = as_array(point, "point", (3,))
    s = as_array(segment, "segment", (4,))
    towards = V[:2] - s[:2] * V[2]
    return V if float(towards @ (s[2:] - s[:2])) >= 0 else -V
