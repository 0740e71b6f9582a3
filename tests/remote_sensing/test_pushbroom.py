"""Push-broom scanners: version 1 against direct formulas and a frame camera, version 2
round trips image -> ground -> image, restitution of a forward/backward pair."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.core.camera import FrameCamera
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.remote_sensing import (
    LineSensor,
    PolynomialTrajectory,
    PushbroomScanner,
    ground_to_image_parallel,
    restitute_pair,
)

C = 10_000.0  # principal distance, pixels
PIXELS = 6001
PERIOD = 1e-3  # s per line
H = 5000.0  # flying height, m
SPEED = 100.0  # m/s: 0.1 m per line


def ground(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-1000, 4000, n), rng.uniform(-1000, 1000, n), rng.uniform(0, 300, n)]


def v1(tilt_deg: float, attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> PushbroomScanner:
    sensor = LineSensor(C, PIXELS, np.deg2rad(tilt_deg), PERIOD)
    return PushbroomScanner(
        sensor, PolynomialTrajectory.straight([0, 0, H], [SPEED, 0, 0], attitude)
    )


def v2(coef: np.ndarray | None = None) -> PushbroomScanner:
    sensor = LineSensor(C, PIXELS, np.deg2rad(15.0), PERIOD)
    pos = [[0.0, SPEED, 0.4], [0.0, 2.0, -0.1], [H, 0.5, -0.05]]
    att = [[0.01, 0.002, -1e-4], [-0.02, 0.001, 2e-4], [0.05, -0.003, 1e-4]]
    return PushbroomScanner(sensor, PolynomialTrajectory(pos, att if coef is None else coef))


@pytest.mark.parametrize("tilt", [0.0, 25.0, -25.0])
def test_version1_by_hand(tilt: float) -> None:
    # Level flight along X at height H, sensor tilted by tau about its y axis: a point
    # (X, Y, Z) is imaged when X - X0(t) = (H - Z) tan(tau), i.e.
    # t = (X - (H - Z) tan tau) / v, at pixel j0 + c Y cos(tau) / (H - Z)... for tau = 0;
    # in general y = -c r2.D / r3.D = c Y cos(tau) / (H - Z) with D = X - X0(t).
    X = ground(200)
    res = ground_to_image_parallel(v1(tilt), X)
    tau = np.deg2rad(tilt)
    t = (X[:, 0] - (H - X[:, 2]) * np.tan(tau)) / SPEED
    np.testing.assert_allclose(res.time, t, atol=1e-9)  # 1 ns
    y = C * X[:, 1] * np.cos(tau) / (H - X[:, 2])
    np.testing.assert_allclose((PIXELS - 1) / 2 - res.pixel, y, atol=1e-8)  # pixels
    assert res.in_front.all()


@pytest.mark.parametrize("tilt", [0.0, 20.0, -20.0])
def test_version1_iteration_equals_the_direct_formula_and_a_frame_camera(tilt: float) -> None:
    scanner = v1(tilt, (0.02, -0.03, 0.04))
    X = ground(300)
    direct = ground_to_image_parallel(scanner, X)
    it = scanner.ground_to_image(X)
    np.testing.assert_allclose(it.line, direct.line, atol=1e-6)  # lines
    np.testing.assert_allclose(it.pixel, direct.pixel, atol=1e-6)  # pixels
    assert it.converged.all() and it.iterations.max() == 1  # exact start, one check step
    # At its imaging time the point projects onto the sensor line (x = 0) of a frame
    # camera with the same orientation, at y = j0 - pixel.
    for k in range(0, 300, 37):
        t = direct.time[k]
        cam = FrameCamera(C, scanner.trajectory.position_at(t), scanner.rotation_at(t))
        xy = cam.project(X[k : k + 1])[0]
        assert abs(xy[0]) < 1e-6  # pixels
        assert xy[1] == pytest.approx((PIXELS - 1) / 2 - direct.pixel[k], abs=1e-6)


def test_version2_round_trip_image_ground_image() -> None:
    scanner = v2()
    rng = np.random.default_rng(3)
    line = rng.uniform(0, 40_000, 500)
    pixel = rng.uniform(0, PIXELS - 1, 500)
    height = rng.uniform(0, 300, 500)
    G = scanner.image_to_ground(line, pixel, height)
    back = scanner.ground_to_image(G)
    assert back.converged.all()
    np.testing.assert_allclose(back.line, line, atol=1e-5)  # lines
    np.testing.assert_allclose(back.pixel, pixel, atol=1e-5)  # pixels
    # Newton from the linearised start: a handful of iterations, not the seed's fixed 3.
    assert 2 <= back.iterations.max() <= 8


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    st.lists(st.floats(-2e-3, 2e-3), min_size=3, max_size=3),
    st.lists(st.floats(-1e-4, 1e-4), min_size=3, max_size=3),
    st.floats(0, 30_000),
    st.floats(0, PIXELS - 1),
)
def test_round_trip_property(
    a0: list[float], a1: list[float], a2: list[float], line: float, pixel: float
) -> None:
    scanner = v2(np.array([a0, a1, a2]).T)
    G = scanner.image_to_ground(line, pixel, 120.0)
    back = scanner.ground_to_image(G)
    assert bool(back.converged)
    assert float(back.line) == pytest.approx(line, abs=1e-5)  # lines
    assert float(back.pixel) == pytest.approx(pixel, abs=1e-5)  # pixels


def test_ground_to_image_to_ground_on_a_dtm() -> None:
    scanner = v2()

    def dtm(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 150.0 + 100.0 * np.sin(x / 700.0) * np.cos(y / 500.0)

    X = ground(100, seed=5)
    X[:, 2] = dtm(X[:, 0], X[:, 1])
    img = scanner.ground_to_image(X)
    back = scanner.image_to_ground(img.line, img.pixel, dtm, tolerance=1e-6)
    np.testing.assert_allclose(back, X, atol=1e-4)  # 0.1 mm


def test_scan_plane_normal_rate_is_its_time_derivative() -> None:
    # The analytic derivative that Newton's method uses, against central differences.
    from photogeom.remote_sensing.pushbroom import _scan_normal_and_rate

    scanner = v2()
    att = scanner.trajectory
    t = np.linspace(-20.0, 40.0, 7)
    m = scanner.sensor.mounting[:, 0]
    rate = att.attitude_rate_at(t)
    r1, dr1 = _scan_normal_and_rate(att.attitude_at(t), rate, m)
    np.testing.assert_allclose(r1, scanner.rotation_at(t)[:, :, 0], atol=1e-15)
    h = 1e-4  # s
    num = (scanner.rotation_at(t + h)[:, :, 0] - scanner.rotation_at(t - h)[:, :, 0]) / (2 * h)
    np.testing.assert_allclose(dr1, num, atol=1e-10)  # 1/s


def test_non_convergence_is_flagged_not_hidden() -> None:
    res = v2().ground_to_image(ground(20), max_iterations=1)
    assert not res.converged.all()
    assert np.all(res.iterations == 1)


def test_standing_start_is_flagged_or_solved_never_raised() -> None:
    # At rest at t = 0, accelerating along X: no direct start; Newton from t = 0 has a zero
    # derivative there, so it stops and flags the points instead of calling them solved.
    sensor = LineSensor(C, PIXELS, 0.0, PERIOD)
    still = PushbroomScanner(sensor, PolynomialTrajectory([[0, 0, 2.0], [0, 0, 0], [H, 0, 0]]))
    X = ground(10)
    X[:, 0] = np.abs(X[:, 0]) + 500.0
    res = still.ground_to_image(X)
    assert not res.converged.any()
    # Started near the answer (t = sqrt(X / 2)), the same points converge.
    res = still.ground_to_image(X, initial_time=np.sqrt(X[:, 0] / 2.0) + 1.0)
    assert res.converged.all()
    np.testing.assert_allclose(res.time, np.sqrt(X[:, 0] / 2.0), atol=1e-6)  # seconds


def test_restitution_with_true_orientation_is_exact() -> None:
    fwd, bwd = v1(20.0), v1(-20.0)
    X = ground(50)
    a, b = fwd.ground_to_image(X), bwd.ground_to_image(X)
    res = restitute_pair(fwd, (a.line, a.pixel), bwd, (b.line, b.pixel))
    assert res.ok.all()
    np.testing.assert_allclose(res.points, X, atol=1e-6)  # 1 um
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-6)


def test_restitution_with_orientation_errors() -> None:
    fwd, bwd = v1(20.0), v1(-20.0)
    X = ground(50)
    a, b = fwd.ground_to_image(X), bwd.ground_to_image(X)
    # A common height error of both sensors moves the model down by the same amount.
    f2 = PushbroomScanner(fwd.sensor, fwd.trajectory.perturbed((0, 0, -10.0)))
    b2 = PushbroomScanner(bwd.sensor, bwd.trajectory.perturbed((0, 0, -10.0)))
    res = restitute_pair(f2, (a.line, a.pixel), b2, (b.line, b.pixel))
    np.testing.assert_allclose(res.points - X, [[0, 0, -10.0]] * 50, atol=1e-6)
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-6)
    # A roll error of one sensor only leaves y-parallax: the rays no longer meet.
    b3 = PushbroomScanner(bwd.sensor, bwd.trajectory.perturbed(attitude_error=(1e-3, 0, 0)))
    res = restitute_pair(fwd, (a.line, a.pixel), b3, (b.line, b.pixel))
    assert np.all(np.abs(res.distance) > 0.5)  # metres: 1 mrad at ~5 km, foreshortened
    assert np.all(np.abs(res.y_parallax) > 0.5)


def test_bad_input() -> None:
    with pytest.raises(InputError, match="pixels"):
        LineSensor(C, 1)
    with pytest.raises(InputError, match="tilt"):
        LineSensor(C, 100, tilt=2.0)
    with pytest.raises(InputError, match="shape"):
        PolynomialTrajectory([[0.0, 1.0], [0.0, 1.0]])
    with pytest.raises(InputError, match="straight"):
        ground_to_image_parallel(v2(), ground(3))
    with pytest.raises(InputError, match="points"):
        v1(0.0).ground_to_image([[0.0, 1.0]])
    scanner = PushbroomScanner(
        LineSensor(C, 100), PolynomialTrajectory.straight([0, 0, H], [0, SPEED, 0])
    )
    with pytest.raises(DegenerateConfigurationError, match="scan plane"):
        ground_to_image_parallel(scanner, ground(3))
    assert not scanner.ground_to_image(ground(3)).converged.any()  # flagged, not raised
    up = PushbroomScanner(
        LineSensor(C, 100), PolynomialTrajectory.straight([0, 0, H], [SPEED, 0, 0], (np.pi, 0, 0))
    )
    with pytest.raises(DegenerateConfigurationError, match="downwards"):
        up.image_to_ground(0.0, 50.0)


# --- interior orientation: principal distance and principal point ----------------------

PP = (40.0, -25.0)  # (x_h, y_h), pixels


def with_interior(
    scanner: PushbroomScanner, dc: float = 0.0, dpp: tuple[float, float] = (0.0, 0.0)
) -> PushbroomScanner:
    return PushbroomScanner(scanner.sensor.perturbed(dc, dpp), scanner.trajectory)


def test_principal_point_round_trip_and_frame_camera() -> None:
    # With a principal point (x_h, y_h) the image vector is (-x_h, y - y_h, -c): a frame
    # camera with that principal point, at the imaging time, images the point on the
    # sensor line x = 0 at y = j0 - pixel (independent collinearity code).
    scanner = with_interior(v2(), 0.0, PP)
    assert scanner.sensor.principal_point == PP
    rng = np.random.default_rng(11)
    line, pixel = rng.uniform(0, 40_000, 300), rng.uniform(0, PIXELS - 1, 300)
    G = scanner.image_to_ground(line, pixel, rng.uniform(0, 300, 300))
    back = scanner.ground_to_image(G)
    assert back.converged.all()
    np.testing.assert_allclose(back.line, line, atol=1e-5)  # lines
    np.testing.assert_allclose(back.pixel, pixel, atol=1e-5)  # pixels
    for k in range(0, 300, 41):
        t = back.time[k]
        cam = FrameCamera(C, scanner.trajectory.position_at(t), scanner.rotation_at(t), PP)
        xy = cam.project(G[k : k + 1])[0]
        assert abs(xy[0]) < 1e-6  # pixels: on the sensor line
        assert xy[1] == pytest.approx((PIXELS - 1) / 2 - pixel[k], abs=1e-6)  # pixels
    # Version 1: the direct formula with x_h equals the iteration.
    flat = with_interior(v1(20.0, (0.01, -0.02, 0.03)), 0.0, PP)
    X = ground(100, seed=12)
    direct, it = ground_to_image_parallel(flat, X), flat.ground_to_image(X)
    np.testing.assert_allclose(it.line, direct.line, atol=1e-6)  # lines
    np.testing.assert_allclose(it.pixel, direct.pixel, atol=1e-6)  # pixels
    assert it.iterations.max() == 1


def test_principal_point_across_the_line_is_a_look_angle() -> None:
    # x_h turns the scan plane about the sensor's y axis by -atan(x_h / c): the sensor
    # with tilt tau and x_h images like one with tilt tau - atan(x_h / c), x_h = 0 (same
    # line; the pixel differs only by the y_h shift).
    X = ground(100, seed=13)
    a = ground_to_image_parallel(with_interior(v1(20.0), 0.0, (300.0, 7.0)), X)
    b = ground_to_image_parallel(v1(20.0 - np.degrees(np.arctan(300.0 / C))), X)
    np.testing.assert_allclose(a.line, b.line, atol=1e-7)  # lines
    # y = y_h - c p2 / p3 with p in the tilted frame: cos(atan(x_h/c)) scales c p2/p3.
    alpha = np.arctan(300.0 / C)
    y_b = (PIXELS - 1) / 2 - b.pixel
    y_a = (PIXELS - 1) / 2 - a.pixel
    np.testing.assert_allclose(y_a, 7.0 + y_b / np.cos(alpha), atol=1e-7)  # pixels


def _pair_images(X: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    a = ground_to_image_parallel(v1(20.0), X)
    b = ground_to_image_parallel(v1(-20.0), X)
    return (a.line, a.pixel), (b.line, b.pixel)


TAU = np.deg2rad(20.0)


def test_common_focal_error_scales_across_track_only() -> None:
    # The sensor line is on x = 0: the along-track look angle of every ray is the tilt,
    # whatever c. So both sensors with c + dc keep X and Z exactly and scale the distance
    # from the flight line (Y = 0) by c / (c + dc), with no parallax.
    X = ground(200, seed=14)
    im_f, im_b = _pair_images(X)
    dc = 50.0  # pixels: 0.5 %
    res = restitute_pair(with_interior(v1(20.0), dc), im_f, with_interior(v1(-20.0), dc), im_b)
    assert res.ok.all()
    np.testing.assert_allclose(res.points[:, [0, 2]], X[:, [0, 2]], atol=1e-6)  # 1 um
    np.testing.assert_allclose(res.points[:, 1], X[:, 1] * C / (C + dc), atol=1e-6)  # m
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-6)  # m


def test_focal_error_of_one_sensor_gives_y_parallax_growing_across_track() -> None:
    # Forward c + dc: its ray meets the true height at Y c / (c + dc), the backward one at
    # Y: y-parallax (ray 1 -> ray 2) ~ Y dc / c, to first order (|Y| / (H - Z) <= 0.06 keeps
    # the perpendicular's tilt out of Y below 0.4 %).
    X = ground(200, seed=15)
    X[:, 1] = np.linspace(-300.0, 300.0, 200)
    im_f, im_b = _pair_images(X)
    dc = 5.0  # pixels
    res = restitute_pair(with_interior(v1(20.0), dc), im_f, v1(-20.0), im_b)
    pred = X[:, 1] * dc / C
    np.testing.assert_allclose(res.y_parallax, pred, rtol=5e-3, atol=1e-6)  # 0.5 %, 1 um
    np.testing.assert_allclose(res.points[:, 2], X[:, 2], atol=1e-3)  # mm: heights stay


def test_common_principal_point_error_along_the_line_shears_the_model() -> None:
    # dy_h on both sensors turns every ray across the flight: at height Z the ray moves by
    # -(H - Z) dy_h / (c cos tau) in Y, the same for both looks (equal tilts), so the rays
    # still meet and the model is sheared: the shift grows with the depth below the sensor
    # (vertical lines tilt), X and Z stay.
    X = ground(200, seed=16)
    im_f, im_b = _pair_images(X)
    dyh = 3.0  # pixels
    f, b = with_interior(v1(20.0), 0.0, (0, dyh)), with_interior(v1(-20.0), 0.0, (0, dyh))
    res = restitute_pair(f, im_f, b, im_b)
    shift = -(H - X[:, 2]) * dyh / (C * np.cos(TAU))
    np.testing.assert_allclose(res.points[:, 1] - X[:, 1], shift, atol=1e-6)  # m
    np.testing.assert_allclose(res.points[:, [0, 2]], X[:, [0, 2]], atol=1e-6)  # m
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-6)  # m
    # One sensor only: y-parallax (H - Z) dy_h / (c cos tau) to first order, as a roll.
    res = restitute_pair(f, im_f, v1(-20.0), im_b)
    pred = (H - X[:, 2]) * dyh / (C * np.cos(TAU))
    np.testing.assert_allclose(res.y_parallax, pred, rtol=0.05)  # |Y|/H <= 0.2: 5 %
    assert np.all(np.abs(res.y_parallax) > 0.9 * np.abs(pred))


@pytest.mark.parametrize(("dxh_f", "dxh_b"), [(60.0, 0.0), (0.0, -60.0), (60.0, 60.0)])
def test_principal_point_error_across_the_line_changes_look_angles(
    dxh_f: float, dxh_b: float
) -> None:
    # On the flight line's vertical plane (Y = 0) the rays stay in the X-Z plane and meet
    # exactly. dx_h turns a look by -alpha, alpha = atan(dx_h / c); from the same stations
    # X_f = X - (H - Z) tan(tau), X_b = X + (H - Z) tan(tau) the rays meet at
    #   H - Z' = (H - Z) 2 tan(tau) / (tan(tau - alpha_f) + tan(tau + alpha_b)),
    #   X' = X_f + (H - Z') tan(tau - alpha_f).
    # One sensor: heights scale (B/H changes, first order); both equal: the model shifts
    # along the flight by ~ -(H - Z) alpha / cos^2 tau and heights move only to 2nd order.
    X = ground(100, seed=17)
    X[:, 1] = 0.0
    im_f, im_b = _pair_images(X)
    f = with_interior(v1(20.0), 0.0, (dxh_f, 0.0))
    b = with_interior(v1(-20.0), 0.0, (dxh_b, 0.0))
    res = restitute_pair(f, im_f, b, im_b)
    af, ab = np.arctan(dxh_f / C), np.arctan(dxh_b / C)
    depth = (H - X[:, 2]) * 2 * np.tan(TAU) / (np.tan(TAU - af) + np.tan(TAU + ab))
    x_f = X[:, 0] - (H - X[:, 2]) * np.tan(TAU)
    np.testing.assert_allclose(res.points[:, 2], H - depth, atol=1e-6)  # m
    np.testing.assert_allclose(res.points[:, 0], x_f + depth * np.tan(TAU - af), atol=1e-6)
    np.testing.assert_allclose(res.points[:, 1], 0.0, atol=1e-6)  # m
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-6)  # m
    dz = res.points[:, 2] - X[:, 2]
    if dxh_f == dxh_b:
        # Second order: tan(tau - a) + tan(tau + a) = 2 tan(tau) (1 + a^2 / cos^2 tau + ...),
        # so the model rises by (H - Z) a^2 / cos^2 tau (0.2 m here; 60 px would give 10 m
        # on one sensor).
        np.testing.assert_allclose(dz, (H - X[:, 2]) * af**2 / np.cos(TAU) ** 2, rtol=0.01)
        dx = -(H - X[:, 2]) * af / np.cos(TAU) ** 2
        np.testing.assert_allclose(res.points[:, 0] - X[:, 0], dx, rtol=0.01)
    else:
        assert np.abs(dz).min() > 1.0  # m: first order, ~ H alpha / (2 sin tau cos tau)


def test_interior_errors_bad_input() -> None:
    sensor = LineSensor(C, 100)
    with pytest.raises(DegenerateConfigurationError, match="principal distance"):
        sensor.perturbed(-C)
    with pytest.raises(InputError, match="principal_point_error"):
        sensor.perturbed(0.0, (1.0, 2.0, 3.0))
    with pytest.raises(InputError, match="principal_point"):
        LineSensor(C, 100, 0.0, 1e-3, (1.0,))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="90 deg"):
        LineSensor(C, 100, -1.4, 1e-3, (0.5 * C, 0.0))
    with pytest.raises(InputError, match="principal_point"):
        LineSensor(C, 100, 0.0, 1e-3, (np.nan, 0.0))
