"""The rectangularity test and adjustment (van den Heuvel 1997, eq. 20)."""

import numpy as np

from pg_cases import parallelogram, random_cases
from photogeom.parallelogram import (
    angle_at_p1,
    distance_ratios_volumetric,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
)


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
    from photogeom.parallelogram._rectangularity import _rect_condition

    _, B = complex_step_jacobian(_rect_condition, adj.reshape(-1, 8), (case.focal_length,))
    g = B[:, 0]
    vv = v.reshape(-1, 8)
    cosang = np.abs(np.sum(g * vv, -1)) / np.linalg.norm(g, axis=-1) / np.linalg.norm(vv, axis=-1)
    np.testing.assert_allclose(cosang, 1.0, atol=1e-8)


def test_analytic_gradient_of_the_angle_matches_the_complex_step():
    from photogeom.core.adjustment import complex_step_jacobian
    from photogeom.parallelogram._rectangularity import _rect_condition, _rect_jacobian

    rng = np.random.default_rng(9)
    case = random_cases(rng, 500)
    obs = (case.photo_points + rng.normal(0, 2.0, case.photo_points.shape)).reshape(-1, 8)
    w_cs, B_cs = complex_step_jacobian(_rect_condition, obs, (case.focal_length,))
    w, B = _rect_jacobian(obs, case.focal_length)
    np.testing.assert_allclose(w, w_cs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(B, B_cs, rtol=1e-9, atol=1e-12 * np.abs(B_cs).max())


def check_ok(xy):
    from photogeom.core.quadrilateral import quadrilateral_status

    return quadrilateral_status(xy)[0] == 0
