"""Rasters of the Plotly figures: PNG encoding, the store the lab serves them from, and
the layout image of a :class:`~photogeom.lab.drawing.Raster` item."""

from __future__ import annotations

import base64
import hashlib
import io
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.lab.drawing import Raster

__all__ = ["RASTERS", "RasterStore", "encode_png", "png_data_uri", "raster_corners", "raster_image"]


class RasterStore:
    """PNG encodings of rasters, keyed by a digest of their pixels (LRU, bounded).

    Sheets often draw the same image frame after frame; encoding it once and sending its
    URL (``/api/raster/<key>.png``) instead of a data URI keeps the frame payload small and
    lets the browser cache the picture.

    Parameters
    ----------
    capacity : int
        The most PNGs kept; the least recently used go first.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.plotly import RasterStore
    >>> store = RasterStore(capacity=2)
    >>> key = store.put(np.zeros((4, 4), dtype=np.uint8))
    >>> store.get(key)[:4], store.get("unknown")
    (b'\\x89PNG', None)
    """

    def __init__(self, capacity: int = 64) -> None:
        self.capacity = capacity
        self._png: OrderedDict[str, bytes] = OrderedDict()
        # id -> (the array itself, its key), for read-only arrays: holding the array keeps
        # its id from being reused, and a read-only array cannot change its pixels.
        self._known: OrderedDict[int, tuple[NDArray[np.uint8], str]] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def key(image: NDArray[np.uint8]) -> str:
        """Digest (hex) of the pixels, shape and dtype."""
        pixels = np.ascontiguousarray(image)
        digest = hashlib.blake2b(pixels.data, digest_size=16)
        digest.update(repr((pixels.shape, pixels.dtype.str)).encode())
        return digest.hexdigest()

    def _cheap_key(self, image: NDArray[np.uint8]) -> str:
        """The key, by array identity for a read-only array seen before (sheets draw the
        same frozen image frame after frame: no pixel hashing), else by digest."""
        frozen = isinstance(image, np.ndarray) and not image.flags.writeable
        if frozen:
            with self._lock:
                known = self._known.get(id(image))
            if known is not None and known[0] is image:
                return known[1]
        key = self.key(image)
        if frozen:
            with self._lock:
                self._known[id(image)] = (image, key)
                while len(self._known) > self.capacity:
                    self._known.popitem(last=False)
        return key

    def put(self, image: NDArray[np.uint8]) -> str:
        """Encode (once) and keep the image; return its key."""
        key = self._cheap_key(image)
        with self._lock:
            if key in self._png:
                self._png.move_to_end(key)
                return key
        png = encode_png(image)
        with self._lock:
            self._png[key] = png
            while len(self._png) > self.capacity:
                self._png.popitem(last=False)
        return key

    def get(self, key: str) -> bytes | None:
        """The PNG bytes of a stored raster, or None when unknown (or evicted)."""
        with self._lock:
            return self._png.get(key)


#: The rasters of recent frames, served by the lab at ``/api/raster/<key>.png``.
RASTERS = RasterStore()


def encode_png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of a uint8 image, shape (H, W) or (H, W, 3), fast compression.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, 3)
        Grey or RGB pixels, row 0 at the top.

    Returns
    -------
    bytes
        The PNG file (zlib level 1: the lab encodes while a parameter moves).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.plotly import encode_png
    >>> png = encode_png(np.zeros((4, 6), dtype=np.uint8))
    >>> png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """
    from PIL import Image  # lazy: only sheets with rasters pay for it

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def png_data_uri(image: NDArray[np.uint8]) -> str:
    """The image as an inline ``data:image/png;base64,...`` URI (encoded once, kept in
    :data:`RASTERS`)."""
    png = RASTERS.get(RASTERS.put(image))
    if png is None:  # evicted at once by other threads: encode directly
        png = encode_png(image)
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def raster_image(item: Raster, axes: tuple[str, str], raster_url: str | None) -> dict[str, Any]:
    """The layout image of a raster on the panel's ``axes``: a URL ``raster_url + key +
    ".png"`` into :data:`RASTERS`, or an inline PNG when ``raster_url`` is None."""
    xl, xr, yb, yt = (float(v) for v in item.extent)
    return {
        "source": (
            f"{raster_url}{RASTERS.put(item.image)}.png" if raster_url else png_data_uri(item.image)
        ),
        "xref": axes[0],
        "yref": axes[1],
        "x": xl,
        "y": yt,
        "sizex": xr - xl,
        "sizey": yt - yb,
        "sizing": "stretch",
        "layer": "below",
        "opacity": item.opacity,
    }


def raster_corners(item: Raster, axes: tuple[str, str]) -> dict[str, Any]:
    """Invisible markers at two corners of the raster, so that autorange includes it."""
    xl, xr, yb, yt = (float(v) for v in item.extent)
    return {
        "type": "scatter",
        "mode": "markers",
        "x": [xl, xr],
        "y": [yb, yt],
        "marker": {"opacity": 0, "size": 1},
        "xaxis": axes[0],
        "yaxis": axes[1],
        "showlegend": False,
        "hoverinfo": "skip",
    }
