"""The camera of several parallelograms (examples/camera_two_rectangles.json: a ground
rectangle with known corners and a facade measured by sides and lines, one camera with
its principal point estimated) exported and read back by pycolmap and OpenCV."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from photogeom.export import camera_from_result, write_colmap, write_opencv
from photogeom.parallelogram import camera_problem_from_json, orient_camera

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "camera_two_rectangles.json"
SIZE = (1920, 1080)  # the example's synthetic camera: principal point (960, 540)


@pytest.fixture(scope="module")
def camera_result():
    data = json.loads(EXAMPLE.read_text())
    result = json.loads(json.dumps(orient_camera(**camera_problem_from_json(data)).to_json()))
    assert result["status"] == "ok", result["message"]
    return data, result


def test_the_joint_camera_is_exported_with_the_corners_of_both_rectangles(camera_result, tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    cv2 = pytest.importorskip("cv2")
    data, result = camera_result
    model = camera_from_result(result, image_size=SIZE)
    np.testing.assert_allclose(model.principal_point, [960.0, 540.0], atol=1e-4)  # px, estimated
    assert len(model.points) == 8 and model.warnings == ()
    ground = data["parallelograms"][0]
    tol = 1e-6 * max(SIZE)  # pixels: 1e-6 of the image size
    np.testing.assert_allclose(model.points[:4], ground["object_points"], atol=1e-6)  # m

    rec = pycolmap.Reconstruction(str(write_colmap(model, tmp_path / "m")))
    image = rec.image(1)
    for k, X in enumerate(ground["object_points"]):
        uv = image.project_point(np.asarray(X, float)) - 0.5  # COLMAP's half pixel
        np.testing.assert_allclose(uv, ground["image_points"][k], atol=tol)

    fs = cv2.FileStorage(str(write_opencv(model, tmp_path / "c.yml")), cv2.FILE_STORAGE_READ)
    K, rvec, tvec = (fs.getNode(n).mat() for n in ("camera_matrix", "rvec", "tvec"))
    fs.release()
    uv, _ = cv2.projectPoints(np.asarray(ground["object_points"]), rvec, tvec, K, np.zeros(5))
    np.testing.assert_allclose(uv.reshape(-1, 2), ground["image_points"], atol=tol)
