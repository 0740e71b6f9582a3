"""Sheet "resampling": a real image transformed and resampled three ways, side by side.

parameters -> affine transformation (rotation, scale, shear) -> output-driven resampling by
nearest neighbour, bilinear and bicubic interpolation -> Drawing.

The image is scikit-image's "cameraman" (``skimage.data.camera()``, 512 x 512, shipped with
the package). The first panel shows it rotated, scaled and sheared (bilinear) with the
outline of the zoomed crop; the three others show that crop magnified, resampled from the
input by each method, so the blocks of nearest neighbour, the blur of bilinear and the
sharper, slightly overshooting edges of cubic convolution are seen next to each other.
One :func:`photogeom.imaging.warp` resamples: its numpy reference for bicubic (Keys'
kernel, a = -0.5 by default, which OpenCV does not offer) and OpenCV for nearest and
bilinear when it is installed (``backend="auto"``; positions quantised to 1/32 pixel,
invisible here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.imaging import AffineTransform, PlaneTransform, warp
from photogeom.lab.drawing import Drawing, Panel, Polyline, Raster, Style, Table
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet

__all__ = ["OVERVIEW_SIZE", "SHEET", "crop_transform", "draw", "image", "overview_transform"]

AnyFloat = NDArray[np.floating]
#: Rows and columns of the overview picture (output pixels).
OVERVIEW_SIZE = 200
METHODS = ("nearest", "bilinear", "bicubic")

CAPTION = (
    "Output-driven resampling of a real image (scikit-image's cameraman, 512 x 512): for "
    "each new pixel the inverse transformation gives the position in the input image, and "
    "the grey value there is interpolated. Nearest neighbour copies the closest pixel "
    "(blocks and jagged edges, but original grey values); bilinear weights the four "
    "neighbours (smooth, slightly blurred); bicubic convolution weights sixteen (sharper, "
    "with a small overshoot at edges; its parameter a is -0.5 for Keys' kernel, OpenCV "
    "uses -0.75). Turn the image (angle), shear it, move the crop and change the zoom to "
    "compare the methods."
)


@cache
def image() -> FloatArray:
    """The cameraman, float64 grey values 0..255, shape (512, 512), read-only."""
    from skimage.data import camera

    img = camera().astype(np.float64)
    img.setflags(write=False)
    return img


@cache
def _image32() -> NDArray[np.float32]:
    """The cameraman in float32 (its grey values are whole numbers: exact), read-only:
    what OpenCV's resampling reads, so that a frame does not convert the image again for
    each of its OpenCV warps (the results are the same)."""
    img = image().astype(np.float32)
    img.setflags(write=False)
    return img


def _source(method: str, cubic_a: float) -> AnyFloat:
    """The image for a warp: float32 where OpenCV resamples (nearest, bilinear, bicubic
    with its a = -0.75), float64 for the numpy bicubic of other kernels."""
    return image() if method == "bicubic" and cubic_a != -0.75 else _image32()


def _linear(angle_deg: float, scale: float, shear: float) -> FloatArray:
    """Scale x rotation x shear, (c, r) -> (x, y), rows and columns running down / right."""
    a = math.radians(angle_deg)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    return np.asarray(scale * rot @ np.array([[1.0, shear], [0.0, 1.0]]), dtype=np.float64)


def _affine(m: FloatArray, centre_in: FloatArray, centre_out: FloatArray) -> AffineTransform:
    """x = m (c - centre_in) + centre_out as an AffineTransform."""
    t = centre_out - m @ centre_in
    return AffineTransform([t[0], m[0, 0], m[0, 1], 0.0, t[1], m[1, 0], m[1, 1], 0.0, 0.0, 0.0])


def overview_transform(params: Mapping[str, ParamValue]) -> AffineTransform:
    """The input image, turned and sheared about its centre, into the overview panel.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.resampling import overview_transform
    >>> overview_transform(get_sheet("resampling").resolve())(np.array([[0.0, 0.0]])).round(3)
    array([[10.719, 41.845]])
    """
    m = _linear(float(params["angle"]), 0.75 * OVERVIEW_SIZE / 512.0, float(params["shear"]))
    half = (OVERVIEW_SIZE - 1) / 2.0
    return _affine(m, np.array([255.5, 255.5]), np.array([half, half]))


def crop_transform(params: Mapping[str, ParamValue]) -> AffineTransform:
    """The same turn and shear, magnified ``zoom`` times about the crop centre.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.resampling import crop_transform
    >>> type(crop_transform(get_sheet("resampling").resolve())).__name__
    'AffineTransform'
    """
    m = _linear(float(params["angle"]), float(params["zoom"]), float(params["shear"]))
    half = (int(params["crop"]) - 1) / 2.0
    centre = np.array([float(params["crop_c"]), float(params["crop_r"])])
    return _affine(m, centre, np.array([half, half]))


def _raster(values: AnyFloat) -> NDArray[np.uint8]:
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)


def _image_panel(key: str, title: str, values: AnyFloat, extra: tuple[Polyline, ...] = ()) -> Panel:
    h, w = values.shape
    raster = Raster(_raster(values), (-0.5, w - 0.5, -(h - 0.5), 0.5), name=title)
    return Panel(
        key=key,
        title=title,
        kind="image",
        items=(raster, *extra),
        x_range=(-0.5, w - 0.5),
        y_range=(-(h - 0.5), 0.5),
        frame=False,
    )


def _crop_outline(over: PlaneTransform, crop: PlaneTransform, n: int) -> FloatArray:
    """The crop's border in overview coordinates (panel y = -row)."""
    e = n - 0.5
    corners = np.array([[-0.5, -0.5], [e, -0.5], [e, e], [-0.5, e], [-0.5, -0.5]])
    xy = over(crop.inverse(corners))
    return xy * np.array([1.0, -1.0])


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The overview with the crop outline and the crop resampled by each method.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.resampling import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'nearest', 'bilinear', 'bicubic', 'readout']
    """
    over = overview_transform(params)
    crop = crop_transform(params)
    n = int(params["crop"])
    a = float(params["cubic_a"])
    overview = warp(
        _source("bilinear", a), over, (OVERVIEW_SIZE, OVERVIEW_SIZE), method="bilinear", cval=255.0
    )
    outline = Polyline(_crop_outline(over, crop, n), Style(color="#d62728", width=2.0), "crop")
    panels = [_image_panel("overview", "Transformed (bilinear)", overview, (outline,))]
    crops = {}
    for method in METHODS:
        values = warp(_source(method, a), crop, (n, n), method=method, cval=255.0, cubic_a=a)
        crops[method] = values
        label = f"bicubic, a = {a:g}" if method == "bicubic" else method
        panels.append(_image_panel(method, f"Crop x{float(params['zoom']):g}: {label}", values))
    rows = (
        ("angle, shear", f"{float(params['angle']):g} deg, {float(params['shear']):g}"),
        ("crop centre (c, r)", f"{float(params['crop_c']):g}, {float(params['crop_r']):g} px"),
        (
            "RMS bilin. - nearest",
            f"{np.sqrt(np.mean((crops['bilinear'] - crops['nearest']) ** 2)):.2f} grey",
        ),
        (
            "RMS bicubic - bilin.",
            f"{np.sqrt(np.mean((crops['bicubic'] - crops['bilinear']) ** 2)):.2f} grey",
        ),
        ("bicubic range", f"{crops['bicubic'].min():.1f} .. {crops['bicubic'].max():.1f}"),
    )
    table = Table(columns=("", "value"), rows=rows, title="Resampling")
    panels.append(
        Panel(key="readout", title="Read-out", kind="readout", items=(table,), frame=False)
    )
    return Drawing(
        title="Resampling: nearest, bilinear, bicubic", panels=tuple(panels), caption=CAPTION
    )


SHEET = Sheet(
    name="resampling",
    title="Resampling",
    summary="A real image resampled by nearest neighbour, bilinear and bicubic interpolation.",
    parameters=(
        Parameter(
            "angle", "rotation", 12.0, "deg", -180.0, 180.0, 1.0, group="transformation", wrap=True
        ),
        Parameter("shear", "shear", 0.0, "", -1.0, 1.0, 0.02, group="transformation"),
        Parameter("zoom", "crop magnification", 4.0, "x", 1.0, 20.0, 0.5, group="crop"),
        Parameter("crop_c", "crop centre: column", 284.0, "px", 0.0, 511.0, 2.0, group="crop"),
        Parameter("crop_r", "crop centre: row", 356.0, "px", 0.0, 511.0, 2.0, group="crop"),
        Parameter("crop", "crop size", 96, "output px", 16, 128, 8, kind="int", group="crop"),
        Parameter(
            "cubic_a",
            "bicubic parameter a",
            -0.5,
            "",
            -1.0,
            0.0,
            0.05,
            group="interpolation",
            help="Cubic convolution kernel: -0.5 Keys (Catmull-Rom), -0.75 OpenCV.",
        ),
    ),
    draw_function=draw,
    order=72,
)
