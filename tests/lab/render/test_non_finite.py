"""The renderers never turn infinity or NaN into an int (issue 15, defect 3: a range that
overflowed gave "cannot convert float infinity to integer" in the Plotly renderer)."""

from __future__ import annotations

import math

import numpy as np
import orjson
import pytest

from photogeom.errors import InputError
from photogeom.lab.app.export import export_bytes
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline
from photogeom.lab.render import matplotlib as mpl_render
from photogeom.lab.render import movie
from photogeom.lab.render.plotly import figure_dict, frame_payload
from photogeom.lab.sheets import get_sheet

INF, NAN = math.inf, math.nan


def overflowed() -> Drawing:
    line = np.array([[0.0, 0.0], [1e308, -1e308], [NAN, NAN], [-1e308, 1e308], [1.0, 2.0]])
    return Drawing(
        "Overflow",
        (
            Panel("plot", "ranges overflowed", "plot", (Polyline(line),), x_range=(-INF, INF)),
            Panel("nan", "NaN range", "plot", (Points([[0.0, 1.0]]),), y_range=(NAN, 1.0)),
            Panel("map", "huge span", "map", (Label((0.0, 0.0), "here"), Polyline(line))),
        ),
    )


def test_plotly_payload_of_an_overflowed_drawing() -> None:
    frame = orjson.loads(frame_payload(overflowed()))
    assert len(frame["data"]) >= 3
    assert figure_dict(overflowed())["layout"]["height"] > 0


@pytest.mark.parametrize("fmt", ["svg", "png"])
def test_matplotlib_export_of_an_overflowed_drawing(fmt: str) -> None:
    body, _ = export_bytes(overflowed(), fmt)
    assert len(body) > 100


def test_subnormal_sigma_exports() -> None:
    # the parallelogram sheet at sigma = 1e-310: frame, export and render all answered 500
    drawing = get_sheet("parallelogram").draw({"sigma": "1e-310"})
    assert orjson.loads(frame_payload(drawing))["title"]
    body, _ = export_bytes(drawing, "svg")
    assert body.lstrip().startswith(b"<?xml") or b"<svg" in body


@pytest.mark.parametrize("bad", [INF, NAN, 1e400, "12", None, 10**400])
def test_frame_sizes_and_counts_refused_without_int_of_infinity(bad: object) -> None:
    drawing = get_sheet("perspective").draw({"scene": "box"})
    with pytest.raises(InputError):
        mpl_render.rgb_frame(drawing, bad, 90)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        movie.sweep_values(get_sheet("perspective"), "view_kappa", 0.0, 1.0, bad)  # type: ignore[arg-type]


def test_movie_bounds() -> None:
    sheet = get_sheet("perspective")
    with pytest.raises(InputError, match="from 1 to 10000"):
        movie.sweep_values(sheet, "view_kappa", 0.0, 1.0, 100_000_000)
    with pytest.raises(InputError, match="GB of memory"):
        movie.write_movie(
            sheet,
            "view_kappa",
            0.0,
            1.0,
            10_000,
            "/tmp/never.gif",
            width=7680,
            height=4320,
            progress=False,
        )
