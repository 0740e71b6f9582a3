"""The worked example of docs/conventions.md, number by number, and OpenCV agreeing with it."""

import cv2
import numpy as np

from photogeom.core import FrameCamera
from photogeom.core.camera import opencv_from_exterior, photo_to_pixel, pixel_to_photo
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix

C = 1000.0  # px
PP = (640.0, 480.0)  # px
X0 = np.array([2.0, -10.0, 1.5])  # m
OPK = np.radians([90.0, 0.0, 0.0])
X = np.array([[4.0, 0.0, 3.5]])  # m


def test_rotation_of_the_example():
    R = matrix_from_opk(OPK)
    assert np.allclose(R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    assert np.allclose(R @ [5.0, 7.0, -C], [5.0, C, 7.0])
    assert np.allclose(np.degrees(opk_from_matrix(R)), [90.0, 0.0, 0.0])


def test_collinearity_steps_of_the_example():
    cam = FrameCamera.from_opk(C, X0, OPK)
    assert np.allclose(cam.to_camera_frame(X), [[2.0, 2.0, -10.0]])
    assert np.allclose(cam.depth(X), [10.0])
    xy = cam.project(X)
    assert np.allclose(xy, [[200.0, 200.0]], atol=1e-12)
    assert np.allclose(photo_to_pixel(xy, PP), [[840.0, 280.0]], atol=1e-12)
    assert np.allclose(pixel_to_photo([[840.0, 280.0]], PP), [[200.0, 200.0]])


def test_opencv_step_of_the_example():
    rvec, tvec = opencv_from_exterior(matrix_from_opk(OPK), X0)
    assert np.allclose(rvec, [np.pi / 2, 0.0, 0.0], atol=1e-12)
    assert np.allclose(tvec, [-2.0, 1.5, 10.0], atol=1e-12)
    K = np.array([[C, 0.0, PP[0]], [0.0, C, PP[1]], [0.0, 0.0, 1.0]])
    uv, _ = cv2.projectPoints(X, rvec, tvec, K, None)
    assert np.allclose(uv.reshape(-1), [840.0, 280.0], atol=1e-9)  # 1e-9 px
