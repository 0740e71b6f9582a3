"""photogeom.lab.render.simplify: decimation of polylines within a tolerance, and its use at the
edge of the lab's frame payload (photogeom.lab.render.plotly.frame_payload).

The simplified polyline must stay within the tolerance of the original everywhere (both
ways: every original point near the simplified line, every simplified point near the
original), keep every part's ends and every NaN break, and shrink straight runs to their
ends. Distances are checked by brute force against every segment.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import orjson
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing, Panel, Points, Polyline, Style
from photogeom.lab.render.plotly import PANEL_HEIGHT, SIMPLIFY_PX, figure_dict, frame_payload
from photogeom.lab.render.simplify import drop_specks, simplify_polyline
from photogeom.lab.sheets import all_sheets, get_sheet


def parts(points: np.ndarray) -> list[np.ndarray]:
    """The NaN-separated parts (empty parts between adjacent NaN rows dropped)."""
    breaks = np.flatnonzero(~np.isfinite(points).all(axis=1))
    bounds = np.r_[-1, breaks, len(points)]
    return [points[a + 1 : b] for a, b in itertools.pairwise(bounds) if b > a + 1]


def distance_to_polyline(q: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of every point q (M, 2) to the polyline ``line`` (K, 2), one part."""
    if len(line) == 1:
        return np.linalg.norm(q - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("mij,ij->mi", q[:, None, :] - a[None], ab) / np.where(length2 > 0, length2, 1)
    t = np.clip(np.where(length2 > 0, t, 0.0), 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(q[:, None, :] - nearest, axis=2), axis=1)


def samples(line: np.ndarray, per_segment: int = 7) -> np.ndarray:
    """Points along every segment of one part (its vertices included)."""
    if len(line) == 1:
        return line
    t = np.linspace(0.0, 1.0, per_segment)[None, :, None]
    return (line[:-1, None] + t * (line[1:, None] - line[:-1, None])).reshape(-1, 2)


def assert_within(
    original: np.ndarray, simple: np.ndarray, tolerance: float, rounding: float = 0.0
) -> None:
    """Same parts in the same order, same ends (to ``rounding``), Hausdorff distance <=
    tolerance."""
    pa, pb = parts(original), parts(simple)
    assert len(pa) == len(pb)
    for a, b in zip(pa, pb, strict=True):
        np.testing.assert_allclose(b[[0, -1]], a[[0, -1]], rtol=0, atol=rounding)
        slack = tolerance * (1 + 1e-9) + 1e-12 * (1 + np.abs(a).max())
        assert distance_to_polyline(samples(a), b).max() <= slack
        assert distance_to_polyline(samples(b), a).max() <= slack


def assert_drawn_within(
    original: np.ndarray, sent: np.ndarray, tolerance: float, rounding: float = 0.0
) -> None:
    """What ``sent`` draws is within ``tolerance`` of what ``original`` draws, both ways
    (Hausdorff distance of the unions of their parts: specks may be left out), and every
    part end of ``original`` that is not a point is a vertex of ``sent`` (to
    ``rounding``)."""
    pa = [a for a in parts(original) if np.ptp(a, axis=0).max() > 0]
    pb = parts(sent)
    if not pa:
        assert not pb
        return
    vertices = np.concatenate(pb)
    slack = tolerance * (1 + 1e-9) + 1e-12 * (1 + np.abs(original[np.isfinite(original)]).max())
    for a in pa:
        ends = a[[0, -1]]
        gaps = np.abs(ends[:, None, :] - vertices[None]).max(axis=2).min(axis=1)
        assert gaps.max() <= rounding + 1e-12
        near = np.min([distance_to_polyline(samples(a), b) for b in pb], axis=0)
        assert near.max() <= slack
    for b in pb:
        near = np.min([distance_to_polyline(samples(b), a) for a in pa], axis=0)
        assert near.max() <= slack


COORD = st.floats(-1e3, 1e3, allow_nan=False)
ROW = st.one_of(st.none(), st.tuples(COORD, COORD))


def is_subsequence(sub: np.ndarray, rows: np.ndarray) -> bool:
    """The rows of ``sub`` are rows of ``rows`` in the same order (NaN rows equal)."""
    k = 0
    for row in rows:
        if k < len(sub) and np.array_equal(row, sub[k], equal_nan=True):
            k += 1
    return k == len(sub)


@settings(max_examples=200, deadline=None)
@given(st.lists(ROW, min_size=0, max_size=80), st.floats(1e-3, 50.0))
def test_simplified_polyline_stays_within_the_tolerance(rows, tolerance):
    pts = np.array([(math.nan, math.nan) if r is None else r for r in rows], float).reshape(-1, 2)
    out = simplify_polyline(pts, tolerance)
    assert is_subsequence(out, pts)
    assert np.isnan(out[:, 0]).sum() == np.isnan(pts[:, 0]).sum()  # every break kept
    assert_within(pts, out, tolerance)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(0.0, 100.0), min_size=2, max_size=40, unique=True),
    st.floats(-3.0, 3.0),
    st.floats(-50.0, 50.0),
)
def test_straight_runs_shrink_to_their_ends(steps, angle, offset):
    s = np.sort(np.array(steps))
    direction = np.array([math.cos(angle), math.sin(angle)])
    line = offset + s[:, None] * direction
    gap = np.full((1, 2), np.nan)
    pts = np.vstack([line, gap, line[::-1] + 1.0])
    out = simplify_polyline(pts, 1e-6)
    expect = np.vstack([line[[0, -1]], gap, line[[-1, 0]] + 1.0])
    np.testing.assert_array_equal(out, expect)


def test_a_zigzag_above_the_tolerance_keeps_every_vertex():
    x = np.arange(12.0)
    zig = np.stack([x, 0.5 * (x % 2)], axis=1)
    np.testing.assert_array_equal(simplify_polyline(zig, 0.2), zig)
    # within a larger tolerance only the ends stay
    np.testing.assert_array_equal(simplify_polyline(zig, 0.6), zig[[0, -1]])


@pytest.mark.parametrize("tolerance", [1e-6, 0.3, 7.0])
def test_the_tolerance_is_the_limit(tolerance):
    # a vertex 1 % inside the tolerance of its chord goes, 1 % beyond it stays
    for height, n in ((0.99, 2), (1.01, 3)):
        bump = np.array([[0.0, 0.0], [0.3, height * tolerance], [1.0, 0.0]]) * [40, 1]
        assert len(simplify_polyline(bump, tolerance)) == n, (height, tolerance)
    # beyond an end of its chord the distance is to that end, not to the chord's line
    back = np.array([[0.0, 0.0], [-1.01 * tolerance, 0.0], [5.0, 0.0]])
    assert len(simplify_polyline(back, tolerance)) == 3


def test_closed_rings_and_short_parts():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    np.testing.assert_array_equal(simplify_polyline(square, 0.1), square)
    dense = np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    np.testing.assert_array_equal(simplify_polyline(dense, 0.1), square)
    short = np.array([[0, 0], [np.nan, np.nan], [1, 1], [2, 2]], float)
    np.testing.assert_array_equal(simplify_polyline(short, 0.1), short)
    assert simplify_polyline(np.empty((0, 2)), 1.0).shape == (0, 2)


def test_a_tolerance_per_axis_measures_in_each_axis_units():
    x = np.linspace(0.0, 10.0, 11)
    bump = np.stack([x, np.where(x == 5.0, 3.0, 0.0)], axis=1)
    # 3 units up: within a y tolerance of 4, beyond one of 2 (x tolerance is tiny)
    assert len(simplify_polyline(bump, (1e-3, 4.0))) == 2
    assert len(simplify_polyline(bump, (1e-3, 2.0))) == 5  # the bump's corners and top


def test_bad_input_names_the_problem():
    with pytest.raises(InputError, match="tolerance: expected one or two positive numbers"):
        simplify_polyline([[0, 0], [1, 1], [2, 2]], 0.0)
    with pytest.raises(InputError, match="tolerance"):
        simplify_polyline([[0, 0], [1, 1], [2, 2]], (1.0, math.nan))
    with pytest.raises(InputError, match=r"points: expected an array of shape \(N, 2\)"):
        simplify_polyline(np.zeros((2, 3, 2)), 1.0)
    with pytest.raises(InputError, match="points: expected an array of shape"):
        simplify_polyline([1.0, 2.0], 1.0)


# --- at the edge of the lab's frame payload -------------------------------------------


def _xy(trace: dict) -> np.ndarray:
    return np.array([[math.nan if v is None else v for v in trace[k]] for k in "xy"]).T


def _payload_pixel(panel: Panel, n_rows: int = 1) -> float:
    """The finest pixel of an equal-aspect panel with fixed ranges (one row of panels):
    its y range over the plot height."""
    plot_height = 60 + n_rows * PANEL_HEIGHT - 36 - 40
    return abs(panel.y_range[1] - panel.y_range[0]) / plot_height


def test_cameras_payload_within_a_fraction_of_a_pixel_and_lighter():
    sheet = get_sheet("cameras")
    drawing = sheet.draw(sheet.resolve({"cam1_omega": 3.0, "view_kappa": 40.0}))
    full = figure_dict(drawing, with_readouts=False)
    sent = orjson.loads(frame_payload(drawing))
    total_full = sum(len(t["x"]) for t in full["data"])
    total_sent = sum(len(t["x"]) for t in sent["data"])
    assert total_sent < 0.4 * total_full  # the DTM grids lose most of their vertices
    panels = {p.key: p for p in drawing.panels}
    axis_panel = {"x": panels["overview"], "x2": panels["image_1"], "x3": panels["image_2"]}
    for a, b in zip(full["data"], sent["data"], strict=True):
        assert a.keys() == b.keys() and a["name"] == b["name"]
        pixel = _payload_pixel(axis_panel[a["xaxis"]])
        original, simple = _xy(a), _xy(b)
        if a["mode"] != "lines":
            np.testing.assert_allclose(simple, original, atol=1e-5 * 400, equal_nan=True)
            continue
        # within SIMPLIFY_PX of a pixel, plus the payload's rounding to 1e-5 of the span
        rounding = 1e-5 * 400  # the payload's quantum: 1e-5 of the span (< 400 units)
        assert_drawn_within(original, simple, SIMPLIFY_PX * pixel + rounding, rounding)


def test_markers_points_and_exports_keep_every_vertex():
    x = np.linspace(0.0, 1.0, 400)
    line = np.stack([x, 0 * x], axis=1)
    items = (
        Polyline(line, Style(color="#000000"), "plain"),
        Polyline(line, Style(color="#ff0000", marker="circle"), "marked"),
        Points(line, Style(color="#00ff00", marker="circle", width=0.0), "points"),
    )
    drawing = Drawing("t", (Panel("p", "p", "plot", items, x_range=(0, 1), y_range=(-1, 1)),))
    # dense_markers=None: the 400 points stay markers (not one cloud image, see
    # test_plotly_clouds.py), so that the vertices sent can be counted
    sent = orjson.loads(frame_payload(drawing, dense_markers=None))["data"]
    assert [len(t["x"]) for t in sent] == [2, 400, 400]
    assert [len(t["x"]) for t in figure_dict(drawing)["data"]] == [400, 400, 400]
    every = orjson.loads(frame_payload(drawing, simplify_px=None, dense_markers=None))["data"]
    assert [len(t["x"]) for t in every] == [400, 400, 400]
    with pytest.raises(InputError, match="simplify_px: expected a pixel fraction >= 0"):
        frame_payload(drawing, simplify_px=-1.0)


def test_merged_lines_keep_their_hover_names_per_vertex():
    x = np.linspace(0.0, 1.0, 300)
    style = Style(color="#123456", width=1.0)
    one = Polyline(np.stack([x, 0 * x], axis=1), style, "one")
    two = Polyline(np.stack([x, 0 * x + 1], axis=1), style, "two")
    drawing = Drawing("t", (Panel("p", "p", "plot", (one, two)),))
    (trace,) = orjson.loads(frame_payload(drawing))["data"]
    assert trace["x"] == [0.0, 1.0, None, 0.0, 1.0]
    assert trace["hovertext"] == ["one", "one", "two", "two", "two"]


def test_lines_that_cannot_gain_are_sent_whole():
    # short lines, and lines cut into parts of two or three vertices, cost more to
    # simplify than they could save: the payload sends them as they are
    x = np.linspace(0.0, 1.0, 120)
    short = Polyline(np.stack([x, 0 * x], axis=1), Style(color="#000000"), "short")
    pieces = np.full((3 * 200, 2), np.nan)
    pieces[0::3] = np.stack([np.arange(200.0), np.zeros(200)], axis=1)
    pieces[1::3] = pieces[0::3] + np.array([0.5, 0.0])
    cut = Polyline(pieces[:-1], Style(color="#ff0000"), "cut")
    drawing = Drawing("t", (Panel("p", "p", "plot", (short, cut)),))
    sent = orjson.loads(frame_payload(drawing))["data"]
    assert [len(t["x"]) for t in sent] == [120, 3 * 200 - 1]


def test_a_pixel_of_a_panel_is_bounded_by_its_height_and_the_widest_page():
    # A plot (no equal aspect), 10 units wide and 1 high: x is bounded by WIDEST_PX.
    from photogeom.lab.render.plotly import WIDEST_PX

    x = np.linspace(0.0, 10.0, 2001)
    wave = np.stack([x, 0.5 + 0.5 * np.sin(x * 2.5)], axis=1)
    drawing = Drawing("t", (Panel("p", "p", "plot", (Polyline(wave),), equal_aspect=False),))
    (trace,) = orjson.loads(frame_payload(drawing))["data"]
    px_x = 10.0 / (WIDEST_PX - 70)
    px_y = 1.0 / (60 + PANEL_HEIGHT - 36 - 40)
    out = _xy(trace)
    scaled = lambda p: p / np.array([px_x, px_y])  # noqa: E731 - pixels of each axis
    # rounded to 1e-5 of the 10 units: 1e-4 units, < 0.04 px
    assert_within(scaled(wave), scaled(out), SIMPLIFY_PX + 0.04, 0.04)
    assert 20 < len(out) < 2001


@pytest.mark.parametrize("sheet", all_sheets(), ids=lambda s: s.name)
def test_every_sheet_payload_keeps_its_traces_and_breaks(sheet):
    drawing = sheet.draw()
    # the lab's page figure (a raster URL: dense clouds as images, as in the frames)
    full = figure_dict(drawing, with_readouts=False, raster_url="/api/raster/")["data"]
    sent = orjson.loads(frame_payload(drawing))["data"]
    assert len(sent) == len(full)
    for a, b in zip(full, sent, strict=True):
        assert a.keys() == b.keys()
        if "x" in a and a.get("mode") == "lines":
            # the parts are sent but the points (parts of zero length: drop_specks); every
            # part's ends are sent
            xy, sent_xy = _xy(a), _xy(b)
            whole = [part for part in parts(xy) if np.ptp(part, axis=0).max() > 0.0]
            assert len(parts(sent_xy)) <= len(whole)
            vertices = {tuple(v) for v in sent_xy.round(9).tolist()}
            assert all(tuple(part[k].round(9)) in vertices for part in whole for k in (0, -1))
            assert len(b["x"]) <= len(a["x"]) + len(whole)


def reference_specks_dropped(points: np.ndarray, tx: float, ty: float) -> np.ndarray:
    """drop_specks by plain loops: the parts with a vertex beyond (tx, ty) of their first,
    one NaN row between them."""
    kept = [
        part
        for part in parts(points)
        if (np.abs(part[:, 0] - part[0, 0]) > tx).any()
        or (np.abs(part[:, 1] - part[0, 1]) > ty).any()
    ]
    if not kept:
        return np.empty((0, 2))
    gap = np.full((1, 2), np.nan)
    return np.concatenate([row for part in kept for row in (part, gap)][:-1])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 4),  # vertices of the part (0: an extra NaN row)
            st.floats(0.0, 3.0),  # its size in tolerances
            st.integers(0, 2**31 - 1),
        ),
        max_size=12,
    ),
    st.booleans(),
    st.sampled_from([(np.nan, np.nan), (np.inf, 1.0), (2.0, np.nan), (-np.inf, np.inf)]),
)
def test_drop_specks_keeps_exactly_the_parts_larger_than_the_tolerance(spec, nan_ends, gap):
    # any row that is not finite separates parts (a NaN row, or one with inf or one NaN)
    tx, ty = 0.1, 0.02
    rows = [np.full((1, 2), np.nan)] if nan_ends else []
    for n, size, seed in spec:
        if n == 0:
            rows.append(np.array([gap]))
            continue
        rng = np.random.default_rng(seed)
        start = rng.uniform(-5, 5, 2)
        rows.append(start + rng.uniform(-1, 1, (n, 2)) * size * np.array([tx, ty]))
        rows.append(np.array([gap]))
    if not nan_ends and rows:
        rows.pop()
    points = np.concatenate(rows) if rows else np.empty((0, 2))
    out = drop_specks(points, (tx, ty))
    expected = reference_specks_dropped(points, tx, ty)
    if len(out) == len(points) and out is points:  # nothing dropped: the input itself
        assert len(parts(points)) == len(parts(expected))
        return
    np.testing.assert_array_equal(out, expected)


def test_drop_specks_returns_the_input_when_nothing_is_a_speck():
    line = np.array([[0.0, 0.0], [1.0, 0.0], [np.nan, np.nan], [2.0, 2.0], [2.0, 3.0]])
    assert drop_specks(line, 0.1) is line
    dots = np.array([[1.0, 1.0], [1.0, 1.0], [np.nan, np.nan], [5.0, 5.0]])
    assert drop_specks(dots, 0.1).shape == (0, 2)
    # a vertex exactly at the tolerance from the first is within it, either side of it
    edge = np.array([[0.5, 0.5], [0.75, 0.5], [0.25, 0.5], [np.inf, 0.0], [0.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(drop_specks(edge, (0.25, 0.1)), [[0.0, 0.0], [0.0, 1.0]])
    part = edge[:3]
    assert drop_specks(part, (0.2, 0.1)) is part  # 0.25 beyond 0.2: not a speck
    assert drop_specks(np.empty((0, 2)), 0.1).shape == (0, 2)
    with pytest.raises(InputError, match="tolerance"):
        drop_specks(line, 0.0)


def test_zero_parallax_vectors_are_not_sent_and_real_ones_are():
    """The push-broom restitution without orientation errors has 175 parallax vectors
    of zero length: none is sent (nothing of them is drawn: plotly.js strokes with
    butt caps); with an error every vector is sent, vertex for vertex."""
    sheet = get_sheet("pushbroom")

    def parallax(values, **kwargs):
        data = orjson.loads(frame_payload(sheet.draw(sheet.resolve(values)), **kwargs))["data"]
        (trace,) = [t for t in data if t["name"] == "parallax (exaggerated)"]
        return np.column_stack([np.array(trace[k], dtype=float) for k in ("x", "y")])

    assert parallax({}).shape == (0, 2)
    assert len(parts(parallax({}, simplify_px=None))) == 175  # the full figure: all of them
    moved = parallax({"f_domega": 0.5})
    np.testing.assert_array_equal(moved, parallax({"f_domega": 0.5}, simplify_px=None))
    assert len(parts(moved)) == 175 and np.ptp(moved[:2], axis=0).max() > 0
