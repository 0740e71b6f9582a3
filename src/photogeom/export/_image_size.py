"""The pixel size of a photo, read from its PNG or JPEG header in pure Python.

No image library is needed (the export package sits below the lab, which alone may import
Pillow). A JPEG whose EXIF orientation is not 1 ("stored rotated or mirrored") is refused:
a viewer shows it turned, Blender and COLMAP read the stored pixels, so the measured pixel
coordinates would not fit the file.
"""

from __future__ import annotations

import os
import struct
from typing import BinaryIO

from photogeom.core.validation import quote
from photogeom.errors import InputError

__all__ = ["MAX_HEADER_BYTES", "image_size_of"]

#: How far into a JPEG the frame header (SOF) is looked for.
MAX_HEADER_BYTES = 16 * 1024 * 1024

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Start-of-frame markers (baseline, progressive, lossless, arithmetic): not C4, C8, CC.
_SOF = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})
_STANDALONE = frozenset({0x01, *range(0xD0, 0xD9)})  # TEM, RSTn, SOI: no length field
_EXIF_ORIENTATION = 0x0112


def image_size_of(path: str | os.PathLike[str]) -> tuple[int, int]:
    """The (width, height) in pixels of a PNG or JPEG file, from its header.

    Parameters
    ----------
    path : str or path-like
        A PNG or JPEG file.

    Returns
    -------
    (int, int)
        Width and height of the stored pixels.

    Raises
    ------
    InputError
        If the file is neither PNG nor JPEG, is truncated, or is a JPEG stored rotated
        (EXIF orientation other than 1). OSError if it cannot be read.

    Examples
    --------
    >>> import pathlib, struct, tempfile, zlib
    >>> ihdr = struct.pack(">IIBBBBB", 640, 480, 8, 2, 0, 0, 0)
    >>> crc = struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    >>> chunk = struct.pack(">I", 13) + b"IHDR" + ihdr + crc
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "photo.png"
    >>> _ = path.write_bytes(b"\\x89PNG\\r\\n\\x1a\\n" + chunk)
    >>> image_size_of(path)
    (640, 480)
    """
    name = quote(os.fspath(path))
    with open(path, "rb") as f:
        head = f.read(8)
        if head == _PNG_SIGNATURE:
            return _png_size(f, name)
        if head[:2] == b"\xff\xd8":
            f.seek(2)
            return _jpeg_size(f, name)
    raise InputError(f"{name}: not a PNG or JPEG file; give the image size instead (W H)")


def _png_size(f: BinaryIO, name: str) -> tuple[int, int]:
    chunk = f.read(16)
    if len(chunk) < 16 or chunk[4:8] != b"IHDR":
        raise InputError(f"{name}: a PNG file without its IHDR header")
    width, height = struct.unpack(">II", chunk[8:16])
    return _checked(width, height, name)


def _jpeg_size(f: BinaryIO, name: str) -> tuple[int, int]:
    """Walk the JPEG markers up to the first start-of-frame (the frame's size)."""
    orientation = 1
    while f.tell() < MAX_HEADER_BYTES:
        marker = _next_marker(f, name)
        if marker in _STANDALONE:
            continue
        length_bytes = f.read(2)
        if len(length_bytes) < 2:
            break
        (length,) = struct.unpack(">H", length_bytes)
        if length < 2:
            raise InputError(f"{name}: a JPEG segment of length {length}")
        body = f.read(length - 2)
        if len(body) < length - 2:
            break
        if marker == 0xE1 and body[:6] == b"Exif\x00\x00":
            orientation = _exif_orientation(body[6:])
        elif marker in _SOF:
            if len(body) < 5:
                break
            height, width = struct.unpack(">HH", body[1:5])
            if orientation != 1:
                raise InputError(
                    f"{name}: the JPEG is stored rotated or mirrored (EXIF orientation "
                    f"{orientation}); save it upright, then measure and export again"
                )
            return _checked(width, height, name)
        elif marker == 0xD9:  # end of image
            break
    raise InputError(f"{name}: no JPEG frame header found (a truncated file?)")


def _next_marker(f: BinaryIO, name: str) -> int:
    byte = f.read(1)
    if byte != b"\xff":
        raise InputError(f"{name}: a damaged JPEG (no marker where one was expected)")
    while byte == b"\xff":  # fill bytes
        byte = f.read(1)
    if not byte:
        raise InputError(f"{name}: no JPEG frame header found (a truncated file?)")
    return byte[0]


def _exif_orientation(tiff: bytes) -> int:
    """The orientation tag of IFD0 of an EXIF (TIFF) block; 1 when absent or unreadable."""
    if len(tiff) < 8 or tiff[:2] not in (b"II", b"MM"):
        return 1
    order = "<" if tiff[:2] == b"II" else ">"
    (ifd,) = struct.unpack(order + "I", tiff[4:8])
    if ifd + 2 > len(tiff):
        return 1
    (count,) = struct.unpack(order + "H", tiff[ifd : ifd + 2])
    for k in range(count):
        entry = tiff[ifd + 2 + 12 * k : ifd + 14 + 12 * k]
        if len(entry) < 12:
            return 1
        tag, kind = struct.unpack(order + "HH", entry[:4])
        if tag == _EXIF_ORIENTATION and kind == 3:  # SHORT
            (value,) = struct.unpack(order + "H", entry[8:10])
            return int(value)
    return 1


def _checked(width: int, height: int, name: str) -> tuple[int, int]:
    if width < 1 or height < 1:
        raise InputError(f"{name}: the header says {width} x {height} pixels")
    return int(width), int(height)
