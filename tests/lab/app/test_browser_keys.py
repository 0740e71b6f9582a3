"""Driving the lab by the keyboard alone, as a teacher does while it is projected: select
the next / previous parameter and group, reset a parameter, play and stop, all without the
mouse; the URL and the read-out show the result (assets/lab.js, layout.KEYS).

Screenshots go to /tmp/photogeom-shots/.
"""

from __future__ import annotations

from typing import Any

import pytest

from lab_support import DEMO, SHOTS, lab, open_sheet, settle
from photogeom.lab.app.layout import KEYS
from photogeom.lab.app.state import default_selection

pytestmark = pytest.mark.browser

ORDER = [p.name for p in DEMO.parameters]  # kappa omega distance | count scene labels
GROUP_FIRST = {"View": "kappa", "Scene": "count"}


def url_has(page: Any, text: str) -> None:
    page.wait_for_function("t => location.search.includes(t)", arg=text, timeout=10_000)


def selected(page: Any) -> str:
    name = lab(page, "S.selected")
    # the highlighted row and the name above the groups follow the keys
    assert "pg-selected" in page.get_attribute(f"#pg-param-{name}", "class")
    label = DEMO.parameter(name).label
    assert page.inner_text("#pg-sel-name").startswith(label)
    return name


def test_keys_move_the_selection_through_parameters_and_groups(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    start = default_selection(DEMO)
    assert selected(page) == start
    i = ORDER.index(start)
    page.keyboard.press("a")  # next parameter
    assert selected(page) == ORDER[(i + 1) % len(ORDER)]
    url_has(page, f"_sel={ORDER[(i + 1) % len(ORDER)]}")
    page.keyboard.press("Shift+A")  # previous
    page.keyboard.press("Shift+A")
    assert selected(page) == ORDER[(i - 1) % len(ORDER)]
    page.keyboard.press("ArrowDown")
    assert selected(page) == start
    page.keyboard.press("ArrowUp")
    assert selected(page) == ORDER[(i - 1) % len(ORDER)]
    # round the end of the list: from the last parameter to the first
    for _ in range(len(ORDER)):
        if lab(page, "S.selected") == ORDER[-1]:
            break
        page.keyboard.press("a")
    page.keyboard.press("a")
    assert selected(page) == ORDER[0]
    # groups: S jumps to the first parameter of the next group, Shift+S back, round the end
    page.keyboard.press("s")
    assert selected(page) == GROUP_FIRST["Scene"]
    page.keyboard.press("s")
    assert selected(page) == GROUP_FIRST["View"]
    page.keyboard.press("Shift+S")
    assert selected(page) == GROUP_FIRST["Scene"]
    url_has(page, "_sel=count")
    # the keys moved only the selection, never a value
    assert lab(page, "S.frames") == 0 and lab(page, "S.values.kappa") == 30
    assert page.console_errors == []


def test_reset_returns_the_selected_parameter_to_its_default(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?kappa=30&omega=-20", "labdemo")
    while lab(page, "S.selected") != "kappa":
        page.keyboard.press("a")
    for _ in range(3):
        page.keyboard.press("q")
        settle(page)
    # a press is one step; on a loaded machine a press may last past the repeat delay
    kappa = lab(page, "S.values.kappa")
    assert kappa >= 33 and kappa == 30 + lab(page, "S.frames")
    page.wait_for_function(
        "t => document.querySelector('#pg-readouts').innerText.includes(t)", arg=f"{kappa:.3f}"
    )
    url_has(page, f"kappa={kappa:g}")
    page.keyboard.press("s")  # to the Scene group, a choice: Q shows the next choice
    page.keyboard.press("ArrowDown")  # scene
    assert selected(page) == "scene"
    page.keyboard.press("q")
    settle(page)
    assert lab(page, "S.values.scene") == "tower"
    page.keyboard.press("r")
    settle(page)
    assert lab(page, "S.values.scene") == "box"
    assert page.is_checked("#pg-v-scene input[value=box]")
    # back to kappa and reset it: the read-out, the field and the URL show the default
    page.keyboard.press("Shift+S")
    assert selected(page) == "kappa"
    page.keyboard.press("r")
    settle(page)
    default = DEMO.parameter("kappa").default
    assert lab(page, "S.values.kappa") == default
    assert page.input_value("#pg-v-kappa") == f"{default:g}"
    page.wait_for_function(
        "t => document.querySelector('#pg-readouts').innerText.includes(t)", arg=f"{default:.3f}"
    )
    url_has(page, f"kappa={default:g}&")
    # a second reset changes nothing and asks for no frame
    frames = lab(page, "S.frames")
    page.keyboard.press("r")
    settle(page)
    assert lab(page, "S.frames") == frames
    assert page.console_errors == []


def test_p_starts_and_stops_play_and_the_help_line_lists_the_keys(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    while lab(page, "S.selected") != "omega":
        page.keyboard.press("a")
    page.keyboard.press("p")
    assert lab(page, "S.play !== null") is True
    assert page.inner_text("#pg-play") == "■ stop"
    page.wait_for_function("window.pgLab.values.omega > -15", timeout=20_000)
    page.keyboard.press("p")
    settle(page)
    assert lab(page, "S.play") is None and page.inner_text("#pg-play") == "▶ play"
    omega = lab(page, "S.values.omega")
    assert omega > -15
    url_has(page, f"omega={omega:.12g}&")
    # play on a choice is refused with a message, not a sweep
    page.keyboard.press("s")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("p")
    assert lab(page, "S.play") is None
    assert "Play sweeps a numeric parameter" in page.inner_text("#pg-message")
    help_line = page.inner_text("#pg-keys")
    for keys, text in KEYS:
        assert all(k in help_line for k in keys) and text in help_line
    page.screenshot(path=str(SHOTS / "keys-help.png"), full_page=True)
    assert page.console_errors == []


def test_a_real_sheet_driven_by_the_keyboard_alone(lab_server, page):
    """The perspective sheet from its first parameter: S to the view group, the keys to
    kappa, Q twice, R back: never a mouse event."""
    from photogeom.lab.sheets import get_sheet

    sheet = get_sheet("perspective")
    order = [p.name for p in sheet.parameters]
    open_sheet(page, lab_server.url, "/perspective", "perspective")
    groups = list(dict.fromkeys(p.group for p in sheet.parameters))
    before = lab(page, "S.params[S.selected].group")
    page.keyboard.press("s")
    after = lab(page, "S.params[S.selected].group")
    assert after == groups[(groups.index(before) + 1) % len(groups)]
    assert lab(page, "S.selected") == next(p.name for p in sheet.parameters if p.group == after)
    target = "view_kappa"
    for _ in range(len(order)):
        if lab(page, "S.selected") == target:
            break
        page.keyboard.press("a")
    assert lab(page, "S.selected") == target
    inc = sheet.parameter(target).increment
    v0 = lab(page, f"S.values.{target}")
    page.keyboard.press("q")
    settle(page)
    page.keyboard.press("q")
    settle(page)
    assert lab(page, f"S.values.{target}") == pytest.approx(v0 + 2 * inc)
    page.keyboard.press("r")
    settle(page)
    assert lab(page, f"S.values.{target}") == sheet.parameter(target).default
    url_has(page, f"_sel={target}")
    assert page.console_errors == []
