"""photogeom.lab.render.plotly: Drawing -> Plotly figure dict, frame payload, notebook figure.

The figure dicts are checked against plotly's own schema (``plotly.graph_objects.Figure``
validates every property and refuses unknown ones), for the demo sheet and for every
sheet of the registry at its defaults.
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import orjson
import plotly.graph_objects as go
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lab_support import DEMO, RASTER, registry_with_demo, sheets_with_demo
from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing, Panel, Polyline
from photogeom.lab.render.plotly import (
    RASTERS,
    RasterStore,
    figure,
    figure_dict,
    frame_payload,
    grid_shape,
    show,
)


def test_grid_shape():
    assert [grid_shape(n) for n in (1, 2, 3, 4, 5, 6)] == [
        (1, 1),
        (1, 2),
        (1, 3),
        (2, 2),
        (2, 3),
        (2, 3),
    ]


def test_demo_traces_axes_and_raster():
    drawing = DEMO.draw()
    fig = figure_dict(drawing)
    data, layout = fig["data"], fig["layout"]
    scatter = [t for t in data if t["type"] == "scatter"]
    # overview: polyline, points, label trace; plan: raster corners, polyline; readout: table.
    assert len(scatter) == 5
    assert [t["type"] for t in data].count("table") == 1
    assert all(t["type"] != "scattergl" for t in data)
    box = drawing.panel("overview").items[0]
    trace = data[0]
    assert trace["mode"] == "lines" and trace["xaxis"] == "x" and trace["yaxis"] == "y"
    gaps = [i for i, v in enumerate(trace["x"]) if v is None]
    assert gaps == list(np.flatnonzero(np.isnan(box.points[:, 0])))
    # Equal aspect on both picture panels; the overview has no frame.
    assert layout["yaxis"]["scaleanchor"] == "x" and layout["yaxis2"]["scaleanchor"] == "x2"
    assert layout["xaxis"]["showticklabels"] is False and layout["xaxis2"]["showticklabels"]
    assert layout["xaxis2"]["title"]["text"] == "X [m]"
    (image,) = layout["images"]
    assert image["xref"] == "x2" and image["source"].startswith("data:image/png;base64,")
    assert (image["x"], image["y"], image["sizex"], image["sizey"]) == (-24.0, 16.0, 48.0, 32.0)
    titles = [a["text"] for a in layout["annotations"]]
    assert titles == ["<b>Overview</b>", "<b>Plan</b>", "<b>Read-out</b>"]
    # Panel domains do not overlap.
    xs = sorted(layout[k]["domain"] for k in ("xaxis", "xaxis2"))
    assert xs[0][1] < xs[1][0]


def drawn_segments(trace: dict) -> set[frozenset[tuple[float, float]]]:
    """The segments a line trace draws, unordered, zero-length ones left out."""
    xy = [
        None if x is None or y is None or x != x or y != y else (round(x, 4), round(y, 4))
        for x, y in zip(trace["x"], trace["y"], strict=True)
    ]
    return {
        frozenset((p, q))
        for p, q in itertools.pairwise(xy)
        if p is not None and q is not None and p != q
    }


def test_payload_matches_dict_within_rounding():
    drawing = DEMO.draw({"kappa": 123.4567})
    full = figure_dict(drawing, with_readouts=False, raster_url="/r/")
    compact = orjson.loads(frame_payload(drawing, {"extra": 1}, raster_url="/r/"))
    assert compact["extra"] == 1 and compact["caption"] == drawing.caption
    assert compact["layout"] == full["layout"]
    source = compact["layout"]["images"][0]["source"]
    # the pixels' digest, then (for a first sight of these pixels) the drawing's recipe
    assert re.fullmatch(rf"/r/{RASTERS.key(RASTER)}(-[A-Za-z0-9_-]+)?\.png", source)
    assert RASTERS.get(source[3:-4]).startswith(b"\x89PNG")
    assert RASTERS.get(RASTERS.key(RASTER)).startswith(b"\x89PNG")
    assert "table" not in [t["type"] for t in compact["data"]]
    assert compact["readouts"] == [
        {
            "key": "readout",
            "title": "Read-out",
            "tables": [
                {
                    "title": "Parameters",
                    "columns": ["quantity", "value"],
                    "rows": [["kappa", "123.457°"], ["D", "80.0 m"]],
                }
            ],
        }
    ]
    for a, b in zip(full["data"], compact["data"], strict=True):
        assert a.keys() == b.keys()
        if a["type"] != "scatter" or a["mode"] == "text":
            continue
        # Both rounded to 1e-5 of the panel span (~1e-4 units here): the same segments
        # are drawn.
        assert drawn_segments(b) == drawn_segments(a)
        if a["mode"] != "lines":
            assert b["x"] == a["x"] and b["y"] == a["y"]
    box = drawing.panel("overview").items[0].points[:, :2]
    box_trace = {"x": box[:, 0].round(4).tolist(), "y": box[:, 1].round(4).tolist()}
    assert drawn_segments(compact["data"][0]) == drawn_segments(box_trace)  # 1e-4 m quantum


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.one_of(st.none(), st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))),
        min_size=1,
        max_size=60,
    )
)
def test_payload_nan_gaps_become_null(rows):
    pts = np.array([(math.nan, math.nan) if r is None else r for r in rows], dtype=float)
    drawing = Drawing("t", (Panel("p", "p", "plot", (Polyline(pts),)),))
    # every vertex (the simplified payload is tested in test_render_simplify.py)
    trace = orjson.loads(frame_payload(drawing, simplify_px=None))["data"][0]
    finite = np.isfinite(pts[:, 0])
    assert [v is None for v in trace["x"]] == list(~finite)
    span = np.ptp(pts[finite], axis=0).max() if finite.any() else 1.0
    if span == 0:  # one distinct point: 1e-5 of its size
        span = np.abs(pts[finite]).max() if finite.any() else 1.0
    got = np.array([v for v in trace["x"] if v is not None])
    # Rounded to at most 1e-5 of the span (spans below 1e-12 are rounded to 12 decimals).
    np.testing.assert_allclose(got, pts[finite, 0], rtol=0, atol=max(span * 1e-5, 1e-12))


@pytest.mark.parametrize("sheet", sheets_with_demo(), ids=lambda s: s.name)
def test_every_sheet_is_a_valid_plotly_figure(sheet):
    fig = figure(sheet.draw())  # go.Figure validates every property
    assert isinstance(fig, go.Figure)
    assert len(fig.data) >= 1
    assert fig.layout.title.text == sheet.draw().title


def test_show_by_name_and_errors():
    with registry_with_demo():
        fig = show("labdemo", kappa=10)
        assert "κ = 10°" in fig.layout.title.text
        with pytest.raises(InputError, match="no parameter 'nope'"):
            show("labdemo", nope=1)
        with pytest.raises(InputError, match="unknown sheet"):
            show("no-such-sheet")
    with pytest.raises(InputError, match="expected a photogeom Drawing"):
        figure_dict("not a drawing")  # type: ignore[arg-type]


def test_raster_store_is_keyed_by_pixels_and_bounded():
    store = RasterStore(capacity=2)
    a = np.zeros((4, 5), np.uint8)
    key = store.put(a)
    assert store.put(a.copy()) == key  # same pixels, same key
    b = a.copy()
    b[0, 0] = 1
    assert store.key(b) != key and store.key(a.reshape(5, 4)) != key
    store.put(b)
    store.put(np.ones((2, 2), np.uint8))
    assert store.get(key) is None  # the oldest was evicted
    from PIL import Image

    png = store.get(store.key(b))
    assert png is not None
    image = np.asarray(Image.open(__import__("io").BytesIO(png)))
    np.testing.assert_array_equal(image, b)
