"""The held-key frames that assets/lab.js draws without Plotly (drawDirect) against what
Plotly.react draws from the same frame, sheet by sheet.

A key is held until frames were drawn directly; the last one's SVG (every line part's
``d``, every fill's ``d``, every marker's ``transform``, every label's ``x``/``y``) and a
screenshot are taken; then the page's own sync (one Plotly.react of that frame) draws
it again and the same is taken from Plotly's drawing. Lines and fills: Plotly leaves out
points closer than its simplification tolerance to the line (max(width, 3) / 4 px, at
least 0.75 px, growing off screen), lab.js draws every point: each vertex inside the
plot of one path lies within :data:`LINE_TOL_PX` of the other path, both ways. Markers
and labels: the same pixel position (both come from ``xaxis.c2p``, rounded by Plotly to
0.01 px). Layout images (the Monte Carlo clouds of "parallelogram", the point cloud of
"stereo_pair", the crops of "resampling" change every frame): each drawn ``<image>``'s
href and box (x, y, width, height) within :data:`POINT_TOL_PX` of a fresh plot of the
figure Plotly holds after the sync (the sync itself may leave images that are in step).
The screenshots (the direct frame's and the fresh plot's, every image loaded) differ in at
most :data:`PIXEL_FRACTION` of the graph's pixels. The same drawing 1.5 px to the right
fails the comparison (it can fail).
"""

from __future__ import annotations

import contextlib
import io
import re
from typing import Any

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Error as PlaywrightError

from lab_support import lab, open_sheet, settle
from photogeom.lab.sheets import all_sheets

pytestmark = pytest.mark.browser

LINE_TOL_PX = 1.0
POINT_TOL_PX = 0.011
#: Pixels whose colour differs by more than PIXEL_STEP in a channel, of the graph's.
PIXEL_FRACTION = 0.002
PIXEL_STEP = 64
#: Sheets whose held default parameter must be drawn directly.
LIGHT = ("perspective", "pushbroom_events", "grid_transform", "laser", "geocentric")

#: The drawn SVG of every scatter trace, by trace uid, with its plot's size in pixels.
CAPTURE = """(selector) => {
  const gd = document.querySelector(selector || '#pg-graph .js-plotly-plot'), out = {};
  gd._fullData.forEach(f => {
    const g = gd.querySelector('g.trace.scatter.trace' + f.uid);
    if (!g) { return; }
    const key = f.index + ':' + f.uid;
    const L = gd._fullLayout;
    const xa = L['xaxis' + f.xaxis.slice(1)], ya = L['yaxis' + f.yaxis.slice(1)];
    out[key] = {
      size: [xa._length, ya._length],
      lines: Array.from(g.querySelectorAll('g.lines > path.js-line')).map(
        p => [p.getAttribute('d'), p.getAttribute('style')]),
      fills: Array.from(g.querySelectorAll('g.fills path.js-fill')).map(p => p.getAttribute('d')),
      points: Array.from(g.querySelectorAll('g.points > path.point')).map(
        p => p.getAttribute('transform')),
      texts: Array.from(g.querySelectorAll('g.text > g.textpoint > text')).map(
        t => [t.getAttribute('x'), t.getAttribute('y'), t.textContent,
              Array.from(t.querySelectorAll('tspan.line')).map(
                s => [s.getAttribute('x'), s.getAttribute('y')]),
              t.getAttribute('text-anchor'), t.parentNode.getAttribute('transform')]),
    };
  });
  return out;
}"""

#: The drawn layout images: the index of the full image d3 bound each to, its href and
#: its box in pixels.
IMAGES = """(selector) => {
  const gd = document.querySelector(selector || '#pg-graph .js-plotly-plot');
  return Array.from(gd.querySelectorAll('image')).map(n => [
    n.__data__ ? n.__data__._index : -1, n.getAttributeNS('http://www.w3.org/1999/xlink', 'href'),
    ['x', 'y', 'width', 'height'].map(a => Number(n.getAttribute(a)))]).sort((a, b) => a[0] - b[0]);
}"""

#: Every drawn image's source loaded and decoded, then two rendering steps (painted).
IMAGES_LOADED = """async (selector) => {
  const gd = document.querySelector(selector || '#pg-graph .js-plotly-plot');
  await Promise.all(Array.from(gd.querySelectorAll('image')).map(n => {
    const img = new Image();
    img.src = n.getAttributeNS('http://www.w3.org/1999/xlink', 'href');
    return img.decode().catch(() => null);
  }));
  await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
  return true;
}"""

#: A fresh plot, in the graph, of the figure Plotly holds (gd.data, gd.layout).
FRESH_PLOT = """async () => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  await Plotly.newPlot(gd, JSON.parse(JSON.stringify(gd.data)),
                       JSON.parse(JSON.stringify(gd.layout)), gd._context);
  return true;
}"""

#: Sheets whose layout images change while their default parameter is held: drawn
#: directly too.
IMAGE_SHEETS = ("parallelogram", "stereo_pair", "resampling")

#: Hold off the page's own sync, so that the last direct frame stays on screen.
NO_SYNC = "window.pgLab.syncAfter = 3600e3"
#: Now: one Plotly.react of the last frame drawn.
SYNC = """() => { const S = window.pgLab;
  clearTimeout(S.syncTimer); S.syncTimer = null; return S.syncNow(); }"""
#: Drawn, nothing asked for; the sync (if any) waiting.
QUIET = "(() => { const S = window.pgLab; return !S.pending.length && !S.drawing && !S.hold })()"

ROOM = """() => {
  const S = window.pgLab, p = S.params[S.selected], v = S.values[S.selected];
  if (!(p.kind === 'float' || p.kind === 'int') || p.wrap) { return 1; }
  const up = p.maximum === null ? Infinity : p.maximum - v;
  const down = p.minimum === null ? Infinity : v - p.minimum;
  return up >= down ? 1 : -1;
}"""


def parts(d: str) -> list[np.ndarray]:
    """The subpaths of an M/L/Z path as arrays of points."""
    out = []
    for sub in re.split(r"(?=M)", d.replace("Z", "")):
        numbers = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", sub)]
        if numbers:
            out.append(np.array(numbers).reshape(-1, 2))
    return out


def distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline ``line`` (a point alone when one vertex)."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.einsum("pkj,kj->pk", points[:, None, :] - a[None], ab)
    t = np.clip(t / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-12), 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def path_gap(ours: str, theirs: str, size: list[float]) -> float:
    """The largest distance of a vertex inside the plot of one path to the other path."""
    a, b = parts(ours), parts(theirs)
    assert len(a) == len(b), f"{len(a)} subpaths drawn, Plotly draws {len(b)}"
    worst = 0.0
    for p, q in zip(a, b, strict=True):
        for one, other in ((p, q), (q, p)):
            inside = (one >= -2).all(axis=1) & (one <= np.array(size) + 2).all(axis=1)
            if inside.any():
                worst = max(worst, float(distance_to_polyline(one[inside], other).max()))
    return worst


def translate(transform: str | None) -> np.ndarray:
    numbers = re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", transform or "")
    return np.array([float(v) for v in numbers] or [0.0, 0.0])


def compare(ours: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """What the direct drawing drew otherwise than Plotly, trace by trace."""
    wrong = []
    if ours.keys() != theirs.keys():
        return [
            f"traces drawn: {ours.keys() - theirs.keys()}, Plotly: {theirs.keys() - ours.keys()}"
        ]
    for uid, a in ours.items():
        b = theirs[uid]
        for name in ("lines", "fills", "points", "texts"):
            if len(a[name]) != len(b[name]):
                wrong.append(f"{uid} {name}: {len(a[name])} drawn, Plotly {len(b[name])}")
        if wrong:
            continue
        for (d0, style0), (d1, style1) in zip(a["lines"], b["lines"], strict=True):
            gap = path_gap(d0, d1, a["size"])
            if gap > LINE_TOL_PX:
                wrong.append(f"{uid} line {gap:.2f} px off")
            if style0 != style1:
                wrong.append(f"{uid} line style {style0!r}, Plotly {style1!r}")
        for d0, d1 in zip(a["fills"], b["fills"], strict=True):
            gap = path_gap(d0, d1, a["size"])
            if gap > LINE_TOL_PX:
                wrong.append(f"{uid} fill {gap:.2f} px off")
        for t0, t1 in zip(a["points"], b["points"], strict=True):
            if np.abs(translate(t0) - translate(t1)).max() > POINT_TOL_PX:
                wrong.append(f"{uid} marker at {t0}, Plotly {t1}")
        for x0, x1 in zip(a["texts"], b["texts"], strict=True):
            here = np.array([x0[:2], *x0[3]], dtype=float)
            there = np.array([x1[:2], *x1[3]], dtype=float)
            if x0[2] != x1[2] or here.shape != there.shape:
                wrong.append(f"{uid} label {x0[2]!r}, Plotly {x1[2]!r}")
            elif np.abs(here - there).max() > POINT_TOL_PX:
                wrong.append(f"{uid} label at {x0[:2]}, Plotly {x1[:2]}")
            elif x0[4:] != x1[4:]:
                wrong.append(f"{uid} label {x0[2]!r} anchored {x0[4:]}, Plotly {x1[4:]}")
    return wrong


def shifted(capture: dict[str, Any]) -> dict[str, Any]:
    """The capture with every line, fill and marker 1.5 px to the right."""

    def right(d: str | None) -> str | None:
        return d and re.sub(r"([ML(])(-?[\d.e-]+)", lambda m: f"{m[1]}{float(m[2]) + 1.5}", d)

    return {
        uid: {
            **t,
            "lines": [[right(d), style] for d, style in t["lines"]],
            "fills": [right(d) for d in t["fills"]],
            "points": [right(p) for p in t["points"]],
        }
        for uid, t in capture.items()
    }


def compare_images(ours: list[Any], theirs: list[Any]) -> list[str]:
    """What the direct drawing drew of the layout images otherwise than Plotly."""
    if [i for i, _, _ in ours] != [i for i, _, _ in theirs]:
        return [f"images drawn {[i for i, _, _ in ours]}, Plotly {[i for i, _, _ in theirs]}"]
    wrong = []
    for (i, href0, box0), (_, href1, box1) in zip(ours, theirs, strict=True):
        if href0 != href1:
            wrong.append(f"image {i} shows {href0[:60]!r}, Plotly {href1[:60]!r}")
        gap = float(np.abs(np.array(box0) - np.array(box1)).max())
        if gap > POINT_TOL_PX:
            wrong.append(f"image {i} at {box0}, Plotly {box1} ({gap:.3f} px off)")
    return wrong


def shifted_images(images: list[Any]) -> list[Any]:
    """The images 1.5 px to the right."""
    return [[i, href, [box[0] + 1.5, *box[1:]]] for i, href, box in images]


def differing(a: bytes, b: bytes) -> float:
    """The fraction of pixels that differ by more than PIXEL_STEP in a channel."""
    one = np.asarray(Image.open(io.BytesIO(a)).convert("RGB"), dtype=int)
    two = np.asarray(Image.open(io.BytesIO(b)).convert("RGB"), dtype=int)
    return float((np.abs(one - two).max(axis=2) > PIXEL_STEP).mean())


def hold_direct(page: Any, key: str, frames: int) -> None:
    """Hold ``key`` until ``frames`` more frames were drawn directly (or 4 s passed)."""
    start, keys = lab(page, "S.directs"), key.split("+")
    for k in keys:
        page.keyboard.down(k)
    with contextlib.suppress(PlaywrightError):  # never drawn directly: the caller checks
        page.wait_for_function(f"window.pgLab.directs >= {start + frames}", timeout=4_000)
    for k in reversed(keys):
        page.keyboard.up(k)
    page.wait_for_function(QUIET, timeout=20_000)


#: The sheets whose held key must draw its frames directly (the orbit: its labels change
#: side, and with time held their text, which the direct path writes).
MUST_DRAW_DIRECTLY = (*LIGHT, *IMAGE_SHEETS, "orbit")
#: Each sheet with its default parameter held, and "SHEET:PARAMETER" another one held (the
#: orbit's time: the globe turns, and the time label changes its text and its side).
SHEETS = [*(s.name for s in all_sheets()), "labdemo", "orbit:time"]


@pytest.mark.parametrize("case", SHEETS)
def test_frames_drawn_directly_are_what_plotly_draws(lab_server, page, case):
    sheet, _, held = case.partition(":")
    open_sheet(page, lab_server.url, f"/{sheet}", sheet)
    page.evaluate(NO_SYNC)
    if held:
        page.evaluate(f"window.pgLab.selected = {held!r}")
    page.mouse.click(5, 990)  # the page, not a field
    key = "q" if page.evaluate(ROOM) > 0 else "Shift+Q"
    graph = page.locator("#pg-graph .js-plotly-plot")
    settle(page)
    directs = lab(page, "S.directs")
    hold_direct(page, key, 6)
    last_direct = lab(page, "S.unsynced !== null")
    if sheet in MUST_DRAW_DIRECTLY:
        assert lab(page, "S.directs") > directs and last_direct, (
            f"{sheet}: no frame drawn directly ({lab(page, 'S.directMiss')})"
        )
    if sheet in IMAGE_SHEETS:
        assert lab(page, "S.imagesDirect") > 0, f"{sheet}: no image moved directly"
    if not last_direct:
        pytest.skip(f"{sheet}: the last frame went through Plotly ({lab(page, 'S.directMiss')})")
    page.evaluate(IMAGES_LOADED)
    ours, our_images, shot = page.evaluate(CAPTURE), page.evaluate(IMAGES), graph.screenshot()
    assert page.evaluate(SYNC), "the sync did not start"
    settle(page)
    assert lab(page, "S.unsynced") is None and lab(page, "S.errors") == 0
    theirs = page.evaluate(CAPTURE)
    # the images as a fresh plot draws them (the sync may leave them, as they are in step)
    page.evaluate(FRESH_PLOT)
    page.evaluate(IMAGES_LOADED)
    their_images, plotly_shot = page.evaluate(IMAGES), graph.screenshot()
    wrong = compare(ours, theirs) + compare_images(our_images, their_images)
    assert not wrong, f"{sheet}: drawn directly otherwise than Plotly: {wrong[:6]}"
    fraction = differing(shot, plotly_shot)
    assert fraction <= PIXEL_FRACTION, f"{sheet}: {fraction:.2%} of the pixels differ"
    assert compare(shifted(ours), theirs), f"{sheet}: the check misses lines 1.5 px off"
    if our_images:
        assert compare_images(shifted_images(our_images), their_images), (
            f"{sheet}: the check misses images 1.5 px off"
        )
    assert page.console_errors == []


#: Draw a figure of every kind of trace the direct path draws (frame s = 1: lines with
#: gaps, a lone point between them and dashes, connected gaps, a filled ring, markers of
#: sizes and colours by point, labels above their points, lines with markers and
#: labels), then write what the direct
#: path writes for its next frame (s = 1.1; ``kind`` spoils it: a log axis, an autoranged
#: one, a marker more). The number of writes, or the trace refused and why.
DIRECT_NEXT = """async (kind) => {
  const cos = n => Array.from({length: n}, (_, i) => Math.cos(2 * Math.PI * i / (n - 1)));
  const sin = n => Array.from({length: n}, (_, i) => Math.sin(2 * Math.PI * i / (n - 1)));
  const frame = s => [
    {type: 'scatter', mode: 'lines', line: {dash: 'dash', width: 2},
     x: [0, 1, 2, null, 3, null, 4, 5].map(v => v === null ? v : v * s),
     y: [0, 1, 0, null, 1.5, null, 2, 1]},
    {type: 'scatter', mode: 'lines', connectgaps: true,
     x: [0, 1, null, 3, 4].map(v => v === null ? v : v + s), y: [3, 2, null, 2, 3]},
    {type: 'scatter', mode: 'lines', fill: 'toself', fillcolor: 'rgba(0,0,200,0.3)',
     x: cos(30).map(v => 2.5 + s * v), y: sin(30).map(v => 1 + v)},
    {type: 'scatter', mode: 'markers', x: [0.5, 1.5, 2.5, 3.5].map(v => v * s),
     y: [2, 2.5, 2, 2.5], marker: {size: [6, 8, 10, 12], color: ['red', 'green', 'blue', 'black']}},
    {type: 'scatter', mode: 'text', text: ['a', 'b<br>c'], textposition: 'top center',
     x: [1, 4].map(v => v * s), y: [0.5, 0.5]},
    {type: 'scatter', mode: 'lines+markers+text', text: ['p', 'q', 'r'],
     textposition: 'bottom right', x: [1, 2, 3].map(v => v + s - 1), y: [-0.5, -0.2, -0.5],
     line: {dash: 'dot'}},
    {type: 'scatter', mode: 'markers', x: [5, 5.5, 6].map(v => v * s), y: [3, 3.2, 3.4],
     marker: {symbol: 'cross', size: 9, color: 'purple'}},
  ];
  const layout = {width: 700, height: 400, showlegend: false,
                  margin: {l: 40, r: 10, t: 10, b: 30},
                  xaxis: {range: [-1, 7], autorange: false},
                  yaxis: {range: [-1, 4], autorange: false}};
  if (kind === 'log') { layout.yaxis.type = 'log'; layout.yaxis.range = [-1, 1]; }
  if (kind === 'autorange') { layout.xaxis = {}; }
  const first = frame(1), next = frame(1.1);
  if (kind === 'markers') { next[3].x.push(4); next[3].y.push(3); }
  if (kind === 'sides') { next[4].textposition = ['top left', 'top right']; }
  if (kind === 'height') { next[4].textposition = 'bottom center'; }
  if (kind === 'texts' || kind === 'markup') { first[4].text = ['a', 'b']; }
  if (kind === 'texts') { next[4].text = ['t = 12 min', 'b']; }
  if (kind === 'markup') { next[4].text = ['a', 'b<br>c']; }
  if (kind === 'more') {  // a line part and two markers more, one marker at a gap
    next[0].x.push(null, 5.5, 6); next[0].y.push(null, 3, 3.5);
    next[6].x.push(null, 6.2, 6.4); next[6].y.push(null, 2, 2.5);
  }
  if (kind === 'fewer') {  // the line's last part gone, one marker left
    next[0].x = next[0].x.slice(0, 5); next[0].y = next[0].y.slice(0, 5);
    next[6].x = [null, 5.5]; next[6].y = [null, 3];
  }
  let div = document.getElementById('synthetic');
  if (!div) {
    div = document.createElement('div');
    div.id = 'synthetic';
    document.body.prepend(div);
  }
  await Plotly.newPlot(div, first, layout);
  const ranges = {xaxis: layout.xaxis.range, yaxis: layout.yaxis.range};
  if (kind === 'autorange') { delete ranges.xaxis; }
  const all = [];
  for (let k = 0; k < next.length; k++) {
    const w = window.pgLab.directWrites(div, k, next[k], first[k], ranges);
    if (!w) { return {refused: k, why: window.pgLab.directMiss}; }
    all.push.apply(all, w);
  }
  window.pgLab.applyWrites(all);
  window.__next = next;
  return {writes: all.length};
}"""

#: Plotly.react of that next frame.
REACT_NEXT = """async () => {
  const div = document.getElementById('synthetic');
  await Plotly.react(div, window.__next, div.layout);
  return true;
}"""


@pytest.mark.parametrize(
    ("kind", "counts"),
    [
        ("plain", {"lines": 6, "fills": 1, "points": 10, "texts": 5}),
        ("more", {"lines": 7, "fills": 1, "points": 12, "texts": 5}),
        ("fewer", {"lines": 5, "fills": 1, "points": 8, "texts": 5}),
        ("sides", {"lines": 6, "fills": 1, "points": 10, "texts": 5}),
        ("texts", {"lines": 6, "fills": 1, "points": 10, "texts": 5}),
    ],
)
def test_the_direct_path_draws_gaps_dashes_fills_markers_and_labels_as_plotly(
    lab_server, page, kind, counts
):
    """The same parts and markers, line parts and markers more (copies of drawn ones),
    and fewer; labels moved to the other side of their points (text-anchor), a label's
    new plain text."""
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    result = page.evaluate(DIRECT_NEXT, kind)
    assert "refused" not in result, f"the direct path refused trace {result}"
    ours = page.evaluate(CAPTURE, "#synthetic")
    page.evaluate(REACT_NEXT)
    theirs = page.evaluate(CAPTURE, "#synthetic")
    kinds = ("lines", "fills", "points", "texts")
    plotted = {name: sum(len(t[name]) for t in theirs.values()) for name in kinds}
    drawn = {name: sum(len(t[name]) for t in ours.values()) for name in kinds}
    assert drawn == counts and plotted == counts, (drawn, plotted)
    wrong = compare(ours, theirs)
    assert not wrong, f"drawn directly otherwise than Plotly.react: {wrong}"


@pytest.mark.parametrize(
    ("kind", "trace"),
    [("log", 0), ("autorange", 0), ("markers", 3), ("height", 4), ("markup", 4)],
    ids=["log", "autorange", "markers", "height", "markup"],
)
def test_the_direct_path_refuses_what_it_cannot_draw(lab_server, page, kind, trace):
    """A log axis, an autoranged axis, a marker more, labels moved above or below their
    points, a label's new text with markup (a line break): left to Plotly."""
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    result = page.evaluate(DIRECT_NEXT, kind)
    assert result.get("refused") == trace, result


#: /api/frame/ answered in the page with three frames of two traces on fixed ranges: the
#: first drawn by Plotly.react, the second (both traces moved) directly, the third moves
#: the x range only: Plotly.update of the range alone draws the axes and both traces from
#: Plotly's calcdata (the first frame's), then lab.js writes both again from what the
#: direct path drew (rangesDirect); the markup must be a fresh plot's to the digit.
def scripted(traces: str, frames: str) -> str:
    """A script that answers the page's frame requests with three scripted frames, in turn
    (the last one again after them): ``traces``, the data of ``frame(a, b, range)`` (a JS
    expression), on fixed axes, the x range ``range``; ``frames``, the three calls."""
    return f"""() => {{
  const frame = (a, b, range) => ({{caption: '', title: '', readouts: [], data: {traces},
    layout: {{height: 400, showlegend: false,
             xaxis: {{range: range, autorange: false}},
             yaxis: {{range: [-1, 3], autorange: false}}}}}});
  const frames = [{frames}];
  let n = 0;
  const plain = window.fetch;
  window.fetch = (url, options) => String(url).indexOf('/api/frame/') < 0 ? plain(url, options)
    : Promise.resolve(new Response(JSON.stringify(frames[Math.min(n++, 2)]),
                                   {{headers: {{'Content-Type': 'application/json'}}}}));
}}"""


SCRIPTED_FRAMES = scripted(
    """[
      {type: 'scatter', mode: 'lines+markers', x: [0, 1, 2].map(v => v + a), y: [0, 1, 0]},
      {type: 'scatter', mode: 'lines', x: [0, 1, 2].map(v => v + b), y: [1, 2, 1]}]""",
    "frame(0, 0, [-1, 5]), frame(1, 1, [-1, 5]), frame(1, 1, [-1, 6])",
)

MARKUP = """() => Array.from(document.querySelectorAll('#pg-graph .scatterlayer > g.trace')).map(
  g => Array.from(g.querySelectorAll('path')).map(
    n => ['class', 'd', 'transform'].map(a => n.getAttribute(a)).join('|')))"""

FRESH = """async () => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  await Plotly.newPlot(gd, JSON.parse(JSON.stringify(window.pgLab.drawnData)),
                       JSON.parse(JSON.stringify(gd.layout)), gd._context);
}"""


def play_scripted(page: Any, url: str, script: str, probe: Any) -> list[Any]:
    """Open labdemo with ``script``'s frames answering its requests (no sync), press Q
    for each of the three frames, and give ``probe(page)`` after each is drawn."""
    open_sheet(page, url, "/labdemo?_sel=kappa", "labdemo")
    page.evaluate(NO_SYNC)
    page.evaluate(script)
    page.mouse.click(5, 990)
    seen = []
    for _ in range(3):
        page.keyboard.press("q")
        page.wait_for_function(QUIET)
        seen.append(probe(page))
    return seen


def test_a_range_moved_after_direct_frames_draws_their_traces_again(lab_server, page):
    counts = play_scripted(
        page,
        lab_server.url,
        SCRIPTED_FRAMES,
        lambda p: lab(p, "[S.reacts, S.directs, S.rangesMoved]"),
    )
    reacts, directs, ranges = counts[0]
    assert counts[1] == [reacts, directs + 1, ranges], f"frame 2 not drawn directly: {counts}"
    assert counts[2] == [reacts, directs + 1, ranges + 1], f"frame 3 not a range move: {counts}"
    assert lab(page, "S.rangesDirect") == 1, "the range move was not drawn as rangesDirect"
    drawn = page.evaluate(MARKUP)
    page.evaluate(FRESH)
    assert drawn == page.evaluate(MARKUP), "the range move drew a trace of an older frame"
    assert lab(page, "S.errors") == 0 and page.console_errors == []


#: A label's text drawn directly ("t = 0 s" -> "t = 5 s"), then the x range moves: the
#: Plotly.update of the range redraws the label from Plotly's calcdata (the first frame's
#: text), and lab.js must write the new text again although it equals the last frame's.
SCRIPTED_LABEL = scripted(
    """[
      {type: 'scatter', mode: 'lines', x: [0, 1, 2].map(v => v + a), y: [0, 1, 0]},
      {type: 'scatter', mode: 'text', x: [1 + a], y: [2], text: [b],
       textposition: 'middle right'}]""",
    "frame(0, 't = 0 s', [-1, 5]), frame(0.5, 't = 5 s', [-1, 5]), frame(0.5, 't = 5 s', [-1, 6])",
)
LABEL_TEXTS = """() => Array.from(document.querySelectorAll('#pg-graph g.textpoint > text')).map(
  t => t.textContent)"""


def test_a_range_moved_after_a_label_changed_text_directly_shows_the_new_text(lab_server, page):
    texts = play_scripted(page, lab_server.url, SCRIPTED_LABEL, lambda p: p.evaluate(LABEL_TEXTS))
    assert texts == [["t = 0 s"], ["t = 5 s"], ["t = 5 s"]], texts
    assert lab(page, "S.rangesDirect") == 1, "the range move was not drawn as rangesDirect"
    assert lab(page, "S.errors") == 0 and page.console_errors == []


#: A figure with two layout images on fixed axes (0: below the traces, stretched, its
#: source a red PNG; 1: above them, "contain", anchored at its centre, semi-transparent),
#: drawn by Plotly; then what the direct path writes for the next frame: image 0 in
#: another place with a blue source, image 1 moved (``kind`` "source": image 0's source
#: alone changes, image 1 stays; "paper" and "domain": image 0 on paper or domain refs,
#: refused). The writes' count, or the refusal and why.
DIRECT_IMAGES = """async (kind) => {
  const png = (color) => {
    const c = document.createElement('canvas');
    c.width = 8; c.height = 6;
    const g = c.getContext('2d');
    g.fillStyle = color; g.fillRect(0, 0, 8, 6); g.fillStyle = 'black'; g.fillRect(0, 0, 3, 2);
    return c.toDataURL('image/png');
  };
  const red = png('red'), blue = png('blue'), green = png('green');
  const images = (s, source) => [
    {source: source, xref: kind === 'paper' ? 'paper' : kind === 'domain' ? 'x domain' : 'x',
     yref: 'y', x: kind === 'source' ? 1 : s, y: 3, sizex: kind === 'source' ? 2 : 2 * s,
     sizey: 1.5, sizing: 'stretch', layer: 'below'},
    {source: green, xref: 'x', yref: 'y', x: 4, y: kind === 'source' ? 2 : 2 * s,
     sizex: 1, sizey: 1, sizing: 'contain', xanchor: 'center', yanchor: 'middle',
     layer: 'above', opacity: 0.7},
  ];
  window.__figure = s => ({
    data: [{type: 'scatter', mode: 'lines+markers', x: [0, 6], y: [0, 3]}],
    layout: {width: 700, height: 400, showlegend: false, margin: {l: 40, r: 10, t: 10, b: 30},
             xaxis: {range: [-1, 7], autorange: false}, yaxis: {range: [-1, 4], autorange: false},
             images: images(s, s === 1 ? red : blue)}});
  let div = document.getElementById('synthetic');
  if (!div) {
    div = document.createElement('div');
    div.id = 'synthetic';
    document.body.prepend(div);
  }
  const first = window.__figure(1);
  await Plotly.newPlot(div, first.data, first.layout);
  const S = window.pgLab, writes = [], todo = [];
  const next = window.__figure(1.1).layout.images;
  if (!S.imageWrites(div, next, {xaxis: [-1, 7], yaxis: [-1, 4]}, writes, todo)) {
    return {refused: S.directMiss};
  }
  S.applyWrites(writes);
  S.imagesWritten(div, todo);
  return {writes: writes.length, images: todo.length};
}"""

#: A fresh plot (Plotly.newPlot) of frame s of that figure, or Plotly.react to it.
PLOT_FRAME = """async ([how, s]) => {
  const div = document.getElementById('synthetic'), f = window.__figure(s);
  await (how === 'react' ? Plotly.react : Plotly.newPlot)(div, f.data, f.layout);
  return true;
}"""


@pytest.mark.parametrize(("kind", "moved"), [("moves", 2), ("source", 1)])
def test_the_direct_path_moves_images_and_changes_their_source_as_plotly(
    lab_server, page, kind, moved
):
    """An image moved with a new source (below, stretched) and one moved (above, contain,
    centred) as a fresh plot of the next frame draws them; Plotly.react back to the first
    frame afterwards draws the first frame's images (the state kept in step: the bound
    data, the full layout, the source Plotly last wrote)."""
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    page.evaluate(DIRECT_IMAGES, kind)
    page.evaluate(PLOT_FRAME, ["new", 1])
    first_images = page.evaluate(IMAGES, "#synthetic")
    result = page.evaluate(DIRECT_IMAGES, kind)
    assert result == {"writes": 5 * moved, "images": moved}, result
    ours = page.evaluate(IMAGES, "#synthetic")
    assert ours != first_images
    page.evaluate(PLOT_FRAME, ["new", 1.1])
    theirs = page.evaluate(IMAGES, "#synthetic")
    wrong = compare_images(ours, theirs)
    assert not wrong, f"images drawn directly otherwise than a fresh plot: {wrong}"
    assert compare_images(shifted_images(ours), theirs), "the check misses images 1.5 px off"
    page.evaluate(DIRECT_IMAGES, kind)  # frame 1 drawn by Plotly, 1.1 directly again
    page.evaluate(PLOT_FRAME, ["react", 1])
    back = page.evaluate(IMAGES, "#synthetic")
    assert not compare_images(back, first_images), "react to the first frame drew other images"
    assert page.console_errors == []


@pytest.mark.parametrize("kind", ["paper", "domain"])
def test_the_direct_path_leaves_images_on_paper_or_domain_refs_to_plotly(lab_server, page, kind):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    result = page.evaluate(DIRECT_IMAGES, kind)
    assert result == {"refused": "image 0: not on fixed linear axes"}, result


#: A line and a marker trace drawn by Plotly, then two frames written by the direct path:
#: every point a gap (no line part, no marker left), then parts and markers again (a lone
#: point between gaps, a line, two markers: copies of the spares kept when the last were
#: removed; the laser's scan line when the facet changes). ``forget``: the spares dropped
#: between the two (as after Plotly drew the figure), so the second is refused.
SPARES = """async (forget) => {
  const frame = (xs, ms) => [
    {type: 'scatter', mode: 'lines', line: {width: 3, color: 'orange', dash: 'dot'},
     x: xs, y: xs.map(v => v === null ? null : 1 + 0.1 * v)},
    {type: 'scatter', mode: 'markers', marker: {size: 9, color: 'red', symbol: 'square'},
     x: ms, y: ms.map(v => v === null ? null : 2)}];
  const first = frame([0, 1, 2, null, 3, 4], [1]), gone = frame([null], [null]);
  const back = frame([null, null, 2.5, null, 1, 2, 3], [2, 3]);
  let div = document.getElementById('synthetic');
  if (!div) {
    div = document.createElement('div');
    div.id = 'synthetic';
    document.body.prepend(div);
  }
  await Plotly.newPlot(div, first, {width: 600, height: 300, showlegend: false,
    margin: {l: 40, r: 10, t: 10, b: 30}, xaxis: {range: [-1, 5], autorange: false},
    yaxis: {range: [0, 3], autorange: false}});
  const S = window.pgLab, ranges = {xaxis: [-1, 5], yaxis: [0, 3]};
  const write = (next, last) => {
    const all = [];
    for (let k = 0; k < next.length; k++) {
      const w = S.directWrites(div, k, next[k], last[k], ranges);
      if (!w) { return {refused: k, why: S.directMiss}; }
      all.push.apply(all, w);
    }
    S.applyWrites(all);
    return null;
  };
  const count = () => [div.querySelectorAll('g.lines > path.js-line').length,
                       div.querySelectorAll('g.points > path.point').length];
  let refused = write(gone, first);
  if (refused) { return refused; }
  const emptied = count();
  if (forget) { S.spares = {}; }
  refused = write(back, gone);
  if (refused) { return Object.assign(refused, {emptied}); }
  window.__next = back;
  return {emptied, drawn: count()};
}"""


def test_the_direct_path_draws_parts_and_markers_again_after_a_frame_of_gaps(lab_server, page):
    open_sheet(page, lab_server.url, "/labdemo", "labdemo")
    result = page.evaluate(SPARES, False)
    assert result == {"emptied": [0, 0], "drawn": [2, 2]}, result
    ours = page.evaluate(CAPTURE, "#synthetic")
    page.evaluate(REACT_NEXT)
    theirs = page.evaluate(CAPTURE, "#synthetic")
    wrong = compare(ours, theirs)
    assert not wrong, f"drawn directly otherwise than Plotly.react: {wrong}"
    assert compare(shifted(ours), theirs), "the check misses lines 1.5 px off"
    refused = page.evaluate(SPARES, True)
    assert refused.get("refused") == 0 and refused.get("emptied") == [0, 0], refused
    assert page.console_errors == []


def test_the_laser_scan_line_is_drawn_directly_across_a_facet_change(lab_server, page):
    """Steps 39 to 44 one press each: at 41 the next facet takes the beam and the scan
    line of this facet is all gaps, at 43 it starts again with a lone point (drawn from
    the spare line part), at 44 a line; all drawn directly, and the last as Plotly draws
    it. (Before: 10 of 111 held frames went through Plotly, "trace 7: its line parts or
    fill not drawn as expected".)"""
    open_sheet(page, lab_server.url, "/laser?step=38&_sel=step", "laser")
    page.evaluate(NO_SYNC)
    page.mouse.click(5, 990)
    settle(page)
    directs = lab(page, "S.directs")
    for _ in range(6):
        page.keyboard.press("q")
        page.wait_for_function(QUIET, timeout=20_000)
    assert lab(page, "S.values.step") == 44
    assert lab(page, "S.misses") == {}, lab(page, "S.misses")
    assert lab(page, "S.directs") == directs + 5, "steps 40 to 44 not all drawn directly"
    ours = page.evaluate(CAPTURE)
    assert page.evaluate(SYNC), "the sync did not start"
    settle(page)
    wrong = compare(ours, page.evaluate(CAPTURE))
    assert not wrong, f"laser: drawn directly otherwise than Plotly: {wrong[:6]}"
    assert lab(page, "S.errors") == 0 and page.console_errors == []
