"""photogeom.export._camera: the camera model read from an orientation result."""

from __future__ import annotations

import json

import numpy as np
import pytest

from export.export_cases import SHOTS, camera_block_result, orient_result
from photogeom.errors import InputError
from photogeom.export import NO_POSE, CameraModel, camera_from_result

ATOL_PX = 1e-6  # pixels: the noise-free result gives the measured corners back


def test_the_result_of_orient_gives_the_camera_and_the_corners(shot):
    result = orient_result(shot)
    model = camera_from_result(
        result, image_size=shot.image_size, principal_point=shot.principal_point
    )
    assert isinstance(model, CameraModel)
    assert model.focal_length == pytest.approx(float(shot.camera.principal_distance), rel=1e-9)
    np.testing.assert_allclose(
        model.projection_centre, shot.camera.projection_centre, atol=1e-9
    )  # m
    np.testing.assert_allclose(model.rotation_matrix, shot.camera.rotation_matrix, atol=1e-9)
    np.testing.assert_allclose(model.points, shot.object_points, atol=1e-9)  # m
    assert model.point_names == ("P1", "P2", "P3", "P4")
    assert model.faces == ((0, 1, 2, 3),)
    np.testing.assert_allclose(model.project(), shot.pixels, atol=ATOL_PX)
    assert model.warnings == ()


def test_a_result_file_is_read_like_its_json(result_file, shot):
    from_file = camera_from_result(
        result_file, image_size=shot.image_size, principal_point=shot.principal_point
    )
    from_dict = camera_from_result(
        json.loads(result_file.read_text()),
        image_size=shot.image_size,
        principal_point=shot.principal_point,
    )
    np.testing.assert_array_equal(from_file.project(), from_dict.project())


def test_the_camera_block_of_several_parallelograms_is_used(shot):
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    np.testing.assert_array_equal(model.principal_point, shot.principal_point)
    assert len(model.points) == 8
    assert model.point_names[4] == "parallelogram 2 P1"
    assert model.faces == ((0, 1, 2, 3), (4, 5, 6, 7))
    np.testing.assert_allclose(model.project(), shot.pixels_of(model.points), atol=ATOL_PX)
    np.testing.assert_allclose(model.points[:4], shot.object_points, atol=1e-9)  # m


def test_a_repeated_parallelogram_gives_its_corners_once(shot):
    result = camera_block_result(shot)
    result["model_points"] = result["parallelograms"][0]["model_points"]
    result["exterior_orientation"] = result["parallelograms"][0]["exterior_orientation"]
    model = camera_from_result(result, image_size=shot.image_size)
    assert len(model.points) == 8


def test_the_angles_alone_give_the_rotation():
    shot = SHOTS["landscape"]
    result = camera_block_result(shot)
    del result["camera"]["rotation_matrix"]
    model = camera_from_result(result, image_size=shot.image_size)
    np.testing.assert_allclose(model.rotation_matrix, shot.camera.rotation_matrix, atol=1e-12)


def test_opencv_pose_is_d_r_transposed():
    shot = SHOTS["portrait"]
    model = camera_from_result(
        orient_result(shot), image_size=shot.image_size, principal_point=shot.principal_point
    )
    R_cv, t_cv = model.cam_from_world()
    cam_points = shot.object_points @ R_cv.T + t_cv  # OpenCV camera frame: z forward
    assert (cam_points[:, 2] > 0).all()
    uv = cam_points[:, :2] / cam_points[:, 2:] @ model.camera_matrix()[:2, :2].T
    np.testing.assert_allclose(uv + model.camera_matrix()[:2, 2], shot.pixels, atol=ATOL_PX)


def test_a_wrong_image_size_is_warned_of():
    shot = SHOTS["landscape"]
    model = camera_from_result(
        orient_result(shot), image_size=(320, 240), principal_point=shot.principal_point
    )
    assert len(model.warnings) == 2
    assert "principal point" in model.warnings[0] and "320 x 240" in model.warnings[0]
    assert "project outside the 320 x 240 image" in model.warnings[1]


# --- refusals: one sentence each -------------------------------------------------------
def _refused(result, match, **kwargs):
    kwargs.setdefault("image_size", (1280, 960))
    with pytest.raises(InputError, match=match):
        camera_from_result(result, **kwargs)


def test_a_result_without_exterior_orientation_is_refused():
    shot = SHOTS["landscape"]
    result = orient_result(shot)
    result["exterior_orientation"] = None
    result.pop("camera", None)
    _refused(
        result,
        "^" + NO_POSE.replace("(", r"\(").replace(")", r"\)") + "$",
        principal_point=(640, 480),
    )
    assert NO_POSE.startswith("this result has no exterior orientation: give object_points")


def test_a_failed_result_is_refused_with_its_message():
    _refused(
        {"status": "degenerate", "message": "three corners on one line"},
        r"status is 'degenerate': 'three corners on one line'",
    )


def test_the_principal_point_is_asked_for_once():
    shot = SHOTS["landscape"]
    result = camera_block_result(shot)
    _refused(
        result,
        r"holds the principal point \(652.25, 471.5\) px, the one given \(1, 2\)",
        principal_point=(1, 2),
    )
    same = camera_from_result(result, image_size=shot.image_size, principal_point=(652.25, 471.5))
    np.testing.assert_array_equal(same.principal_point, shot.principal_point)
    del result["camera"]["principal_point"]
    _refused(result, "holds no principal point")
    old_style = orient_result(shot)  # a result with no camera block
    old_style.pop("camera", None)
    _refused(old_style, "holds no principal point")
    model = camera_from_result(
        old_style, image_size=shot.image_size, principal_point=(652.25, 471.5)
    )
    np.testing.assert_allclose(model.project(), shot.pixels, atol=ATOL_PX)


@pytest.mark.parametrize(
    ("size", "match"),
    [
        ((0, 960), "image_size"),
        ((1280.5, 960), "image_size"),
        ((1280,), "image_size"),
        ((True, 960), "image_size"),
        ((2_000_000, 960), "1,000,000"),
        ("1280x960", "image_size"),
    ],
)
def test_a_bad_image_size_is_refused(size, match):
    _refused(camera_block_result(SHOTS["landscape"]), match, image_size=size)


@pytest.mark.parametrize(
    ("where", "key", "value", "match"),
    [
        ("camera", "focal_length", -3.0, "focal_length: must be positive"),
        ("camera", "focal_length", "1000", "focal_length: expected a number"),
        ("camera", "focal_length", None, "no focal_length"),
        ("camera", "projection_centre", [1.0, None, 2.0], "contains null"),
        ("camera", "projection_centre", [1.0, 2.0], r"expected shape \(3,\)"),
        ("camera", "rotation_matrix", np.diag([1.0, 1.0, -1.0]).tolist(), "not a rotation matrix"),
        ("camera", "omega_phi_kappa_deg", [1.0, 2.0, 3.0], "disagree"),
        ("camera", "principal_point", ["a", "b"], "principal_point: expected numbers"),
        ("top", "camera", "yes", "no focal_length"),
    ],
)
def test_a_bad_number_is_named(where, key, value, match):
    result = camera_block_result(SHOTS["landscape"])
    (result["camera"] if where == "camera" else result)[key] = value
    _refused(result, match)


def test_a_result_file_that_is_not_json_is_refused(tmp_path):
    bad = tmp_path / "result.json"
    bad.write_text("{not json")
    _refused(bad, "not a JSON file")
    bad.write_text('{"focal_length": ' + "9" * 5000 + "}")
    _refused(bad, "not a JSON file")
    bad.write_bytes(b'{"status": "\xff"}')
    _refused(bad, "not a JSON file")
    bad.write_text("[1, 2]")
    _refused(bad, "expected a JSON object, got list")
    _refused(12, "expected a JSON object or a file name")


def test_the_object_points_of_a_parallelogram_are_used_when_complete(shot):
    result = camera_block_result(shot)
    ground = result["parallelograms"][1]
    ground["object_points"] = [
        [0.0, -1.0, 0.0],
        [0.0, -5.0, 0.0],
        [6.0, -5.0, 0.0],
        [6.0, -1.0, 0.0],
    ]
    ground["model_points"] = None  # the given corners alone suffice
    first = result["parallelograms"][0]
    first["object_points"] = [[0.0, 0.0, 0.0], [8.0, 0.0, 0.0], [8.0, 0.0, 6.0], [0.0, None, None]]
    model = camera_from_result(result, image_size=shot.image_size)  # partial: model points used
    np.testing.assert_allclose(model.points[:4], shot.object_points, atol=1e-9)  # m
    np.testing.assert_array_equal(model.points[4:], ground["object_points"])


def test_a_result_in_the_photo_frame_is_refused():
    result = camera_block_result(SHOTS["landscape"])
    result["frame"] = "photo"
    _refused(result, "this result is in the frame 'photo', not in pixels")


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (("camera", "focal_length", 10**400), "focal_length: expected a finite number"),
        (("camera", "projection_centre", [10**400, 0, 0]), "too large for a double"),
        (
            ("camera", "focal_length", 1e300),
            "parallelogram 1 P1: its object coordinates or its pixels",
        ),
        (("scale", 1e308), "parallelogram 1 P1: its object coordinates or its pixels"),
        (("plane", None), "parallelogram 1 P1: its object coordinates or its pixels"),
    ],
)
def test_absurd_numbers_are_refused_not_written(change, match):
    shot = SHOTS["landscape"]
    result = camera_block_result(shot)
    first = result["parallelograms"][0]
    if change[0] == "camera":
        result["camera"][change[1]] = change[2]
    elif change[0] == "scale":
        first["exterior_orientation"]["scale"] = change[1]
        first["model_points"] = [[1e308, 1e308, 1e308]] * 4
    else:  # P1 in the plane of the projection centre parallel to the image: at infinity
        R = np.asarray(result["camera"]["rotation_matrix"])
        X0 = np.asarray(result["camera"]["projection_centre"])
        first["object_points"] = [list(X0 + R[:, 0]), *shot.object_points[1:].tolist()]
    _refused(result, match)


def test_a_result_file_too_large_is_refused(tmp_path, monkeypatch):
    import photogeom.export._camera as camera_module

    monkeypatch.setattr(camera_module, "MAX_RESULT_BYTES", 100)
    big = tmp_path / "result.json"
    big.write_text(json.dumps(camera_block_result(SHOTS["landscape"])))
    _refused(big, "larger than 100 bytes")


def test_a_result_of_photo_coordinates_in_pixels_is_exported_with_the_principal_point(shot):
    from photogeom.core.camera import pixel_to_photo
    from photogeom.parallelogram import orient_parallelogram

    photo = pixel_to_photo(shot.pixels, shot.principal_point)  # x = u - u0, y = -(v - v0)
    res = orient_parallelogram(
        photo, frame="photo", shape="rectangle", object_points=shot.object_points, sigma=0.5
    )
    result = json.loads(json.dumps(res.to_json()))
    _refused(
        result,
        r"holds no principal point \(was its input in the photo frame\?\)",
        image_size=shot.image_size,
    )
    model = camera_from_result(
        result, image_size=shot.image_size, principal_point=shot.principal_point
    )
    np.testing.assert_allclose(model.project(), shot.pixels, atol=ATOL_PX)
