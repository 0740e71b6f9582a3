"""The relative orientation of two images of one parallelogram: van den Heuvel (1997),
section 7.

Each image gives its model by step 1 (eqs. 4, 5) in its own camera frame; the two models are
the same parallelogram, so ``X_m1 = base + lambda R X_m2`` (eq. 27) with lambda from the
widths and the heights (eq. 28), and R, base from the Cayley similarity of step 2
(eqs. 22-26). With ``adjust=True`` the 16 image coordinates are first adjusted so that both
models have the same width/height ratio (eq. 17) and angle (eqs. 18, 19).

This is the relative orientation *from a parallelogram*; the general one from homologous
points is :func:`photogeom.core.relative.relative_orientation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.adjustment import adjust_conditions, complex_step_jacobian
from photogeom.core.quadrilateral import check_quadrilateral
from photogeom.core.rotation import opk_from_matrix
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._shape_conditions import ShapeCondition, condition_values
from photogeom.parallelogram._step1 import (
    cos_angle_from_image,
    distance_ratios_volumetric,
    image_vectors,
    model_points,
    ratio_squared_from_image,
)
from photogeom.parallelogram._step2 import cayley_similarity

__all__ = [
    "ParallelogramRelativeOrientation",
    "parallelogram_relative_orientation",
    "relative_orientation_covariance",
]


@dataclass(frozen=True)
class ParallelogramRelativeOrientation:
    """Image 2 relative to image 1: ``X_m1 = base + scale_ratio * R @ X_m2`` (eq. 27).

    Attributes
    ----------
    rotation_matrix : ndarray, shape (..., 3, 3)
        Rotates camera-2 vectors into the camera-1 frame.
    base : ndarray, shape (..., 3)
        Projection centre of image 2 in the camera-1 frame, in model-1 units (|P1| = 1).
    base_direction : ndarray, shape (..., 3)
        ``base / |base|``.
    scale_ratio : ndarray, shape (...)
        lambda of eq. (28), from the adjusted observations when adjusted.
    scale_ratios : ndarray, shape (..., 2)
        lambda from the width and from the height before adjustment (eq. 28).
    adjusted : bool
        Whether the conditions (equal ratio and angle, eqs. 17, 19) were imposed.
    photo_points_1, photo_points_2 : ndarray, shape (..., 4, 2)
        The (adjusted) corners used.
    conditions : tuple of ShapeCondition
        The known shape imposed with them (on image 1, so on both).

    Examples
    --------
    >>> from photogeom.parallelogram import parallelogram_relative_orientation
    >>> xy1 = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> xy2 = [[-70, -65], [95, -45], [80, 75], [-55, 48]]
    >>> ro = parallelogram_relative_orientation(xy1, 200.0, xy2, 200.0)
    >>> type(ro).__name__, ro.rotation_matrix.shape, bool(ro.adjusted)
    ('ParallelogramRelativeOrientation', (3, 3), True)
    """

    rotation_matrix: FloatArray
    base: FloatArray
    base_direction: FloatArray
    scale_ratio: FloatArray
    scale_ratios: FloatArray
    adjusted: bool
    photo_points_1: FloatArray
    photo_points_2: FloatArray
    conditions: tuple[ShapeCondition, ...] = ()


def _sides(m: FloatArray) -> FloatArray:
    """|P1P2| and |P1P4| of models (..., 4, 3) -> (..., 2)."""
    return np.stack(
        [
            np.linalg.norm(m[..., 1, :] - m[..., 0, :], axis=-1),
            np.linalg.norm(m[..., 3, :] - m[..., 0, :], axis=-1),
        ],
        axis=-1,
    )


def _model(xy: FloatArray, c: FloatArray) -> FloatArray:
    h = image_vectors(xy, c)
    return model_points(distance_ratios_volumetric(h), h)


def parallelogram_relative_orientation(
    photo_points_1: ArrayLike,
    focal_length_1: ArrayLike,
    photo_points_2: ArrayLike,
    focal_length_2: ArrayLike,
    *,
    adjust: bool = True,
    sigma: ArrayLike = 1.0,
    conditions: tuple[ShapeCondition, ...] = (),
) -> ParallelogramRelativeOrientation:
    """Relative orientation from two images of one parallelogram (section 7).

    Parameters
    ----------
    photo_points_1, photo_points_2 : array-like, shape (..., 4, 2)
        Corners P1..P4 in both images (same order), photo coordinates.
    focal_length_1, focal_length_2 : array-like, shape (...)
    adjust : bool
        Impose that both models have the same width/height ratio (eq. 17) and angle
        (eq. 19) by a least-squares adjustment of the 16 coordinates (the paper's "optimum"),
        so that lambda is unique; otherwise lambda is the mean of the width and the height
        values of eq. (28).
    sigma : float or array-like
        Standard deviation of the coordinates (enters only the adjustment's test).
    conditions : tuple of ShapeCondition
        The known shape (e.g. a right angle), imposed in the same adjustment (``adjust``).

    Examples
    --------
    >>> from photogeom.parallelogram import parallelogram_relative_orientation
    >>> from photogeom.core.camera import FrameCamera
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> rect = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]], dtype=float)
    >>> cam1 = FrameCamera(1000.0, [2.0, -8.0, 6.0], matrix_from_opk(np.radians([50, 10, 5])))
    >>> cam2 = FrameCamera(1000.0, [6.0, -7.0, 6.0], matrix_from_opk(np.radians([50, 30, 8])))
    >>> ro = parallelogram_relative_orientation(
    ...     cam1.project(rect), 1000.0, cam2.project(rect), 1000.0, adjust=False)
    >>> R_true = cam1.rotation_matrix.T @ cam2.rotation_matrix
    >>> bool(np.allclose(ro.rotation_matrix, R_true)), np.round(ro.base_direction, 6)
    (True, array([ 0.997496,  0.069225, -0.014507]))
    """
    xy1 = check_quadrilateral(photo_points_1)
    xy2 = check_quadrilateral(photo_points_2)
    c1 = as_positive(focal_length_1, "focal_length_1")
    c2 = as_positive(focal_length_2, "focal_length_2")
    shape = np.broadcast_shapes(xy1.shape[:-2], xy2.shape[:-2], c1.shape, c2.shape)
    xy1 = np.broadcast_to(xy1, (*shape, 4, 2))
    xy2 = np.broadcast_to(xy2, (*shape, 4, 2))
    c1 = np.broadcast_to(c1, shape)
    c2 = np.broadcast_to(c2, shape)
    m1, m2 = _model(xy1, c1), _model(xy2, c2)

    ratios = _sides(m1) / _sides(m2)  # eq. (28), from the width and from the height
    if adjust:
        obs = np.concatenate([xy1.reshape(*shape, 8), xy2.reshape(*shape, 8)], axis=-1)
        fn = partial(_relative_conditions, conditions=conditions)
        res = adjust_conditions(obs, fn, params=(c1, c2), sigma=sigma)
        xy1 = res.adjusted[..., :8].reshape(*shape, 4, 2)
        xy2 = res.adjusted[..., 8:].reshape(*shape, 4, 2)
        m1, m2 = _model(xy1, c1), _model(xy2, c2)
        lam = np.mean(_sides(m1) / _sides(m2), axis=-1)
    else:
        lam = np.mean(ratios, axis=-1)
    R, base, lam_out = cayley_similarity(m2, m1, scale=lam)
    norm = np.linalg.norm(base, axis=-1, keepdims=True)
    if np.any(norm <= 1e-12):
        raise DegenerateConfigurationError(
            "second_image: both images were taken from the same point (zero base)"
        )
    return ParallelogramRelativeOrientation(
        rotation_matrix=R,
        base=base,
        base_direction=base / norm,
        scale_ratio=lam_out,
        scale_ratios=ratios,
        adjusted=adjust,
        photo_points_1=xy1,
        photo_points_2=xy2,
        conditions=tuple(conditions) if adjust else (),
    )


def _relative_outputs(
    obs: FloatArray, c1: FloatArray, c2: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """omega-phi-kappa (deg), base, base direction and scale ratio of the relative
    orientation of flattened corner pairs obs (m, 16), without adjustment."""
    ro = parallelogram_relative_orientation(
        obs[:, :8].reshape(-1, 4, 2), c1, obs[:, 8:].reshape(-1, 4, 2), c2, adjust=False
    )
    return (
        np.degrees(opk_from_matrix(ro.rotation_matrix)),
        ro.base,
        ro.base_direction,
        ro.scale_ratio,
    )


def relative_orientation_covariance(
    relative: ParallelogramRelativeOrientation,
    focal_length_1: ArrayLike,
    focal_length_2: ArrayLike,
    *,
    sigma: ArrayLike = 1.0,
) -> dict[str, FloatArray]:
    """Covariances of the outputs of :func:`parallelogram_relative_orientation` (section 7).

    The 16 image coordinates have the covariance ``sigma^2 I``. When the conditions of
    equal ratio and angle (eqs. 17, 19) were imposed, the adjusted coordinates have, to
    first order, ``sigma^2 (I - B^T (B B^T)^-1 B)`` with B (2, 16) the conditions'
    Jacobian at the adjusted coordinates (the condition adjustment is the orthogonal
    projection onto their tangent space). This is propagated to the outputs through
    their Jacobian by central differences (step 1e-6 of the largest coordinate).

    Only for the adjusted orientation (``adjust=True``, the default): without the
    adjustment the two models differ in shape and the outputs were seen to be too
    nonlinear in the coordinates for a first-order covariance (Monte Carlo variances up to
    20 % off at 0.03 px), so it is refused.

    Parameters
    ----------
    relative : ParallelogramRelativeOrientation
        The result of :func:`parallelogram_relative_orientation` with ``adjust=True``, leading shape
        (...).
    focal_length_1, focal_length_2 : array-like, shape (...)
        The focal lengths it was computed with.
    sigma : float or array-like, shape (...)
        Standard deviation of each image coordinate (photo units).

    Returns
    -------
    dict
        ``"omega_phi_kappa_deg"`` (..., 3, 3) in deg^2, ``"base"`` and
        ``"base_direction"`` (..., 3, 3) in (model-1 units)^2, ``"scale_ratio"`` (...).

    Examples
    --------
    >>> from photogeom.parallelogram import (
    ...     parallelogram_relative_orientation, relative_orientation_covariance)
    >>> xy1 = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> xy2 = [[-70, -65], [95, -45], [80, 75], [-55, 48]]
    >>> ro = parallelogram_relative_orientation(xy1, 200.0, xy2, 200.0)
    >>> cov = relative_orientation_covariance(ro, 200.0, 200.0, sigma=0.5)
    >>> sorted(cov), cov['base'].shape
    (['base', 'base_direction', 'omega_phi_kappa_deg', 'scale_ratio'], (3, 3))
    """
    if not relative.adjusted:
        raise InputError(
            "relative: the covariance is stated for the adjusted relative orientation only "
            "(adjust=True)"
        )
    xy1 = as_array(relative.photo_points_1, "photo_points_1", (4, 2))
    xy2 = as_array(relative.photo_points_2, "photo_points_2", (4, 2))
    shape = xy1.shape[:-2]
    n = int(np.prod(shape, dtype=np.int64))
    c1 = np.broadcast_to(as_positive(focal_length_1, "focal_length_1"), shape).reshape(n)
    c2 = np.broadcast_to(as_positive(focal_length_2, "focal_length_2"), shape).reshape(n)
    s = np.broadcast_to(as_positive(sigma, "sigma"), shape).reshape(n)
    obs = np.concatenate([xy1.reshape(n, 8), xy2.reshape(n, 8)], axis=-1)
    Q = (s**2)[:, None, None] * _adjusted_projection(obs, c1, c2, relative.conditions)
    cov: dict[str, FloatArray] = {}
    for key, J in _output_jacobians(obs, c1, c2).items():
        C = J @ Q @ np.swapaxes(J, -1, -2)
        cov[key] = C[:, 0, 0].reshape(shape) if key == "scale_ratio" else C.reshape(*shape, 3, 3)
    return cov


def _adjusted_projection(
    obs: FloatArray, c1: FloatArray, c2: FloatArray, conditions: tuple[ShapeCondition, ...]
) -> FloatArray:
    """``I - B^T (B B^T)^-1 B`` (n, 16, 16) with B the Jacobian of the conditions of equal
    (and known) shape at the adjusted coordinates obs (n, 16)."""
    fn = partial(_relative_conditions, conditions=conditions)
    B = complex_step_jacobian(fn, obs, (c1, c2))[1]  # (n, 2 + k, 16)
    BBt = B @ np.swapaxes(B, -1, -2)
    cond = np.linalg.cond(BBt)
    if np.any(~np.isfinite(cond) | (cond > 1e14)):
        raise DegenerateConfigurationError(
            "the conditions of equal shape are dependent: the covariance is not defined"
        )
    return np.asarray(np.eye(16) - np.swapaxes(B, -1, -2) @ np.linalg.solve(BBt, B))


def _output_jacobians(obs: FloatArray, c1: FloatArray, c2: FloatArray) -> dict[str, FloatArray]:
    """Jacobians (n, k, 16) of the outputs by central differences (step 1e-6 of the largest
    coordinate; angle differences wrapped to +-180 degrees)."""
    n = len(obs)
    h = 1e-6 * np.max(np.abs(obs), axis=-1)  # (n,)
    steps = h[:, None, None] * np.eye(16)  # (n, 16, 16)
    plus = (obs[:, None, :] + steps).reshape(-1, 16)
    minus = (obs[:, None, :] - steps).reshape(-1, 16)
    cc1, cc2 = np.repeat(c1, 16), np.repeat(c2, 16)
    outs_p = _relative_outputs(plus, cc1, cc2)
    outs_m = _relative_outputs(minus, cc1, cc2)
    jacobians: dict[str, FloatArray] = {}
    keys = ("omega_phi_kappa_deg", "base", "base_direction", "scale_ratio")
    for key, a, b in zip(keys, outs_p, outs_m, strict=True):
        d = a - b
        if key == "omega_phi_kappa_deg":
            d = (d + 180.0) % 360.0 - 180.0
        d = d.reshape(n, 16, -1)
        jacobians[key] = np.swapaxes(d / (2.0 * h[:, None, None]), -1, -2)
    return jacobians


def _relative_conditions(
    obs: NDArray[np.complex128],
    k1: FloatArray,
    k2: FloatArray,
    conditions: tuple[ShapeCondition, ...] = (),
) -> NDArray[np.complex128]:
    """Equal width/height ratio (eq. 17) and angle (eqs. 18, 19) in both images, and the
    known shape (eqs. 17-19) in image 1."""
    a = obs[..., :8].reshape(*obs.shape[:-1], 4, 2)
    b = obs[..., 8:].reshape(*obs.shape[:-1], 4, 2)
    equal = np.stack(
        [
            ratio_squared_from_image(a, k1) - ratio_squared_from_image(b, k2),
            cos_angle_from_image(a, k1) - cos_angle_from_image(b, k2),
        ],
        axis=-1,
    )
    if not conditions:
        return equal
    return np.concatenate([equal, condition_values(a, k1, conditions)], axis=-1)
