"""Stereo intersection of two bundles of rays: Grabmaier's simplified and strict methods.

Grabmaier (ITC), section "Restitution", restitutes each image point by projecting it
back with the (possibly erroneous) orientation, eq. (2)::

    (u_i, v_i, w_i) = R_i @ (x_i - x_h,i, y_i - y_h,i, -c_i)        i = 1, 2

and intersecting the two rays ``X = X0_i + t_i (u_i, v_i, w_i)`` in one of two ways:

* **simplified**, eq. (3): the intersection only in the (U, W) plane (object X, Z); each
  ray gives its own V (object Y) there, the mean is the point's V and the difference the
  y-parallax ``p_y = V_2 - V_1``. It suits the normal case of aerial photography (base along
  U, camera axes roughly vertical); it fails for horizontal camera axes looking along V and
  for a base in V direction (:func:`simplified_unsuitability` says why).
* **strict**, eq. (4): the common perpendicular of the two rays; its midpoint is the point,
  the perpendicular (from ray 1 to ray 2) the parallax vector.

Both are batched: ray arrays of shape (..., N, 3) broadcast against each other, and the
result carries a per-ray status (bit flags) instead of raising for single bad rays. The
paper's sign of the difference is lost in the transcription; here every parallax is ray 2
minus ray 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.core.validation import as_array, as_positive, check_choice
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "BEHIND_1",
    "BEHIND_2",
    "METHODS",
    "OK",
    "PARALLEL",
    "Intersection",
    "intersect_cameras",
    "intersect_simplified",
    "intersect_strict",
    "simplified_unsuitability",
]

Method = Literal["simplified", "strict"]
METHODS: tuple[str, ...] = ("simplified", "strict")

#: Status bits of an intersected ray pair (0 = a proper intersection).
OK = 0
#: The rays are nearly parallel (for the simplified method: in the (U, W) plane), so the
#: point is undetermined; its coordinates are NaN.
PARALLEL = 1
#: The intersection lies behind (or on the critical plane of) camera 1, i.e. ``t_1 <= 0``.
BEHIND_1 = 2
#: The intersection lies behind (or on the critical plane of) camera 2, i.e. ``t_2 <= 0``.
BEHIND_2 = 4

#: Default limit on the sine of the angle between the rays (about 0.06 mgon); below it the
#: pair is flagged PARALLEL.
PARALLEL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Intersection:
    """The result of intersecting ray pairs; every array has the batch shape (..., N).

    Attributes
    ----------
    points : ndarray, shape (..., N, 3)
        The restituted points, metres (NaN where ``status & PARALLEL``).
    parallax : ndarray, shape (..., N, 3)
        Parallax vector from ray 1 to ray 2, metres: the common perpendicular (strict) or
        ``(0, p_y, 0)`` (simplified).
    distance : ndarray, shape (..., N)
        Signed size of the parallax, metres: ``p_y = V_2 - V_1`` (simplified) or the length of
        the common perpendicular, signed by the sign of ``(d_1 x d_2) . parallax`` (strict).
    y_parallax : ndarray, shape (..., N)
        The V (object Y) component of ``parallax``, metres; equals ``p_y`` of eq. (3) for the
        simplified method.
    scale : ndarray, shape (..., N, 2)
        The ray parameters ``t_1, t_2`` of the two foot points (``X = X0 + t d``).
    status : ndarray of uint8, shape (..., N)
        Bit flags :data:`PARALLEL`, :data:`BEHIND_1`, :data:`BEHIND_2`; 0 where all is well.
    method : str
        "simplified" or "strict".

    Examples
    --------
    >>> from photogeom.core.intersection import OK, intersect_strict
    >>> res = intersect_strict([0, 0, 10], [1, 0, -1], [20, 0, 10], [-1, 0.1, -1])
    >>> res.points.round(6), round(float(res.distance), 6), bool(res.status == OK)
    (array([10.024876,  0.497512,  0.024876]), 0.997509, True)
    """

    points: FloatArray
    parallax: FloatArray
    distance: FloatArray
    y_parallax: FloatArray
    scale: FloatArray
    status: NDArray[np.uint8]
    method: str

    @property
    def ok(self) -> NDArray[np.bool_]:
        """True where the pair intersected properly (status 0), shape (..., N)."""
        return self.status == OK


def _rays(
    centre1: ArrayLike, direction1: ArrayLike, centre2: ArrayLike, direction2: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Validate the four ray arrays and broadcast them to one shape (..., N, 3)."""
    arrays = [
        as_array(a, name, (3,))
        for a, name in (
            (centre1, "centre1"),
            (direction1, "direction1"),
            (centre2, "centre2"),
            (direction2, "direction2"),
        )
    ]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise InputError(f"rays: shapes {shapes} do not broadcast against each other") from None
    for a, name in ((arrays[1], "direction1"), (arrays[3], "direction2")):
        if np.any(np.all(a == 0.0, axis=-1)):
            raise InputError(f"{name}: contains a zero vector, which is no ray direction")
    X1, d1, X2, d2 = (np.broadcast_to(a, shape) for a in arrays)
    return X1, d1, X2, d2


def _flat(a: FloatArray, m: int) -> FloatArray:
    """The (m, 3) rows of a broadcast ray array; a single repeated vector stays (1, 3)."""
    if a.ndim > 1 and all(st == 0 for st in a.strides[:-1]):
        return np.ascontiguousarray(a.reshape(-1, 3)[:1])  # a view: reshape does not copy
    return np.ascontiguousarray(a).reshape(m, 3)


def _tolerance(value: float) -> float:
    """The parallel tolerance, a sine: finite and in (0, 1)."""
    tol = float(as_positive(value, "parallel_tolerance"))
    if not tol < 1.0:
        raise InputError(
            f"parallel_tolerance: is the sine of an angle and must be below 1, got {tol:g} "
            "(every pair would be flagged parallel)"
        )
    return tol


def _status(parallel: NDArray[np.bool_], t1: FloatArray, t2: FloatArray) -> NDArray[np.uint8]:
    status = np.where(parallel, PARALLEL, OK).astype(np.uint8)
    with np.errstate(invalid="ignore"):
        status |= np.where(~parallel & ~(t1 > 0.0), BEHIND_1, OK).astype(np.uint8)
        status |= np.where(~parallel & ~(t2 > 0.0), BEHIND_2, OK).astype(np.uint8)
    return status


def intersect_strict(
    centre1: ArrayLike,
    direction1: ArrayLike,
    centre2: ArrayLike,
    direction2: ArrayLike,
    *,
    parallel_tolerance: float = PARALLEL_TOLERANCE,
) -> Intersection:
    """Strict intersection, Grabmaier (ITC), eq. (4): the common perpendicular of two rays.

    Parameters
    ----------
    centre1, centre2 : array-like, shape (..., 3)
        Projection centres ``X0_i``, metres (broadcast against the directions).
    direction1, direction2 : array-like, shape (..., 3)
        Ray directions ``(u_i, v_i, w_i)`` of eq. (2), any length, pointing from the centre
        towards the object.
    parallel_tolerance : float
        Pairs whose angle has a sine below this are flagged :data:`PARALLEL`.

    Returns
    -------
    Intersection
        ``points`` the midpoints of the common perpendiculars, ``parallax`` the
        perpendicular from ray 1 to ray 2.

    Notes
    -----
    Eq. (4) writes ``X0_1 + t_1 d_1 + t_3 (d_1 x d_2) = X0_2 + t_2 d_2``. With
    ``b = X0_2 - X0_1`` and ``n = d_1 x d_2`` Cramer's rule gives
    ``t_1 = (b x d_2) . n / |n|^2``, ``t_2 = (b x d_1) . n / |n|^2``, ``t_3 = b . n / |n|^2``.

    Examples
    --------
    >>> from photogeom.core.intersection import intersect_strict
    >>> res = intersect_strict([0, 0, 10], [1, 0, -1], [20, 0, 10], [-1, 0, -1])
    >>> res.points, float(res.distance), res.scale
    (array([10.,  0.,  0.]), 0.0, array([10., 10.]))
    """
    X1, d1, X2, d2 = _rays(centre1, direction1, centre2, direction2)
    tol = _tolerance(parallel_tolerance)
    shape = X1.shape
    m = int(np.prod(shape[:-1], dtype=np.int64))
    flat = [_flat(a, m) for a in (X1, d1, X2, d2)]
    points: FloatArray = np.empty((m, 3))
    parallax: FloatArray = np.empty((m, 3))
    distance: FloatArray = np.empty(m)
    scale: FloatArray = np.empty((m, 2))
    parallel: NDArray[np.bool_] = np.empty(m, dtype=bool)
    # Chunks small enough for the temporaries to stay in the CPU cache.
    for i0 in range(0, m, CHUNK):
        i1 = min(i0 + CHUNK, m)
        X1c, d1c, X2c, d2c = (_rows(a, i0, i1) for a in flat)
        sl = slice(i0, i1)
        out = (points[sl], parallax[sl], distance[sl], scale[sl], parallel[sl])
        _strict_kernel(X1c, d1c, X2c, d2c, tol * tol, *out)
    lead = shape[:-1]
    scale = scale.reshape(*lead, 2)
    parallel = parallel.reshape(lead)
    parallax = parallax.reshape(shape)
    return Intersection(
        points=points.reshape(shape),
        parallax=parallax,
        distance=distance.reshape(lead),
        y_parallax=parallax[..., 1],
        scale=scale,
        status=_status(parallel, scale[..., 0], scale[..., 1]),
        method="strict",
    )


#: Rays per chunk of the strict kernel (temporaries of 64 kB).
CHUNK = 8192


def _rows(a: FloatArray, i0: int, i1: int) -> FloatArray:
    return a if len(a) == 1 else a[i0:i1]


def _strict_kernel(
    X1: FloatArray,
    d1: FloatArray,
    X2: FloatArray,
    d2: FloatArray,
    tol2: float,
    points: FloatArray,
    parallax: FloatArray,
    distance: FloatArray,
    scale: FloatArray,
    parallel: NDArray[np.bool_],
) -> None:
    """Eq. (4) on one chunk of (n, 3) rows (centres may be (1, 3)); writes the outputs."""
    u1, v1, w1 = d1[:, 0], d1[:, 1], d1[:, 2]
    u2, v2, w2 = d2[:, 0], d2[:, 1], d2[:, 2]
    bu = X2[:, 0] - X1[:, 0]
    bv = X2[:, 1] - X1[:, 1]
    bw = X2[:, 2] - X1[:, 2]
    # n = d1 x d2: the direction of the common perpendicular, eq. (4)'s (v1 w2 - w1 v2, ...)
    nu = v1 * w2 - w1 * v2
    nv = w1 * u2 - u1 * w2
    nw = u1 * v2 - v1 * u2
    nn = nu * nu + nv * nv + nw * nw
    aa = u1 * u1 + v1 * v1 + w1 * w1
    cc = u2 * u2 + v2 * v2 + w2 * w2
    np.less_equal(nn, tol2 * aa * cc, out=parallel)
    inv = np.divide(1.0, nn, out=np.full_like(nn, np.nan), where=~parallel)
    # With ab = d1.d2, e1 = b.d1, e2 = b.d2 (Lagrange: |n|^2 = aa cc - ab^2), Cramer's rule
    # for eq. (4) gives t1 = (b x d2).n / |n|^2 = (cc e1 - ab e2) / |n|^2 and
    # t2 = (b x d1).n / |n|^2 = (ab e1 - aa e2) / |n|^2.
    ab = u1 * u2 + v1 * v2 + w1 * w2
    e1 = bu * u1 + bv * v1 + bw * w1
    e2 = bu * u2 + bv * v2 + bw * w2
    t1 = (cc * e1 - ab * e2) * inv
    t2 = (ab * e1 - aa * e2) * inv
    scale[:, 0] = t1
    scale[:, 1] = t2
    P1 = X1 + t1[:, None] * d1
    P2 = X2 + t2[:, None] * d2
    np.subtract(P2, P1, out=parallax)  # = t3 n, the perpendicular from ray 1 to ray 2
    np.add(P1, P2, out=points)
    points *= 0.5
    # signed length t3 |n| = (b . n) / |n|
    np.multiply((bu * nu + bv * nv + bw * nw), np.sqrt(inv), out=distance)


def intersect_simplified(
    centre1: ArrayLike,
    direction1: ArrayLike,
    centre2: ArrayLike,
    direction2: ArrayLike,
    *,
    parallel_tolerance: float = PARALLEL_TOLERANCE,
) -> Intersection:
    """Simplified intersection, Grabmaier (ITC), eq. (3): in the (U, W) plane, V as the mean.

    Parameters
    ----------
    centre1, centre2 : array-like, shape (..., 3)
        Projection centres ``(U0_i, V0_i, W0_i)``, metres.
    direction1, direction2 : array-like, shape (..., 3)
        Ray directions ``(u_i, v_i, w_i)`` of eq. (2).
    parallel_tolerance : float
        Pairs whose projections into the (U, W) plane make an angle whose sine, times the
        share of the rays' length in that plane, is below this are flagged
        :data:`PARALLEL` (this also catches rays running along V).

    Returns
    -------
    Intersection
        ``points`` = (U, (V_1 + V_2) / 2, W); ``distance`` = ``y_parallax`` = ``V_2 - V_1``.

    Notes
    -----
    ``U = t_1 u_1 + U0_1 = t_2 u_2 + U0_2`` and ``W = t_1 w_1 + W0_1 = t_2 w_2 + W0_2`` give
    ``t_1 = ((U0_2 - U0_1) w_2 - (W0_2 - W0_1) u_2) / (u_1 w_2 - w_1 u_2)`` and
    ``t_2 = ((U0_2 - U0_1) w_1 - (W0_2 - W0_1) u_1) / (u_1 w_2 - w_1 u_2)``; then
    ``V_i = t_i v_i + V0_i``, ``V = (V_1 + V_2) / 2``, ``p_y = V_2 - V_1`` (eq. 3).

    Examples
    --------
    >>> from photogeom.core.intersection import intersect_simplified
    >>> res = intersect_simplified([0, 0, 10], [1, 0, -1], [20, 0, 10], [-1, 0.1, -1])
    >>> res.points.round(6), float(res.y_parallax)  # V is the mean of 0 and 1
    (array([10. ,  0.5,  0. ]), 1.0)
    """
    X1, d1, X2, d2 = _rays(centre1, direction1, centre2, direction2)
    tol = _tolerance(parallel_tolerance)
    u1, v1, w1 = d1[..., 0], d1[..., 1], d1[..., 2]
    u2, v2, w2 = d2[..., 0], d2[..., 1], d2[..., 2]
    bu, bw = X2[..., 0] - X1[..., 0], X2[..., 2] - X1[..., 2]
    det = u1 * w2 - w1 * u2  # eq. (3)'s denominator
    parallel = det * det <= (tol * tol) * (u1 * u1 + v1 * v1 + w1 * w1) * (
        u2 * u2 + v2 * v2 + w2 * w2
    )
    inv = np.divide(1.0, det, out=np.full_like(det, np.nan), where=~parallel)
    t1 = (bu * w2 - bw * u2) * inv  # eq. (3)
    t2 = (bu * w1 - bw * u1) * inv
    U = t1 * u1 + X1[..., 0]
    W = t1 * w1 + X1[..., 2]
    V1 = t1 * v1 + X1[..., 1]
    V2 = t2 * v2 + X2[..., 1]
    p_y = V2 - V1  # eq. (3): the difference of the two V values is the y-parallax
    points = np.stack([U, 0.5 * (V1 + V2), W], axis=-1)
    zero = np.zeros_like(p_y)
    return Intersection(
        points=points,
        parallax=np.stack([zero, p_y, zero], axis=-1),
        distance=p_y,
        y_parallax=p_y,
        scale=np.stack([t1, t2], axis=-1),
        status=_status(parallel, t1, t2),
        method="simplified",
    )


def simplified_unsuitability(
    centre1: ArrayLike,
    axis1: ArrayLike,
    centre2: ArrayLike,
    axis2: ArrayLike,
    *,
    limit_deg: float = 45.0,
) -> str:
    """Why the simplified intersection does not suit this camera pair ("" if it does).

    The method of eq. (3) intersects in the (U, W) plane and measures the parallax along V,
    so it needs a base mostly in the (U, W) plane and camera axes that are not turned
    towards V (Grabmaier (ITC): "for horizontal camera axes or for a base in V direction it is not
    suitable").

    Parameters
    ----------
    centre1, centre2 : array-like, shape (3,)
        Projection centres, metres.
    axis1, axis2 : array-like, shape (3,)
        Viewing directions (``-r_3`` of each rotation matrix).
    limit_deg : float
        The largest angle, degrees, between the base or an axis and the (U, W) plane.

    Returns
    -------
    str
        One sentence naming the problem, or the empty string.

    Examples
    --------
    >>> from photogeom.core.intersection import simplified_unsuitability
    >>> simplified_unsuitability([0, 0, 10], [0, 0, -1], [20, 0, 10], [0, 0, -1])
    ''
    >>> print(simplified_unsuitability([0, 0, 10], [0, 0, -1], [0, 20, 10], [0, 0, -1])[:68])
    The base points 90° out of the (U, W) plane (a base in V direction),
    """
    X1 = as_array(centre1, "centre1", (3,), min_ndim=1)
    X2 = as_array(centre2, "centre2", (3,), min_ndim=1)
    a1 = as_array(axis1, "axis1", (3,), min_ndim=1)
    a2 = as_array(axis2, "axis2", (3,), min_ndim=1)
    if X1.ndim != 1 or X2.ndim != 1 or a1.ndim != 1 or a2.ndim != 1:
        raise InputError("simplified_unsuitability: expects one camera pair, arrays of shape (3,)")
    if not 0.0 < float(limit_deg) < 90.0:
        raise InputError(
            f"limit_deg: must lie strictly between 0 and 90 degrees, got {limit_deg!r}"
        )
    limit = np.sin(np.radians(float(limit_deg)))
    base = X2 - X1
    nb = float(np.linalg.norm(base))
    if nb == 0.0:
        return "The two projection centres coincide, so there is no base to intersect with."
    if abs(base[1]) > limit * nb:
        return (
            f"The base points {np.degrees(np.arcsin(abs(base[1]) / nb)):.0f}° out of the (U, W) "
            "plane (a base in V direction), so the simplified intersection does not suit."
        )
    for a, k in ((a1, 1), (a2, 2)):
        na = float(np.linalg.norm(a))
        if na == 0.0:
            raise InputError(f"axis{k}: is a zero vector")
        if abs(a[1]) > limit * na:
            return (
                f"Camera {k}'s axis points {np.degrees(np.arcsin(abs(a[1]) / na)):.0f}° towards "
                "V (a horizontal camera axis looking along V), so the simplified intersection "
                "does not suit."
            )
    return ""


def _ray_directions(camera: FrameCamera, xy: FloatArray) -> FloatArray:
    """Eq. (2), ``R (x - x_h, y - y_h, -c)``; one matrix product for a single camera."""
    if camera.rotation_matrix.ndim != 2 or xy.ndim != 2:
        return camera.ray_directions(xy)
    R = camera.rotation_matrix
    x = xy[:, 0] - camera.principal_point[0]
    y = xy[:, 1] - camera.principal_point[1]
    c = float(camera.principal_distance)
    out = np.empty((len(xy), 3))
    for k in range(3):  # three rows of R, each over all points
        np.add(R[k, 0] * x, R[k, 1] * y, out=out[:, k])
        out[:, k] -= c * R[k, 2]
    return out


def intersect_cameras(
    camera1: FrameCamera,
    photo1: ArrayLike,
    camera2: FrameCamera,
    photo2: ArrayLike,
    *,
    method: str = "strict",
    require_suitable: bool = False,
    parallel_tolerance: float = PARALLEL_TOLERANCE,
) -> Intersection:
    """Restitute image points of two frame cameras: eq. (2), then eq. (3) or eq. (4).

    Parameters
    ----------
    camera1, camera2 : FrameCamera
        The (restitution) cameras; batch dimensions broadcast as in
        :meth:`FrameCamera.ray_directions`.
    photo1, photo2 : array-like, shape (..., N, 2)
        Homologous photo coordinates, in the units of each camera's principal distance.
    method : {"strict", "simplified"}
    require_suitable : bool
        For the simplified method: raise DegenerateConfigurationError when
        :func:`simplified_unsuitability` finds the pair unsuitable (cameras without batch
        dimensions only); otherwise the per-point status flags tell.

    Returns
    -------
    Intersection

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> from photogeom.core.intersection import intersect_cameras
    >>> cam1 = FrameCamera(0.1, [0.0, 0.0, 1000.0], np.eye(3))
    >>> cam2 = FrameCamera(0.1, [600.0, 0.0, 1000.0], np.eye(3))
    >>> ground = [[100.0, 50.0, 20.0], [400.0, -80.0, 0.0]]
    >>> res = intersect_cameras(cam1, cam1.project(ground), cam2, cam2.project(ground))
    >>> res.points.round(6) + 0.0, res.y_parallax.round(9) + 0.0
    (array([[100.,  50.,  20.],
           [400., -80.,   0.]]), array([0., 0.]))
    """
    check_choice(method, "method", METHODS)
    for cam, name in ((camera1, "camera1"), (camera2, "camera2")):
        if not isinstance(cam, FrameCamera):
            raise InputError(f"{name}: expected a FrameCamera, got {type(cam).__name__}")
    xy1 = as_array(photo1, "photo1", (None, 2))
    xy2 = as_array(photo2, "photo2", (None, 2))
    if xy1.shape[-2] != xy2.shape[-2]:
        raise InputError(
            f"photo1 and photo2: expected the same number of points, got {xy1.shape[-2]} "
            f"and {xy2.shape[-2]}"
        )
    d1 = _ray_directions(camera1, xy1)  # eq. (2)
    d2 = _ray_directions(camera2, xy2)
    X1 = camera1.projection_centre[..., None, :]
    X2 = camera2.projection_centre[..., None, :]
    if method == "strict":
        return intersect_strict(X1, d1, X2, d2, parallel_tolerance=parallel_tolerance)
    if require_suitable:
        if camera1.rotation_matrix.ndim != 2 or camera2.rotation_matrix.ndim != 2:
            raise InputError("require_suitable: needs cameras without batch dimensions")
        why = simplified_unsuitability(
            camera1.projection_centre,
            -camera1.rotation_matrix[:, 2],
            camera2.projection_centre,
            -camera2.rotation_matrix[:, 2],
        )
        if why:
            raise DegenerateConfigurationError(why)
    return intersect_simplified(X1, d1, X2, d2, parallel_tolerance=parallel_tolerance)
