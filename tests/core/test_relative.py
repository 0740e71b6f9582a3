"""Relative orientation by least squares: exact recovery without noise, covariance against
Monte Carlo scatter, y-parallaxes against the normal case, bad and degenerate input."""

import numpy as np
import pytest

from photogeom.core import FrameCamera
from photogeom.core.relative import relative_orientation, y_parallaxes
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import DegenerateConfigurationError, InputError

RNG = np.random.default_rng(44)
C = 0.153  # metres


def gruber_like_points(n):
    """Points spread over the model of a 600 m base, 1500 m flying height, 0-120 m relief."""
    return np.column_stack(
        [RNG.uniform(-150, 750, n), RNG.uniform(-700, 700, n), RNG.uniform(0, 120, n)]
    )


def true_pair():
    cam1 = FrameCamera.from_opk(C, [0.0, 0.0, 1500.0], [0.01, -0.015, 0.02])
    cam2 = FrameCamera.from_opk(C, [600.0, 12.0, 1508.0], [-0.012, 0.018, -0.01])
    return cam1, cam2


def test_normal_case_y_parallax_is_y2_minus_y1():
    cam1 = FrameCamera.from_opk(C, [0, 0, 1500], [0, 0, 0])
    cam2 = FrameCamera.from_opk(C, [600, 0, 1500], [0, 0, 0])
    p1 = RNG.uniform(-0.1, 0.1, (50, 2))
    p2 = p1 + RNG.uniform(-0.01, 0.01, (50, 2))
    assert np.allclose(y_parallaxes(cam1, p1, cam2, p2), p2[:, 1] - p1[:, 1], atol=1e-15)


@pytest.mark.parametrize("pair", ["dependent", "independent"])
def test_recovers_known_errors_without_noise(pair):
    cam1, cam2 = true_pair()
    X = gruber_like_points(30)
    p1, p2 = cam1.project(X), cam2.project(X)
    if pair == "dependent":
        # camera 1 is the datum; errors in by, bz and the angles of camera 2 (bx is kept)
        start2 = FrameCamera.from_opk(
            C,
            cam2.projection_centre + np.array([0.0, 25.0, -30.0]),
            opk_from_matrix(cam2.rotation_matrix) + np.array([0.02, -0.03, 0.025]),
        )
        ro = relative_orientation(cam1, p1, start2, p2, pair=pair)
        assert np.allclose(ro.camera2.projection_centre, cam2.projection_centre, atol=1e-7)
        assert np.allclose(ro.camera2.rotation_matrix, cam2.rotation_matrix, atol=1e-11)
        assert ro.names == ("by", "bz", "omega2", "phi2", "kappa2")
        assert np.allclose(ro.corrections[:2], [-25.0, 30.0], atol=1e-7)  # metres
    else:
        # base and omega1 are the datum: the model is the true one
        start1 = FrameCamera.from_opk(
            C,
            cam1.projection_centre,
            opk_from_matrix(cam1.rotation_matrix) + np.array([0.0, 0.02, -0.03]),
        )
        start2 = FrameCamera.from_opk(
            C,
            cam2.projection_centre,
            opk_from_matrix(cam2.rotation_matrix) + np.array([-0.02, 0.01, 0.03]),
        )
        ro = relative_orientation(start1, p1, start2, p2, pair=pair)
        assert np.allclose(ro.camera1.rotation_matrix, cam1.rotation_matrix, atol=1e-11)
        assert np.allclose(ro.camera2.rotation_matrix, cam2.rotation_matrix, atol=1e-11)
        assert np.allclose(ro.corrections, [-0.02, 0.03, 0.02, -0.01, -0.03], atol=1e-10)
    assert np.abs(ro.residuals).max() < 1e-12  # metres in the image
    assert ro.sigma0 < 1e-12
    assert 2 <= ro.iterations <= 10


@pytest.mark.parametrize("pair", ["dependent", "independent"])
def test_covariance_matches_monte_carlo(pair):
    cam1, cam2 = true_pair()
    X = gruber_like_points(40)
    p1, p2 = cam1.project(X), cam2.project(X)
    sigma = 5e-6  # 5 µm
    estimates, predicted = [], []
    for _ in range(300):
        q1 = p1 + RNG.normal(0, sigma, p1.shape)
        q2 = p2 + RNG.normal(0, sigma, p2.shape)
        ro = relative_orientation(cam1, q1, cam2, q2, pair=pair)
        estimates.append(ro.parameters)
        predicted.append(ro.covariance)
    est = np.array(estimates)
    scatter = est.std(axis=0, ddof=1)
    model = np.sqrt(np.diag(np.mean(predicted, axis=0)))
    # 300 trials estimate a standard deviation to about 1 / sqrt(600) = 4 %; allow 15 %
    assert np.all(np.abs(scatter / model - 1.0) < 0.15), scatter / model
    # the residuals are y-parallaxes of two noisy points: sigma0 ~ sigma * sqrt(2)
    assert 0.8 < ro.sigma0 / (sigma * np.sqrt(2)) < 1.25


def test_residuals_are_the_y_parallaxes():
    cam1, cam2 = true_pair()
    X = gruber_like_points(12)
    p1, p2 = cam1.project(X), cam2.project(X)
    p2 = p2 + RNG.normal(0, 1e-5, p2.shape)
    ro = relative_orientation(cam1, p1, cam2, p2)
    assert np.allclose(ro.residuals, y_parallaxes(ro.camera1, p1, ro.camera2, p2), atol=1e-15)


def test_bad_and_degenerate_input():
    cam1, cam2 = true_pair()
    X = gruber_like_points(10)
    p1, p2 = cam1.project(X), cam2.project(X)
    with pytest.raises(InputError, match="at least 6 point pairs"):
        relative_orientation(cam1, p1[:5], cam2, p2[:5])
    with pytest.raises(InputError, match="shapes differ"):
        relative_orientation(cam1, p1, cam2, p2[:8])
    with pytest.raises(InputError, match="valid choices are dependent, independent"):
        relative_orientation(cam1, p1, cam2, p2, pair="free")
    with pytest.raises(InputError, match="NaN"):
        relative_orientation(cam1, np.full((6, 2), np.nan), cam2, p2[:6])
    with pytest.raises(DegenerateConfigurationError, match="no base"):
        relative_orientation(
            cam1, p1, FrameCamera(C, cam1.projection_centre, cam2.rotation_matrix), p2
        )
    # all points on one line of the model: the normal matrix is singular
    t = np.linspace(0, 1, 10)[:, None]
    line = np.array([0.0, -500.0, 0.0]) + t * [600.0, 1000.0, 50.0]
    with pytest.raises(DegenerateConfigurationError, match="singular"):
        relative_orientation(cam1, cam1.project(line), cam2, cam2.project(line))
    # dependent pair with a base along Y: bx = 0 cannot fix the scale
    cam_y = FrameCamera(
        C, cam1.projection_centre + np.array([0.0, 600.0, 0.0]), cam2.rotation_matrix
    )
    with pytest.raises(DegenerateConfigurationError, match="bx is zero"):
        relative_orientation(cam1, p1, cam_y, cam_y.project(X))


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("tolerance", -1.0),
        ("tolerance", np.nan),
        ("tolerance", 2.0),
        ("max_iterations", 0),
        ("max_iterations", np.nan),
        ("max_iterations", "ten"),
    ],
)
def test_bad_iteration_options(option, value):
    cam1, cam2 = true_pair()
    X = gruber_like_points(8)
    with pytest.raises(InputError, match=option):
        relative_orientation(cam1, cam1.project(X), cam2, cam2.project(X), **{option: value})


def test_rotation_matrix_and_base_in_camera_1_frame():
    """The vocabulary of the parallelogram's relative orientation: R_1^T R_2 and
    R_1^T (X0_2 - X0_1), computed from the adjusted cameras."""
    cam1, cam2 = true_pair()
    X = np.column_stack(
        [np.linspace(-150, 750, 12), np.tile([-600.0, 0.0, 600.0], 4), np.linspace(0, 120, 12)]
    )
    ro = relative_orientation(cam1, cam1.project(X), cam2, cam2.project(X), pair="independent")
    R1, R2 = cam1.rotation_matrix, cam2.rotation_matrix
    assert np.allclose(ro.rotation_matrix, R1.T @ R2, atol=1e-12)
    assert np.allclose(ro.rotation_matrix @ ro.rotation_matrix.T, np.eye(3), atol=1e-12)
    base = R1.T @ (cam2.projection_centre - cam1.projection_centre)
    assert np.allclose(ro.base, base, atol=1e-9)  # metres
    # camera 2's projection centre, seen from camera 1, is camera 1's frame vector `base`
    assert np.allclose(cam1.projection_centre + R1 @ ro.base, ro.camera2.projection_centre)
