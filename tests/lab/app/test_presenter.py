"""The presenter view (``_view=present``, key V): no controls, the picture and read-outs
large, still driven by the keys; the URL keeps the view.

Screenshots go to /tmp/photogeom-shots/ (presenter-*.png).
"""

from __future__ import annotations

from typing import Any

import pytest

from lab_support import SHOTS, lab, open_sheet, settle

pytestmark = pytest.mark.browser

#: Font sizes (CSS px) a room can read from the back when projected at 1400 px wide.
TICK_PX, TITLE_PX, READOUT_PX, BAR_PX = 18, 20, 20, 28


SIZES = """() => {
  const px = (sel) => Array.from(document.querySelectorAll(sel)).map(
    n => parseFloat(getComputedStyle(n).fontSize));
  const min = (a) => a.length ? Math.min(...a) : 0;
  return {
    ticks: min(px('#pg-graph .xaxislayer-above text, #pg-graph .yaxislayer-above text')),
    titles: min(px('#pg-graph g.annotation text')),
    readouts: min(px('#pg-readouts td')),
    bar: min(px('#pg-present-value')),
  };
}"""


def visible_controls(page: Any) -> bool:
    return page.is_visible(".pg-side") and page.is_visible(".pg-header")


def test_presenter_view_hides_the_controls_and_shows_everything_large(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?_view=present&_sel=kappa", "labdemo")
    settle(page)
    assert not visible_controls(page)
    assert page.is_visible("#pg-present-bar")
    assert page.inner_text("#pg-present-name") == "κ (kappa)"
    assert page.inner_text("#pg-present-value") == "= 30 deg"
    sizes = page.evaluate(SIZES)
    assert sizes["ticks"] >= TICK_PX and sizes["titles"] >= TITLE_PX, sizes
    assert sizes["readouts"] >= READOUT_PX and sizes["bar"] >= BAR_PX, sizes
    # the picture takes the page's width, and more height (at most the screen's)
    graph = page.locator("#pg-graph").bounding_box()
    assert graph["width"] >= 0.9 * 1400 and 1.5 * 460 <= graph["height"] <= 1000
    page.screenshot(path=str(SHOTS / "presenter-labdemo.png"))
    # still driven by the keys: Q moves kappa, the bar and the read-out follow
    frames = lab(page, "S.frames")
    page.keyboard.press("q")
    settle(page)
    steps = lab(page, "S.frames") - frames  # 1, or more if the press outlasted 0.2 s
    assert steps >= 1
    kappa = 30 + steps
    assert page.inner_text("#pg-present-value") == f"= {kappa} deg"
    page.wait_for_function(
        "t => document.querySelector('#pg-readouts').innerText.includes(t)", arg=f"{kappa}.000"
    )
    page.keyboard.press("a")
    assert page.inner_text("#pg-present-name") == "ω (omega)"
    page.wait_for_function("location.search.includes('_sel=omega')")
    assert f"kappa={kappa}&" in page.url and page.url.endswith("&_view=present")
    # the fonts stay large on the fast redraw path (held key)
    assert page.evaluate(SIZES)["ticks"] >= TICK_PX
    assert page.console_errors == []


def test_v_switches_the_view_and_the_url_keeps_it(lab_server, page, browser):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    assert visible_controls(page) and not page.is_visible("#pg-present-bar")
    normal = page.evaluate(SIZES)
    page.keyboard.press("v")
    settle(page)
    page.wait_for_function("location.search.includes('_view=present')")
    assert not visible_controls(page)
    large = page.evaluate(SIZES)
    assert large["ticks"] >= 1.5 * normal["ticks"] and large["readouts"] > normal["readouts"]
    url = page.url
    page.keyboard.press("v")
    settle(page)
    page.wait_for_function("!location.search.includes('_view')")
    assert visible_controls(page)
    assert page.evaluate(SIZES)["ticks"] == normal["ticks"]
    # a link with the view opens in it
    other = browser.new_page(viewport={"width": 1400, "height": 1000})
    try:
        open_sheet(other, lab_server.url, url.removeprefix(lab_server.url), "labdemo")
        settle(other)
        assert not visible_controls(other)
        assert other.evaluate(SIZES)["ticks"] >= TICK_PX
    finally:
        other.close()
    assert page.console_errors == []


def test_a_bad_view_gives_a_message_and_the_normal_page(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?_view=cinema", "labdemo")
    assert visible_controls(page)
    assert "_view: expected 'present' or nothing, got 'cinema'" in page.inner_text("#pg-message")


@pytest.mark.parametrize("sheet", ["cameras", "parallelogram", "stereo_pair"])
def test_presenter_view_of_real_sheets(lab_server, page, sheet):
    from photogeom.lab.sheets import all_sheets

    if sheet not in {s.name for s in all_sheets()}:
        pytest.skip(f"the {sheet} sheet is not registered")
    open_sheet(page, lab_server.url, f"/{sheet}?_view=present", sheet)
    settle(page)
    page.keyboard.down("q")
    page.wait_for_timeout(600)
    page.keyboard.up("q")
    settle(page)
    assert lab(page, "S.errors") == 0
    sizes = page.evaluate(SIZES)
    assert sizes["ticks"] >= TICK_PX and sizes["titles"] >= TITLE_PX, sizes
    page.screenshot(path=str(SHOTS / f"presenter-{sheet}.png"), full_page=True)
    assert page.console_errors == []
