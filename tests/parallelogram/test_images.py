"""Several images of one parallelogram (_images, _relative with the known shape among the
section-7 conditions): the defect of issue 11 (image 1 imposed to 90.000 deg, then both
moved to another angle by the adjustment) reproduced and gone, a focal length per image,
one shape test per image, and the list of relative orientations."""

import numpy as np
import pytest

from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.parallelogram import (
    OrientationResult,
    angle_at_p1,
    distance_ratios_volumetric,
    image_vectors,
    impose_rectangle,
    model_points,
    parallelogram_relative_orientation,
    problem_from_json,
)
from photogeom.parallelogram._shape_conditions import parse_shape_spec

FACADE = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])
CAM1 = FrameCamera(1000.0, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
CAM2 = FrameCamera(1100.0, [-3.0, -9.0, 4.0], matrix_from_opk(np.radians([80.0, -15.0, -5.0])))
CAM3 = FrameCamera(900.0, [6.0, -9.0, 2.0], matrix_from_opk(np.radians([85.0, 25.0, 3.0])))
XY1, XY2, XY3 = (cam.project(FACADE) for cam in (CAM1, CAM2, CAM3))


def _angle(xy, c):
    h = image_vectors(xy, c)
    return float(np.degrees(angle_at_p1(model_points(distance_ratios_volumetric(h), h))))


def _noisy(seed=4, sigma=1.0):
    rng = np.random.default_rng(seed)
    return XY1 + rng.normal(0, sigma, (4, 2)), XY2 + rng.normal(0, sigma, (4, 2))


def test_the_right_angle_is_a_condition_of_the_section_7_adjustment():
    xy1, xy2 = _noisy()
    # the defect, as main did it: image 1 imposed to 90 deg, then equal ratio and angle only
    first = impose_rectangle(xy1, 1000.0)[0]
    old = parallelogram_relative_orientation(first, 1000.0, xy2, 1100.0)
    assert _angle(first, 1000.0) == pytest.approx(90.0, abs=1e-9)
    assert abs(_angle(old.photo_points_1, 1000.0) - 90.0) > 0.5  # 87.9 deg with this noise
    # now: the right angle among the conditions, both adjusted models are rectangles
    rect = parse_shape_spec("rectangle").conditions
    new = parallelogram_relative_orientation(xy1, 1000.0, xy2, 1100.0, conditions=rect)
    assert _angle(new.photo_points_1, 1000.0) == pytest.approx(90.0, abs=1e-9)
    assert _angle(new.photo_points_2, 1100.0) == pytest.approx(90.0, abs=1e-9)


def test_through_the_api_each_image_has_its_test_and_its_relative_orientation():
    xy1, xy2 = _noisy()
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 1.0, "focal_length": 1000.0}
    res = orient_parallelogram(
        xy1, second_image={"image_points": xy2, "focal_length": 1100.0}, **kw
    )
    assert len(res.relative_orientations) == 1 and len(res.image_tests) == 1
    ro = res.relative_orientations[0]
    np.testing.assert_array_equal(ro.rotation_matrix, res.relative_orientation.rotation_matrix)
    assert float(ro.focal_length) == 1100.0
    test2 = res.image_tests[0]
    assert test2.dof == 1 and 0.0 <= float(test2.p_value) <= 1.0  # eq. (20) on image 2
    assert {"relative_base", "relative_omega_phi_kappa_deg"} <= set(res.covariance)


def test_noise_free_images_give_the_true_relative_orientations_and_focal_lengths():
    images = [{"image_points": XY2}, {"image_points": XY3, "focal_length": 900.0}]
    res = orient_parallelogram(XY1, frame="photo", shape="rectangle", images=images)
    assert res.focal_length == pytest.approx(1000.0, rel=1e-9)
    for ro, cam, c in zip(res.relative_orientations, (CAM2, CAM3), (1100.0, 900.0), strict=True):
        np.testing.assert_allclose(
            ro.rotation_matrix, CAM1.rotation_matrix.T @ cam.rotation_matrix, atol=1e-9
        )
        b = CAM1.rotation_matrix.T @ (cam.projection_centre - CAM1.projection_centre)
        np.testing.assert_allclose(ro.base_direction, b / np.linalg.norm(b), atol=1e-9)
        assert float(ro.focal_length) == pytest.approx(c, rel=1e-9)  # image 2: from its shape
    assert {"relative2_base", "relative2_scale_ratio"} <= set(res.covariance)
    out = res.to_json()
    assert [r["focal_length"] for r in out["relative_orientations"]] == pytest.approx(
        [1100.0, 900.0]
    )
    assert OrientationResult.from_json(out).to_json() == out


def test_a_further_image_of_a_parallelogram_needs_its_focal_length():
    with pytest.raises(InputError, match=r"second_image.focal_length: required: with shape"):
        orient_parallelogram(
            XY1, frame="photo", focal_length=1000.0, second_image={"image_points": XY2}
        )
    with pytest.raises(InputError, match=r"images\[1\].focal_length: required"):
        orient_parallelogram(
            XY1,
            frame="photo",
            focal_length=1000.0,
            images=[{"image_points": XY2, "focal_length": 1.0}, {"image_points": XY3}],
        )
    with pytest.raises(InputError, match="not both"):
        orient_parallelogram(
            XY1, frame="photo", shape="rectangle", images=[], second_image={"image_points": XY2}
        )


def test_images_in_json():
    data = {
        "image_points": XY1.tolist(),
        "frame": "photo",
        "shape": "rectangle",
        "images": [
            {"image_points": XY2.tolist()},
            {"image_points": XY3.tolist(), "focal_length": 900},
        ],
    }
    kwargs = problem_from_json(data)
    assert len(kwargs["images"]) == 2
    res = orient_parallelogram(**kwargs)
    assert float(res.relative_orientations[0].focal_length) == pytest.approx(1100.0, rel=1e-9)
    with pytest.raises(InputError, match=r"images\[0\].image_points: expected an array"):
        problem_from_json(data | {"images": [{"image_points": [[1, 2]]}]})
    with pytest.raises(InputError, match=r"images\[0\]: unknown field 'colour'"):
        problem_from_json(data | {"images": [{"image_points": XY2.tolist(), "colour": 1}]})
    with pytest.raises(InputError, match="images: expected a list"):
        problem_from_json(data | {"images": {"image_points": XY2.tolist()}})
