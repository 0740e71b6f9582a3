"""photogeom.export.colmap: the text model read by pycolmap, the corners projected by it."""

from __future__ import annotations

import numpy as np
import pytest

from export.export_cases import SHOTS, camera_block_result, orient_result
from photogeom.errors import InputError
from photogeom.export import camera_from_result, write_colmap

pycolmap = pytest.importorskip("pycolmap")


def _cam_from_world(image):
    pose = image.cam_from_world
    return pose() if callable(pose) else pose  # a method in pycolmap >= 3.12


def test_pycolmap_reads_the_model_and_projects_the_corners_to_the_measured_pixels(shot, tmp_path):
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    directory = write_colmap(model, tmp_path / "sparse", image_name="facade.jpg")
    rec = pycolmap.Reconstruction(str(directory))
    assert (rec.num_cameras(), rec.num_images(), rec.num_points3D()) == (1, 1, 4)
    camera, image = rec.camera(1), rec.image(1)
    assert camera.model_name == "PINHOLE"
    assert (camera.width, camera.height) == shot.image_size
    assert image.name == "facade.jpg"
    pose = _cam_from_world(image)
    tol = 1e-6 * max(shot.image_size)  # pixels: 1e-6 of the image size
    for k, X in enumerate(shot.object_points):
        uv_colmap = camera.img_from_cam(pose * X)
        # COLMAP's pixel frame has the top-left pixel's centre at (0.5, 0.5), ours at (0, 0)
        np.testing.assert_allclose(uv_colmap - 0.5, shot.pixels[k], atol=tol)
        np.testing.assert_allclose(image.project_point(X) - 0.5, shot.pixels[k], atol=tol)
        point = rec.point3D(k + 1)
        np.testing.assert_allclose(point.xyz, X, atol=1e-9)  # m
        (element,) = point.track.elements
        observed = image.points2D[element.point2D_idx]
        assert observed.point3D_id == k + 1
        np.testing.assert_allclose(observed.xy - 0.5, shot.pixels[k], atol=tol)
    np.testing.assert_allclose(
        image.projection_center(), shot.camera.projection_centre, atol=1e-9
    )  # m
    assert rec.compute_mean_reprojection_error() < 1e-6  # pixels


def test_the_principal_point_is_shifted_by_half_a_pixel(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    rec = pycolmap.Reconstruction(str(write_colmap(model, tmp_path / "m")))
    camera = rec.camera(1)
    assert camera.principal_point_x == pytest.approx(652.25 + 0.5, abs=1e-12)
    assert camera.principal_point_y == pytest.approx(471.5 + 0.5, abs=1e-12)
    assert camera.focal_length_x == camera.focal_length_y == pytest.approx(1150.0, rel=1e-12)
    assert rec.num_points3D() == 8


def test_a_camera_without_corners_gives_an_empty_point_list(tmp_path):
    shot = SHOTS["landscape"]
    result = camera_block_result(shot)
    del result["parallelograms"]
    model = camera_from_result(result, image_size=shot.image_size)
    rec = pycolmap.Reconstruction(str(write_colmap(model, tmp_path / "m")))
    assert (rec.num_images(), rec.num_points3D(), rec.image(1).num_points2D()) == (1, 0, 0)


def test_an_existing_model_is_overwritten_but_a_newer_one_refused(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    out = tmp_path / "m"
    write_colmap(model, out)
    write_colmap(model, out)  # again: the three files replaced
    assert sorted(p.name for p in out.iterdir()) == ["cameras.txt", "images.txt", "points3D.txt"]
    (out / "rigs.txt").write_text("# rigs\n")
    with pytest.raises(InputError, match=r"holds rigs\.txt of another COLMAP model"):
        write_colmap(model, out)


@pytest.mark.parametrize("name", ["my photo.jpg", "", "a/b.jpg"])
def test_an_image_name_colmap_cannot_read_is_refused(tmp_path, name):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    with pytest.raises(InputError, match="image_name: a file name without spaces"):
        write_colmap(model, tmp_path / "m", image_name=name)


def test_a_file_as_the_directory_is_refused(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file; COLMAP needs a directory"):
        write_colmap(model, tmp_path / "file")
    with pytest.raises(InputError, match="no directory"):
        write_colmap(model, tmp_path / "no" / "m")
