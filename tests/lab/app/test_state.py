"""The lab's state in the URL and in JSON files: round trips and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab_support import DEMO, registry_with_demo, sheets_with_demo
from photogeom.errors import InputError
from photogeom.lab.app.state import (
    LabState,
    coerce_increment,
    format_query,
    parse_query,
    state_from_json,
    state_to_json,
    values_from_query,
)
from photogeom.lab.sheets import Sheet

RNG = np.random.default_rng(20261212)


def random_state(sheet: Sheet) -> LabState:
    values = {}
    for p in sheet.parameters:
        if p.kind == "choice":
            values[p.name] = p.choices[RNG.integers(len(p.choices))]
        elif p.kind == "bool":
            values[p.name] = bool(RNG.integers(2))
        else:
            low = p.minimum if math.isfinite(p.minimum) else -1e4
            high = p.maximum if math.isfinite(p.maximum) else low + 1e4
            values[p.name] = p.coerce(RNG.uniform(low, high))
    numeric = [p for p in sheet.parameters if p.numeric]
    increments = {}
    if numeric:
        p = numeric[RNG.integers(len(numeric))]
        increments[p.name] = 1000.0 if p.increment != 1000.0 else 1.0
    selected = sheet.parameters[RNG.integers(len(sheet.parameters))].name
    return LabState(sheet, values, increments, selected)


@pytest.mark.parametrize("sheet", sheets_with_demo(), ids=lambda s: s.name)
def test_url_round_trip_every_sheet(sheet):
    for _ in range(5):
        state = random_state(sheet)
        back, messages = parse_query(sheet, format_query(state))
        assert messages == []
        assert back.selected == state.selected and back.increments == state.increments
        for p in sheet.parameters:
            want, got = state.values[p.name], back.values[p.name]
            if p.numeric:
                assert got == pytest.approx(want, rel=1e-11, abs=1e-11)  # 12 digits in the URL
            else:
                assert got == want


def test_bad_url_values_fall_back_with_messages():
    query = "kappa=abc&omega=500&labels=maybe&scene=cube&nope=1&_sel=zz&_inc.kappa=0.0001"
    state, messages = parse_query(DEMO, query)
    assert state.values == DEMO.defaults()
    assert state.increments == {} and state.selected == "kappa"
    assert len(messages) == 7
    assert "expected a number, got 'abc'" in messages[0]
    assert "500 is outside the range -90 to 90" in messages[1]
    assert "valid choices are box, tower" in messages[3]
    assert "no parameter 'nope'" in messages[4]
    assert "outside 0.001 to 1000" in messages[6]
    assert all("\n" not in m for m in messages)


def test_cyclic_values_wrap_and_defaults_fill_in():
    state, messages = parse_query(DEMO, "?kappa=370&_inc.kappa=1")
    assert messages == [] and state.values["kappa"] == 10.0
    assert state.increments == {}  # equal to the declared increment
    assert values_from_query(DEMO, {"omega": "5", "_sel": "omega"})["omega"] == 5.0
    with pytest.raises(InputError, match="outside the range"):
        values_from_query(DEMO, {"omega": "95"})


def test_increment_limits():
    kappa, count = DEMO.parameter("kappa"), DEMO.parameter("count")
    assert coerce_increment(kappa, "0.001") == 0.001
    assert coerce_increment(kappa, 1000) == 1000.0
    for bad in ("0.0009", "1001", "nan", "x", True, -1):
        with pytest.raises(InputError):
            coerce_increment(kappa, bad)
    with pytest.raises(InputError, match="outside 1 to 1000"):
        coerce_increment(count, 0.1)  # an integer parameter steps by whole numbers


def test_json_round_trip():
    with registry_with_demo():
        state = LabState(
            DEMO, DEMO.resolve({"kappa": 12.5, "scene": "tower"}), {"omega": 10.0}, "omega"
        )
        back = state_from_json(state_to_json(state))
        assert back.sheet is DEMO and back.values == state.values
        assert back.increments == {"omega": 10.0} and back.selected == "omega"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (b"{not json", "not valid JSON"),
        (b"[1, 2]", "needs 'sheet' and 'values'"),
        (b'{"sheet": "labdemo"}', "needs 'sheet' and 'values'"),
        (b'{"sheet": "nosuch", "values": {}}', "unknown sheet 'nosuch'"),
        (b'{"sheet": "labdemo", "values": {"kappa": "x"}}', "expected a number"),
        (b'{"sheet": "labdemo", "values": {"zz": 1}}', "no parameter 'zz'"),
        (b'{"sheet": "labdemo", "values": [], "increments": {}}', "must be JSON objects"),
        (b'{"sheet": "labdemo", "values": {}, "increments": {"kappa": 1e9}}', "outside"),
        (b'{"sheet": "labdemo", "values": {}, "selected": "zz"}', "no parameter 'zz'"),
        (b'{"photogeom_lab": 7, "sheet": "labdemo", "values": {}}', "version 7"),
    ],
)
def test_bad_files_give_one_sentence(text, match):
    with registry_with_demo(), pytest.raises(InputError, match=match) as info:
        state_from_json(text)
    assert "\n" not in str(info.value)


def test_url_numbers_and_booleans_are_plain_ascii() -> None:
    # issue 15, defect 10: "٥", "５", "1_0" and "TRUE " were read as numbers and booleans
    from photogeom.lab.sheets import get_sheet

    sheet = get_sheet("perspective")
    for query in ("view_kappa=%D9%A5", "view_kappa=%EF%BC%95", "view_kappa=1_0", "clip=TRUE%20"):
        state, messages = parse_query(sheet, query)
        assert len(messages) == 1 and len(messages[0]) <= 200, messages
        assert state.values == sheet.defaults()
        with pytest.raises(InputError):
            values_from_query(sheet, query)
    state, messages = parse_query(sheet, "view_kappa=1e1&clip=false")
    assert messages == [] and state.values["view_kappa"] == 10.0 and state.values["clip"] is False
    with pytest.raises(InputError):
        coerce_increment(sheet.parameter("view_kappa"), "١٠")


def test_hostile_queries_and_files_give_one_sentence() -> None:
    from photogeom.lab.app.state import MAX_STATE_BYTES
    from photogeom.lab.sheets import get_sheet

    sheet = get_sheet("perspective")
    for query in (["a"], 12, True, "&".join(f"x{i}=1" for i in range(2000))):
        state, messages = parse_query(sheet, query)  # type: ignore[arg-type]
        assert len(messages) == 1 and len(messages[0]) <= 200 and state.values == sheet.defaults()
    big = b'{"sheet": "perspective", "values": {}, "_": "' + b"x" * MAX_STATE_BYTES + b'"}'
    for doc in (
        big,
        b'{"sheet": ["perspective"], "values": {}}',
        b'{"sheet": "perspective", "values": {}, "selected": 3}',
        b'{"sheet": "perspective", "values": {"view_kappa": "' + b"9" * 60_000 + b'"}}',
        b"[" * 100_000,
    ):
        with pytest.raises(InputError) as info:
            state_from_json(doc)
        assert len(str(info.value)) <= 200 and "\n" not in str(info.value)


def test_presenter_view_in_the_url_round_trips_and_frames_ignore_it() -> None:
    state, messages = parse_query(DEMO, "kappa=40&_view=present&_sel=omega")
    assert messages == [] and state.view == "present" and state.selected == "omega"
    text = format_query(state)
    assert text.endswith("&_view=present")
    again, _ = parse_query(DEMO, text)
    assert again == state
    normal, _ = parse_query(DEMO, "kappa=40")
    assert normal.view == "" and "_view" not in format_query(normal)
    # an empty view is the normal page; anything else is refused with one sentence
    assert parse_query(DEMO, "_view=")[0].view == ""
    bad, messages = parse_query(DEMO, "_view=cinema&kappa=50")
    assert bad.view == "" and bad.values["kappa"] == 50
    assert messages == ["_view: expected 'present' or nothing, got 'cinema'"]
    # a frame request carries no view, and one that does is not refused
    assert values_from_query(DEMO, {"kappa": "40", "_view": "present"})["kappa"] == 40
