"""The plotly.js internals that the lab's redraw path (assets/lab.js) relies on, each
checked in headless Chromium against the plotly.js the lab ships (4.1.1, bundled by the
pinned plotly 7.2): an upgrade that changes one of them fails here, by name, instead of
drawing wrong pictures.

- ``gd._fullData``: one full trace per trace, ``index`` its position, ``type``, ``x`` and
  ``y`` the very arrays of ``gd.data`` (taken by reference), ``_length`` the number of
  points; lab.js hands new coordinates to it (skipDefaults).
- ``gd._fullLayout._skipDefaults``: ``Plots.supplyDefaults`` (run by every Plotly call
  that changes a figure) deletes it and returns without rebuilding the defaults; lab.js
  sets it before ``Plotly.animate``.
- ``Plotly.animate`` with ``redraw: false`` keeps ``gd.data`` (the array) and takes the
  new coordinate arrays by reference; it leaves annotations alone.
- drawn panel titles: ``g.annotation[data-index=i] text.annotation-text`` holds one
  ``tspan`` with the bold text and ``data-unformatted`` the markup; lab.js writes new
  titles there and into ``gd.layout`` / ``gd._fullLayout`` annotations (retitle).
"""

from __future__ import annotations

from typing import Any

import pytest

pytestmark = pytest.mark.browser

GRAPH = "#pg-graph .js-plotly-plot .main-svg"
PLOTLY_JS = "4.1.1"

NEW_PLOT = """async () => {
  const div = document.createElement('div');
  div.id = 'internals';
  div.style.width = '600px';
  document.body.appendChild(div);
  window.gdTest = div;
  await Plotly.newPlot(div, [
    {type: 'scatter', mode: 'lines', x: [0, 1, 2], y: [0, 1, 0]},
    {type: 'scatter', mode: 'markers', x: [0, 2], y: [1, 1]},
  ], {annotations: [{text: '<b>Camera 1, c = 153.0 mm</b>', xref: 'paper', yref: 'paper',
                     x: 0.5, y: 1, showarrow: false}], height: 300}, {});
  return true;
}"""


def fresh_plot(page: Any, lab_server: Any) -> None:
    page.goto(lab_server.url + "/labdemo")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.Plotly")
    page.evaluate(NEW_PLOT)


def test_the_lab_runs_the_plotly_js_its_internals_were_checked_with(lab_server, page):
    fresh_plot(page, lab_server)
    version = page.evaluate("Plotly.version")
    assert version == PLOTLY_JS, (
        f"plotly.js {version}: assets/lab.js uses internals checked with {PLOTLY_JS}; "
        "check every test of this module and lift the pin in pyproject.toml with them"
    )


def test_internal_fullData_holds_the_traces_arrays_by_reference(lab_server, page):
    fresh_plot(page, lab_server)
    checks = page.evaluate(
        """() => { const gd = window.gdTest, f = gd._fullData;
      return {isArray: Array.isArray(f), length: f && f.length,
        index: f.map(t => t.index), type: f.map(t => t.type),
        sameX: f.map((t, k) => t.x === gd.data[k].x), sameY: f.map((t, k) => t.y === gd.data[k].y),
        length_: f.map(t => t._length)}; }"""
    )
    assert checks["isArray"] and checks["length"] == 2, "gd._fullData is not one entry a trace"
    assert checks["index"] == [0, 1], "gd._fullData[k].index is not the trace's position"
    assert checks["type"] == ["scatter", "scatter"], "gd._fullData[k].type changed"
    assert checks["sameX"] == [True, True] and checks["sameY"] == [True, True], (
        "gd._fullData no longer takes x and y by reference from gd.data"
    )
    assert checks["length_"] == [3, 2], "gd._fullData[k]._length is not the number of points"


def test_internal_skipDefaults_is_read_and_cleared_by_supplyDefaults(lab_server, page):
    fresh_plot(page, lab_server)
    result = page.evaluate(
        """async () => { const gd = window.gdTest, before = gd._fullLayout, data = gd._fullData;
      gd._fullLayout._skipDefaults = true;
      await Plotly.restyle(gd, {opacity: 0.5}, [1]);  // runs Plots.supplyDefaults
      const skipped = gd._fullLayout === before && gd._fullData === data;
      const cleared = !('_skipDefaults' in gd._fullLayout);
      await Plotly.restyle(gd, {opacity: 0.6}, [1]);
      const rebuilt = gd._fullLayout !== before && gd._fullData !== data &&
        gd._fullData[1].opacity === 0.6;
      return [skipped, cleared, rebuilt]; }"""
    )
    assert result == [True, True, True], (
        "Plots.supplyDefaults no longer skips once for gd._fullLayout._skipDefaults "
        f"(skipped, cleared, rebuilt next time: {result})"
    )


def test_animate_without_redraw_keeps_gd_data_and_leaves_annotations(lab_server, page):
    fresh_plot(page, lab_server)
    result = page.evaluate(
        """async () => { const gd = window.gdTest, data = gd.data;
      const x = [0, 1, 2], y = [1, 0, 1];
      await Plotly.animate(gd, {data: [{x: x, y: y}], traces: [0]}, {
        transition: {duration: 0}, frame: {duration: 0, redraw: false}, mode: 'immediate'});
      const path = gd.querySelector('.scatterlayer .trace path.js-line').getAttribute('d');
      const title = gd.querySelector("g.annotation[data-index='0'] text.annotation-text");
      return {sameArray: gd.data === data, byReference: gd.data[0].x === x && gd.data[0].y === y,
              path: path, title: title && title.textContent}; }"""
    )
    assert result["sameArray"], "Plotly.animate replaced gd.data (lab.js compares it)"
    assert result["byReference"], "Plotly.animate copies the coordinate arrays"
    assert result["title"] == "Camera 1, c = 153.0 mm"
    fresh = page.evaluate(
        """async () => { const gd = window.gdTest;
      await Plotly.newPlot(gd, JSON.parse(JSON.stringify(gd.data)), gd.layout);
      return gd.querySelector('.scatterlayer .trace path.js-line').getAttribute('d'); }"""
    )
    assert result["path"] == fresh, "Plotly.animate drew another line than a fresh plot"


def test_internal_drawn_panel_titles_are_one_tspan(lab_server, page):
    fresh_plot(page, lab_server)
    drawn = page.evaluate(
        """() => { const gd = window.gdTest;
      const node = gd.querySelector("g.annotation[data-index='0'] text.annotation-text");
      return node && {children: Array.from(node.children).map(c => c.nodeName),
        span: node.children[0] && node.children[0].textContent,
        grandchildren: node.children[0] && node.children[0].children.length,
        unformatted: node.getAttribute('data-unformatted'),
        full: gd._fullLayout.annotations[0].text, layout: gd.layout.annotations[0].text}; }"""
    )
    assert drawn is not None, "no g.annotation[data-index] text.annotation-text for a title"
    assert drawn["children"] == ["tspan"] and drawn["grandchildren"] == 0, (
        f"a bold title is no longer drawn as one tspan: {drawn['children']}"
    )
    assert drawn["span"] == "Camera 1, c = 153.0 mm"
    assert drawn["unformatted"] == "<b>Camera 1, c = 153.0 mm</b>", "data-unformatted changed"
    assert drawn["full"] == drawn["layout"] == "<b>Camera 1, c = 153.0 mm</b>", (
        "gd._fullLayout.annotations[i].text is not the title's markup"
    )


def test_the_lab_takes_its_fast_path_on_a_held_key(lab_server, page):
    """The internals above are what the lab's held-key path uses: it must be taken (a
    frame moved with the defaults handed over), or the checks above guard nothing."""
    page.goto(lab_server.url + "/labdemo?_sel=kappa")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.pgLab.sheet === 'labdemo' && window.Plotly")
    page.evaluate("window.__skipped = 0")
    page.evaluate(
        """() => { const S = window.pgLab; const count = () => {
        if (S.skipped) { window.__skipped += 1; } requestAnimationFrame(count); }; count(); }"""
    )
    frames = page.evaluate("window.pgLab.frames")
    page.keyboard.down("q")
    page.wait_for_function(f"window.pgLab.frames >= {frames + 4}", timeout=20_000)
    page.keyboard.up("q")
    page.wait_for_function("!window.pgLab.inflight && !window.pgLab.dirty && !window.pgLab.hold")
    assert page.evaluate("window.__skipped") > 0, (
        "the held key never handed coordinates to gd._fullData (skipDefaults refused)"
    )
    assert page.evaluate("window.pgLab.errors") == 0
