"""photogeom.export.opencv: the YAML read by cv2.FileStorage, the corners by cv2.projectPoints."""

from __future__ import annotations

import numpy as np
import pytest

from export.export_cases import SHOTS, camera_block_result, orient_result
from photogeom.errors import InputError
from photogeom.export import camera_from_result, write_opencv

cv2 = pytest.importorskip("cv2")


def _read(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    try:
        names = fs.getNode("point_names")
        return {
            "K": fs.getNode("camera_matrix").mat(),
            "dist": fs.getNode("dist_coeffs").mat(),
            "rvec": fs.getNode("rvec").mat(),
            "tvec": fs.getNode("tvec").mat(),
            "R": fs.getNode("rotation_matrix").mat(),
            "X0": fs.getNode("projection_centre").mat(),
            "width": int(fs.getNode("image_width").real()),
            "height": int(fs.getNode("image_height").real()),
            "object_points": fs.getNode("object_points").mat(),
            "image_points": fs.getNode("image_points").mat(),
            "names": [names.at(i).string() for i in range(names.size())],
        }
    finally:
        fs.release()


def test_opencv_reads_the_camera_and_projects_the_corners_to_the_measured_pixels(shot, tmp_path):
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    path = write_opencv(model, tmp_path / "camera.yml")
    got = _read(path)
    assert (got["width"], got["height"]) == shot.image_size
    np.testing.assert_array_equal(got["dist"], np.zeros((1, 5)))
    uv, _ = cv2.projectPoints(shot.object_points, got["rvec"], got["tvec"], got["K"], got["dist"])
    tol = 1e-6 * max(shot.image_size)  # pixels: 1e-6 of the image size
    np.testing.assert_allclose(uv.reshape(-1, 2), shot.pixels, atol=tol)
    np.testing.assert_allclose(got["image_points"], shot.pixels, atol=tol)
    np.testing.assert_allclose(got["object_points"], shot.object_points, atol=1e-9)  # m
    R_rodrigues, _ = cv2.Rodrigues(got["rvec"])
    np.testing.assert_allclose(got["R"], R_rodrigues, atol=1e-12)
    np.testing.assert_allclose(got["X0"].ravel(), shot.camera.projection_centre, atol=1e-9)
    assert got["names"] == ["P1", "P2", "P3", "P4"]


def test_solvepnp_on_the_written_points_gives_the_written_pose(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    got = _read(write_opencv(model, tmp_path / "camera.yaml"))
    ok, rvec, tvec = cv2.solvePnP(
        got["object_points"],
        got["image_points"],
        got["K"],
        got["dist"],
        flags=cv2.SOLVEPNP_ITERATIVE,
    )
    assert ok
    np.testing.assert_allclose(rvec, got["rvec"], atol=1e-8)  # rad
    np.testing.assert_allclose(tvec, got["tvec"], atol=1e-7)  # m


def test_a_camera_without_corners_is_written_without_them(tmp_path):
    shot = SHOTS["landscape"]
    result = camera_block_result(shot)
    del result["parallelograms"]
    model = camera_from_result(result, image_size=shot.image_size)
    path = write_opencv(model, tmp_path / "camera.yml")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("object_points").empty()
    assert fs.getNode("camera_matrix").mat().shape == (3, 3)
    fs.release()


def test_the_file_is_replaced_whole(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    path = tmp_path / "camera.yml"
    path.write_text("old")
    path.chmod(0o640)
    write_opencv(model, path)
    assert path.read_text().startswith("%YAML:1.0")
    assert path.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.yml"]  # no temporary left
    fresh = write_opencv(model, tmp_path / "new.yml")
    assert fresh.stat().st_mode & 0o777 == 0o644  # not mkstemp's private 0600


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("camera.xml", r"ending in \.yml or \.yaml"),
        ("missing/camera.yml", "no directory"),
        ("adir.yml", "is a directory"),
    ],
)
def test_a_bad_output_path_is_refused(tmp_path, name, match):
    (tmp_path / "adir.yml").mkdir()
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    with pytest.raises(InputError, match=match):
        write_opencv(model, tmp_path / name)
