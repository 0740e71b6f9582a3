"""Drawing -> Plotly figure, for the lab and for notebooks.

Three entry points share one builder:

- :func:`figure_dict` returns the figure as a plain ``{"data": [...], "layout": {...}}``
  dict of Python lists (NaN gaps as ``None``), what ``dcc.Graph`` and plotly.js take;
- :func:`frame_payload` returns the same figure as compact JSON bytes (orjson, coordinates
  rounded to 1e-5 of the panel's span, NaN gaps as ``null``, lines without the vertices
  that move them by less than :data:`SIMPLIFY_PX` of a pixel): the lab's hot path sends
  this from ``/api/frame/<sheet>`` to ``Plotly.react``;
- :func:`figure` and :func:`show` wrap the dict in a ``plotly.graph_objects.Figure``. In a
  notebook a sheet displays as an interactive figure::

      from photogeom.lab.render.plotly import show
      show("perspective", kappa=30, omega=-20)

The figure is built as dicts directly (not through graph_objects, which validates every
property and costs tens of milliseconds a frame). Every Polyline and Points item is one SVG
``scatter`` trace (WebGL ``scattergl`` is slower with software rendering, see DESIGN.md);
each panel gets its own pair of axes placed on a grid; equal aspect uses ``scaleanchor``.
Rasters become layout images (inline PNG, or a URL into :data:`RASTERS` for the lab),
tables a ``table`` trace (read-out panels) or a monospaced annotation (tables inside a
picture). The lab shows read-out panels as HTML tables instead (:func:`readouts`): a
Plotly table costs about 25 ms a redraw.
"""

from __future__ import annotations

import base64
import hashlib
import io
import math
import threading
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np
import orjson
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import InputError
from photogeom.lab import sheets as registry
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline, Raster, Style, Table
from photogeom.lab.render.simplify import simplify_polyline
from photogeom.lab.sheets import Sheet

__all__ = [
    "PANEL_HEIGHT",
    "RASTERS",
    "SIMPLIFIED",
    "SIMPLIFY_PX",
    "WIDEST_PX",
    "RasterStore",
    "SimplifiedStore",
    "encode_png",
    "figure",
    "figure_dict",
    "frame_payload",
    "grid_shape",
    "readouts",
    "show",
]

#: Height of one row of panels in pixels.
PANEL_HEIGHT = 400
#: The lab's frame payload leaves out the vertices whose removal moves their line by at
#: most this many pixels of the panel as displayed at its finest (see :func:`_pixel`).
#: Plotly then drops the vertices within 0.75 px of their neighbours' chord anyway
#: (``baseTolerance`` of plotly.js's line simplification), so the picture is the same.
SIMPLIFY_PX = 0.25
#: The widest a figure is assumed to be drawn (CSS pixels). The renderer knows the height
#: of every panel but not the width of the page: along x a panel's pixel is bounded with
#: this width.
WIDEST_PX = 3840.0
_MARGIN_X = 70  # left + right margin of the layout, pixels
_DASH = {"solid": "solid", "dash": "dash", "dot": "dot", "dashdot": "dashdot"}
_TEXT_POSITION = {"left": "middle right", "center": "middle center", "right": "middle left"}
_FONT = "DejaVu Sans, Arial, sans-serif"


def grid_shape(n_panels: int) -> tuple[int, int]:
    """(rows, columns) of the panel grid: one row up to three panels, 2 x 2 for four."""
    if n_panels <= 0:
        return (1, 1)
    cols = 2 if n_panels == 4 else min(n_panels, 3)
    return (math.ceil(n_panels / cols), cols)


def _domains(n_panels: int) -> list[tuple[list[float], list[float]]]:
    rows, cols = grid_shape(n_panels)
    gap_x, gap_y = 0.07, 0.12 / rows
    width = (1.0 - gap_x * (cols - 1)) / cols
    height = (1.0 - gap_y * (rows - 1)) / rows
    out = []
    for i in range(n_panels):
        r, c = divmod(i, cols)
        x0 = c * (width + gap_x)
        y1 = 1.0 - r * (height + gap_y)
        out.append(([round(x0, 4), round(x0 + width, 4)], [round(y1 - height, 4), round(y1, 4)]))
    return out


class _Coords:
    """Turns coordinate arrays into lists (dict output) or rounded arrays (JSON output)."""

    def __init__(self, compact: bool) -> None:
        self.compact = compact

    def __call__(self, values: FloatArray, decimals: int) -> Any:
        if self.compact:
            return np.round(values, decimals)  # orjson writes NaN as null
        out = np.round(values, decimals).astype(object)
        out[np.isnan(values)] = None
        return out.tolist()


Bounds = list[tuple[FloatArray, FloatArray]]


def _bounds(panel: Panel) -> Bounds:
    """(low, high) of every Polyline and Points item with a finite vertex, shape (2,)
    each: the extents :func:`_decimals` and :func:`_pixel` need, taken once."""
    out = []
    for item in panel.items:
        if isinstance(item, Polyline | Points) and item.points.size:
            # fmax / fmin skip NaN without copying (3x faster than masking).
            with np.errstate(invalid="ignore"):
                high = np.fmax.reduce(item.points, axis=0)
                low = np.fmin.reduce(item.points, axis=0)
            if np.all(np.isfinite(high)) and np.all(np.isfinite(low)):
                out.append((low, high))
    return out


def _decimals(panel: Panel, bounds: Bounds) -> int:
    """Decimals that keep 1e-5 of the panel's span (a sub-pixel quantum on any screen)."""
    spans, sizes = [], []
    for rng in (panel.x_range, panel.y_range):
        if rng is not None:
            spans.append(abs(rng[1] - rng[0]))
    for low, high in bounds:
        spans.append(float(np.max(high - low)))
        sizes.append(float(max(np.max(np.abs(high)), np.max(np.abs(low)))))
    # A single point has no span: keep 1e-5 of its size instead.
    span = max((s for s in spans if s > 0), default=max((s for s in sizes if s > 0), default=1.0))
    return int(max(0, min(12, math.ceil(5 - math.log10(span)))))


def _pixel(
    panel: Panel, domain: tuple[list[float], list[float]], plot_height: float, bounds: Bounds
) -> tuple[float, float] | None:
    """The smallest a pixel of the panel can be, in panel units (x, y), or None when it
    is not bounded (an empty or degenerate panel).

    The panel spans its fixed ranges or, without them, at least its items' extent
    (``bounds``, see :func:`_bounds`). Its height in pixels is known (the layout's
    height); its width at most the domain's share of :data:`WIDEST_PX`. An equal-aspect
    panel has one scale, set by the tighter of the two; otherwise each axis has its own."""
    spans = [math.inf, math.inf]
    if bounds:
        low = np.min([b[0] for b in bounds], axis=0)
        high = np.max([b[1] for b in bounds], axis=0)
        spans = [float(high[0] - low[0]), float(high[1] - low[1])]
    for axis, rng in enumerate((panel.x_range, panel.y_range)):
        if rng is not None:
            spans[axis] = abs(float(rng[1]) - float(rng[0]))
    width = (domain[0][1] - domain[0][0]) * (WIDEST_PX - _MARGIN_X)
    height = (domain[1][1] - domain[1][0]) * plot_height
    if width <= 0 or height <= 0 or not all(math.isfinite(v) for v in spans):
        return None
    x, y = spans[0] / width, spans[1] / height
    if panel.equal_aspect:
        x = y = max(x, y)
    return (x, y) if x > 0 and y > 0 else None


def _merge_key(item: Polyline | Points) -> tuple[Any, ...] | None:
    """Items with equal keys draw the same picture as one trace (None: never merged).

    Points may differ in colour (the merged trace takes a colour array); Polylines must
    share their whole style; filled polylines stay alone (a fill spans one trace)."""
    st = item.style
    if isinstance(item, Points):
        return ("points", st.marker or "circle", st.size, st.width, st.opacity)
    if st.fill:
        return None
    return ("line", st.color, st.width, st.dash, st.marker, st.size, st.opacity)


def _runs(items: tuple[Any, ...]) -> list[list[Any]]:
    """Consecutive items grouped into runs that merge (same :func:`_merge_key`); other
    items are runs of one. Only neighbours merge, so the painting order is unchanged."""
    runs: list[list[Any]] = []
    last: tuple[Any, ...] | None = None
    for item in items:
        key = _merge_key(item) if isinstance(item, Polyline | Points) else None
        if key is not None and key == last:
            runs[-1].append(item)
        else:
            runs.append([item])
        last = key
    return runs


def _line_trace(
    run: list[Polyline | Points],
    axes: tuple[str, str],
    coords: _Coords,
    dec: int,
    tolerance: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """One scatter trace for a run of mergeable items (see :func:`_runs`): Polylines
    joined with NaN breaks, Points concatenated with a per-point colour array when their
    colours differ, per-point hover text when their names differ. With a ``tolerance``
    (x, y in panel units), polylines without markers are simplified within it first
    (:func:`photogeom.lab.render.simplify.simplify_polyline`)."""
    item = run[0]
    style: Style = item.style
    arrays = [
        SIMPLIFIED.get(it.points, tolerance)
        if tolerance is not None and isinstance(it, Polyline) and not it.style.marker
        else it.points
        for it in run
    ]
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


class SimplifiedStore:
    """Simplified polylines (:func:`photogeom.lab.render.simplify.simplify_polyline`) keyed by
    a digest of their vertices and the tolerance (LRU, bounded).

    While one parameter moves, most polylines of a sheet stay the same from frame to
    frame (the other camera's photo, the object in the overview): hashing them costs a
    tenth of simplifying them again. A polyline is returned whole when simplifying it
    cannot pay: fewer than ``min_vertices`` (the passes cost more than the vertices they
    could save cost the browser), or parts so short that less than a quarter of its
    vertices lie inside a part (part ends always stay: a coastline cut into pieces by
    the critical plane, a graticule of short arcs).
    """

    def __init__(self, capacity: int = 128, min_vertices: int = 300) -> None:
        self.capacity = capacity
        self.min_vertices = min_vertices
        self._lines: OrderedDict[bytes, FloatArray] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, points: FloatArray, tolerance: tuple[float, float]) -> FloatArray:
        """``points`` (N, 2) simplified within ``tolerance`` (x, y in their units)."""
        n = len(points)
        if n < self.min_vertices:
            return points
        breaks = int(np.count_nonzero(np.isnan(points[:, 0])))
        if n - breaks - 2 * (breaks + 1) < n / 4:
            return points
        digest = hashlib.blake2b(np.ascontiguousarray(points).data, digest_size=16)
        digest.update(np.asarray(tolerance, dtype=np.float64).tobytes())
        key = digest.digest()
        with self._lock:
            hit = self._lines.get(key)
            if hit is not None:
                self._lines.move_to_end(key)
                return hit
        out = simplify_polyline(points, tolerance)
        out.setflags(write=False)
        with self._lock:
            self._lines[key] = out
            while len(self._lines) > self.capacity:
                self._lines.popitem(last=False)
        return out


#: The simplified polylines of recent frames (see :func:`frame_payload`).
SIMPLIFIED = SimplifiedStore()


def _label_trace(labels: list[Label], axes: tuple[str, str]) -> dict[str, Any]:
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
            "family": _FONT,
        },
        "xaxis": axes[0],
        "yaxis": axes[1],
        "showlegend": False,
        "hoverinfo": "skip",
        "cliponaxis": False,
    }


class RasterStore:
    """PNG encodings of rasters, keyed by a digest of their pixels (LRU, bounded).

    Sheets often draw the same image frame after frame; encoding it once and sending its
    URL (``/api/raster/<key>.png``) instead of a data URI keeps the frame payload small and
    lets the browser cache the picture.
    """

    def __init__(self, capacity: int = 64) -> None:
        self.capacity = capacity
        self._png: OrderedDict[str, bytes] = OrderedDict()
        # id -> (the array itself, its key), for read-only arrays: holding the array keeps
        # its id from being reused, and a read-only array cannot change its pixels.
        self._known: OrderedDict[int, tuple[NDArray[np.uint8], str]] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def key(image: NDArray[np.uint8]) -> str:
        """Digest (hex) of the pixels, shape and dtype."""
        pixels = np.ascontiguousarray(image)
        digest = hashlib.blake2b(pixels.data, digest_size=16)
        digest.update(repr((pixels.shape, pixels.dtype.str)).encode())
        return digest.hexdigest()

    def _cheap_key(self, image: NDArray[np.uint8]) -> str:
        """The key, by array identity for a read-only array seen before (sheets draw the
        same frozen image frame after frame: no pixel hashing), else by digest."""
        frozen = isinstance(image, np.ndarray) and not image.flags.writeable
        if frozen:
            with self._lock:
                known = self._known.get(id(image))
            if known is not None and known[0] is image:
                return known[1]
        key = self.key(image)
        if frozen:
            with self._lock:
                self._known[id(image)] = (image, key)
                while len(self._known) > self.capacity:
                    self._known.popitem(last=False)
        return key

    def put(self, image: NDArray[np.uint8]) -> str:
        """Encode (once) and keep the image; return its key."""
        key = self._cheap_key(image)
        with self._lock:
            if key in self._png:
                self._png.move_to_end(key)
                return key
        png = encode_png(image)
        with self._lock:
            self._png[key] = png
            while len(self._png) > self.capacity:
                self._png.popitem(last=False)
        return key

    def get(self, key: str) -> bytes | None:
        """The PNG bytes of a stored raster, or None when unknown (or evicted)."""
        with self._lock:
            return self._png.get(key)


#: The rasters of recent frames, served by the lab at ``/api/raster/<key>.png``.
RASTERS = RasterStore()


def encode_png(image: NDArray[np.uint8]) -> bytes:
    """PNG bytes of a uint8 image (H, W) or (H, W, 3), fast compression."""
    from PIL import Image  # lazy: only sheets with rasters pay for it

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def _png_data_uri(image: NDArray[np.uint8]) -> str:
    png = RASTERS.get(RASTERS.put(image))
    if png is None:  # evicted at once by other threads: encode directly
        png = encode_png(image)
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _table_text(table: Table) -> str:
    rows = [table.columns, *table.rows]
    widths = [max(len(r[i]) if i < len(r) else 0 for r in rows) for i in range(len(table.columns))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=False)) for r in rows]
    if table.title:
        lines.insert(0, f"<b>{table.title}</b>")
    return "<br>".join(line.replace(" ", "&nbsp;") for line in lines)


def _table_trace(table: Table, domain: tuple[list[float], list[float]]) -> dict[str, Any]:
    n_cols = len(table.columns)
    cells = [[row[i] if i < len(row) else "" for row in table.rows] for i in range(n_cols)]
    return {
        "type": "table",
        "domain": {"x": domain[0], "y": domain[1]},
        "header": {
            "values": [f"<b>{c}</b>" for c in table.columns],
            "fill": {"color": "#dde6ef"},
            "align": "left",
            "font": {"family": _FONT, "size": 12},
        },
        "cells": {
            "values": cells,
            "align": "left",
            "font": {"family": _FONT, "size": 12},
            "height": 22,
        },
        "name": table.title,
    }


def _axis(panel: Panel, domain: list[float], label: str, rng: tuple[float, float] | None):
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


def readouts(drawing: Drawing) -> list[dict[str, Any]]:
    """The read-out panels of a drawing as plain data, for HTML tables in the lab.

    Returns
    -------
    list of dict
        ``{"key", "title", "tables": [{"title", "columns", "rows"}]}`` per read-out panel.
    """
    return [
        {
            "key": p.key,
            "title": p.title,
            "tables": [
                {"title": t.title, "columns": list(t.columns), "rows": [list(r) for r in t.rows]}
                for t in p.items
                if isinstance(t, Table)
            ],
        }
        for p in drawing.panels
        if p.kind == "readout"
    ]


def _build(
    drawing: Drawing,
    *,
    compact: bool,
    title: bool,
    with_readouts: bool = True,
    raster_url: str | None = None,
    simplify_px: float | None = None,
) -> dict[str, Any]:
    if not isinstance(drawing, Drawing):
        raise InputError(f"expected a photogeom Drawing, got {type(drawing).__name__}")
    coords = _Coords(compact)
    panels = drawing.panels
    if not with_readouts:
        panels = tuple(p for p in panels if p.kind != "readout")
    domains = _domains(len(panels))
    rows, _ = grid_shape(len(panels))
    data: list[dict[str, Any]] = []
    margin = {"l": 50, "r": 20, "t": 60 if title else 36, "b": 40}
    layout: dict[str, Any] = {
        "height": 60 + rows * PANEL_HEIGHT,
        "margin": margin,
        "showlegend": False,
        "plot_bgcolor": "white",
        "paper_bgcolor": "white",
        "font": {"family": _FONT, "size": 12, "color": "#222222"},
        "hovermode": "closest",
    }
    if title:
        layout["title"] = {"text": drawing.title, "x": 0.5, "font": {"size": 16}}
    annotations: list[dict[str, Any]] = []
    shapes: list[dict[str, Any]] = []
    images: list[dict[str, Any]] = []
    for i, (panel, domain) in enumerate(zip(panels, domains, strict=True)):
        suffix = "" if i == 0 else str(i + 1)
        axes = (f"x{suffix}", f"y{suffix}")
        annotations.append(
            {
                "text": f"<b>{panel.title}</b>",
                "xref": "paper",
                "yref": "paper",
                "x": (domain[0][0] + domain[0][1]) / 2,
                "y": domain[1][1],
                "xanchor": "center",
                "yanchor": "bottom",
                "showarrow": False,
                "font": {"size": 13},
            }
        )
        tables = [it for it in panel.items if isinstance(it, Table)]
        if panel.kind == "readout":
            # A read-out is tables only: stack them in the panel's domain.
            n = max(len(tables), 1)
            y0, y1 = domain[1]
            step = (y1 - y0) / n
            for k, table in enumerate(tables):
                sub = (domain[0], [y1 - (k + 1) * step + 0.01, y1 - k * step])
                data.append(_table_trace(table, sub))
            continue
        layout[f"xaxis{suffix}"] = _axis(panel, domain[0], panel.x_label, panel.x_range)
        yaxis = _axis(panel, domain[1], panel.y_label, panel.y_range)
        if any(isinstance(it, Raster) for it in panel.items):
            # Grid lines would be drawn over the picture.
            yaxis["showgrid"] = layout[f"xaxis{suffix}"]["showgrid"] = False
        yaxis["anchor"] = axes[0]
        layout[f"xaxis{suffix}"]["anchor"] = axes[1]
        if panel.equal_aspect:
            yaxis["scaleanchor"] = axes[0]
            yaxis["scaleratio"] = 1
            yaxis["constrain"] = "domain"
            layout[f"xaxis{suffix}"]["constrain"] = "domain"
        layout[f"yaxis{suffix}"] = yaxis
        if panel.background not in ("white", "#ffffff", "#fff"):
            shapes.append(
                {
                    "type": "rect",
                    "xref": f"{axes[0]} domain",
                    "yref": f"{axes[1]} domain",
                    "x0": 0,
                    "x1": 1,
                    "y0": 0,
                    "y1": 1,
                    "fillcolor": panel.background,
                    "line": {"width": 0},
                    "layer": "below",
                }
            )
        # A panel with both ranges fixed is rounded and simplified by them alone.
        fixed = panel.x_range is not None and panel.y_range is not None
        bounds = [] if fixed else _bounds(panel)
        dec = _decimals(panel, bounds)
        tolerance = None
        if simplify_px:
            pixel = _pixel(panel, domain, layout["height"] - margin["t"] - margin["b"], bounds)
            if pixel is not None:
                tolerance = (simplify_px * pixel[0], simplify_px * pixel[1])
        labels: list[Label] = []
        for run in _runs(panel.items):
            item = run[0]
            if isinstance(item, Polyline | Points):
                data.append(_line_trace(run, axes, coords, dec, tolerance))
            elif isinstance(item, Label):
                labels.append(item)
            elif isinstance(item, Raster):
                xl, xr, yb, yt = (float(v) for v in item.extent)
                images.append(
                    {
                        "source": (
                            f"{raster_url}{RASTERS.put(item.image)}.png"
                            if raster_url
                            else _png_data_uri(item.image)
                        ),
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
                )
                # Invisible corners, so that autorange includes the image.
                data.append(
                    {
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
                )
        if labels:
            data.append(_label_trace(labels, axes))
        for k, table in enumerate(tables):
            annotations.append(
                {
                    "text": _table_text(table),
                    "xref": "paper",
                    "yref": "paper",
                    "x": domain[0][0] + 0.01,
                    "y": domain[1][1] - 0.01 - 0.12 * k,
                    "xanchor": "left",
                    "yanchor": "top",
                    "align": "left",
                    "showarrow": False,
                    "bgcolor": "rgba(255,255,255,0.8)",
                    "font": {"family": "DejaVu Sans Mono, monospace", "size": 11},
                }
            )
    layout["annotations"] = annotations
    if shapes:
        layout["shapes"] = shapes
    if images:
        layout["images"] = images
    return {"data": data, "layout": layout}


def figure_dict(
    drawing: Drawing,
    *,
    title: bool = False,
    with_readouts: bool = True,
    raster_url: str | None = None,
) -> dict[str, Any]:
    """The Drawing as a Plotly figure dict of plain Python lists.

    Parameters
    ----------
    drawing : Drawing
        What a sheet drew; each panel becomes one subplot on a grid (see
        :func:`grid_shape`), coordinates in the panel's own units.
    title : bool
        Put the drawing's title above the figure (the lab shows it in the page instead).
    with_readouts : bool
        Draw read-out panels as ``table`` traces (the lab shows them as HTML tables,
        which redraw an order of magnitude faster, see :func:`readouts`).
    raster_url : str, optional
        Reference rasters as ``raster_url + key + ".png"`` (kept in :data:`RASTERS`)
        instead of inline PNG data URIs.

    Returns
    -------
    dict
        ``{"data": [trace, ...], "layout": {...}}``; NaN separators are ``None``.
    """
    return _build(
        drawing, compact=False, title=title, with_readouts=with_readouts, raster_url=raster_url
    )


def frame_payload(
    drawing: Drawing,
    extra: Mapping[str, Any] | None = None,
    *,
    raster_url: str | None = "/api/raster/",
    simplify_px: float | None = SIMPLIFY_PX,
) -> bytes:
    """The Drawing as compact JSON bytes for the lab's ``/api/frame`` endpoint.

    Coordinates are rounded to 1e-5 of each panel's span and NaN gaps written as
    ``null``. Polylines without markers leave out the vertices whose removal moves them
    by at most ``simplify_px`` pixels of their panel as displayed at its finest (see
    :data:`SIMPLIFY_PX`; None or 0 sends every vertex). Read-out panels are not drawn as
    traces but listed under ``"readouts"`` (see :func:`readouts`); rasters are
    referenced as ``raster_url + key + ".png"`` (kept in :data:`RASTERS`), or sent inline
    when ``raster_url`` is None. ``extra`` entries are merged into the top-level object
    beside ``data``, ``layout``, ``title`` and ``caption``.
    """
    if simplify_px is not None and not (math.isfinite(simplify_px) and simplify_px >= 0):
        raise InputError(f"simplify_px: expected a pixel fraction >= 0, got {simplify_px!r}")
    fig = _build(
        drawing,
        compact=True,
        title=False,
        with_readouts=False,
        raster_url=raster_url,
        simplify_px=simplify_px,
    )
    fig["title"] = drawing.title
    fig["caption"] = drawing.caption
    fig["readouts"] = readouts(drawing)
    if extra:
        fig.update(extra)
    return orjson.dumps(fig, option=orjson.OPT_SERIALIZE_NUMPY)


def figure(drawing: Drawing, *, title: bool = True) -> Any:
    """The Drawing as a ``plotly.graph_objects.Figure`` (for notebooks and scripts)."""
    import plotly.graph_objects as go  # lazy: the lab's hot path never needs it

    return go.Figure(figure_dict(drawing, title=title))


def show(sheet: Sheet | str, **params: object) -> Any:
    """Draw a sheet (by name or object) with these parameters and return the figure.

    In a notebook the returned figure displays itself as an interactive Plotly figure;
    elsewhere call its ``.show()``. Unknown parameter names and bad values raise
    InputError, as everywhere in the lab.
    """
    if isinstance(sheet, str):
        sheet = registry.get_sheet(sheet)
    if not isinstance(sheet, Sheet):
        raise InputError(f"expected a sheet or a sheet name, got {type(sheet).__name__}")
    return figure(sheet.draw(params))
