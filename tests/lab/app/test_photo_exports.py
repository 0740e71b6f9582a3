"""The photo tool's downloads (issue 12, step 3) and uploads (step 4) through the lab's
Flask app: every camera file read by its own reader (cv2.FileStorage, pycolmap, bpy in a
subprocess, json) and checked against the camera that rendered the scene; the rectified
PNG's tiles where the scene has them; uploads validated as the page's."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from PIL import Image

from blender_support import blender_report, needs_bpy
from photogeom.lab.app._photo_scene import PAVING, default_measurement, scene_truth, truth_json
from photogeom.lab.app._photo_sources import MAX_UPLOAD_BYTES, MAX_UPLOAD_PIXELS
from photogeom.parallelogram import camera_problem_from_json, orient_camera

OPENCV_FLIP = np.diag([1.0, -1.0, -1.0])


def export(client: Any, fmt: str, doc: Any | None = None) -> Any:
    body = json.dumps(default_measurement() if doc is None else doc).encode()
    response = client.post(f"/api/photo/export/{fmt}", data=body, content_type="application/json")
    assert response.status_code == 200, response.get_data()[:300]
    assert "attachment" in response.headers["Content-Disposition"]
    return response


def paving_corners_in_plane_frame() -> np.ndarray:
    """The paving's corners in the default measurement's object frame (origin P1)."""
    x0, x1, y0, y1 = PAVING
    return np.array([[0, 0, 0], [x1 - x0, 0, 0], [x1 - x0, y1 - y0, 0], [0, y1 - y0, 0]], float)


def truth_pixels(points: np.ndarray) -> np.ndarray:
    x0, _, y0, _ = PAVING
    return scene_truth().project(np.asarray(points) + np.array([x0, y0, 0.0]))


def test_opencv_file_holds_the_scene_camera(client: Any, tmp_path: Path) -> None:
    path = tmp_path / "camera.yml"
    path.write_bytes(export(client, "opencv").get_data())
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K, rvec, tvec = (fs.getNode(n).mat() for n in ("camera_matrix", "rvec", "tvec"))
    dist = fs.getNode("dist_coeffs").mat()
    assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == (900, 600)
    t = scene_truth()
    np.testing.assert_allclose(K[0, 0], t.focal_length, rtol=1e-9)
    np.testing.assert_allclose(K[:2, 2], t.principal_point, atol=1e-9)
    R_cv, _ = cv2.Rodrigues(rvec)
    np.testing.assert_allclose(R_cv, OPENCV_FLIP @ t.rotation.T, atol=1e-9)
    P = paving_corners_in_plane_frame()
    pix, _ = cv2.projectPoints(P, rvec, tvec, K, dist)
    np.testing.assert_allclose(pix.reshape(-1, 2), truth_pixels(P), atol=1e-6)  # 1e-6 px


def test_colmap_zip_is_read_by_pycolmap(client: Any, tmp_path: Path) -> None:
    pycolmap = pytest.importorskip("pycolmap")
    response = export(client, "colmap")
    with zipfile.ZipFile(io.BytesIO(response.get_data())) as archive:
        assert sorted(archive.namelist()) == [
            "sparse/0/cameras.txt",
            "sparse/0/images.txt",
            "sparse/0/points3D.txt",
        ]
        archive.extractall(tmp_path)
    rec = pycolmap.Reconstruction(str(tmp_path / "sparse" / "0"))
    camera, image = rec.camera(1), rec.image(1)
    assert camera.focal_length_x == pytest.approx(1000.0, rel=1e-9)
    assert image.name == "scene.png"
    pose = image.cam_from_world
    pose = pose() if callable(pose) else pose
    P = paving_corners_in_plane_frame()
    uv = np.array([camera.img_from_cam(pose * X) for X in P]) - 0.5  # COLMAP: centre at 0.5
    np.testing.assert_allclose(uv, truth_pixels(P), atol=1e-6)


@needs_bpy
def test_blender_script_makes_the_scene_camera(client: Any, tmp_path: Path) -> None:
    from photogeom.lab.app._photo_scene import scene_photo

    script = tmp_path / "camera.py"
    script.write_bytes(export(client, "blender").get_data())
    (tmp_path / "scene.png").write_bytes(scene_photo().data)  # the photo beside it
    P = paving_corners_in_plane_frame()
    report = blender_report(script, P, cwd=tmp_path)
    assert report["backgrounds"] == ["scene.png"]  # the background image, by its file name
    assert report["lens"] == pytest.approx(1000.0 * 36.0 / 900.0, rel=1e-6)  # mm
    ndc = np.array(report["ndc"])
    uv = np.stack([ndc[:, 0] * 900 - 0.5, (1.0 - ndc[:, 1]) * 600 - 0.5], axis=-1)
    np.testing.assert_allclose(uv, truth_pixels(P), atol=1e-3)  # Blender's floats: 1e-3 px


def test_orient_file_is_the_measurement_with_its_result(client: Any) -> None:
    doc = json.loads(export(client, "orient").get_data())
    result = doc.pop("_result")
    assert doc == default_measurement()
    assert result["camera"]["focal_length"] == pytest.approx(1000.0, rel=1e-9)
    np.testing.assert_allclose(
        result["camera"]["projection_centre"], truth_json()["projection_centre"], atol=1e-9
    )
    # the file solves as it is (the result is a comment): the same camera again
    again = orient_camera(**camera_problem_from_json({**doc, "_result": result}))
    assert again.camera.focal_length == pytest.approx(1000.0, rel=1e-9)


def test_orient_file_without_a_scale_says_its_unit(client: Any) -> None:
    doc = default_measurement()
    del doc["parallelograms"][0]["known_distance"]
    result = json.loads(export(client, "orient", doc).get_data())["_result"]
    assert any("|P1P2| = 1" in w for w in result["warnings"])
    P = np.array(result["parallelograms"][0]["object_points"])
    np.testing.assert_allclose(np.linalg.norm(P[1] - P[0]), 1.0, rtol=1e-12)
    # the same camera as with the distance, its projection centre in units of |P1P2|
    x0, x1, _, _ = PAVING
    X0 = np.array(truth_json()["projection_centre"]) / (x1 - x0)
    np.testing.assert_allclose(result["camera"]["projection_centre"], X0, atol=1e-9)


def test_rectified_png_shows_the_tiles_at_their_scale(client: Any) -> None:
    image = Image.open(io.BytesIO(export(client, "rectified").get_data()))
    per_metre = float(image.info["photogeom:pixels_per_unit"])
    x0, x1, y0, y1 = PAVING
    # the image reaches the last pixel centre past each side: up to 2 px more
    assert 0 <= image.size[0] - (x1 - x0) * per_metre <= 2.0
    assert 0 <= image.size[1] - (y1 - y0) * per_metre <= 2.0
    rgb = np.asarray(image.convert("RGB"), int)
    light, dark = np.array([235, 224, 199]), np.array([178, 89, 64])  # the rendered tiles
    for i in range(7):
        for j in range(5) if i >= 2 else range(4):  # the scale bar is at the bottom left
            u, v = (np.array([i, j]) + 0.5) * 0.5 * per_metre
            colour = rgb[int(v), int(u)]
            expected = light if (i + j) % 2 == 0 else dark
            assert np.abs(colour - expected).max() < 25, (i, j, colour)


def test_export_refusals(client: Any) -> None:
    body = json.dumps(default_measurement()).encode()
    for fmt, words in (("maya", "valid formats are"), ("x" * 500, "valid formats are")):
        response = client.post(f"/api/photo/export/{fmt}", data=body)
        assert response.status_code == 400 and words in response.get_json()["error"]
    doc = {**default_measurement(), "parallelograms": []}
    del doc["axis_lines"]
    response = client.post("/api/photo/export/opencv", data=json.dumps(doc))
    assert response.status_code == 400 and "measure a rectangle" in response.get_json()["error"]
    doc = {**default_measurement(), "parallelograms": []}  # the wall's lines alone: 2 axes
    response = client.post("/api/photo/export/opencv", data=json.dumps(doc))
    assert response.status_code == 400 and "three axes" in response.get_json()["error"]
    doc["principal_point"] = [449.5, 299.5]
    response = client.post("/api/photo/export/rectified", data=json.dumps(doc))
    assert response.status_code == 400 and "needs a rectangle" in response.get_json()["error"]


def png_bytes(size: tuple[int, int], colour: tuple[int, int, int] = (90, 120, 150)) -> bytes:
    out = io.BytesIO()
    Image.new("RGB", size, colour).save(out, "PNG")
    return out.getvalue()


def test_upload_then_solve_on_it(client: Any) -> None:
    from photogeom.lab.app._photo_scene import scene_photo

    data = scene_photo().data
    response = client.post("/api/photo/upload?name=my%20scene.png", data=data)
    assert response.status_code == 200, response.get_data()[:300]
    info = response.get_json()
    assert info["name"] == "my scene.png" and info["size"] == [900, 600]
    assert client.get(f"/api/photo/{info['key']}").get_data() == data
    doc = default_measurement()
    doc["_photo"] = {"key": info["key"], "name": info["name"], "size": info["size"]}
    out = client.post("/api/photo/solve", data=json.dumps(doc)).get_json()
    assert out["ok"] and out["truth"] is None
    assert out["camera"]["focal_length"] == pytest.approx(1000.0, rel=1e-9)


@pytest.mark.parametrize(
    ("body", "words"),
    [
        (b"", "nothing was uploaded"),
        (b"hello", "not an image"),
        (b"GIF89a" + b"\0" * 40, "not an image"),
        (png_bytes((8, 8)), "only 8 x 8 pixels"),
        (png_bytes((40, 30))[:60], "corrupt or truncated"),
    ],
)
def test_bad_uploads_are_refused(client: Any, body: bytes, words: str) -> None:
    response = client.post("/api/photo/upload?name=x.png", data=body)
    assert response.status_code == 400
    assert words in response.get_json()["error"]


def test_upload_limits(client: Any) -> None:
    buf = io.BytesIO()
    Image.new("L", (4001, 4000)).save(buf, "PNG")  # 16.004 Mpx, a small file
    response = client.post("/api/photo/upload?name=big.png", data=buf.getvalue())
    assert response.status_code == 400 and "Mpx" in response.get_json()["error"]
    assert MAX_UPLOAD_PIXELS < 4001 * 4000
    response = client.post("/api/photo/upload?name=huge.png", data=b"\0" * (MAX_UPLOAD_BYTES + 1))
    assert response.status_code in (400, 413) and "limit" in response.get_json()["error"]


def test_a_photo_larger_than_the_api_body_limit_uploads(client: Any) -> None:
    """The upload's own limit (8 MiB), not the 1 MiB of the other /api/ bodies: a 1,200 x
    800 photo of noise (about 2.9 MB as PNG) is taken, and one byte over 8 MiB is not."""
    from photogeom.lab.app._security import BODY_LIMIT

    rng = np.random.default_rng(3)
    buf = io.BytesIO()
    Image.fromarray(rng.integers(0, 256, (800, 1200, 3), dtype=np.uint8)).save(buf, "PNG")
    assert BODY_LIMIT < len(buf.getvalue()) < MAX_UPLOAD_BYTES
    response = client.post("/api/photo/upload?name=noise.png", data=buf.getvalue())
    assert response.status_code == 200, response.get_data()[:200]
    assert response.get_json()["size"] == [1200, 800]
    response = client.post("/api/photo/upload?name=over.png", data=b"\0" * (MAX_UPLOAD_BYTES + 1))
    assert response.status_code == 413
