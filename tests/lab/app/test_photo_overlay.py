"""The photo tool's check overlay (issue 12, step 2): the grid of the first rectangle's
plane and the box standing on it, checked against an independent projection:
cv2.projectPoints with the camera that photogeom.export.write_opencv wrote, read back
by cv2.FileStorage; clipped to the photo, the part behind the camera dropped."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from photogeom.core.camera import FrameCamera
from photogeom.export import camera_from_result, write_opencv
from photogeom.lab.app._photo_exports import placed_result
from photogeom.lab.app._photo_overlay import (
    check_overlay,
    overlay_lines,
    project_segments,
)
from photogeom.lab.app._photo_scene import PAVING, SCENE_SIZE, default_measurement, scene_truth
from photogeom.parallelogram import camera_problem_from_json, orient_camera

W, H = SCENE_SIZE
BOX = (-0.5, -0.5, W - 0.5, H - 0.5)


def solved(doc: dict) -> object:
    return orient_camera(**camera_problem_from_json(doc))


def opencv_camera(result: object, tmp_path: Path) -> tuple[np.ndarray, ...]:
    """(K, rvec, tvec, dist) of the camera as write_opencv wrote it, read by OpenCV."""
    model = camera_from_result(placed_result(result), image_size=SCENE_SIZE)
    path = write_opencv(model, tmp_path / "camera.yml")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    return tuple(fs.getNode(n).mat() for n in ("camera_matrix", "rvec", "tvec", "dist_coeffs"))


def distance_to_segments(p: np.ndarray, segments: list) -> float:
    """The distance (px) of the pixel p from the nearest of the overlay's segments."""
    best = np.inf
    for a, b in (np.asarray(s) for s in segments):
        d = b - a
        t = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + t * d - p)))
    return best


@pytest.mark.parametrize("scaled", [True, False])
def test_every_visible_grid_and_box_point_is_drawn_where_opencv_projects_it(
    tmp_path: Path, scaled: bool
) -> None:
    doc = {k: v for k, v in default_measurement().items() if k != "_photo"}
    if not scaled:
        del doc["parallelograms"][0]["known_distance"]
    result = solved(doc)
    overlay = check_overlay(result, SCENE_SIZE)
    K, rvec, tvec, dist = opencv_camera(result, tmp_path)
    _, parts = overlay_lines(result)
    scale = 1.0
    if not scaled:  # the overlay's frame: the photo camera frame with |P1| = 1
        m = np.asarray(result.parallelograms[0].model_points)
        scale = 1.0 / np.linalg.norm(m[1] - m[0])  # the export's unit: |P1P2| = 1
    R = np.asarray(result.camera.rotation_matrix)
    for name in ("grid", "box"):
        drawn = overlay[name]
        assert drawn, name
        t = np.linspace(0.0, 1.0, 201)[:, None]
        count = 0
        for seg in parts[name]:
            P = seg[0] + t * (seg[1] - seg[0])
            if not scaled:  # camera frame -> the export's plane frame (origin P1)
                P1 = np.asarray(result.parallelograms[0].model_points)[0]
                P = scale * (P - P1) @ R.T
            pix, _ = cv2.projectPoints(P, rvec, tvec, K, dist)
            pix = pix.reshape(-1, 2)
            R_cv, _ = cv2.Rodrigues(rvec)
            depth = (P @ R_cv.T + tvec.ravel())[:, 2]
            inside = (
                (depth > 0)
                & (pix[:, 0] >= BOX[0] + 1e-6)
                & (pix[:, 0] <= BOX[2] - 1e-6)
                & (pix[:, 1] >= BOX[1] + 1e-6)
                & (pix[:, 1] <= BOX[3] - 1e-6)
            )
            for p in pix[inside]:
                assert distance_to_segments(p, drawn) < 1e-6  # px
                count += 1
        assert count > 100, name
        every = np.concatenate([np.asarray(s) for s in drawn])
        assert (every[:, 0] >= BOX[0] - 1e-9).all() and (every[:, 0] <= BOX[2] + 1e-9).all()
        assert (every[:, 1] >= BOX[1] - 1e-9).all() and (every[:, 1] <= BOX[3] + 1e-9).all()


def test_the_grid_lies_on_the_true_ground_every_metre() -> None:
    """With the known distance the grid's lines are one metre apart in the paving's
    plane, and their ends are imaged by the scene's own camera where the solved one
    puts them."""
    result = solved({k: v for k, v in default_measurement().items() if k != "_photo"})
    _, parts = overlay_lines(result)
    ends = np.concatenate(parts["grid"])
    assert np.allclose(ends[:, 2], 0.0, atol=1e-9)  # in the plane Z = 0 (m)
    along_x = [s for s in parts["grid"] if abs(s[1][1] - s[0][1]) < 1e-9]
    assert len(along_x) == 8  # Y = -2 .. 5 m from P1: one rectangle (2.5 m) beyond each side
    np.testing.assert_allclose(np.diff(sorted(s[0][1] for s in along_x)), 1.0, atol=1e-9)
    x0, _, y0, _ = PAVING
    truth = scene_truth().project(ends + np.array([x0, y0, 0.0]))
    cam = result.camera
    camera = FrameCamera(
        cam.focal_length, np.asarray(cam.projection_centre), np.asarray(cam.rotation_matrix)
    )
    xy = camera.project(ends)
    u0, v0 = cam.principal_point
    np.testing.assert_allclose(np.column_stack([xy[:, 0] + u0, v0 - xy[:, 1]]), truth, atol=1e-6)


def test_the_box_stands_on_the_side_the_camera_sees() -> None:
    result = solved({k: v for k, v in default_measurement().items() if k != "_photo"})
    _, parts = overlay_lines(result)
    tops = np.array([seg[1] for seg in parts["box"][8:]])  # the four vertical edges' tops
    assert np.allclose(tops[:, 2], 3.5)  # as tall as |P1P2|, upwards (Z up, as the camera)


def test_segments_behind_the_camera_are_cut_at_the_critical_plane() -> None:
    """A segment from 2 m in front of a camera to 2 m behind it is drawn from its front
    end towards (and clipped at) the photo's border, never mirrored."""
    camera = FrameCamera(500.0, np.zeros(3), np.eye(3))  # looks along -Z
    pp = np.array([(W - 1) / 2, (H - 1) / 2])
    seg = np.array([[0.2, 0.1, -2.0], [0.2, 0.1, 2.0]])
    (drawn,) = project_segments(camera, [seg], pp, SCENE_SIZE)
    a, b = np.asarray(drawn)
    np.testing.assert_allclose(a, pp + np.array([0.2 * 500 / 2, -0.1 * 500 / 2]), atol=1e-9)
    assert b[0] == pytest.approx(W - 0.5) or b[1] == pytest.approx(-0.5)
    assert b[0] > a[0] and b[1] < a[1]  # away from the centre, as the front part runs
    behind = np.array([[0.2, 0.1, 1.0], [0.3, 0.1, 2.0]])
    assert project_segments(camera, [behind], pp, SCENE_SIZE) == []
