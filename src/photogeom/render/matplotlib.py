"""Drawing -> matplotlib Figure: slide-quality figures and movie frames.

No pyplot state is touched: every figure is a fresh :class:`matplotlib.figure.Figure` with
its own Agg canvas, so nothing leaks between calls (or into a user's pyplot session).

- :func:`figure` builds the Figure (16:9 by default, 13.33 x 7.5 inches, fonts readable on
  a projected slide);
- :func:`save` writes SVG or PDF (vector, text kept as text) or PNG, by the extension;
- :func:`to_rgb` renders exactly ``width x height`` pixels (for :mod:`photogeom.render.movie`).

Layout: an overview panel takes the left three fifths with the other pictures stacked on
the right; otherwise the pictures sit on a grid; read-out panels (tables) go to the right
column. The title is on top, the caption, wrapped, at the bottom.
"""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec, SubplotSpec
from matplotlib.transforms import Bbox
from numpy.typing import NDArray

from photogeom.core.errors import InputError
from photogeom.drawing import Drawing, Label, Panel, Points, Polyline, Raster, Style, Table

__all__ = ["FORMATS", "SLIDE_SIZE", "figure", "save", "to_rgb"]

#: The file formats :func:`save` writes, by extension.
FORMATS = (".svg", ".pdf", ".png")
#: Figure size in inches (16:9).
SLIDE_SIZE = (16 * 7.5 / 9, 7.5)
_DASH = {"solid": "-", "dash": "--", "dot": ":", "dashdot": "-."}
_MARKER = {"circle": "o", "square": "s", "cross": "+", "x": "x", "diamond": "D", "triangle-up": "^"}
_RC: Any = {
    "font.family": "DejaVu Sans",
    "font.size": 12.0,
    "axes.titlesize": 14.0,
    "axes.labelsize": 12.0,
    "xtick.labelsize": 10.0,
    "ytick.labelsize": 10.0,
    "svg.fonttype": "none",
    "pdf.fonttype": 42,
    "axes.linewidth": 0.8,
}
_RGBA = re.compile(r"rgba?\(([^)]*)\)")


def _color(css: str) -> Any:
    """CSS colour -> matplotlib colour ("rgb(r,g,b)" / "rgba(r,g,b,a)" converted)."""
    m = _RGBA.fullmatch(css.strip())
    if m is None:
        return css
    parts = [float(v) for v in m.group(1).split(",")]
    rgb = [v / 255.0 for v in parts[:3]]
    return (*rgb, parts[3] if len(parts) > 3 else 1.0)


def _layout(fig: Figure, panels: tuple[Panel, ...], top: float, bottom: float) -> list[Axes]:
    """One Axes per panel, in the order of ``panels``."""
    pictures = [i for i, p in enumerate(panels) if p.kind != "readout"]
    readouts = [i for i, p in enumerate(panels) if p.kind == "readout"]
    specs: dict[int, SubplotSpec] = {}
    gs_kw = {
        "left": 0.03,
        "right": 0.98,
        "top": top,
        "bottom": bottom,
        "wspace": 0.12,
        "hspace": 0.55,
    }
    has_overview = bool(pictures) and panels[pictures[0]].kind == "overview"
    if has_overview:
        side = pictures[1:] + readouts
        if not side:
            specs[pictures[0]] = GridSpec(1, 1, figure=fig, **gs_kw)[0, 0]
        else:
            ratios = [0.6 if panels[i].kind == "readout" else 1.0 for i in side]
            gs = GridSpec(
                len(side), 2, figure=fig, width_ratios=[3, 2], height_ratios=ratios, **gs_kw
            )
            specs[pictures[0]] = gs[:, 0]
            for row, i in enumerate(side):
                specs[i] = gs[row, 1]
    else:
        n = max(len(pictures), 1)
        cols = n if n <= 3 else math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        extra = 1 if readouts else 0
        widths = [1.0] * cols + ([0.6] if extra else [])
        gs = GridSpec(
            max(rows, len(readouts), 1), cols + extra, figure=fig, width_ratios=widths, **gs_kw
        )
        for k, i in enumerate(pictures):
            specs[i] = gs[k // cols, k % cols]
        for row, i in enumerate(readouts):
            specs[i] = gs[row, cols]
    return [fig.add_subplot(specs[i]) for i in range(len(panels))]


def _line_kw(style: Style) -> dict[str, Any]:
    return {
        "color": _color(style.color),
        "linewidth": style.width,
        "linestyle": _DASH[style.dash],
        "alpha": style.opacity,
    }


def _draw_table(ax: Axes, table: Table, bbox: tuple[float, float, float, float]) -> None:
    cells = [list(r) for r in table.rows] or [[""] * len(table.columns)]
    t = ax.table(
        cellText=cells,
        colLabels=list(table.columns),
        bbox=Bbox.from_bounds(*bbox),
        cellLoc="left",
        colLoc="left",
    )
    t.auto_set_font_size(False)
    t.set_fontsize(10.5)
    t.auto_set_column_width(list(range(len(table.columns))))
    for (row, _), cell in t.get_celld().items():
        cell.set_edgecolor("#cccccc")
        if row == 0:
            cell.set_text_props(weight="bold")
            cell.set_facecolor("#f0f0f0")


def _draw_panel(ax: Axes, panel: Panel) -> None:
    ax.set_facecolor(_color(panel.background))
    ax.set_title(panel.title, loc="left")
    tables = [it for it in panel.items if isinstance(it, Table)]
    for item in panel.items:
        if isinstance(item, Polyline):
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
            )
        elif isinstance(item, Raster):
            ax.imshow(
                item.image,
                extent=item.extent,
                origin="upper",
                alpha=item.opacity,
                cmap="gray" if item.image.ndim == 2 else None,
                interpolation="nearest",
                aspect="auto",
            )
    if panel.kind == "readout" or (tables and len(tables) == len(panel.items)):
        ax.set_axis_off()
        fig = ax.get_figure(root=True)
        assert fig is not None
        height_in = ax.get_position().height * fig.get_size_inches()[1]
        top = 1.0
        for table in tables:  # stacked from the top, rows about 0.3 inch high
            h = min(top, 0.3 * (len(table.rows) + 1) / max(height_in, 1e-3))
            _draw_table(ax, table, (0.0, top - h, 1.0, h))
            top -= h + 0.05
        return
    for k, table in enumerate(tables):  # a small read-out inside a picture
        _draw_table(ax, table, (0.6, 0.02 + 0.3 * k, 0.39, 0.28))
    if panel.x_range is not None:
        ax.set_xlim(*panel.x_range)
    if panel.y_range is not None:
        ax.set_ylim(*panel.y_range)
    if panel.equal_aspect:
        fixed = panel.x_range is not None and panel.y_range is not None
        ax.set_aspect("equal", adjustable="box" if fixed else "datalim")
    if panel.frame:
        ax.set_xlabel(panel.x_label)
        ax.set_ylabel(panel.y_label)
        ax.grid(True, color="#e6e6e6", linewidth=0.6)
        ax.set_axisbelow(True)
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)


def figure(
    drawing: Drawing,
    *,
    size: tuple[float, float] = SLIDE_SIZE,
    dpi: float = 100.0,
    caption: bool = True,
) -> Figure:
    """The drawing as a matplotlib Figure (no pyplot).

    Parameters
    ----------
    drawing : Drawing
    size : (float, float)
        Width and height in inches (default 16:9, 13.33 x 7.5).
    dpi : float
        Dots per inch for raster output.
    caption : bool
        Print the drawing's caption, wrapped, under the panels.
    """
    if not isinstance(drawing, Drawing):
        raise InputError(f"drawing: expected a Drawing, got {type(drawing).__name__}")
    w, h = (float(v) for v in size)
    if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
        raise InputError(f"size: expected positive width and height in inches, got {size!r}")
    with matplotlib.rc_context(_RC):
        fig = Figure(figsize=(w, h), dpi=dpi, facecolor="white")
        FigureCanvasAgg(fig)
        fig.suptitle(drawing.title, x=0.03, ha="left", fontsize=18, fontweight="bold")
        text = drawing.caption if caption else ""
        lines = textwrap.wrap(text, width=max(40, int(w * 11.5))) if text else []
        line_h = 0.22 / h  # about 16 points of 12-point text, as a fraction of the height
        bottom = 0.06 + len(lines) * line_h
        if lines:
            fig.text(
                0.03,
                0.02,
                "\n".join(lines),
                ha="left",
                va="bottom",
                fontsize=11,
                color="#333333",
                linespacing=1.35,
            )
        axes = _layout(fig, drawing.panels, top=1.0 - 0.75 / h, bottom=bottom)
        for ax, panel in zip(axes, drawing.panels, strict=True):
            _draw_panel(ax, panel)
    return fig


def save(
    drawing: Drawing,
    path: str | Path,
    *,
    size: tuple[float, float] = SLIDE_SIZE,
    dpi: float = 150.0,
) -> Path:
    """Write the drawing to ``path``: SVG or PDF (vector) or PNG, by the extension.

    Raises
    ------
    InputError
        For any other extension (the message lists the valid ones).
    """
    out = Path(path)
    ext = out.suffix.lower()
    if ext not in FORMATS:
        raise InputError(
            f"cannot write {out.name!r}: unknown extension {ext or '(none)'!r}; "
            f"valid extensions are {', '.join(FORMATS)}"
        )
    fig = figure(drawing, size=size, dpi=dpi)
    with matplotlib.rc_context(_RC):
        fig.savefig(out, format=ext[1:], dpi=dpi, facecolor="white")
    return out


def to_rgb(drawing: Drawing, width: int, height: int) -> NDArray[np.uint8]:
    """The drawing rendered to exactly ``height x width`` RGB pixels, shape (H, W, 3).

    The layout is that of a 7.5-inch-high slide scaled to the pixel size, so small frames
    look like large ones, only coarser.
    """
    for name, v in (("width", width), ("height", height)):
        if int(v) != v or v < 16:
            raise InputError(f"{name}: expected a whole number of pixels >= 16, got {v!r}")
    width, height = int(width), int(height)
    dpi = height / SLIDE_SIZE[1]
    fig = figure(drawing, size=(width / dpi, SLIDE_SIZE[1]), dpi=dpi)
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    with matplotlib.rc_context(_RC):
        canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    img = np.full((height, width, 3), 255, dtype=np.uint8)  # pad / crop rounding to size
    h, w = min(height, rgba.shape[0]), min(width, rgba.shape[1])
    img[:h, :w] = rgba[:h, :w, :3]
    return img
