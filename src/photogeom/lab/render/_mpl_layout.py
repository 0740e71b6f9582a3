"""The panel layout of the matplotlib figures: an overview on the left with the other
pictures and the read-outs beside it, or a grid with the read-outs in a right column."""

from __future__ import annotations

import math

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec, SubplotSpec

from photogeom.lab.drawing import Panel, Table
from photogeom.lab.render._mpl_table import block_size

__all__ = ["TABLE_FONT", "is_readout", "layout", "tables"]

TABLE_FONT = 12.0  # largest read-out font, points


def tables(panel: Panel) -> tuple[Table, ...]:
    """The panel's tables, in order."""
    return tuple(it for it in panel.items if isinstance(it, Table))


def is_readout(panel: Panel) -> bool:
    """A read-out panel, or one that holds tables only."""
    items = panel.items
    return panel.kind == "readout" or (bool(items) and all(isinstance(it, Table) for it in items))


def layout(
    fig: Figure, panels: tuple[Panel, ...], width: float, height: float
) -> tuple[list[Axes], list[float]]:
    """One Axes per panel, in the order of ``panels``, and each panel's width in inches.

    ``width`` x ``height`` (inches) is the area the panels share. Read-out columns are as
    wide as their tables need at the largest table font (between a fifth and two fifths of
    the width); a read-out beside other pictures gets the height its rows need.
    """
    pictures = [i for i, p in enumerate(panels) if not is_readout(p)]
    readouts = [i for i, p in enumerate(panels) if is_readout(p)]
    need = {i: block_size(tables(panels[i]), TABLE_FONT) for i in readouts}
    table_w = max((need[i][0] for i in readouts), default=0.0) + 0.1
    specs: dict[int, SubplotSpec] = {}
    widths: dict[int, float] = {}
    if pictures and panels[pictures[0]].kind == "overview":
        side = pictures[1:] + readouts
        if not side:
            specs[pictures[0]] = GridSpec(1, 1, figure=fig)[0, 0]
            widths[pictures[0]] = width
        else:
            _overview_layout(fig, panels, pictures[0], side, need, width, height, specs, widths)
    else:
        n = max(len(pictures), 1)
        cols = n if n <= 3 else math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        side_w = min(max(table_w, 0.2 * width), 0.4 * width) if readouts else 0.0
        pic_w = (width - side_w) / cols
        ratios = [1.0] * cols + ([side_w / pic_w] if readouts else [])
        n_rows = max(rows, len(readouts), 1)
        gs = GridSpec(n_rows, len(ratios), figure=fig, width_ratios=ratios)
        for k, i in enumerate(pictures):
            specs[i] = gs[k // cols, k % cols]
            widths[i] = pic_w
        for row, i in enumerate(readouts):
            specs[i] = gs[:, cols] if len(readouts) == 1 else gs[row, cols]
            widths[i] = side_w
    axes = [fig.add_subplot(specs[i]) for i in range(len(panels))]
    return axes, [widths[i] for i in range(len(panels))]


_TITLE_H = 0.35  # a panel title, inches
_AXIS_H = 0.55  # tick labels and axis title under a framed picture, inches
_MIN_PIC = 0.9  # smallest picture height beside a read-out, inches


def _overview_layout(
    fig: Figure,
    panels: tuple[Panel, ...],
    overview: int,
    side: list[int],
    need: dict[int, tuple[float, float]],
    width: float,
    height: float,
    specs: dict[int, SubplotSpec],
    widths: dict[int, float],
) -> None:
    """The overview on the left, the other pictures and the read-outs beside it.

    The read-outs share the pictures' column when their rows fit there at 8 points or more
    with every picture at least ``_MIN_PIC`` high; otherwise they get a third column. The
    grid's height ratios are those of the axes without their titles and tick labels (as
    constrained layout keeps them).
    """
    readouts = [i for i in side if i in need]
    pics = [i for i in side if i not in need]
    table_w = max((need[i][0] for i in readouts), default=0.0) + 0.1
    margins = {i: _TITLE_H + (_AXIS_H if panels[i].frame and i not in need else 0.0) for i in side}
    rows_h = sum(need[i][1] for i in readouts) / TABLE_FONT  # inches per point of font
    inner = height - sum(margins.values())
    if readouts and pics and inner - 8.0 * rows_h < len(pics) * _MIN_PIC:
        third = min(max(table_w * 10.0 / TABLE_FONT / width, 0.22), 0.35)
        gs = GridSpec(len(pics), 3, figure=fig, width_ratios=[0.68 - third, 0.32, third])
        specs[overview], widths[overview] = gs[:, 0], (0.68 - third) * width
        for row, i in enumerate(pics):
            specs[i], widths[i] = gs[row, 1], 0.32 * width
        column = gs[:, 2].subgridspec(len(readouts), 1) if len(readouts) > 1 else None
        for row, i in enumerate(readouts):
            specs[i] = column[row, 0] if column is not None else gs[:, 2]
            widths[i] = third * width
        return
    frac = 0.4 if not readouts else min(max(table_w / width, 0.4), 0.5)
    # read-out font: 12 points while each picture keeps 2 inches, else down to 10, and
    # below 10 (to 8) only as far as needed to keep the pictures _MIN_PIC high
    font = min(max((inner - len(pics) * 2.0) / max(rows_h, 1e-9), 10.0), TABLE_FONT)
    if inner - font * rows_h < len(pics) * _MIN_PIC:
        font = max((inner - len(pics) * _MIN_PIC) / max(rows_h, 1e-9), 8.0)
    fixed = {i: need[i][1] * font / TABLE_FONT for i in readouts}
    free = inner - sum(fixed.values())
    pic_h = max(free / len(pics), _MIN_PIC) if pics else 0.0
    ratios = [fixed.get(i, pic_h) for i in side]
    if not pics:  # read-outs only: they share the column's height
        ratios = [max(r, inner / len(side)) for r in ratios]
    # squarish pictures side by side when that makes them larger than stacked
    in_row = 2 <= len(pics) <= 3 and all(_squarish(panels[i]) for i in pics)
    if in_row:
        row_free = free + (len(pics) - 1) * (_TITLE_H + _AXIS_H)  # one row of margins
        stacked = min(pic_h, frac * width)
        side_by_side = min(row_free, frac * width / len(pics) - _AXIS_H)
        in_row = side_by_side > 1.15 * stacked
    if in_row:
        rows = [pics, *([i] for i in readouts)]
        ratios = [row_free, *(fixed[i] for i in readouts)]
        gs = GridSpec(len(rows), 2, figure=fig, width_ratios=[1 - frac, frac], height_ratios=ratios)
        specs[overview], widths[overview] = gs[:, 0], (1 - frac) * width
        cells = gs[0, 1].subgridspec(1, len(pics))
        for k, i in enumerate(pics):
            specs[i], widths[i] = cells[0, k], frac * width / len(pics)
        for row, i in enumerate(readouts, 1):
            specs[i], widths[i] = gs[row, 1], frac * width
        return
    gs = GridSpec(len(side), 2, figure=fig, width_ratios=[1 - frac, frac], height_ratios=ratios)
    specs[overview], widths[overview] = gs[:, 0], (1 - frac) * width
    for row, i in enumerate(side):
        specs[i], widths[i] = gs[row, 1], frac * width


def _squarish(panel: Panel) -> bool:
    """An equal-aspect picture with fixed ranges about as high as wide (0.67 to 1.5)."""
    if not panel.equal_aspect or panel.x_range is None or panel.y_range is None:
        return False
    dx = abs(panel.x_range[1] - panel.x_range[0])
    dy = abs(panel.y_range[1] - panel.y_range[0])
    return dy > 0 and 0.67 <= dx / dy <= 1.5
