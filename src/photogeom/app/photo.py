"""The photo mode of the parallelogram sheet: orient a real photo from four corners.

A page of the lab at ``/photo``. It starts from the Middlebury motorcycle image that ships
with scikit-image (left view; its calibration: focal length 994.978 px, principal point
(311.193, 254.877) px) with the corners on the front of the shelf; any PNG or JPEG photo
can be loaded instead (checked with PIL: type, size in bytes and pixels, integrity — a
clear message for anything else, and the page keeps working). The four corners are
circles on the photo that can be dragged (Plotly editable shapes) or typed. Every change
calls :func:`photogeom.orient_parallelogram` twice — with the focal length estimated from
the rectangle (eq. 19, with its standard deviation from the refinement) and, when one is
known, with the calibrated one (which also gives the rectangularity test of eq. 20) — and
shows the estimated beside the calibrated focal length, the pose, the test, and the plane
rectified to its true width/height ratio (:func:`photogeom.rectify.rectify_parallelogram`).
The pose is given in a frame on the rectangle: origin P1, X along P1P2, Y along P1P4,
Z = X x Y, in units of the height |P1P4| (a single photo has no scale).
The result downloads as the JSON of DESIGN.md, the rectified plane as PNG.

Hooks into the app (``server.py``): :func:`page` for the path, :func:`menu_link` for the
header and :func:`register` for the callbacks and the photo endpoint.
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
import orjson
from dash import Dash, Input, Output, State, ctx, dcc, html, no_update
from flask import Response
from numpy.typing import NDArray
from PIL import Image, ImageOps, UnidentifiedImageError

from photogeom.core.errors import InputError, PhotogeomError
from photogeom.orient import OrientationResult, orient_parallelogram
from photogeom.rectify import Rectification, rectify_parallelogram

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "PAGE",
    "Analysis",
    "Photo",
    "analyse",
    "decode_upload",
    "default_photo",
    "menu_link",
    "page",
    "register",
]

PAGE = "photo"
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
    """A photo the page can show: RGB pixels, the original bytes and what is known."""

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
        with self._lock:
            return self._items.get(key)


PHOTOS = _PhotoStore()


@cache
def default_photo() -> Photo:
    """The Middlebury motorcycle (left view) with its calibration."""
    from skimage import data

    image = np.ascontiguousarray(data.stereo_motorcycle()[0], dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return Photo(
        "motorcycle",
        "Middlebury motorcycle (scikit-image)",
        image,
        buf.getvalue(),
        "image/png",
        MOTORCYCLE_FOCAL,
        MOTORCYCLE_PP,
    )


def decode_upload(contents: str | None, filename: str | None) -> Photo:
    """Check and decode an uploaded photo (a ``data:...;base64,`` URL from dcc.Upload).

    Raises
    ------
    InputError
        One sentence naming the problem: not decodable, too large (bytes or pixels), not
        an image, not PNG or JPEG, corrupt or truncated.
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
        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="PNG")
        raw, mimetype = buf.getvalue(), "image/png"
    return Photo(key, name, image, raw, mimetype, None, ((w - 1) / 2.0, (h - 1) / 2.0))


def upload_corners(photo: Photo) -> tuple[tuple[float, float], ...]:
    """Starting corners for a new photo: a quadrilateral in the middle of it."""
    w, h = photo.size
    rel = ((0.3, 0.32), (0.7, 0.28), (0.72, 0.7), (0.28, 0.66))
    return tuple((round(a * (w - 1), 1), round(b * (h - 1), 1)) for a, b in rel)


# --------------------------------------------------------------------------------------
# the analysis (pure: no Dash)
# --------------------------------------------------------------------------------------
@dataclass(eq=False)
class Analysis:
    """What the page shows for a photo and four corners."""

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

    def to_json(self) -> dict[str, Any]:
        """DESIGN.md's output JSON of the solution shown (plus the input corners)."""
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
    try:
        first = _orient(pp, uv, sigma, None, None)
        an.estimated = _orient(pp, uv, sigma, None, float(first.width_height_ratio))
    except PhotogeomError as exc:
        an.estimate_message = str(exc)
    if f_cal is not None:
        try:
            first = _orient(pp, uv, sigma, f_cal, None)
            an.calibrated = _orient(pp, uv, sigma, f_cal, float(first.width_height_ratio))
        except PhotogeomError as exc:
            an.calibrated_message = str(exc)
    if mode == "calibrated":
        an.used = an.calibrated if an.calibrated is not None else an.estimated
    else:
        an.used = an.estimated if an.estimated is not None else an.calibrated
    if an.used is None:
        an.message = (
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
            an.message += f"; with the focal length given: {an.calibrated_message}"
    elif mode == "estimate" and an.estimated is None:
        an.message = (
            "The focal length cannot be estimated from this rectangle ("
            + an.estimate_message
            + "); the calibrated one is used."
        )
    elif mode == "calibrated" and an.calibrated is None:
        an.message = (
            "No calibrated focal length is known for this photo: the estimated one is used."
            if f_cal is None
            else f"With the focal length given: {an.calibrated_message}"
        )
    if an.used is not None:
        try:
            an.rectified = rectify_parallelogram(
                photo.image, uv, float(an.used.width_height_ratio), 90.0, max_side=768
            )
        except PhotogeomError as exc:
            an.rectify_message = str(exc)
    an.rows = _rows(an, f_cal)
    return an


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
def _corner_text(corners: Any) -> str:
    return "; ".join(f"{u:.1f} {v:.1f}" for u, v in np.asarray(corners, dtype=float))


def _pp_text(pp: tuple[float, float]) -> str:
    return f"{pp[0]:g} {pp[1]:g}"


def parse_principal_point(text: Any) -> tuple[float, float]:
    """``"u0 v0"`` (pixels; a comma is allowed) -> (u0, v0); InputError otherwise."""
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
    """``"u1 v1; u2 v2; u3 v3; u4 v4"`` (commas allowed) -> (4, 2); InputError otherwise."""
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


def figure(photo: Photo, corners: Any) -> dict[str, Any]:
    """The photo with the quadrilateral and four draggable corner circles (pixels)."""
    uv = np.asarray(corners, dtype=float)
    w, h = photo.size
    r = max(5.0, 0.012 * max(w, h))
    ring = np.vstack([uv, uv[:1]])
    shapes = [
        {
            "type": "circle",
            "xref": "x",
            "yref": "y",
            "x0": u - r,
            "x1": u + r,
            "y0": v - r,
            "y1": v + r,
            "line": {"color": "#ff2020", "width": 2},
            "fillcolor": "rgba(255, 32, 32, 0.25)",
            "name": f"P{i + 1}",
        }
        for i, (u, v) in enumerate(uv)
    ]
    return {
        "data": [
            {
                "type": "scatter",
                "x": ring[:, 0].tolist(),
                "y": ring[:, 1].tolist(),
                "mode": "lines",
                "line": {"color": "#ffd400", "width": 2},
                "hoverinfo": "skip",
                "name": "rectangle",
            },
            {
                "type": "scatter",
                "x": uv[:, 0].tolist(),
                "y": uv[:, 1].tolist(),
                "mode": "text",
                "text": [f"P{i + 1}" for i in range(4)],
                "textposition": "top right",
                "textfont": {"color": "#ffd400", "size": 14},
                "hoverinfo": "skip",
                "name": "labels",
            },
        ],
        "layout": {
            "images": [
                {
                    "source": f"{PHOTO_URL}{photo.key}",
                    "xref": "x",
                    "yref": "y",
                    "x": -0.5,
                    "y": -0.5,
                    "sizex": w,
                    "sizey": h,
                    "sizing": "stretch",
                    "xanchor": "left",
                    "yanchor": "top",
                    "layer": "below",
                }
            ],
            "xaxis": {
                "range": [-0.5, w - 0.5],
                "showgrid": False,
                "zeroline": False,
                "title": {"text": "u [px]"},
                "constrain": "domain",
            },
            "yaxis": {
                "range": [h - 0.5, -0.5],
                "showgrid": False,
                "zeroline": False,
                "scaleanchor": "x",
                "title": {"text": "v [px]"},
                "constrain": "domain",
            },
            "shapes": shapes,
            "showlegend": False,
            "margin": {"l": 50, "r": 10, "t": 10, "b": 40},
            "height": 560,
            "plot_bgcolor": "white",
            "dragmode": "pan",
            "uirevision": photo.key,
        },
    }


def _png_uri(image: NDArray[np.uint8]) -> str:
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _table(rows: list[tuple[str, str, str]]) -> html.Table:
    return html.Table(
        [
            html.Thead(html.Tr([html.Th("quantity"), html.Th("value"), html.Th("reference")])),
            html.Tbody([html.Tr([html.Td(c) for c in row]) for row in rows]),
        ],
        className="pg-table",
        id="pgp-table",
    )


def _views(photo: Photo, an: Analysis) -> tuple[Any, Any, str, str]:
    """(figure, read-out, rectified image src, message) for the page."""
    src = "" if an.rectified is None else _png_uri(an.rectified.image)
    msg = an.message or an.rectify_message
    return figure(photo, an.corners), _table(an.rows), src, msg


def menu_link(current: bool) -> dcc.Link:
    """The header's link to this page."""
    return dcc.Link(
        "Photo: orient from 4 corners",
        href=f"/{PAGE}",
        className="pg-menu-item" + (" pg-current" if current else ""),
        id="pg-menu-photo",
    )


GRAPH_CONFIG: Any = {
    "displaylogo": False,
    "scrollZoom": True,
    "edits": {"shapePosition": True},
    "modeBarButtonsToRemove": ["select2d", "lasso2d", "autoScale2d"],
}


def page() -> html.Div:
    """The photo page in its starting state (the motorcycle)."""
    photo = default_photo()
    state = {"key": photo.key, "corners": [list(c) for c in DEFAULT_CORNERS]}
    an = analyse(photo, DEFAULT_CORNERS, mode="estimate", sigma=1.0)
    fig, table, src, msg = _views(photo, an)
    return html.Div(
        id="pgp-root",
        className="pg-page pgp-page",
        children=[
            dcc.Store(id="pgp-store", data=state),
            dcc.Download(id="pgp-download"),
            html.Aside(
                className="pg-side",
                children=[
                    html.H3("Photo"),
                    dcc.Upload(
                        html.Button("Load a photo (PNG or JPEG)", className="pg-button"),
                        id="pgp-upload",
                        accept="image/png,image/jpeg",
                        multiple=False,
                    ),
                    html.Button("Motorcycle (default)", id="pgp-reset", className="pg-button"),
                    html.P(photo.name, id="pgp-photo-name", className="pg-summary"),
                    html.Label("corners u v (pixels), P1; P2; P3; P4", htmlFor="pgp-corners"),
                    dcc.Input(
                        id="pgp-corners",
                        type="text",
                        value=_corner_text(DEFAULT_CORNERS),
                        debounce=True,
                        className="pg-input pgp-wide",
                    ),
                    html.Label("focal length used", htmlFor="pgp-mode"),
                    dcc.RadioItems(
                        id="pgp-mode",
                        value="estimate",
                        options=[
                            {"label": "estimated from the rectangle", "value": "estimate"},
                            {"label": "calibrated / given", "value": "calibrated"},
                        ],
                    ),
                    html.Label("calibrated focal length (px, empty: unknown)", htmlFor="pgp-focal"),
                    dcc.Input(
                        id="pgp-focal",
                        type="text",
                        value=f"{MOTORCYCLE_FOCAL:g}",
                        debounce=True,
                        className="pg-input",
                    ),
                    html.Label("principal point u0 v0 (px)", htmlFor="pgp-pp"),
                    dcc.Input(
                        id="pgp-pp",
                        type="text",
                        value=_pp_text(photo.principal_point),
                        debounce=True,
                        className="pg-input",
                    ),
                    html.Label("sigma of the corners (px)", htmlFor="pgp-sigma"),
                    dcc.Input(
                        id="pgp-sigma", type="text", value="1", debounce=True, className="pg-input"
                    ),
                    html.Div(
                        [
                            html.Button("Save JSON", id="pgp-save-json", className="pg-button"),
                            html.Button(
                                "Save rectified PNG", id="pgp-save-png", className="pg-button"
                            ),
                        ],
                        className="pg-files",
                    ),
                ],
            ),
            html.Main(
                className="pg-main",
                children=[
                    html.H2(
                        "Orient a photo from the four corners of a rectangle", className="pg-title"
                    ),
                    html.P(
                        "Drag the red circles onto the corners of a rectangle in the photo "
                        "(in cyclic order), or type them. van den Heuvel (1997): the focal "
                        "length from rectangularity (eq. 19), the pose, the rectangularity "
                        "test (eq. 20) and the plane rectified to its true shape.",
                        className="pg-summary",
                    ),
                    html.Div(
                        msg,
                        id="pgp-message",
                        role="alert",
                        className="pg-message" + (" pg-visible" if msg else ""),
                    ),
                    dcc.Graph(id="pgp-graph", figure=fig, config=GRAPH_CONFIG),
                    html.Div(table, id="pgp-readout", className="pg-readouts"),
                    html.H4("Rectified (fronto-parallel) plane"),
                    html.Img(
                        id="pgp-rectified",
                        src=src,
                        className="pgp-rectified",
                        style={
                            "width": "min(100%, 720px)",
                            "maxHeight": "600px",
                            "objectFit": "contain",
                            "objectPosition": "left top",
                            "border": "1px solid #999",
                        },
                    ),
                ],
            ),
        ],
    )


# --------------------------------------------------------------------------------------
# callbacks
# --------------------------------------------------------------------------------------
def _dragged(relayout: dict[str, Any] | None, corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Apply shape moves from ``relayoutData`` (``shapes[i].x0`` ...) to the corners."""
    out = corners.copy()
    if not relayout:
        return out
    for i in range(4):
        keys = [f"shapes[{i}].{k}" for k in ("x0", "x1", "y0", "y1")]
        if all(k in relayout for k in keys):
            x0, x1, y0, y1 = (float(relayout[k]) for k in keys)
            out[i] = ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
    return out


def _number(text: Any, name: str, *, optional: bool = False) -> float | None:
    s = "" if text is None else str(text).strip()
    if not s and optional:
        return None
    try:
        x = float(s)
    except ValueError:
        raise InputError(f"{name}: expected a positive number, got {s!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{name}: expected a positive number, got {s!r}")
    return x


def register(app: Dash) -> None:
    """The page's callbacks and the endpoint ``/api/photo/<key>`` (the photo's bytes)."""

    @app.server.get(f"{PHOTO_URL}<key>")
    def _photo_bytes(key: str) -> Response:
        photo = PHOTOS.get(key)
        if photo is None:
            body = orjson.dumps({"error": f"no photo {key!r}; load it again"})
            return Response(body, status=404, mimetype="application/json")
        response = Response(photo.data, mimetype=photo.mimetype)
        response.headers["Cache-Control"] = "public, max-age=86400, immutable"
        return response

    @app.callback(
        Output("pgp-store", "data"),
        Output("pgp-graph", "figure"),
        Output("pgp-readout", "children"),
        Output("pgp-rectified", "src"),
        Output("pgp-message", "children"),
        Output("pgp-message", "className"),
        Output("pgp-corners", "value"),
        Output("pgp-focal", "value"),
        Output("pgp-pp", "value"),
        Output("pgp-photo-name", "children"),
        Input("pgp-graph", "relayoutData"),
        Input("pgp-upload", "contents"),
        Input("pgp-reset", "n_clicks"),
        Input("pgp-corners", "value"),
        Input("pgp-mode", "value"),
        Input("pgp-focal", "value"),
        Input("pgp-pp", "value"),
        Input("pgp-sigma", "value"),
        State("pgp-upload", "filename"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )
    def _update(
        relayout: Any,
        contents: Any,
        _reset: Any,
        corner_text: Any,
        mode: Any,
        focal_text: Any,
        pp_text: Any,
        sigma_text: Any,
        filename: Any,
        state: Any,
    ) -> tuple[Any, ...]:
        trigger = ctx.triggered_id
        state = dict(state or {})
        photo = PHOTOS.get(str(state.get("key", ""))) or default_photo()
        corners = np.asarray(state.get("corners", DEFAULT_CORNERS), dtype=float)
        focal_out: Any = no_update
        pp_out: Any = no_update
        name_out: Any = no_update
        errors: list[str] = []
        if trigger == "pgp-upload":
            try:
                photo = decode_upload(contents, filename)
            except InputError as exc:
                errors.append(f"Could not load {exc}. The photo shown is kept.")
            else:
                PHOTOS.put(photo)
                corners = np.asarray(upload_corners(photo))
                focal_out, name_out = "", photo.name
                focal_text = ""
                pp_out = pp_text = _pp_text(photo.principal_point)
        elif trigger == "pgp-reset":
            photo = default_photo()
            corners = np.asarray(DEFAULT_CORNERS)
            focal_out, name_out = f"{MOTORCYCLE_FOCAL:g}", photo.name
            focal_text = focal_out
            pp_out = pp_text = _pp_text(photo.principal_point)
        elif trigger == "pgp-graph":
            corners = _dragged(relayout, corners)
        elif trigger == "pgp-corners":
            try:
                corners = parse_corners(corner_text)
            except InputError as exc:
                errors.append(str(exc))
        try:
            focal = _number(focal_text, "focal length", optional=True)
        except InputError as exc:
            errors.append(str(exc) + "; the photo's own calibration is used")
            focal = None
        try:
            pp = parse_principal_point(pp_text)
        except InputError as exc:
            errors.append(str(exc) + "; the photo's own principal point is used")
            pp = photo.principal_point
        try:
            sigma = _number(sigma_text, "sigma") or 1.0
        except InputError as exc:
            errors.append(str(exc) + "; sigma = 1 px is used")
            sigma = 1.0
        w, h = photo.size
        corners = np.clip(corners, -0.5, [w - 0.5, h - 0.5])
        an = analyse(
            photo,
            corners,
            mode=str(mode or "estimate"),
            sigma=sigma,
            focal_length=focal,
            principal_point=pp,
        )
        fig, table, src, msg = _views(photo, an)
        text = " ".join([*errors, msg]).strip()
        state = {
            "key": photo.key,
            "corners": corners.tolist(),
            "focal": focal,
            "pp": list(pp),
            "sigma": sigma,
            "mode": str(mode or "estimate"),
        }
        return (
            state,
            fig,
            table,
            src,
            text,
            "pg-message" + (" pg-visible" if text else ""),
            _corner_text(corners),
            focal_out,
            pp_out,
            name_out,
        )

    @app.callback(
        Output("pgp-download", "data"),
        Input("pgp-save-json", "n_clicks"),
        Input("pgp-save-png", "n_clicks"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )
    def _save(_json: Any, _png: Any, state: Any) -> Any:
        state = dict(state or {})
        photo = PHOTOS.get(str(state.get("key", ""))) or default_photo()
        an = analyse(
            photo,
            state.get("corners", DEFAULT_CORNERS),
            mode=str(state.get("mode", "estimate")),
            sigma=float(state.get("sigma", 1.0)),
            focal_length=state.get("focal"),
            principal_point=tuple(state["pp"]) if state.get("pp") else None,
        )
        if an.used is None:
            return no_update
        if ctx.triggered_id == "pgp-save-json":
            body = orjson.dumps(
                an.to_json(), option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY
            )
            return dcc.send_bytes(body, "photogeom-photo.json")
        if an.rectified is None:
            return no_update
        buf = io.BytesIO()
        Image.fromarray(an.rectified.image).save(buf, format="PNG")
        return dcc.send_bytes(buf.getvalue(), "photogeom-rectified.png")
