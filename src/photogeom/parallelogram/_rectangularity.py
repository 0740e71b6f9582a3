"""The rectangularity test and adjustment of van den Heuvel (1997), eq. (20).

A rectangle seen with a known focal length gives a redundant observation: the angle at P1
of the model of step 1 (eqs. 4, 5, 18) must be 90 degrees. Eq. (20) tests the misclosure
``cos(alpha)`` against its standard deviation propagated from the image coordinates; when
the test accepts, :func:`impose_rectangle` adjusts the eight coordinates by least squares
so that the condition holds exactly (minimum-norm corrections).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import ComplexArray, FloatArray
from photogeom.core.adjustment import adjust_conditions
from photogeom.core.quadrilateral import check_quadrilateral
from photogeom.core.statistics import normal_two_sided_p
from photogeom.core.validation import as_positive
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram._problem import check_alpha
from photogeom.parallelogram._step1 import cos_angle_from_image, cos_angle_gradient_from_image

__all__ = ["RectangularityTest", "impose_rectangle", "rectangularity_test"]


@dataclass(frozen=True)
class RectangularityTest:
    """The test of eq. (20) on cos(angle at P1), which is scale-free.

    Attributes (all shape (...))
    ----------
    cos_angle : the misclosure ``w = cos(alpha)`` of the condition.
    sigma_cos : its standard deviation ``sigma sqrt(B B^T)`` propagated from the corners.
    statistic : ``|w| / sigma_cos``, standard normal under the rectangle hypothesis.
    p_value : two-sided, ``erfc(statistic / sqrt 2)``.
    accepted : ``p_value >= alpha``.
    alpha : the significance level (float).

    Examples
    --------
    >>> from photogeom.parallelogram import rectangularity_test
    >>> t = rectangularity_test([[-80, -60], [90, -50], [70, 70], [-60, 50]], 200.0, sigma=1.0)
    >>> type(t).__name__, round(float(t.p_value), 6), bool(t.accepted)
    ('RectangularityTest', 0.000404, False)
    """

    cos_angle: FloatArray
    sigma_cos: FloatArray
    statistic: FloatArray
    p_value: FloatArray
    accepted: NDArray[np.bool_]
    alpha: float


def _rect_condition(obs: ComplexArray, c: FloatArray) -> ComplexArray:
    """The condition cos(angle at P1) = 0 (eq. 20) on flattened corners (..., 8), c (...)."""
    return cos_angle_from_image(obs.reshape(*obs.shape[:-1], 4, 2), c)[..., None]


def _rect_jacobian(obs: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Value (..., 1) and Jacobian (..., 1, 8) of :func:`_rect_condition`, analytically."""
    cos, grad = cos_angle_gradient_from_image(obs.reshape(*obs.shape[:-1], 4, 2), c)
    return cos[..., None], grad.reshape(*obs.shape[:-1], 1, 8)


def rectangularity_test(
    photo_points: ArrayLike, focal_length: ArrayLike, *, sigma: ArrayLike = 1.0, alpha: float = 0.05
) -> RectangularityTest:
    """Test the hypothesis that the parallelogram is a rectangle (eq. 20).

    The condition ``cos(alpha) = 0`` (eq. 18) is linearised in the eight photo coordinates
    (analytic derivatives, checked against the complex step in the tests), and ``sigma`` is
    propagated to the misclosure.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
        Photo coordinates, same units as ``focal_length`` and ``sigma``.
    focal_length : array-like, shape (...)
    sigma : float or array-like, shape (...)
        Standard deviation of each image coordinate.
    alpha : float
        Significance level.

    Examples
    --------
    >>> from photogeom.parallelogram import rectangularity_test
    >>> xy = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> t = rectangularity_test(xy, 257.14, sigma=1.0)  # c of the rectangle (eq. 19)
    >>> round(float(t.statistic), 3), bool(t.accepted)
    (0.0, True)
    """
    xy = check_quadrilateral(photo_points)
    c = as_positive(focal_length, "focal_length")
    s = as_positive(sigma, "sigma")
    alpha = check_alpha(alpha)
    shape = np.broadcast_shapes(xy.shape[:-2], c.shape, s.shape)
    xy = np.broadcast_to(xy, (*shape, 4, 2))
    c = np.broadcast_to(c, shape)
    obs = xy.reshape(*shape, 8)
    w, B = _rect_jacobian(obs, c)
    w = w[..., 0]
    sig_w = np.broadcast_to(s, shape) * np.sqrt(np.sum(B[..., 0, :] ** 2, axis=-1))
    if np.any(sig_w <= 0):
        raise DegenerateConfigurationError("the angle does not depend on the image coordinates")
    z = np.abs(w) / sig_w
    p = normal_two_sided_p(z)
    return RectangularityTest(
        cos_angle=w, sigma_cos=sig_w, statistic=z, p_value=p, accepted=p >= alpha, alpha=alpha
    )


def impose_rectangle(
    photo_points: ArrayLike, focal_length: ArrayLike, *, sigma: ArrayLike = 1.0
) -> tuple[FloatArray, FloatArray]:
    """Impose eq. (20) on the corners by least squares: minimum-norm corrections of the
    eight coordinates (iterated) such that the angle at P1 is exactly 90 degrees.

    Returns
    -------
    adjusted : ndarray, shape (..., 4, 2)
    residuals : ndarray, shape (..., 4, 2)
        ``adjusted - photo_points``.

    Examples
    --------
    >>> from photogeom.parallelogram import angle_at_p1, image_vectors, impose_rectangle
    >>> from photogeom.parallelogram import distance_ratios_volumetric, model_points
    >>> xy = np.array([[-80, -60], [90, -50], [70, 70], [-60, 50]], dtype=float)
    >>> adjusted = impose_rectangle(xy, 200.0)[0]
    >>> h = image_vectors(adjusted, 200.0)
    >>> round(float(np.degrees(angle_at_p1(model_points(distance_ratios_volumetric(h), h)))), 9)
    90.0
    """
    xy = check_quadrilateral(photo_points)
    c = as_positive(focal_length, "focal_length")
    shape = np.broadcast_shapes(xy.shape[:-2], c.shape)
    xy = np.broadcast_to(xy, (*shape, 4, 2))
    c = np.broadcast_to(c, shape)
    res = adjust_conditions(
        xy.reshape(*shape, 8), _rect_condition, params=(c,), sigma=sigma, jacobian=_rect_jacobian
    )
    adjusted = res.adjusted.reshape(*shape, 4, 2)
    return adjusted, adjusted - xy
