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
- the direct path (drawDirect): ``gd._fullLayout.xaxis<n>`` has ``type``, ``_length`` and
  ``c2p`` (data to the panel's pixels, the translate() of a drawn marker); the full
  traces' ``uid``, ``visible``, ``mode``, ``fill``, ``line.shape``, ``connectgaps``; one
  ``g.trace.scatter.trace<uid>`` a trace, its ``g.lines > path.js-line`` one a line part
  (a lone point too: "Mx,y"). What it writes into them is compared with Plotly's drawing in
  test_browser_direct.py (gaps, dashes, fills, markers, labels).
- layout images (the direct path's imageWrites): an image below the traces on axis refs
  is drawn in its panel's ``imagelayer``, one above in ``_imageUpperLayer``, each an
  ``<image>`` whose d3 datum (``__data__``) has the image's ``_index``, refs and layer;
  its ``x`` is ``xaxis.r2p(x) + xaxis._offset + width * offset`` (offset 0, -1/2, -1 for
  left, center, right), its ``width`` ``|xaxis.l2p(sizex) - xaxis.l2p(0)|`` (the same
  for y, height, top, middle, bottom), its source in ``xlink:href`` and ``node._imgSrc``;
  Plotly writes the href only when ``_imgSrc`` is another source, and its join of images
  keeps a node whose datum's place (xref, x, sizex, yref, y, sizey) is the new image's.
- calcdata after the direct path: ``Plotly.animate`` computes every trace's calcdata
  again (not only the animated ones'), ``Plotly.react`` a trace's when given a new array,
  ``Plotly.update`` those of the traces it restyles.
- range moves (rangesDirect, updateRanges): ``Plotly.update`` of a free axis's range
  alone keeps ``gd.calcdata`` (the axes and traces drawn again, nothing computed); of an
  axis tied by ``scaleanchor`` it computes the figure again, because the full axis has a
  ``_constraintGroup`` when plotly.js works out the edit, in the call; with that field
  set to null for the call (and put back after it) the same edit keeps calcdata and the
  full layout's axes, and when the range keeps its span it draws what a fresh plot of
  the new ranges draws (domains, ticks, the axes' maps).
"""

from __future__ import annotations

from typing import Any

import numpy as np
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


DIRECT_PLOT = """async () => {
  const div = document.createElement('div');
  div.id = 'internals-direct';
  div.style.width = '600px';
  document.body.appendChild(div);
  await Plotly.newPlot(div, [
    {type: 'scatter', mode: 'lines', x: [0, 1, null, 2, null, 3, 4],
     y: [0, 1, null, 0, null, 1, 1]},
    {type: 'scatter', mode: 'markers', x: [0.5, 2.5], y: [0.5, 0.25]},
  ], {height: 300, xaxis: {range: [-1, 5], autorange: false},
      yaxis: {range: [-1, 2], autorange: false}}, {});
  return true;
}"""


def direct_plot(page: Any, lab_server: Any) -> None:
    page.goto(lab_server.url + "/labdemo")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.Plotly")
    page.evaluate(DIRECT_PLOT)


def test_internal_axes_map_data_to_the_drawn_pixels(lab_server, page):
    direct_plot(page, lab_server)
    found = page.evaluate(
        """() => { const gd = document.getElementById('internals-direct');
      const L = gd._fullLayout, xa = L.xaxis, ya = L.yaxis, f = gd._fullData;
      const g = k => gd.querySelector('g.trace.scatter.trace' + f[k].uid);
      return {type: [xa.type, ya.type], length: [xa._length, ya._length],
        plot: Number(gd.querySelector('clipPath[id$="xyplot"] rect').getAttribute('width')),
        c2p: typeof xa.c2p === 'function' && typeof ya.c2p === 'function' &&
          [xa.c2p(0.5), ya.c2p(0.5), xa.c2p(null)],
        marks: Array.from(g(1).querySelectorAll('g.points > path.point')).map(
          p => p.getAttribute('transform')),
        fields: f.map(t => [typeof t.uid, t.visible, t.mode, t.fill, t.line && t.line.shape,
                            t.connectgaps, !!t._needsCull]),
        groups: f.map(t => gd.querySelectorAll('g.trace.scatter.trace' + t.uid).length),
        lines: Array.from(g(0).querySelectorAll('g.lines > path.js-line')).map(
          p => p.getAttribute('d'))}; }"""
    )
    assert found["type"] == ["linear", "linear"], "a default axis is no longer 'linear'"
    assert found["length"][0] == found["plot"], "xaxis._length is not the plot's width"
    x, y, bad = found["c2p"]
    assert f"translate({x},{y})" == found["marks"][0], (
        "a marker is no longer drawn at translate(xaxis.c2p(x),yaxis.c2p(y))"
    )
    assert bad is None or bad != bad or not isinstance(bad, int | float), "c2p(null) is a number"
    assert found["fields"][0] == ["string", True, "lines", "none", "linear", False, False]
    assert found["fields"][1][:4] == ["string", True, "markers", "none"]
    assert found["groups"] == [1, 1], "not one g.trace.scatter.trace<uid> a trace"
    lone = "M" + ",".join(
        str(v)
        for v in page.evaluate(
            "(() => { const L = document.getElementById('internals-direct')._fullLayout;"
            " return [L.xaxis.c2p(2), L.yaxis.c2p(0)]; })()"
        )
    )
    assert len(found["lines"]) == 3 and found["lines"][1] == lone, (
        f"a lone point between gaps is no longer a path of its own ({found['lines']})"
    )


def test_internal_calcdata_is_computed_again_by_animate_react_and_update(lab_server, page):
    direct_plot(page, lab_server)
    result = page.evaluate(
        """async () => { const gd = document.getElementById('internals-direct');
      const xs = () => gd.calcdata[1].map(d => d.x);
      // as the direct path leaves them: new arrays in gd.data and _fullData, calcdata old
      gd.data[1].x = gd._fullData[1].x = [1.5, 3.5];
      const stale = xs();
      await Plotly.animate(gd, {data: [{x: [0, 1, null, 2, null, 3, 4.5]}], traces: [0]}, {
        transition: {duration: 0}, frame: {duration: 0, redraw: false}, mode: 'immediate'});
      const animated = xs();
      gd.data[1].x = gd._fullData[1].x = [2, 3];
      await Plotly.react(gd, [gd.data[0], Object.assign({}, gd.data[1], {x: [2, 3].slice()})],
                         gd.layout);
      const reacted = xs();
      gd.data[1].x = gd._fullData[1].x = [1, 4];
      await Plotly.update(gd, {x: [[1, 4].slice()]}, {'xaxis.range': [-2, 6]}, [1]);
      const updated = xs();
      const mark = gd.querySelector('g.trace.scatter.trace' + gd._fullData[1].uid +
                                    ' g.points > path.point').getAttribute('transform');
      return {stale, animated, reacted, updated, mark,
              expected: 'translate(' + gd._fullLayout.xaxis.c2p(1) + ',' +
                        gd._fullLayout.yaxis.c2p(0.5) + ')'}; }"""
    )
    assert result["stale"] == [0.5, 2.5]
    assert result["animated"] == [1.5, 3.5], (
        "Plotly.animate no longer computes the calcdata of traces it does not animate"
    )
    assert result["reacted"] == [2, 3], "Plotly.react of a new array kept the old calcdata"
    assert result["updated"] == [1, 4], "Plotly.update of a trace kept its old calcdata"
    assert result["mark"] == result["expected"]


IMAGE_PLOT = """async () => {
  const div = document.createElement('div');
  div.id = 'internals-images';
  div.style.width = '600px';
  document.body.appendChild(div);
  const png = color => { const c = document.createElement('canvas'); c.width = 4; c.height = 4;
    const g = c.getContext('2d'); g.fillStyle = color; g.fillRect(0, 0, 4, 4);
    return c.toDataURL('image/png'); };
  window.__png = png;
  await Plotly.newPlot(div, [{type: 'scatter', mode: 'markers', x: [0, 4], y: [0, 2]}], {
    height: 300, xaxis: {range: [-1, 5], autorange: false},
    yaxis: {range: [-1, 3], autorange: false}, images: [
      {source: png('red'), xref: 'x', yref: 'y', x: 0.5, y: 2, sizex: 2, sizey: 1.5,
       sizing: 'stretch', layer: 'below'},
      {source: png('blue'), xref: 'x', yref: 'y', x: 3, y: 1, sizex: 1, sizey: 1,
       sizing: 'contain', xanchor: 'center', yanchor: 'bottom', layer: 'above'}]}, {});
  return true;
}"""


def test_internal_layout_images_are_drawn_where_lab_js_finds_and_moves_them(lab_server, page):
    page.goto(lab_server.url + "/labdemo")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.Plotly")
    page.evaluate(IMAGE_PLOT)
    found = page.evaluate(
        """async () => { const gd = document.getElementById('internals-images');
      const L = gd._fullLayout, xa = L.xaxis, ya = L.yaxis, XLINK = 'http://www.w3.org/1999/xlink';
      const nodes = Array.from(gd.querySelectorAll('image'));
      const node = i => nodes.filter(n => n.__data__ && n.__data__._index === i)[0];
      const expected = (f, xo, yo) => {
        const w = Math.abs(xa.l2p(f.sizex) - xa.l2p(0)), h = Math.abs(ya.l2p(f.sizey) - ya.l2p(0));
        const x = xa.r2p(f.x) + xa._offset + w * xo, y = ya.r2p(f.y) + ya._offset + h * yo;
        return [x, y, w, h].map(String);
      };
      const box = n => ['x', 'y', 'width', 'height'].map(a => n.getAttribute(a));
      const out = {count: nodes.length,
        datum: [0, 1].map(i => { const d = node(i).__data__;
          return [d.xref, d.yref, d.layer, d.visible]; }),
        lower: L._plots.xy.imagelayer.node().contains(node(0)),
        upper: L._imageUpperLayer.node().contains(node(1)),
        box: [box(node(0)), box(node(1))],
        expected: [expected(L.images[0], 0, 0), expected(L.images[1], -0.5, -1)],
        href: [0, 1].map(i => node(i).getAttributeNS(XLINK, 'href') === L.images[i].source &&
                               node(i)._imgSrc === L.images[i].source)};
      // the source Plotly last wrote: an update to it leaves the href alone
      const kept = node(0), green = window.__png('green'), red = L.images[0].source;
      kept._imgSrc = green;
      await Plotly.update(gd, {}, {images: [Object.assign({}, gd.layout.images[0], {source: green}),
                                            gd.layout.images[1]]});
      out.skipsSameSource = node(0) === kept && kept.getAttributeNS(XLINK, 'href') === red;
      // a node whose datum has the new place is kept by the next join (and drawn there)
      const moved = Object.assign({}, gd.layout.images[0], {x: 1.5, sizex: 1});
      ['x', 'sizex'].forEach(k => { kept.__data__[k] = moved[k]; });
      await Plotly.update(gd, {}, {images: [moved, gd.layout.images[1]]});
      out.keptByPlace = node(0) === kept;
      out.movedBox = [box(node(0)), expected(gd._fullLayout.images[0], 0, 0)];
      return out; }"""
    )
    assert found["count"] == 2
    assert found["datum"] == [["x", "y", "below", True], ["x", "y", "above", True]], (
        "a drawn image's __data__ no longer holds its _index, refs, layer and visible"
    )
    assert found["lower"], "an image below the traces on axis refs is not in the imagelayer"
    assert found["upper"], "an image above the traces is not in _imageUpperLayer"
    assert found["box"] == found["expected"], (
        "an image's x, y, width, height are no longer r2p + _offset + anchor offsets and "
        f"|l2p(size) - l2p(0)|: {found['box']} against {found['expected']}"
    )
    assert found["href"] == [True, True], "the source is no longer in xlink:href and _imgSrc"
    assert found["skipsSameSource"], "Plotly writes the href although _imgSrc is the source"
    assert found["keptByPlace"], "Plotly's join of images no longer keys a node by its place"
    assert found["movedBox"][0] == found["movedBox"][1], found["movedBox"]


#: Two figures of equal-aspect axes (y scaleanchor x, constrain domain), one to move and
#: one to plot fresh; Plotly.update of x ranges: free, tied, tied with the constraint
#: group hidden for the call (as lab.js's updateRanges does); what each leaves.
ANCHORED = """async () => {
  const make = id => { const div = document.createElement('div'); div.id = id;
    div.style.width = '600px'; document.body.appendChild(div); return div; };
  const figure = (x0, anchored) => ({data: [
      {type: 'scatter', mode: 'lines+markers', x: [0, 4, 8], y: [0, 3, 1]}],
    layout: {height: 300, width: 600, margin: {l: 40, r: 10, t: 10, b: 30},
      xaxis: {range: [x0, x0 + 10], autorange: false, constrain: 'domain'},
      yaxis: Object.assign({range: [-1, 4], autorange: false, constrain: 'domain'},
                           anchored ? {scaleanchor: 'x'} : {})}});
  const drawn = gd => { const L = gd._fullLayout, xa = L.xaxis, ya = L.yaxis;
    return {domain: [xa.domain, ya.domain], length: [xa._length, ya._length],
      offset: [xa._offset, ya._offset], c2p: [xa.c2p(3), ya.c2p(2)],
      ticks: Array.from(gd.querySelectorAll('g.xtick text, g.ytick text')).map(
        t => [t.textContent, t.getAttribute('transform'), t.getAttribute('x'),
              t.getAttribute('y')])}; };
  const out = {};
  const free = make('internals-free'), f0 = figure(0, false);
  await Plotly.newPlot(free, f0.data, f0.layout);
  let cd = free.calcdata;
  await Plotly.update(free, {}, {'xaxis.range': [1, 11]});
  out.freeKept = free.calcdata === cd;
  const tied = make('internals-tied'), t0 = figure(0, true);
  await Plotly.newPlot(tied, t0.data, t0.layout);
  out.group = !!tied._fullLayout.xaxis._constraintGroup;
  cd = tied.calcdata;
  await Plotly.update(tied, {}, {'xaxis.range': [1, 11]});
  out.tiedKept = tied.calcdata === cd;
  cd = tied.calcdata;
  const ax = tied._fullLayout.xaxis, group = ax._constraintGroup;
  ax._constraintGroup = null;
  let done;
  try { done = Plotly.update(tied, {}, {'xaxis.range': [2.5, 12.5]}); }
  finally { ax._constraintGroup = group; }
  await done;
  out.hiddenKept = tied.calcdata === cd;
  out.sameAxis = tied._fullLayout.xaxis === ax && ax._constraintGroup === group;
  out.moved = drawn(tied);
  const fresh = make('internals-fresh'), f1 = figure(2.5, true);
  await Plotly.newPlot(fresh, f1.data, f1.layout);
  out.fresh = drawn(fresh);
  return out;
}"""


def test_internal_a_range_edit_of_a_tied_axis_computes_the_figure_unless_its_group_is_hidden(
    lab_server, page
):
    page.goto(lab_server.url + "/labdemo")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function("window.pgLab && window.Plotly")
    found = page.evaluate(ANCHORED)
    assert found["freeKept"], "a range edit of a free axis now computes calcdata again"
    assert found["group"], "an equal-aspect axis has no _constraintGroup"
    assert not found["tiedKept"], (
        "a range edit of a tied axis no longer computes the figure: updateRanges not needed"
    )
    assert found["hiddenKept"], "hiding _constraintGroup no longer takes the free axes' path"
    assert found["sameAxis"], "the full axis was rebuilt, or its constraint group lost"
    moved, fresh = found["moved"], found["fresh"]
    assert moved["ticks"] == fresh["ticks"], "the shifted axes' ticks are not a fresh plot's"
    for name in ("domain", "length", "offset", "c2p"):
        assert np.allclose(moved[name], fresh[name], rtol=0, atol=1e-9), (
            f"the shifted axes' {name} {moved[name]}, a fresh plot's {fresh[name]}"
        )
