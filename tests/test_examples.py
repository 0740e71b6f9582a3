"""examples/facade_*.json run through ``photogeom orient``; the values are those of the
synthetic camera cited in each file's "_comment"."""

import json
from pathlib import Path

import numpy as np
import pytest

from photogeom.cli import main
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
FACADE = np.array([[0, 0, 0], [8, 0, 0], [8, 0, 6], [0, 0, 6.0]])  # metres
CAM1 = FrameCamera(994.978, [1.0, -13.0, 1.6], matrix_from_opk(np.radians([96.1, -12.9, 3.1])))
CAM2 = FrameCamera(1000.0, [10.0, -11.0, 2.0], matrix_from_opk(np.radians([95.2, 28.5, -3.6])))
RTOL = 1e-9


def _run(name, capsys):
    assert main(["orient", str(EXAMPLES / f"{name}.json")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    return json.loads(captured.out)


def _check_step1(out):
    d = np.linalg.norm(FACADE - CAM1.projection_centre, axis=-1)
    np.testing.assert_allclose(out["distances"], d / d[0], rtol=RTOL)
    model = CAM1.to_camera_frame(FACADE) / d[0]
    np.testing.assert_allclose(out["model_points"], model, atol=RTOL)
    assert out["width_height_ratio"] == pytest.approx(8 / 6, rel=RTOL)
    assert out["angle_deg"] == pytest.approx(90.0, rel=RTOL)
    assert out["focal_length"] == pytest.approx(994.978, rel=RTOL)


@pytest.mark.parametrize(
    ("name", "source"),
    [
        ("facade_known_focal", "given"),
        ("facade_rectangle_unknown_focal", "rectangle"),
        ("facade_known_ratio", "ratio"),
    ],
)
def test_step1_examples(name, source, capsys):
    out = _run(name, capsys)
    _check_step1(out)
    assert out["focal_length_source"] == source
    assert out["covariance"]["width_height_ratio"] >= 0


def test_exterior_orientation_example(capsys):
    out = _run("facade_exterior_orientation", capsys)
    _check_step1(out)
    assert out["rectangularity"]["accepted"] is True
    eo = out["exterior_orientation"]
    np.testing.assert_allclose(eo["projection_centre"], [1.0, -13.0, 1.6], atol=1e-9)  # m
    np.testing.assert_allclose(eo["omega_phi_kappa_deg"], [96.1, -12.9, 3.1], atol=1e-9)  # deg
    np.testing.assert_allclose(eo["rotation_matrix"], CAM1.rotation_matrix, atol=RTOL)
    assert eo["scale"] == pytest.approx(np.linalg.norm(CAM1.projection_centre), rel=RTOL)


def test_relative_orientation_example(capsys):
    out = _run("facade_relative_orientation", capsys)
    _check_step1(out)
    ro = out["relative_orientation"]
    R = CAM1.rotation_matrix.T @ CAM2.rotation_matrix
    b = CAM1.rotation_matrix.T @ (CAM2.projection_centre - CAM1.projection_centre)
    np.testing.assert_allclose(ro["rotation_matrix"], R, atol=RTOL)
    np.testing.assert_allclose(ro["base_direction"], b / np.linalg.norm(b), atol=RTOL)
    d1 = np.linalg.norm(CAM1.projection_centre)  # distance to P1 at the origin
    np.testing.assert_allclose(ro["base"], b / d1, atol=RTOL)


def test_shape_conditions_example(capsys):
    out = _run("facade_shape_conditions", capsys)
    _check_step1(out)
    assert out["focal_length_source"] == "shape"
    assert out["shape_test"]["dof"] == 1 and out["shape_test"]["accepted"] is True
    assert out["covariance"]["focal_length"] > 0


def test_object_points_focal_example(capsys):
    out = _run("facade_object_points_focal", capsys)
    _check_step1(out)
    assert out["focal_length_source"] == "object_points"
    np.testing.assert_allclose(out["camera"]["projection_centre"], [1.0, -13.0, 1.6], atol=1e-9)
    assert out["camera"]["principal_point"] == [640.0, 480.0]


def test_two_images_example(capsys):
    out = _run("facade_two_images", capsys)
    _check_step1(out)
    (ro,) = out["relative_orientations"]
    assert ro["focal_length"] == pytest.approx(1000.0, rel=RTOL)  # from the second image
    R = CAM1.rotation_matrix.T @ CAM2.rotation_matrix
    np.testing.assert_allclose(ro["rotation_matrix"], R, atol=RTOL)
    assert out["relative_orientation"] == {k: v for k, v in ro.items() if k != "focal_length"}
    assert out["image_tests"][0]["dof"] == 0  # its focal length came from its right angle


def test_known_distance_example(capsys):
    out = _run("facade_known_distance", capsys)
    _check_step1(out)
    plane = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0.0]])  # world -> plane frame
    np.testing.assert_allclose(out["object_points"], FACADE @ plane.T, atol=1e-9)
    eo = out["exterior_orientation"]
    np.testing.assert_allclose(eo["projection_centre"], [1.0, 1.6, 13.0], atol=1e-9)
    np.testing.assert_allclose(eo["rotation_matrix"], plane @ CAM1.rotation_matrix, atol=RTOL)


def test_lines_example(capsys):
    out = _run("facade_lines", capsys)
    _check_step1(out)
    np.testing.assert_allclose(out["camera"]["projection_centre"], [1.0, -13.0, 1.6], atol=1e-9)
    assert set(out["line_residuals"]) == {"sides", "direction_1", "direction_2"}
    for values in out["line_residuals"].values():
        assert np.max(np.abs(values)) < 1e-8
    R = CAM1.rotation_matrix  # the vanishing point of P1P2: the image of the X axis
    d = R.T @ [1.0, 0.0, 0.0]
    vp = np.array([d[0] / -d[2] * 994.978 + 640.0, 480.0 - d[1] / -d[2] * 994.978])
    (u, v, w), _ = out["vanishing_points"]
    np.testing.assert_allclose([u / w, v / w], vp, rtol=1e-9)


def test_every_example_is_covered():
    names = sorted(p.stem for p in EXAMPLES.glob("facade_*.json"))
    assert len(names) == 10
    for p in EXAMPLES.glob("facade_*.json"):
        assert "_comment" in json.loads(p.read_text())
