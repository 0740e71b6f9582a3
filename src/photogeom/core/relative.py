"""Relative orientation of two frame cameras by least squares from homologous image points.

The observation is the coplanarity condition ``b . (d_1 x d_2) = 0`` of the base ``b`` and
the two rays ``d_i = R_i (x_i - x_h,i, y_i - y_h,i, -c_i)`` (Grabmaier (ITC), eq. (2)), divided so
that it is the distance of image point 2 from the epipolar line of image point 1, in the
units of the photo coordinates: the y-parallax. For the normal case (base along x, no
rotations) it is exactly ``y_2 - y_1``; it is what an operator of an analogue plotter
removes by turning the orientation elements.

Two sets of five unknowns, each with the usual datum:

* **dependent pair**: camera 1 stays as given; unknowns ``by, bz`` (the base components,
  ``bx`` fixed: the scale) and ``omega, phi, kappa`` of camera 2;
* **independent pair**: the base stays as given; unknowns ``phi, kappa`` of camera 1
  (``omega_1`` fixed: the rotation about the base) and ``omega, phi, kappa`` of camera 2.

Angles are the absolute omega-phi-kappa (radians) of the cameras in object space, so the
result can be read directly as corrected restitution parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.core.validation import as_array, check_choice
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "PAIRS",
    "PARAMETER_NAMES",
    "RelativeOrientation",
    "relative_orientation",
    "y_parallaxes",
]

PAIRS: tuple[str, ...] = ("dependent", "independent")
#: The unknowns of each pair, in the order of ``RelativeOrientation.parameters``.
PARAMETER_NAMES: dict[str, tuple[str, ...]] = {
    "dependent": ("by", "bz", "omega2", "phi2", "kappa2"),
    "independent": ("phi1", "kappa1", "omega2", "phi2", "kappa2"),
}
MIN_POINTS = 6


@dataclass(frozen=True)
class RelativeOrientation:
    """The adjusted relative orientation.

    Attributes
    ----------
    camera1, camera2 : FrameCamera
        The cameras with the adjusted orientation (interior orientation unchanged).
    pair : str
        "dependent" or "independent".
    names : tuple of str, length 5
        The unknowns (see :data:`PARAMETER_NAMES`).
    parameters : ndarray, shape (5,)
        Their adjusted values: base components in metres (object units), angles in radians.
    corrections : ndarray, shape (5,)
        Adjusted minus initial values.
    residuals : ndarray, shape (N,)
        The remaining y-parallaxes, in the units of the photo coordinates.
    sigma0 : float
        ``sqrt(r^T r / (N - 5))``, photo-coordinate units.
    covariance : ndarray, shape (5, 5)
        ``sigma0^2 (A^T A)^-1`` of the parameters.
    iterations : int
        Gauss-Newton iterations used.

    The pair in the vocabulary of the parallelogram method's relative orientation
    (:class:`photogeom.parallelogram.ParallelogramRelativeOrientation`, van den Heuvel
    (1997), eq. (27)): :attr:`rotation_matrix` turns camera 2's photo frame into camera 1's,
    :attr:`base` is projection centre 2 in camera 1's photo frame (docs/conventions.md).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera, relative_orientation
    >>> rng = np.random.default_rng(1)
    >>> ground = np.c_[rng.uniform(-50.0, 150.0, (12, 2)), rng.uniform(0.0, 20.0, 12)]
    >>> cam1 = FrameCamera(0.15, [0.0, 0.0, 300.0], np.eye(3))
    >>> cam2 = FrameCamera.from_opk(0.15, [100.0, 2.0, 299.0], [0.01, -0.02, 0.03])
    >>> guess = FrameCamera(0.15, [100.0, 0.0, 300.0], np.eye(3))  # the normal case
    >>> ro = relative_orientation(cam1, cam1.project(ground), guess, cam2.project(ground))
    >>> ro.pair, ro.names[:2], ro.iterations > 0
    ('dependent', ('by', 'bz'), True)
    >>> ro.base.round(6), ro.rotation_matrix.shape
    (array([100.,   2.,  -1.]), (3, 3))
    """

    camera1: FrameCamera
    camera2: FrameCamera
    pair: str
    names: tuple[str, ...]
    parameters: FloatArray
    corrections: FloatArray
    residuals: FloatArray
    sigma0: float
    covariance: FloatArray
    iterations: int

    @property
    def standard_deviations(self) -> FloatArray:
        """Square roots of the covariance diagonal, shape (5,)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def rotation_matrix(self) -> FloatArray:
        """``R_1^T R_2``, shape (3, 3): camera 2's photo frame into camera 1's."""
        R1 = self.camera1.rotation_matrix
        return np.asarray(R1.T @ self.camera2.rotation_matrix, dtype=np.float64)

    @property
    def base(self) -> FloatArray:
        """``R_1^T (X0_2 - X0_1)``, shape (3,): projection centre 2 in camera 1's photo
        frame, object units (metres)."""
        d = self.camera2.projection_centre - self.camera1.projection_centre
        return np.asarray(self.camera1.rotation_matrix.T @ d, dtype=np.float64)


def _image_vectors(camera: FrameCamera, photo: FloatArray) -> FloatArray:
    c = float(camera.principal_distance)
    v = np.empty((photo.shape[0], 3))
    v[:, :2] = photo - camera.principal_point
    v[:, 2] = -c
    return v


def _parallaxes(
    base: FloatArray, R1: FloatArray, R2: FloatArray, p1: FloatArray, p2: FloatArray
) -> FloatArray:
    """Signed distances (..., N) of image points 2 from the epipolar lines of points 1.

    ``base`` (..., 3), ``R1``, ``R2`` (..., 3, 3) may carry a batch of K trial
    orientations (for the Jacobian); ``p1``, ``p2`` (N, 3) are the image vectors.
    """
    d1 = p1 @ np.swapaxes(R1, -1, -2)
    b = base[..., None, :]
    # n = b x d1: the normal of the epipolar plane, in object space
    n = np.stack(
        [
            b[..., 1] * d1[..., 2] - b[..., 2] * d1[..., 1],
            b[..., 2] * d1[..., 0] - b[..., 0] * d1[..., 2],
            b[..., 0] * d1[..., 1] - b[..., 1] * d1[..., 0],
        ],
        axis=-1,
    )
    n2 = n @ R2  # ... in camera 2's photo frame
    num = (n2 * p2).sum(axis=-1)  # = b . (d1 x d2): the coplanarity condition
    den = np.hypot(n2[..., 0], n2[..., 1])
    sign = np.where(base[..., :1] >= 0, 1.0, -1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(sign * num / den, dtype=np.float64)


def y_parallaxes(
    camera1: FrameCamera, photo1: ArrayLike, camera2: FrameCamera, photo2: ArrayLike
) -> FloatArray:
    """The y-parallaxes (N,) of homologous points: their distance from the epipolar line.

    Parameters
    ----------
    camera1, camera2 : FrameCamera
        Single cameras (no batch dimensions).
    photo1, photo2 : array-like, shape (N, 2)
        Photo coordinates, in the units of the principal distances.

    Returns
    -------
    ndarray, shape (N,)
        Signed distance of each point of image 2 from the epipolar line of its partner in
        image 1, photo units; ``y_2 - y_1`` in the normal case (base along +x).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera
    >>> from photogeom.core.relative import y_parallaxes
    >>> cam1 = FrameCamera(0.15, [0.0, 0.0, 0.0], np.eye(3))
    >>> cam2 = FrameCamera(0.15, [1.0, 0.0, 0.0], np.eye(3))  # the normal case
    >>> y_parallaxes(cam1, [[0.01, 0.02]], cam2, [[-0.03, 0.0205]]).round(12)  # y2 - y1
    array([0.0005])
    """
    _check_camera(camera1, "camera1")
    _check_camera(camera2, "camera2")
    p1, p2 = _check_points(photo1, photo2, minimum=1)
    base = camera2.projection_centre - camera1.projection_centre
    if not np.any(base):
        raise DegenerateConfigurationError("the projection centres coincide: no base")
    r = _parallaxes(
        base,
        camera1.rotation_matrix,
        camera2.rotation_matrix,
        _image_vectors(camera1, p1),
        _image_vectors(camera2, p2),
    )
    if not np.all(np.isfinite(r)):
        raise DegenerateConfigurationError(
            "an image point lies on the base line (an epipole), so its y-parallax is undefined"
        )
    return r


def _check_camera(camera: FrameCamera, name: str) -> None:
    if not isinstance(camera, FrameCamera):
        raise InputError(f"{name}: expected a FrameCamera, got {type(camera).__name__}")
    if camera.rotation_matrix.ndim != 2:
        raise InputError(
            f"{name}: expected a single camera, got batch shape {camera.rotation_matrix.shape[:-2]}"
        )


def _check_points(
    photo1: ArrayLike, photo2: ArrayLike, minimum: int
) -> tuple[FloatArray, FloatArray]:
    p1 = as_array(photo1, "photo1", (None, 2))
    p2 = as_array(photo2, "photo2", (None, 2))
    if p1.ndim != 2 or p2.ndim != 2:
        raise InputError(f"photo1, photo2: expected shape (N, 2), got {p1.shape} and {p2.shape}")
    if p1.shape != p2.shape:
        raise InputError(f"photo1 and photo2: shapes differ, {p1.shape} and {p2.shape}")
    if p1.shape[0] < minimum:
        raise InputError(
            f"photo1, photo2: relative orientation needs at least {minimum} point pairs "
            f"(5 unknowns and one redundant observation), got {p1.shape[0]}"
        )
    return p1, p2


def _check_options(max_iterations: int, tolerance: float) -> None:
    if not (isinstance(max_iterations, int | np.integer) and 1 <= max_iterations <= 1000):
        raise InputError(
            f"max_iterations: must be an integer from 1 to 1000, got {max_iterations!r}"
        )
    if not (isinstance(tolerance, float | int) and 0.0 < tolerance < 1.0):
        raise InputError(
            f"tolerance: must be a number between 0 and 1 (radians, or relative to the base), "
            f"got {tolerance!r}"
        )


class _Model:
    """The five unknowns of one pair and the y-parallaxes they give (the observations)."""

    def __init__(
        self,
        pair: str,
        camera1: FrameCamera,
        camera2: FrameCamera,
        v1: FloatArray,
        v2: FloatArray,
    ) -> None:
        self.pair, self.camera1, self.camera2, self.v1, self.v2 = pair, camera1, camera2, v1, v2
        self.base0 = camera2.projection_centre - camera1.projection_centre
        self.scale = float(np.linalg.norm(self.base0))
        if self.scale == 0.0:
            raise DegenerateConfigurationError("the projection centres coincide: there is no base")
        if pair == "dependent" and abs(self.base0[0]) < 1e-9 * self.scale:
            raise DegenerateConfigurationError(
                "dependent pair: the base component bx is zero, so it cannot fix the scale"
            )
        self.opk1 = opk_from_matrix(camera1.rotation_matrix)
        opk2 = opk_from_matrix(camera2.rotation_matrix)
        if pair == "dependent":
            self.x0 = np.array([self.base0[1], self.base0[2], *opk2])
        else:
            self.x0 = np.array([self.opk1[1], self.opk1[2], *opk2])
        # Steps of the numerical Jacobian: radians for angles, metres (relative to |b|)
        # for the base.
        self.h = np.full(5, 1e-6)
        if pair == "dependent":
            self.h[:2] = 1e-6 * self.scale

    def unpack(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Base (..., 3) and rotations (..., 3, 3) for parameter vectors x (..., 5)."""
        lead = x.shape[:-1]
        if self.pair == "dependent":
            base = np.concatenate([np.full((*lead, 1), self.base0[0]), x[..., :2]], axis=-1)
            R1 = np.broadcast_to(self.camera1.rotation_matrix, (*lead, 3, 3))
        else:
            base = np.broadcast_to(self.base0, (*lead, 3))
            R1 = matrix_from_opk(
                np.concatenate([np.full((*lead, 1), self.opk1[0]), x[..., :2]], axis=-1)
            )
        return base, R1, matrix_from_opk(x[..., 2:])

    def residual(self, x: FloatArray) -> FloatArray:
        return _parallaxes(*self.unpack(x), self.v1, self.v2)

    def jacobian(self, x: FloatArray) -> FloatArray:
        """Central differences, all ten trial vectors in one batched evaluation."""
        h = self.h
        steps = np.concatenate([np.diag(h), -np.diag(h)])
        r = self.residual(x + steps)  # (10, N)
        return ((r[:5] - r[5:]) / (2.0 * h[:, None])).T

    def correction_size(self, dx: ArrayLike) -> float:
        """The largest correction: radians, base components relative to ``|b|``."""
        base_scale = self.scale if self.pair == "dependent" else 1.0
        return float((np.abs(dx) / np.where(np.arange(5) < 2, base_scale, 1.0)).max())


def _gauss_newton(
    model: _Model, max_iterations: int, tolerance: float
) -> tuple[FloatArray, FloatArray, int]:
    """Adjusted parameters (5,), remaining y-parallaxes (N,) and the iterations used."""
    x = model.x0.copy()
    r = model.residual(x)
    for iterations in range(1, int(max_iterations) + 1):
        if not np.all(np.isfinite(r)):
            raise DegenerateConfigurationError(
                "an image point lies on the base line (an epipole), so its y-parallax is undefined"
            )
        A = model.jacobian(x)
        N = A.T @ A
        if np.linalg.cond(N) > 1e14:
            raise DegenerateConfigurationError(
                f"{model.pair} relative orientation: the normal matrix is singular (condition "
                f"{np.linalg.cond(N):.1e}); the points lie on a line or on a critical surface"
            )
        dx = np.linalg.solve(N, -A.T @ r)
        x = x + dx
        r = model.residual(x)
        if model.correction_size(dx) < tolerance:
            return x, r, iterations
    raise DegenerateConfigurationError(
        f"{model.pair} relative orientation did not converge in {max_iterations} iterations"
    )


def relative_orientation(
    camera1: FrameCamera,
    photo1: ArrayLike,
    camera2: FrameCamera,
    photo2: ArrayLike,
    *,
    pair: str = "dependent",
    max_iterations: int = 30,
    tolerance: float = 1e-12,
) -> RelativeOrientation:
    """Relative orientation by least squares (Gauss-Newton on the y-parallaxes).

    Parameters
    ----------
    camera1, camera2 : FrameCamera
        Initial approximations (single cameras). Their interior orientations and, for the
        dependent pair, camera 1 and the base component ``bx``, for the independent pair
        the base and ``omega_1``, are kept fixed.
    photo1, photo2 : array-like, shape (N, 2)
        Homologous photo coordinates (N >= 6), in the units of the principal distances.
    pair : {"dependent", "independent"}
    max_iterations : int
        Iterations before giving up.
    tolerance : float
        Stop when the largest correction is below this (radians, or relative to ``|b|``).

    Returns
    -------
    RelativeOrientation

    Raises
    ------
    InputError
        Bad shapes, fewer than 6 point pairs, an unknown ``pair``.
    DegenerateConfigurationError
        No base, a singular normal matrix (points on a line, a critical configuration, or
        a dependent pair with ``bx = 0``), or no convergence.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core import FrameCamera, relative_orientation
    >>> rng = np.random.default_rng(1)
    >>> ground = np.c_[rng.uniform(-50.0, 150.0, (12, 2)), rng.uniform(0.0, 20.0, 12)]
    >>> cam1 = FrameCamera(0.15, [0.0, 0.0, 300.0], np.eye(3))
    >>> cam2 = FrameCamera.from_opk(0.15, [100.0, 2.0, 299.0], [0.01, -0.02, 0.03])
    >>> guess = FrameCamera(0.15, [100.0, 0.0, 300.0], np.eye(3))  # the normal case
    >>> ro = relative_orientation(cam1, cam1.project(ground), guess, cam2.project(ground))
    >>> dict(zip(ro.names, ro.parameters.round(6).tolist()))
    {'by': 2.0, 'bz': -1.0, 'omega2': 0.01, 'phi2': -0.02, 'kappa2': 0.03}
    >>> bool(ro.sigma0 < 1e-12)  # exact observations
    True
    """
    check_choice(pair, "pair", PAIRS)
    _check_camera(camera1, "camera1")
    _check_camera(camera2, "camera2")
    p1, p2 = _check_points(photo1, photo2, minimum=MIN_POINTS)
    _check_options(max_iterations, tolerance)
    model = _Model(pair, camera1, camera2, _image_vectors(camera1, p1), _image_vectors(camera2, p2))
    x, r, iterations = _gauss_newton(model, max_iterations, tolerance)
    return _result(model, x, r, iterations)


def _result(model: _Model, x: FloatArray, r: FloatArray, iterations: int) -> RelativeOrientation:
    """The adjusted cameras, sigma0 and the covariance at the solution ``x``."""
    camera1, camera2, pair = model.camera1, model.camera2, model.pair
    A = model.jacobian(x)  # at the solution, for the covariance
    redundancy = r.shape[0] - 5
    sigma0 = float(np.sqrt(r @ r / redundancy))
    covariance = np.asarray(sigma0**2 * np.linalg.inv(A.T @ A), dtype=np.float64)
    base, R1, R2 = (np.array(a) for a in model.unpack(x))
    cam1 = FrameCamera(
        camera1.principal_distance, camera1.projection_centre, R1, camera1.principal_point
    )
    cam2 = FrameCamera(
        camera2.principal_distance,
        camera1.projection_centre + base,
        R2,
        camera2.principal_point,
    )
    return RelativeOrientation(
        camera1=cam1,
        camera2=cam2,
        pair=pair,
        names=PARAMETER_NAMES[pair],
        parameters=x,
        corrections=x - model.x0,
        residuals=r,
        sigma0=sigma0,
        covariance=covariance,
        iterations=iterations,
    )
