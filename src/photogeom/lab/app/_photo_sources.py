"""The photos of the photo page: the default (the Middlebury motorcycle with its
calibration), the rendered chessboard sample, the store of loaded photos, and the checks
of an upload (see :mod:`photogeom.lab.app.photo_model`)."""

from __future__ import annotations

import base64
import binascii
import hashlib
import io
import math
import os
import threading
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import InputError
from photogeom.lab.app._store import MAX_SHARED_BYTES, SharedFiles
from photogeom.lab.render.plotly import encode_png

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_STORE_BYTES",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "MOTORCYCLE_FOCAL",
    "MOTORCYCLE_PP",
    "PHOTOS",
    "PHOTO_URL",
    "SAMPLE_FOCAL",
    "Photo",
    "decode_image_bytes",
    "decode_upload",
    "default_photo",
    "sample_corners",
    "sample_measurement",
    "sample_photo",
    "sample_truth",
    "upload_corners",
]

#: Uploads larger than this many bytes are refused.
MAX_UPLOAD_BYTES = 8 * 1024 * 1024
#: Uploads with more pixels than this are refused (4000 x 4000).
MAX_UPLOAD_PIXELS = 16_000_000
#: The loaded photos kept (their pixels and files) take at most this many bytes; the
#: least recently used go first.
MAX_STORE_BYTES = 32 * 2**20
#: The calibration of the Middlebury motorcycle (left) image: focal length and principal
#: point in pixels (Scharstein et al. 2014, calib.txt of "Motorcycle").
MOTORCYCLE_FOCAL = 994.978
MOTORCYCLE_PP = (311.193, 254.877)
#: The front of the upper shelf in the motorcycle image: the two posts and the two rails.
DEFAULT_CORNERS = ((344.0, 93.0), (701.0, 104.0), (701.0, 166.0), (344.0, 158.0))
PHOTO_URL = "/api/photo/"


@dataclass(frozen=True, eq=False)
class Photo:
    """A photo the page can show: RGB pixels, the original bytes and what is known.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import default_photo
    >>> photo = default_photo()
    >>> photo.size, photo.focal_length, photo.principal_point
    ((741, 500), 994.978, (311.193, 254.877))
    """

    key: str
    name: str
    image: NDArray[np.uint8]
    data: bytes
    mimetype: str
    focal_length: float | None
    principal_point: tuple[float, float]

    @property
    def size(self) -> tuple[int, int]:
        """(columns, rows)."""
        return int(self.image.shape[1]), int(self.image.shape[0])


class _PhotoStore:
    """The photos of the running lab (the default and the last uploads), thread-safe,
    keyed by a digest of the file (content-keyed), bounded by count and by bytes (pixels
    and file; the newest is kept even when larger).

    With a shared directory (:meth:`share`, which ``photogeom lab --workers N`` sets up
    before its workers start) every upload is also written there as a file
    (:class:`~photogeom.lab.app._store.SharedFiles`), so that a worker process that did
    not receive the upload, or another lab host that shares the directory, finds it and
    decodes it again.
    """

    def __init__(self, capacity: int = 12, max_bytes: int = MAX_STORE_BYTES) -> None:
        self.capacity = capacity
        self.max_bytes = max_bytes
        self._items: OrderedDict[str, Photo] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.shared: SharedFiles | None = None

    def share(self, directory: str | os.PathLike[str] | None, max_bytes: int = MAX_SHARED_BYTES):
        """Keep the uploads in ``directory`` too (None: in this process only)."""
        self.shared = None if directory is None else SharedFiles(directory, max_bytes)

    @staticmethod
    def _size(photo: Photo) -> int:
        return int(photo.image.nbytes) + len(photo.data)

    def put(self, photo: Photo) -> None:
        self._remember(photo)
        if self.shared is not None:
            self.shared.put(photo.key, _photo_file(photo))

    def _remember(self, photo: Photo) -> None:
        with self._lock:
            old = self._items.pop(photo.key, None)
            self._bytes -= 0 if old is None else self._size(old)
            self._items[photo.key] = photo
            self._bytes += self._size(photo)
            while len(self._items) > 1 and (
                len(self._items) > self.capacity or self._bytes > self.max_bytes
            ):
                self._bytes -= self._size(self._items.popitem(last=False)[1])

    def get(self, key: object) -> Photo | None:
        if not isinstance(key, str):
            return None
        if key == "motorcycle":
            return default_photo()
        if key == "chessboard":
            return sample_photo()
        if key == "scene":
            from photogeom.lab.app._photo_scene import scene_photo

            return scene_photo()
        with self._lock:
            photo = self._items.get(key)
            if photo is not None:
                self._items.move_to_end(key)
                return photo
        if self.shared is None:
            return None
        stored = self.shared.get(key)
        photo = None if stored is None else _photo_from_file(key, stored)
        if photo is not None:
            self._remember(photo)
        return photo

    @property
    def nbytes(self) -> int:
        """Bytes held (pixels and files of the uploads)."""
        return self._bytes


def _photo_file(photo: Photo) -> bytes:
    """A photo as one file: a line of JSON (name, type, calibration), then its bytes."""
    head = {
        "name": photo.name,
        "mimetype": photo.mimetype,
        "focal_length": photo.focal_length,
        "principal_point": list(photo.principal_point),
    }
    return orjson.dumps(head) + b"\n" + photo.data


def _photo_from_file(key: str, stored: bytes) -> Photo | None:
    """The photo of :func:`_photo_file`'s bytes, decoded again; None when unreadable."""
    line, _, data = stored.partition(b"\n")
    try:
        head = orjson.loads(line)
        with Image.open(io.BytesIO(data)) as img:
            rgb = ImageOps.exif_transpose(img).convert("RGB")
        image = np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8))
        u, v = head["principal_point"]
        focal = head["focal_length"]
        return Photo(
            key,
            str(head["name"]),
            image,
            data,
            str(head["mimetype"]),
            None if focal is None else float(focal),
            (float(u), float(v)),
        )
    except (orjson.JSONDecodeError, OSError, KeyError, TypeError, ValueError):
        return None


PHOTOS = _PhotoStore()


@cache
def default_photo() -> Photo:
    """The Middlebury motorcycle (left view) with its calibration."""
    from skimage import data

    image = np.ascontiguousarray(data.stereo_motorcycle()[0], dtype=np.uint8)
    return Photo(
        "motorcycle",
        "Middlebury motorcycle (scikit-image)",
        image,
        encode_png(image),
        "image/png",
        MOTORCYCLE_FOCAL,
        MOTORCYCLE_PP,
    )


#: The second embedded sample: a chessboard on a table rendered by a known camera.
SAMPLE_FOCAL = 800.0
#: (columns, rows) and principal point (the image centre) of the sample, pixels.
_SAMPLE_SIZE = (640, 480)
_SAMPLE_PP = (319.5, 239.5)
#: The board: 7 x 5 squares of 5 cm (0.35 m x 0.25 m; odd counts, so all four outer
#: corners are corners of black squares) with a 2.5 cm white margin; the
#: camera 0.9 m from its centre, axis 55 deg from the table's normal, seen from 25 deg.
_SQUARE, _NX, _NY, _MARGIN = 0.05, 7, 5, 0.025
_SAMPLE_VIEW = (math.radians(55.0), math.radians(25.0), 0.9)


def _sample_camera() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R (3, 3) photo frame -> object, X0 (3,) metres) of the sample's camera: x axis
    horizontal, optical axis tilted from the vertical through the board's centre."""
    tilt, az, dist = _SAMPLE_VIEW
    z = np.array([math.sin(tilt) * math.sin(az), -math.sin(tilt) * math.cos(az), math.cos(tilt)])
    x = np.array([math.cos(az), math.sin(az), 0.0])
    R = np.stack([x, np.cross(z, x), z], axis=-1)
    centre = np.array([0.5 * _NX * _SQUARE, 0.5 * _NY * _SQUARE, 0.0])
    return R, centre + dist * z


def sample_corners() -> tuple[tuple[float, float], ...]:
    """The outer corners of the sample's checker pattern, P1..P4 in pixels (u, v): the
    exact projections (collinearity with the photo frame y up), cyclic order.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import sample_corners
    >>> [(round(u, 1), round(v, 1)) for u, v in sample_corners()]
    [(124.6, 260.3), (432.8, 354.6), (500.9, 220.1), (239.2, 157.9)]
    """
    R, X0 = _sample_camera()
    P = np.array([[0, 0, 0], [_NX, 0, 0], [_NX, _NY, 0], [0, _NY, 0]], float) * _SQUARE
    q = (P - X0) @ R  # camera frame
    x = -SAMPLE_FOCAL * q[:, 0] / q[:, 2]
    y = -SAMPLE_FOCAL * q[:, 1] / q[:, 2]
    return tuple(
        (float(u + _SAMPLE_PP[0]), float(_SAMPLE_PP[1] - v)) for u, v in zip(x, y, strict=True)
    )


@cache
def sample_photo() -> Photo:
    """A chessboard on a table seen obliquely, rendered (not downloaded) by a camera with
    c = 800 px and the principal point at the centre: a rectangle with real perspective,
    so the focal length can be estimated from it beside the known one.

    Every pixel's ray (2 x 2 samples per pixel, averaged) is intersected with the table
    Z = 0; the board is the checker pattern with a white margin, the table a brown tone
    darkening with distance.
    """
    R, X0 = _sample_camera()
    cols, rows = _SAMPLE_SIZE
    off = np.array([-0.25, 0.25])
    u = (np.arange(cols)[None, :, None, None] + off[None, None, :, None]).astype(float)
    v = (np.arange(rows)[:, None, None, None] + off[None, None, None, :]).astype(float)
    x = np.broadcast_to(u - _SAMPLE_PP[0], (rows, cols, 2, 2))
    y = np.broadcast_to(_SAMPLE_PP[1] - v, (rows, cols, 2, 2))
    d = R[:, 0] * x[..., None] + R[:, 1] * y[..., None] - SAMPLE_FOCAL * R[:, 2]
    down = d[..., 2] < -1e-9
    lam = np.where(down, -X0[2] / np.where(down, d[..., 2], -1.0), np.nan)
    X = X0[0] + lam * d[..., 0]
    Y = X0[1] + lam * d[..., 1]
    W, H = _NX * _SQUARE, _NY * _SQUARE
    rng = np.hypot(X - 0.5 * W, Y - 0.5 * H)
    grey = np.where(down, 0.55 - 0.12 * np.clip(np.nan_to_num(rng, nan=3.0), 0, 2.5), 0.3)
    board = (X > -_MARGIN) & (X < W + _MARGIN) & (Y > -_MARGIN) & (Y < H + _MARGIN)
    checker = (X >= 0) & (X < W) & (Y >= 0) & (Y < H)
    black = (np.floor(X / _SQUARE) + np.floor(Y / _SQUARE)) % 2 == 0
    val = np.where(board, np.where(checker & black, 0.08, 0.93), grey).mean(axis=(2, 3))
    tone = np.where(board.mean(axis=(2, 3)) > 0.5, 1.0, 0.0)[..., None]
    brown = np.array([1.0, 0.78, 0.58])
    rgb = val[..., None] * (tone + (1.0 - tone) * brown)
    image = np.ascontiguousarray(np.clip(255.0 * rgb + 0.5, 0, 255).astype(np.uint8))
    return Photo(
        "chessboard",
        "Chessboard on a table (rendered, c = 800 px)",
        image,
        encode_png(image),
        "image/png",
        SAMPLE_FOCAL,
        _SAMPLE_PP,
    )


def sample_measurement() -> dict[str, Any]:
    """The photo tool's measurement of the chessboard sample: its outer corners as one
    rectangle, the focal length unknown (van den Heuvel (1997), eq. (19) finds it from the
    rectangle) and the principal point at the centre, the board's side P1P2 of 7 squares
    of 5 cm known for the scale.

    Examples
    --------
    >>> from photogeom.lab.app._photo_sources import sample_measurement
    >>> doc = sample_measurement()
    >>> doc["focal_length"], doc["parallelograms"][0]["known_distance"]["value"]
    (None, 0.35)
    """
    return {
        "frame": "pixel",
        "principal_point": list(_SAMPLE_PP),
        "focal_length": None,
        "sigma": 0.5,
        "parallelograms": [
            {
                "image_points": [list(p) for p in sample_corners()],
                "shape": "rectangle",
                "known_distance": {"between": ["P1", "P2"], "value": round(_NX * _SQUARE, 12)},
            }
        ],
        "_photo": {"key": "chessboard", "name": "chessboard.png", "size": list(_SAMPLE_SIZE)},
    }


def sample_truth() -> dict[str, Any]:
    """The camera that rendered the chessboard sample, in the board's frame (origin at the
    corner P1, X along P1P2, Z up), as the photo tool shows it beside the estimate.

    Examples
    --------
    >>> from photogeom.lab.app._photo_sources import sample_truth
    >>> t = sample_truth()
    >>> t["focal_length"], [round(v, 3) for v in t["projection_centre"]]
    (800.0, [0.487, -0.543, 0.516])
    """
    R, X0 = _sample_camera()
    return {
        "focal_length": SAMPLE_FOCAL,
        "principal_point": list(_SAMPLE_PP),
        "omega_phi_kappa_deg": [float(v) for v in np.degrees(opk_from_matrix(R))],
        "projection_centre": [round(float(v), 12) for v in X0],
        "frame": "the board's frame: origin at its corner P1, X along P1P2 (7 squares of "
        "5 cm), Z up",
    }


def decode_upload(contents: str | None, filename: str | None) -> Photo:
    """Check and decode an uploaded photo (a ``data:...;base64,`` URL from dcc.Upload).

    Raises
    ------
    InputError
        One sentence naming the problem: not decodable, too large (bytes or pixels), not
        an image, not PNG or JPEG, corrupt or truncated.

    Examples
    --------
    >>> import base64, io
    >>> from PIL import Image
    >>> from photogeom.lab.app.photo_model import decode_upload
    >>> buf = io.BytesIO()
    >>> Image.new("RGB", (32, 24), (200, 100, 50)).save(buf, "PNG")
    >>> url = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()
    >>> photo = decode_upload(url, "tiny.png")
    >>> photo.size, photo.mimetype, photo.principal_point
    ((32, 24), 'image/png', (15.5, 11.5))
    >>> decode_upload("data:text/plain;base64,aGVsbG8=", "notes.txt")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: notes.txt: not an image; load a PNG or JPEG photo
    """
    name = _upload_name(filename)
    if not isinstance(contents, str) or "," not in contents:
        raise InputError(f"{name}: nothing was uploaded")
    encoded = contents.partition(",")[2]
    if len(encoded) * 3 // 4 > MAX_UPLOAD_BYTES + 3:
        raise InputError(
            f"{name}: the file is {len(encoded) * 3 / 4 / 2**20:.1f} MB; the limit is "
            f"{MAX_UPLOAD_BYTES / 2**20:.0f} MB"
        )
    try:
        raw = base64.b64decode(encoded, validate=True)
    except (binascii.Error, ValueError):
        raise InputError(f"{name}: the upload could not be decoded") from None
    return decode_image_bytes(raw, name)


def _upload_name(filename: str | None) -> str:
    name = " ".join(filename.split())[:40] if isinstance(filename, str) and filename else ""
    return name or "the upload"


def decode_image_bytes(raw: bytes, filename: str | None) -> Photo:
    """Check and decode the bytes of a photo file (PNG or JPEG), as :func:`decode_upload`.

    Examples
    --------
    >>> from photogeom.lab.app._photo_sources import decode_image_bytes
    >>> decode_image_bytes(b"GIF89a", "anim.gif")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: anim.gif: not an image; load a PNG or JPEG photo
    """
    name = _upload_name(filename)
    if not raw:
        raise InputError(f"{name}: nothing was uploaded")
    if len(raw) > MAX_UPLOAD_BYTES:
        raise InputError(
            f"{name}: the file is {len(raw) / 2**20:.1f} MB; the limit is "
            f"{MAX_UPLOAD_BYTES / 2**20:.0f} MB"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            img = Image.open(io.BytesIO(raw))
            fmt = img.format
            if fmt not in ("PNG", "JPEG"):
                raise InputError(
                    f"{name}: a {fmt or 'unknown'} image; only PNG and JPEG photos can be loaded"
                )
            cols, rows = img.size
            if cols * rows > MAX_UPLOAD_PIXELS:
                raise InputError(
                    f"{name}: the photo is {cols} x {rows} pixels ({cols * rows / 1e6:.1f} Mpx); "
                    f"the limit is {MAX_UPLOAD_PIXELS / 1e6:.0f} Mpx"
                )
            if min(cols, rows) < 16:
                raise InputError(f"{name}: the photo is only {cols} x {rows} pixels")
            img.load()
            rgb = ImageOps.exif_transpose(img).convert("RGB")
    except InputError:
        raise
    except UnidentifiedImageError:
        raise InputError(f"{name}: not an image; load a PNG or JPEG photo") from None
    except (Image.DecompressionBombWarning, Image.DecompressionBombError):
        raise InputError(f"{name}: the photo has too many pixels") from None
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        detail = " ".join(str(exc).split())[:60]
        raise InputError(f"{name}: the image is corrupt or truncated ({detail})") from None
    image = np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8))
    key = hashlib.sha1(raw).hexdigest()[:16]
    h, w = image.shape[:2]
    mimetype = "image/png" if fmt == "PNG" else "image/jpeg"
    if image.shape[:2] != (rows, cols):  # turned by its EXIF orientation: serve as PNG
        raw, mimetype = encode_png(image), "image/png"
    return Photo(key, name, image, raw, mimetype, None, ((w - 1) / 2.0, (h - 1) / 2.0))


def upload_corners(photo: Photo) -> tuple[tuple[float, float], ...]:
    """Starting corners for a new photo: a quadrilateral in the middle of it.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import default_photo, upload_corners
    >>> upload_corners(default_photo())
    ((222.0, 159.7), (518.0, 139.7), (532.8, 349.3), (207.2, 329.3))
    """
    w, h = photo.size
    rel = ((0.3, 0.32), (0.7, 0.28), (0.72, 0.7), (0.28, 0.66))
    return tuple((round(a * (w - 1), 1), round(b * (h - 1), 1)) for a, b in rel)
