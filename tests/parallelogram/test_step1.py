"""Step 1 of van den Heuvel (1997): distance ratios, model, shape and focal length
(eqs. 4-19); the rectangularity test (eq. 20) is in test_rectangularity.py."""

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
