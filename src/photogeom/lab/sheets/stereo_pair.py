"""Sheet "stereo_pair": the real Middlebury 2014 "Motorcycle" pair, its anaglyph, and the
scene restituted from the ground-truth disparity by the strict intersection (Grabmaier (ITC),
eq. (4)), with a rotation error of the right camera that shows the y-parallax it causes.

Data: ``skimage.data.stereo_motorcycle()`` (Scharstein et al., GCPR 2014), rectified and
down-sampled by 4; its docstring gives the calibration, valid for these images:

    focal length 994.978 px, principal point (311.193, 254.877) px (left image),
    principal point offset dx = 31.086 px (doffs: the right principal point lies at
    u = 311.193 + 31.086), baseline 193.001 mm.

Geometry (docs/stereo.md): object space with Z up, the cameras look along +Y (the zero
view direction of Grabmaier's perspective view, eq. (1)), the base runs along +X. Photo
coordinates are pixels:
``x = u - u_0``, ``y = -(v - v_0)`` with each camera's principal point. A left pixel
(u, v) with disparity d has its partner at (u - d, v), so ``x_1 - x_2 = d + dx`` and the
depth is ``Y = f B / (d + dx)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera, pixel_to_photo
from photogeom.core.intersection import intersect_cameras
from photogeom.core.rotation import matrix_from_opk
from photogeom.core.validation import as_array
from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing, Panel, Raster, Style, Table
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import LayerSpec, overview_panel, view_camera, view_parameters

__all__ = [
    "BASELINE",
    "DOFFS",
    "FOCAL",
    "PRINCIPAL_POINT",
    "SHEET",
    "StereoData",
    "anaglyph",
    "draw",
    "load",
    "pair_cameras",
    "restitute",
]

#: Calibration of the down-sampled pair (docstring of skimage.data.stereo_motorcycle).
FOCAL = 994.978  # px
PRINCIPAL_POINT = (311.193, 254.877)  # px, left image
DOFFS = 31.086  # px
BASELINE = 0.193001  # m
#: Cameras looking along +Y with image x along +X and image y along +Z (Z up).
LOOK_ALONG_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
RASTER_STEP = 2  # image panels show every second pixel
POINT_SIZE = 5.0  # px, markers of the restituted points


@dataclass(frozen=True, eq=False)
class StereoData:
    """The pair, read-only: images (H, W, 3) uint8, disparity (H, W) px (NaN = unknown).

    Examples
    --------
    >>> from photogeom.lab.sheets.stereo_pair import load
    >>> data = load()
    >>> data.left.shape, data.disparity.shape
    ((500, 741, 3), (500, 741))
    """

    left: NDArray[np.uint8]
    right: NDArray[np.uint8]
    disparity: FloatArray


_Array = TypeVar("_Array", bound=NDArray[Any])


def _frozen(a: _Array) -> _Array:
    """A read-only C-contiguous copy of ``a`` (``a`` itself when it already is one)."""
    out = np.ascontiguousarray(a)
    out.flags.writeable = False
    return cast(_Array, out)


@cache
def load() -> StereoData:
    """The Middlebury Motorcycle pair from scikit-image, loaded once per process.

    The ground truth marks unknown disparities as inf; they are returned as NaN.
    """
    from skimage.data import stereo_motorcycle  # lazy: the core stays free of skimage

    left, right, disp = stereo_motorcycle()
    d = np.asarray(disp, dtype=np.float64)
    d = np.where(np.isfinite(d), d, np.nan)
    return StereoData(
        left=_frozen(np.asarray(left, dtype=np.uint8)),
        right=_frozen(np.asarray(right, dtype=np.uint8)),
        disparity=_frozen(d),
    )


def anaglyph(left: NDArray[np.uint8], right: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Red-cyan anaglyph (H, W, 3) uint8: red from the left image, green and blue from the
    right (red lens on the left eye).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets.stereo_pair import anaglyph
    >>> left = np.full((2, 2, 3), 200, dtype=np.uint8)
    >>> right = np.full((2, 2, 3), 50, dtype=np.uint8)
    >>> anaglyph(left, right)[0, 0]  # red from the left image, green and blue from the right
    array([200,  50,  50], dtype=uint8)
    """
    a, b = np.asarray(left), np.asarray(right)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape != b.shape:
        raise InputError(
            f"left, right: expected two RGB images of one shape (H, W, 3), got {a.shape} and "
            f"{b.shape}"
        )
    out = np.array(b, dtype=np.uint8, copy=True)
    out[..., 0] = a[..., 0]
    return out


def pair_cameras(
    rotation_error: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[FrameCamera, FrameCamera]:
    """(left, right) restitution cameras, photo units pixels, object units metres.

    ``rotation_error`` = (omega, phi, kappa) in radians, applied to the right camera in
    its own frame: ``R_2 = R_look @ R(omega, phi, kappa)``.

    Examples
    --------
    >>> from photogeom.lab.sheets.stereo_pair import pair_cameras
    >>> left, right = pair_cameras()
    >>> (right.projection_centre - left.projection_centre).round(4)  # the base B along +X, m
    array([0.193, 0.   , 0.   ])
    """
    left = FrameCamera(FOCAL, [0.0, 0.0, 0.0], LOOK_ALONG_Y)
    right = FrameCamera(
        FOCAL, [BASELINE, 0.0, 0.0], LOOK_ALONG_Y @ matrix_from_opk(np.array(rotation_error))
    )
    return left, right


@dataclass(frozen=True)
class Restitution:
    """Subsampled homologous points and their strict intersection (arrays of length N)."""

    pixels: FloatArray  # (N, 2) left pixel (u, v)
    disparity: FloatArray  # (N,)
    photo_left: FloatArray  # (N, 2)
    photo_right: FloatArray  # (N, 2)
    points: FloatArray  # (N, 3) midpoints, metres
    parallax: FloatArray  # (N, 3) perpendicular from the left to the right ray, metres
    y_parallax: FloatArray  # (N,) px, in the nominal right image (see restitute)
    ok: NDArray[np.bool_]  # (N,)
    colors: NDArray[np.uint8]  # (N, 3) left image colour


def restitute(step: int, rotation_error: tuple[float, float, float]) -> Restitution:
    """Every ``step``-th pixel with known disparity, intersected with the right camera
    turned by ``rotation_error`` (radians); computed once per (step, error) while it is
    among the last :data:`RESTITUTION_CACHE` asked (the view moves without it), its
    arrays read-only.

    The y-parallax (px) is the y difference of the two foot points of the common
    perpendicular imaged by the nominal (rectified, error-free) right camera: the row
    offset a viewer of the rectified pair would see between the two rays.

    Examples
    --------
    >>> from photogeom.lab.sheets.stereo_pair import restitute
    >>> rec = restitute(40, (0.0, 0.0, 0.0))  # every 40th pixel, no rotation error
    >>> rec.points.shape, int(rec.ok.sum())
    ((226, 3), 226)
    """
    if not (isinstance(step, int | np.integer) and step >= 1):
        raise InputError(f"step: expected a positive integer (every n-th pixel), got {step!r}")
    error = as_array(rotation_error, "rotation_error", (3,))
    if error.shape != (3,):
        raise InputError(f"rotation_error: expected shape (3,), got {error.shape}")
    return _restitute(int(step), (float(error[0]), float(error[1]), float(error[2])))


#: Restitutions kept: the one the view looks at and the one before (while the view
#: moves, one is enough; any other parameter makes every frame new). At the smallest step
#: (2) one holds about 90,000 points, 13 MB with its coloured copy.
RESTITUTION_CACHE = 2


@lru_cache(maxsize=RESTITUTION_CACHE)
def _restitute(step: int, rotation_error: tuple[float, float, float]) -> Restitution:
    data = load()
    H, W = data.disparity.shape
    v, u = np.mgrid[0:H:step, 0:W:step]
    d = data.disparity[v, u]
    known = np.isfinite(d)
    u, v, d = u[known].astype(np.float64), v[known].astype(np.float64), d[known]
    pix = np.column_stack([u, v])
    uv0 = np.array(PRINCIPAL_POINT)
    photo1 = pixel_to_photo(pix, uv0)
    photo2 = pixel_to_photo(np.column_stack([u - d, v]), uv0 + np.array([DOFFS, 0.0]))
    left, right = pair_cameras(rotation_error)
    res = intersect_cameras(left, photo1, right, photo2, method="strict")  # eq. (4)
    nominal = pair_cameras()[1]
    feet = np.stack([res.points - 0.5 * res.parallax, res.points + 0.5 * res.parallax])
    y_feet = nominal.project(feet)[..., 1]  # collinearity, (2, N)
    return Restitution(
        pixels=_frozen(pix),
        disparity=_frozen(d),
        photo_left=_frozen(photo1),
        photo_right=_frozen(photo2),
        points=_frozen(res.points),
        parallax=_frozen(res.parallax),
        y_parallax=_frozen(y_feet[1] - y_feet[0]),
        ok=_frozen(res.ok),
        colors=_frozen(data.left[v.astype(np.intp), u.astype(np.intp)]),
    )


# --- drawing ----------------------------------------------------------------------------
@cache
def _rasters() -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]:
    """Left, right and anaglyph images at every RASTER_STEP-th pixel, built once."""
    data = load()
    s = RASTER_STEP
    out = (data.left[::s, ::s], data.right[::s, ::s], anaglyph(data.left, data.right)[::s, ::s])
    return tuple(_frozen(a) for a in out)  # type: ignore[return-value]


PARAMETERS = (
    Parameter(
        "step",
        "point cloud: every n-th pixel",
        14.0,
        "px",
        2.0,
        40.0,
        1.0,
        kind="int",
        group="reconstruction",
        help="Subsampling of the disparity map for speed.",
    ),
    Parameter(
        "color_by",
        "colour the points by",
        "depth",
        kind="choice",
        choices=("image", "depth"),
        group="reconstruction",
    ),
    *(
        Parameter(
            f"{angle}_error",
            f"right camera: {angle} error",
            0.0,
            "deg",
            -10.0,
            10.0,
            0.05,
            group="right camera error",
            help=help_text,
        )
        for angle, help_text in (
            ("omega", "Rotation of the right camera about its x axis used in the restitution."),
            ("phi", ""),
            ("kappa", ""),
        )
    ),
    Parameter(
        "exaggeration",
        "parallax exaggeration",
        2.0,
        "x",
        0.0,
        1000.0,
        5.0,
        group="right camera error",
        help="The common perpendiculars (parallax vectors) are drawn this many times longer.",
    ),
    # from the front, a little to the right and above: the motorcycle stands out of the wall
    *view_parameters(view_kappa=15.0, view_omega=-15.0, view_distance=2.0, view_size=150.0),
)

#: The reconstruction's centre and size (metres) for the view camera, fixed so that the
#: view does not jump when the rotation error changes.
CENTRE = (0.1, 2.9, 0.0)
SIZE = 2.6


def _depth_colour(t: FloatArray) -> NDArray[np.uint8]:
    """A blue -> green -> yellow ramp for t in [0, 1] (near = yellow), shape (N, 3)."""
    stops = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]])
    x = np.clip(t, 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(x.astype(np.intp), len(stops) - 2)
    f = (x - i)[:, None]
    return (stops[i] * (1 - f) + stops[i + 1] * f).astype(np.uint8)


def _marker_layers(
    points: FloatArray,
    colors: NDArray[np.uint8],
    depth: FloatArray,
    size: float,
    *,
    levels: int = 6,
    slabs: int = 6,
) -> list[LayerSpec]:
    """Marker layers, far to near: the points cut into ``slabs`` depth slabs of equal count
    (by the view camera's ``depth``), each slab one layer per colour of a palette of
    ``levels`` per channel. Neighbouring marker layers become one trace with a colour
    array in the lab (:mod:`photogeom.lab.render.plotly`), and the slabs give a painter's
    order: the near motorcycle is drawn over the wall behind it."""
    n = len(points)
    if n == 0:
        return []
    q = (colors.astype(np.intp) * levels) // 256  # 0 .. levels - 1 per channel
    code = (q[:, 0] * levels + q[:, 1]) * levels + q[:, 2]
    far_first = np.empty(n, dtype=np.intp)
    far_first[np.argsort(-depth, kind="stable")] = np.arange(n)
    key = (far_first * slabs // n) * levels**3 + code
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    starts = np.flatnonzero(np.r_[True, key_sorted[1:] != key_sorted[:-1]])
    ends = np.r_[starts[1:], n]
    layers: list[LayerSpec] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        c = int(key_sorted[s]) % levels**3
        rgb = [
            v * 256 // levels + 128 // levels  # bin centre; exact for levels = 256
            for v in (c // levels**2, (c // levels) % levels, c % levels)
        ]
        style = Style(
            color="#{:02x}{:02x}{:02x}".format(*rgb), marker="circle", width=0.0, size=size
        )
        layers.append((points[order[s:e]], style, "restituted points"))
    return layers


CAPTION = (
    "The Middlebury 2014 Motorcycle pair (scikit-image), rectified: corresponding points "
    "lie on the same image row, so there is no y-parallax. Each pixel with ground-truth "
    "disparity d is restituted by the strict intersection of its two rays (Grabmaier (ITC), "
    "eq. (4)); its depth Y equals f B / (d + dx). The anaglyph puts the left image into the red "
    "channel and the right into green and blue: view it with red-cyan glasses. Turn the "
    "right camera with the error parameters: the rays no longer meet, the y-parallaxes "
    "(the row offset between the two rays in the rectified right image, px) and the "
    "common perpendiculars (red, exaggerated) appear, and the point cloud deforms. The "
    "points are coloured by depth (yellow = near) or by the left image, and painted far "
    "to near."
)


def _image_panel(key: str, title: str, img: NDArray[np.uint8]) -> Panel:
    """One of the pair's images (or the anaglyph, either subsampled) over the full image
    in pixels, v down."""
    H, W = load().disparity.shape
    return Panel(
        key=key,
        title=title,
        kind="image",
        items=(Raster(img, (0.0, float(W), -float(H), 0.0)),),
        x_label="u [px]",
        y_label="-v [px]",
        x_range=(0.0, float(W)),
        y_range=(-float(H), 0.0),
    )


@lru_cache(maxsize=RESTITUTION_CACHE)
def _coloured_points(
    step: int, rot: tuple[float, float, float], color_by: str
) -> tuple[FloatArray, NDArray[np.uint8], int]:
    """The restituted points (N, 3), their colours (N, 3) and the palette's levels per
    channel, by depth or by the left image; kept while the view moves."""
    rec = restitute(step, rot)
    pts = rec.points[rec.ok]
    if color_by == "depth":
        depth = pts[:, 1]
        lo, hi = np.percentile(depth, [2, 98]) if len(depth) else (0.0, 1.0)
        # 16 colours along the ramp, each exact in the palette below (levels = 256)
        t = (np.floor(np.clip(1.0 - (depth - lo) / max(hi - lo, 1e-9), 0, 1) * 15.999) + 0.5) / 16
        colors, levels = _depth_colour(t), 256
    else:
        colors, levels = rec.colors[rec.ok], 6
    return _frozen(pts), _frozen(colors), levels


def _overview(
    params: Mapping[str, ParamValue], rec: Restitution, rot: tuple[float, float, float]
) -> Panel:
    """The restituted points, coloured by depth or by the left image, the exaggerated
    parallax vectors and the base."""
    pts, colors, levels = _coloured_points(int(params["step"]), rot, str(params["color_by"]))
    view = view_camera(params, centre=CENTRE, size=SIZE)
    layers = _marker_layers(pts, colors, view.depth(pts), POINT_SIZE, levels=levels)
    k = float(params["exaggeration"])
    has_error = any(e != 0.0 for e in rot)
    if has_error and k > 0.0:
        sub = np.flatnonzero(rec.ok)[::23]
        P = rec.points[sub]
        half = 0.5 * k * rec.parallax[sub]
        gap = np.full_like(P, np.nan)
        segs = np.stack([P - half, P + half, gap], axis=1).reshape(-1, 3)
        layers.append((segs, Style(color="#d62728", width=1.0), "parallax vectors"))
    base = np.array([[0.0, 0.0, 0.0], [BASELINE, 0.0, 0.0]])  # of pair_cameras(rot), any rot
    layers.append((base, Style(color="#222222", width=2.5), "base"))
    return overview_panel(
        params,
        layers,
        centre=CENTRE,
        size=SIZE,
        title="Restituted scene (strict intersection, eq. 4)",
    )


@lru_cache(maxsize=RESTITUTION_CACHE)
def _readout(step: int, rot: tuple[float, float, float]) -> Panel:
    """The calibration and the restitution's depth range and parallaxes (kept while the
    view moves)."""
    rec = restitute(step, rot)
    pts = rec.points[rec.ok]
    py = rec.y_parallax[rec.ok]
    gap_max = float(np.linalg.norm(rec.parallax[rec.ok], axis=1).max(initial=0.0))
    depth = pts[:, 1]  # metres along the camera axes (+Y), from the intersection
    rows = (
        ("f", f"{FOCAL:.3f} px"),
        ("u0", f"{PRINCIPAL_POINT[0]:.3f} px"),
        ("v0", f"{PRINCIPAL_POINT[1]:.3f} px"),
        ("dx (doffs)", f"{DOFFS:.3f} px"),
        ("baseline B", f"{1000 * BASELINE:.3f} mm"),
        ("points", f"{int(rec.ok.sum()):,} of {len(rec.ok):,}"),
        ("depth Y", f"{depth.min():.2f} to {depth.max():.2f} m" if len(depth) else "—"),
        ("y-parallax rms", f"{np.sqrt(np.mean(py**2)) if len(py) else 0.0:.3f} px"),
        ("y-parallax max", f"{np.abs(py).max(initial=0.0):.3f} px"),
        ("ray gap max", f"{1000 * gap_max:.1f} mm"),
    )
    return Panel(
        key="readout",
        title="Calibration and restitution",
        kind="readout",
        items=(Table(("quantity", "value"), rows, "Motorcycle pair"),),
    )


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Draw the sheet: the pair, its anaglyph, the restituted point cloud and a read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.stereo_pair import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['left', 'right', 'anaglyph', 'overview', 'readout']
    """
    err = tuple(math.radians(float(params[k])) for k in ("omega_error", "phi_error", "kappa_error"))
    rot = (err[0], err[1], err[2])
    rec = restitute(int(params["step"]), rot)
    left_img, right_img, anaglyph_img = _rasters()
    behind = int((~rec.ok).sum())
    caption = CAPTION
    if behind:
        caption += f" {behind} points are flagged (parallel rays or behind a camera), not drawn."
    return Drawing(
        title="Real stereo pair: Middlebury Motorcycle",
        panels=(
            _image_panel("left", "Left image", left_img),
            _image_panel("right", "Right image", right_img),
            _image_panel("anaglyph", "Anaglyph (red = left, cyan = right)", anaglyph_img),
            _overview(params, rec, rot),
            _readout(int(params["step"]), rot),
        ),
        caption=caption,
    )


SHEET = Sheet(
    name="stereo_pair",
    title="Real stereo pair",
    summary="The Middlebury Motorcycle pair, its anaglyph and the scene restituted from the "
    "ground-truth disparity, with a rotation error of the right camera.",
    parameters=PARAMETERS,
    draw_function=draw,
    order=60,
)
