"""Lines as measurements (_lines): segments, corners from the sides, vanishing points from
any number of segments, focal length and rotation from two vanishing points.

References: the exact projection of a synthetic camera (core FrameCamera and OpenCV's
projectPoints), scipy.optimize.least_squares on the same maximum-likelihood problem, and
Monte-Carlo scatter (fixed seeds) for the stated covariances.
"""

import math

import cv2
import numpy as np
import pytest
from scipy.optimize import least_squares

from pg_cases import look_at
from photogeom.core.camera import FrameCamera, opencv_from_exterior
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._lines import (
    check_segments,
    corner_points,
    corners_from_sides,
    direction_of_vanishing_point,
    fit_vanishing_point,
    focal_length_from_vanishing_points,
    oriented_like,
    rotation_from_vanishing_points,
    segment_lines,
    segments_to_photo,
    vanishing_point_to_pixel,
)

RTOL = 1e-9  # noise-free exactness, relative
C_PX = 1400.0  # focal length, pixels
PP = np.array([960.0, 540.0])  # principal point, pixels


def _camera(tilt_deg=50.0, azim_deg=30.0, roll_deg=8.0, dist=12.0):
    t, a = math.radians(tilt_deg), math.radians(azim_deg)
    centre = np.array([2.0, 1.5, 0.0])
    X0 = centre + dist * np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), 0.0])
    X0[2] = dist * math.cos(t)
    R = look_at(X0, centre, np.array(math.radians(roll_deg)))
    return FrameCamera(C_PX, X0, R)


def _segments(cam, starts, direction, length):
    """Image segments (N, 4) of object segments from ``starts`` (N, 3) along direction."""
    a = np.asarray(starts, float)
    b = a + length * np.asarray(direction, float)
    return np.concatenate([cam.project(a), cam.project(b)], axis=-1)


def _true_vanishing_point(cam, direction):
    d = cam.rotation_matrix.T @ np.asarray(direction, float)  # photo camera frame
    V = np.array([C_PX * d[0], C_PX * d[1], -d[2]])
    return V / np.linalg.norm(V)


def _same_point(V, W):
    return V if V @ W >= 0 else -V


def _x_segments(cam, n):
    """n segments of object lines parallel to X (a facade's window rows), spread in Y."""
    starts = np.stack([np.linspace(0.0, 1.0, n), np.linspace(0.0, 3.0, n), np.zeros(n)], -1)
    return _segments(cam, starts, [1.0, 0.0, 0.0], 3.0)


# --- accuracy against the exact projection ------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 8])
def test_vanishing_point_is_the_exact_projection_of_the_direction(n):
    cam = _camera()
    vp = fit_vanishing_point(_x_segments(cam, n), sigma=0.5)
    true = _true_vanishing_point(cam, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(_same_point(vp.point, true), true, rtol=0, atol=RTOL)
    np.testing.assert_allclose(vp.residuals, 0.0, atol=1e-7)  # 1e-7 px
    assert vp.dof == n - 2 and (vp.p_value is None) == (n == 2)
    np.testing.assert_allclose(np.linalg.norm(vp.point), 1.0, rtol=1e-15)
    np.testing.assert_allclose(vp.covariance @ vp.point, 0.0, atol=1e-18)  # tangent plane


def test_pixel_vanishing_point_matches_opencv_projection():
    cam = _camera(tilt_deg=35.0, azim_deg=-60.0, roll_deg=-5.0)
    rvec, tvec = opencv_from_exterior(cam.rotation_matrix, cam.projection_centre)
    K = np.array([[C_PX, 0, PP[0]], [0, C_PX, PP[1]], [0, 0, 1.0]])
    starts = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.5, 3.0, 0.0], [0.2, 1.0, 0.0]])
    d = np.array([1.0, 0.0, 0.0])
    pix = [
        cv2.projectPoints(p, rvec, tvec, K, None)[0].reshape(-1, 2) for p in (starts, starts + d)
    ]
    segs_px = np.concatenate(pix, axis=-1)
    vp = fit_vanishing_point(segments_to_photo(segs_px, "pixel", PP, "lines"), sigma=0.3)
    V_px, cov_px = vanishing_point_to_pixel(vp.point, vp.covariance, PP)
    R_cv = cv2.Rodrigues(rvec)[0]
    true = K @ R_cv @ d  # OpenCV: the vanishing point of direction d is K R d
    true /= np.linalg.norm(true)
    np.testing.assert_allclose(_same_point(V_px, true), true, atol=1e-9)
    assert V_px[2] >= 0 and np.allclose(cov_px @ V_px, 0.0, atol=1e-16)


def test_corners_from_sides_are_the_projected_corners():
    cam = _camera()
    obj = np.array([[0.0, 0.0, 0], [4.0, 0.0, 0], [4.0, 3.0, 0], [0.0, 3.0, 0]])
    sides = []
    for i in range(4):  # a stretch from 20 % to 70 % of each side: no corner is measured
        a, b = obj[i], obj[(i + 1) % 4]
        sides.append(np.concatenate(cam.project([a + 0.2 * (b - a), a + 0.7 * (b - a)])[0:2]))
    corners, cov = corners_from_sides(np.array(sides), sigma=0.5)
    np.testing.assert_allclose(corners, cam.project(obj), rtol=RTOL, atol=1e-9)
    assert cov.shape == (8, 8) and np.all(np.linalg.eigvalsh(cov) > -1e-12)


def test_focal_length_and_rotation_from_two_vanishing_points():
    cam = _camera(tilt_deg=55.0, azim_deg=20.0, roll_deg=12.0)
    v1 = fit_vanishing_point(_x_segments(cam, 3)).point
    starts = np.stack([np.linspace(0.0, 4.0, 3), np.zeros(3), np.zeros(3)], -1)
    segs_y = _segments(cam, starts, [0.0, 1.0, 0.0], 3.0)
    v2 = fit_vanishing_point(segs_y).point
    v1, v2 = oriented_like(v1, _x_segments(cam, 2)[0]), oriented_like(v2, segs_y[0])
    c = focal_length_from_vanishing_points(v1, v2)
    assert c == pytest.approx(C_PX, rel=RTOL)
    R = rotation_from_vanishing_points(v1, v2, c)
    np.testing.assert_allclose(R, cam.rotation_matrix, atol=1e-9)


def test_focal_length_from_a_known_angle():
    cam = _camera(tilt_deg=40.0, azim_deg=-35.0, roll_deg=3.0)
    a = math.radians(70.0)
    d2 = np.array([math.cos(a), math.sin(a), 0.0])
    s1 = _segments(cam, [[0, 0, 0], [0.0, 2.0, 0]], [1.0, 0.0, 0.0], 3.0)
    s2 = _segments(cam, [[0, 0, 0], [3.0, 0.0, 0]], d2, 3.0)
    v1 = oriented_like(fit_vanishing_point(s1).point, s1[0])
    v2 = oriented_like(fit_vanishing_point(s2).point, s2[0])
    assert focal_length_from_vanishing_points(v1, v2, a) == pytest.approx(C_PX, rel=RTOL)
    # the orientation tells an angle from its supplement: 110 deg is another camera ...
    c110 = focal_length_from_vanishing_points(v1, v2, math.radians(110.0))
    cos110 = direction_of_vanishing_point(v1, c110) @ direction_of_vanishing_point(v2, c110)
    assert c110 > 2 * C_PX and cos110 == pytest.approx(math.cos(math.radians(110.0)), abs=1e-12)
    # ... and with direction 2 reversed, 110 deg is this one
    c = focal_length_from_vanishing_points(v1, -v2, math.radians(110.0))
    assert c == pytest.approx(C_PX, rel=RTOL)
    R = rotation_from_vanishing_points(v1, v2, C_PX)
    np.testing.assert_allclose(R, cam.rotation_matrix, atol=1e-9)


# --- the estimator against scipy ----------------------------------------------------------
def test_fit_is_the_least_squares_minimum_of_scipy():
    rng = np.random.default_rng(7)
    cam = _camera()
    segs = _x_segments(cam, 6) + rng.normal(0.0, 0.8, (6, 4))
    vp = fit_vanishing_point(segs, sigma=0.8)
    ends = segs.reshape(-1, 2, 2)

    def distances(z):  # z = (vx, vy, angle of each line through (vx, vy))
        v, psi = z[:2], z[2:]
        normal = np.stack([-np.sin(psi), np.cos(psi)], -1)
        return np.einsum("nij,nj->ni", ends - v, normal).ravel()

    V0 = vp.point[:2] / vp.point[2]
    d = ends[:, 1] - ends[:, 0]
    z0 = np.concatenate([V0 * 1.001 + 3.0, np.arctan2(d[:, 1], d[:, 0])])
    ref = least_squares(distances, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(V0, ref.x[:2], rtol=1e-8)
    assert vp.chi2 * 0.8**2 == pytest.approx(np.sum(ref.fun**2), rel=1e-9)
    # covariance of (vx, vy) from scipy's Jacobian, sigma^2 (J^T J)^-1
    cov_ref = 0.8**2 * np.linalg.inv(ref.jac.T @ ref.jac)[:2, :2]
    w = vp.point[2]
    J = np.array([[1 / w, 0, -V0[0] / w], [0, 1 / w, -V0[1] / w]])  # d(x/w, y/w)/dV
    np.testing.assert_allclose(J @ vp.covariance @ J.T, cov_ref, rtol=1e-5)


# --- statistics ---------------------------------------------------------------------------
def _monte_carlo(segs, sigma, runs, rng):
    true = fit_vanishing_point(segs, sigma=sigma)
    pts, chi2 = [], []
    for _ in range(runs):
        vp = fit_vanishing_point(segs + rng.normal(0.0, sigma, segs.shape), sigma=sigma)
        pts.append(_same_point(vp.point, true.point))
        chi2.append(vp.chi2)
    return true, np.array(pts), np.array(chi2)


def _tangent_stds(cov, basis):
    return np.sqrt(np.linalg.eigvalsh(basis.T @ cov @ basis))


@pytest.mark.parametrize("at_infinity", [False, True])
def test_stated_covariance_matches_monte_carlo(at_infinity):
    rng = np.random.default_rng(11 if at_infinity else 12)
    # at infinity: a frontal plane, whose lines stay parallel in the image (w = 0)
    cam = FrameCamera(C_PX, [2.0, 1.5, 10.0], np.eye(3)) if at_infinity else _camera()
    segs = _x_segments(cam, 5)
    true, pts, chi2 = _monte_carlo(segs, 0.5, 800, rng)
    if at_infinity:
        assert abs(true.point[2]) < 1e-12
    _, _, vt = np.linalg.svd(true.point[None, :])
    basis = vt[1:].T  # the tangent plane of the unit sphere at the point
    stated = _tangent_stds(true.covariance, basis)
    scatter = _tangent_stds(np.cov(pts.T), basis)
    np.testing.assert_allclose(scatter, stated, rtol=0.10)  # within 10 %
    assert np.mean(chi2) == pytest.approx(3.0, rel=0.10)  # dof = 5 - 2


def test_more_lines_shrink_the_sigma():
    cam = _camera()
    sig = [
        math.sqrt(np.trace(fit_vanishing_point(_x_segments(cam, n), 0.5).covariance))
        for n in (2, 4, 8, 16)
    ]
    assert sig[0] > sig[1] > sig[2] > sig[3]
    # the same segments measured k times: exactly 1 / sqrt(k)
    segs = _x_segments(cam, 4)
    one = fit_vanishing_point(segs, 0.5).covariance
    four = fit_vanishing_point(np.tile(segs, (4, 1)), 0.5).covariance
    np.testing.assert_allclose(four, one / 4.0, rtol=1e-6, atol=1e-24)


def test_corner_covariance_matches_monte_carlo():
    rng = np.random.default_rng(5)
    sides = np.array(
        [[100, 400, 700, 420], [820, 380, 760, 100], [640, 60, 180, 80], [60, 120, 80, 360]],
        float,
    )
    _, cov = corners_from_sides(sides, sigma=0.7)
    runs = np.array(
        [
            corners_from_sides(sides + rng.normal(0, 0.7, (4, 4)), 0.7)[0].ravel()
            for _ in range(1500)
        ]
    )
    np.testing.assert_allclose(np.std(runs, axis=0), np.sqrt(np.diag(cov)), rtol=0.10)


# --- bad input ----------------------------------------------------------------------------
def test_segment_messages_name_the_field_and_the_segment():
    good = [[0, 0, 1, 0]] * 5
    with pytest.raises(InputError, match=r"^sides\[2\]: the segment has zero length"):
        check_segments([[0, 0, 1, 0], [0, 0, 1, 1], [4, 4, 4, 4], [0, 1, 0, 2]], "sides")
    bad = [row[:] for row in good]
    bad[4] = [0, 0, float("nan"), 0]
    with pytest.raises(InputError, match=r"^lines\.direction_1\[4\]: contains NaN or inf$"):
        check_segments(bad, "lines.direction_1")
    with pytest.raises(InputError, match=r"^lines\.direction_2: at least 2 segments"):
        fit_vanishing_point([[0, 0, 1, 0]], name="lines.direction_2")
    with pytest.raises(InputError, match=r"^sides: expected an array of shape \(\.\.\., N, 4\)"):
        check_segments([[0, 0, 1]], "sides")
    with pytest.raises(DegenerateConfigurationError, match="lie on one image line"):
        fit_vanishing_point([[0, 0, 1, 1], [2, 2, 5, 5]], name="lines.direction_1")


def test_parallel_neighbouring_sides_are_refused():
    sides = [[0, 0, 4, 0], [4, 0, 8, 0], [4, 3, 0, 3], [0, 3, 0, 0]]
    with pytest.raises(DegenerateConfigurationError, match=r"corner P2 .* at infinity"):
        corners_from_sides(sides)


def test_focal_messages_name_the_real_cause():
    # direction 2 nearly parallel to the image plane: its vanishing point is near infinity
    v1 = np.array([300.0, 40.0, 1.0])
    v2 = np.array([-100.0, 300.0, 1e-14])
    with pytest.raises(
        DegenerateConfigurationError, match=r"vanishing point of direction_2 is \(near\) infinity"
    ):
        focal_length_from_vanishing_points(v1, v2)
    with pytest.raises(DegenerateConfigurationError, match="same side of the principal point"):
        focal_length_from_vanishing_points([300.0, 10.0, 1.0], [200.0, -30.0, 1.0])


def test_segment_line_covariance_is_exact_first_order():
    seg = np.array([10.0, 20.0, 300.0, -40.0])
    line, cov = segment_lines(seg, sigma=0.5)
    rng = np.random.default_rng(3)
    samples = np.array([segment_lines(seg + rng.normal(0, 0.5, 4))[0] for _ in range(4000)])
    # l is bilinear: its covariance has a second-order term sigma^4 (tiny here)
    np.testing.assert_allclose(np.cov(samples.T)[:2, :2], cov[:2, :2], rtol=0.1, atol=0.03)
    assert np.std(samples[:, 2]) == pytest.approx(math.sqrt(cov[2, 2]), rel=0.1)
    assert line @ [10.0, 20.0, 1.0] == pytest.approx(0.0, abs=1e-9)


def test_corner_points_are_the_corners_of_corners_from_sides_bit_for_bit():
    """The start values' covariance-free intersections (written by components) against
    corners_from_sides (numpy's cross): the same bits, and the same refusal."""
    rng = np.random.default_rng(12)
    for _ in range(200):
        sides = rng.normal(0.0, 500.0, (4, 4))
        assert np.array_equal(corner_points(sides), corners_from_sides(sides)[0])
    parallel = np.array([[0, 0, 1, 0], [0, 1, 1, 1], [0, 0, 0, 1], [5, 0, 5, 1.0]])
    with pytest.raises(DegenerateConfigurationError) as slow:
        corners_from_sides(parallel)
    with pytest.raises(DegenerateConfigurationError) as fast:
        corner_points(parallel)
    assert str(fast.value) == str(slow.value)
    assert "sides 1 and 2 are parallel" in str(fast.value)
