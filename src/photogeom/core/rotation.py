"""Rotations: omega-phi-kappa angles, matrices, Cayley (eq. 24 of van den Heuvel 1997),
unit quaternions and rotation vectors (OpenCV's ``rvec``).

Convention (docs/conventions.md): ``R = R_omega @ R_phi @ R_kappa`` rotates photo-frame
vectors into object space, ``X - X0 = lambda * R @ (x, y, -c)``. All functions are batched
over leading dimensions and work in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import InputError

__all__ = [
    "cayley_from_matrix",
    "check_rotation_matrix",
    "matrix_from_cayley",
    "matrix_from_opk",
    "matrix_from_quaternion",
    "matrix_from_rotvec",
    "opk_from_matrix",
    "quaternion_from_matrix",
    "rotvec_from_matrix",
    "skew",
]


def skew(v: ArrayLike) -> FloatArray:
    """Cross-product matrix: ``skew(v) @ a == cross(v, a)``; v shape (..., 3) -> (..., 3, 3).

    Examples
    --------
    >>> from photogeom.core.rotation import skew
    >>> skew([1.0, 2.0, 3.0]) @ [0.0, 0.0, 1.0]  # = cross((1, 2, 3), (0, 0, 1))
    array([ 2., -1.,  0.])
    """
    v = as_array(v, "v", (3,))
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def matrix_from_opk(opk: ArrayLike) -> FloatArray:
    """Rotation matrix ``R = R_omega R_phi R_kappa`` from angles in radians.

    Parameters
    ----------
    opk : array-like, shape (..., 3)
        omega, phi, kappa in radians.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> R = matrix_from_opk([0.0, 0.0, np.pi / 2])  # kappa = 90 degrees
    >>> (R @ [1.0, 0.0, 0.0]).round(12) + 0.0
    array([0., 1., 0.])
    >>> matrix_from_opk(np.zeros((5, 3))).shape  # batched
    (5, 3, 3)
    """
    opk = as_array(opk, "opk", (3,))
    so, sp, sk = np.sin(opk[..., 0]), np.sin(opk[..., 1]), np.sin(opk[..., 2])
    co, cp, ck = np.cos(opk[..., 0]), np.cos(opk[..., 1]), np.cos(opk[..., 2])
    R = np.empty((*opk.shape[:-1], 3, 3))
    R[..., 0, 0] = cp * ck
    R[..., 0, 1] = -cp * sk
    R[..., 0, 2] = sp
    R[..., 1, 0] = co * sk + so * sp * ck
    R[..., 1, 1] = co * ck - so * sp * sk
    R[..., 1, 2] = -so * cp
    R[..., 2, 0] = so * sk - co * sp * ck
    R[..., 2, 1] = so * ck + co * sp * sk
    R[..., 2, 2] = co * cp
    return R


def check_rotation_matrix(R: ArrayLike, name: str = "R", tol: float = 1e-6) -> FloatArray:
    """Return ``R`` as float64 of shape (..., 3, 3) after checking it is a proper rotation.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import check_rotation_matrix
    >>> check_rotation_matrix(np.eye(3)).shape
    (3, 3)
    >>> check_rotation_matrix(np.diag([1.0, 1.0, -1.0]))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: R: ...
    """
    R = as_array(R, name, (3, 3))
    err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-2, -1))
    if np.any(err > tol) or (_det3(R) < 0 if R.shape == (3, 3) else np.any(np.linalg.det(R) < 0)):
        raise InputError(f"{name}: not a rotation matrix (orthonormal with det +1)")
    return R


def _det3(R: FloatArray) -> float:
    """The determinant of one 3 x 3 matrix by its first row's cofactors (LAPACK's LU
    costs more than the matrix): only its sign is asked, +-1 for an orthonormal R."""
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def opk_from_matrix(R: ArrayLike, *, check: bool = True) -> FloatArray:
    """omega, phi, kappa in radians, shape (..., 3), from ``R`` (inverse of matrix_from_opk).

    phi is in [-pi/2, pi/2]; at phi = +-pi/2 (gimbal lock) kappa is set to 0. ``check=False``
    skips the test that ``R`` is a rotation (for rotations made by a solver, a batch of which
    costs more to test than to convert); a NaN matrix gives NaN angles.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
    >>> opk_from_matrix(matrix_from_opk([0.1, -0.2, 0.3])).round(12)
    array([ 0.1, -0.2,  0.3])
    >>> opk_from_matrix(np.full((3, 3), np.nan), check=False)
    array([nan, nan, nan])
    """
    R = check_rotation_matrix(R) if check else np.asarray(R, dtype=np.float64)
    phi = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    omega = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    kappa = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    lock = np.hypot(R[..., 0, 0], R[..., 0, 1]) < 1e-12
    if np.any(lock):
        omega = np.where(lock, np.arctan2(R[..., 2, 1], R[..., 1, 1]), omega)
        kappa = np.where(lock, 0.0, kappa)
    return np.stack([omega, phi, kappa], axis=-1)


def matrix_from_cayley(q: ArrayLike) -> FloatArray:
    """Eq. (24): ``R = (I - S)^-1 (I + S)`` with ``S = skew(q)``.

    ``q`` (shape (..., 3)) holds the "normalised quaternion elements": the rotation axis
    times tan(angle / 2). Closed form: ``R = I + 2 (S + S^2) / (1 + q.q)``.

    Examples
    --------
    >>> from photogeom.core.rotation import cayley_from_matrix, matrix_from_cayley
    >>> R = matrix_from_cayley([0.0, 0.0, 1.0])  # tan(angle / 2) = 1: 90 degrees about z
    >>> R.round(12) + 0.0
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    >>> cayley_from_matrix(R).round(12) + 0.0
    array([0., 0., 1.])
    """
    q = as_array(q, "q", (3,))
    S = skew(q)
    qq = np.sum(q * q, axis=-1)[..., None, None]
    return np.eye(3) + 2.0 * (S + S @ S) / (1.0 + qq)


def cayley_from_matrix(R: ArrayLike) -> FloatArray:
    """Inverse of :func:`matrix_from_cayley`; undefined (error) for 180-degree rotations.

    Examples
    --------
    >>> from photogeom.core.rotation import cayley_from_matrix, matrix_from_opk
    >>> cayley_from_matrix(matrix_from_opk([0.2, 0.0, 0.0])).round(6)  # tan(0.1) about x
    array([0.100335, 0.      , 0.      ])
    """
    R = check_rotation_matrix(R)
    trace = np.trace(R, axis1=-2, axis2=-1)
    if np.any(1.0 + trace < 1e-9):
        raise InputError("R: the Cayley form does not exist for a rotation by 180 degrees")
    vee = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return vee / (1.0 + trace)[..., None]


def matrix_from_quaternion(q: ArrayLike) -> FloatArray:
    """Rotation matrix from quaternions (w, x, y, z), shape (..., 4); normalised first.

    Examples
    --------
    >>> from photogeom.core.rotation import matrix_from_quaternion
    >>> matrix_from_quaternion([2.0, 0.0, 0.0, 0.0])  # normalised first: the identity
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    q = as_array(q, "q", (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise InputError("q: the zero quaternion is not a rotation")
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quaternion_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternions (w, x, y, z) with w >= 0, shape (..., 4), from rotation matrices.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_opk, quaternion_from_matrix
    >>> quaternion_from_matrix(matrix_from_opk([0.0, 0.0, np.pi / 2])).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    R = check_rotation_matrix(R)
    # Shepperd's method: pick the best-conditioned of the four formulas per matrix.
    d = np.stack(
        [
            np.trace(R, axis1=-2, axis2=-1),
            R[..., 0, 0],
            R[..., 1, 1],
            R[..., 2, 2],
        ],
        axis=-1,
    )
    k = np.argmax(d, axis=-1)
    q = np.empty((*R.shape[:-2], 4))
    r = R
    cands = [
        np.stack(
            [
                1 + d[..., 0],
                r[..., 2, 1] - r[..., 1, 2],
                r[..., 0, 2] - r[..., 2, 0],
                r[..., 1, 0] - r[..., 0, 1],
            ],
            -1,
        ),
        np.stack(
            [
                r[..., 2, 1] - r[..., 1, 2],
                1 + 2 * r[..., 0, 0] - d[..., 0],
                r[..., 0, 1] + r[..., 1, 0],
                r[..., 0, 2] + r[..., 2, 0],
            ],
            -1,
        ),
        np.stack(
            [
                r[..., 0, 2] - r[..., 2, 0],
                r[..., 0, 1] + r[..., 1, 0],
                1 + 2 * r[..., 1, 1] - d[..., 0],
                r[..., 1, 2] + r[..., 2, 1],
            ],
            -1,
        ),
        np.stack(
            [
                r[..., 1, 0] - r[..., 0, 1],
                r[..., 0, 2] + r[..., 2, 0],
                r[..., 1, 2] + r[..., 2, 1],
                1 + 2 * r[..., 2, 2] - d[..., 0],
            ],
            -1,
        ),
    ]
    for i, c in enumerate(cands):
        q = np.where((k == i)[..., None], c, q)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def matrix_from_rotvec(rvec: ArrayLike) -> FloatArray:
    """Rodrigues' formula: rotation vectors (axis times angle, shape (..., 3)) to matrices.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_rotvec
    >>> (matrix_from_rotvec([0.0, 0.0, np.pi / 2]) @ [1.0, 0.0, 0.0]).round(12) + 0.0
    array([0., 1., 0.])
    """
    rvec = as_array(rvec, "rvec", (3,))
    theta = np.linalg.norm(rvec, axis=-1)[..., None, None]
    K = skew(rvec)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def rotvec_from_matrix(R: ArrayLike) -> FloatArray:
    """Rotation vectors (shape (..., 3)) from rotation matrices, via quaternions (stable at 180).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_rotvec, rotvec_from_matrix
    >>> rotvec_from_matrix(matrix_from_rotvec([0.3, -0.1, 0.2])).round(12)
    array([ 0.3, -0.1,  0.2])
    >>> rotvec_from_matrix(np.diag([1.0, -1.0, -1.0])).round(6) + 0.0  # 180 degrees about x
    array([3.141593, 0.      , 0.      ])
    """
    q = quaternion_from_matrix(R)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    scale = np.where(s < 1e-12, 2.0, angle / np.where(s < 1e-12, 1.0, s))
    return q[..., 1:] * scale[..., None]
