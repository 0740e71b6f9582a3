"""Sheet "grid_transform": transformations of square grid patterns (Grabmaier (ITC), sheet
"Transformations of square grid patterns", eq. (5)).

parameters -> transformation (a0 ... a9) -> the output pixel grid and, as circles, the input
pixel centres mapped into the output geometry -> Drawing; beside it, the same kind of
transformation estimated from noisy control points, with its residuals.

The transformation maps input (c, r) — column and row of the existing image — to output
(x, y), the geometry of the image to be created:

    x = a0 + a1 c + a2 r + a3 c r        (Grabmaier, eq. (5); divided by 1 + a8 c + a9 r
    y = a4 + a5 c + a6 r + a7 c r         for the projective transformation)

Affine uses a3 = a7 = 0; conformal also a6 = a1 and a5 = -a2 (the coupling Grabmaier
proposes); projective uses a8, a9 instead of a3, a7. Parameters a type does not use are
kept but ignored (the read-out says which). Output-driven resampling reads, for every pixel
of the output grid, the input image at the inverse-mapped position; the circles show where
the existing pixel centres fall in that grid, so shift, scale, shear and the bilinear
"bending" are seen directly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.imaging import TRANSFORMS, PlaneTransform, transform_class
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline, Style, Table
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet

__all__ = ["SHEET", "draw", "mapped", "output_window", "transform_from_params"]

KINDS = tuple(TRANSFORMS)
#: Never draw more output grid lines than this per axis (a wild projective setting).
MAX_GRID = 80
#: The output window moves by this many pixels at a time (:func:`output_window`).
WINDOW_STEP = 4
#: Output pixels, at least, between the drawn centres and border and the window's edge.
WINDOW_PAD = 1.0
USED = {name: cls.free for name, cls in TRANSFORMS.items()}

CAPTION = (
    "Output-driven resampling (Grabmaier (ITC), sheet 'Transformations of square grid "
    "patterns', eq. (5)): the "
    "square grid shows the pixels of the image to be created, the circles the centres of "
    "the existing pixels transformed into that geometry by x = a0 + a1 c + a2 r + a3 c r, "
    "y = a4 + a5 c + a6 r + a7 c r (eq. 5); the large red dot is input pixel (0, 0), the "
    "dashed line the input image's border. Each new pixel takes its value from the input "
    "at the inverse-mapped position (nearest, bilinear or bicubic: see the 'resampling' "
    "sheet). Select a0 ... a7 and hold Q to watch shift (a0, a4), scale and rotation (a1, "
    "a2, a5, a6) and the bilinear bending (a3, a7). Affine sets a3 = a7 = 0; conformal "
    "couples a6 = a1 and a5 = -a2; projective adds a8, a9 (the denominator 1 + a8 c + a9 r). "
    "Right: the chosen model estimated by least squares from noisy control points, residuals "
    "magnified."
)


def transform_from_params(params: Mapping[str, ParamValue], kind: str) -> PlaneTransform:
    """The transformation of type ``kind`` from the sheet's a0 ... a9 (unused ones zeroed,
    conformal's a5 and a6 taken from a2 and a1).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.grid_transform import transform_from_params
    >>> type(transform_from_params(get_sheet("grid_transform").resolve(), "affine")).__name__
    'AffineTransform'
    """
    cls = transform_class(kind)
    a = np.array([float(params[f"a{i}"]) for i in range(10)])
    a[[i for i in range(10) if i not in cls.free]] = 0.0
    if kind == "conformal":
        a[5], a[6] = -a[2], a[1]
    return cls(a)


@lru_cache(maxsize=16)
def _control_sources(n_points: int, size: int) -> tuple[FloatArray, FloatArray]:
    """Control points (a fixed rng) in the input grid and unit noise (so motion stays smooth)."""
    rng = np.random.default_rng(5)
    src = rng.uniform(-0.5, size - 0.5, (n_points, 2))
    noise = rng.standard_normal((n_points, 2))
    src.setflags(write=False)
    noise.setflags(write=False)
    return src, noise


def _grid_lines(x0: int, x1: int, y0: int, y1: int) -> FloatArray:
    """Pixel boundaries of output pixels x0..x1, y0..y1 (centres at integers) as one
    unbroken polyline: the rows' boundaries back and forth, each joined to the next along
    the window's left or right edge, then the columns' likewise along its top or bottom
    (edges that are boundaries too). The same lines as one per boundary, but one SVG path
    for the browser to draw instead of one per line.

    Examples
    --------
    >>> from photogeom.lab.sheets.grid_transform import _grid_lines
    >>> _grid_lines(0, 0, 0, 0).tolist()  # one pixel: its four edges (two of them twice)
    [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5], [0.5, 0.5]]
    """
    xs = np.arange(x0, x1 + 2) - 0.5
    ys = np.arange(y0, y1 + 2) - 0.5
    rows = np.empty((ys.size, 2, 2))
    rows[:, :, 1] = ys[:, None]
    rows[:, :, 0] = [xs[0], xs[-1]]
    rows[1::2] = rows[1::2, ::-1]  # back and forth
    # the columns from the corner where the rows end, along the top and bottom edges
    order = xs if rows[-1, -1, 0] == xs[0] else xs[::-1]
    cols = np.empty((xs.size, 2, 2))
    cols[:, :, 0] = order[:, None]
    cols[:, :, 1] = [ys[-1], ys[0]]
    cols[1::2] = cols[1::2, ::-1]
    return np.concatenate([rows.reshape(-1, 2), cols.reshape(-1, 2)[1:]])


def _outline(t: PlaneTransform, size: int) -> FloatArray:
    """The input image's border (pixel edges) mapped to the output, 40 points a side."""
    s = np.linspace(-0.5, size - 0.5, 41)
    lo, hi = np.full_like(s, -0.5), np.full_like(s, size - 0.5)
    ring = np.concatenate(
        [
            np.stack([s, lo], -1),
            np.stack([hi, s], -1),
            np.stack([s[::-1], hi], -1),
            np.stack([lo, s[::-1]], -1),
        ]
    )
    return mapped(t, ring)


def mapped(t: PlaneTransform, points: ArrayLike) -> FloatArray:
    """``t(points)``, with NaN for input points on or beyond the line that a projective
    transformation sends to infinity (1 + a8 c + a9 r <= 0: the "horizon").

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.grid_transform import mapped, transform_from_params
    >>> t = transform_from_params(get_sheet("grid_transform").resolve(), "affine")
    >>> mapped(t, [[0.0, 0.0], [1.0, 1.0]]).round(3)
    array([[0.6 , 0.9 ],
           [1.74, 1.67]])
    """
    points = as_array(points, "points", (None, 2))
    if points.ndim != 2:
        raise InputError(f"points: expected shape (N, 2), got {points.shape}")
    a = t.coefficients
    w = 1.0 + a[8] * points[:, 0] + a[9] * points[:, 1]
    ok = w > 1e-9
    out = np.full(points.shape, np.nan)
    out[ok] = t(points[ok])
    return out


def output_window(lo: float, hi: float, step: int = WINDOW_STEP) -> tuple[int, int]:
    """The first and last output pixel of the window drawn about the extent ``lo..hi``
    (in output pixels): ``step`` times a whole number of pixels wide, ``step`` more than
    the extent and :data:`WINDOW_PAD` on both sides need, centred on the extent to the
    nearest multiple of ``step`` pixels, so at least ``WINDOW_PAD`` to spare on both sides.

    A function of the extent alone (the server is stateless) that moves by ``step``
    pixels at a time: while a0 (step 0.1 px) is held, once in ``step / 0.1`` frames, the
    width kept, so that the lab's browser code shifts the axes without drawing the
    figure again (assets/lab.js, ``rangesDirect``) and draws the frames between
    directly; a scale changes the width by ``step`` pixels at a time.

    Examples
    --------
    >>> from photogeom.lab.sheets.grid_transform import output_window
    >>> output_window(-0.2, 8.9), output_window(0.6, 9.7)  # shifted 0.8 px: kept
    ((-4, 11), (-4, 11))
    >>> output_window(1.6, 10.7)  # 1.8 px: the window moved by 4 pixels
    (0, 15)
    """
    count = step * math.ceil(round(hi - lo + 2 * WINDOW_PAD, 9) / step) + step
    first = step * round((0.5 * (lo + hi) - 0.5 * (count - 1)) / step)
    return first, first + count - 1


def _transform_panel(t: PlaneTransform, size: int) -> Panel:
    c, r = np.meshgrid(np.arange(size, dtype=float), np.arange(size, dtype=float))
    centres = mapped(t, np.stack([c.ravel(), r.ravel()], -1))
    outline = _outline(t, size)
    # the window follows the transformed image (a shift of it shifts the window)
    both = np.concatenate([centres, outline])
    both = both[np.isfinite(both).all(axis=1)]
    low, high = both.min(axis=0), both.max(axis=0)
    windows = [output_window(float(low[k]), float(high[k])) for k in (0, 1)]
    lo = np.array([w[0] for w in windows])
    hi = np.array([w[1] for w in windows])
    # A wild projective setting: keep a window of MAX_GRID pixels about the image centre.
    middle = mapped(t, np.array([[(size - 1) / 2.0, (size - 1) / 2.0]]))[0]
    mid = np.rint(middle).astype(int) if np.isfinite(middle).all() else (lo + hi) // 2
    wide = hi - lo + 1 > MAX_GRID
    start = WINDOW_STEP * ((mid - MAX_GRID // 2) // WINDOW_STEP)
    lo = np.where(wide, start, lo)
    hi = np.where(wide, start + MAX_GRID - 1, hi)
    # the output pixels fill the window, so their number stays while the window does
    grid = _grid_lines(int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
    items = (
        Polyline(grid, Style(color="#9aa7b5", width=0.8), "output pixels"),
        Polyline(outline, Style(color="#d62728", width=1.2, dash="dash"), "input image border"),
        Points(
            centres,
            Style(color="#1f4e79", marker="circle", width=0.0, size=6),
            "input pixel centres",
        ),
        Points(
            mapped(t, np.zeros((1, 2))),
            Style(color="#d62728", marker="circle", width=0.0, size=9),
            "input pixel (0, 0)",
        ),
    )
    return Panel(
        key="grid",
        title=f"{t.name.capitalize()}: output pixels, input centres (o)",
        kind="map",
        items=items,
        x_label="x [output pixels]",
        y_label="y [output px], down",
        x_range=(lo[0] - 0.5, hi[0] + 0.5),  # the window's outer pixel boundaries
        y_range=(hi[1] + 0.5, lo[1] - 0.5),  # reversed: rows run downwards
    )


def _estimate_panel(
    t: PlaneTransform,
    fit_kind: str,
    n_points: int,
    sigma: float,
    magnify: float,
    size: int,
    ranges: tuple[tuple[float, float], tuple[float, float]],
) -> tuple[Panel, PlaneTransform | None, FloatArray | None, str]:
    src, noise = _control_sources(n_points, size)
    dst = mapped(t, src) + sigma * noise
    seen = np.isfinite(dst).all(axis=1)  # control points beyond the horizon are lost
    src, dst = src[seen], dst[seen]
    items: list[Polyline | Points | Label] = [
        Points(
            dst,
            Style(color="#222222", marker="cross", width=0.0, size=8),
            "measured control points",
        ),
    ]
    fit: PlaneTransform | None = None
    res: FloatArray | None = None
    try:
        fit = transform_class(fit_kind).estimate(src, dst)
    except DegenerateConfigurationError as exc:
        message = str(exc)
    if fit is not None:
        fitted = fit(src)
        res = dst - fitted
        tips = fitted + magnify * res
        seg = np.stack([fitted, tips, np.full_like(fitted, np.nan)], 1).reshape(-1, 2)
        items += [
            Polyline(_outline(fit, size), Style(color="#2ca02c", width=1.0), "estimated border"),
            Polyline(seg, Style(color="#d62728", width=1.5), f"residuals x {magnify:g}"),
        ]
        rms = float(np.sqrt(np.mean(np.sum(res * res, axis=1))))
        message = f"RMS residual {rms:.3f} px"
    (x0, x1), (y_bottom, y_top) = ranges
    corner = (x0 + 0.04 * (x1 - x0), y_top + 0.06 * (y_bottom - y_top))
    items.append(Label(corner, message))
    panel = Panel(
        key="estimate",
        title=f"{fit_kind.capitalize()} fit, {len(src)} control points",
        kind="map",
        items=tuple(items),
        x_label="x [output pixels]",
        y_label="y [output px], down",
        x_range=ranges[0],
        y_range=ranges[1],
    )
    return panel, fit, res, message


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The output grid with the transformed input pixel centres, and the estimation.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.grid_transform import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['grid', 'estimate', 'readout']
    """
    kind = str(params["transform"])
    size = int(params["grid"])
    t = transform_from_params(params, kind)
    grid_panel = _transform_panel(t, size)
    fit_kind = kind if params["fit"] == "same" else str(params["fit"])
    est_panel, fit, res, message = _estimate_panel(
        t,
        fit_kind,
        int(params["points"]),
        float(params["sigma"]),
        float(params["magnify"]),
        size,
        (grid_panel.x_range or (0.0, 1.0), grid_panel.y_range or (1.0, 0.0)),
    )
    rows = []
    for i in range(10):
        value = f"{t.coefficients[i]:.5g}"
        if kind == "conformal" and i in (5, 6):
            value = "= -a2" if i == 5 else "= a1"
        elif i not in USED[kind]:
            value = "unused"
        est = f"{fit.coefficients[i]:.5g}" if fit is not None else "-"
        rows.append((f"a{i}", value, est))
    rows.append(("fit", fit_kind, message.replace("RMS residual ", "RMS ")))
    if res is not None:
        rows.append(("max res.", "", f"{np.hypot(*res.T).max():.3f} px"))
    table = Table(columns=("", "set", "estimated"), rows=tuple(rows), title="Parameters")
    readout = Panel(key="readout", title="Parameters", kind="readout", items=(table,), frame=False)
    return Drawing(
        title="Transformations of square grid patterns",
        panels=(grid_panel, est_panel, readout),
        caption=CAPTION,
    )


_A_DEFAULTS = (0.6, 0.92, 0.22, 0.012, 0.9, -0.18, 0.95, 0.009, 0.0, 0.0)
_A_STEPS = (0.1, 0.01, 0.01, 0.001, 0.1, 0.01, 0.01, 0.001, 0.001, 0.001)
_A_HELP = {
    0: "x shift",
    1: "x scale along c (conformal: scale x cos(rotation))",
    2: "x from r: shear or rotation (conformal: a5 = -a2)",
    3: "bilinear c r term of x",
    4: "y shift",
    5: "y from c: shear or rotation (conformal: -a2)",
    6: "y scale along r (conformal: = a1)",
    7: "bilinear c r term of y",
    8: "projective: denominator 1 + a8 c + a9 r",
    9: "projective: denominator 1 + a8 c + a9 r",
}

SHEET = Sheet(
    name="grid_transform",
    title="Grid transformations",
    summary="Output pixel grid and transformed input pixel centres; a0..a7 of Grabmaier (ITC), "
    "eq. (5).",
    parameters=(
        Parameter(
            "transform",
            "transformation",
            "bilinear",
            kind="choice",
            choices=KINDS,
            group="transformation",
        ),
        *(
            Parameter(
                f"a{i}",
                f"a{i}",
                _A_DEFAULTS[i],
                "px" if i in (0, 4) else "",
                -0.2 if i in (8, 9) else -100.0,
                0.2 if i in (8, 9) else 100.0,
                _A_STEPS[i],
                group="transformation",
                help=_A_HELP[i],
            )
            for i in range(10)
        ),
        Parameter(
            "grid", "input grid size", 8, "pixels", 2, 30, 1, kind="int", group="transformation"
        ),
        Parameter(
            "fit",
            "model fitted to the control points",
            "same",
            kind="choice",
            choices=("same", *KINDS),
            group="estimation",
            help="'same' fits the chosen transformation; another shows model misfit.",
        ),
        Parameter("points", "control points", 10, "", 2, 60, 1, kind="int", group="estimation"),
        Parameter("sigma", "measurement noise", 0.15, "px", 0.0, 5.0, 0.05, group="estimation"),
        Parameter(
            "magnify", "residual magnification", 5.0, "x", 1.0, 100.0, 1.0, group="estimation"
        ),
    ),
    draw_function=draw,
    order=70,
)
