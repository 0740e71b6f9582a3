"""Step 1 of the direct orientation from a parallelogram of F.A. van den Heuvel (1997),
"Exterior orientation using coplanar parallel lines", Proc. 10th SCIA, pp. 71-78.

Step 1 (sections 3-5): from the photo coordinates of the four corners P1..P4 (in cyclic
order) the ratios of the distances from the projection centre to the corners, the model
coordinates in the camera frame at arbitrary scale, the shape (width/height ratio and angle),
the focal length when the shape is partly known (eqs. 17-19). The rectangularity test and
adjustment (eq. 20) are in ``_rectangularity``, step 2 (section 6) in ``_step2``.

Notation. ``x_i = (x_i, y_i, -c)`` is the image vector of corner i; ``[i, j, k]`` is
``det(x_i, x_j, x_k)``; the model point is ``X_i = lambda C_i x_i`` (eq. 5) where
``C_i = d_i / d_1`` is the ratio of the *scale factors of the image vectors* (the paper's
"distance ratio"). The Euclidean distance ratios reported as ``distances`` are
``C_i |x_i| / |x_1|``. Everything is batched over leading dimensions: corners (..., 4, 2).

The ratios C do not depend on c (remark 1 after eq. 4), and for every c the model points
form an exact parallelogram (``C_1 x_1 + C_3 x_3 = C_2 x_2 + C_4 x_4``): four image points
carry exactly the eight parameters of pose and shape, so the shape is not redundant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.quadrilateral import (
    check_quadrilateral,
)
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError

__all__ = [
    "MIN_FOCAL_SENSITIVITY",
    "SEGMENT_COMBINATIONS",
    "angle_at_p1",
    "distance_ratios_vanishing",
    "distance_ratios_volumetric",
    "distances_from_ratios",
    "focal_length_from_ratio",
    "focal_length_from_rectangle",
    "focal_ratio_status",
    "focal_rectangle_status",
    "image_vectors",
    "model_points",
    "segment_ratios",
    "width_height_ratio",
]


#: The focal length is refused as not determinable when a relative change of c changes
#: the known shape parameter (ratio, or cos of the angle) by less than this (the optical
#: axis is then perpendicular to the parallelogram, or to one of its diagonals' symmetry).
MIN_FOCAL_SENSITIVITY = 1e-7

#: The 12 combinations (i, j, k) of eq. (17): ratio ``S_ij / S_ik`` of the two segments
#: from corner i to corners j and k (0-based corner numbers; diagonals included).
SEGMENT_COMBINATIONS: tuple[tuple[int, int, int], ...] = tuple(
    (i, (i + a) % 4, (i + b) % 4) for i in range(4) for a, b in ((1, 3), (1, 2), (2, 3))
)

# At each corner: (neighbour along the width P1P2 direction, neighbour along the height).
_WIDTH_NEIGHBOUR = (1, 0, 3, 2)
_HEIGHT_NEIGHBOUR = (3, 2, 1, 0)


# --------------------------------------------------------------------------------------
# step 1: distance ratios and model coordinates
# --------------------------------------------------------------------------------------
def image_vectors(photo_points: ArrayLike, focal_length: ArrayLike) -> FloatArray:
    """Image vectors ``(x, y, -c)`` (..., 4, 3) from photo coordinates (..., 4, 2).

    ``focal_length`` (shape (...)) is c in the units of the photo coordinates.

    Examples
    --------
    >>> from photogeom.parallelogram import image_vectors
    >>> image_vectors([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0)[0]
    array([ -80.,  -60., -200.])
    """
    xy = as_array(photo_points, "photo_points", (4, 2))
    c = as_positive(focal_length, "focal_length")
    c = np.broadcast_to(c[..., None, None], (*np.broadcast_shapes(xy.shape[:-2], c.shape), 4, 1))
    xy = np.broadcast_to(xy, (*c.shape[:-2], 4, 2))
    return np.concatenate([xy, -c], axis=-1)


def _det3(a: NDArray[np.inexact], b: NDArray[np.inexact], c: NDArray[np.inexact]) -> NDArray:
    """det(a, b, c) of 3-vectors along the last axis, written out (complex-safe)."""
    return (
        a[..., 0] * (b[..., 1] * c[..., 2] - b[..., 2] * c[..., 1])
        + a[..., 1] * (b[..., 2] * c[..., 0] - b[..., 0] * c[..., 2])
        + a[..., 2] * (b[..., 0] * c[..., 1] - b[..., 1] * c[..., 0])
    )


def _ratios(h: NDArray) -> NDArray:
    """Eq. (4) on image vectors (..., 4, 3), real or complex: C (..., 4) with C_1 = 1."""
    # d_m is proportional to the determinant of the three corners that follow m cyclically:
    # from d1 d2 d3 [1,2,3] = d2 d3 d4 [2,3,4] = d3 d4 d1 [3,4,1] = d4 d1 d2 [4,1,2] (eq. 3),
    # C_j = d_j / d_i = [k, l, i] / [j, k, l]  (eq. 4).
    D = [
        _det3(h[..., (m + 1) % 4, :], h[..., (m + 2) % 4, :], h[..., (m + 3) % 4, :])
        for m in range(4)
    ]
    return np.stack([D[m] / D[0] for m in range(4)], axis=-1)


def _ratios_2d(xy: NDArray) -> NDArray:
    """Eq. (4) from photo coordinates (..., 4, 2) directly, complex-safe: with a common third
    component the determinants [j, k, l] reduce to twice the signed triangle areas (c
    cancels, remark 1 after eq. 4)."""
    x, y = xy[..., 0], xy[..., 1]
    D = []
    for m in range(4):
        a, b, c = (m + 1) % 4, (m + 2) % 4, (m + 3) % 4
        D.append(
            (x[..., b] - x[..., a]) * (y[..., c] - y[..., a])
            - (x[..., c] - x[..., a]) * (y[..., b] - y[..., a])
        )
    return np.stack([D[0] / D[0], D[1] / D[0], D[2] / D[0], D[3] / D[0]], axis=-1)


def distance_ratios_volumetric(image_vectors: ArrayLike) -> FloatArray:
    """The ratios C_i = d_i / d_1 by the volumetric approach, eqs. (1)-(4).

    Parameters
    ----------
    image_vectors : array-like, shape (..., 4, 3)
        ``(x, y, -c)`` of P1..P4; any common c (it cancels).

    Returns
    -------
    C : ndarray, shape (..., 4)
        Scale factors of the image vectors relative to P1's (``C[..., 0] == 1``); the model
        point i is ``C_i x_i`` up to one common scale (eq. 5). Negative values mean that a
        corner would lie behind the camera (see :func:`check_quadrilateral`).

    Examples
    --------
    >>> from photogeom.parallelogram import distance_ratios_volumetric, image_vectors
    >>> h = image_vectors([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0)
    >>> np.round(distance_ratios_volumetric(h), 4)
    array([1.    , 0.8688, 1.1562, 1.2875])
    """
    h = as_array(image_vectors, "image_vectors", (4, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        C = _ratios(h)
    if not np.all(np.isfinite(C)):
        raise DegenerateConfigurationError("image_vectors: three corners lie on one line")
    return C


def distance_ratios_vanishing(image_vectors: ArrayLike) -> FloatArray:
    """The ratios C_i by the vanishing-point ("non-volumetric") approach, eqs. (6)-(8).

    ``r1 = (x1 x x2) x (x4 x x3)`` and ``r2 = (x1 x x4) x (x2 x x3)`` are the directions
    of the two pairs of parallel sides (the vanishing points), ``n = r1 x r2`` the normal
    of the plane, and ``C_i = [x_1, r1, r2] / [x_i, r1, r2]`` (eq. 8). Same shapes as
    :func:`distance_ratios_volumetric`, whose result this equals (eqs. 9-15).

    Examples
    --------
    >>> from photogeom.parallelogram import distance_ratios_vanishing, image_vectors
    >>> h = image_vectors([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0)
    >>> np.round(distance_ratios_vanishing(h), 4)
    array([1.    , 0.8688, 1.1562, 1.2875])
    """
    h = as_array(image_vectors, "image_vectors", (4, 3))
    x1, x2, x3, x4 = (h[..., i, :] for i in range(4))
    r1 = np.cross(np.cross(x1, x2), np.cross(x4, x3))  # eq. (6)
    r2 = np.cross(np.cross(x1, x4), np.cross(x2, x3))
    n = np.cross(r1, r2)
    nx = np.einsum("...j,...ij->...i", n, h)  # n . x_i = [x_i, r1, r2]  (eq. 7)
    with np.errstate(divide="ignore", invalid="ignore"):
        C = nx[..., :1] / nx  # eq. (8)
    if not np.all(np.isfinite(C)):
        raise DegenerateConfigurationError("image_vectors: three corners lie on one line")
    return C


def distances_from_ratios(ratios: ArrayLike, image_vectors: ArrayLike) -> FloatArray:
    """Euclidean distance ratios ``C_i |x_i| / (C_1 |x_1|)`` (..., 4), first entry 1.

    Examples
    --------
    >>> from photogeom.parallelogram import (
    ...     distance_ratios_volumetric, distances_from_ratios, image_vectors)
    >>> h = image_vectors([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0)
    >>> np.round(distances_from_ratios(distance_ratios_volumetric(h), h), 4)
    array([1.    , 0.8739, 1.1539, 1.2363])
    """
    C = as_array(ratios, "ratios", (4,))
    h = as_array(image_vectors, "image_vectors", (4, 3))
    d = C * np.linalg.norm(h, axis=-1)
    return d / d[..., :1]


def model_points(ratios: ArrayLike, image_vectors: ArrayLike) -> FloatArray:
    """Eq. (5): model points ``C_i x_i / |x_1|`` (..., 4, 3) in the photo camera frame.

    The scale is fixed by ``|X_1| = 1``; points in front of the camera have z < 0.

    Raises
    ------
    DegenerateConfigurationError
        If a ratio is not positive (that corner would lie behind the camera).

    Examples
    --------
    >>> from photogeom.parallelogram import distance_ratios_volumetric, image_vectors, model_points
    >>> h = image_vectors([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0)
    >>> m = model_points(distance_ratios_volumetric(h), h)
    >>> m.shape, round(float(np.linalg.norm(m[0])), 12)
    ((4, 3), 1.0)
    """
    C = as_array(ratios, "ratios", (4,))
    h = as_array(image_vectors, "image_vectors", (4, 3))
    if np.any(C <= 0):
        i = int(np.argwhere(C <= 0)[0][-1])
        raise DegenerateConfigurationError(
            f"ratios: the distance ratio of P{i + 1} is not positive: the corner is behind "
            "the camera"
        )
    return C[..., None] * h / np.linalg.norm(h[..., :1, :], axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------
# shape parameters, eqs. (16)-(18)
# --------------------------------------------------------------------------------------
def segment_ratios(model: ArrayLike) -> FloatArray:
    """All 12 ratios ``S_ij / S_ik`` of eq. (17), in the order of SEGMENT_COMBINATIONS.

    Parameters
    ----------
    model : array-like, shape (..., 4, 3)
        Model points (any scale).

    Returns
    -------
    ratios : ndarray, shape (..., 12)
        For a parallelogram, the entries (0, 1, 3), (1, 0, 2)^-1 ... the adjacent-side
        ratios at each corner equal the width/height ratio or its inverse; the others
        involve a diagonal (eq. 16: ``S_ij = lambda |C_j x_j - C_i x_i|``).

    Examples
    --------
    >>> from photogeom.parallelogram import segment_ratios
    >>> rect = [[0, 0, -10], [4, 0, -10], [4, 3, -10], [0, 3, -10]]
    >>> np.round(segment_ratios(rect)[:3], 4)
    array([1.3333, 0.8   , 1.6667])
    """
    X = as_array(model, "model", (4, 3))
    out = []
    for i, j, k in SEGMENT_COMBINATIONS:
        out.append(
            np.linalg.norm(X[..., j, :] - X[..., i, :], axis=-1)
            / np.linalg.norm(X[..., k, :] - X[..., i, :], axis=-1)
        )
    return np.stack(out, axis=-1)


def width_height_ratio(model: ArrayLike) -> FloatArray:
    """``|P1P2| / |P1P4|`` (...) from model points (..., 4, 3) (eq. 17, i=1, j=2, k=4).

    Examples
    --------
    >>> from photogeom.parallelogram import width_height_ratio
    >>> float(width_height_ratio([[0, 0, -10], [4, 0, -10], [4, 3, -10], [0, 3, -10]]))
    1.3333333333333333
    """
    X = as_array(model, "model", (4, 3))
    return np.linalg.norm(X[..., 1, :] - X[..., 0, :], axis=-1) / np.linalg.norm(
        X[..., 3, :] - X[..., 0, :], axis=-1
    )


def angle_at_p1(model: ArrayLike) -> FloatArray:
    """Eq. (18): the interior angle at P1 between P1->P2 and P1->P4, radians, shape (...).

    Examples
    --------
    >>> from photogeom.parallelogram import angle_at_p1
    >>> float(np.degrees(angle_at_p1([[0, 0, -10], [4, 0, -10], [5, 3, -10], [1, 3, -10]])))
    71.56505117707799
    """
    X = as_array(model, "model", (4, 3))
    u, v = X[..., 1, :] - X[..., 0, :], X[..., 3, :] - X[..., 0, :]
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


def cos_angle_from_image(xy: NDArray, c: NDArray) -> NDArray:
    """cos of the angle at P1 (eq. 18) from corners (..., 4, 2) and c (...); complex-safe."""
    C = _ratios_2d(xy)
    p = C[..., None] * xy
    u2, v2 = p[..., 1, :] - p[..., 0, :], p[..., 3, :] - p[..., 0, :]
    du, dv = c * (C[..., 1] - 1.0), c * (C[..., 3] - 1.0)
    uv = np.sum(u2 * v2, axis=-1) + du * dv
    uu = np.sum(u2 * u2, axis=-1) + du * du
    vv = np.sum(v2 * v2, axis=-1) + dv * dv
    return uv / np.sqrt(uu * vv)


def cos_angle_gradient_from_image(xy: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """cos of the angle at P1 and its gradient (..., 4, 2) w.r.t. the corners, analytically
    (reverse mode through eqs. 4, 5 and 18; the tests check it against the complex step)."""
    x = xy
    D = []
    for m in range(4):
        a, b, e = (m + 1) % 4, (m + 2) % 4, (m + 3) % 4
        D.append(
            (x[..., b, 0] - x[..., a, 0]) * (x[..., e, 1] - x[..., a, 1])
            - (x[..., e, 0] - x[..., a, 0]) * (x[..., b, 1] - x[..., a, 1])
        )
    C1, C3 = D[1] / D[0], D[3] / D[0]
    u = C1[..., None] * x[..., 1, :] - x[..., 0, :]
    v = C3[..., None] * x[..., 3, :] - x[..., 0, :]
    du, dv = c * (C1 - 1.0), c * (C3 - 1.0)
    uv = np.sum(u * v, axis=-1) + du * dv
    uu = np.sum(u * u, axis=-1) + du * du
    vv = np.sum(v * v, axis=-1) + dv * dv
    s = 1.0 / np.sqrt(uu * vv)
    cos = uv * s
    g_uu, g_vv = -cos / (2 * uu), -cos / (2 * vv)
    ub = s[..., None] * v + 2 * g_uu[..., None] * u
    vb = s[..., None] * u + 2 * g_vv[..., None] * v
    dub = s * dv + 2 * g_uu * du
    dvb = s * du + 2 * g_vv * dv
    grad = np.zeros_like(x)
    grad[..., 1, :] += C1[..., None] * ub
    grad[..., 3, :] += C3[..., None] * vb
    grad[..., 0, :] -= ub + vb
    Cb1 = np.sum(ub * x[..., 1, :], axis=-1) + c * dub
    Cb3 = np.sum(vb * x[..., 3, :], axis=-1) + c * dvb
    Db = {1: Cb1 / D[0], 3: Cb3 / D[0], 0: -(Cb1 * C1 + Cb3 * C3) / D[0]}
    for m, dbar in Db.items():
        a, b, e = (m + 1) % 4, (m + 2) % 4, (m + 3) % 4
        xa, xb, xe = x[..., a, :], x[..., b, :], x[..., e, :]
        grad[..., a, 0] += dbar * (xb[..., 1] - xe[..., 1])
        grad[..., a, 1] += dbar * (xe[..., 0] - xb[..., 0])
        grad[..., b, 0] += dbar * (xe[..., 1] - xa[..., 1])
        grad[..., b, 1] -= dbar * (xe[..., 0] - xa[..., 0])
        grad[..., e, 0] -= dbar * (xb[..., 1] - xa[..., 1])
        grad[..., e, 1] += dbar * (xb[..., 0] - xa[..., 0])
    return cos, grad


def ratio_squared_from_image(xy: NDArray, c: NDArray) -> NDArray:
    """Square of the width/height ratio from corners (..., 4, 2) and c; complex-safe."""
    C = _ratios_2d(xy)
    p = C[..., None] * xy
    u2, v2 = p[..., 1, :] - p[..., 0, :], p[..., 3, :] - p[..., 0, :]
    du, dv = c * (C[..., 1] - 1.0), c * (C[..., 3] - 1.0)
    return (np.sum(u2 * u2, axis=-1) + du * du) / (np.sum(v2 * v2, axis=-1) + dv * dv)


# --------------------------------------------------------------------------------------
# focal length, eqs. (17) and (19)
# --------------------------------------------------------------------------------------
def _corner_terms(xy: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per corner i (axis -1 of the results, shape (..., 4)), with C normalised to C_i = 1:
    ``|u|^2, |v|^2, u.v`` of the planar parts of the sides to the width and height
    neighbours, and ``du = C_w - 1``, ``dv = C_h - 1`` (their third components are -c du)."""
    C = _ratios_2d(xy)
    uu, vv, uv, du, dv = [], [], [], [], []
    for i in range(4):
        w, h = _WIDTH_NEIGHBOUR[i], _HEIGHT_NEIGHBOUR[i]
        cw, ch = C[..., w] / C[..., i], C[..., h] / C[..., i]
        u = cw[..., None] * xy[..., w, :] - xy[..., i, :]
        v = ch[..., None] * xy[..., h, :] - xy[..., i, :]
        uu.append(np.sum(u * u, -1))
        vv.append(np.sum(v * v, -1))
        uv.append(np.sum(u * v, -1))
        du.append(cw - 1.0)
        dv.append(ch - 1.0)
    st = [np.stack(a, axis=-1) for a in (uu, vv, uv, du, dv)]
    return st[0], st[1], st[2], np.stack([st[3], st[4]], axis=-1)


#: Status codes of the focal-length estimation (per problem, 0 is good).
FOCAL_OK, FOCAL_NOT_DETERMINED, FOCAL_NO_REAL = 0, 1, 2


#: A vanishing point farther from the principal point than this many image sizes (the
#: largest corner distance) is "near infinity" in the messages.
FAR_VANISHING_POINT = 10.0


def far_vanishing_points(xy: FloatArray) -> tuple[bool, bool]:
    """Whether the vanishing point of P1P2 / P3P4 and that of P2P3 / P4P1 lie farther than
    FAR_VANISHING_POINT image sizes from the principal point (corners (4, 2), photo frame)."""
    h = np.concatenate([np.asarray(xy, dtype=np.float64), np.ones((4, 1))], axis=-1)
    size = float(np.max(np.linalg.norm(xy, axis=-1))) or 1.0
    out = []
    for a, b, c, d in ((0, 1, 3, 2), (0, 3, 1, 2)):
        vp = np.cross(np.cross(h[a], h[b]), np.cross(h[c], h[d]))  # eq. (6)
        out.append(bool(abs(vp[2]) * FAR_VANISHING_POINT * size <= np.hypot(vp[0], vp[1])))
    return out[0], out[1]


def focal_failure_message(code: int, what: str, xy: FloatArray | None = None) -> str:
    """The one-sentence message of a focal-length status code; with the corners (4, 2)
    it names the cause (a vanishing point near infinity)."""
    head = f"focal_length cannot be estimated from the {what}: "
    give = "give focal_length" + ("" if what == "object points" else " or object points")
    far = far_vanishing_points(xy) if xy is not None else (False, False)
    if all(far) or (code == FOCAL_NOT_DETERMINED and xy is None):
        return head + (
            "the optical axis is (nearly) perpendicular to the plane of the parallelogram "
            f"(both vanishing points near infinity); {give}"
        )
    if any(far):
        sides = "P1P2 and P3P4" if far[0] else "P2P3 and P4P1"
        alone = "the right angle alone" if what == "rectangle" else f"the {what}"
        return head + (
            f"one vanishing point is near infinity (the sides {sides} are parallel in the "
            f"image), so {alone} cannot fix the focal length; {give}"
        )
    if code == FOCAL_NOT_DETERMINED:
        return head + "the condition does not depend on the focal length for these corners"
    return head + ("the corners are inconsistent with it for every real focal length (c^2 <= 0)")


def _pick_corner_status(
    c2: FloatArray, sensitivity: FloatArray
) -> tuple[FloatArray, NDArray[np.int_]]:
    """Choose per problem the best-conditioned corner: c (...) (NaN where it is not
    determined) and a status code (...) per problem, without raising."""
    best = np.argmax(np.where(np.isfinite(sensitivity), sensitivity, -1.0), axis=-1)
    s = np.take_along_axis(sensitivity, best[..., None], -1)[..., 0]
    c2b = np.take_along_axis(c2, best[..., None], -1)[..., 0]
    code = np.where(
        ~np.isfinite(s) | (s < MIN_FOCAL_SENSITIVITY),
        FOCAL_NOT_DETERMINED,
        np.where(c2b <= 0, FOCAL_NO_REAL, FOCAL_OK),
    )
    with np.errstate(invalid="ignore"):
        c = np.where(code == FOCAL_OK, np.sqrt(np.where(code == FOCAL_OK, c2b, 1.0)), np.nan)
    return c, code


def focal_rectangle_status(xy: FloatArray) -> tuple[FloatArray, NDArray[np.int_]]:
    """:func:`focal_length_from_rectangle` for checked corners (..., 4, 2) without raising:
    c (...) (NaN where it fails) and a status code per problem (FOCAL_OK,
    FOCAL_NOT_DETERMINED, FOCAL_NO_REAL; the messages are ``focal_failure_message``).

    Examples
    --------
    >>> from photogeom.parallelogram import focal_rectangle_status
    >>> xy = np.array([[[-80, -60], [90, -50], [70, 70], [-60, 50]],
    ...                [[-50, -50], [50, -50], [50, 50], [-50, 50]]], dtype=float)
    >>> c, code = focal_rectangle_status(xy)
    >>> np.round(c, 2), code
    (array([257.14,    nan]), array([0, 1]))
    """
    uu, vv, uv, d = _corner_terms(xy)
    dd = d[..., 0] * d[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        c2 = -uv / dd
        sens = (
            np.abs(dd)
            * np.abs(c2)
            / np.sqrt((uu + c2 * d[..., 0] ** 2) * (vv + c2 * d[..., 1] ** 2))
        )
    return _pick_corner_status(c2, sens)


def focal_ratio_status(
    xy: FloatArray, ratio: FloatArray | float
) -> tuple[FloatArray, NDArray[np.int_]]:
    """:func:`focal_length_from_ratio` for checked corners (..., 4, 2) and positive ratios
    (...) without raising: c (NaN where it fails) and a status code per problem.

    Examples
    --------
    >>> from photogeom.parallelogram import focal_ratio_status
    >>> xy = np.array([[[-80, -60], [90, -50], [70, 70], [-60, 50]]], dtype=float)
    >>> c, code = focal_ratio_status(xy, 1.2)
    >>> np.round(c, 2), code
    (array([171.99]), array([0]))
    """
    r = np.asarray(ratio, dtype=np.float64)[..., None]
    uu, vv, _, d = _corner_terms(xy)
    du2, dv2 = d[..., 0] ** 2, d[..., 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        c2 = (r**2 * vv - uu) / (du2 - r**2 * dv2)
        sens = np.abs(c2 * du2 / (uu + c2 * du2) - c2 * dv2 / (vv + c2 * dv2))
    return _pick_corner_status(c2, sens)


def focal_length_from_rectangle(photo_points: ArrayLike) -> FloatArray:
    """Eq. (19): the focal length (...) that makes the parallelogram a rectangle.

    At corner i (with ``C_i = 1``): ``c^2 = -(u . v) / (du dv)`` where u, v are the planar
    parts of the sides ``C_j x_j - x_i`` to the two neighbours. For every c the model is a
    parallelogram, so the four corners give the same equation; the corner whose cos(angle)
    is most sensitive to c (``|d cos / d ln c^2|``) is used.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
        Photo coordinates (principal point at the origin).

    Raises
    ------
    DegenerateConfigurationError
        When c is not determined (optical axis perpendicular to the plane) or c^2 <= 0.

    Examples
    --------
    >>> from photogeom.parallelogram import focal_length_from_rectangle
    >>> round(float(focal_length_from_rectangle([[-80, -60], [90, -50], [70, 70], [-60, 50]])), 2)
    257.14
    """
    xy = check_quadrilateral(photo_points)
    c, code = focal_rectangle_status(xy)
    _raise_focal(code, "rectangle", np.broadcast_to(xy, (*np.shape(code), 4, 2)))
    return c


def focal_length_from_ratio(photo_points: ArrayLike, ratio: ArrayLike) -> FloatArray:
    """Eq. (17) solved for c: the focal length (...) giving the known width/height ratio.

    At corner i: ``|u|^2 + c^2 du^2 = r_i^2 (|v|^2 + c^2 dv^2)`` with ``r_i`` the known
    ratio of the side along P1P2 to the side along P1P4, so
    ``c^2 = (r^2 |v|^2 - |u|^2) / (du^2 - r^2 dv^2)``. The four corners give the same
    equation; the one with the largest ``|d ln(ratio^2) / d ln c^2|`` is used.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
    ratio : array-like, shape (...)
        The known ``|P1P2| / |P1P4|``, positive.

    Examples
    --------
    >>> from photogeom.parallelogram import focal_length_from_ratio
    >>> xy = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> round(float(focal_length_from_ratio(xy, 1.2)), 2)
    171.99
    """
    xy = check_quadrilateral(photo_points)
    c, code = focal_ratio_status(xy, as_positive(ratio, "ratio"))
    _raise_focal(code, "width/height ratio", np.broadcast_to(xy, (*np.shape(code), 4, 2)))
    return c


def _raise_focal(code: NDArray[np.int_], what: str, xy: FloatArray) -> None:
    """Raise the first kind of failure present in a batch (as before: any row not
    determined, else any without a real solution), with its cause."""
    for bad in (FOCAL_NOT_DETERMINED, FOCAL_NO_REAL):
        if np.any(code == bad):
            first = int(np.flatnonzero(np.reshape(code, -1) == bad)[0])
            corners = np.reshape(xy, (-1, 4, 2))[first]
            raise DegenerateConfigurationError(focal_failure_message(bad, what, corners))
