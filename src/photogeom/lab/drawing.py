"""The renderer-neutral picture model.

A :class:`Drawing` is what a sheet's ``draw(params)`` returns: a title, a caption and a
tuple of :class:`Panel` s (the 3-D overview seen by the view camera, image views, maps,
plots, read-outs). A panel holds items — :class:`Polyline`, :class:`Points`,
:class:`Label`, :class:`Raster`, :class:`Table` — in the panel's own 2-D units. No library
types appear here: the same Drawing becomes a Plotly figure in the browser
(``photogeom.lab.render.plotly``) and an SVG/PDF/PNG for slides
(``photogeom.lab.render.matplotlib``).

Polylines and point sets are arrays of shape (N, 2) in which a row of NaN separates parts,
so one item can carry a whole wire frame (one trace, fast to draw).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.polyline import join_parts
from photogeom.core.validation import as_array, check_choice

__all__ = [
    "PANEL_KINDS",
    "Drawing",
    "Item",
    "Label",
    "Panel",
    "Points",
    "Polyline",
    "Raster",
    "Source",
    "Style",
    "Table",
    "join_polylines",
    "squeeze_breaks",
    "steady_range",
]

Dash = Literal["solid", "dash", "dot", "dashdot"]
#: Where a drawing came from: (sheet name, ((parameter, value), ...) that differ from the
#: sheet's defaults). The lab's raster URLs carry it, so that any worker process can
#: redraw a raster it does not hold (see ``photogeom.lab.render.plotly.raster_png``).
Source = tuple[str, tuple[tuple[str, float | str | bool], ...]]

#: "overview": a 3-D scene seen through the view camera; "image": photo coordinates of a
#: camera; "map": a plan or map; "plot": any x-y graph; "readout": tables only.
PANEL_KINDS = ("overview", "image", "map", "plot", "readout")


@dataclass(frozen=True)
class Style:
    """How an item looks. Colours are CSS strings ("#d62728", "red", "rgba(0,0,0,0.5)").

    Parameters
    ----------
    color : str
        Line, marker or text colour.
    width : float
        Line width, points (0 for markers without an outline).
    dash : {"solid", "dash", "dot", "dashdot"}
    marker : str, optional
        "circle", "square", "cross", "x", "diamond" or "triangle-up"; None: no marker.
    size : float
        Marker size or font size, points.
    opacity : float
        0 (invisible) to 1.
    fill : str, optional
        Fill colour of closed polylines; None: no fill.

    Examples
    --------
    >>> from photogeom.lab.drawing import Style
    >>> Style(color="#d62728", dash="dash").width
    1.5
    """

    color: str = "#1f4e79"
    width: float = 1.5
    dash: Dash = "solid"
    marker: str | None = None  # "circle", "square", "cross", "x", "diamond", "triangle-up"
    size: float = 6.0
    opacity: float = 1.0
    fill: str | None = None  # fill colour for closed polylines, None = no fill


@dataclass(frozen=True, eq=False)
class Polyline:
    """Connected line parts in panel units.

    Parameters
    ----------
    points : array-like, shape (N, 2)
        Vertices; a row of NaN separates parts (one item, one trace for a wire frame).
    style : Style
    name : str
        Shown on hover.

    Examples
    --------
    >>> from photogeom.lab.drawing import Polyline
    >>> square = Polyline([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], name="square")
    >>> square.points.shape
    (5, 2)
    """

    points: FloatArray
    style: Style = field(default_factory=Style)
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "points", as_array(self.points, "polyline points", (2,), finite=False)
        )


@dataclass(frozen=True, eq=False)
class Points:
    """Unconnected markers in panel units.

    Parameters
    ----------
    points : array-like, shape (N, 2)
        Marker positions; NaN rows are skipped.
    style : Style
        By default circles without an outline.
    name : str

    Examples
    --------
    >>> from photogeom.lab.drawing import Points
    >>> Points([[0.0, 0.0], [2.0, 1.0]], name="corners").style.marker
    'circle'
    """

    points: FloatArray
    style: Style = field(default_factory=lambda: Style(marker="circle", width=0.0))
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", as_array(self.points, "points", (2,), finite=False))


@dataclass(frozen=True)
class Label:
    """A text at a position in panel units.

    Parameters
    ----------
    position : (float, float)
    text : str
    style : Style
        Colour and font size (``size``, points).
    anchor : {"left", "center", "right"}
        Which end of the text sits at ``position``, as matplotlib's ``ha``.

    Examples
    --------
    >>> from photogeom.lab.drawing import Label
    >>> Label((1.0, 2.0), "P1", anchor="right").style.size
    11.0
    """

    position: tuple[float, float]
    text: str
    style: Style = field(default_factory=lambda: Style(color="#222222", size=11.0))
    anchor: Literal["left", "center", "right"] = "left"


@dataclass(frozen=True, eq=False)
class Raster:
    """An image drawn under a panel's lines.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W) or (H, W, 3)
        Grey or RGB pixels; row 0 is the top.
    extent : (float, float, float, float)
        (x_left, x_right, y_bottom, y_top) in panel units.
    name : str
    opacity : float

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.drawing import Raster
    >>> Raster(np.zeros((2, 3), dtype=np.uint8), (0.0, 3.0, -2.0, 0.0)).image.shape
    (2, 3)
    """

    image: NDArray[np.uint8]
    extent: tuple[float, float, float, float]
    name: str = ""
    opacity: float = 1.0


@dataclass(frozen=True)
class Table:
    """A read-out: a header row and rows of already-formatted strings.

    Parameters
    ----------
    columns : tuple of str
        The header.
    rows : tuple of tuple of str
        One tuple of cells per row.
    title : str

    Examples
    --------
    >>> from photogeom.lab.drawing import Table
    >>> Table(("quantity", "value"), (("c", "153.0 mm"),), "Camera").rows[0][1]
    '153.0 mm'
    """

    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    title: str = ""


Item = Polyline | Points | Label | Raster | Table


@dataclass(frozen=True)
class Panel:
    """One picture of a Drawing.

    Attributes
    ----------
    key : str
        Stable identifier ("overview", "image_left", ...), used by the app and the tests.
    title : str
    kind : str
        One of :data:`PANEL_KINDS`.
    items : tuple of Item
    x_label, y_label : str
        Axis titles with units ("x [mm]").
    equal_aspect : bool
        One unit on x is as long as one unit on y (true for overviews, images, maps).
    x_range, y_range : (float, float) or None
        Fixed axis ranges; None lets the renderer fit the items.
    frame : bool
        Draw axes and ticks (False for overviews, whose coordinates mean nothing).
    background : str
        CSS colour of the plot area.

    Examples
    --------
    >>> from photogeom.lab.drawing import Panel, Polyline
    >>> panel = Panel("map", "A map", "map", (Polyline([[0, 0], [1, 1]]),), "x [m]", "y [m]")
    >>> panel.kind, len(panel.items)
    ('map', 1)
    """

    key: str
    title: str
    kind: str
    items: tuple[Item, ...] = ()
    x_label: str = ""
    y_label: str = ""
    equal_aspect: bool = True
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None
    frame: bool = True
    background: str = "white"

    def __post_init__(self) -> None:
        check_choice(self.kind, "panel kind", PANEL_KINDS)


@dataclass(frozen=True)
class Drawing:
    """What a sheet draws for one set of parameters.

    Parameters
    ----------
    title : str
    panels : tuple of Panel
        The pictures, in the order they are laid out.
    caption : str
        What the pictures show, a paragraph.
    source : (str, tuple of (str, value)), optional
        The sheet and the parameter values that differ from its defaults;
        :meth:`photogeom.lab.sheets.Sheet.draw` fills it in (None: drawn otherwise).

    Examples
    --------
    >>> from photogeom.lab.drawing import Drawing, Panel
    >>> d = Drawing("Demo", (Panel("plot", "A plot", "plot"),), "A caption.")
    >>> d.panel("plot").title
    'A plot'
    """

    title: str
    panels: tuple[Panel, ...]
    caption: str = ""
    source: Source | None = None

    def panel(self, key: str) -> Panel:
        """The panel with this key (KeyError names the keys there are).

        Examples
        --------
        >>> from photogeom.lab.sheets import get_sheet
        >>> drawing = get_sheet("perspective").draw()
        >>> drawing.panel("overview").kind
        'overview'
        """
        for p in self.panels:
            if p.key == key:
                return p
        raise KeyError(f"no panel {key!r}; panels are {', '.join(p.key for p in self.panels)}")


def join_polylines(parts: list[ArrayLike]) -> FloatArray:
    """Join arrays into one, separated by NaN rows (for one trace).

    Parameters
    ----------
    parts : list of array-like, shape (N_i, D)
        D is taken from the first non-empty part (2 when there is none).

    Returns
    -------
    ndarray, shape (sum(N_i) + len(parts) - 1, D)

    Examples
    --------
    >>> from photogeom.lab.drawing import join_polylines
    >>> join_polylines([[[0, 0], [1, 0]], [[2, 2], [3, 3]]])
    array([[ 0.,  0.],
           [ 1.,  0.],
           [nan, nan],
           [ 2.,  2.],
           [ 3.,  3.]])
    """
    dims = [np.shape(p)[-1] for p in parts if np.size(p)]
    return join_parts(parts, dims[0] if dims else 2)


def squeeze_breaks(lines: ArrayLike) -> FloatArray:
    """A polyline (N, D) without repeated, leading and trailing NaN rows: the same
    picture with fewer points for the renderer (a line hidden in part, such as the far
    side of a globe, leaves runs of NaN rows).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.drawing import squeeze_breaks
    >>> nan = [np.nan, np.nan]
    >>> squeeze_breaks([nan, [0.0, 0.0], [1.0, 0.0], nan, nan, nan, [2.0, 2.0], nan])
    array([[ 0.,  0.],
           [ 1.,  0.],
           [nan, nan],
           [ 2.,  2.]])
    """
    arr = np.asarray(lines, dtype=np.float64)
    gap = np.isnan(arr[:, 0])
    keep = ~gap | np.concatenate([[False], ~gap[:-1]])  # a NaN row only after a point
    out = arr[keep]
    return out[: len(out) - 1] if len(out) and np.isnan(out[-1, 0]) else out


def steady_range(low: float, high: float, fraction: float = 0.1) -> tuple[float, float]:
    """``(low, high)`` widened outwards to multiples of a round step (1, 2 or 5 times a
    power of ten, the smallest at least ``fraction`` of the span): an axis range that
    stays the same while what it frames moves a little, so that a held key moves only
    the traces (the lab's fast path) and the range steps now and then. A range that is
    not finite or empty comes back as it is.

    Examples
    --------
    >>> from photogeom.lab.drawing import steady_range
    >>> steady_range(-184.0, 184.0)  # step 50
    (-200.0, 200.0)
    >>> steady_range(-3912.5, -431.0)  # step 500
    (-4000.0, 0.0)
    """
    span = high - low
    if not (np.isfinite(low) and np.isfinite(high) and span > 0 and fraction > 0):
        return low, high
    want = fraction * span
    power = 10.0 ** np.floor(np.log10(want))
    step = next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= want)
    return float(np.floor(low / step) * step) + 0.0, float(np.ceil(high / step) * step) + 0.0
