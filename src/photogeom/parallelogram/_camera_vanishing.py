"""The camera from two vanishing points: the direction of a vanishing point, the focal
length that makes two directions meet at a known angle, and the rotation of their plane
frame (van den Heuvel 1997, eqs. 18-19 written with the vanishing points).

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
    e3 = np.cross(d1, d2)
    n3 = float(np.linalg.norm(e3))
    if n3 < 1e-12:
        raise DegenerateConfigurationError(
            "the two vanishing points coincide, so they do not span a plane"
        )
    e3 /= n3
    return np.stack([d1, np.cross(e3, d1), e3])
