"""PNG files written directly (numpy rows, :mod:`zlib` level 1), for the lab's per-frame
rasters and marker clouds.

Pillow's PNG encoder chooses a filter for every row by trying all five (adaptive
filtering), which costs more than the compression itself. The lab encodes while a
parameter moves, so this writer uses one fixed filter for the whole image, chosen by its
kind: *Up* (each row minus the row above, one numpy subtraction) for grey and colour
pictures, none for palette images (whose indices are no intensities; the PNG
specification, section 12.8, advises no filter for them). A marker cloud is an image of a
few colours and their anti-aliasing alphas: as a palette image (:func:`palette_png`) it is
a quarter of the bytes of RGBA to compress and to send.

The files are plain PNG (ISO/IEC 15948): any decoder reads them (the tests decode them
with Pillow and OpenCV).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numpy.typing import NDArray

from photogeom.errors import InputError

__all__ = ["ZLIB_LEVEL", "palette_png", "png"]

#: The zlib level of the lab's PNGs: 1, the fastest that still compresses (level 6 takes
#: about three times as long for 10-15 % fewer bytes on the lab's pictures).
ZLIB_LEVEL = 1
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> grey, grey+alpha, RGB, RGBA
_FILTER_NONE, _FILTER_UP = 0, 2


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data and the CRC-32 of type and data."""
    crc = zlib.crc32(data, zlib.crc32(kind))
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _file(
    width: int, height: int, colour_type: int, rows: NDArray[np.uint8], extra: bytes
) -> bytes:
    """The PNG file of filtered ``rows`` (each row its filter byte, then its bytes)."""
    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    idat = zlib.compress(rows.tobytes(), ZLIB_LEVEL)
    return (
        _SIGNATURE + _chunk(b"IHDR", header) + extra + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")
    )


def png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of a uint8 image (H, W) grey, or (H, W, C) with C = 2, 3 or 4 channels
    (grey + alpha, RGB, RGBA), row 0 at the top, every row filtered by *Up*.

    Examples
    --------
    >>> import io
    >>> import numpy as np
    >>> from PIL import Image
    >>> from photogeom.lab.render._plotly_png import png
    >>> image = np.arange(24, dtype=np.uint8).reshape(2, 4, 3)
    >>> decoded = np.asarray(Image.open(io.BytesIO(png(image))))
    >>> bool(np.array_equal(decoded, image))
    True
    """
    pixels = np.asarray(image)
    channels = 1 if pixels.ndim == 2 else (pixels.shape[2] if pixels.ndim == 3 else 0)
    if pixels.dtype != np.uint8 or channels not in _COLOUR_TYPE or 0 in pixels.shape:
        raise InputError(
            "image: expected a non-empty uint8 array (H, W) or (H, W, 2|3|4), "
            f"got {pixels.dtype} of shape {pixels.shape}"
        )
    height, width = pixels.shape[:2]
    flat = pixels.reshape(height, width * channels)
    rows = np.empty((height, width * channels + 1), dtype=np.uint8)
    rows[:, 0] = _FILTER_UP
    rows[0, 1:] = flat[0]  # the row above the first is zero
    np.subtract(flat[1:], flat[:-1], out=rows[1:, 1:])  # modulo 256, as Up is defined
    return _file(width, height, _COLOUR_TYPE[channels], rows, b"")


def palette_png(indices: NDArray[np.uint8], palette: NDArray[np.uint8]) -> bytes:
    """PNG bytes of a palette image: ``indices`` (H, W) into ``palette`` (K, 4) RGBA,
    K <= 256 (the alphas go into the ``tRNS`` chunk).

    Examples
    --------
    >>> import io
    >>> import numpy as np
    >>> from PIL import Image
    >>> from photogeom.lab.render._plotly_png import palette_png
    >>> palette = np.array([[0, 0, 0, 0], [214, 39, 40, 255]], dtype=np.uint8)
    >>> indices = np.array([[0, 1], [1, 0]], dtype=np.uint8)
    >>> rgba = np.asarray(Image.open(io.BytesIO(palette_png(indices, palette))).convert("RGBA"))
    >>> rgba[0, 1].tolist(), rgba[0, 0].tolist()
    ([214, 39, 40, 255], [0, 0, 0, 0])
    """
    pixels = np.asarray(indices)
    colours = np.asarray(palette)
    if pixels.dtype != np.uint8 or pixels.ndim != 2 or 0 in pixels.shape:
        raise InputError(f"indices: expected a non-empty uint8 array (H, W), got {pixels.shape}")
    if colours.dtype != np.uint8 or colours.ndim != 2 or colours.shape[1] != 4:
        raise InputError(f"palette: expected uint8 RGBA rows (K, 4), got {colours.shape}")
    if not 0 < len(colours) <= 256 or int(pixels.max()) >= len(colours):
        raise InputError(f"palette: {len(colours)} colours for indices up to {int(pixels.max())}")
    height, width = pixels.shape
    rows = np.empty((height, width + 1), dtype=np.uint8)
    rows[:, 0] = _FILTER_NONE
    rows[:, 1:] = pixels
    extra = _chunk(b"PLTE", colours[:, :3].tobytes()) + _chunk(b"tRNS", colours[:, 3].tobytes())
    return _file(width, height, 3, rows, extra)
