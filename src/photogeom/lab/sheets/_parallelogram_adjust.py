"""The rectangle adjustment of sheet "parallelogram" made visible (van den Heuvel (1997),
eq. (20) and the adjustment that imposes it).

The rectangularity test of eq. (20) asks whether the measured corners fit a rectangle; the
adjustment answers what imposing the right angle does to them: the minimum-norm
corrections of the eight photo coordinates for which the model's angle at P1 is exactly
90 degrees (:func:`photogeom.parallelogram.impose_rectangle`), with the camera's focal
length, as in the test (with a focal length estimated from the right angle itself, eq. (19),
the model is a rectangle already and every correction is zero). The photo shows each
measured corner joined to the corrected one drawn ``magnify`` times farther away, and the
corrected quadrilateral through those points; a read-out table lists the corrections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from photogeom._typing import FloatArray
from photogeom.errors import PhotogeomError
from photogeom.lab.drawing import Item, Polyline, Style, Table
from photogeom.lab.sheets._parallelogram_model import Solution
from photogeom.lab.sheets.base import Parameter
from photogeom.parallelogram import (
    angle_at_p1,
    distance_ratios_volumetric,
    image_vectors,
    impose_rectangle,
    model_points,
)

__all__ = [
    "ADJUSTMENT_PARAMETERS",
    "RectangleAdjustment",
    "adjust_rectangle",
    "adjustment_items",
    "adjustment_table",
]

_GROUP = "rectangle adjustment"

#: The switch and the magnification of the corrections in the photo.
ADJUSTMENT_PARAMETERS = (
    Parameter(
        "adjust_show",
        "show the rectangle adjustment",
        False,
        kind="bool",
        group=_GROUP,
        help="Draw the corners corrected so that the angle at P1 is 90 degrees (eq. 20 "
        "imposed, with the camera's focal length) and list the corrections.",
    ),
    Parameter(
        "adjust_magnify",
        "corrections drawn magnified",
        1000.0,
        "x",
        1.0,
        1e6,
        50.0,
        group=_GROUP,
        help="The corrected corners are drawn this many times farther from the measured "
        "ones than they are (the corrections are a fraction of a pixel).",
    ),
)

_VECTOR = Style(color="#e377c2", width=2.0)
_ADJUSTED = Style(color="#e377c2", width=1.5, dash="dash")


@dataclass(frozen=True, eq=False)
class RectangleAdjustment:
    """The measured corners, the adjusted ones and the corrections (pixels, y up).

    Attributes
    ----------
    measured, adjusted, corrections : ndarray, shape (4, 2)
        ``corrections = adjusted - measured``; NaN when the adjustment failed.
    focal_length : float
        The camera's focal length used (pixels).
    angle_before_deg, angle_after_deg : float
        The model's angle at P1 (eq. 18) from the measured and the adjusted corners.
    message : str
        Why the adjustment failed ("" when it did not).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> from photogeom.lab.sheets._parallelogram_adjust import adjust_rectangle
    >>> adj = adjust_rectangle(solve(get_sheet("parallelogram").resolve()))
    >>> round(adj.angle_after_deg, 9), adj.corrections.shape
    (90.0, (4, 2))
    """

    measured: FloatArray
    adjusted: FloatArray
    corrections: FloatArray
    focal_length: float
    angle_before_deg: float
    angle_after_deg: float
    message: str = ""


def _angle_deg(photo: FloatArray, focal_length: float) -> float:
    """The model's angle at P1 (van den Heuvel (1997), eqs. (4), (5), (18)), degrees."""
    h = image_vectors(photo, focal_length)
    return math.degrees(float(angle_at_p1(model_points(distance_ratios_volumetric(h), h))))


def adjust_rectangle(sol: Solution) -> RectangleAdjustment:
    """Impose the right angle on the sheet's measured corners (eq. 20), with the camera's
    focal length; a failure (the library's message) gives NaN corrections."""
    c = sol.scene.focal_length
    measured = sol.observed
    before = _angle_deg(measured, c)
    try:
        adjusted, corrections = impose_rectangle(measured, c)
    except PhotogeomError as exc:
        nan = np.full((4, 2), np.nan)
        return RectangleAdjustment(measured, nan, nan, c, before, math.nan, str(exc))
    return RectangleAdjustment(measured, adjusted, corrections, c, before, _angle_deg(adjusted, c))


def adjustment_items(adj: RectangleAdjustment, magnify: float) -> tuple[Item, ...]:
    """The correction vectors (measured corner -> corner + ``magnify`` x correction) and
    the corrected quadrilateral through their tips: two items, one style each."""
    if adj.message:
        return ()
    tips = adj.measured + magnify * adj.corrections
    gap = np.full((4, 1, 2), np.nan)
    vectors = np.concatenate([adj.measured[:, None], tips[:, None], gap], axis=1).reshape(-1, 2)
    return (
        Polyline(vectors, _VECTOR, f"corrections x {magnify:g}"),
        Polyline(
            np.vstack([tips, tips[:1]]), _ADJUSTED, "adjusted rectangle (corrections magnified)"
        ),
    )


def _signed(v: float, digits: int) -> str:
    if not math.isfinite(v):
        return "—"
    text = f"{v:+.{digits}f}"
    return text[1:] if float(text) == 0.0 else text


def adjustment_table(adj: RectangleAdjustment, magnify: float) -> Table:
    """The corrections of the four corners (pixels) and the angle before and after.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> from photogeom.lab.sheets._parallelogram_adjust import adjust_rectangle
    >>> from photogeom.lab.sheets._parallelogram_adjust import adjustment_table
    >>> table = adjustment_table(adjust_rectangle(solve(get_sheet("parallelogram").resolve())), 200)
    >>> table.columns, table.rows[-1][0]
    (('corner', 'v_x [px]', 'v_y [px]', '|v| [px]'), 'angle at P1 (eq. 18)')
    """
    rows: list[tuple[str, str, str, str]] = []
    for i, (vx, vy) in enumerate(adj.corrections):
        rows.append(
            (
                f"P{i + 1}",
                _signed(float(vx), 4),
                _signed(float(vy), 4),
                f"{math.hypot(vx, vy):.4f}" if math.isfinite(vx) else "—",
            )
        )
    after = "—" if adj.message else f"{adj.angle_after_deg:.4f}°"
    rows.append(("angle at P1 (eq. 18)", f"{adj.angle_before_deg:.4f}°", "->", after))
    title = (
        f"Rectangle adjustment (eq. 20 imposed, c = {adj.focal_length:,.1f} px, the camera's): "
        + (f"not possible: {adj.message}" if adj.message else f"corrections, drawn x {magnify:g}")
    )
    return Table(("corner", "v_x [px]", "v_y [px]", "|v| [px]"), tuple(rows), title)
