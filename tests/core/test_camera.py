"""The frame camera against OpenCV (cv2.projectPoints): projection, frames, clipping."""

import cv2
import numpy as np
import pytest

from photogeom.core import FrameCamera
from photogeom.core.camera import (
    clip_segments_to_front,
    exterior_from_opencv,
    photo_to_pixel,
    pixel_to_photo,
)
from photogeom.errors import InputError

RNG = np.random.default_rng(20261212)


def random_opk(n: int) -> np.ndarray:
    return RNG.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], (n, 3))


def test_projection_equals_opencv_project_points():
    for opk in random_opk(20):
        X0 = RNG.uniform(-100, 100, 3)
        cam = FrameCamera.from_opk(850.0, X0, opk, principal_point=(12.0, -7.0))
        R = cam.rotation_matrix
        # points 20..80 m in front of the camera
        v = np.c_[RNG.uniform(-0.4, 0.4, (30, 2)), -np.ones(30)] * RNG.uniform(20, 80, (30, 1))
        X = X0 + v @ R.T
        xy = cam.project(X)
        rvec, tvec = cam.opencv_pose()
        uv, _ = cv2.projectPoints(X, rvec, tvec, cam.opencv_camera_matrix(), None)
        uv = uv[:, 0]
        assert np.allclose(np.c_[uv[:, 0], -uv[:, 1]], xy, atol=1e-9)  # 1e-9 px
        R2, X02 = exterior_from_opencv(rvec, tvec)
        assert np.allclose(R2, R, atol=1e-12)
        assert np.allclose(X02, X0, atol=1e-9)  # 1 nm
        assert np.all(cam.depth(X) > 0)


def test_back_projection_inverts_projection():
    cam = FrameCamera.from_opk(0.153, [500.0, 400.0, 1500.0], np.radians([2.0, -3.0, 40.0]))
    X = np.c_[RNG.uniform(0, 1000, (25, 2)), RNG.uniform(0, 200, 25)]
    xy = cam.project(X)
    for i in range(25):
        back = cam.back_project_to_height(xy[i : i + 1], X[i, 2])
        assert np.allclose(back[0], X[i], atol=1e-7)  # 0.1 um


def test_batched_cameras_broadcast():
    opk = random_opk(4)
    cams = FrameCamera.from_opk(np.full(4, 100.0), RNG.normal(size=(4, 3)) * 10, opk)
    X = RNG.normal(size=(4, 7, 3))
    xy = cams.project(X)
    assert xy.shape == (4, 7, 2)
    one = FrameCamera.from_opk(100.0, cams.projection_centre[2], opk[2])
    assert np.allclose(one.project(X[2]), xy[2])


def test_pixel_photo_round_trip():
    uv = RNG.uniform(0, 640, (10, 2))
    xy = pixel_to_photo(uv, (320.5, 240.25), pixel_size=0.006)
    assert np.allclose(xy[0], [(uv[0, 0] - 320.5) * 0.006, -(uv[0, 1] - 240.25) * 0.006])
    assert np.allclose(photo_to_pixel(xy, (320.5, 240.25), 0.006), uv)


def test_clipping_at_the_critical_plane():
    cam = FrameCamera.from_opk(1.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # looks down -Z
    A = np.array([[0.0, 0.0, -10.0], [1.0, 0.0, -5.0], [0.0, 0.0, 5.0]])
    B = np.array([[1.0, 0.0, 10.0], [1.0, 1.0, -5.0], [1.0, 0.0, 6.0]])
    A2, B2, vis = clip_segments_to_front(cam, A, B, near=0.1)
    assert np.allclose(A2[0], A[0])
    assert vis.tolist() == [True, True, False]
    assert np.isclose(cam.depth(B2[:1])[0], 0.1)
    assert np.allclose(B2[1], B[1])


def test_bad_input_names_the_problem():
    with pytest.raises(InputError, match=r"projection_centre: expected an array of shape"):
        FrameCamera.from_opk(1.0, [0.0, 0.0], [0, 0, 0])
    with pytest.raises(InputError, match="principal_distance: must be positive"):
        FrameCamera.from_opk(0.0, [0, 0, 0], [0, 0, 0])
    with pytest.raises(InputError, match="not a rotation"):
        FrameCamera(1.0, [0, 0, 0], np.ones((3, 3)))
