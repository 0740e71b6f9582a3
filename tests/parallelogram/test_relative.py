"""The relative orientation of two images of one parallelogram (van den Heuvel 1997,
section 7, eqs. 27-28)."""

import numpy as np
import pytest

from pg_cases import random_cases
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import InputError
from photogeom.parallelogram import (
    distance_ratios_volumetric,
    image_vectors,
    model_points,
    parallelogram_relative_orientation,
    relative_orientation_covariance,
)


def _model(xy, c):
    h = image_vectors(xy, c)
    return model_points(distance_ratios_volumetric(h), h)


def test_relative_orientation_exact_and_adjusted():
    rng = np.random.default_rng(15)
    a = random_cases(rng, 50)
    # a second camera looking at the same parallelograms from elsewhere
    b_cam = random_cases(rng, 50)
    shift = a.object_points.mean(1) - b_cam.object_points.mean(1)
    cam2 = FrameCamera(b_cam.focal_length, b_cam.projection_centre + shift, b_cam.rotation_matrix)
    b_cam.projection_centre = cam2.projection_centre
    xy2 = cam2.project(a.object_points)
    R1, X1 = a.rotation_matrix, a.projection_centre
    d1 = np.linalg.norm(a.object_points[:, 0] - X1, axis=-1)
    R_true = np.swapaxes(R1, -1, -2) @ b_cam.rotation_matrix
    base_true = np.einsum("nji,nj->ni", R1, b_cam.projection_centre - X1) / d1[:, None]
    for adjust in (False, True):
        ro = parallelogram_relative_orientation(
            a.photo_points, a.focal_length, xy2, b_cam.focal_length, adjust=adjust
        )
        np.testing.assert_allclose(ro.rotation_matrix, R_true, atol=1e-9)
        assert np.all(
            np.abs(ro.base - base_true) <= 1e-9 * np.linalg.norm(base_true, axis=-1)[:, None]
        )
        np.testing.assert_allclose(ro.scale_ratios[:, 0], ro.scale_ratios[:, 1], rtol=1e-9)
    # with noise, the adjusted models agree in ratio and angle, so lambda is unique
    noisy1 = a.photo_points + rng.normal(0, 0.3, a.photo_points.shape)
    noisy2 = xy2 + rng.normal(0, 0.3, xy2.shape)
    ro = parallelogram_relative_orientation(noisy1, a.focal_length, noisy2, b_cam.focal_length)
    m1 = _model(ro.photo_points_1, a.focal_length)
    m2 = _model(ro.photo_points_2, b_cam.focal_length)
    s1 = np.linalg.norm(m1[:, [1, 3]] - m1[:, :1], axis=-1)
    s2 = np.linalg.norm(m2[:, [1, 3]] - m2[:, :1], axis=-1)
    np.testing.assert_allclose(s1[:, 0] / s2[:, 0], s1[:, 1] / s2[:, 1], rtol=1e-9)
    assert np.all(np.abs(ro.photo_points_1 - noisy1) < 3.0)  # px


@pytest.mark.parametrize("k", [0, 1])
def test_relative_orientation_covariance_matches_monte_carlo(k):
    """Stated covariances of the adjusted relative orientation (section 7) against the
    scatter of 4000 noisy pairs from a fixed generator: every variance within 10 % (4.5
    standard errors of a sample variance are 10 %)."""
    rng = np.random.default_rng(15)
    a, b = random_cases(rng, 2), random_cases(rng, 2)
    shift = a.object_points.mean(1) - b.object_points.mean(1)
    cam2 = FrameCamera(b.focal_length, b.projection_centre + shift, b.rotation_matrix)
    xy1, xy2 = a.photo_points[k], cam2.project(a.object_points)[k]
    c1, c2, sig, m = a.focal_length[k], b.focal_length[k], 0.3, 4000
    ro0 = parallelogram_relative_orientation(xy1, c1, xy2, c2)
    cov = relative_orientation_covariance(ro0, c1, c2, sigma=sig)
    ro = parallelogram_relative_orientation(
        xy1 + rng.normal(0, sig, (m, 4, 2)), c1, xy2 + rng.normal(0, sig, (m, 4, 2)), c2, sigma=sig
    )
    opk0 = np.degrees(opk_from_matrix(ro0.rotation_matrix))
    opk = (np.degrees(opk_from_matrix(ro.rotation_matrix)) - opk0 + 180.0) % 360.0 - 180.0
    for key, v in (
        ("omega_phi_kappa_deg", opk),
        ("base", ro.base),
        ("base_direction", ro.base_direction),
    ):
        assert cov[key].shape == (3, 3)
        np.testing.assert_allclose(np.diag(np.cov(v.T)), np.diag(cov[key]), rtol=0.10)
    assert np.var(ro.scale_ratio, ddof=1) == pytest.approx(cov["scale_ratio"], rel=0.10)
    with pytest.raises(InputError, match="adjusted relative orientation only"):
        relative_orientation_covariance(
            parallelogram_relative_orientation(xy1, c1, xy2, c2, adjust=False), c1, c2, sigma=sig
        )
