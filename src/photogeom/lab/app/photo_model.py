"""The photo mode's model: photos (the default and uploads), the upload checks, and the
analysis of four corners (orientation, rectangularity test, rectified plane).

No Dash here; :mod:`photogeom.lab.app.photo` builds the page and its callbacks on it. The
default photo is the left image of the Middlebury "Motorcycle" pair that ships with
scikit-image, with its calibration (focal length 994.978 px, principal point (311.193,
254.877) px); the second sample is a chessboard rendered by a known camera
(:func:`sample_photo`). The pose is given in a frame on the rectangle: origin P1, X along P1P2,
Y along P1P4, Z = X x Y, in units of the height |P1P4| (a single photo has no scale).
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import io
import math
import threading
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.imaging import Rectification, rectify_parallelogram
from photogeom.lab.render.plotly import encode_png
from photogeom.parallelogram import OrientationResult, orient_parallelogram

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "MOTORCYCLE_FOCAL",
    "MOTORCYCLE_PP",
    "PHOTOS",
    "PHOTO_URL",
    "SAMPLE_FOCAL",
    "Analysis",
    "Photo",
    "analyse",
    "decode_upload",
    "default_photo",
    "format_corners",
    "format_principal_point",
    "parse_corners",
    "parse_principal_point",
    "sample_corners",
    "sample_photo",
    "upload_corners",
]

#: Uploads larger than this many bytes are refused.
MAX_UPLOAD_BYTES = 8 * 1024 * 1024
#: Uploads with more pixels than this are refused (4000 x 4000).
MAX_UPLOAD_PIXELS = 16_000_000
#: The calibration of the Middlebury motorcycle (left) image: focal length and principal
#: point in pixels (Scharstein et al. 2014, calib.txt of "Motorcycle").
MOTORCYCLE_FOCAL = 994.978
MOTORCYCLE_PP = (311.193, 254.877)
#: The front of the upper shelf in the motorcycle image: the two posts and the two rails.
DEFAULT_CORNERS = ((344.0, 93.0), (701.0, 104.0), (701.0, 166.0), (344.0, 158.0))
PHOTO_URL = "/api/photo/"
_MODES = ("estimate", "calibrated")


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
    """The photos of the running lab (the default and the last uploads), thread-safe."""

    def __init__(self, capacity: int = 12) -> None:
        self.capacity = capacity
        self._items: OrderedDict[str, Photo] = OrderedDict()
        self._lock = threading.Lock()

    def put(self, photo: Photo) -> None:
        with self._lock:
            self._items[photo.key] = photo
            self._items.move_to_end(photo.key)
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)

    def get(self, key: str) -> Photo | None:
        if key == "motorcycle":
            return default_photo()
        if key == "chessboard":
            return sample_photo()
        with self._lock:
            return self._items.get(key)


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
    name = filename or "the upload"
    if not contents or "," not in contents:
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
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{name}: the image is corrupt or truncated ({exc})") from None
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


# --------------------------------------------------------------------------------------
# the analysis (pure: no Dash)
# --------------------------------------------------------------------------------------
@dataclass(eq=False)
class Analysis:
    """What the page shows for a photo and four corners.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import analyse, sample_corners, sample_photo
    >>> an = analyse(sample_photo(), sample_corners())
    >>> round(float(an.estimated.focal_length), 1), an.message
    (800.0, '')
    """

    corners: NDArray[np.float64]
    estimated: OrientationResult | None = None
    estimate_message: str = ""
    calibrated: OrientationResult | None = None
    calibrated_message: str = ""
    used: OrientationResult | None = None
    rectified: Rectification | None = None
    rectify_message: str = ""
    rows: list[tuple[str, str, str]] = field(default_factory=list)
    message: str = ""
    #: "error" (something could not be computed) or "info" (a teaching point: the plane
    #: is nearly parallel to the image, so the focal length is not estimable and the
    #: calibrated one is used; nothing is wrong)
    message_kind: str = "error"
    estimate_degenerate: bool = False

    def to_json(self) -> dict[str, Any]:
        """The output JSON of the solution shown (``OrientationResult.to_json``, as
        ``photogeom orient`` writes it) plus the input corners."""
        if self.used is None:
            raise InputError(self.message or "there is no solution to export")
        out = self.used.to_json()
        out["image_points"] = self.corners.tolist()
        return out


def _orient(
    pp: tuple[float, float],
    corners: NDArray[np.float64],
    sigma: float,
    focal: float | None,
    ratio: float | None,
) -> OrientationResult:
    """One call of the library; with ``ratio`` also the pose in the rectangle's frame."""
    obj = None
    if ratio is not None:
        obj = [[0.0, 0.0, 0.0], [ratio, 0.0, 0.0], [ratio, 1.0, 0.0], [0.0, 1.0, 0.0]]
    return orient_parallelogram(
        corners,
        frame="pixel",
        principal_point=pp,
        focal_length=focal,
        shape="rectangle",
        object_points=obj,
        sigma=sigma,
    )


def analyse(
    photo: Photo,
    corners: Any,
    *,
    mode: str = "estimate",
    sigma: float = 1.0,
    focal_length: float | None = None,
    principal_point: tuple[float, float] | None = None,
) -> Analysis:
    """Orient the photo from the four corners of a rectangle and rectify the plane.

    Parameters
    ----------
    photo : Photo
    corners : array-like, shape (4, 2)
        P1..P4 in pixels (u right, v down), cyclic order.
    mode : {"estimate", "calibrated"}
        Which focal length the pose, the rectified image and the export use.
    sigma : float
        Standard deviation of the corner coordinates, pixels.
    focal_length : float, optional
        The calibrated focal length in pixels (overrides the photo's own).
    principal_point : (float, float), optional
        (u0, v0) in pixels (overrides the photo's own: its calibration, or the centre).

    Returns
    -------
    Analysis
        Never raises for bad geometry: the messages say what could not be computed.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import DEFAULT_CORNERS, analyse, default_photo
    >>> an = analyse(default_photo(), DEFAULT_CORNERS)  # the shelf, seen nearly face-on
    >>> an.message_kind, an.used is not None
    ('info', True)
    >>> an.rows[0][0]
    'focal length from the rectangle (eq. 19)'
    """
    if mode not in _MODES:
        raise InputError(f"mode: unknown value {mode!r}; valid choices are {', '.join(_MODES)}")
    uv = np.asarray(corners, dtype=np.float64)
    if uv.shape != (4, 2) or not np.all(np.isfinite(uv)):
        raise InputError(f"corners: expected four finite (u, v) pairs, got shape {uv.shape}")
    if not (math.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma: expected a positive number of pixels, got {sigma!r}")
    f_cal = focal_length if focal_length is not None else photo.focal_length
    pp = photo.principal_point if principal_point is None else principal_point
    if len(pp) != 2 or not all(math.isfinite(float(x)) for x in pp):
        raise InputError(f"principal_point: expected two finite numbers (u0, v0), got {pp!r}")
    pp = (float(pp[0]), float(pp[1]))
    an = Analysis(uv)
    _orient_both(an, pp, sigma, f_cal)
    if mode == "calibrated":
        an.used = an.calibrated if an.calibrated is not None else an.estimated
    else:
        an.used = an.estimated if an.estimated is not None else an.calibrated
    an.message_kind, an.message = _message(an, mode, f_cal)
    if an.used is not None:
        try:
            an.rectified = rectify_parallelogram(
                photo.image, uv, float(an.used.width_height_ratio), 90.0, max_side=768
            )
        except PhotogeomError as exc:
            an.rectify_message = str(exc)
    an.rows = _rows(an, f_cal)
    return an


def _orient_both(an: Analysis, pp: tuple[float, float], sigma: float, f_cal: float | None) -> None:
    """Orient with the focal length estimated and, when one is known, with ``f_cal``;
    each a first call for the width/height ratio, a second for the pose on the
    rectangle."""
    uv = an.corners
    try:
        first = _orient(pp, uv, sigma, None, None)
        an.estimated = _orient(pp, uv, sigma, None, float(first.width_height_ratio))
    except DegenerateConfigurationError as exc:
        an.estimate_message = str(exc)
        an.estimate_degenerate = True
    except PhotogeomError as exc:
        an.estimate_message = str(exc)
    if f_cal is not None:
        try:
            first = _orient(pp, uv, sigma, f_cal, None)
            an.calibrated = _orient(pp, uv, sigma, f_cal, float(first.width_height_ratio))
        except PhotogeomError as exc:
            an.calibrated_message = str(exc)


def _message(an: Analysis, mode: str, f_cal: float | None) -> tuple[str, str]:
    """(kind, text) of the message bar: "error" for what could not be computed, "info"
    for the teaching point of a plane nearly parallel to the image; "" when all is well."""
    if an.used is None:
        message = (
            "No orientation: "
            + (an.estimate_message or "the focal length could not be estimated")
            + (
                ""
                if f_cal is not None
                else ". Type the camera's focal length, or place the corners on a rectangle "
                "seen at an angle"
            )
        )
        if an.calibrated_message:
            message += f"; with the focal length given: {an.calibrated_message}"
        return "error", message
    if mode == "estimate" and an.estimated is None and an.estimate_degenerate:
        # eq. (19) is 0/0 when the plane is (nearly) parallel to the image: a lesson
        return "info", (
            "Teaching point: the focal length cannot be estimated here because the "
            "rectangle's plane is nearly parallel to the image (eq. 19 becomes 0/0), so the "
            "calibrated focal length is used; drag the corners onto a rectangle seen at an "
            "angle to see it estimated."
        )
    if mode == "estimate" and an.estimated is None:
        return "error", (
            "The focal length cannot be estimated from this rectangle ("
            + an.estimate_message
            + "); the calibrated one is used."
        )
    if mode == "calibrated" and an.calibrated is None:
        return "error", (
            "No calibrated focal length is known for this photo: the estimated one is used."
            if f_cal is None
            else f"With the focal length given: {an.calibrated_message}"
        )
    return "error", ""


def _num(v: Any, digits: int = 2) -> str:
    x = float(np.asarray(v))
    return f"{x:,.{digits}f}" if math.isfinite(x) else "—"


def _rows(an: Analysis, f_cal: float | None) -> list[tuple[str, str, str]]:
    rows: list[tuple[str, str, str]] = []
    cal = "—" if f_cal is None else f"{f_cal:,.3f} px (calibrated)"
    if an.estimated is not None:
        sd = an.estimated.covariance.get("focal_length")
        text = _num(an.estimated.focal_length) + " px"
        if sd is not None:
            text += f" ± {_num(np.sqrt(sd))}"
        rows.append(("focal length from the rectangle (eq. 19)", text, cal))
    else:
        rows.append(
            (
                "focal length from the rectangle (eq. 19)",
                "not determinable: " + an.estimate_message,
                cal,
            )
        )
    if an.calibrated is not None and an.calibrated.rectangularity is not None:
        r = an.calibrated.rectangularity
        verdict = "accepted" if bool(np.asarray(r["accepted"])) else "rejected"
        rows.append(
            (
                f"rectangularity test (eq. 20, calibrated c, alpha {r['alpha']:g})",
                f"z = {_num(r['statistic'], 3)}, p = {_num(r['p_value'], 3)}: {verdict}",
                "needs a known focal length",
            )
        )
    elif f_cal is None:
        rows.append(("rectangularity test (eq. 20)", "—", "needs a known focal length"))
    for label, res in (("estimated c", an.estimated), ("calibrated c", an.calibrated)):
        if res is None:
            continue
        rows.append(
            (f"width/height |P1P2|/|P1P4| ({label}, eq. 17)", _num(res.width_height_ratio, 4), "")
        )
        eo = res.exterior_orientation
        if eo is not None:
            rows.append(
                (
                    f"projection centre ({label}) [|P1P4|]",
                    ", ".join(_num(v, 3) for v in np.asarray(eo["projection_centre"])),
                    "frame on the rectangle: P1, X along P1P2, Y along P1P4",
                )
            )
            rows.append(
                (
                    f"omega, phi, kappa ({label}) [deg]",
                    ", ".join(_num(v, 3) for v in np.asarray(eo["omega_phi_kappa_deg"])),
                    "",
                )
            )
    if an.used is not None:
        d = ", ".join(_num(v, 4) for v in np.asarray(an.used.distances)[1:])
        rows.append(("distances d2, d3, d4 / d1 (eq. 4)", d, ""))
    return rows


# --------------------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------------------
def format_corners(corners: Any) -> str:
    """(4, 2) pixels -> ``"u1 v1; u2 v2; u3 v3; u4 v4"`` with 0.1 px.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import DEFAULT_CORNERS, format_corners
    >>> format_corners(DEFAULT_CORNERS)
    '344.0 93.0; 701.0 104.0; 701.0 166.0; 344.0 158.0'
    """
    return "; ".join(f"{u:.1f} {v:.1f}" for u, v in np.asarray(corners, dtype=float))


def format_principal_point(pp: tuple[float, float]) -> str:
    """(u0, v0) -> ``"u0 v0"``.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import format_principal_point
    >>> format_principal_point((311.193, 254.877))
    '311.193 254.877'
    """
    return f"{pp[0]:g} {pp[1]:g}"


def parse_principal_point(text: Any) -> tuple[float, float]:
    """``"u0 v0"`` (pixels; a comma is allowed) -> (u0, v0); InputError otherwise.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import parse_principal_point
    >>> parse_principal_point("311.2 254.9")
    (311.2, 254.9)
    """
    parts = str(text or "").replace(",", " ").split()
    try:
        u0, v0 = (float(x) for x in parts)
    except ValueError:
        raise InputError(
            f"principal point: expected two numbers 'u0 v0' in pixels, got {text!r}"
        ) from None
    if not (math.isfinite(u0) and math.isfinite(v0)):
        raise InputError(f"principal point: expected finite numbers, got {text!r}")
    return u0, v0


def parse_corners(text: str) -> NDArray[np.float64]:
    """``"u1 v1; u2 v2; u3 v3; u4 v4"`` (commas allowed) -> (4, 2); InputError otherwise.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import parse_corners
    >>> parse_corners("1 2; 3 4; 5 6; 7 8").tolist()
    [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]]
    """
    parts = [p for p in str(text).replace(",", " ").split(";") if p.strip()]
    try:
        values = [[float(x) for x in p.split()] for p in parts]
    except ValueError:
        raise InputError(
            "corners: expected four pairs 'u v' separated by ';', e.g. '10 20; 90 20; 90 70; 10 70'"
        ) from None
    uv = np.array(values, dtype=np.float64) if values else np.empty((0, 2))
    if uv.shape != (4, 2) or not np.all(np.isfinite(uv)):
        raise InputError(
            f"corners: expected four pairs 'u v' separated by ';', got {len(values)} entries"
        )
    return uv
