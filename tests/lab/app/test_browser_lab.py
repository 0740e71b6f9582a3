"""The lab in headless Chromium: every sheet loads, the keyboard macros move the pictures,
the increment stays within its limits, the URL, save / load and export work.

Screenshots go to /tmp/photogeom-shots/. The speed figures are measured by
benchmarks/lab.py, not asserted here (shared machines): "many increments" below means
at least 5 a second, a quarter of the goal.
"""

from __future__ import annotations

import json
import math
from typing import Any
from xml.etree import ElementTree

import pytest

from lab_support import DEMO, GRAPH, SHOTS, lab, open_sheet, settle, sheets_with_demo
from photogeom.lab.sheets import Sheet

pytestmark = pytest.mark.browser


def first_line_path(page: Any) -> str:
    return page.evaluate(
        "document.querySelector('#pg-graph .scatterlayer .trace path.js-line')"
        "?.getAttribute('d') || ''"
    )


def kappa_sheet() -> tuple[Sheet, str]:
    """The perspective sheet and its kappa, or the demo sheet when it is missing."""
    for s in sheets_with_demo():
        if s.name == "perspective":
            names = [p.name for p in s.parameters if p.name.endswith("kappa")]
            if names:
                return s, names[0]
    return DEMO, "kappa"


def select(page: Any, name: str) -> None:
    page.click(f"#pg-param-{name} .pg-label")
    assert lab(page, "S.selected") == name
    assert "pg-selected" in page.get_attribute(f"#pg-param-{name}", "class")


def cyclic_steps(sheet: Sheet, name: str, before: float, after: float, inc: float) -> float:
    p = sheet.parameter(name)
    delta = after - before
    if p.wrap:
        span = p.maximum - p.minimum
        delta = (delta + span / 2) % span - span / 2
    return delta / inc


@pytest.mark.parametrize("sheet", sheets_with_demo(), ids=lambda s: s.name)
def test_every_sheet_loads_without_console_errors(lab_server, page, sheet):
    open_sheet(page, lab_server.url, f"/{sheet.name}", sheet.name)
    page.wait_for_timeout(300)
    page.screenshot(path=str(SHOTS / f"sheet-{sheet.name}.png"), full_page=True)
    assert page.console_errors == []
    n_traces = page.evaluate("document.querySelector('#pg-graph .js-plotly-plot').data.length")
    n_panels = len([p for p in sheet.draw().panels if p.kind != "readout"])
    assert n_traces >= n_panels
    assert page.locator(".pg-param").count() == len(sheet.parameters)
    assert page.inner_text(".pg-summary") == sheet.summary
    assert page.get_attribute(f"#pg-menu-{sheet.name}", "class").endswith("pg-current")
    assert not page.is_visible("#pg-message")


def test_first_page_is_a_working_sheet(lab_server, page):
    name = "perspective" if any(s.name == "perspective" for s in sheets_with_demo()) else None
    page.goto(lab_server.url + "/")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.pgLab.sheet")
    assert name is None or lab(page, "S.sheet") == name
    assert page.locator(".scatterlayer .trace").count() > 0
    assert page.inner_text("#pg-caption").strip() != ""


def test_holding_q_moves_kappa_and_redraws(lab_server, page):
    sheet, kappa = kappa_sheet()
    open_sheet(page, lab_server.url, f"/{sheet.name}", sheet.name)
    select(page, kappa)
    # A tenth of the step, so that a second of fast redraws cannot wrap kappa past half a
    # turn (which would make the number of steps ambiguous).
    page.keyboard.press("Shift+W")
    v0, inc, frames0 = lab(page, f"[S.values['{kappa}'], S.inc['{kappa}'], S.frames]")
    assert inc == pytest.approx(sheet.parameter(kappa).increment / 10)
    path0 = first_line_path(page)
    page.keyboard.down("q")
    page.wait_for_timeout(1000)
    page.keyboard.up("q")
    settle(page)
    v1, frames1 = lab(page, f"[S.values['{kappa}'], S.frames]")
    steps = cyclic_steps(sheet, kappa, v0, v1, inc)
    # One step at the press, then repeats after 0.2 s at the pace of the redraws.
    assert steps >= 5, f"only {steps} increments in a second of holding Q"
    assert steps == pytest.approx(frames1 - frames0, abs=1e-6)  # one increment per redraw
    assert first_line_path(page) != path0
    assert float(page.input_value(f"#pg-v-{kappa}")) == pytest.approx(v1, abs=1e-9)
    page.wait_for_function(f"location.search.includes('{kappa}=')")
    page.screenshot(path=str(SHOTS / "hold-q.png"), full_page=True)
    # Shift+Q subtracts.
    page.keyboard.down("Shift")
    page.keyboard.down("Q")
    page.wait_for_timeout(500)
    page.keyboard.up("Q")
    page.keyboard.up("Shift")
    settle(page)
    v2 = lab(page, f"S.values['{kappa}']")
    assert cyclic_steps(sheet, kappa, v1, v2, inc) <= -2
    assert page.console_errors == []


TRACE_MARKUP = """() => Array.from(document.querySelectorAll('#pg-graph .scatterlayer')).map(
  layer => Array.from(layer.querySelectorAll(':scope > g.trace')).map(
    g => Array.from(g.querySelectorAll('path, text')).map(n => ['class', 'd', 'transform',
      'style', 'x', 'y'].map(a => n.getAttribute(a)).join('|') + '|' + n.textContent)))"""
TITLES = """() => Array.from(document.querySelectorAll('#pg-graph g.annotation text'))
  .map(n => n.textContent)"""
FRESH_PLOT = """async () => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  const data = JSON.parse(JSON.stringify(window.pgLab.drawnData));
  await Plotly.newPlot(gd, data, JSON.parse(JSON.stringify(gd.layout)), gd._context);
}"""


@pytest.mark.parametrize("param", ["cam1_omega", "cam1_c", "view_kappa"])
def test_held_frames_draw_what_a_fresh_plot_draws(lab_server, page, param):
    """While a key is held only the traces that changed are moved (Plotly's defaults
    skipped, value titles written in place); the SVG left behind is the one a fresh
    plot of the same frame draws: every panel, every trace in its painting order."""
    if not any(s.name == "cameras" for s in sheets_with_demo()):
        pytest.skip("the cameras sheet is not registered")
    open_sheet(page, lab_server.url, "/cameras", "cameras")
    select(page, param)
    page.keyboard.press("Shift+W")
    n_traces = page.evaluate("document.querySelector('#pg-graph .js-plotly-plot').data.length")
    frames0 = lab(page, "S.frames")
    page.keyboard.down("q")
    page.wait_for_timeout(700)
    # on a loaded machine 700 ms may hold fewer than three frames: hold on until three are
    # drawn (at most 15 s), so that the test checks the drawing, not the machine's speed
    page.wait_for_function(f"window.pgLab.frames >= {frames0 + 3}", timeout=15_000)
    page.keyboard.up("q")
    settle(page)
    assert lab(page, "S.frames") >= frames0 + 3
    if param != "view_kappa":  # one camera moves: the other one's panel is not drawn again
        assert lab(page, "S.redrawn") < n_traces
    held, titles = page.evaluate(TRACE_MARKUP), page.evaluate(TITLES)
    c = lab(page, "S.values.cam1_c")
    assert f"Camera 1, c = {c:.1f} mm" in titles
    page.evaluate(FRESH_PLOT)
    assert page.evaluate(TITLES) == titles
    fresh = page.evaluate(TRACE_MARKUP)
    assert [len(layer) for layer in held] == [len(layer) for layer in fresh]
    assert held == fresh
    assert page.console_errors == []
    page.screenshot(path=str(SHOTS / f"held-cameras-{param}.png"), full_page=True)


def test_w_and_shift_w_keep_the_increment_within_limits(lab_server, page):
    sheet, kappa = kappa_sheet()
    open_sheet(page, lab_server.url, f"/{sheet.name}", sheet.name)
    select(page, kappa)
    inc = sheet.parameter(kappa).increment
    page.keyboard.press("w")
    assert lab(page, f"S.inc['{kappa}']") == pytest.approx(inc * 10)
    for _ in range(8):
        page.keyboard.press("w")
    top = inc * 10 ** math.floor(math.log10(1000 / inc) + 1e-9)
    assert lab(page, f"S.inc['{kappa}']") == pytest.approx(top)
    assert "steps stay within 0.001 to 1000" in page.inner_text("#pg-message")
    for _ in range(14):
        page.keyboard.press("Shift+W")
    bottom = inc * 10 ** math.ceil(math.log10(0.001 / inc) - 1e-9)
    assert lab(page, f"S.inc['{kappa}']") == pytest.approx(bottom)
    assert 0.001 <= bottom < 0.01
    shown = page.inner_text("#pg-sel-inc")
    assert float(shown) == pytest.approx(bottom)
    assert page.inner_text(f"#pg-inc-{kappa}") == f"step {shown}"
    page.wait_for_function(f"location.search.includes('_inc.{kappa}=')")
    # The on-screen x10 / /10 buttons do the same.
    page.click("#pg-inc-up")
    assert lab(page, f"S.inc['{kappa}']") == pytest.approx(bottom * 10)
    page.click("#pg-inc-down")
    assert lab(page, f"S.inc['{kappa}']") == pytest.approx(bottom)


def test_url_round_trips_the_state(lab_server, page, browser):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    select(page, "omega")
    page.keyboard.press("w")
    for _ in range(3):
        page.keyboard.press("q")
        settle(page)
    select(page, "scene")
    page.keyboard.press("q")
    settle(page)
    select(page, "distance")
    page.wait_for_function("location.search.includes('_sel=distance')")
    url = page.url
    state = lab(page, "JSON.stringify([S.values, S.inc, S.selected])")
    assert json.loads(state)[0]["omega"] == -20 + 30 and json.loads(state)[0]["scene"] == "tower"
    other = browser.new_page()
    try:
        other.goto(url)
        other.wait_for_selector(GRAPH, timeout=30_000)
        other.wait_for_function("window.pgLab && window.pgLab.sheet === 'labdemo'")
        assert lab(other, "JSON.stringify([S.values, S.inc, S.selected])") == state
        assert other.input_value("#pg-v-omega") == "10"
        assert other.is_checked("#pg-v-scene input[value=tower]")
        assert "pg-selected" in other.get_attribute("#pg-param-distance", "class")
        assert other.url == url
    finally:
        other.close()


def test_bad_url_values_give_a_message_and_defaults(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?omega=abc&kappa=45&zz=1", "labdemo")
    message = page.inner_text("#pg-message")
    assert "reset to their defaults" in message and "got 'abc'" in message
    assert "no parameter 'zz'" in message
    assert page.input_value("#pg-v-omega") == "-20"
    assert page.input_value("#pg-v-kappa") == "45"
    assert page.console_errors == []
    page.screenshot(path=str(SHOTS / "bad-url.png"))


def test_draw_errors_show_one_line_and_keep_the_picture(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    path0, frames0 = first_line_path(page), lab(page, "S.frames")
    page.fill("#pg-v-distance", "10")
    page.press("#pg-v-distance", "Enter")
    page.wait_for_function("window.pgLab.lastError !== ''")
    settle(page)
    message = page.inner_text("#pg-message")
    assert message == "the view point is inside the object at a distance of 10 m"
    assert page.input_value("#pg-v-distance") == "80"
    assert lab(page, "S.values.distance") == 80 and lab(page, "S.frames") == frames0
    assert first_line_path(page) == path0
    page.screenshot(path=str(SHOTS / "draw-error.png"))
    # A good value clears the message; an out-of-range one is refused in the page.
    page.fill("#pg-v-distance", "120")
    page.press("#pg-v-distance", "Enter")
    page.wait_for_function(f"window.pgLab.frames > {frames0}")
    assert not page.is_visible("#pg-message")
    page.fill("#pg-v-omega", "100")
    page.press("#pg-v-omega", "Enter")
    assert "100 is outside the range -90 to 90" in page.inner_text("#pg-message")
    assert page.input_value("#pg-v-omega") == "-20"
    assert [e for e in page.console_errors if "status of 400" not in e] == []


def test_plus_minus_buttons_repeat_while_pressed(lab_server, page, browser):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    select(page, "kappa")
    page.click("#pg-minus")
    settle(page)
    assert lab(page, "S.values.kappa") == 29  # a click is one increment
    page.hover("#pg-plus")
    page.mouse.down()
    page.wait_for_timeout(1000)
    page.mouse.up()
    settle(page)
    assert lab(page, "S.values.kappa") >= 29 + 4  # held: it repeats after 0.2 s
    # Touch: a tap is one increment too.
    context = browser.new_context(has_touch=True, viewport={"width": 900, "height": 900})
    try:
        touch = context.new_page()
        open_sheet(touch, lab_server.url, "/labdemo?kappa=100", "labdemo")
        touch.tap("#pg-plus")
        settle(touch)
        assert lab(touch, "S.values.kappa") == 101
        # A finger held on "−" repeats (touch events through the DevTools protocol).
        box = touch.locator("#pg-minus").bounding_box()
        point = {"x": box["x"] + box["width"] / 2, "y": box["y"] + box["height"] / 2}
        cdp = context.new_cdp_session(touch)
        cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [point]})
        touch.wait_for_timeout(1000)
        cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
        settle(touch)
        assert lab(touch, "S.values.kappa") <= 101 - 4
        touch.screenshot(path=str(SHOTS / "narrow-touch.png"), full_page=True)
    finally:
        context.close()


def test_play_sweeps_and_q_steps_choices(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    select(page, "omega")
    page.click("#pg-play")
    assert page.inner_text("#pg-play") == "■ stop"
    page.wait_for_function("window.pgLab.values.omega > -10", timeout=15_000)
    page.click("#pg-play")
    settle(page)
    assert page.inner_text("#pg-play") == "▶ play" and lab(page, "S.play") is None
    select(page, "labels")
    page.keyboard.press("q")
    settle(page)
    assert lab(page, "S.values.labels") is False
    assert not page.is_checked("#pg-v-labels input")


def test_save_and_load_json(lab_server, page, tmp_path):
    open_sheet(page, lab_server.url, "/labdemo?kappa=77&_sel=omega&_inc.omega=0.1", "labdemo")
    with page.expect_download() as info:
        page.click("#pg-save")
    download = info.value
    assert download.suggested_filename == "photogeom-labdemo.json"
    saved = tmp_path / "state.json"
    download.save_as(saved)
    doc = json.loads(saved.read_text())
    assert doc["values"]["kappa"] == 77 and doc["selected"] == "omega"
    assert doc["increments"] == {"omega": 0.1}
    # Move away, then load the file: the page comes back to the saved state.
    select(page, "kappa")
    for _ in range(3):
        page.keyboard.press("q")
        settle(page)
    # three presses: at least three steps (a press may outlast 0.2 s on a loaded machine)
    assert lab(page, "S.values.kappa") >= 80
    page.set_input_files("#pg-upload input[type=file]", str(saved))
    page.wait_for_function("window.pgLab && window.pgLab.values.kappa === 77", timeout=30_000)
    assert lab(page, "S.selected") == "omega" and lab(page, "S.inc.omega") == 0.1
    # A bad file gives one clear message.
    bad = tmp_path / "bad.json"
    bad.write_text('{"sheet": "labdemo", "values": {"omega": 300}}')
    page.set_input_files("#pg-upload input[type=file]", str(bad))
    page.wait_for_function("document.getElementById('pg-load-message').innerText !== ''")
    assert page.inner_text("#pg-load-message") == (
        "Could not load bad.json: parameter 'omega': 300 is outside the range -90 to 90"
    )


def test_export_downloads_a_valid_svg(lab_server, page, tmp_path):
    sheet, _ = kappa_sheet()
    open_sheet(page, lab_server.url, f"/{sheet.name}", sheet.name)
    with page.expect_download(timeout=60_000) as info:
        page.click("#pg-export-svg")
    download = info.value
    assert download.suggested_filename == f"photogeom-{sheet.name}.svg"
    path = tmp_path / "figure.svg"
    download.save_as(path)
    root = ElementTree.parse(path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert len(list(root.iter("{http://www.w3.org/2000/svg}path"))) > 10
    assert page.console_errors == []


def test_menu_switches_sheets_and_the_keys_follow(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?kappa=50", "labdemo")
    page.evaluate("window.__sameDocument = true")
    other = next(s for s in sheets_with_demo() if s.name != "labdemo")
    page.click(f"#pg-menu-{other.name}")
    page.wait_for_function("n => window.pgLab.sheet === n", arg=other.name, timeout=30_000)
    assert page.evaluate("window.__sameDocument") is True  # no page reload
    page.wait_for_function(f"location.pathname === '/{other.name}'")
    assert lab(page, "S.selected") in [p.name for p in other.parameters]
    frames0 = lab(page, "S.frames")
    page.keyboard.press("q")
    settle(page)
    assert lab(page, "S.frames") == frames0 + 1
    page.go_back()
    page.wait_for_function("window.pgLab.sheet === 'labdemo'", timeout=30_000)
    assert lab(page, "S.values.kappa") == 50
    assert page.console_errors == []


@pytest.mark.browser
def test_load_json_refusals_are_said_in_the_page(lab_server, page, tmp_path):
    # issue 15, defect 10: no accept filter drops a file without a word; a file over the
    # limit is refused in the page before it is sent
    from photogeom.lab.app.state import MAX_STATE_BYTES

    open_sheet(page, lab_server.url, "/perspective", "perspective")
    for name, raw, expect in (
        ("notes.txt", b"plain text\n", "Could not load notes.txt:"),
        ("photo.png", b"\x89PNG\r\n\x1a\n" + b"\0" * 64, "Could not load photo.png:"),
        ("huge.json", b" " * (MAX_STATE_BYTES + 1), "over the limit of"),
    ):
        path = tmp_path / name
        path.write_bytes(raw)
        page.set_input_files("#pg-upload input[type=file]", str(path))
        page.wait_for_function(
            "t => document.querySelector('#pg-load-message').innerText.includes(t)",
            arg=expect,
            timeout=20_000,
        )
        text = page.inner_text("#pg-load-message")
        assert len(text) <= 200 and page.is_visible("#pg-load-message"), text
    page.screenshot(path=str(SHOTS / "lab_load_refused.png"))
    assert lab(page, "S.sheet") == "perspective"  # the page keeps working
