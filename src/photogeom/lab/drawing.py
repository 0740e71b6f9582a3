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
    "Style",
    "Table",
    "join_polylines",
]

Dash = Literal["solid", "dash", "dot", "dashdot"]

#: "overview": a 3-D scene seen through the view camera; "image": photo coordinates of a
#: camera; "map": a plan or map; "plot": any x-y graph; "readout": tables only.
PANEL_KINDS = ("overview", "image", "map", "plot", "readout")


@dataclass(frozen=True)
class Style:
    """How an item looks. Colours are CSS strings ("#d62728", "red", "rgba(0,0,0,0.5)")."""

    color: str = "#1f4e79"
    width: float = 1.5
    dash: Dash = "solid"
    marker: str | None = None  # "circle", "square", "cross", "x", "diamond", "triangle-up"
    size: float = 6.0
    opacity: float = 1.0
    fill: str | None = None  # fill colour for closed polylines, None = no fill


@dataclass(frozen=True, eq=False)
class Polyline:
    """Connected line parts; shape (N, 2), NaN rows separate parts."""

    points: FloatArray
    style: Style = field(default_factory=Style)
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "points", as_array(self.points, "polyline points", (2,), finite=False)
        )


@dataclass(frozen=True, eq=False)
class Points:
    """Unconnected markers, shape (N, 2); NaN rows are skipped."""

    points: FloatArray
    style: Style = field(default_factory=lambda: Style(marker="circle", width=0.0))
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", as_array(self.points, "points", (2,), finite=False))


@dataclass(frozen=True)
class Label:
    """A text at a position; ``anchor`` as in matplotlib ("left", "center", "right")."""

    position: tuple[float, float]
    text: str
    style: Style = field(default_factory=lambda: Style(color="#222222", size=11.0))
    anchor: Literal["left", "center", "right"] = "left"


@dataclass(frozen=True, eq=False)
class Raster:
    """An image: uint8 array (H, W) grey or (H, W, 3) RGB; row 0 is the top.

    ``extent`` = (x_left, x_right, y_bottom, y_top) in panel units.
    """

    image: NDArray[np.uint8]
    extent: tuple[float, float, float, float]
    name: str = ""
    opacity: float = 1.0


@dataclass(frozen=True)
class Table:
    """A read-out: a header row and rows of already-formatted strings."""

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
    """What a sheet draws for one set of parameters."""

    title: str
    panels: tuple[Panel, ...]
    caption: str = ""

    def panel(self, key: str) -> Panel:
        """The panel with this key (KeyError names the keys there are)."""
        for p in self.panels:
            if p.key == key:
                return p
        raise KeyError(f"no panel {key!r}; panels are {', '.join(p.key for p in self.panels)}")


def join_polylines(parts: list[ArrayLike]) -> FloatArray:
    """Join arrays of shape (N_i, D) into one, separated by NaN rows (for one trace); D is
    taken from the first non-empty part (2 when there is none)."""
    dims = [np.shape(p)[-1] for p in parts if np.size(p)]
    return join_parts(parts, dims[0] if dims else 2)
