"""Read-out tables for the matplotlib renderer, sized from their content.

A :class:`TableBlock` is an artist that lays out one or more :class:`~photogeom.lab.drawing.Table`
s when it is drawn, in the display units of whatever renderer draws it (pixels for PNG,
points for SVG and PDF): every column is as wide as its widest text plus a padding, the
font size is the largest (up to ``max_font`` points) at which the whole block fits its
region of the axes, and no text leaves its cell. Text widths are measured once, in em
(multiples of the font size), with the Agg renderer at 72 dpi, so the layout is the same
in every output format.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import RendererAgg
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.text import Text
from matplotlib.transforms import Bbox, IdentityTransform

from photogeom.lab.drawing import Table

__all__ = ["FONT_FAMILY", "MIN_FONT", "TableBlock", "block_size", "text_width", "wrap"]

FONT_FAMILY = "DejaVu Sans"
#: Smallest font size (points) a table shrinks to before its cells clip their text.
MIN_FONT = 7.0
_PAD = 0.5  # cell padding left and right, em
_ROW = 1.55  # row height, em
_GAP = 0.9  # between stacked tables, em
_TITLE = 1.5  # a table title line, em
_EDGE = "#c8c8c8"
_HEAD = "#eef1f5"


@lru_cache(maxsize=1)
def _renderer() -> RendererAgg:
    return RendererAgg(8, 8, 72)


@lru_cache(maxsize=8192)
def text_width(text: str, bold: bool = False) -> float:
    """Width of one line of text in em (multiples of the font size), figure font."""
    if not text:
        return 0.0
    prop = FontProperties(family=FONT_FAMILY, size=100.0, weight="bold" if bold else "normal")
    w, _, _ = _renderer().get_text_width_height_descent(text, prop, ismath=False)
    return float(w) / 100.0


def wrap(text: str, width_pt: float, size: float, bold: bool = False) -> list[str]:
    """Greedy word wrap of ``text`` to lines at most ``width_pt`` points wide at ``size``."""
    lines: list[str] = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split():
            candidate = f"{line} {word}" if line else word
            if line and text_width(candidate, bold) * size > width_pt:
                lines.append(line)
                line = word
            else:
                line = candidate
        lines.append(line)
    return lines


_SAFETY = 1.05  # Agg's hinting widens small text a little
_LEAD = 1.2  # line spacing inside a wrapped cell, em
_BASELINE = 0.36  # baseline below the middle of a line: half the cap height, em
_WRAP_BELOW = 9.0  # wrap cells rather than shrink the font below this size, points


@dataclass(frozen=True)
class _Metrics:
    cells: tuple[tuple[str, ...], ...]  # header first; wrapped cells hold "\n"
    columns: tuple[float, ...]  # em, padding included
    rows: tuple[float, ...]  # em, header first
    width: float  # em
    height: float  # em
    title: bool


def _cell_width(text: str, bold: bool) -> float:
    return max((text_width(line, bold) for line in text.split("\n")), default=0.0) * _SAFETY


def _metrics(table: Table, title: bool, limits: tuple[float, ...] = ()) -> _Metrics:
    """Column widths, row heights and cell texts, each column wrapped to ``limits`` (em)."""
    n = max(len(table.columns), max((len(r) for r in table.rows), default=0), 1)
    raw = [
        tuple(r[j] if j < len(r) else "" for j in range(n)) for r in (table.columns, *table.rows)
    ]
    cells = []
    for i, row in enumerate(raw):
        out = []
        for j, text in enumerate(row):
            limit = limits[j] if j < len(limits) else math.inf
            if math.isfinite(limit) and _cell_width(text, i == 0) > limit - 2 * _PAD:
                text = "\n".join(wrap(text, (limit - 2 * _PAD) / _SAFETY, 1.0, bold=i == 0))
            out.append(text)
        cells.append(tuple(out))
    widths = tuple(
        max(_cell_width(row[j], i == 0) for i, row in enumerate(cells)) + 2 * _PAD for j in range(n)
    )
    heights = tuple(_ROW + _LEAD * max(c.count("\n") for c in row) for row in cells)
    show = title and bool(table.title)
    width = max(sum(widths), text_width(table.title, True) + _PAD if show else 0.0)
    height = sum(heights) + (_TITLE if show else 0.0)
    return _Metrics(tuple(cells), widths, heights, width, height, show)


def _fit(table: Table, title: bool, width_em: float) -> _Metrics:
    """The table, its widest columns wrapped at spaces until it is at most ``width_em``."""
    m = _metrics(table, title)
    limits = list(m.columns)
    for _ in range(40):
        if m.width <= width_em:
            break
        j = int(np.argmax(limits))
        words = [w for row in m.cells for w in row[j].split()] if m.cells else []
        floor = max((text_width(w, True) for w in words), default=0.0) * _SAFETY + 2 * _PAD
        target = max(floor, limits[j] - (m.width - width_em), 0.75 * limits[j])
        if target >= limits[j] - 1e-9:
            break
        limits[j] = target
        m = _metrics(table, title, tuple(limits))
    return m


def _stack(tables: tuple[Table, ...], width_em: float = math.inf) -> list[_Metrics]:
    return [_fit(t, len(tables) > 1, width_em) for t in tables]


def block_size(tables: tuple[Table, ...], font: float) -> tuple[float, float]:
    """Natural (width, height) in inches of the stacked tables at ``font`` points."""
    mets = _stack(tables)
    if not mets:
        return 0.0, 0.0
    width = max(m.width for m in mets)
    height = sum(m.height for m in mets) + _GAP * (len(mets) - 1)
    return width * font / 72.0, height * font / 72.0


class TableBlock(Artist):
    """Tables stacked in a region of an axes, sized from their content at draw time.

    Parameters
    ----------
    tables : tuple of Table
    region : (x0, y0, width, height)
        The area the block may use, in axes fractions.
    max_font : float
        Largest font size in points.
    stretch : bool
        Widen each table to the region's width (the last column takes the extra), as in a
        read-out panel; otherwise tables keep their natural width.
    anchor : "top-left" or "bottom-right"
        Where a block smaller than its region sits.
    """

    def __init__(
        self,
        tables: tuple[Table, ...],
        region: tuple[float, float, float, float],
        *,
        max_font: float,
        stretch: bool,
        anchor: str = "top-left",
    ) -> None:
        super().__init__()
        self.tables = tables
        self.region = region
        self.max_font = max_font
        self.stretch = stretch
        self.anchor = anchor
        self.set_in_layout(False)
        self.set_zorder(5)
        self.font = max_font  # the size chosen at the last draw (for tests and callers)
        #: (text, cell) pairs of the last draw: each cell's Text and its box, display units
        self.cells: list[tuple[Text, Bbox]] = []

    def _child(self, artist: Any, renderer: Any) -> None:
        artist.set_figure(self.get_figure(root=False))
        artist.set_transform(IdentityTransform())
        artist.draw(renderer)

    def draw(self, renderer: Any) -> None:
        if not self.get_visible() or not self.tables or self.axes is None:
            return
        box = self.axes.get_window_extent(renderer)
        rx, ry, rw, rh = self.region
        x0, y0 = box.x0 + rx * box.width, box.y0 + ry * box.height
        w, h = rw * box.width, rh * box.height
        px = float(renderer.points_to_pixels(1.0))  # display units per point
        mets = _stack(self.tables)
        width_em = max(m.width for m in mets)
        height_em = sum(m.height for m in mets) + _GAP * (len(mets) - 1)
        font = min(self.max_font, w / (width_em * px), h / (height_em * px))
        if w / (width_em * px) < min(_WRAP_BELOW, self.max_font):  # too wide: wrap cells
            # the largest font (bisection) whose table, wrapped to the width, fits the height
            def fits(size: float) -> bool:
                trial = _stack(self.tables, w / (size * px))
                tall = sum(m.height for m in trial) + _GAP * (len(trial) - 1)
                return tall * size * px <= h

            lo, hi = MIN_FONT, max(min(_WRAP_BELOW, self.max_font), MIN_FONT)
            if fits(hi):
                lo = hi
            for _ in range(8 if lo < hi else 0):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fits(mid) else (lo, mid)
            font = lo
            mets = _stack(self.tables, w / (font * px))
        font = max(font, MIN_FONT)
        self.font = font
        self.cells = []
        em = font * px
        top = y0 + h if self.anchor == "top-left" else y0 + min(h, height_em * em)
        for table, m in zip(self.tables, mets, strict=True):
            top = self._draw_table(renderer, table, m, x0, w, top, em, font) - _GAP * em

    def _draw_cells(
        self,
        renderer: Any,
        m: _Metrics,
        cols: list[float],
        heights: list[float],
        corner: tuple[float, float],
        em: float,
        font: float,
    ) -> list[float]:
        """Draw the cells' text, row by row from the top-left ``corner`` (display units),
        clipped to each cell; return the rows' edges from the top down."""
        x0, top = corner
        edges = [top]
        for i, row in enumerate(m.cells):
            row_top, row_h = edges[-1], heights[i]
            x = x0
            for j, cw in enumerate(cols):
                cell = Bbox.from_bounds(x, row_top - row_h, cw, row_h)
                lines = row[j].split("\n") if row[j] and em >= 1.5 else []  # none < 1.5 px
                for k, line in enumerate(lines):
                    # one Text per line on its own baseline: vector and raster backends
                    # agree on baselines, not on the tops of text boxes
                    t = Text(
                        x + _PAD * em,
                        row_top - (0.5 * _ROW + _BASELINE + _LEAD * k) * em,
                        line,
                        fontsize=font,
                        fontweight="bold" if i == 0 else "normal",
                        fontfamily=FONT_FAMILY,
                        color="#1a1a1a",
                        va="baseline",
                        ha="left",
                        parse_math=False,
                    )
                    t.set_clip_box(cell)
                    self._child(t, renderer)
                    self.cells.append((t, cell))
                x += cw
            edges.append(row_top - row_h)
        return edges

    def _draw_table(
        self,
        renderer: Any,
        table: Table,
        m: _Metrics,
        x0: float,
        avail: float,
        top: float,
        em: float,
        font: float,
    ) -> float:
        cols = [c * em for c in m.columns]
        natural = sum(cols)
        if natural > avail:  # even the smallest font is too wide: narrow every column
            cols = [c * avail / natural for c in cols]
        elif self.stretch:
            cols[-1] += avail - natural
        width = sum(cols)
        if self.anchor == "bottom-right":
            x0 = x0 + avail - width
        if m.title:
            if em >= 1.5:
                self._child(
                    Text(
                        x0,
                        top - 0.5 * _TITLE * em,
                        table.title,
                        fontsize=font,
                        fontweight="bold",
                        fontfamily=FONT_FAMILY,
                        va="center",
                        ha="left",
                        parse_math=False,
                    ),
                    renderer,
                )
            top -= _TITLE * em
        heights = [r * em for r in m.rows]
        total = sum(heights)
        bottom = top - total
        self._child(
            Rectangle((x0, bottom), width, total, facecolor="white", edgecolor="none"), renderer
        )
        self._child(
            Rectangle((x0, top - heights[0]), width, heights[0], facecolor=_HEAD, edgecolor="none"),
            renderer,
        )
        edges = self._draw_cells(renderer, m, cols, heights, (x0, top), em, font)
        for y in edges:
            self._child(Line2D([x0, x0 + width], [y, y], color=_EDGE, linewidth=0.8), renderer)
        xs = [x0]
        for cw in cols:
            xs.append(xs[-1] + cw)
        for x in xs:
            self._child(Line2D([x, x], [bottom, top], color=_EDGE, linewidth=0.8), renderer)
        return bottom
