"""The lab's own PNG writer (render._plotly_png) read back by Pillow and OpenCV, and the
marker clouds' palette images against a direct per-pixel splat of the same markers."""

from __future__ import annotations

import io
import math

import cv2
import numpy as np
import pytest
from PIL import Image

from photogeom.errors import InputError
from photogeom.lab.render._plotly_clouds import MIN_ALPHA_LEVELS, cloud_png, splat
from photogeom.lab.render._plotly_png import palette_png, png
from photogeom.lab.render.plotly import encode_png

RNG = np.random.default_rng(14)


@pytest.mark.parametrize("shape", [(7, 5), (6, 9, 2), (33, 17, 3), (4, 300, 4), (1, 1)])
def test_png_decodes_to_the_same_pixels_in_pillow_and_opencv(shape: tuple[int, ...]) -> None:
    image = RNG.integers(0, 256, size=shape, dtype=np.uint8)
    data = png(image)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(data))), image)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image.ndim == 3 and image.shape[2] >= 3:  # OpenCV's channel order: BGR(A)
        decoded = decoded[..., [2, 1, 0, 3][: image.shape[2]]]
    if image.ndim == 3 and image.shape[2] == 2:  # OpenCV reads grey + alpha as BGRA
        decoded = decoded[..., [0, 3]]
    assert np.array_equal(decoded, image)


def test_encode_png_is_as_small_as_pillows_on_a_smooth_picture() -> None:
    y, x = np.mgrid[0:200, 0:300]
    image = (127 + 100 * np.sin(x / 17.0) * np.cos(y / 23.0)).astype(np.uint8)
    ours = encode_png(image)
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=1)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(ours))), image)
    assert len(ours) <= 1.2 * len(buf.getvalue())


def test_palette_png_reads_back_as_its_colours_and_alphas() -> None:
    palette = RNG.integers(0, 256, size=(256, 4), dtype=np.uint8)
    indices = RNG.integers(0, 256, size=(20, 31), dtype=np.uint8)
    rgba = np.asarray(Image.open(io.BytesIO(palette_png(indices, palette))).convert("RGBA"))
    assert np.array_equal(rgba, palette[indices])


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: png(np.zeros((3, 3), dtype=np.float64)), "uint8"),
        (lambda: png(np.zeros((3, 3, 5), dtype=np.uint8)), "(H, W, 2|3|4)"),
        (lambda: png(np.zeros((0, 3), dtype=np.uint8)), "non-empty"),
        (lambda: palette_png(np.zeros((2, 2), np.uint8), np.zeros((2, 3), np.uint8)), "RGBA"),
        (lambda: palette_png(np.full((2, 2), 5, np.uint8), np.zeros((2, 4), np.uint8)), "up to 5"),
    ],
)
def test_bad_images_are_refused_in_one_sentence(call, words: str) -> None:
    with pytest.raises(InputError, match=None) as info:
        call()
    assert words in str(info.value) and "\n" not in str(info.value)


def reference_splat(centres, rgb, radius, shape, opacity):
    """Every marker's coverage of every pixel centre, painted in order (fringes first,
    cores over them), by loops: what the vectorised splat must give."""
    height, width = shape
    colour = np.zeros((height, width, 3), dtype=np.uint8)
    alpha = np.zeros((height, width))
    for core in (False, True):
        for (cx, cy), c in zip(centres, rgb, strict=True):
            for row in range(max(0, int(cy) - 4), min(height, int(cy) + 5)):
                for col in range(max(0, int(cx) - 4), min(width, int(cx) + 5)):
                    d = math.hypot(col + 0.5 - cx, row + 0.5 - cy)
                    cover = min(1.0, max(0.0, radius + 0.5 - d))
                    if cover > 0 and (cover > 0.5) == core:
                        colour[row, col] = c
                        alpha[row, col] = max(alpha[row, col], cover)
    return colour, np.round(255 * opacity * alpha)


@pytest.mark.parametrize("n_colours", [1, 3, 16, 40])
def test_cloud_palette_matches_a_direct_splat(n_colours: int) -> None:
    shape = (40, 50)
    centres = RNG.uniform(4, 36, size=(120, 2)) * [1.2, 1.0]
    palette = RNG.integers(0, 256, size=(n_colours, 3), dtype=np.uint8)
    rgb = palette[RNG.integers(0, n_colours, size=len(centres))]
    owner, alpha = splat(centres, 2.5, shape, "disc")
    decoded = np.asarray(
        Image.open(io.BytesIO(cloud_png(owner, alpha, rgb, 0.8, shape))).convert("RGBA")
    )
    colour, alpha_ref = reference_splat(centres, rgb, 2.5, shape, 0.8)
    painted = decoded[..., 3] > 0
    # one colour keeps every alpha, and so does RGBA (more than 17 colours: fewer than 15
    # levels each); sixteen round them to 15 levels (half a step: 8.5)
    exact = n_colours == 1 or 255 // n_colours < MIN_ALPHA_LEVELS
    assert Image.open(io.BytesIO(cloud_png(owner, alpha, rgb, 0.8, shape))).mode == (
        "RGBA" if n_colours > 17 else "P"
    )
    step = 1.0 if exact else 255 / (255 // n_colours)
    assert np.abs(decoded[..., 3] - alpha_ref).max() <= step / 2 + 0.01
    assert np.array_equal(painted, alpha_ref >= (1 if exact else step / 2))
    assert np.array_equal(decoded[painted][:, :3], colour[painted])
