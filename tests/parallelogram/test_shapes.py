"""Any known shape parameter (van den Heuvel 1997, eqs. 17-18) and the focal length from
every condition the input gives (_shape_conditions, _focal_conditions, _shape_stage):
noise-free exactness, OpenCV's calibration as the independent check of the object-point
conditions, the defect of issue 11 (5 of 300 refused) reproduced and gone, a Hypothesis
test of the refusals, and the stated standard deviations against Monte Carlo."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pg_cases import parallelogram, random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import OrientationResult, problem_from_json

OBJ = parallelogram(np.array(3.6), np.array(3.0), np.radians(75.0))  # 3.6 m x 3 m, 75 deg
CAM = FrameCamera(1000.0, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([70.0, 15.0, 5.0])))
XY = CAM.project(OBJ)


def _segment(p, a, b):
    return float(np.linalg.norm(p[b] - p[a]))


SEGMENTS = {"P1P2": (0, 1), "P2P3": (1, 2), "P3P4": (2, 3), "P4P1": (3, 0)}
SEGMENTS |= {"P1P3": (0, 2), "P2P4": (1, 3)}


def _ratio(num, den):
    return {
        "numerator": num,
        "denominator": den,
        "value": _segment(OBJ, *SEGMENTS[num]) / _segment(OBJ, *SEGMENTS[den]),
    }


@pytest.mark.parametrize(
    "shape",
    [
        {"angle_deg": 75.0},
        {"segment_ratio": _ratio("P1P3", "P1P2")},
        {"segment_ratio": _ratio("P2P4", "P4P1")},
        {"segment_ratio": _ratio("P1P3", "P2P4")},
        {"width_height_ratio": 1.2, "angle_deg": 75.0},
        {"angle_deg": 75.0, "segment_ratio": _ratio("P3P4", "P2P4")},
    ],
)
def test_noise_free_known_shape_gives_the_true_focal_length(shape):
    res = orient_parallelogram(XY, frame="photo", shape=shape, refine=False)
    assert res.focal_length_source == "shape"
    assert res.focal_length == pytest.approx(1000.0, rel=1e-9)
    assert res.angle_deg == pytest.approx(75.0, rel=1e-9)
    assert res.width_height_ratio == pytest.approx(1.2, rel=1e-9)
    assert res.shape_test.dof == len(res.shape_test.conditions) - 1
    assert res.shape_test.statistic < 1e-12


def test_a_known_angle_with_a_given_focal_length_is_tested_and_imposed():
    rng = np.random.default_rng(3)
    xy = XY + rng.normal(0.0, 0.3, XY.shape)
    res = orient_parallelogram(
        xy, frame="photo", focal_length=1000.0, shape={"angle_deg": 75}, sigma=0.3, refine=False
    )
    assert res.focal_length_source == "given" and res.shape_test.dof == 1
    assert bool(res.shape_test.accepted)
    assert res.angle_deg == pytest.approx(75.0, abs=1e-9)  # imposed on the corners
    wrong = orient_parallelogram(
        xy, frame="photo", focal_length=1000.0, shape={"angle_deg": 60}, sigma=0.3, refine=False
    )
    assert not bool(wrong.shape_test.accepted) and wrong.shape_test.p_value < 1e-6
    assert any("rejected" in w for w in wrong.warnings[()])
    assert wrong.angle_deg == pytest.approx(res.angle_deg, abs=1.0)  # not imposed


@pytest.mark.parametrize(
    ("shape", "message"),
    [
        ({"segment_ratio": {"numerator": "P3P4", "denominator": "P1P2", "value": 1}}, "always 1"),
        ({"segment_ratio": {"numerator": "P4P1", "denominator": "P2P3", "value": 1}}, "always 1"),
        ({"segment_ratio": {"numerator": "P1P5", "denominator": "P2P3", "value": 1}}, "P1P5"),
        (
            {
                "width_height_ratio": 1.2,
                "segment_ratio": {"numerator": "P3P4", "denominator": "P4P1", "value": 1.2},
            },
            "twice",
        ),
        (
            {"width_height_ratio": 1.2, "angle_deg": 75, "segment_ratio": _ratio("P1P3", "P2P4")},
            "at most two",
        ),
        ({"angle_deg": 180}, "angle_deg: expected an angle"),
        ({"colour": 1}, "unknown field 'colour'"),
    ],
)
def test_bad_shapes_are_refused_in_one_sentence(shape, message):
    with pytest.raises(InputError, match=message):
        orient_parallelogram(XY, frame="photo", shape=shape)
    with pytest.raises(InputError, match=message):
        problem_from_json({"image_points": XY.tolist(), "frame": "photo", "shape": shape})


def test_reversed_segment_names_are_the_same_segment():
    a = orient_parallelogram(
        XY, frame="photo", shape={"segment_ratio": _ratio("P1P3", "P1P2")}, refine=False
    )
    r = _ratio("P1P3", "P1P2") | {"numerator": "P3P1", "denominator": "P2P1"}
    b = orient_parallelogram(XY, frame="photo", shape={"segment_ratio": r}, refine=False)
    assert a.focal_length == b.focal_length


def _opencv_focal(plane, xy, c0):
    """cv2.calibrateCamera on one view of the planar points, principal point fixed at 0."""
    obj = np.c_[plane, np.zeros(4)].astype(np.float64)
    img = np.c_[xy[:, 0], -xy[:, 1]].astype(np.float64)  # photo (y up) -> image (v down)
    K0 = np.array([[c0, 0, 0], [0, c0, 0], [0, 0, 1.0]])
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_ZERO_TANGENT_DIST
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
    )
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 500, 1e-15)
    out = cv2.calibrateCamera(
        [obj.astype(np.float32)],
        [img.astype(np.float32)],
        (4000, 4000),
        K0,
        np.zeros(5),
        flags=flags,
        criteria=criteria,
    )
    return out[1][0, 0]


def _defect_cases():
    case = random_cases(np.random.default_rng(11), 300, rectangle=True, max_tilt_deg=60.0)
    rng = np.random.default_rng(5)
    return case, case.photo_points + rng.normal(0.0, 0.5, case.photo_points.shape)


def test_known_object_points_fix_the_focal_length_as_opencv_calibrates_it():
    """Four known coplanar points: the two homography conditions by least squares are the
    maximum-likelihood focal length, the one OpenCV's calibration finds (to its tolerance)."""
    case, xy = _defect_cases()
    res = orient_parallelogram(
        xy[:12],
        frame="photo",
        shape="rectangle",
        object_points=case.object_points[:12],
        sigma=0.5,
        refine=False,
    )
    assert res.focal_length_source == "object_points"
    for i in range(12):
        plane = case.object_points[i, :, :2]
        c_cv = _opencv_focal(plane, xy[i], 1.1 * case.focal_length[i])
        assert res.focal_length[i] == pytest.approx(c_cv, rel=1e-5)


def test_the_defect_rectangle_with_object_points_solves_all_300():
    """Issue 11, defect 1: on main 5 of 300 such problems (9 with this seed) were refused
    ("optical axis perpendicular", "c^2 <= 0"); every one now solves, within its stated
    standard deviation of the truth."""
    case, xy = _defect_cases()
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.5, "errors": "status"}
    res = orient_parallelogram(xy, object_points=case.object_points, refine=True, **kw)
    assert np.all(res.status == "ok"), res.message[res.status != "ok"]
    z = (res.focal_length - case.focal_length) / np.sqrt(res.covariance["focal_length"])
    assert np.max(np.abs(z)) < 5.0
    assert 0.85 < np.std(z) < 1.15
    # without the points, the right angle alone: the refused ones name the vanishing point
    alone = orient_parallelogram(xy, refine=False, **kw)
    for m in alone.message[alone.status != "ok"]:
        assert "near infinity" in m or "c^2 <= 0" in m


def _vanishing_distance(xy, pair):
    """Independent: the distance (in image sizes) of a vanishing point, by OpenCV's line fit
    of each side (two points, so the line through them) and their intersection."""
    (a, b), (c, d) = pair
    lines = [
        cv2.fitLine(np.float32(xy[[i, j]]), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        for i, j in ((a, b), (c, d))
    ]
    (vx1, vy1, x1, y1), (vx2, vy2, x2, y2) = lines
    det = vx1 * (-vy2) - (-vx2) * vy1
    if abs(det) < 1e-12:
        return math.inf
    s = ((x2 - x1) * (-vy2) - (-vx2) * (y2 - y1)) / det
    p = np.array([x1 + s * vx1, y1 + s * vy1])
    return float(np.linalg.norm(p) / np.max(np.linalg.norm(xy, axis=-1)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.floats(20.0, 60.0))
def test_random_rectangles_solve_or_name_the_cause(seed, tilt):
    """Rectangles with all four object points, 0.5 px noise, tilt 20-60 deg: solved. The same
    without the points (the right angle alone): solved, or refused with the cause the
    geometry shows (a vanishing point near infinity, else no real c)."""
    case = random_cases(
        np.random.default_rng(seed), 1, rectangle=True, min_tilt_deg=tilt, max_tilt_deg=tilt
    )
    xy = case.photo_points[0] + np.random.default_rng(seed + 1).normal(0.0, 0.5, (4, 2))
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.5, "refine": False}
    res = orient_parallelogram(xy, object_points=case.object_points[0], **kw)
    assert res.status == "ok" and np.isfinite(res.focal_length)
    try:
        orient_parallelogram(xy, **kw)
    except DegenerateConfigurationError as exc:
        far = [_vanishing_distance(xy, p) > 10.0 for p in (((0, 1), (3, 2)), ((0, 3), (1, 2)))]
        text = str(exc)
        if all(far):
            assert "perpendicular" in text
        elif far[0]:
            assert "P1P2 and P3P4 are parallel" in text
        elif far[1]:
            assert "P2P3 and P4P1 are parallel" in text
        else:
            assert "c^2 <= 0" in text


def _monte_carlo(shape, n, sigma, *, focal_length=None, object_points=None):
    rng = np.random.default_rng(77)
    xy = XY + rng.normal(0.0, sigma, (n, 4, 2))
    kw = {"frame": "photo", "shape": shape, "sigma": sigma, "focal_length": focal_length}
    mc = orient_parallelogram(xy, object_points=object_points, refine=False, errors="status", **kw)
    one = orient_parallelogram(XY, object_points=object_points, refine=True, **kw)
    assert np.all(mc.status == "ok")
    return mc, one


def test_stated_focal_sigma_matches_monte_carlo_for_angle_and_ratio():
    mc, one = _monte_carlo({"angle_deg": 75, "width_height_ratio": 1.2}, 2000, 0.2)
    stated = math.sqrt(one.covariance["focal_length"])
    assert np.std(mc.focal_length) == pytest.approx(stated, rel=0.10)
    # the test of the one redundant condition: chi^2(1), mean 1
    assert np.mean(mc.shape_test.statistic) == pytest.approx(1.0, rel=0.10)


def test_stated_rotation_sigma_matches_monte_carlo_for_a_known_angle():
    """The covariance is that of the solution with the conditions imposed: the rows whose
    test accepted them (about 95 % at alpha = 0.05); the rejected ones keep the observed
    corners, so their scatter is that of a parallelogram of unknown shape."""
    mc, one = _monte_carlo({"angle_deg": 75}, 2000, 0.2, focal_length=1000.0, object_points=OBJ)
    accepted = mc.shape_test.accepted
    assert 0.92 < np.mean(accepted) < 0.98
    stated = np.sqrt(np.diag(one.covariance["omega_phi_kappa_deg"]))
    scatter = np.std(mc.exterior_orientation["omega_phi_kappa_deg"][accepted], axis=0)
    np.testing.assert_allclose(scatter, stated, rtol=0.10)


def test_shape_test_and_camera_round_trip_through_json():
    res = orient_parallelogram(
        XY + 0.2,
        frame="photo",
        shape={"angle_deg": 75, "width_height_ratio": 1.2},
        object_points=OBJ,
        refine=True,
    )
    out = res.to_json()
    assert out["shape_test"]["conditions"] == ["object points"]
    assert set(out["camera"]) == {
        "focal_length",
        "projection_centre",
        "rotation_matrix",
        "omega_phi_kappa_deg",
    }
    assert OrientationResult.from_json(out).to_json() == out
    pixel = orient_parallelogram(
        XY * [1, -1] + [640, 480],
        principal_point=[640, 480],
        focal_length=1000.0,
        object_points=OBJ,
    )
    assert pixel.to_json()["camera"]["principal_point"] == [640.0, 480.0]
    np.testing.assert_allclose(pixel.camera["projection_centre"], CAM.projection_centre, atol=1e-9)
