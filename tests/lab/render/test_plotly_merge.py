"""photogeom.lab.render.plotly: neighbouring items of one look merge into one trace, the raster
key is cheap for frozen arrays; the cameras sheet draws its small copies lean.

Merging must not change the picture: the merged trace holds the same coordinates in the
same order (NaN breaks between polylines), the same colour for every point, and items of
another look in between keep their place in the painting order.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.core.camera import project_polylines
from photogeom.lab.drawing import Drawing, Panel, Points, Polyline, Style
from photogeom.lab.render.plotly import RasterStore, figure_dict
from photogeom.lab.scenes import get_scene
from photogeom.lab.scenes.base import coarse_grid, drop_collinear
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.cameras import _vertical_projection_lines, camera_from_params


def _drawing(items: tuple) -> Drawing:
    panel = Panel(key="p", title="p", kind="overview", items=items)
    return Drawing(title="t", panels=(panel,), caption="")


def _xy(trace: dict) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in trace[k]] for k in "xy"]).T


def test_points_of_one_marker_merge_with_a_colour_array():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 2)), rng.normal(size=(3, 2))
    pa = Points(a, Style(color="#ff0000", marker="circle", width=0.0, size=3), "pts")
    pb = Points(b, Style(color="#00ff00", marker="circle", width=0.0, size=3), "pts")
    fig = figure_dict(_drawing((pa, pb)))
    (trace,) = fig["data"]
    np.testing.assert_allclose(_xy(trace), np.vstack([a, b]), atol=1e-4)  # 1e-5 of the span
    assert trace["marker"]["color"] == ["#ff0000"] * 5 + ["#00ff00"] * 3
    assert trace["hoverinfo"] == "name" and "hovertext" not in trace
    go.Figure(fig)  # plotly's schema accepts the colour array


def test_lines_of_one_style_merge_and_other_items_keep_their_place():
    s = Style(color="#123456", width=1.0)
    one = Polyline([[0, 0], [1, 1]], s, "one")
    two = Polyline([[2, 0], [3, 1], [4, 0]], s, "two")
    wide = Polyline([[0, 1], [1, 0]], Style(color="#123456", width=3.0), "wide")
    three = Polyline([[5, 5], [6, 6]], s, "three")
    fig = figure_dict(_drawing((one, two, wide, three)))
    assert [t["name"] for t in fig["data"]] == ["one", "wide", "three"]
    merged = fig["data"][0]
    expect = np.array([[0, 0], [1, 1], [np.nan, np.nan], [2, 0], [3, 1], [4, 0]], float)
    np.testing.assert_array_equal(np.isnan(_xy(merged)), np.isnan(expect))
    np.testing.assert_allclose(_xy(merged)[~np.isnan(expect[:, 0])], expect[[0, 1, 3, 4, 5]])
    # names differ: hover text per vertex (the break takes the next name)
    assert merged["hovertext"] == ["one", "one", "two", "two", "two", "two"]
    go.Figure(fig)


def test_filled_polylines_and_different_markers_stay_apart():
    fill = Style(color="#000000", width=1.0, fill="#ff000055")
    a = Polyline([[0, 0], [1, 0], [0, 1], [0, 0]], fill)
    b = Polyline([[2, 0], [3, 0], [2, 1], [2, 0]], fill)
    c = Points([[0, 0]], Style(marker="circle", width=0.0, size=3))
    d = Points([[1, 1]], Style(marker="square", width=0.0, size=3))
    assert len(figure_dict(_drawing((a, b, c, d)))["data"]) == 4


COLOURED = st.tuples(st.integers(1, 6), st.sampled_from(["#aa0000", "#00aa00"]))


@settings(max_examples=30, deadline=None)
@given(st.lists(COLOURED, min_size=1, max_size=8))
def test_merged_points_keep_every_point_and_its_colour(spec):
    rng = np.random.default_rng(len(spec))
    items = tuple(
        Points(rng.normal(size=(n, 2)), Style(color=c, marker="circle", width=0.0, size=2))
        for n, c in spec
    )
    (trace,) = figure_dict(_drawing(items))["data"]
    colors = trace["marker"]["color"]
    expect = [c for n, c in spec for _ in range(n)]
    assert (colors if isinstance(colors, list) else [colors] * len(expect)) == expect
    np.testing.assert_allclose(
        _xy(trace), np.vstack([it.points for it in items]), atol=1e-4 * 10
    )  # rounding to 1e-5 of the span (span < 10 for these normals)


def test_raster_key_by_identity_for_frozen_arrays_only():
    store = RasterStore(capacity=4)
    img = np.zeros((4, 4, 3), np.uint8)
    img.flags.writeable = False
    key = store.put(img)
    assert store.put(img) == key == RasterStore.key(img)
    live = np.zeros((4, 4, 3), np.uint8)
    k1 = store.put(live)
    live[0, 0, 0] = 255  # a writeable array is hashed again
    assert store.put(live) != k1


def test_drop_collinear_keeps_the_picture():
    nan = [np.nan] * 3
    line = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 2, 2], nan, [5, 0, 0], [6, 0, 0]])
    out = drop_collinear(line.astype(float))
    expect = np.array([[0, 0, 0], [2, 2, 2], [3, 2, 2], nan, [5, 0, 0], [6, 0, 0]])
    np.testing.assert_array_equal(out, expect)


def test_cameras_vertical_projection_is_the_full_grid_with_end_points_only():
    scene = get_scene("dtm")
    flat = _vertical_projection_lines("dtm", 12.5)
    parts = np.isnan(flat[:, 0]).sum() + 1
    assert parts == 82 and len(flat) == 82 * 2 + 81  # 41 rows + 41 columns, 2 ends each
    # every node of the DTM lies on one of these lines, at height 12.5 m
    nodes = scene.points[:, :2]
    ends = flat[~np.isnan(flat[:, 0])].reshape(-1, 2, 3)
    on_row = np.isclose(nodes[:, None, 1], ends[None, :, 0, 1]) & np.isclose(
        ends[None, :, 0, 1], ends[None, :, 1, 1]
    )
    assert on_row.any(axis=1).all()
    assert np.all(flat[~np.isnan(flat[:, 2]), 2] == 12.5)


def test_cameras_coarse_grid_and_image_plane_copy():
    lines = get_scene("dtm").layers[0].lines
    coarse = coarse_grid(lines)
    assert len(coarse) == 42 * 22 - 1  # 21 rows and 21 columns of 21 nodes
    full_nodes = {tuple(p) for p in lines[~np.isnan(lines[:, 0])]}
    assert {tuple(p) for p in coarse[~np.isnan(coarse[:, 0])]} <= full_nodes
    sheet = get_sheet("cameras")
    params = sheet.resolve({})
    drawing = sheet.draw(params)
    names = {it.name: it for it in drawing.panel("overview").items}
    assert len(names["image 1"].points) == len(coarse)
    # the photo panels keep every grid line, exactly the core camera's projection
    cam = camera_from_params(params, 1)
    obj = next(it for it in drawing.panel("image_1").items if it.name == "object")
    np.testing.assert_array_equal(obj.points, project_polylines(cam, lines, clip=True))
    assert "every second line" in drawing.caption
