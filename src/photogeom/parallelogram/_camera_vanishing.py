"""The camera from two vanishing points: the direction of a vanishing point, the focal
length that makes two directions meet at a known angle, and the rotation of their plane
frame (van den Heuvel 1997, eqs. 18-19 written with the vanishing points); and the
Gauss-Newton iteration of :func:`._lines.fit_vanishing_point` (in Hartley-normalised
coordinates, the line offsets eliminated), its products written by components: it runs
on every solve of the photo tool, on a handful of segments.

Photo frame (origin at the principal point, x right, y up); a vanishing point is a
unit-norm homogeneous ``V = (x, y, w)`` (see :mod:`._lines`), and its object direction in
the photo camera frame is ``(V_x, V_y, -c V_w)``. Re-exported by :mod:`._lines`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram._step1 import MIN_FOCAL_SENSITIVITY

__all__ = [
    "direction_of_vanishing_point",
    "focal_length_from_vanishing_points",
    "rotation_from_vanishing_points",
]

_MAX_ITERATIONS = 100


def direction_of_vanishing_point(point: ArrayLike, focal_length: float) -> FloatArray:
    """The unit object direction ``(V_x, V_y, -c V_w) / norm`` in the photo camera frame.

    Examples
    --------
    >>> from photogeom.parallelogram._camera_vanishing import direction_of_vanishing_point
    >>> direction_of_vanishing_point([0.0, 0.0, 1.0], 100.0)  # the principal point
    array([ 0.,  0., -1.])
    """
    V = as_array(point, "point", (3,))
    d = np.array([V[0], V[1], -float(focal_length) * V[2]])
    return np.asarray(d / np.linalg.norm(d), dtype=np.float64)


def focal_length_from_vanishing_points(
    point_1: ArrayLike,
    point_2: ArrayLike,
    angle: float = math.pi / 2,
    *,
    names: tuple[str, str] = ("direction_1", "direction_2"),
) -> float:
    """The focal length c that makes the object directions of two vanishing points meet
    at ``angle`` (principal point at the photo origin).

    With ``d_i = (x_i, y_i, -c w_i)``: a right angle gives ``x1 x2 + y1 y2 + c^2 w1 w2 = 0``,
    ``c^2 = -(x1 x2 + y1 y2) / (w1 w2)`` (``c^2 = -(v1 . v2)`` for ``w = 1``; van den
    Heuvel 1997, eq. 19 written with the vanishing points); another angle a gives the
    quadratic in c^2 of ``(d1 . d2)^2 = cos^2(a) |d1|^2 |d2|^2`` with
    ``sign(d1 . d2) = sign(cos a)`` (eq. 18); then the points must be oriented
    (:func:`oriented_like`).

    Raises
    ------
    DegenerateConfigurationError
        When no real c gives the angle, when two do, or when the angle does not fix c
        because a vanishing point is near infinity (``|d cos / d ln c^2| =
        sin(e1) sin(e2) < MIN_FOCAL_SENSITIVITY``, e_i the angle of direction i with the
        image plane); the message names the direction.

    Examples
    --------
    >>> from photogeom.parallelogram._camera_vanishing import focal_length_from_vanishing_points
    >>> focal_length_from_vanishing_points([300.0, 0.0, 1.0], [-120.0, 0.0, 1.0])
    189.73665961010275
    >>> focal_length_from_vanishing_points([300.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    Traceback (most recent call last):
    ...
    photogeom.errors.DegenerateConfigurationError: focal_length cannot be estimated from the right angle: the vanishing point of direction_2 is (near) infinity in the image, so the angle alone does not fix c
    """  # noqa: E501
    V1 = as_array(point_1, "point_1", (3,))
    V2 = as_array(point_2, "point_2", (3,))
    V1, V2 = V1 / np.linalg.norm(V1), V2 / np.linalg.norm(V2)
    p, q = float(V1[:2] @ V2[:2]), float(V1[2] * V2[2])
    A1, A2 = float(V1[:2] @ V1[:2]), float(V2[:2] @ V2[:2])
    W1, W2 = float(V1[2] ** 2), float(V2[2] ** 2)
    what = "the right angle" if angle == math.pi / 2 else f"the angle {math.degrees(angle):g} deg"
    cos_a = math.cos(angle)
    if abs(cos_a) < 1e-15:
        roots = [-p / q] if q != 0 else []
    else:
        k = cos_a**2
        coeffs = [q * q - k * W1 * W2, 2 * p * q - k * (A1 * W2 + A2 * W1), p * p - k * A1 * A2]
        roots = [float(r.real) for r in np.roots(coeffs) if abs(r.imag) <= 1e-12 * abs(r)]
        roots = [s for s in roots if (p + s * q) * cos_a > 0]
    roots = [s for s in roots if s > 0 and math.isfinite(s)]
    sin_e = [
        (lambda s: [math.sqrt(s * W1 / (A1 + s * W1)), math.sqrt(s * W2 / (A2 + s * W2))])(s)
        for s in roots
    ]
    if not roots:
        raise DegenerateConfigurationError(
            f"focal_length cannot be estimated from {what}: " + _no_root_cause(V1, V2, names)
        )
    if len(roots) > 1:
        c1, c2 = sorted(math.sqrt(s) for s in roots)
        raise DegenerateConfigurationError(
            f"focal_length cannot be estimated from {what}: two focal lengths fit it "
            f"({c1:.6g} and {c2:.6g}); give focal_length"
        )
    e1, e2 = sin_e[0]
    if e1 * e2 < MIN_FOCAL_SENSITIVITY:
        low = names[0] if e1 <= e2 else names[1]
        cause = (
            f"the vanishing point of {low} is (near) infinity in the image"
            if max(e1, e2) > math.sqrt(MIN_FOCAL_SENSITIVITY)
            else "both vanishing points are (near) infinity in the image (the optical axis "
            "is nearly perpendicular to the plane)"
        )
        raise DegenerateConfigurationError(
            f"focal_length cannot be estimated from {what}: {cause}, so the angle alone "
            "does not fix c"
        )
    return math.sqrt(roots[0])


def _no_root_cause(V1: FloatArray, V2: FloatArray, names: tuple[str, str]) -> str:
    """Why no real c gives the angle: a vanishing point at infinity, or the points."""
    for V, name in ((V1, names[0]), (V2, names[1])):
        if abs(V[2]) <= 1e-12:
            return (
                f"the vanishing point of {name} is (near) infinity in the image, so the "
                "angle alone does not fix c"
            )
    return (
        "no real focal length gives it (c^2 <= 0; for a right angle the vanishing points "
        "lie on the same side of the principal point)"
    )


def rotation_from_vanishing_points(
    point_1: ArrayLike, point_2: ArrayLike, focal_length: float
) -> FloatArray:
    """R (object <- photo frame) of the plane frame of two oriented vanishing points.

    The object frame has X along direction 1 (P1 -> P2), Z along the normal
    ``d1 x d2`` of the plane and Y = Z x X in the plane (towards P4 for a right angle),
    so ``R = [e1, e2, e3]^T`` with e_i its axes in the photo camera frame.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._camera_vanishing import rotation_from_vanishing_points
    >>> R = rotation_from_vanishing_points([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 100.0)
    >>> R + 0.0  # a frontal plane: the identity
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    d1 = direction_of_vanishing_point(point_1, focal_length)
    d2 = direction_of_vanishing_point(point_2, focal_length)
    e3 = _cross3(d1, d2)
    n3 = float(np.linalg.norm(e3))
    if n3 < 1e-12:
        raise DegenerateConfigurationError(
            "the two vanishing points coincide, so they do not span a plane"
        )
    e3 /= n3
    return np.stack([d1, _cross3(e3, d1), e3])


# --------------------------------------------------------------------------------------
# the vanishing-point fit of _lines.fit_vanishing_point
# --------------------------------------------------------------------------------------
def _tangent_basis(V: FloatArray) -> FloatArray:
    """An orthonormal basis (3, 2) of the plane perpendicular to the unit vector V."""
    e = np.zeros(3)
    e[int(np.argmin(np.abs(V)))] = 1.0  # the axis farthest from V
    u = e - (e @ V) * V
    u /= math.sqrt(float(u @ u))
    w = _cross3(V, u)
    return np.array([[u[0], w[0]], [u[1], w[1]], [u[2], w[2]]])


def _cross3(p: FloatArray, q: FloatArray) -> FloatArray:
    """p x q (..., 3) written out (numpy's general cross costs more on a few vectors)."""
    c0 = p[..., 1] * q[..., 2] - p[..., 2] * q[..., 1]
    out = np.empty((*np.shape(c0), 3))
    out[..., 0] = c0
    out[..., 1] = p[..., 2] * q[..., 0] - p[..., 0] * q[..., 2]
    out[..., 2] = p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]
    return out


def _residuals_and_jacobians(
    V: FloatArray, t: FloatArray, ends: FloatArray, mid: FloatArray, normal: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Endpoint distances r (N, 2) from the lines ``l_k = V x (m_k + t_k n_k)``, and their
    derivatives by V (N, 2, 3) and by t_k (N, 2), each product written out by components
    (N is a handful: numpy's general cross and einsum cost more than the arithmetic)."""
    a, b, c = float(V[0]), float(V[1]), float(V[2])
    px, py = mid[:, 0] + t * normal[:, 0], mid[:, 1] + t * normal[:, 1]  # p = (px, py, 1)
    l0, l1, l2 = b - c * py, c * px - a, a * py - b * px  # l = V x p
    h = np.hypot(l0, l1)
    ex, ey = ends[..., 0], ends[..., 1]  # (N, 2): the endpoints e = (ex, ey, 1)
    g = ex * l0[:, None] + ey * l1[:, None] + l2[:, None]
    r = g / h[:, None]
    # dr/dl = e / h - g / h^3 (l0, l1, 0); dl/dV = -[p]x; dl/dt = V x (n, 0)
    k = g / (h**3)[:, None]
    d0 = ex / h[:, None] - k * l0[:, None]
    d1 = ey / h[:, None] - k * l1[:, None]
    d2 = 1.0 / h[:, None] + 0.0 * ex
    px, py = px[:, None], py[:, None]
    JV = np.empty((*ex.shape, 3))
    JV[..., 0] = -d1 + d2 * py
    JV[..., 1] = d0 - d2 * px
    JV[..., 2] = -d0 * py + d1 * px
    nx, ny = normal[:, :1], normal[:, 1:]
    Jt = d0 * (-c * ny) + d1 * (c * nx) + d2 * (a * ny - b * nx)
    return r, JV, Jt


def _linear_vanishing_point(ends: FloatArray) -> FloatArray:
    """The unit V minimising ``sum (l_k . V)^2`` over the segments' normalised lines."""
    e = np.concatenate([ends, np.ones((*ends.shape[:2], 1))], axis=-1)
    lines = _cross3(e[:, 0], e[:, 1])
    lines /= np.hypot(lines[:, 0], lines[:, 1])[:, None]
    _, _, vt = np.linalg.svd(lines)
    return np.asarray(vt[-1], dtype=np.float64)


def _gauss_newton(
    ends: FloatArray, name: str
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """V (unit), its cofactor (3, 3), residuals (N, 2) and iterations, in the conditioned
    frame. The line offsets t_k are eliminated from the normal equations (Schur
    complement: each t_k touches only its own two distances)."""
    mid = ends.mean(axis=1)
    d = ends[:, 1] - ends[:, 0]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=-1) / np.hypot(d[:, 0], d[:, 1])[:, None]
    V = _linear_vanishing_point(ends)
    t = np.zeros(len(ends))
    for iteration in range(1, _MAX_ITERATIONS + 1):  # noqa: B007 (returned)
        B = _tangent_basis(V)
        r, JV, Jt, Ntt, NVt, N_red = _reduced_normals(V, t, ends, mid, normal, B)
        if np.any(Ntt < 1e-300):
            raise DegenerateConfigurationError(
                f"{name}: a segment is perpendicular to the direction of the vanishing point"
            )
        bt = np.sum(Jt * r, axis=-1)
        b_red = JV.reshape(-1, 2).T @ r.reshape(-1) - (bt / Ntt) @ NVt
        if not _condition_2x2(N_red) < 1e12:
            raise DegenerateConfigurationError(
                f"{name}: the segments lie on one image line, so they do not fix a vanishing point"
            )
        delta = -np.linalg.solve(N_red, b_red)
        dt = -(bt + NVt @ delta) / Ntt
        V = V + B @ delta
        V /= math.sqrt(float(V @ V))
        t = t + dt
        if np.max(np.abs(delta)) < 1e-14 and np.max(np.abs(dt)) < 1e-13:
            break
    else:
        raise DegenerateConfigurationError(
            f"{name}: the vanishing point fit did not converge in {_MAX_ITERATIONS} iterations"
        )
    B = _tangent_basis(V)
    r, *_, N_red = _reduced_normals(V, t, ends, mid, normal, B)
    return V, B @ np.linalg.inv(N_red) @ B.T, r, t, iteration


def _reduced_normals(
    V: FloatArray,
    t: FloatArray,
    ends: FloatArray,
    mid: FloatArray,
    normal: FloatArray,
    B: FloatArray,
) -> tuple[FloatArray, ...]:
    """r (N, 2), dr/d(tangent step) (N, 2, 2), dr/dt (N, 2), the diagonal normals of the
    offsets (N,), their coupling with the step (N, 2) and the 2 x 2 normals of the step
    with the offsets eliminated (Schur complement)."""
    r, JV3, Jt = _residuals_and_jacobians(V, t, ends, mid, normal)
    JV = JV3 @ B  # (N, 2, 2)
    Ntt = np.sum(Jt * Jt, axis=-1)
    NVt = np.sum(JV * Jt[..., None], axis=1)
    flat = JV.reshape(-1, 2)
    N_red = flat.T @ flat - (NVt / Ntt[:, None]).T @ NVt
    return r, JV, Jt, Ntt, NVt, N_red


def _condition_2x2(N: FloatArray) -> float:
    """The condition number of a symmetric 2 x 2 matrix (ratio of its |eigenvalues|), as
    ``np.linalg.cond``; NaN entries raise LinAlgError as its SVD does."""
    if not np.isfinite(N).all() and np.isnan(N).any():
        raise np.linalg.LinAlgError("the normal equations hold NaN")
    mean, half = 0.5 * (N[0, 0] + N[1, 1]), 0.5 * (N[0, 0] - N[1, 1])
    radius = math.hypot(half, N[0, 1])
    big, small = abs(mean) + radius, abs(abs(mean) - radius)
    return big / small if small > 0 else math.inf
