"""Step 2 (exterior orientation, eqs. 21-26) and the relative orientation (section 7)."""

import cv2
import numpy as np
import pytest

from pg_cases import parallelogram, random_cases
from photogeom.core.camera import FrameCamera, exterior_from_opencv
from photogeom.core.rotation import matrix_from_opk, matrix_from_rotvec, opk_from_matrix
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._step1 import distance_ratios_volumetric, image_vectors, model_points
from photogeom.parallelogram._step2 import (
    cayley_similarity,
    complete_parallelogram,
    exterior_orientation,
    relative_orientation,
    relative_orientation_covariance,
)

RTOL = 1e-9


def _model(xy, c):
    h = image_vectors(xy, c)
    return model_points(distance_ratios_volumetric(h), h)


def test_full_object_coordinates_exact():
    case = random_cases(np.random.default_rng(11), 300)
    m = _model(case.photo_points, case.focal_length)
    eo = exterior_orientation(m, case.object_points)
    np.testing.assert_allclose(eo.rotation_matrix, case.rotation_matrix, atol=RTOL)
    scale = np.linalg.norm(case.projection_centre, axis=-1)
    assert np.all(np.abs(eo.projection_centre - case.projection_centre) <= RTOL * scale[:, None])
    dist1 = np.linalg.norm(case.object_points[:, 0] - case.projection_centre, axis=-1)
    np.testing.assert_allclose(eo.scale, dist1, rtol=RTOL)
    assert eo.redundancy == 5
    assert np.nanmax(np.abs(eo.residuals)) < 1e-9


def test_cayley_singularity_180_degrees():
    # rotations by (nearly) 180 degrees about several axes: the pre-rotated model is used
    axes = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -2, 0.5]])
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R = matrix_from_rotvec(axes * np.pi)
    X = np.random.default_rng(12).normal(size=(5, 4, 3))
    Xm = np.einsum("nji,nkj->nki", R, X - [1.0, 2.0, 3.0]) / 2.5
    Rf, X0, lam = cayley_similarity(Xm, X)
    np.testing.assert_allclose(Rf, R, atol=1e-12)
    np.testing.assert_allclose(X0, np.broadcast_to([1.0, 2, 3], (5, 3)), atol=1e-12)
    np.testing.assert_allclose(lam, 2.5, rtol=1e-12)


def test_partial_object_coordinates():
    case = random_cases(np.random.default_rng(13), 60)
    m = _model(case.photo_points, case.focal_length)
    X = case.object_points.copy()
    X[:, 3] = np.nan  # P4 unknown: completed from the parallelogram
    X[:, 2, 0] = np.nan  # and X of P3: then X3 and X4 stay unknown
    eo = exterior_orientation(m, X)
    np.testing.assert_allclose(eo.rotation_matrix, case.rotation_matrix, atol=1e-8)
    np.testing.assert_allclose(eo.projection_centre, case.projection_centre, atol=1e-7)  # m
    assert eo.redundancy == 1
    filled = complete_parallelogram(case.object_points * np.where([[1], [1], [1], [np.nan]], 1, 1))
    np.testing.assert_allclose(filled, case.object_points)


def test_datum_not_fixed_is_refused_with_the_reason():
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    cam = FrameCamera(1000.0, [2.0, -8.0, 5.0], matrix_from_opk(np.radians([60.0, 5.0, 3.0])))
    m = _model(cam.project(obj), 1000.0)
    six = obj.copy()
    six[2:] = np.nan
    with pytest.raises(DegenerateConfigurationError, match="only 6 coordinates"):
        exterior_orientation(m, six)
    noz = obj.copy()
    noz[:, 2] = np.nan
    with pytest.raises(DegenerateConfigurationError, match="no Z coordinate"):
        exterior_orientation(m, noz)
    axis = obj.copy()
    axis[2:] = np.nan
    axis[3, 0] = 0.0  # X of P4 does not fix the rotation about the line P1P2 (the X axis)
    with pytest.raises(DegenerateConfigurationError, match="rotation about the X axis"):
        exterior_orientation(m, axis)
    with pytest.raises(InputError, match="inf"):
        exterior_orientation(m, np.full((4, 3), np.inf))
    line = np.outer([0.0, 1.0, 2.0, 1.0], [1.0, 2.0, 0.5])  # a "parallelogram" on one line
    with pytest.raises(DegenerateConfigurationError, match="datum: the corners lie on one line"):
        exterior_orientation(m, line)


def test_pose_equals_one_of_the_two_opencv_ippe_solutions():
    rng = np.random.default_rng(14)
    case = random_cases(rng, 40, c=1200.0)
    K = np.array([[1200.0, 0, 0], [0, 1200.0, 0], [0, 0, 1]])
    m = _model(case.photo_points, case.focal_length)
    eo = exterior_orientation(m, case.object_points)
    for n in range(40):
        # OpenCV pixel-like frame: u = x, v = -y (principal point at the origin, K above)
        uv = case.photo_points[n] * [1.0, -1.0]
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            case.object_points[n], uv, K, None, flags=cv2.SOLVEPNP_IPPE
        )
        poses = [
            exterior_from_opencv(r.ravel(), t.ravel()) for r, t in zip(rvecs, tvecs, strict=True)
        ]
        err = min(
            max(
                np.abs(R - eo.rotation_matrix[n]).max(),
                np.abs(X0 - eo.projection_centre[n]).max() / 30,
            )
            for R, X0 in poses
        )
        assert err < 1e-8  # rotation elements, and metres per 30 m of distance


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
        ro = relative_orientation(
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
    ro = relative_orientation(noisy1, a.focal_length, noisy2, b_cam.focal_length)
    m1 = _model(ro.photo_points_1, a.focal_length)
    m2 = _model(ro.photo_points_2, b_cam.focal_length)
    s1 = np.linalg.norm(m1[:, [1, 3]] - m1[:, :1], axis=-1)
    s2 = np.linalg.norm(m2[:, [1, 3]] - m2[:, :1], axis=-1)
    np.testing.assert_allclose(s1[:, 0] / s2[:, 0], s1[:, 1] / s2[:, 1], rtol=1e-9)
    assert np.all(np.abs(ro.photo_points_1 - noisy1) < 3.0)  # px


def test_two_fold_ambiguity_is_reported_per_problem():
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    cam = FrameCamera(1000.0, [2.0, -8.0, 5.0], matrix_from_opk(np.radians([60.0, 5.0, 3.0])))
    m = _model(cam.project(obj), 1000.0)
    one = obj.copy()
    one[2:] = np.nan
    one[2, 2] = 0.0  # Z of P3 only: the plane may be tilted up or down about P1P2
    two = obj.copy()
    two[3] = np.nan
    two[2, 0] = np.nan  # Y and Z of P3: unique
    eo = exterior_orientation(np.stack([m, m]), np.stack([one, two]))
    assert list(eo.ambiguous) == [True, False]
    assert "more than one exterior orientation" in eo.warnings[0]
    np.testing.assert_allclose(eo.rotation_matrix[1], cam.rotation_matrix, atol=1e-9)


@pytest.mark.parametrize("k", [0, 1])
def test_relative_orientation_covariance_matches_monte_carlo(k):
    """Stated covariances of the adjusted relative orientation (section 7) against the
    scatter of 4000 seeded noisy pairs: every variance within 10 % (4.5 standard errors
    of a sample variance are 10 %)."""
    rng = np.random.default_rng(15)
    a, b = random_cases(rng, 2), random_cases(rng, 2)
    shift = a.object_points.mean(1) - b.object_points.mean(1)
    cam2 = FrameCamera(b.focal_length, b.projection_centre + shift, b.rotation_matrix)
    xy1, xy2 = a.photo_points[k], cam2.project(a.object_points)[k]
    c1, c2, sig, m = a.focal_length[k], b.focal_length[k], 0.3, 4000
    ro0 = relative_orientation(xy1, c1, xy2, c2)
    cov = relative_orientation_covariance(ro0, c1, c2, sigma=sig)
    ro = relative_orientation(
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
            relative_orientation(xy1, c1, xy2, c2, adjust=False), c1, c2, sigma=sig
        )
