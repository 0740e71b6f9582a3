"""photogeom.export._image_size: the PNG / JPEG header read in pure Python, checked against
OpenCV's and Pillow's decoders."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from photogeom.errors import InputError
from photogeom.export import image_size_of

cv2 = pytest.importorskip("cv2")
Image = pytest.importorskip("PIL.Image")


@pytest.mark.parametrize(("width", "height"), [(1, 1), (640, 480), (479, 1001), (3000, 17)])
@pytest.mark.parametrize(
    ("suffix", "params"),
    [(".png", []), (".jpg", []), (".jpg", [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])],
)
def test_the_size_is_that_of_the_decoders(tmp_path, width, height, suffix, params):
    path = tmp_path / f"photo{suffix}"
    pixels = np.random.default_rng(1).integers(0, 255, (height, width, 3), dtype=np.uint8)
    assert cv2.imwrite(str(path), pixels, params)
    decoded = cv2.imread(str(path))
    assert image_size_of(path) == (decoded.shape[1], decoded.shape[0]) == (width, height)
    with Image.open(path) as im:
        assert im.size == (width, height)


def test_a_jpeg_with_exif_but_upright_is_read(tmp_path):
    path = tmp_path / "upright.jpg"
    exif = Image.Exif()
    exif[0x0112] = 1
    exif[0x010F] = "a camera maker"
    Image.new("RGB", (320, 200)).save(path, exif=exif.tobytes())
    assert image_size_of(path) == (320, 200)


@pytest.mark.parametrize("orientation", [3, 6, 8])
@pytest.mark.parametrize("big_endian", [False, True])
def test_a_jpeg_stored_rotated_is_refused(tmp_path, orientation, big_endian):
    path = tmp_path / "rotated.jpg"
    Image.new("RGB", (320, 200)).save(path)
    order = b"MM" if big_endian else b"II"
    e = ">" if big_endian else "<"
    tiff = order + struct.pack(e + "HI", 42, 8) + struct.pack(e + "H", 1)
    tiff += struct.pack(e + "HHIHH", 0x0112, 3, 1, orientation, 0) + struct.pack(e + "I", 0)
    app1 = b"Exif\x00\x00" + tiff
    data = path.read_bytes()
    path.write_bytes(data[:2] + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + data[2:])
    with Image.open(path) as im:
        assert im.getexif()[0x0112] == orientation  # Pillow reads the tag written here
    with pytest.raises(
        InputError, match=f"stored rotated or mirrored \\(EXIF orientation {orientation}\\)"
    ):
        image_size_of(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"GIF89a" + bytes(20), "not a PNG or JPEG file"),
        (b"", "not a PNG or JPEG file"),
        (b"\x89PNG\r\n\x1a\n" + bytes(4), "without its IHDR header"),
        (b"\xff\xd8\xff\xe0\x00\x10JFIF", "truncated"),
        (b"\xff\xd8\x00\x00", "damaged JPEG"),
        (b"\xff\xd8\xff\xe0\x00\x01", "segment of length 1"),
        (b"\xff\xd8\xff\xd9", "no JPEG frame header"),
    ],
)
def test_a_file_that_is_not_a_readable_photo_is_refused(tmp_path, content, match):
    path = tmp_path / "photo.bin"
    path.write_bytes(content)
    with pytest.raises(InputError, match=match):
        image_size_of(path)


def test_a_missing_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        image_size_of(tmp_path / "none.jpg")
