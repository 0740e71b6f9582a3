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
      show("perspective", view_kappa=30, view_omega=-20)

The figure is built as dicts directly (not through graph_objects, which validates every
property and costs tens of milliseconds a frame). Every Polyline and Points item is one SVG
``scatter`` trace (WebGL ``scattergl`` is slower with software rendering, docs/app.md),
except dense marker clouds in the lab, which are one image each (:data:`DENSE_MARKERS`);
each panel gets its own pair of axes placed on a grid; equal aspect uses ``scaleanchor``.
Rasters become layout images (inline PNG, or a URL into :data:`RASTERS` for the lab),
tables a ``table`` trace (read-out panels) or a monospaced annotation (tables inside a
picture). The lab shows read-out panels as HTML tables instead (:func:`readouts`): a
Plotly table costs about 25 ms a redraw.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import orjson

from photogeom.errors import InputError
from photogeom.lab import sheets as registry
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline, Raster, Table
from photogeom.lab.render._plotly_rasters import (
    DENSE_MARKERS,
    INLINE_RASTER_BYTES,
    RASTERS,
    RasterStore,
    cloud_image,
    encode_png,
    raster_corners,
    raster_image,
    raster_png,
)
from photogeom.lab.render._plotly_traces import (
    FONT,
    SIMPLIFIED,
    WIDEST_PX,
    Coords,
    SimplifiedStore,
    axis_layout,
    decimals,
    item_bounds,
    label_trace,
    line_trace,
    merge_runs,
    pixel_size,
    table_text,
    table_trace,
)
from photogeom.lab.sheets import Sheet

__all__ = [
    "DENSE_MARKERS",
    "DISPLAY_WIDTH_PX",
    "INLINE_RASTER_BYTES",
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
    "raster_png",
    "readouts",
    "show",
]

#: Height of one row of panels in pixels.
PANEL_HEIGHT = 400
#: The lab's frame payload leaves out the vertices whose removal moves their line by at
#: most this many pixels of the panel as displayed at its finest (see :data:`WIDEST_PX`).
#: Plotly then drops the vertices within 0.75 px of their neighbours' chord anyway
#: (``baseTolerance`` of plotly.js's line simplification), so the picture is the same.
SIMPLIFY_PX = 0.25

#: The width the lab's figure is assumed to have on screen (CSS pixels): marker clouds
#: drawn as images (:data:`DENSE_MARKERS`) keep their markers' size at this width.
DISPLAY_WIDTH_PX = 1000.0

Domain = tuple[list[float], list[float]]


def grid_shape(n_panels: int) -> tuple[int, int]:
    """(rows, columns) of the panel grid: one row up to three panels, 2 x 2 for four.

    Examples
    --------
    >>> from photogeom.lab.render.plotly import grid_shape
    >>> grid_shape(3), grid_shape(4), grid_shape(5)
    ((1, 3), (2, 2), (2, 3))
    """
    if n_panels <= 0:
        return (1, 1)
    cols = 2 if n_panels == 4 else min(n_panels, 3)
    return (math.ceil(n_panels / cols), cols)


def _domains(n_panels: int) -> list[Domain]:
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


def readouts(drawing: Drawing) -> list[dict[str, Any]]:
    """The read-out panels of a drawing as plain data, for HTML tables in the lab.

    Returns
    -------
    list of dict
        ``{"key", "title", "tables": [{"title", "columns", "rows"}]}`` per read-out panel.

    Examples
    --------
    >>> from photogeom.lab.render.plotly import readouts
    >>> from photogeom.lab.sheets import get_sheet
    >>> (panel,) = readouts(get_sheet("perspective").draw({"scene": "box"}))
    >>> panel["key"], panel["tables"][0]["columns"]
    ('readout', ['quantity', 'value'])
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


def _base_layout(drawing: Drawing, n_rows: int, title: bool) -> dict[str, Any]:
    """The figure's layout before the panels: size, margins, fonts, the title."""
    layout: dict[str, Any] = {
        "height": 60 + n_rows * PANEL_HEIGHT,
        "margin": {"l": 50, "r": 20, "t": 60 if title else 36, "b": 40},
        "showlegend": False,
        "plot_bgcolor": "white",
        "paper_bgcolor": "white",
        "font": {"family": FONT, "size": 12, "color": "#222222"},
        "hovermode": "closest",
    }
    if title:
        layout["title"] = {"text": drawing.title, "x": 0.5, "font": {"size": 16}}
    return layout


def _panel_title(panel: Panel, domain: Domain) -> dict[str, Any]:
    """The panel's title as an annotation above its domain."""
    return {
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


def _readout_traces(tables: list[Table], domain: Domain) -> list[dict[str, Any]]:
    """A read-out panel (tables only) as ``table`` traces stacked in its domain."""
    n = max(len(tables), 1)
    y0, y1 = domain[1]
    step = (y1 - y0) / n
    return [
        table_trace(table, (domain[0], [y1 - (k + 1) * step + 0.01, y1 - k * step]))
        for k, table in enumerate(tables)
    ]


def _set_axes(layout: dict[str, Any], panel: Panel, domain: Domain, suffix: str) -> None:
    """Put the panel's pair of axes (``xaxis<suffix>``, ``yaxis<suffix>``) into ``layout``."""
    axes = (f"x{suffix}", f"y{suffix}")
    xaxis = layout[f"xaxis{suffix}"] = axis_layout(panel, domain[0], panel.x_label, panel.x_range)
    yaxis = axis_layout(panel, domain[1], panel.y_label, panel.y_range)
    if any(isinstance(it, Raster) for it in panel.items):
        # Grid lines would be drawn over the picture.
        yaxis["showgrid"] = xaxis["showgrid"] = False
    yaxis["anchor"] = axes[0]
    xaxis["anchor"] = axes[1]
    if panel.equal_aspect:
        yaxis["scaleanchor"] = axes[0]
        yaxis["scaleratio"] = 1
        yaxis["constrain"] = "domain"
        xaxis["constrain"] = "domain"
    layout[f"yaxis{suffix}"] = yaxis


def _background(panel: Panel, axes: tuple[str, str]) -> dict[str, Any]:
    """A filled rectangle under the panel's plot area, in its background colour."""
    return {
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


def _table_annotation(table: Table, domain: Domain, k: int) -> dict[str, Any]:
    """The ``k``-th table inside a picture panel, as a monospaced annotation at its top."""
    return {
        "text": table_text(table),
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


class _Figure:
    """The traces and layout of a figure, filled panel by panel (see :func:`_build`)."""

    def __init__(self, layout: dict[str, Any], coords: Coords, source: Any = None) -> None:
        self.layout = layout
        self.source = source
        self.coords = coords
        self.data: list[dict[str, Any]] = []
        self.annotations: list[dict[str, Any]] = []
        self.shapes: list[dict[str, Any]] = []
        self.images: list[dict[str, Any]] = []

    def add_panel(
        self,
        panel: Panel,
        domain: Domain,
        suffix: str,
        raster_url: str | None,
        simplify_px: float | None,
        dense_markers: int | None = None,
        inline_rasters: int = 0,
    ) -> None:
        """Add one panel on the axes ``x<suffix>``, ``y<suffix>``; runs of at least
        ``dense_markers`` markers become one image (None: always SVG markers); rasters of
        at most ``inline_rasters`` PNG bytes go inline."""
        axes = (f"x{suffix}", f"y{suffix}")
        self.annotations.append(_panel_title(panel, domain))
        tables = [it for it in panel.items if isinstance(it, Table)]
        if panel.kind == "readout":
            self.data.extend(_readout_traces(tables, domain))
            return
        _set_axes(self.layout, panel, domain, suffix)
        if panel.background not in ("white", "#ffffff", "#fff"):
            self.shapes.append(_background(panel, axes))
        # A panel with both ranges fixed is rounded and simplified by them alone.
        fixed = panel.x_range is not None and panel.y_range is not None
        bounds = [] if fixed else item_bounds(panel)
        dec = decimals(panel, bounds)
        tolerance = None
        margin = self.layout["margin"]
        plot_height = self.layout["height"] - margin["t"] - margin["b"]
        if simplify_px:
            pixel = pixel_size(panel, domain, plot_height, bounds)
            if pixel is not None:
                tolerance = (simplify_px * pixel[0], simplify_px * pixel[1])
        screen = None
        if dense_markers is not None:
            screen = pixel_size(panel, domain, plot_height, bounds, DISPLAY_WIDTH_PX)
        y_down = panel.y_range is not None and panel.y_range[0] > panel.y_range[1]
        labels: list[Label] = []
        for run in merge_runs(panel.items):
            item = run[0]
            cloud = None
            if isinstance(item, Points) and screen is not None and dense_markers is not None:
                cloud = cloud_image(run, axes, screen, dense_markers, y_down)
            if cloud is not None:
                self.images.append(cloud[0])
                self.data.append(cloud[1])
            elif isinstance(item, Polyline | Points):
                self.data.append(line_trace(run, axes, self.coords, dec, tolerance))
            elif isinstance(item, Label):
                labels.append(item)
            elif isinstance(item, Raster):
                self.images.append(
                    raster_image(item, axes, raster_url, self.source, inline_rasters)
                )
                self.data.append(raster_corners(item, axes))
        if labels:
            self.data.append(label_trace(labels, axes))
        self.annotations.extend(_table_annotation(t, domain, k) for k, t in enumerate(tables))

    def as_dict(self) -> dict[str, Any]:
        """``{"data": [...], "layout": {...}}`` with the annotations, shapes and images."""
        self.layout["annotations"] = self.annotations
        if self.shapes:
            self.layout["shapes"] = self.shapes
        if self.images:
            self.layout["images"] = self.images
        return {"data": self.data, "layout": self.layout}


def _build(
    drawing: Drawing,
    *,
    compact: bool,
    title: bool,
    with_readouts: bool = True,
    raster_url: str | None = None,
    simplify_px: float | None = None,
    dense_markers: int | None = None,
    inline_rasters: int = 0,
) -> dict[str, Any]:
    """The figure dict shared by :func:`figure_dict` (lists, ``compact=False``) and
    :func:`frame_payload` (rounded arrays, ``compact=True``)."""
    if not isinstance(drawing, Drawing):
        raise InputError(f"expected a photogeom Drawing, got {type(drawing).__name__}")
    panels = drawing.panels
    if not with_readouts:
        panels = tuple(p for p in panels if p.kind != "readout")
    rows, _ = grid_shape(len(panels))
    fig = _Figure(_base_layout(drawing, rows, title), Coords(compact), drawing.source)
    for i, (panel, domain) in enumerate(zip(panels, _domains(len(panels)), strict=True)):
        suffix = "" if i == 0 else str(i + 1)
        fig.add_panel(panel, domain, suffix, raster_url, simplify_px, dense_markers, inline_rasters)
    return fig.as_dict()


def figure_dict(
    drawing: Drawing,
    *,
    title: bool = False,
    with_readouts: bool = True,
    raster_url: str | None = None,
    dense_markers: int | None = None,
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
    dense_markers : int, optional
        Draw a run of at least this many markers as one image (see
        :data:`DENSE_MARKERS`). None: SVG markers, except with a ``raster_url`` (the
        lab's page), where the clouds are images as in the lab's frames.

    Returns
    -------
    dict
        ``{"data": [trace, ...], "layout": {...}}``; NaN separators are ``None``.

    Examples
    --------
    >>> from photogeom.lab.render.plotly import figure_dict
    >>> from photogeom.lab.sheets import get_sheet
    >>> fig = figure_dict(get_sheet("perspective").draw({"scene": "box"}))
    >>> [(trace["type"], trace["name"]) for trace in fig["data"]]
    [('scatter', 'box'), ('table', 'View camera')]
    >>> fig["layout"]["height"]
    460
    """
    if dense_markers is None and raster_url is not None:
        dense_markers = DENSE_MARKERS
    return _build(
        drawing,
        compact=False,
        title=title,
        with_readouts=with_readouts,
        raster_url=raster_url,
        dense_markers=dense_markers,
    )


def frame_payload(
    drawing: Drawing,
    extra: Mapping[str, Any] | None = None,
    *,
    raster_url: str | None = "/api/raster/",
    simplify_px: float | None = SIMPLIFY_PX,
    dense_markers: int | None = DENSE_MARKERS,
    inline_rasters: int = 0,
) -> bytes:
    """The Drawing as compact JSON bytes for the lab's ``/api/frame`` endpoint.

    Coordinates are rounded to 1e-5 of each panel's span and NaN gaps written as
    ``null``. Polylines without markers leave out the vertices whose removal moves them
    by at most ``simplify_px`` pixels of their panel as displayed at its finest (see
    :data:`SIMPLIFY_PX`; None or 0 sends every vertex). Read-out panels are not drawn as
    traces but listed under ``"readouts"`` (see :func:`readouts`); rasters are
    referenced as ``raster_url + key + ".png"`` (kept in :data:`RASTERS`), or sent inline
    when ``raster_url`` is None; a run of at least ``dense_markers`` markers (a Monte
    Carlo cloud, a restituted point cloud) is one image below the panel's lines (None:
    SVG markers always); a raster whose PNG has at most ``inline_rasters`` bytes is sent
    inline even with a ``raster_url`` (the lab's bound: :data:`INLINE_RASTER_BYTES`).
    ``extra`` entries are merged into the top-level object
    beside ``data``, ``layout``, ``title`` and ``caption``.

    Examples
    --------
    >>> import json
    >>> from photogeom.lab.render.plotly import frame_payload
    >>> from photogeom.lab.sheets import get_sheet
    >>> frame = json.loads(frame_payload(get_sheet("perspective").draw({"scene": "box"})))
    >>> sorted(frame)
    ['caption', 'data', 'layout', 'readouts', 'title']
    >>> frame["readouts"][0]["title"], len(frame["data"])
    ('View camera', 1)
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
        dense_markers=dense_markers,
        inline_rasters=inline_rasters,
    )
    fig["title"] = drawing.title
    fig["caption"] = drawing.caption
    fig["readouts"] = readouts(drawing)
    if extra:
        fig.update(extra)
    return orjson.dumps(fig, option=orjson.OPT_SERIALIZE_NUMPY)


def figure(drawing: Drawing, *, title: bool = True) -> Any:
    """The Drawing as a ``plotly.graph_objects.Figure`` (for notebooks and scripts).

    Examples
    --------
    >>> from photogeom.lab.render.plotly import figure
    >>> from photogeom.lab.sheets import get_sheet
    >>> fig = figure(get_sheet("perspective").draw({"scene": "box"}))
    >>> type(fig).__name__, fig.layout.title.text
    ('Figure', 'Perspective view')
    """
    import plotly.graph_objects as go  # lazy: the lab's hot path never needs it

    return go.Figure(figure_dict(drawing, title=title))


def show(sheet: Sheet | str, **params: object) -> Any:
    """Draw a sheet (by name or object) with these parameters and return the figure.

    In a notebook the returned figure displays itself as an interactive Plotly figure;
    elsewhere call its ``.show()``. Unknown parameter names and bad values raise
    InputError, as everywhere in the lab.

    Examples
    --------
    >>> from photogeom.lab.render.plotly import show
    >>> fig = show("perspective", scene="box", view_kappa=40)
    >>> len(fig.data)
    2
    """
    if isinstance(sheet, str):
        sheet = registry.get_sheet(sheet)
    if not isinstance(sheet, Sheet):
        raise InputError(f"expected a sheet or a sheet name, got {type(sheet).__name__}")
    return figure(sheet.draw(params))
