"""The frame camera: interior and exterior orientation, projection by the collinearity
equations, back-projection, pixel / photo / OpenCV frame conversions, and clipping at the
critical plane.

Conventions (docs/conventions.md): object space X, Y, Z right-handed with Z up; photo frame
with origin at the principal point, x right, y up; the image vector of a point is
``(x - x_h, y - y_h, -c)``; ``X - X0 = lambda * R @ (x - x_h, y - y_h, -c)``. Everything is
batched: camera parameters broadcast against points of shape (..., N, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.rotation import check_rotation_matrix, matrix_from_opk, matrix_from_rotvec
from photogeom.core.rotation import rotvec_from_matrix as _rotvec_from_matrix
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import InputError

__all__ = [
    "OPENCV_FLIP",
    "FrameCamera",
    "clip_segments_to_front",
    "exterior_from_opencv",
    "opencv_from_exterior",
    "photo_to_pixel",
    "pixel_to_photo",
    "project_in_front",
    "project_polylines",
]


#: ``D = diag(1, -1, -1)``: OpenCV's camera frame is ``D @`` the photo camera frame.
OPENCV_FLIP = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class FrameCamera:
    """A frame (central-perspective) camera.

    Attributes
    ----------
    principal_distance : ndarray, shape (...)
        c, in the units of the photo coordinates (mm, or pixels).
    projection_centre : ndarray, shape (..., 3)
        X0 in object space (metres).
    rotation_matrix : ndarray, shape (..., 3, 3)
        R, rotating photo-frame vectors into object space.
    principal_point : ndarray, shape (..., 2)
        (x_h, y_h): the principal point in the photo frame (usually 0, 0).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> cam = FrameCamera(0.1, [0.0, 0.0, 1000.0], np.eye(3))  # nadir, 1000 m above ground
    >>> cam.project([[100.0, 50.0, 0.0]])  # photo coordinates, metres (scale 1:10000)
    array([[0.01 , 0.005]])
    >>> cam.back_project_to_height([[0.01, 0.005]], 0.0).round(9)
    array([[100.,  50.,   0.]])
    >>> cam.depth([[0.0, 0.0, 0.0]])
    array([1000.])
    """

    principal_distance: FloatArray
    projection_centre: FloatArray
    rotation_matrix: FloatArray
    principal_point: FloatArray

    def __init__(
        self,
        principal_distance: ArrayLike,
        projection_centre: ArrayLike,
        rotation_matrix: ArrayLike,
        principal_point: ArrayLike = (0.0, 0.0),
    ) -> None:
        object.__setattr__(
            self, "principal_distance", as_positive(principal_distance, "principal_distance")
        )
        object.__setattr__(
            self, "projection_centre", as_array(projection_centre, "projection_centre", (3,))
        )
        object.__setattr__(
            self, "rotation_matrix", check_rotation_matrix(rotation_matrix, "rotation_matrix")
        )
        object.__setattr__(
            self, "principal_point", as_array(principal_point, "principal_point", (2,))
        )

    @classmethod
    def from_opk(
        cls,
        principal_distance: ArrayLike,
        projection_centre: ArrayLike,
        omega_phi_kappa: ArrayLike,
        principal_point: ArrayLike = (0.0, 0.0),
    ) -> FrameCamera:
        """Build a camera from omega, phi, kappa in radians (shape (..., 3))."""
        return cls(
            principal_distance, projection_centre, matrix_from_opk(omega_phi_kappa), principal_point
        )

    # --- object space <-> camera frame -------------------------------------------------
    def to_camera_frame(self, points: ArrayLike) -> FloatArray:
        """Photo-camera-frame coordinates ``R^T (X - X0)`` of points (..., N, 3).

        Points in front of the camera have a negative third coordinate.
        """
        X = as_array(points, "points", (None, 3), finite=False)
        d = X - self.projection_centre[..., None, :]
        return np.einsum("...ji,...nj->...ni", self.rotation_matrix, d)

    def depth(self, points: ArrayLike) -> FloatArray:
        """Distance in front of the camera along its axis, ``-r3 . (X - X0)``, shape (..., N)."""
        return -self.to_camera_frame(points)[..., 2]

    # --- projection --------------------------------------------------------------------
    def project(self, points: ArrayLike) -> FloatArray:
        """Collinearity equations: photo coordinates (..., N, 2) of object points (..., N, 3).

        ``x = x_h - c (r1 . (X - X0)) / (r3 . (X - X0))``, ``y`` likewise with ``r2``.
        Points on the critical plane give NaN; points behind the camera are projected as
        the mathematics says (use :func:`clip_segments_to_front` for drawing lines).
        """
        p = self.to_camera_frame(points)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(z == 0.0, np.nan, -self.principal_distance[..., None] / z)
        return self.principal_point[..., None, :] + p[..., :2] * scale[..., None]

    def ray_directions(self, photo_points: ArrayLike) -> FloatArray:
        """Object-space directions ``R (x - x_h, y - y_h, -c)`` (..., N, 3) of image points."""
        xy = as_array(photo_points, "photo_points", (None, 2))
        v = np.concatenate(
            [
                xy - self.principal_point[..., None, :],
                np.broadcast_to(-self.principal_distance[..., None, None], (*xy.shape[:-1], 1)),
            ],
            axis=-1,
        )
        return np.einsum("...ij,...nj->...ni", self.rotation_matrix, v)

    def photo_to_object(self, photo_points: ArrayLike, scale: ArrayLike = 1.0) -> FloatArray:
        """Points ``X0 + scale * R (x - x_h, y - y_h, -c)``: the image plane placed in object
        space, on the object's side of X0 (the positive), at distance ``scale * c``.
        """
        s = as_array(scale, "scale")
        return self.projection_centre[..., None, :] + s[..., None, None] * self.ray_directions(
            photo_points
        )

    def back_project_to_height(self, photo_points: ArrayLike, height: ArrayLike) -> FloatArray:
        """Intersect the rays of image points (..., N, 2) with the plane Z = height.

        Raises
        ------
        InputError
            If a ray is parallel to the plane.
        """
        d = self.ray_directions(photo_points)
        Z = as_array(height, "height")
        dz = d[..., 2]
        if np.any(np.abs(dz) < 1e-15):
            raise InputError("photo_points: a ray is parallel to the plane Z = height")
        t = (Z[..., None] - self.projection_centre[..., None, 2]) / dz
        return self.projection_centre[..., None, :] + t[..., None] * d

    # --- OpenCV ------------------------------------------------------------------------
    def opencv_camera_matrix(self) -> FloatArray:
        """K (..., 3, 3) for OpenCV when the photo frame is in pixels with origin at the
        image's pixel (0, 0) flipped (see :func:`pixel_to_photo`): here the photo origin is
        taken as OpenCV's (0, 0), so K holds ``(c, c, x_h, -y_h)``.
        """
        c = self.principal_distance
        K = np.zeros((*c.shape, 3, 3))
        K[..., 0, 0] = c
        K[..., 1, 1] = c
        K[..., 0, 2] = self.principal_point[..., 0]
        K[..., 1, 2] = -self.principal_point[..., 1]
        K[..., 2, 2] = 1.0
        return K

    def opencv_pose(self) -> tuple[FloatArray, FloatArray]:
        """(rvec, tvec), each (..., 3), of this camera's pose in OpenCV's convention."""
        return opencv_from_exterior(self.rotation_matrix, self.projection_centre)


def opencv_from_exterior(
    rotation: ArrayLike, projection_centre: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """``R_cv = D R^T``, ``t_cv = -D R^T X0``; returns (rvec, tvec), each (..., 3).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.camera import opencv_from_exterior
    >>> rvec, tvec = opencv_from_exterior(np.eye(3), [0.0, 0.0, 10.0])
    >>> rvec.round(12) + 0.0, tvec.round(12) + 0.0  # 180 degrees about x: OpenCV looks along +z
    (array([3.14159265, 0.        , 0.        ]), array([ 0.,  0., 10.]))
    """
    R = check_rotation_matrix(rotation, "rotation")
    X0 = as_array(projection_centre, "projection_centre", (3,))
    R_cv = OPENCV_FLIP @ np.swapaxes(R, -1, -2)
    t_cv = -np.einsum("...ij,...j->...i", R_cv, X0)
    return _rotvec_from_matrix(R_cv), t_cv


def exterior_from_opencv(rvec: ArrayLike, tvec: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`opencv_from_exterior`: ``R = R_cv^T D``, ``X0 = -R_cv^T t_cv``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.camera import exterior_from_opencv
    >>> R, X0 = exterior_from_opencv([np.pi, 0.0, 0.0], [0.0, 0.0, 10.0])
    >>> R.round(12) + 0.0, X0.round(12) + 0.0
    (array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]]), array([ 0.,  0., 10.]))
    """
    R_cv = matrix_from_rotvec(as_array(rvec, "rvec", (3,)))
    t = as_array(tvec, "tvec", (3,))
    R_cvT = np.swapaxes(R_cv, -1, -2)
    return R_cvT @ OPENCV_FLIP, -np.einsum("...ij,...j->...i", R_cvT, t)


def pixel_to_photo(
    pixels: ArrayLike, principal_point_px: ArrayLike, pixel_size: float = 1.0
) -> FloatArray:
    """Pixel (u right, v down, origin at the top-left pixel's centre) to photo coordinates:
    ``x = (u - u0) * size``, ``y = -(v - v0) * size``; shapes (..., 2).

    Examples
    --------
    >>> from photogeom.core.camera import pixel_to_photo
    >>> pixel_to_photo([[0.0, 0.0], [640.0, 480.0]], [320.0, 240.0], pixel_size=0.005)
    array([[-1.6,  1.2],
           [ 1.6, -1.2]])
    """
    uv = as_array(pixels, "pixels", (2,))
    uv0 = as_array(principal_point_px, "principal_point", (2,))
    size = float(as_positive(pixel_size, "pixel_size"))
    return np.stack([uv[..., 0] - uv0[..., 0], -(uv[..., 1] - uv0[..., 1])], axis=-1) * size


def photo_to_pixel(
    photo: ArrayLike, principal_point_px: ArrayLike, pixel_size: float = 1.0
) -> FloatArray:
    """Inverse of :func:`pixel_to_photo`.

    Examples
    --------
    >>> from photogeom.core.camera import photo_to_pixel
    >>> photo_to_pixel([[-1.6, 1.2]], [320.0, 240.0], pixel_size=0.005)
    array([[0., 0.]])
    """
    xy = as_array(photo, "photo", (2,), finite=False)
    uv0 = as_array(principal_point_px, "principal_point", (2,))
    size = float(as_positive(pixel_size, "pixel_size"))
    return np.stack([uv0[..., 0] + xy[..., 0] / size, uv0[..., 1] - xy[..., 1] / size], axis=-1)


def clip_segments_to_front(
    camera: FrameCamera, start: ArrayLike, end: ArrayLike, near: float | None = None
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Clip object-space segments at the critical plane.

    The critical plane passes through the projection centre parallel to the image plane;
    points on it are imaged at infinity, so a segment crossing it would be drawn as a false
    long line. Each segment is cut to the part with depth >= ``near`` in front of the camera.

    Parameters
    ----------
    camera : FrameCamera
        A single camera (no batch dimensions).
    start, end : array-like, shape (N, 3)
        Segment end points.
    near : float, optional
        Minimal depth kept; default 1e-6 times the largest distance to the camera.

    Returns
    -------
    start, end : ndarray, shape (N, 3)
        Clipped end points (unchanged where the segment is wholly in front).
    visible : ndarray of bool, shape (N,)
        False where the segment lies wholly behind ``near``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> from photogeom.core.camera import clip_segments_to_front
    >>> cam = FrameCamera(1.0, [0.0, 0.0, 0.0], np.eye(3))  # looks along -Z
    >>> a, b = [[0.0, 0.0, -2.0]], [[0.0, 0.0, 2.0]]  # from 2 m in front to 2 m behind
    >>> start, end, visible = clip_segments_to_front(cam, a, b, near=0.5)
    >>> end, visible  # cut at depth 0.5
    (array([[ 0. ,  0. , -0.5]]), array([ True]))
    """
    A = as_array(start, "start", (None, 3))
    B = as_array(end, "end", (None, 3))
    if A.shape != B.shape:
        raise InputError(f"start and end: shapes differ, {A.shape} and {B.shape}")
    dA, dB = camera.depth(A), camera.depth(B)
    if near is None:
        span = np.abs(np.concatenate([A, B]) - camera.projection_centre).max(initial=1.0)
        near = 1e-6 * float(span)
    fa, fb = dA >= near, dB >= near
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (near - dA) / (dB - dA)
        cut = A + t[:, None] * (B - A)
    A2 = np.where((~fa & fb)[:, None], cut, A)
    B2 = np.where((fa & ~fb)[:, None], cut, B)
    return A2, B2, fa | fb


def _camera_frame(camera: FrameCamera, P: FloatArray) -> FloatArray:
    """Object points (N, 3) in the camera frame of a single camera, R^T (X - X0).

    Written as P R - X0 R column by column: long 1-D loops instead of broadcasting over a
    trailing 3, twice as fast; the difference is rounding at 1e-16 of the coordinates.
    """
    p = P @ camera.rotation_matrix
    shift = camera.projection_centre @ camera.rotation_matrix
    for j in range(3):
        p[:, j] -= shift[j]
    return p


def _image_of_camera_frame(camera: FrameCamera, p: FloatArray) -> FloatArray:
    """Collinearity for camera-frame points p (N, 3) of a single camera (NaN rows stay NaN)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = -float(camera.principal_distance) / p[:, 2]
    x0, y0 = (float(v) for v in camera.principal_point)
    out = np.empty((p.shape[0], 2))
    # column by column: long 1-D loops, about 3 times faster than broadcasting (N, 2)
    np.multiply(p[:, 0], scale, out=out[:, 0])
    np.multiply(p[:, 1], scale, out=out[:, 1])
    out[:, 0] += x0
    out[:, 1] += y0
    return out


def project_polylines(
    camera: FrameCamera,
    polylines: ArrayLike,
    *,
    clip: bool = True,
    near: float | None = None,
) -> FloatArray:
    """Project object-space polylines into photo coordinates, clipped at the critical plane.

    This is the one projection routine of the lab: the view camera's overview and every
    frame camera's image are drawn with it.

    Parameters
    ----------
    camera : FrameCamera
        A single camera (no batch dimensions).
    polylines : array-like, shape (N, 3)
        Object points in metres; a row of NaN separates the parts of the polyline.
    clip : bool
        True (default): a segment that crosses the critical plane (depth ``near``) is cut
        to its part in front of the camera with :func:`clip_segments_to_front`, and parts
        wholly behind it are dropped, so no false long lines appear. False: every point is
        projected as the collinearity equations say, points behind the camera included (a
        teaching toggle that shows the false long lines).
    near : float, optional
        Minimal depth kept when clipping, in metres; default 1e-6 times the largest
        absolute depth of a point (at least 1e-6 m).

    Returns
    -------
    ndarray, shape (M, 2)
        Photo coordinates (units of the principal distance), NaN rows as breaks. Without
        clipping, or when every point lies in front of the camera, M = N and row i is the
        image of point i (one projection, no per-segment work). Otherwise clipped parts
        end at the cut points, runs of NaN rows are merged into one and leading or
        trailing breaks dropped (one NaN row if nothing is in front).

    Raises
    ------
    InputError
        If ``polylines`` is not of shape (N, 3), holds inf, or the camera is batched.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> from photogeom.core.camera import project_polylines
    >>> cam = FrameCamera(1.0, [0.0, 0.0, 0.0], np.eye(3))  # looks along -Z
    >>> nan = [np.nan] * 3
    >>> line = [[1.0, 0.0, -1.0], [1.0, 0.0, -2.0], nan, [0.0, 1.0, -1.0], [0.0, 1.0, 1.0]]
    >>> project_polylines(cam, line, near=0.5)  # the second part is cut at depth 0.5
    array([[1. , 0. ],
           [0.5, 0. ],
           [nan, nan],
           [0. , 1. ],
           [0. , 2. ]])
    >>> project_polylines(cam, line, clip=False)[-1]  # the point behind is mirrored
    array([ 0., -1.])
    """
    P = _check_polylines(camera, polylines)
    if P.shape[0] == 0 or not clip:
        return camera.project(P)
    p, finite, front, near = _in_front(camera, P, near)
    if np.all(front | ~finite):
        return _image_of_camera_frame(camera, p)  # fast path: nothing to clip
    kept = _clipped_polylines(camera, P, finite, front, near)
    solid = np.flatnonzero(~np.isnan(kept[:, 0]))
    if solid.size == 0:
        return np.full((1, 2), np.nan)
    return camera.project(kept[solid[0] : solid[-1] + 1])  # no leading / trailing breaks


def project_in_front(
    camera: FrameCamera, points: ArrayLike, *, near: float | None = None
) -> FloatArray | None:
    """Photo coordinates of points (N, 3) if none needs clipping, else None.

    :func:`project_polylines` with ``clip=True`` when every finite point lies at depth
    ``near`` or more in front of the camera (its fast path, the same ``near``), so that
    many polylines that share a camera can be projected in one call: row i of the result
    is the image of point i, NaN rows stay NaN. None when a point lies behind ``near``:
    then each polyline must be clipped on its own.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> from photogeom.core.camera import project_in_front
    >>> cam = FrameCamera(1.0, [0.0, 0.0, 0.0], np.eye(3))  # looks along -Z
    >>> project_in_front(cam, [[1.0, 0.0, -1.0], [np.nan] * 3, [0.0, 1.0, -2.0]])
    array([[1. , 0. ],
           [nan, nan],
           [0. , 0.5]])
    >>> project_in_front(cam, [[1.0, 0.0, -1.0], [0.0, 1.0, 1.0]]) is None  # one behind
    True
    """
    P = _check_polylines(camera, points)
    if P.shape[0] == 0:
        return camera.project(P)
    p, finite, front, _ = _in_front(camera, P, near)
    return _image_of_camera_frame(camera, p) if np.all(front | ~finite) else None


def _in_front(
    camera: FrameCamera, P: FloatArray, near: float | None
) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_], float]:
    """Camera-frame points of P (N, 3), which rows are finite, which lie at depth ``near``
    or more (default 1e-6 of the deepest, at least 1e-6), and that ``near``."""
    # per row, column by column (a reduction over a trailing 3 is 8 times slower)
    finite: NDArray[np.bool_] = np.isfinite(P[:, 0]) & np.isfinite(P[:, 1]) & np.isfinite(P[:, 2])
    p = _camera_frame(camera, P)
    depth = -p[:, 2]
    if near is None:
        deepest = np.abs(depth[finite]).max(initial=1.0)
        near = 1e-6 * float(deepest)
    elif not np.isfinite(near) or near <= 0.0:
        raise InputError(f"near: must be a positive depth in metres, got {near!r}")
    front: NDArray[np.bool_] = np.asarray(depth >= near)  # NaN rows compare False
    return p, finite, front, near


def _check_polylines(camera: FrameCamera, polylines: ArrayLike) -> FloatArray:
    """Polylines (N, 3) with NaN breaks and no inf, for a single camera; else InputError."""
    P = as_array(polylines, "polylines", (None, 3), finite=False)
    if P.ndim != 2:
        raise InputError(f"polylines: expected an array of shape (N, 3), got shape {P.shape}")
    if np.isinf(P).any():
        raise InputError("polylines: contains inf; use rows of NaN to separate parts")
    if camera.projection_centre.shape != (3,):
        raise InputError(
            "camera: expected a single camera, got projection centres of shape "
            f"{camera.projection_centre.shape}"
        )
    return P


def _clipped_polylines(
    camera: FrameCamera,
    P: FloatArray,
    finite: NDArray[np.bool_],
    front: NDArray[np.bool_],
    near: float,
) -> FloatArray:
    """The object points (M, 3) of the parts in front of ``near``, one NaN row per break."""
    # Segments join consecutive finite rows; those crossing the critical plane are cut.
    segment = finite[:-1] & finite[1:]
    leaving = segment & front[:-1] & ~front[1:]
    entering = segment & ~front[:-1] & front[1:]
    crossing = leaving | entering
    A2, B2, _ = clip_segments_to_front(camera, P[:-1][crossing], P[1:][crossing], near=near)
    cut = np.where(leaving[crossing][:, None], B2, A2)
    # Three output slots per row i: the point itself (NaN if behind), then, for segment
    # i -> i+1, (cut, break) when it leaves the front side or (break, cut) when it enters.
    n = P.shape[0]
    slots = np.full((n, 3, 3), np.nan)
    used = np.zeros((n, 3), dtype=bool)
    slots[:, 0] = np.where(front[:, None], P, np.nan)
    used[:, 0] = True
    rows = np.flatnonzero(crossing)
    slot_of_cut = np.where(leaving[rows], 1, 2)
    slots[rows, slot_of_cut] = cut
    used[rows, 1:] = True
    out = slots[used]
    gap = np.asarray(np.isnan(out[:, 0]), dtype=bool)
    keep = np.logical_not(gap)
    keep[1:] |= gap[1:] & ~gap[:-1]  # one NaN row per break
    return np.asarray(out[keep], dtype=np.float64)
