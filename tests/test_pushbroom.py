"""Push-broom scanners: version 1 against direct formulas and a frame camera, version 2
round trips image -> ground -> image, restitution of a forward/backward pair."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.core.camera import FrameCamera
from photogeom.core.errors import DegenerateConfigurationError, InputError
from photogeom.core.pushbroom import (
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
    from photogeom.core.pushbroom import _scan_normal_and_rate

    scanner = v2()
    att = scanner.trajectory
    t = np.linspace(-20.0, 40.0, 7)
    m = scanner.sensor.mounting[:, 0]
    rate = att._poly(att.attitude, t, derivative=True)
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
