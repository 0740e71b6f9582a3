"""The traces of the Plotly figures: coordinates rounded to the panel, neighbouring items
merged into one trace, polylines simplified to the pixel, labels, tables and axes.

Every Polyline and Points item is one SVG ``scatter`` trace (WebGL ``scattergl`` is slower
with software rendering); neighbours of one look merge into one trace, which draws the same
picture in the same painting order.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.lab.drawing import Label, Panel, Points, Polyline, Style, Table
from photogeom.lab.render._plotly_memo import SIMPLIFIED, SimplifiedStore, extent, lean_polyline

__all__ = [
    "FONT",
    "SIMPLIFIED",
    "SPECK_SHARE",
    "WIDEST_PX",
    "Bounds",
    "Coords",
    "SimplifiedStore",
    "axis_layout",
    "decimals",
    "item_bounds",
    "label_trace",
    "line_trace",
    "merge_key",
    "merge_runs",
    "pixel_size",
    "table_text",
    "table_trace",
]

#: The widest a figure is assumed to be drawn (CSS pixels). The renderer knows the height
#: of every panel but not the width of the page: along x a panel's pixel is bounded with
#: this width.
WIDEST_PX = 3840.0
#: A part of a line smaller than this share of the simplification tolerance is left out of
#: the frame (0.05 px at the lab's 0.25 px; see :func:`~photogeom.lab.render.simplify.drop_specks`).
SPECK_SHARE = 0.2
_MARGIN_X = 70  # left + right margin of the layout, pixels
_DASH = {"solid": "solid", "dash": "dash", "dot": "dot", "dashdot": "dashdot"}
_TEXT_POSITION = {"left": "middle right", "center": "middle center", "right": "middle left"}
FONT = "DejaVu Sans, Arial, sans-serif"


class Coords:
    """Turns coordinate arrays into lists (dict output) or rounded arrays (JSON output)."""

    def __init__(self, compact: bool) -> None:
        self.compact = compact

    def __call__(self, values: FloatArray, decimals: int) -> Any:
        if self.compact:
            return values.round(decimals)  # orjson writes NaN as null
        out = values.round(decimals).astype(object)
        out[np.isnan(values)] = None
        return out.tolist()


Bounds = list[tuple[FloatArray, FloatArray]]


def item_bounds(panel: Panel) -> Bounds:
    """(low, high) of every Polyline and Points item with a finite vertex, shape (2,)
    each: the extents :func:`decimals` and :func:`pixel_size` need, taken once (and
    kept for the frozen arrays a sheet draws again unchanged)."""
    out = []
    for item in panel.items:
        if isinstance(item, Polyline | Points) and item.points.size:
            bounds = extent(item.points)
            if bounds is not None:
                out.append(bounds)
    return out


def decimals(panel: Panel, bounds: Bounds) -> int:
    """Decimals that keep 1e-5 of the panel's span (a sub-pixel quantum on any screen)."""
    spans, sizes = [], []
    for rng in (panel.x_range, panel.y_range):
        if rng is not None:
            spans.append(abs(float(rng[1]) - float(rng[0])))
    if bounds:  # every item's extent at once (a panel of 20 items: 20x fewer calls)
        lows = np.array([b[0] for b in bounds])
        highs = np.array([b[1] for b in bounds])
        with np.errstate(over="ignore", invalid="ignore"):
            spans.extend((highs - lows).max(axis=1).tolist())
            sizes.extend(np.maximum(np.abs(highs), np.abs(lows)).max(axis=1).tolist())
    # A single point has no span: keep 1e-5 of its size instead. Infinite or NaN spans
    # (a range that overflowed) say nothing: never an int of infinity.
    spans = [s for s in spans if math.isfinite(s) and s > 0]
    sizes = [s for s in sizes if math.isfinite(s) and s > 0]
    span = max(spans, default=max(sizes, default=1.0))
    return int(max(0, min(12, math.ceil(5 - math.log10(span)))))


def pixel_size(
    panel: Panel,
    domain: tuple[list[float], list[float]],
    plot_height: float,
    bounds: Bounds,
    figure_width: float = WIDEST_PX,
) -> tuple[float, float] | None:
    """The smallest a pixel of the panel can be, in panel units (x, y), or None when it
    is not bounded (an empty or degenerate panel).

    The panel spans its fixed ranges or, without them, at least its items' extent
    (``bounds``, see :func:`item_bounds`). Its height in pixels is known (the layout's
    height); its width at most the domain's share of ``figure_width`` (by default
    :data:`WIDEST_PX`, the widest it is drawn). An equal-aspect
    panel has one scale, set by the tighter of the two; otherwise each axis has its own."""
    spans = [math.inf, math.inf]
    if bounds:
        low = np.min([b[0] for b in bounds], axis=0)
        high = np.max([b[1] for b in bounds], axis=0)
        with np.errstate(over="ignore", invalid="ignore"):
            spans = [float(high[0] - low[0]), float(high[1] - low[1])]
    for axis, rng in enumerate((panel.x_range, panel.y_range)):
        if rng is not None:
            with np.errstate(over="ignore", invalid="ignore"):
                spans[axis] = abs(float(rng[1]) - float(rng[0]))
    width = (domain[0][1] - domain[0][0]) * (figure_width - _MARGIN_X)
    height = (domain[1][1] - domain[1][0]) * plot_height
    if width <= 0 or height <= 0 or not all(math.isfinite(v) for v in spans):
        return None
    x, y = spans[0] / width, spans[1] / height
    if panel.equal_aspect:
        x = y = max(x, y)
    return (x, y) if x > 0 and y > 0 else None


def merge_key(item: Polyline | Points) -> tuple[Any, ...] | None:
    """Items with equal keys draw the same picture as one trace (None: never merged).

    Points may differ in colour (the merged trace takes a colour array); Polylines must
    share their whole style; filled polylines stay alone (a fill spans one trace)."""
    st = item.style
    if isinstance(item, Points):
        return ("points", st.marker or "circle", st.size, st.width, st.opacity)
    if st.fill:
        return None
    return ("line", st.color, st.width, st.dash, st.marker, st.size, st.opacity)


def merge_runs(items: tuple[Any, ...]) -> list[list[Any]]:
    """Consecutive items grouped into runs that merge (same :func:`merge_key`); other
    items are runs of one. Only neighbours merge, so the painting order is unchanged."""
    out: list[list[Any]] = []
    last: tuple[Any, ...] | None = None
    for item in items:
        key = merge_key(item) if isinstance(item, Polyline | Points) else None
        if key is not None and key == last:
            out[-1].append(item)
        else:
            out.append([item])
        last = key
    return out


def line_trace(
    run: list[Polyline | Points],
    axes: tuple[str, str],
    coords: Coords,
    dec: int,
    tolerance: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """One scatter trace for a run of mergeable items (see :func:`merge_runs`): Polylines
    joined with NaN breaks, Points concatenated with a per-point colour array when their
    colours differ, per-point hover text when their names differ. With a ``tolerance``
    (x, y in panel units), polylines without markers are simplified within it first
    (:func:`photogeom.lab.render.simplify.simplify_polyline`), and those without a fill
    lose their parts smaller than :data:`SPECK_SHARE` of it (``drop_specks``)."""
    item = run[0]
    style: Style = item.style
    arrays = [it.points for it in run]
    if tolerance is not None and isinstance(item, Polyline) and not style.marker:
        tol = (float(tolerance[0]), float(tolerance[1]))
        speck = 0.0 if style.fill else SPECK_SHARE
        arrays = [lean_polyline(a, tol, speck) for a in arrays]
    if len(run) == 1:
        pts = arrays[0]
    elif isinstance(item, Points):
        pts = np.concatenate(arrays)
    else:
        gap = np.full((1, 2), np.nan)
        pts = np.concatenate([part for a in arrays for part in (a, gap)][:-1])
    names = {it.name for it in run}
    trace: dict[str, Any] = {
        "type": "scatter",
        "x": coords(pts[:, 0], dec),
        "y": coords(pts[:, 1], dec),
        "xaxis": axes[0],
        "yaxis": axes[1],
        "name": item.name,
        "showlegend": False,
        "hoverinfo": "name" if item.name else "skip",
        "opacity": style.opacity,
    }
    if len(names) > 1:
        # hover names per point (a NaN break of a polyline takes the next item's name)
        breaks = [int(isinstance(it, Polyline) and k > 0) for k, it in enumerate(run)]
        trace["hovertext"] = [
            n
            for it, a, b in zip(run, arrays, breaks, strict=True)
            for n in [it.name] * (len(a) + b)
        ]
        trace["hoverinfo"] = "text"
    color: str | list[str] = style.color
    if isinstance(item, Points) and len({it.style.color for it in run}) > 1:
        color = [c for it in run for c in [it.style.color] * len(it.points)]
    marker = {
        "symbol": style.marker or "circle",
        "size": style.size,
        "color": color,
    }
    if isinstance(item, Points):
        trace["mode"] = "markers"
        marker["line"] = {"width": style.width, "color": color}
        trace["marker"] = marker
    else:
        trace["mode"] = "lines+markers" if style.marker else "lines"
        trace["line"] = {"color": style.color, "width": style.width, "dash": _DASH[style.dash]}
        if style.marker:
            trace["marker"] = marker
        if style.fill:
            trace["fill"] = "toself"
            trace["fillcolor"] = style.fill
        trace["connectgaps"] = False
    return trace


def label_trace(labels: list[Label], axes: tuple[str, str]) -> dict[str, Any]:
    return {
        "type": "scatter",
        "mode": "text",
        "x": [lb.position[0] for lb in labels],
        "y": [lb.position[1] for lb in labels],
        "text": [lb.text for lb in labels],
        "textposition": [_TEXT_POSITION[lb.anchor] for lb in labels],
        "textfont": {
            "color": [lb.style.color for lb in labels],
            "size": [lb.style.size for lb in labels],
            "family": FONT,
        },
        "xaxis": axes[0],
        "yaxis": axes[1],
        "showlegend": False,
        "hoverinfo": "skip",
        "cliponaxis": False,
    }


def table_text(table: Table) -> str:
    rows = [table.columns, *table.rows]
    widths = [max(len(r[i]) if i < len(r) else 0 for r in rows) for i in range(len(table.columns))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=False)) for r in rows]
    if table.title:
        lines.insert(0, f"<b>{table.title}</b>")
    return "<br>".join(line.replace(" ", "&nbsp;") for line in lines)


def table_trace(table: Table, domain: tuple[list[float], list[float]]) -> dict[str, Any]:
    n_cols = len(table.columns)
    cells = [[row[i] if i < len(row) else "" for row in table.rows] for i in range(n_cols)]
    return {
        "type": "table",
        "domain": {"x": domain[0], "y": domain[1]},
        "header": {
            "values": [f"<b>{c}</b>" for c in table.columns],
            "fill": {"color": "#dde6ef"},
            "align": "left",
            "font": {"family": FONT, "size": 12},
        },
        "cells": {
            "values": cells,
            "align": "left",
            "font": {"family": FONT, "size": 12},
            "height": 22,
        },
        "name": table.title,
    }


def axis_layout(
    panel: Panel, domain: list[float], label: str, rng: tuple[float, float] | None
) -> dict[str, Any]:
    """The layout of one axis of ``panel``: its ``domain`` (paper fraction), title and
    fixed range ``rng`` (None: autorange)."""
    axis: dict[str, Any] = {
        "domain": domain,
        "showgrid": panel.frame,
        "gridcolor": "#e6e6e6",
        "zeroline": False,
        "showticklabels": panel.frame,
        "ticks": "outside" if panel.frame else "",
        "showline": panel.frame,
        "linecolor": "#888888",
        "mirror": panel.frame,
        "title": {"text": label if panel.frame else "", "font": {"size": 12}},
        "automargin": False,
    }
    if rng is not None:
        axis["range"] = [float(rng[0]), float(rng[1])]
        axis["autorange"] = False
    return axis
