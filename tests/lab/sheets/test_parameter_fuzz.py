"""Every sheet, every parameter, hostile values (issue 15, defects 3 and 10).

A value reaches a sheet as text (URL, frame request, ``--set``) or as JSON (a saved
state). Each one either is refused with one sentence of at most 200 characters (an
InputError, or a PhotogeomError from the geometry) or draws a picture whose frame payload
is finite (NaN only as gaps). Subnormal numbers (``sigma=1e-310`` gave a 500 and a
traceback), huge ones, NaN, infinities, negative zero and non-ASCII digits included.
``PHOTOGEOM_FUZZ_EXAMPLES`` raises the number of drawn examples (``make fuzz``).
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np
import orjson
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.errors import InputError, PhotogeomError
from photogeom.lab import sheets as registry
from photogeom.lab.app.state import values_from_query
from photogeom.lab.drawing import Drawing, Label, Points, Polyline, Raster
from photogeom.lab.render.plotly import frame_payload

EXAMPLES = int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 40))
SHEETS = registry.all_sheets()
TINY = (5e-324, 1e-310, sys.float_info.min, 1e-300, 1e-200, 1e-30, 1e-12)
SPECIAL_TEXT = (
    "٥",
    "５",
    "1_0",
    " 1",
    "1 ",
    "TRUE ",
    "ｔｒｕｅ",
    "1e400",
    "9" * 5000,
    "0x10",
    "infinity",
    "nan",
    "-inf",
    "",
    "+",
    ".",
    "1e",
    "1.2.3",
    "١٢",
)


def check_refusal(exc: BaseException) -> None:
    text = str(exc)
    assert isinstance(exc, PhotogeomError), repr(exc)
    assert text and "\n" not in text and len(text) <= 200, text


def check_drawing(drawing: Drawing) -> None:
    """No infinity anywhere in the picture, and a payload that parses."""
    for panel in drawing.panels:
        for rng in (panel.x_range, panel.y_range):
            assert rng is None or all(math.isfinite(v) for v in rng), (panel.key, rng)
        for item in panel.items:
            if isinstance(item, Polyline | Points):
                assert not np.isinf(item.points).any(), (panel.key, item.name)
            elif isinstance(item, Raster):
                assert all(math.isfinite(v) for v in item.extent), (panel.key, item.name)
            elif isinstance(item, Label):
                assert not any(math.isinf(v) for v in item.position), (panel.key, item.text)
    frame = orjson.loads(frame_payload(drawing))
    assert frame["data"] is not None and frame["layout"]["height"] > 0


def attempt(sheet: registry.Sheet, query: dict[str, Any]) -> None:
    try:
        values = values_from_query(sheet, query)
    except InputError as exc:
        check_refusal(exc)
        return
    try:
        drawing = sheet.draw(values)
    except PhotogeomError as exc:
        check_refusal(exc)
        return
    check_drawing(drawing)


def edge_values(p: registry.Parameter) -> list[float]:
    """The bounds, just inside them, zero of both signs and the tiny numbers near 0."""
    values = [p.minimum, p.maximum, -0.0, 0.0, *TINY, *(-t for t in TINY)]
    values += [np.nextafter(p.minimum, np.inf), np.nextafter(p.maximum, -np.inf)]
    return [float(v) for v in values if p.minimum <= v <= p.maximum]


def test_every_numeric_parameter_states_finite_bounds() -> None:
    for sheet in SHEETS:
        for p in sheet.parameters:
            if p.numeric:
                assert math.isfinite(p.minimum) and math.isfinite(p.maximum), (sheet.name, p)
                assert p.minimum <= float(p.default) <= p.maximum, (sheet.name, p.name)


@pytest.mark.parametrize("sheet", SHEETS, ids=lambda s: s.name)
def test_edge_values_of_every_parameter(sheet: registry.Sheet) -> None:
    for p in sheet.parameters:
        if not p.numeric:
            continue
        for v in edge_values(p):
            attempt(sheet, {p.name: repr(v)})


@pytest.mark.parametrize("sheet", SHEETS, ids=lambda s: s.name)
def test_text_that_is_not_a_plain_number_is_refused(sheet: registry.Sheet) -> None:
    for p in sheet.parameters:
        for text in SPECIAL_TEXT:
            if p.kind == "choice" and text in p.choices:
                continue
            with pytest.raises(InputError) as info:
                values_from_query(sheet, {p.name: text})
            check_refusal(info.value)
            assert text[:50] not in str(info.value) or len(text) <= 40


def test_subnormal_sigma_on_the_parallelogram_sheet() -> None:
    # issue 15, defect 3: 500 "cannot convert float infinity to integer"
    sheet = registry.get_sheet("parallelogram")
    for text in ("1e-310", "5e-324", "-0"):
        drawing = sheet.draw(values_from_query(sheet, {"sigma": text}))
        check_drawing(drawing)


def test_booleans_and_numbers_are_ascii_only() -> None:
    sheet = registry.get_sheet("perspective")
    assert sheet.parameter("clip").coerce("TRUE") is True
    assert sheet.parameter("clip").coerce("off") is False
    for text in ("TRUE ", " true", "ｔｒｕｅ", "1.0", "tru"):
        with pytest.raises(InputError, match="expected true or false"):
            sheet.parameter("clip").coerce(text)
    kappa = sheet.parameter("view_kappa")
    assert kappa.coerce("5") == 5.0 and kappa.coerce("-1.5e1") == -15.0
    for text in ("٥", "５", "1_0", " 5", "5 ", "0x5", "5j"):
        with pytest.raises(InputError, match="expected a number"):
            kappa.coerce(text)
    with pytest.raises(InputError, match="expected a number"):
        kappa.coerce(10**400)  # an integer too large for a float (JSON allows it)


def test_messages_quote_at_most_40_characters_of_the_value() -> None:
    sheet = registry.get_sheet("perspective")
    huge = "x" * 60_000
    for query in ({"view_kappa": huge}, {huge: "1"}, {"scene": huge}, {"clip": huge}):
        with pytest.raises(InputError) as info:
            values_from_query(sheet, query)
        check_refusal(info.value)
        assert "x" * 41 not in str(info.value)
    with pytest.raises(InputError) as info:
        registry.get_sheet(huge)
    check_refusal(info.value)
    # a sheet with many parameters: the closest names, not all 60
    with pytest.raises(InputError, match="did you mean cam1_kappa") as info:
        registry.get_sheet("restitution").parameter("cam1_kapa")
    check_refusal(info.value)


numbers_as_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True).map(repr),
    st.floats(allow_subnormal=True).map(lambda v: f"{v:.17g}"),
    st.sampled_from([*SPECIAL_TEXT, *(repr(t) for t in TINY), "-0", "-0.0"]),
    st.integers(-(10**30), 10**30).map(str),
    st.text(max_size=12),
)


@pytest.mark.parametrize("sheet", SHEETS, ids=lambda s: s.name)
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(data=st.data())
def test_any_value_of_any_parameter(sheet: registry.Sheet, data: st.DataObject) -> None:
    names = [p.name for p in sheet.parameters]
    chosen = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True))
    query = {}
    for name in chosen:
        p = sheet.parameter(name)
        if p.numeric and data.draw(st.booleans()):
            # inside the range, where the sheet must draw (or refuse the geometry)
            sub = p.minimum < sys.float_info.min and p.maximum > -sys.float_info.min
            v = data.draw(st.floats(p.minimum, p.maximum, allow_subnormal=sub))
            query[name] = repr(v)
        else:
            query[name] = data.draw(numbers_as_text)
    attempt(sheet, query)


def test_refined_monte_carlo_at_a_degenerate_view() -> None:
    # issue 15, defect 1 as the lab saw it: /api/frame/parallelogram?mc_refine=true&
    # cam_distance=1&cam_tilt=0 answered 500 (SVD did not converge)
    sheet = registry.get_sheet("parallelogram")
    attempt(sheet, {"mc_refine": "true", "cam_distance": "1", "cam_tilt": "0"})
