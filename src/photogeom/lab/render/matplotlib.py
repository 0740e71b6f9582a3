"""Drawing -> matplotlib Figure: slide-quality figures and movie frames.

No pyplot state is touched: every figure is a fresh :class:`matplotlib.figure.Figure` with
its own Agg canvas, so nothing leaks between calls (or into a user's pyplot session).

- :func:`figure` builds the Figure (16:9 by default, 13.33 x 7.5 inches, fonts readable on
  a projected slide);
- :func:`save` writes SVG or PDF (vector, text kept as text) or PNG, by the extension;
- :func:`to_rgb` renders exactly ``width x height`` pixels (for :mod:`photogeom.lab.render.movie`).

Layout: an overview panel takes the left three fifths with the other pictures stacked on
the right; otherwise the pictures sit on a grid; read-out panels (tables) go to the right
column. The title is on top, the caption, wrapped, at the bottom.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from numpy.typing import NDArray

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline, Raster, Style
from photogeom.lab.render._mpl_layout import TABLE_FONT, is_readout, layout
from photogeom.lab.render._mpl_layout import tables as panel_tables
from photogeom.lab.render._mpl_table import FONT_FAMILY, TableBlock, wrap

__all__ = [
    "FORMATS",
    "SLIDE_SIZE",
    "axes_boxes",
    "figure",
    "output_path",
    "rgb_frame",
    "save",
    "to_rgb",
]

#: The file formats :func:`save` writes, by extension.
FORMATS = (".svg", ".pdf", ".png")
#: Figure size in inches (16:9).
SLIDE_SIZE = (16 * 7.5 / 9, 7.5)
_DASH = {"solid": "-", "dash": "--", "dot": ":", "dashdot": "-."}
_MARKER = {"circle": "o", "square": "s", "cross": "+", "x": "x", "diamond": "D", "triangle-up": "^"}
_RC: Any = {
    "font.family": FONT_FAMILY,
    "font.size": 12.0,
    "axes.titlesize": 13.0,
    "axes.labelsize": 12.0,
    "xtick.labelsize": 10.0,
    "ytick.labelsize": 10.0,
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "axes.linewidth": 0.8,
}
#: An axes box in figure fractions: (left, bottom, width, height).
Box = tuple[float, float, float, float]
_RGBA = re.compile(r"rgba?\(([^)]*)\)")


def _color(css: str) -> Any:
    """CSS colour -> matplotlib colour ("rgb(r,g,b)" / "rgba(r,g,b,a)" converted)."""
    m = _RGBA.fullmatch(css.strip())
    if m is None:
        return css
    parts = [float(v) for v in m.group(1).split(",")]
    rgb = [v / 255.0 for v in parts[:3]]
    return (*rgb, parts[3] if len(parts) > 3 else 1.0)


_TITLE_FONT = 13.0  # panel titles, points
_CAPTION_FONT = 11.0
_MARGIN = 0.25  # figure margin, inches


def _line_kw(style: Style) -> dict[str, Any]:
    return {
        "color": _color(style.color),
        "linewidth": style.width,
        "linestyle": _DASH[style.dash],
        "alpha": style.opacity,
    }


def _fill(ax: Axes, item: Polyline) -> None:
    """Fill each NaN-separated part of a closed polyline with its style's fill colour."""
    pts = item.points
    gaps = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    parts = [p for p in np.split(pts, gaps) if len(p)]
    polys = [p[np.isfinite(p).all(axis=1)] for p in parts]
    polys = [p for p in polys if len(p) >= 3]
    if polys:
        ax.add_collection(
            PolyCollection(polys, facecolors=[_color(item.style.fill or "none")], edgecolors="none")
        )


def _draw_item(ax: Axes, item: object) -> None:
    """Draw one Polyline, Points, Label or Raster item of a panel on ``ax``."""
    if isinstance(item, Polyline):
        if item.style.fill:
            _fill(ax, item)
        ax.plot(
            item.points[:, 0],
            item.points[:, 1],
            label=item.name or None,
            **_line_kw(item.style),
        )
    elif isinstance(item, Points):
        st = item.style
        ax.plot(
            item.points[:, 0],
            item.points[:, 1],
            linestyle="none",
            marker=_MARKER.get(st.marker or "circle", "o"),
            markersize=st.size,
            color=_color(st.color),
            alpha=st.opacity,
            markeredgewidth=1.5,
            label=item.name or None,
        )
    elif isinstance(item, Label):
        ax.text(
            *item.position,
            item.text,
            ha=item.anchor,
            va="center",
            color=_color(item.style.color),
            fontsize=item.style.size,
            alpha=item.style.opacity,
            clip_on=True,  # as in the browser: a label outside the picture is not shown
        )
    elif isinstance(item, Raster):
        ax.imshow(
            item.image,
            extent=item.extent,
            origin="upper",
            alpha=item.opacity,
            cmap="gray" if item.image.ndim == 2 else None,
            vmin=0,
            vmax=255,
            interpolation="nearest",
            aspect="auto",
        )


#: Coordinates beyond this (panel units) are not drawn: matplotlib's autoscaling
#: overflows to infinite axis limits near 1e308 and refuses them.
_FAR = 1e100


def _quiet() -> Any:
    """Huge coordinates overflow inside matplotlib's autoscaling: no warning for it."""
    return np.errstate(over="ignore", invalid="ignore")


def _drawable(item: object) -> object | None:
    """The item with vertices beyond :data:`_FAR` as gaps; None for a label or raster
    that cannot be placed."""
    if isinstance(item, Polyline | Points):
        with _quiet():
            far = ~(np.abs(item.points) <= _FAR).all(axis=1) & ~np.isnan(item.points).any(axis=1)
        if far.any():
            points = item.points.copy()
            points[far] = np.nan
            return replace(item, points=points)
    elif isinstance(item, Label):
        if not all(abs(v) <= _FAR for v in item.position):
            return None
    elif isinstance(item, Raster) and not all(abs(float(v)) <= _FAR for v in item.extent):
        return None
    return item


def whole_number(v: object) -> bool:
    """True for a finite whole number (never ``int`` of infinity or NaN)."""
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        return False
    try:
        x = float(v)
    except OverflowError:
        return False
    return math.isfinite(x) and x == round(x)


def _finite_range(rng: tuple[float, float] | None) -> bool:
    """A range matplotlib can set: two distinct finite numbers (an overflowed range is
    left to autoscaling)."""
    return rng is not None and all(math.isfinite(float(v)) for v in rng) and rng[0] != rng[1]


def _set_frame(ax: Axes, panel: Panel, has_raster: bool) -> None:
    """Ranges, aspect, axis labels, grid and spines of a picture panel."""
    if panel.x_range is not None and _finite_range(panel.x_range):
        ax.set_xlim(*panel.x_range)
    if panel.y_range is not None and _finite_range(panel.y_range):
        ax.set_ylim(*panel.y_range)
    if panel.equal_aspect:
        fixed = panel.x_range is not None and panel.y_range is not None
        ax.set_aspect("equal", adjustable="box" if fixed or has_raster else "datalim")
    if panel.frame:
        ax.set_xlabel(panel.x_label)
        ax.set_ylabel(panel.y_label)
        if not has_raster:  # no grid over a photo
            ax.grid(True, color="#e6e6e6", linewidth=0.6)
            ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_color("#999999")
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)


def _draw_panel(ax: Axes, panel: Panel, width_in: float) -> None:
    """Draw the panel on ``ax``, its title wrapped to ``width_in`` inches."""
    ax.set_facecolor(_color(panel.background))
    title = "\n".join(wrap(panel.title, max(width_in - 0.2, 1.0) * 72.0, _TITLE_FONT))
    ax.set_title(title, loc="left", fontsize=_TITLE_FONT)
    tables = panel_tables(panel)
    for item in panel.items:
        drawable = _drawable(item)
        if drawable is not None:
            _draw_item(ax, drawable)
    if is_readout(panel):
        ax.set_axis_off()
        ax.add_artist(TableBlock(tables, (0.0, 0.0, 1.0, 1.0), max_font=TABLE_FONT, stretch=True))
        return
    if tables:  # a small read-out in the lower right corner of a picture
        ax.add_artist(
            TableBlock(
                tables, (0.5, 0.02, 0.48, 0.45), max_font=10.0, stretch=False, anchor="bottom-right"
            )
        )
    _set_frame(ax, panel, any(isinstance(it, Raster) for it in panel.items))


def _checked_size(size: tuple[float, float], dpi: float) -> tuple[float, float]:
    """(width, height) in inches, both positive and finite, and a valid ``dpi``."""
    w, h = (float(v) for v in size)
    if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
        raise InputError(f"size: expected positive width and height in inches, got {size!r}")
    if not (math.isfinite(dpi) and dpi > 0):
        raise InputError(f"dpi: expected a positive number of dots per inch, got {dpi!r}")
    return w, h


def _title_and_caption(fig: Figure, drawing: Drawing, caption: bool) -> tuple[float, float]:
    """Write the title (bold, at most two lines) on top and the caption, wrapped, at the
    bottom; return the heights (inches) they take at the top and at the bottom."""
    w, h = (float(v) for v in fig.get_size_inches())
    text_w = (w - 2 * _MARGIN) * 72.0
    title = wrap(drawing.title, text_w, 18.0, bold=True)[:2]
    fig.text(
        _MARGIN / w,
        1.0 - 0.15 / h,
        "\n".join(title),
        ha="left",
        va="top",
        fontsize=18,
        fontweight="bold",
    )
    top_in = 0.15 + len(title) * 18 * 1.25 / 72 + 0.1
    lines = wrap(drawing.caption, text_w, _CAPTION_FONT) if caption and drawing.caption else []
    line_in = _CAPTION_FONT * 1.35 / 72.0
    bottom_in = 0.12 + len(lines) * line_in + (0.12 if lines else 0.0)
    if lines:
        fig.text(
            _MARGIN / w,
            0.12 / h,
            "\n".join(lines),
            ha="left",
            va="bottom",
            fontsize=_CAPTION_FONT,
            color="#333333",
            linespacing=1.35,
        )
    return top_in, min(bottom_in, 0.45 * h)


def _constrained_panels(fig: Figure, drawing: Drawing, top_in: float, bottom_in: float) -> None:
    """Lay the panels out (constrained layout) in the band between title and caption."""
    w, h = (float(v) for v in fig.get_size_inches())
    engine = fig.get_layout_engine()
    assert isinstance(engine, ConstrainedLayoutEngine)
    engine.set(
        rect=(  # the panels' left edge in line with the title and the caption
            _MARGIN / w,
            bottom_in / h,
            1.0 - 1.5 * _MARGIN / w,
            1.0 - top_in / h - bottom_in / h,
        ),
        w_pad=0.04,
        h_pad=0.04,
        wspace=0.03,
        hspace=0.04,
    )
    axes, widths = layout(fig, drawing.panels, w - 2 * _MARGIN, h - top_in - bottom_in)
    for ax, panel, width_in in zip(axes, drawing.panels, widths, strict=True):
        _draw_panel(ax, panel, width_in)
    _rewrap_titles(fig, axes, drawing.panels)


def figure(
    drawing: Drawing,
    *,
    size: tuple[float, float] = SLIDE_SIZE,
    dpi: float = 100.0,
    caption: bool = True,
    boxes: Sequence[Box] | None = None,
) -> Figure:
    """The drawing as a matplotlib Figure (no pyplot).

    Parameters
    ----------
    drawing : Drawing
        What a sheet drew.
    size : (float, float)
        Width and height in inches (default 16:9, 13.33 x 7.5).
    dpi : float
        Dots per inch for raster output.
    caption : bool
        Print the drawing's caption, wrapped, under the panels.
    boxes : sequence of (left, bottom, width, height), optional
        One axes box per panel in figure fractions, as :func:`axes_boxes` gives them:
        the panels are placed there and no layout is computed (the frames of a movie keep
        the layout of its first frame and do not jump).

    Returns
    -------
    Figure
        Constrained layout inside the band between the title and the caption, so tick
        labels, axis titles and the caption never overlap.

    Examples
    --------
    >>> from photogeom.lab.render.matplotlib import figure
    >>> from photogeom.lab.sheets import get_sheet
    >>> fig = figure(get_sheet("perspective").draw({"scene": "box"}))
    >>> [round(float(v), 2) for v in fig.get_size_inches()], len(fig.axes)
    ([13.33, 7.5], 2)
    """
    if not isinstance(drawing, Drawing):
        raise InputError(f"drawing: expected a Drawing, got {type(drawing).__name__}")
    w, h = _checked_size(size, dpi)
    fixed = None if boxes is None else _checked_boxes(boxes, len(drawing.panels))
    with matplotlib.rc_context(_RC):
        fig = Figure(
            figsize=(w, h),
            dpi=dpi,
            facecolor="white",
            layout="constrained" if fixed is None else None,
        )
        FigureCanvasAgg(fig)
        top_in, bottom_in = _title_and_caption(fig, drawing, caption)
        if fixed is not None:
            axes = [fig.add_axes(box) for box in fixed]
            for ax, panel, box in zip(axes, drawing.panels, fixed, strict=True):
                _draw_panel(ax, panel, max(box[2] * w, 2.5))
            return fig
        _constrained_panels(fig, drawing, top_in, bottom_in)
    return fig


def _checked_boxes(boxes: Sequence[Box], n: int) -> list[Box]:
    out = [tuple(float(v) for v in b) for b in boxes]
    if len(out) != n or any(len(b) != 4 for b in out):
        raise InputError(f"boxes: expected {n} boxes (left, bottom, width, height), got {boxes!r}")
    if not all(math.isfinite(v) for b in out for v in b) or any(
        b[2] <= 0 or b[3] <= 0 for b in out
    ):
        raise InputError("boxes: expected finite boxes of positive width and height")
    return [(b[0], b[1], b[2], b[3]) for b in out]


def axes_boxes(fig: Figure) -> list[Box]:
    """The boxes (left, bottom, width, height; figure fractions) of the figure's axes as
    laid out at its last draw, for :func:`figure`'s ``boxes``.

    Examples
    --------
    >>> from photogeom.lab.render.matplotlib import axes_boxes, figure
    >>> from photogeom.lab.sheets import get_sheet
    >>> fig = figure(get_sheet("perspective").draw({"scene": "box"}))
    >>> fig.canvas.draw()
    >>> boxes = axes_boxes(fig)
    >>> len(boxes), all(0.0 <= v <= 1.0 for box in boxes for v in box)
    (2, True)
    """
    out: list[Box] = []
    for ax in fig.axes:
        x0, y0, bw, bh = ax.get_position(original=True).bounds
        out.append((float(x0), float(y0), float(bw), float(bh)))
    return out


def _rewrap_titles(fig: Figure, axes: list[Axes], panels: tuple[Panel, ...]) -> None:
    """Wrap each panel title to the width its axes has after layout and aspect.

    An equal-aspect picture is often narrower than its grid cell, and a left-aligned title
    longer than the picture would run into its neighbour.
    """
    engine = fig.get_layout_engine()
    assert engine is not None
    engine.execute(fig)  # the layout alone, nothing drawn
    fig_w = fig.get_size_inches()[0]
    for ax, panel in zip(axes, panels, strict=True):
        ax.apply_aspect()
        box = ax.get_position(original=False)
        room = box.width * fig_w * 72.0  # points
        room = max(room, 2.5 * 72.0)  # a narrow picture's title may overhang it a little,
        room = min(room, ((1.0 - box.x0) * fig_w - _MARGIN) * 72.0)  # not off the page
        lines = wrap(panel.title, room, _TITLE_FONT)
        ax.set_title("\n".join(lines), loc="left", fontsize=_TITLE_FONT)


def output_path(path: str | Path, formats: tuple[str, ...]) -> tuple[Path, str]:
    """``path`` as a Path and its lower-case extension, which must be one of ``formats``.

    Raises
    ------
    InputError
        For any other extension (the message lists the valid ones).

    Examples
    --------
    >>> from photogeom.lab.render.matplotlib import FORMATS, output_path
    >>> output_path("slide.SVG", FORMATS)
    (PosixPath('slide.SVG'), '.svg')
    >>> output_path("slide.jpg", FORMATS)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: cannot write 'slide.jpg': unknown extension '.jpg'; ...
    """
    out = Path(path)
    ext = out.suffix.lower()
    if ext not in formats:
        raise InputError(
            f"cannot write {out.name!r}: unknown extension {ext or '(none)'!r}; "
            f"valid extensions are {', '.join(formats)}"
        )
    return out, ext


def save(
    drawing: Drawing,
    path: str | Path,
    *,
    size: tuple[float, float] = SLIDE_SIZE,
    dpi: float = 150.0,
) -> Path:
    """Write the drawing to ``path``: SVG or PDF (vector) or PNG, by the extension.

    Parameters
    ----------
    drawing : Drawing
    path : str or Path
        Ends in .svg, .pdf or .png.
    size : (float, float)
        Inches (default 16:9, 13.33 x 7.5).
    dpi : float
        PNG resolution.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        For any other extension (the message lists the valid ones).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from photogeom.lab.render.matplotlib import save
    >>> from photogeom.lab.sheets import get_sheet
    >>> drawing = get_sheet("perspective").draw({"scene": "box"})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = save(drawing, Path(tmp) / "box.svg")
    ...     print(out.name, "<svg" in out.read_text())
    box.svg True
    """
    out, ext = output_path(path, FORMATS)
    with _quiet():  # huge coordinates overflow inside matplotlib's autoscaling: no warning
        fig = figure(drawing, size=size, dpi=dpi)
        with matplotlib.rc_context(_RC):
            fig.savefig(out, format=ext[1:], dpi=dpi, facecolor="white")
    return out


def to_rgb(drawing: Drawing, width: int, height: int) -> NDArray[np.uint8]:
    """The drawing rendered to exactly ``height x width`` RGB pixels, shape (H, W, 3).

    The layout is that of a 7.5-inch-high slide scaled to the pixel size, so small frames
    look like large ones, only coarser.

    Examples
    --------
    >>> from photogeom.lab.render.matplotlib import to_rgb
    >>> from photogeom.lab.sheets import get_sheet
    >>> rgb = to_rgb(get_sheet("perspective").draw({"scene": "box"}), 160, 90)
    >>> rgb.shape, rgb.dtype.name
    ((90, 160, 3), 'uint8')
    """
    return rgb_frame(drawing, width, height)[0]


def rgb_frame(
    drawing: Drawing, width: int, height: int, boxes: Sequence[Box] | None = None
) -> tuple[NDArray[np.uint8], list[Box]]:
    """:func:`to_rgb` for movies: the pixels, shape (H, W, 3), and the axes boxes used.

    Pass the boxes of the first frame to every later one with the same panels, and the
    pictures stay where they were (see :func:`figure`).

    Examples
    --------
    >>> from photogeom.lab.render.matplotlib import rgb_frame
    >>> from photogeom.lab.sheets import get_sheet
    >>> sheet = get_sheet("perspective")
    >>> first, boxes = rgb_frame(sheet.draw({"scene": "box"}), 160, 90)
    >>> later, same = rgb_frame(sheet.draw({"scene": "box", "view_kappa": 60}), 160, 90, boxes)
    >>> same == boxes
    True
    """
    for name, v in (("width", width), ("height", height)):
        if not whole_number(v) or float(v) < 16:
            raise InputError(f"{name}: expected a whole number of pixels >= 16, got {v!r}")
    width, height = int(width), int(height)
    dpi = height / SLIDE_SIZE[1]
    with _quiet():
        fig = figure(drawing, size=(width / dpi, SLIDE_SIZE[1]), dpi=dpi, boxes=boxes)
        canvas = fig.canvas
        assert isinstance(canvas, FigureCanvasAgg)
        with matplotlib.rc_context(_RC):
            canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    img = np.full((height, width, 3), 255, dtype=np.uint8)  # pad / crop rounding to size
    h, w = min(height, rgba.shape[0]), min(width, rgba.shape[1])
    img[:h, :w] = rgba[:h, :w, :3]
    return img, axes_boxes(fig)
