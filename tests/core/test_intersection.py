"""Stereo intersection (seed 001, eqs. (2)-(4)) against OpenCV's triangulatePoints and
against configurations whose errors are known in closed form."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.core import FrameCamera
from photogeom.core.intersection import (
    BEHIND_1,
    BEHIND_2,
    OK,
    PARALLEL,
    intersect_cameras,
    intersect_simplified,
    intersect_strict,
    simplified_unsuitability,
)
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError

RNG = np.random.default_rng(4)
C = 0.153  # principal distance, metres (a 153 mm wide-angle aerial camera)


def aerial_pair(opk2=(0.0, 0.0, 0.0), c2=C, pp2=(0.0, 0.0)):
    """Normal case of aerial photography: 600 m base along U, flying height 1500 m."""
    cam1 = FrameCamera.from_opk(C, [0.0, 0.0, 1500.0], [0.0, 0.0, 0.0])
    cam2 = FrameCamera.from_opk(c2, [600.0, 0.0, 1500.0], opk2, pp2)
    return cam1, cam2


def terrain(n):
    return np.column_stack(
        [RNG.uniform(-200, 800, n), RNG.uniform(-500, 500, n), RNG.uniform(0, 100, n)]
    )


def opencv_triangulate(cam1, xy1, cam2, xy2):
    """cv2.triangulatePoints with P_i = K_i [R_cv | t_cv] from the cameras' OpenCV pose."""
    Ps = []
    for cam in (cam1, cam2):
        rvec, tvec = cam.opencv_pose()
        Rcv = cv2.Rodrigues(rvec)[0]
        Ps.append(cam.opencv_camera_matrix() @ np.hstack([Rcv, tvec[:, None]]))
    # photo (x right, y up) -> OpenCV image (x right, y down), same origin as K's
    uv1 = np.column_stack([xy1[:, 0], -xy1[:, 1]]).T.copy()
    uv2 = np.column_stack([xy2[:, 0], -xy2[:, 1]]).T.copy()
    H = cv2.triangulatePoints(Ps[0], Ps[1], uv1, uv2)
    return (H[:3] / H[3]).T


# --- accuracy ---------------------------------------------------------------------------
def test_strict_equals_opencv_without_noise():
    for _ in range(5):
        opk1 = RNG.uniform(-0.2, 0.2, 3)
        opk2 = RNG.uniform(-0.2, 0.2, 3)
        cam1 = FrameCamera.from_opk(C, RNG.uniform(-50, 50, 3) + np.array([0, 0, 1500]), opk1)
        cam2 = FrameCamera.from_opk(C, RNG.uniform(-50, 50, 3) + np.array([600, 0, 1500]), opk2)
        X = terrain(500)
        xy1, xy2 = cam1.project(X), cam2.project(X)
        ours = intersect_cameras(cam1, xy1, cam2, xy2, method="strict")
        ref = opencv_triangulate(cam1, xy1, cam2, xy2)
        assert np.all(ours.ok)
        scale = np.linalg.norm(X - cam1.projection_centre, axis=1)
        # noise-free: both are the true point; 1e-9 relative to the ~1500 m distance
        assert np.all(np.linalg.norm(ours.points - ref, axis=1) <= 1e-9 * scale)
        assert np.all(np.linalg.norm(ours.points - X, axis=1) <= 1e-9 * scale)
        assert np.all(np.abs(ours.distance) <= 1e-9 * scale)


def test_strict_midpoint_close_to_opencv_dlt_with_noise():
    cam1, cam2 = aerial_pair((0.01, -0.02, 0.03))
    X = terrain(2000)
    sigma = 5e-6  # 5 µm image noise
    xy1 = cam1.project(X) + RNG.normal(0, sigma, (2000, 2))
    xy2 = cam2.project(X) + RNG.normal(0, sigma, (2000, 2))
    ours = intersect_cameras(cam1, xy1, cam2, xy2, method="strict")
    ref = opencv_triangulate(cam1, xy1, cam2, xy2)
    # Both estimators put the point between the two rays and differ only in how they share
    # the gap: the midpoint halves the common perpendicular, the DLT minimises algebraic
    # image residuals weighted by depth. So for every pair their distance must stay below
    # half the perpendicular's length (where the DLT point would lie on one of the rays),
    # plus 1 mm of rounding and second-order slack; the perpendiculars here are ~5 cm.
    diff = np.linalg.norm(ours.points - ref, axis=1)
    assert np.all(diff <= 0.5 * np.abs(ours.distance) + 1e-3)
    # and as estimators they are equally good: median errors to the true points agree to
    # 5 %, and have the predicted size sigma * H / c * H / B = 5 cm * 2.5 ~ 0.12 m
    err = np.median(np.linalg.norm(ours.points - X, axis=1))
    err_cv = np.median(np.linalg.norm(ref - X, axis=1))
    assert abs(err - err_cv) < 0.05 * err_cv
    assert 0.06 < err < 0.25  # metres


def test_strict_parallax_is_common_perpendicular():
    n = 20_000  # more than two chunks of the kernel
    X1 = RNG.normal(size=(n, 3))
    X2 = RNG.normal(size=(n, 3))
    d1 = RNG.normal(size=(n, 3))
    d2 = RNG.normal(size=(n, 3))
    r = intersect_strict(X1, d1, X2, d2)
    P1 = X1 + r.scale[:, :1] * d1
    P2 = X2 + r.scale[:, 1:] * d2
    assert np.allclose(P2 - P1, r.parallax, atol=1e-12)
    assert np.allclose(np.einsum("ni,ni->n", r.parallax, d1), 0.0, atol=1e-8)
    assert np.allclose(np.einsum("ni,ni->n", r.parallax, d2), 0.0, atol=1e-8)
    assert np.allclose(np.abs(r.distance), np.linalg.norm(r.parallax, axis=1), atol=1e-12)
    assert np.allclose(r.points, 0.5 * (P1 + P2), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=12, max_size=12),
    st.floats(-3.0, 3.0),
)
def test_strict_minimises_distance_between_rays(values, dt):
    X1, d1, X2, d2 = (np.array(values[i : i + 3]) for i in range(0, 12, 3))
    if np.linalg.norm(np.cross(d1, d2)) < 1e-3 * (np.linalg.norm(d1) * np.linalg.norm(d2) + 1):
        return
    r = intersect_strict(X1, d1, X2, d2)
    t1, t2 = r.scale
    best = np.linalg.norm(X2 + t2 * d2 - X1 - t1 * d1)
    for a, b in ((dt, 0.0), (0.0, dt), (dt, -dt)):
        other = np.linalg.norm(X2 + (t2 + b) * d2 - X1 - (t1 + a) * d1)
        assert other >= best - 1e-9 * (1 + best)


def test_simplified_equals_strict_in_the_normal_case():
    cam1, cam2 = aerial_pair()
    X = terrain(400)
    a = intersect_cameras(cam1, cam1.project(X), cam2, cam2.project(X), method="simplified")
    assert np.all(a.ok)
    assert np.allclose(a.points, X, atol=1e-9 * 1500)  # 1.5 µm
    assert np.allclose(a.y_parallax, 0.0, atol=1e-9 * 1500)


def test_known_omega_error_gives_collinearity_y_parallax():
    """Restitution with a known omega error of camera 2 (seed 001, figure 5).

    Collinearity predicts: camera 2 rotated by d_omega reads the image point (x, y) as the
    ray R_omega (x, y, -c), which the correct camera images at
    (x', y') = -c (R_omega d)_xy / (R_omega d)_z. In the normal case both rays then meet the
    (U, W) plane at height ``W - H = -B c / (x1 - x')`` and the V values differ by
    ``p_y = h (y' - y1) / c`` with h the distance below the cameras.
    """
    cam1, cam2 = aerial_pair()
    X = terrain(300)
    xy1, xy2 = cam1.project(X), cam2.project(X)
    d_omega = np.radians(0.05)
    err2 = FrameCamera.from_opk(C, cam2.projection_centre, [d_omega, 0.0, 0.0])
    res = intersect_cameras(cam1, xy1, err2, xy2, method="simplified")
    d = np.column_stack([xy2, np.full(300, -C)]) @ matrix_from_opk([d_omega, 0.0, 0.0]).T
    xp = -C * d[:, 0] / d[:, 2]
    yp = -C * d[:, 1] / d[:, 2]
    h = 600.0 * C / (xy1[:, 0] - xp)
    assert np.allclose(res.points[:, 2], 1500.0 - h, rtol=0, atol=1e-7)  # 0.1 µm
    assert np.allclose(res.y_parallax, h * (yp - xy1[:, 1]) / C, rtol=1e-9, atol=1e-9)
    # and the textbook first-order formula of the image y-parallax of an omega error,
    # dy = (c + y^2 / c) d_omega (Kraus, Photogrammetry vol. 1, y-parallaxes of the
    # relative orientation; the sign is that of this package's rotation convention)
    first = (C + xy2[:, 1] ** 2 / C) * d_omega
    assert np.allclose(yp - xy2[:, 1], first, rtol=2e-3, atol=0)


def test_strict_with_known_error_is_consistent_with_projection():
    cam1, cam2 = aerial_pair()
    X = terrain(100)
    xy1, xy2 = cam1.project(X), cam2.project(X)
    err2 = FrameCamera.from_opk(
        C, cam2.projection_centre + np.array([0, 3.0, 0]), [0.002, -0.001, 0.003]
    )
    res = intersect_cameras(cam1, xy1, err2, xy2, method="strict")
    assert np.all(res.ok)
    P1 = res.points - 0.5 * res.parallax
    P2 = res.points + 0.5 * res.parallax
    # each foot point of the perpendicular lies on its ray, i.e. projects onto its image point
    assert np.allclose(cam1.project(P1), xy1, atol=1e-12)  # metres in the image: 1 pm
    assert np.allclose(err2.project(P2), xy2, atol=1e-12)
    assert np.abs(res.distance).max() > 0.5  # a 3 m by error shows


# --- flags and suitability --------------------------------------------------------------
def test_parallel_and_behind_are_flagged():
    X1 = np.zeros(3)
    X2 = np.array([1.0, 0.0, 0.0])
    d = np.array([[0.0, 0.0, -1.0], [0.5, 0.0, -1.0], [-0.5, 0.0, -1.0], [0.0, 0.0, 1.0]])
    d2 = np.array([[0.0, 0.0, -1.0], [-0.5, 0.0, -1.0], [0.5, 0.0, -1.0], [-1.0, 0.0, -1.0]])
    for fn in (intersect_strict, intersect_simplified):
        r = fn(X1, d, X2, d2)
        assert r.status[0] == PARALLEL and np.all(np.isnan(r.points[0]))
        assert r.status[1] == OK
        assert r.status[2] == BEHIND_1 | BEHIND_2  # the rays meet above the cameras
        assert r.status[3] == BEHIND_1


def test_simplified_flags_rays_along_v():
    # terrestrial pair, axes horizontal looking along +V, base along U
    R = matrix_from_opk([np.pi / 2, 0.0, 0.0])
    cam1 = FrameCamera(C, [0.0, 0.0, 0.0], R)
    cam2 = FrameCamera(C, [5.0, 0.0, 0.0], R)
    assert "V" in simplified_unsuitability(
        cam1.projection_centre, -R[:, 2], cam2.projection_centre, -R[:, 2]
    )
    with pytest.raises(DegenerateConfigurationError, match="does not suit"):
        intersect_cameras(
            cam1, [[0, 0]], cam2, [[-0.01, 0]], method="simplified", require_suitable=True
        )
    r = intersect_cameras(cam1, [[0.0, 0.0]], cam2, [[-0.01, 0.0]], method="simplified")
    assert r.status[0] & PARALLEL  # the central ray runs along V
    s = intersect_cameras(cam1, [[0.0, 0.0]], cam2, [[-0.01, 0.0]], method="strict")
    assert s.ok[0]


def test_base_in_v_direction_is_unsuitable():
    msg = simplified_unsuitability([0, 0, 1500], [0, 0, -1], [0, 600, 1500], [0, 0, -1])
    assert "base" in msg
    assert simplified_unsuitability([0, 0, 1500], [0, 0, -1], [600, 0, 1500], [0, 0, -1]) == ""
    # per point: both projected centres coincide in (U, W), the rays meet at t = 0
    r = intersect_simplified([0, 0, 1500], [[0.01, 0.02, -1]], [0, 600, 1500], [[0.02, -0.02, -1]])
    assert r.status[0] & (BEHIND_1 | BEHIND_2)


# --- shapes and bad input ---------------------------------------------------------------
def test_batching_over_leading_dimensions():
    X1 = RNG.normal(size=(4, 1, 3))
    X2 = RNG.normal(size=(4, 1, 3))
    d1 = RNG.normal(size=(4, 7, 3))
    d2 = RNG.normal(size=(1, 7, 3))
    r = intersect_strict(X1, d1, X2, d2)
    assert r.points.shape == (4, 7, 3) and r.status.shape == (4, 7) and r.scale.shape == (4, 7, 2)
    one = intersect_strict(X1[2, 0], d1[2, 3], X2[2, 0], d2[0, 3])
    assert np.allclose(one.points, r.points[2, 3])


def test_bad_input():
    with pytest.raises(InputError, match=r"direction1: expected an array of shape \(\.\.\., 3\)"):
        intersect_strict([0, 0, 0], [[1, 2]], [1, 0, 0], [[0, 0, 1]])
    with pytest.raises(InputError, match="do not broadcast"):
        intersect_strict(np.zeros((2, 3)), np.ones((3, 3)), np.zeros(3), np.ones((3, 3)))
    with pytest.raises(InputError, match="zero vector"):
        intersect_simplified([0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 1])
    with pytest.raises(InputError, match="NaN"):
        intersect_strict([0, 0, np.nan], [0, 0, 1], [1, 0, 0], [0, 0, 1])
    cam1, cam2 = aerial_pair()
    with pytest.raises(InputError, match="valid choices are simplified, strict"):
        intersect_cameras(cam1, [[0, 0]], cam2, [[0, 0]], method="dlt")
    with pytest.raises(InputError, match="same number of points"):
        intersect_cameras(cam1, [[0, 0]], cam2, [[0, 0], [1, 1]])


def test_bad_options_and_cameras():
    with pytest.raises(InputError, match="must be below 1"):
        intersect_strict([0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 1], parallel_tolerance=5.0)
    with pytest.raises(InputError, match="parallel_tolerance: must be positive"):
        intersect_simplified([0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 1], parallel_tolerance=0)
    for limit in (np.nan, 0.0, 90.0, 200.0):
        with pytest.raises(InputError, match="limit_deg"):
            simplified_unsuitability([0, 0, 0], [0, 0, -1], [1, 0, 0], [0, 0, -1], limit_deg=limit)
    _, cam2 = aerial_pair()
    with pytest.raises(InputError, match="camera1: expected a FrameCamera, got str"):
        intersect_cameras("camera", [[0, 0]], cam2, [[0, 0]])
