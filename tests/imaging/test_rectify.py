"""Rectification of a parallelogram: against OpenCV's perspective warp of a known texture,
the homography against scikit-image, handedness, and the refusals."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from skimage import data
from skimage.transform import ProjectiveTransform as SkProjective

from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.imaging import rectified_corners, rectify_parallelogram


def texture(rows: int = 120, cols: int = 180) -> np.ndarray:
    """A smooth, asymmetric test picture (uint8 RGB) of the plane, fronto-parallel."""
    y, x = np.mgrid[0:rows, 0:cols].astype(float)
    r = 127 + 100 * np.sin(x / 9.0) * np.cos(y / 13.0)
    g = 255 * x / cols
    b = 255 * (y / rows) ** 2
    return np.clip(np.stack([r, g, b], -1), 0, 255).astype(np.uint8)


def photo_of(tex: np.ndarray, corners_photo: np.ndarray, size=(400, 600)) -> np.ndarray:
    """The texture seen in perspective: OpenCV maps its corners to ``corners_photo``."""
    rows, cols = tex.shape[:2]
    src = np.array([[0, 0], [cols - 1, 0], [cols - 1, rows - 1], [0, rows - 1]], np.float32)
    H = cv2.getPerspectiveTransform(src, corners_photo.astype(np.float32))
    return cv2.warpPerspective(tex, H, (size[1], size[0]), flags=cv2.INTER_CUBIC)


CORNERS = np.array([[120.0, 60.0], [520.0, 110.0], [470.0, 330.0], [90.0, 300.0]])


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_recovers_the_fronto_parallel_texture(backend: str) -> None:
    tex = texture()
    photo = photo_of(tex, CORNERS)
    ratio = (tex.shape[1] - 1) / (tex.shape[0] - 1)
    rect = rectify_parallelogram(photo, CORNERS, ratio, 90.0, backend=backend)
    # the corners land on the true-shape rectangle
    c = rect.corners
    assert np.linalg.norm(c[1] - c[0]) / np.linalg.norm(c[3] - c[0]) == pytest.approx(ratio)
    # resample the rectified picture back onto the texture grid and compare the interior
    rows, cols = tex.shape[:2]
    src = np.array([[0, 0], [cols - 1, 0], [cols - 1, rows - 1], [0, rows - 1]], np.float32)
    back = cv2.getPerspectiveTransform(c.astype(np.float32), src)
    again = cv2.warpPerspective(rect.image, back, (cols, rows), flags=cv2.INTER_LINEAR)
    inner = (slice(8, -8), slice(8, -8))
    err = np.abs(again[inner].astype(float) - tex[inner].astype(float))
    assert err.mean() < 4.0  # grey levels: three bilinear/bicubic resamplings
    assert rect.image.dtype == np.uint8 and rect.image.shape[2] == 3


def test_homography_matches_scikit_image() -> None:
    photo = data.stereo_motorcycle()[0]
    corners = np.array([[344.0, 93.0], [701.0, 104.0], [701.0, 166.0], [344.0, 158.0]])
    rect = rectify_parallelogram(photo, corners, 5.5)
    sk = SkProjective.from_estimate(corners, rect.corners)
    H = sk.params / sk.params[2, 2]
    probe = np.array([[400.0, 120.0], [650.0, 150.0], [500.0, 100.0]])
    np.testing.assert_allclose(rect.transform(probe), sk(probe), atol=1e-6)  # pixels
    assert np.all(np.isfinite(H))
    # the output is the default photo's plane at about its own resolution
    assert rect.image.shape[1] == pytest.approx(701 - 344, abs=3)


def test_not_mirrored_for_either_corner_order() -> None:
    tex = texture()
    photo = photo_of(tex, CORNERS)
    ratio = 179 / 119
    a = rectify_parallelogram(photo, CORNERS, ratio)
    # the same plane with the corners given the other way round (P1, P4, P3, P2)
    b = rectify_parallelogram(photo, CORNERS[[0, 3, 2, 1]], 1 / ratio)
    # b's P1->P2 runs along a's P1->P4 and b's P1->P4 upwards: b is a turned by 90
    # degrees (a rotation keeps the handedness; a transpose would be the mirror image)
    turned = np.rot90(a.image)
    rows = min(turned.shape[0], b.image.shape[0])
    cols = min(turned.shape[1], b.image.shape[1])
    assert abs(turned.shape[0] - b.image.shape[0]) <= 1
    assert abs(turned.shape[1] - b.image.shape[1]) <= 1
    diff = np.abs(turned[:rows, :cols].astype(float) - b.image[:rows, :cols])
    mirrored = np.abs(
        np.transpose(a.image, (1, 0, 2))[:rows, :cols].astype(float) - b.image[:rows, :cols]
    )
    assert np.median(mirrored) > 10.0
    assert np.median(diff) < 3.0


def test_parallelogram_corners_have_the_angle() -> None:
    c = rectified_corners(2.0, 60.0, height=10.0)
    u, v = c[1] - c[0], c[3] - c[0]
    angle = np.degrees(np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))
    assert angle == pytest.approx(60.0)
    assert np.linalg.norm(u) / np.linalg.norm(v) == pytest.approx(2.0)
    assert c.min() == pytest.approx(0.0)
    np.testing.assert_allclose(c[0] + c[2], c[1] + c[3])


def test_size_is_capped() -> None:
    photo = np.zeros((300, 400), np.uint8)
    rect = rectify_parallelogram(photo, CORNERS * 0.6, 20.0, max_side=128)
    assert max(rect.image.shape) <= 128


@pytest.mark.parametrize(
    ("image", "corners", "ratio", "error", "text"),
    [
        (np.zeros((10, 10), np.float64), CORNERS, 1.0, InputError, "8-bit"),
        (np.zeros((400, 600), np.uint8), CORNERS[:3], 1.0, InputError, "(4, 2)"),
        (
            np.zeros((400, 600), np.uint8),
            CORNERS[[0, 2, 1, 3]],
            1.0,
            DegenerateConfigurationError,
            "self-intersecting",
        ),
        (
            np.zeros((400, 600), np.uint8),
            [[0, 0], [1, 1], [2, 2], [0, 5]],
            1.0,
            DegenerateConfigurationError,
            "one line",
        ),
        (np.zeros((400, 600), np.uint8), CORNERS, -1.0, InputError, "width_height_ratio"),
    ],
)
def test_refusals(image, corners, ratio, error, text) -> None:
    with pytest.raises(error, match=text):
        rectify_parallelogram(image, corners, ratio)
    with pytest.raises(InputError, match="angle_deg"):
        rectified_corners(1.0, 180.0)
