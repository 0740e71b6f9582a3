"""Rasters of the Plotly figures: PNG encoding, the store the lab serves them from and the
layout image of a :class:`~photogeom.lab.drawing.Raster` item. Dense marker clouds drawn
as one image live in :mod:`photogeom.lab.render._plotly_clouds` (re-exported here)."""

from __future__ import annotations

import base64
import hashlib
import threading
import zlib
from collections import OrderedDict
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray

from photogeom.errors import InputError
from photogeom.lab.drawing import Raster, Source
from photogeom.lab.render._plotly_clouds import CLOUD_OVERSAMPLE, DENSE_MARKERS, cloud_image
from photogeom.lab.render._plotly_png import png

__all__ = [
    "CLOUD_OVERSAMPLE",
    "DENSE_MARKERS",
    "INLINE_RASTER_BYTES",
    "MAX_KEY_CHARS",
    "RASTERS",
    "RasterStore",
    "cloud_image",
    "encode_png",
    "png_data_uri",
    "raster_corners",
    "raster_image",
    "raster_png",
]


#: The lab's bound for rasters sent inline (``frame_payload(inline_rasters=...)``): a
#: raster whose PNG has at most this many bytes travels in the frame even where the figure
#: references rasters by URL. plotly.js draws a layout image given by URL by
#: loading it, painting it on a canvas and encoding the canvas as a PNG data URI again
#: (for every new URL: every frame, for a raster that changes with the parameter held),
#: besides the request; an inline PNG goes to the SVG as it is. Larger rasters keep
#: their URL, so frames stay small and unchanged pictures are fetched once.
INLINE_RASTER_BYTES = 8192
#: The longest raster key accepted (a digest and a recipe of a few hundred characters).
MAX_KEY_CHARS = 4096
_DIGEST_CHARS = 32
_RECIPE_BYTES = 65536  # the decompressed recipe, at most


def _recipe_token(source: Source) -> str:
    """The drawing's source as URL-safe text: zlib-compressed JSON in base64url, kept
    for the last sources by their ``repr`` (a drawing's rasters share it; ``-0.0`` and
    ``0.0``, ``1`` and ``True`` stay apart)."""
    key = repr(source)
    token = _TOKENS.get(key)
    if token is None:
        name, values = source
        raw = orjson.dumps([name, [[k, v] for k, v in values]])
        token = base64.urlsafe_b64encode(zlib.compress(raw, 6)).decode("ascii").rstrip("=")
        if len(_TOKENS) >= _TOKENS_CAPACITY:
            _TOKENS.clear()
        _TOKENS[key] = token
    return token


_TOKENS: dict[str, str] = {}  # repr(source) -> recipe token
_TOKENS_CAPACITY = 256


def _recipe(token: str) -> tuple[str, dict[str, object]]:
    """(sheet name, values) from a recipe token; InputError for anything malformed."""
    bad = InputError("malformed raster key; redraw the sheet")
    if not token or not token.isascii() or not set(token) <= _B64URL:
        raise bad
    try:
        packed = base64.urlsafe_b64decode(token + "=" * (-len(token) % 4))
        inflate = zlib.decompressobj()
        raw = inflate.decompress(packed, _RECIPE_BYTES)
        if inflate.unconsumed_tail:
            raise bad
        doc = orjson.loads(raw)
    except (ValueError, zlib.error, orjson.JSONDecodeError):
        raise bad from None
    if not (isinstance(doc, list) and len(doc) == 2 and isinstance(doc[0], str)):
        raise bad
    if not isinstance(doc[1], list) or not all(
        isinstance(kv, list) and len(kv) == 2 and isinstance(kv[0], str) for kv in doc[1]
    ):
        raise bad
    return doc[0], dict(doc[1])


_B64URL = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_")


class RasterStore:
    """PNG encodings of rasters, keyed by a digest of their pixels (LRU, bounded).

    Sheets often draw the same image frame after frame; encoding it once and sending its
    URL (``/api/raster/<key>.png``) instead of a data URI keeps the frame payload small and
    lets the browser cache the picture. A key is the pixels' digest, followed, for a
    drawing made by a sheet, by ``-`` and its recipe (the sheet and its non-default
    values, compressed): a store that no longer holds a raster, or never did (another
    worker process drew the frame), redraws the sheet and encodes it again
    (:meth:`png`). The first key given for a digest is reused for the same pixels, so
    that a raster unchanged from frame to frame keeps its URL.

    Parameters
    ----------
    capacity : int
        The most PNGs kept; the least recently used go first.
    max_bytes : int
        The most bytes of PNG kept (the newest is kept even when larger).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.plotly import RasterStore
    >>> store = RasterStore(capacity=2)
    >>> key = store.put(np.zeros((4, 4), dtype=np.uint8))
    >>> store.get(key)[:4], store.get("unknown")
    (b'\\x89PNG', None)
    """

    def __init__(self, capacity: int = 64, max_bytes: int = 32 * 2**20) -> None:
        self.capacity = capacity
        self.max_bytes = max_bytes
        self._png: OrderedDict[str, bytes] = OrderedDict()
        self._bytes = 0
        # digest -> the URL key first given for it (kept as long as its PNG)
        self._urls: dict[str, str] = {}
        # id -> (the array itself, its digest), for read-only arrays: holding the array
        # keeps its id from being reused, and a read-only array cannot change its pixels.
        self._known: OrderedDict[int, tuple[NDArray[np.uint8], str]] = OrderedDict()
        self._known_bytes = 0
        self._lock = threading.Lock()

    @staticmethod
    def key(image: NDArray[np.uint8]) -> str:
        """Digest (32 hex digits) of the pixels, shape and dtype."""
        pixels = np.ascontiguousarray(image)
        digest = hashlib.blake2b(pixels.data, digest_size=16)
        digest.update(repr((pixels.shape, pixels.dtype.str)).encode())
        return digest.hexdigest()

    def _cheap_key(self, image: NDArray[np.uint8]) -> str:
        """The digest, by array identity for a read-only array seen before (sheets draw
        the same frozen image frame after frame: no pixel hashing), else hashed."""
        frozen = isinstance(image, np.ndarray) and not image.flags.writeable
        if frozen:
            with self._lock:
                known = self._known.get(id(image))
            if known is not None and known[0] is image:
                return known[1]
        key = self.key(image)
        if frozen:
            with self._lock:
                old = self._known.pop(id(image), None)
                self._known_bytes -= 0 if old is None else old[0].nbytes
                self._known[id(image)] = (image, key)
                self._known_bytes += image.nbytes
                while len(self._known) > 1 and (
                    len(self._known) > self.capacity or self._known_bytes > self.max_bytes
                ):
                    self._known_bytes -= self._known.popitem(last=False)[1][0].nbytes
        return key

    def _keep(self, digest: str, url_key: str, png: bytes) -> str:
        """Store ``png`` under ``digest`` (lock held); the URL key to use for it."""
        if digest in self._png:
            self._png.move_to_end(digest)
            return self._urls.get(digest, url_key)
        self._png[digest] = png
        self._bytes += len(png)
        self._urls[digest] = url_key
        while len(self._png) > 1 and (
            len(self._png) > self.capacity or self._bytes > self.max_bytes
        ):
            old, data = self._png.popitem(last=False)
            self._bytes -= len(data)
            self._urls.pop(old, None)
        return url_key

    def put(self, image: NDArray[np.uint8], source: Source | None = None) -> str:
        """Encode (once) and keep the image; return its key (with the recipe of
        ``source``, the drawing's :attr:`~photogeom.lab.drawing.Drawing.source`)."""
        digest = self._cheap_key(image)
        with self._lock:
            if digest in self._png:
                self._png.move_to_end(digest)
                return self._urls.get(digest, digest)
        url_key = digest if source is None else f"{digest}-{_recipe_token(source)}"
        png = encode_png(image)
        with self._lock:
            return self._keep(digest, url_key, png)

    def held(self, key: str) -> bytes | None:
        """The PNG bytes of ``key`` if the store holds them (never redrawn), else None."""
        digest = str(key).partition("-")[0]
        with self._lock:
            return self._png.get(digest)

    def get(self, key: str) -> bytes | None:
        """The PNG bytes of a raster, redrawn when it is not held; None when the key is
        unknown, malformed or its sheet no longer draws these pixels."""
        try:
            return self.png(key)
        except (InputError, KeyError):
            return None

    def forget(self, key: str) -> None:
        """Drop the PNG of ``key`` (its digest part), as if it had been evicted."""
        digest = str(key).partition("-")[0]
        with self._lock:
            data = self._png.pop(digest, None)
            self._bytes -= 0 if data is None else len(data)
            self._urls.pop(digest, None)

    def png(self, key: str) -> bytes:
        """The PNG bytes of the raster ``key``, redrawing its sheet when it is not held.

        Raises
        ------
        InputError
            A malformed key (not a digest and a recipe), or a recipe the sheet refuses.
        KeyError
            A well-formed key whose pixels are not held and cannot be redrawn (a digest
            without a recipe, or a sheet that now draws other pixels).
        """
        if not isinstance(key, str) or len(key) > MAX_KEY_CHARS:
            raise InputError("malformed raster key; redraw the sheet")
        digest, _, token = key.partition("-")
        if len(digest) != _DIGEST_CHARS or not set(digest) <= _HEX:
            raise InputError("malformed raster key; redraw the sheet")
        with self._lock:
            png = self._png.get(digest)
            if png is not None:
                self._png.move_to_end(digest)
                return png
        if not token:
            raise KeyError("this raster has expired; redraw the sheet")
        name, values = _recipe(token)
        from photogeom.lab import sheets as registry  # the sheets draw with this renderer

        drawing = registry.get_sheet(name).draw(values)
        for panel in drawing.panels:
            for item in panel.items:
                if isinstance(item, Raster) and self._cheap_key(item.image) == digest:
                    png = encode_png(item.image)
                    with self._lock:
                        self._keep(digest, key, png)
                    return png
        raise KeyError("this raster is no longer drawn by its sheet; redraw the sheet")


_HEX = frozenset("0123456789abcdef")

#: The rasters of recent frames, served by the lab at ``/api/raster/<key>.png``.
RASTERS = RasterStore()


def raster_png(key: str) -> bytes:
    """The PNG of ``/api/raster/<key>.png``: held, or redrawn from the key's recipe.

    Parameters
    ----------
    key : str
        What a frame's layout image names: 32 hex digits of the pixels' digest, then
        ``-`` and the recipe (the sheet and its non-default values).

    Returns
    -------
    bytes
        The PNG file.

    Raises
    ------
    InputError
        A malformed key or a recipe with bad values (one sentence, for a 400).
    KeyError
        A raster that can no longer be drawn (for a 404).

    Examples
    --------
    >>> import json
    >>> from photogeom.lab.render.plotly import RASTERS, frame_payload, raster_png
    >>> from photogeom.lab.sheets import get_sheet
    >>> frame = json.loads(frame_payload(get_sheet("resampling").draw({"angle": 20})))
    >>> url = frame["layout"]["images"][0]["source"]
    >>> key = url.removeprefix("/api/raster/").removesuffix(".png")
    >>> RASTERS.forget(key)  # as in a worker process that never drew the frame
    >>> raster_png(key)[:4]
    b'\\x89PNG'
    """
    return RASTERS.png(key)


def encode_png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of a uint8 image, shape (H, W) or (H, W, 3), fast compression.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, 3)
        Grey or RGB pixels, row 0 at the top (or RGBA, (H, W, 4)).

    Returns
    -------
    bytes
        The PNG file: zlib level 1 and one fixed filter (*Up*), two to three times
        faster than Pillow's adaptive filters for the same size, as the lab encodes
        while a parameter moves (:func:`photogeom.lab.render._plotly_png.png`).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render.plotly import encode_png
    >>> png = encode_png(np.zeros((4, 6), dtype=np.uint8))
    >>> png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """
    return png(image)


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def png_data_uri(image: NDArray[np.uint8]) -> str:
    """The image as an inline ``data:image/png;base64,...`` URI (encoded once, kept in
    :data:`RASTERS`)."""
    png = RASTERS.get(RASTERS.put(image))
    if png is None:  # evicted at once by other threads: encode directly
        png = encode_png(image)
    return _data_uri(png)


def raster_image(
    item: Raster,
    axes: tuple[str, str],
    raster_url: str | None,
    source: Source | None = None,
    inline_bytes: int = 0,
) -> dict[str, Any]:
    """The layout image of a raster on the panel's ``axes``: a URL ``raster_url + key +
    ".png"`` into :data:`RASTERS` (with the recipe of the drawing's ``source``), or an
    inline PNG when ``raster_url`` is None or the PNG has at most ``inline_bytes`` (see
    :data:`INLINE_RASTER_BYTES`).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.drawing import Raster
    >>> from photogeom.lab.render._plotly_rasters import raster_image
    >>> flat = Raster(np.zeros((64, 64), dtype=np.uint8), (0.0, 64.0, -64.0, 0.0))
    >>> noise = np.random.default_rng(1).integers(0, 256, (200, 200), dtype=np.uint8)
    >>> rough = Raster(noise, (0.0, 200.0, -200.0, 0.0))
    >>> raster_image(flat, ("x", "y"), "/api/raster/")["source"][:12]
    '/api/raster/'
    >>> raster_image(flat, ("x", "y"), "/api/raster/", inline_bytes=8192)["source"][:22]
    'data:image/png;base64,'
    >>> raster_image(rough, ("x", "y"), "/api/raster/", inline_bytes=8192)["source"][:12]
    '/api/raster/'
    """
    xl, xr, yb, yt = (float(v) for v in item.extent)
    if raster_url:
        key = RASTERS.put(item.image, source)
        png = RASTERS.held(key) if inline_bytes > 0 else None
        small = png is not None and len(png) <= inline_bytes
        where = _data_uri(png) if small and png is not None else f"{raster_url}{key}.png"
    else:
        where = png_data_uri(item.image)
    return {
        "source": where,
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
