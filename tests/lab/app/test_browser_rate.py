"""The lab's frame loop ahead of the drawing (assets/lab.js): while a held key's frame
is drawn, the next frame (or two, pgLab.depth) is already asked for; every drawn frame
is painted (no two draws in one animation frame), none is skipped or drawn twice; a
frame whose values are no longer the page's when it arrives is dropped, never drawn.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

import pytest

from lab_support import lab, open_sheet, settle
from photogeom.lab.sheets import all_sheets

pytestmark = pytest.mark.browser

#: Record, once per animation frame, the number of drawn frames, the drawn kappa and the
#: number of frames asked for and not drawn.
RECORD = """() => {
  const S = window.pgLab;
  window.__ticks = [];
  const tick = () => {
    window.__ticks.push([S.frames, S.good.kappa, S.pending.length]);
    if (window.__ticks.length < 20000) { requestAnimationFrame(tick); }
  };
  requestAnimationFrame(tick);
}"""

#: Every /api/frame request of the page waits this long before it is sent.
SLOW_FRAMES = """ms => {
  const plain = window.fetch;
  window.fetch = (url, options) => String(url).indexOf('/api/frame/') >= 0
    ? new Promise(resolve => setTimeout(resolve, ms)).then(() => plain(url, options))
    : plain(url, options);
}"""


def hold_until(page: Any, frames: int) -> None:
    start = lab(page, "S.frames")
    page.keyboard.down("q")
    page.wait_for_function(f"window.pgLab.frames >= {start + frames}", timeout=30_000)
    page.keyboard.up("q")
    settle(page)


@pytest.mark.parametrize("depth", [1, 2])
def test_a_held_key_asks_for_the_next_frame_while_one_is_drawn(lab_server, page, depth):
    """The lab asks for one frame ahead (``depth`` 1); the benchmark's peer, two."""
    open_sheet(page, lab_server.url, "/labdemo?_sel=kappa&kappa=30", "labdemo")
    page.evaluate(f"window.pgLab.depth = {depth}")
    page.mouse.click(5, 990)  # the page, not a field
    page.evaluate(RECORD)
    hold_until(page, 2)  # the read-outs drawn by lab.js once
    page.evaluate("document.querySelector('#pg-readouts td').__kept = true")
    hold_until(page, 12)
    assert lab(page, "S.ahead") > 0, "no frame was asked for while the last one was drawn"
    assert lab(page, "S.errors") == 0 and page.console_errors == []
    ticks = page.evaluate("window.__ticks")
    ahead = max(t[2] for t in ticks)
    assert ahead == depth, f"at most {ahead} frames were asked for ahead, not {depth}"
    counts = [t[0] for t in ticks]
    jumps = [b - a for a, b in pairwise(counts)]
    assert max(jumps) == 1, "two frames were drawn in one animation frame (one never seen)"
    # each drawn frame one step (1 degree) on from the last: none skipped or drawn twice
    drawn = [t[1] for a, t in zip(counts, ticks[1:], strict=False) if t[0] != a]
    steps = {round(b - a, 9) for a, b in pairwise(drawn)}
    assert steps == {1.0}, f"drawn kappas moved by {sorted(steps)}, not one step a frame"
    # released: the last picture is of the values shown
    final = lab(page, "S.values.kappa")
    assert lab(page, "S.good.kappa") == final
    assert f"κ = {final:g}°" in page.inner_text("#pg-title")
    # the read-out tables kept, their cells rewritten
    assert page.evaluate("document.querySelector('#pg-readouts td').__kept === true")
    assert f"{final:.3f}°" in page.inner_text("#pg-readouts")


def test_a_frame_of_old_values_is_dropped_not_drawn(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo?_sel=kappa&kappa=30", "labdemo")
    page.mouse.click(5, 990)
    page.evaluate(SLOW_FRAMES, 400)
    page.evaluate(RECORD)
    frames = lab(page, "S.frames")
    page.keyboard.press("q")  # kappa 31 asked for; its request waits 400 ms
    assert lab(page, "S.inflight") and lab(page, "S.values.kappa") == 31
    page.fill("#pg-v-kappa", "123")
    page.keyboard.press("Enter")  # typed while the frame of 31 is on its way
    page.wait_for_function(f"window.pgLab.frames > {frames}", timeout=30_000)
    settle(page)
    assert lab(page, "S.dropped") >= 1
    drawn = {t[1] for t in page.evaluate("window.__ticks")}
    assert 31 not in drawn, "the frame of the old value (31) was drawn"
    assert lab(page, "S.good.kappa") == 123 and lab(page, "S.frames") == frames + 1
    assert "κ = 123°" in page.inner_text("#pg-title")
    assert lab(page, "S.errors") == 0 and page.console_errors == []


#: What the graph shows: every trace's paths and texts, every image (where, what),
#: every tick label and title.
DRAWN = """() => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  const attrs = (n, names) => names.map(a => n.getAttribute(a)).join('|');
  return {
    traces: Array.from(gd.querySelectorAll('.scatterlayer > g.trace')).map(g =>
      Array.from(g.querySelectorAll('path, text')).map(n =>
        attrs(n, ['class', 'd', 'transform', 'style', 'x', 'y']) + '|' + n.textContent)),
    images: Array.from(gd.querySelectorAll('image')).map(n =>
      attrs(n, ['x', 'y', 'width', 'height', 'href', 'preserveAspectRatio', 'opacity'])),
    ticks: Array.from(gd.querySelectorAll('.xtick text, .ytick text')).map(n => n.textContent),
    titles: Array.from(gd.querySelectorAll('g.annotation text')).map(n => n.textContent)};
}"""
#: A fresh plot of the frame the server sends for the drawn values.
FRESH_PLOT = """async () => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot'), S = window.pgLab;
  const query = S.order.map(n => n + '=' + encodeURIComponent(String(S.good[n]))).join('&');
  const frame = await (await fetch('/api/frame/' + S.sheet + '?' + query)).json();
  await Plotly.newPlot(gd, frame.data, frame.layout, gd._context);
}"""


#: Sheets whose images move while their default parameter is held.
MOVING_IMAGES = ("stereo_pair", "resampling")


#: Sheets whose fixed axis ranges move now and then while their default parameter is
#: held at its own step (the output pixel grid that follows the transformed image, 4
#: pixels at a time: once in 40 frames of a0; the frames between are drawn directly by
#: lab.js, so the move must draw those traces again too, and a shift of these
#: equal-aspect axes is drawn by rangesDirect): held for 45 frames. (The parallelogram
#: sheet keeps its ranges while a camera key is held since f1b08bd.)
MOVING_RANGES = ("grid_transform",)


@pytest.mark.parametrize("sheet", [s.name for s in all_sheets()])
def test_held_frames_draw_what_a_fresh_plot_draws_on_every_sheet(lab_server, page, sheet):
    """Whatever path a held key's frames take (Plotly.react, traces moved by
    Plotly.animate, axis ranges moved with them, titles written in place, images updated
    alone where a marker cloud drawn as an image or a resampled raster moves), what they
    leave is what a fresh plot of the same frame draws: traces, images, ticks and
    titles; and after the first frame they take the fast path, not Plotly.react."""
    open_sheet(page, lab_server.url, f"/{sheet}", sheet)
    page.mouse.click(5, 990)
    if sheet not in MOVING_RANGES:
        page.keyboard.press("Shift+W")  # small steps: the held key stays within the range
    images0, ranges0, reacts0 = lab(page, "[S.imagesMoved, S.rangesMoved, S.reacts]")
    shifts0 = lab(page, "S.rangesDirect")
    hold_until(page, 45 if sheet in MOVING_RANGES else 4)
    held = page.evaluate(DRAWN)
    if sheet in MOVING_IMAGES:
        assert held["images"], f"{sheet} draws no image"
        assert lab(page, "S.imagesMoved") > images0, "no frame took the images' fast path"
    if sheet in MOVING_RANGES:
        assert lab(page, "S.rangesMoved") > ranges0, "no frame moved its axis ranges"
        assert lab(page, "S.rangesDirect") > shifts0, "no range move drawn by rangesDirect"
    # the first frame after the page's own figure goes through Plotly.react, the others
    # only where the figure's structure changes (the parallelogram's vanishing point
    # labels at some azimuths): a few
    reacts, frames = lab(page, "[S.reacts, S.frames]")
    reacts -= reacts0
    assert reacts <= 1 + frames // 4, (
        f"{sheet}: {reacts} of {frames} held frames went through Plotly.react"
    )
    page.evaluate(FRESH_PLOT)
    fresh = page.evaluate(DRAWN)
    for part in ("images", "ticks", "titles", "traces"):
        assert held[part] == fresh[part], (
            f"{sheet}: the held frame's {part} differ from a fresh plot"
        )
    assert lab(page, "S.errors") == 0 and page.console_errors == []
    page.screenshot(path=f"/tmp/r1_held_{sheet}.png", full_page=True)
