"""Step 1 of van den Heuvel (1997): distance ratios, model, shape, focal length,
rectangularity test and adjustment (photogeom.parallelogram._step1)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pg_cases import camera_frame, parallelogram, random_cases
from photogeom.core.quadrilateral import check_quadrilateral
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import (
    SEGMENT_COMBINATIONS,
    angle_at_p1,
    distance_ratios_vanishing,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_length_from_ratio,
    focal_length_from_rectangle,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
    segment_ratios,
    width_height_ratio,
)

RTOL = 1e-9  # relative, noise-free exactness


def _model(case):
    h = image_vectors(case.photo_points, case.focal_length)
    return h, distance_ratios_volumetric(h)


# --- accuracy ---------------------------------------------------------------------------
def test_volumetric_equals_vanishing_point_approach():
    case = random_cases(np.random.default_rng(1), 500)
    h = image_vectors(case.photo_points, case.focal_length)
    C4 = distance_ratios_volumetric(h)
    C8 = distance_ratios_vanishing(h)
    assert np.all(C4[:, 0] == 1.0)
    np.testing.assert_allclose(C8, C4, rtol=1e-12, atol=0)  # machine precision


def test_ratios_do_not_depend_on_focal_length():
    case = random_cases(np.random.default_rng(2), 50)
    a = distance_ratios_volumetric(image_vectors(case.photo_points, case.focal_length))
    b = distance_ratios_volumetric(image_vectors(case.photo_points, 3.7 * case.focal_length))
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_distances_model_and_shape_are_exact():
    case = random_cases(np.random.default_rng(3), 400)
    h, C = _model(case)
    true = np.linalg.norm(case.object_points - case.projection_centre[:, None], axis=-1)
    np.testing.assert_allclose(distances_from_ratios(C, h), true / true[:, :1], rtol=RTOL)
    m = model_points(C, h)
    np.testing.assert_allclose(m, camera_frame(case), rtol=RTOL, atol=RTOL)
    assert np.all(m[..., 2] < 0)
    np.testing.assert_allclose(np.linalg.norm(m[:, 0], axis=-1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(width_height_ratio(m), case.width_height_ratio, rtol=RTOL)
    np.testing.assert_allclose(angle_at_p1(m), case.angle, rtol=RTOL)


def test_all_twelve_segment_ratios():
    case = random_cases(np.random.default_rng(4), 100)
    h, C = _model(case)
    got = segment_ratios(model_points(C, h))
    X = case.object_points
    want = np.stack(
        [
            np.linalg.norm(X[:, j] - X[:, i], axis=-1) / np.linalg.norm(X[:, k] - X[:, i], axis=-1)
            for i, j, k in SEGMENT_COMBINATIONS
        ],
        -1,
    )
    assert got.shape == (100, 12)
    np.testing.assert_allclose(got, want, rtol=RTOL)


@settings(max_examples=60, deadline=None)
@given(
    tilt=st.floats(15, 75),
    azim=st.floats(-3.1, 3.1),
    ratio=st.floats(0.2, 5.0),
    angle=st.floats(0.5, 2.6),
    c=st.floats(100, 5000),
)
def test_property_model_is_exact(tilt, azim, ratio, angle, c):
    obj = parallelogram(ratio, 1.0, angle)
    t = np.radians(tilt)
    centre = obj.mean(0)
    X0 = centre + 10 * np.array([np.sin(t) * np.cos(azim), np.sin(t) * np.sin(azim), np.cos(t)])
    from pg_cases import look_at
    from photogeom.core.camera import FrameCamera

    R = look_at(X0[None], centre[None], np.array([0.3]))[0]
    xy = FrameCamera(c, X0, R).project(obj)
    h = image_vectors(xy, c)
    C = distance_ratios_volumetric(h)
    np.testing.assert_allclose(distance_ratios_vanishing(h), C, rtol=1e-11)
    m = model_points(C, h)
    np.testing.assert_allclose(width_height_ratio(m), ratio, rtol=RTOL)
    np.testing.assert_allclose(angle_at_p1(m), angle, rtol=RTOL)


def test_focal_length_from_rectangle_and_from_ratio():
    rng = np.random.default_rng(5)
    rect = random_cases(rng, 300, rectangle=True)
    np.testing.assert_allclose(
        focal_length_from_rectangle(rect.photo_points), rect.focal_length, rtol=RTOL
    )
    par = random_cases(rng, 300)
    np.testing.assert_allclose(
        focal_length_from_ratio(par.photo_points, par.width_height_ratio),
        par.focal_length,
        rtol=RTOL,
    )


def test_focal_length_refused_for_a_frontal_view():
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    from photogeom.core.camera import FrameCamera

    xy = FrameCamera(1000.0, [2.0, 1.5, 10.0], np.eye(3)).project(obj)
    for call in (
        lambda: focal_length_from_rectangle(xy),
        lambda: focal_length_from_ratio(xy, 4 / 3),
    ):
        with pytest.raises(DegenerateConfigurationError, match="perpendicular to the plane"):
            call()


# --- rectangularity ---------------------------------------------------------------------
def test_rectangularity_false_alarm_rate_and_power():
    rng = np.random.default_rng(6)
    n, sigma, alpha = 4000, 0.5, 0.05
    case = random_cases(rng, n, rectangle=True, c=1000.0)
    noisy = case.photo_points + rng.normal(0, sigma, case.photo_points.shape)
    res = rectangularity_test(noisy, case.focal_length, sigma=sigma, alpha=alpha)
    rate = 1 - res.accepted.mean()
    tol = 4 * np.sqrt(alpha * (1 - alpha) / n)  # 4 binomial standard deviations
    assert abs(rate - alpha) < tol, rate
    # the p-values are uniform under H0 (a Kolmogorov distance well below its 1% critical value)
    p = np.sort(res.p_value)
    assert np.max(np.abs(p - (np.arange(n) + 0.5) / n)) < 1.63 / np.sqrt(n)
    # power against an 87-degree parallelogram at 0.2 px
    obj = parallelogram(np.full(n, 4.0), np.full(n, 3.0), np.full(n, np.radians(87.0)))
    skew = random_cases(rng, n, rectangle=True, c=1000.0)
    from photogeom.core.camera import FrameCamera

    xy = FrameCamera(1000.0, skew.projection_centre, skew.rotation_matrix).project(obj)
    ok = check_ok(xy)
    noisy = xy[ok] + rng.normal(0, 0.2, xy[ok].shape)
    power = 1 - rectangularity_test(noisy, 1000.0, sigma=0.2).accepted.mean()
    assert power > 0.8, power


def check_ok(xy):
    from photogeom.core.quadrilateral import quadrilateral_status

    return quadrilateral_status(xy)[0] == 0


def test_rectangularity_exact_rectangle_has_zero_statistic():
    case = random_cases(np.random.default_rng(7), 20, rectangle=True)
    res = rectangularity_test(case.photo_points, case.focal_length, sigma=0.5)
    assert np.all(res.statistic < 1e-8) and np.all(res.accepted)


def test_impose_rectangle_gives_right_angle_with_minimum_corrections():
    rng = np.random.default_rng(8)
    case = random_cases(rng, 200, rectangle=True)
    noisy = case.photo_points + rng.normal(0, 0.5, case.photo_points.shape)
    adj, v = impose_rectangle(noisy, case.focal_length)
    h = image_vectors(adj, case.focal_length)
    m = model_points(distance_ratios_volumetric(h), h)
    np.testing.assert_allclose(angle_at_p1(m), np.pi / 2, atol=1e-12)  # radians
    assert np.all(np.abs(v) < 5.0)  # px: corrections of the size of the noise
    # minimum norm: v is parallel to the gradient of the condition at the adjusted point
    from photogeom.core.adjustment import complex_step_jacobian
    from photogeom.parallelogram._step1 import _rect_condition

    _, B = complex_step_jacobian(_rect_condition, adj.reshape(-1, 8), (case.focal_length,))
    g = B[:, 0]
    vv = v.reshape(-1, 8)
    cosang = np.abs(np.sum(g * vv, -1)) / np.linalg.norm(g, axis=-1) / np.linalg.norm(vv, axis=-1)
    np.testing.assert_allclose(cosang, 1.0, atol=1e-8)


# --- exceptions -------------------------------------------------------------------------
GOOD = np.array([[-100.0, -80.0], [120.0, -90.0], [110.0, 70.0], [-90.0, 60.0]])


@pytest.mark.parametrize(
    ("points", "error", "message"),
    [
        (GOOD[:3], InputError, r"shape \(\.\.\., 4, 2\)"),
        (np.where(np.eye(4, 2, dtype=bool), np.nan, GOOD), InputError, "NaN or inf"),
        ([[0, 0], [1, 0], [2, 0], [0, 1]], DegenerateConfigurationError, "one line"),
        ([[0, 0], [1, 1e-12], [2, 0], [0, 1]], DegenerateConfigurationError, "one line"),
        (GOOD[[0, 2, 1, 3]], DegenerateConfigurationError, "self-intersecting"),
        ([[0, 0], [4, 0], [1, 1], [0, 4]], DegenerateConfigurationError, "not convex.*P3"),
        ([[0, 0], [0, 0], [1, 1], [0, 4]], DegenerateConfigurationError, "one line"),
    ],
)
def test_bad_quadrilaterals(points, error, message):
    with pytest.raises(error, match=message):
        check_quadrilateral(points)
    with pytest.raises(error, match=message):
        focal_length_from_rectangle(points)


def test_bad_focal_length_and_behind_camera():
    with pytest.raises(InputError, match="focal_length: must be positive"):
        image_vectors(GOOD, 0.0)
    with pytest.raises(InputError, match="focal_length: must be positive"):
        rectangularity_test(GOOD, -5.0)
    h = image_vectors(GOOD, 100.0)
    with pytest.raises(DegenerateConfigurationError, match=r"P3 .*behind the camera"):
        model_points([1.0, 0.5, -0.2, 0.7], h)
    with pytest.raises(InputError, match="alpha"):
        rectangularity_test(GOOD, 100.0, alpha=1.5)


def test_analytic_gradient_of_the_angle_matches_the_complex_step():
    from photogeom.core.adjustment import complex_step_jacobian
    from photogeom.parallelogram._step1 import _rect_condition, _rect_jacobian

    rng = np.random.default_rng(9)
    case = random_cases(rng, 500)
    obs = (case.photo_points + rng.normal(0, 2.0, case.photo_points.shape)).reshape(-1, 8)
    w_cs, B_cs = complex_step_jacobian(_rect_condition, obs, (case.focal_length,))
    w, B = _rect_jacobian(obs, case.focal_length)
    np.testing.assert_allclose(w, w_cs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(B, B_cs, rtol=1e-9, atol=1e-12 * np.abs(B_cs).max())
