"""The lab's hot path: frame compute per sheet, and redraws in headless Chromium.

1. Compute, for every sheet from its defaults on, the lab's default parameter moving by
   one increment a frame (as while Q is held, so that caches of unchanged lines help no
   more than they do in the lab): ``sheet.draw`` plus the compact frame payload
   (``photogeom.lab.render.plotly.frame_payload``), median over the frames; the peer is the
   conventional route, ``plotly.graph_objects.Figure(...).to_json()`` of the same
   figures. Goal: <= 10 ms a frame.
2. Browser, for every sheet: the lab served on a free port, Debian Chromium driven by
   Playwright. Q is held on the sheet's default parameter for 2 s: redraws per second
   once the key repeats (after the lab's 0.2 s repeat delay; goals below; lab.js draws
   at most one frame per animation frame and asks for the next frame while it draws
   one, so every redraw counted was painted); the same held with every frame drawn
   through Plotly (``pgLab.direct = false``: none written into the SVG by lab.js's
   direct path) is the peer "Plotly/s", held between two holds of ours (A B A, ours the
   mean of both: a page that warms up favours neither). Q is tapped
   8 times: median key-to-redraw latency, from the keydown to the resolved
   ``Plotly.react`` promise (``performance.now()`` marks in assets/lab.js).
   Two peers in the same page: ``Plotly.react`` alone on the same payloads (no request,
   no compute: the floor of any redraw path), and the plain Dash route, a callback that
   returns the figure to ``dcc.Graph`` (``set_props`` on a Store, one request in flight,
   timed to ``plotly_afterplot``), the path docs/app.md measured at about 14 redraws a
   second.
3. Other parameters held, for sheets where the default one does not show the worst case
   (:data:`OTHER_HOLDS`: on "cameras" the view's kappa moves the whole overview, a
   camera's c changes a panel title), measured the same way.
4. Dense marker clouds (:data:`CLOUD_SHEETS`), the same run and server: drawn as one
   image each (the lab's way, ``render.plotly.DENSE_MARKERS``) and, as the peer, as
   SVG markers (``dense_markers=None``, the lab before), each sheet in the order ours,
   the peer, ours again in fresh pages (whichever was measured second looked faster).

Goals (issue 14): >= 30 redraws a second on every sheet; the light ones
(:data:`LIGHT_SHEETS`) at the display's rate: the display's frames (requestAnimationFrame
ticks in the page) are counted in the same held windows, from the first repeat to the
release, and a light sheet passes when it redraws in at least 98 % of them
(:data:`LIGHT_SHARE_GOAL`; "redraws/display frames": both holds of ours together; a
display frame whose tick the busy page missed counts too); median
key-to-redraw latency <= 33 ms. The machine's cores and load average are printed with
the figures: on a shared machine they are lower bounds.

Then (issue 12, goal: <= 50 ms median) the photo tool's edit -> redrawn results, by
benchmarks/lab_photo.py in a fresh process.

Runs in a few minutes; prints PASS/MISS beside each goal. Usage: python benchmarks/lab.py
[SHEET | SHEET:PARAMETER ...] [photo] (a SHEET:PARAMETER argument holds that parameter;
``photo`` adds the photo tool to the sheets named, or alone measures only it).
"""

from __future__ import annotations

import math
import statistics
import sys
import threading
import time
from pathlib import Path
from typing import Any

from photogeom.lab.app.chromium import CHROMIUM, CHROMIUM_ARGS

COMPUTE_GOAL_MS = 10.0
RATE_GOAL = 30.0
#: A light sheet's goal, the display's rate: a redraw in this share of the display's
#: frames (its requestAnimationFrame ticks) while the key repeats.
LIGHT_SHARE_GOAL = 0.98
LATENCY_GOAL_MS = 33.0
#: Sheets that draw few SVG parts (about 100 line parts and markers or fewer): the
#: display's rate is their goal.
LIGHT_SHEETS = ("perspective", "pushbroom_events", "grid_transform", "laser", "geocentric")
#: (sheet, parameter) held besides each sheet's default parameter (the orbit's time, which
#: its caption asks to hold: the globe turns, the time label changes text and side).
OTHER_HOLDS = (
    ("cameras", "view_kappa"),
    ("cameras", "cam2_kappa"),
    ("cameras", "cam1_c"),
    ("orbit", "time"),
)
#: Sheets with dense marker clouds, measured with the clouds as images and as markers.
CLOUD_SHEETS = ("parallelogram", "stereo_pair")
_SVG_MARKERS = threading.Event()  # set: the server draws clouds as SVG markers (the peer)


def switchable_clouds() -> None:
    """Let :data:`_SVG_MARKERS` switch the lab's frames and pages to SVG markers."""
    import photogeom.lab.app.server as server

    payload, figure = server.frame_payload, server.figure_dict

    def frame_payload(drawing: Any, *args: Any, **kwargs: Any) -> Any:
        if _SVG_MARKERS.is_set():
            kwargs["dense_markers"] = None
        return payload(drawing, *args, **kwargs)

    def figure_dict(drawing: Any, *args: Any, **kwargs: Any) -> Any:
        if _SVG_MARKERS.is_set():
            kwargs["dense_markers"] = 2**62  # no cloud is that dense
        return figure(drawing, *args, **kwargs)

    server.frame_payload, server.figure_dict = frame_payload, figure_dict


GOALS = (
    f"goal: light sheets ({', '.join(LIGHT_SHEETS)}) redraw in >= {LIGHT_SHARE_GOAL:.0%} of "
    f"the display's frames (redraws/display frames: both A holds), the others >= "
    f"{RATE_GOAL:.0f} redraws/s; key-to-redraw <= {LATENCY_GOAL_MS:.0f} ms"
)


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def median_ms(function: Any, repeats: int, budget_s: float = 3.0) -> float:
    """Median of ``function(k)`` for k = 0, 1, ... (at most ``repeats``, within a budget)."""
    times = []
    start = time.perf_counter()
    for k in range(repeats):
        t0 = time.perf_counter()
        function(k)
        times.append((time.perf_counter() - t0) * 1e3)
        if time.perf_counter() - start > budget_s and len(times) >= 3:
            break
    return statistics.median(times)


def moving_values(sheet: Any, n: int) -> list[dict[str, Any]]:
    """The values of ``n`` frames: the defaults, the lab's default parameter moving by
    one increment a frame, away from its nearer limit (wrapping where it wraps)."""
    from photogeom.lab.app.state import default_selection

    values = sheet.defaults()
    p = sheet.parameter(default_selection(sheet))
    if not p.numeric:
        return [dict(values) for _ in range(n)]
    inc = p.increment or 1.0
    v0 = float(values[p.name])
    up = math.inf if p.maximum is None else p.maximum - v0
    down = math.inf if p.minimum is None else v0 - p.minimum
    sign = 1.0 if p.wrap or up >= down else -1.0
    while not p.wrap and n * inc > max(up, down) and inc > 1e-3:
        inc /= 10  # as the benchmark's Shift+W in the browser
    frames = []
    for k in range(n):
        v = v0 + sign * k * inc
        if p.wrap and p.minimum is not None and p.maximum is not None:
            span = p.maximum - p.minimum
            v = p.minimum + (v - p.minimum) % span
        frames.append({**values, p.name: p.coerce(round(v, 9))})
    return frames


def compute(sheets: list[Any]) -> None:
    import plotly.graph_objects as go

    from photogeom.lab.render.plotly import figure_dict, frame_payload

    print("frame compute, the default parameter moving (median; goal <= 10 ms a frame)")
    print(f"{'sheet':<18}{'draw':>8}{'payload':>9}{'frame':>8}{'peer':>9}{'peer/ours':>10}  goal")
    n = 15
    for sheet in sheets:
        frames = moving_values(sheet, 3 * n)
        drawings = [sheet.draw(v) for v in frames[:n]]
        draw = median_ms(lambda k, s=sheet, f=frames: s.draw(f[k]), n)
        payload = median_ms(lambda k, d=drawings: frame_payload(d[k]), n)
        frame = median_ms(lambda k, s=sheet, f=frames: frame_payload(s.draw(f[n + k])), n)
        peer = median_ms(
            lambda k, s=sheet, f=frames: go.Figure(figure_dict(s.draw(f[2 * n + k]))).to_json(), 5
        )
        print(
            f"{sheet.name:<18}{draw:>6.1f}ms{payload:>7.1f}ms{frame:>6.1f}ms{peer:>7.1f}ms"
            f"{peer / frame:>9.1f}x  {verdict(frame <= COMPUTE_GOAL_MS)}"
        )


REACT_ONLY = """async (n) => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  const S = window.pgLab, name = S.selected, p = S.params[name];
  const frames = [];
  for (const k of [1, 2]) {
    const v = Object.assign({}, S.values);
    if (p.kind === 'float' || p.kind === 'int') { v[name] = S.values[name]; }
    const q = S.order.map(m => encodeURIComponent(m) + '=' + encodeURIComponent(
      m === name && (p.kind === 'float' || p.kind === 'int')
        ? String(Math.min(p.maximum ?? Infinity, Math.max(p.minimum ?? -Infinity,
                 S.values[m] + k * S.inc[m])))
        : String(v[m]))).join('&');
    const r = await fetch('/api/frame/' + S.sheet + '?' + q);
    frames.push(await r.json());
  }
  const times = [];
  for (let i = 0; i < n; i++) {
    const f = frames[i % 2];
    const t0 = performance.now();
    await Plotly.react(gd, f.data, f.layout);
    times.push(performance.now() - t0);
  }
  times.sort((a, b) => a - b);
  return times[Math.floor(times.length / 2)];
}"""


DASH_PEER = """async (n) => {
  const gd = document.querySelector('#pg-graph .js-plotly-plot');
  const S = window.pgLab, name = S.selected, p = S.params[name];
  const numeric = p.kind === 'float' || p.kind === 'int';
  const times = [];
  for (let i = 0; i < n; i++) {
    const values = Object.assign({}, S.values);
    if (numeric) { values[name] = S.values[name] + (i % 2 ? 0 : 1) * S.inc[name]; }
    else if (p.kind === 'bool') { values[name] = i % 2 ? S.values[name] : !S.values[name]; }
    const t0 = performance.now();
    const drawn = new Promise((resolve, reject) => {
      const timer = setTimeout(() => reject(new Error('no redraw in 20 s')), 20000);
      gd.once('plotly_afterplot', () => { clearTimeout(timer); resolve(); });
    });
    window.dash_clientside.set_props('bench-tick', {data: {sheet: S.sheet, values, i}});
    await drawn;
    times.push(performance.now() - t0);
  }
  times.sort((a, b) => a - b);
  return times[Math.floor(times.length / 2)];
}"""


def add_dash_peer(app: Any) -> None:
    """The peer route: a Dash callback that redraws the lab's graph from a Store."""
    from dash import Input, Output, dcc

    from photogeom.lab.app.server import RASTER_URL
    from photogeom.lab.render.plotly import figure_dict
    from photogeom.lab.sheets import get_sheet

    app.layout.children.append(dcc.Store(id="bench-tick"))

    @app.callback(
        Output("pg-graph", "figure"), Input("bench-tick", "data"), prevent_initial_call=True
    )
    def _redraw(tick: dict[str, Any]) -> dict[str, Any]:
        sheet = get_sheet(tick["sheet"])
        drawing = sheet.draw(tick["values"])
        return figure_dict(drawing, with_readouts=False, raster_url=RASTER_URL)


def browser(sheets: list[Any], holds: list[tuple[Any, str]]) -> None:
    from playwright.sync_api import sync_playwright

    from photogeom.lab.app import create_app
    from photogeom.lab.app.serving import make_lab_server

    switchable_clouds()
    app = create_app()
    add_dash_peer(app)
    server = make_lab_server("127.0.0.1", 0, app.server, quiet=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{server.port}"
    header = (
        f"{'sheet':<18}{'param':<14}{'redraws/s':>10}{'redraws/display frames':>23}  goal"
        f"{'latency':>10}  goal"
        f"{'Plotly/s':>10}{'react only':>12}{'period/react':>13}{'Dash cb/s':>10}{'ours/Dash':>10}"
    )
    try:
        with sync_playwright() as pw:
            chromium = pw.chromium.launch(
                executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True
            )
            context = chromium.new_context(viewport={"width": 1400, "height": 1000})
            # ours, the peer, ours again: the one measured second had looked faster
            clouds = [(s, None, svg) for s in sheets if s.name in CLOUD_SHEETS for svg in (0, 1, 0)]
            for title, runs in (
                ("Q held on the default parameter", [(s, None, 0) for s in sheets]),
                ("Q held on other parameters", [(s, p, 0) for s, p in holds]),
                (
                    "dense clouds: as images, as SVG markers (the peer: the lab before), as images",
                    clouds,
                ),
            ):
                if not runs:
                    continue
                print(f"\nredraws in headless Chromium, {title}  [{load()}]")
                print(GOALS)
                print(header)
                for sheet, param, svg in runs:
                    page = context.new_page()
                    if svg:
                        _SVG_MARKERS.set()
                    try:
                        measure(page, base, sheet, param)
                    finally:
                        _SVG_MARKERS.clear()
                        page.close()
            chromium.close()
    finally:
        server.shutdown()
        server.server_close()


def load() -> str:
    """The cores and the load average, printed beside the figures."""
    import os

    one, five, _ = os.getloadavg()
    return f"{os.cpu_count()} cores, load average {one:.1f} (1 min), {five:.1f} (5 min)"


def settle(page: Any) -> None:
    page.wait_for_function(
        "!window.pgLab.inflight && !window.pgLab.dirty && !window.pgLab.hold", timeout=30_000
    )


ROOM = """() => {
  const S = window.pgLab, p = S.params[S.selected], v = S.values[S.selected];
  const numeric = p.kind === 'float' || p.kind === 'int';
  if (!numeric || p.wrap) { return [Infinity, 1, S.inc[S.selected]]; }
  const up = p.maximum === null ? Infinity : p.maximum - v;
  const down = p.minimum === null ? Infinity : v - p.minimum;
  return [Math.max(up, down) / S.inc[S.selected], up >= down ? 1 : -1, S.inc[S.selected]];
}"""


def room_to_move(page: Any) -> str:
    """The key that moves the selected parameter away from its nearer limit, after
    dividing its step (Shift+W) until 400 steps fit (three holds of 2 s at up to 60
    frames a second): a held key must not stall at a limit during the measurement."""
    steps, direction, inc = page.evaluate(ROOM)
    while steps < 400 and inc / 10 >= 0.001:
        page.keyboard.press("Shift+W")
        steps, direction, inc = page.evaluate(ROOM)
    return "q" if direction > 0 else "Shift+Q"


def hold(page: Any, key: str, ms: int) -> float:
    """Hold Q (or Shift+Q) for ``ms``; return the seconds between press and release."""
    keys = key.split("+")
    for k in keys:
        page.keyboard.down(k)
    t0 = time.perf_counter()
    page.wait_for_timeout(ms)
    page.keyboard.up(keys[-1])
    held = time.perf_counter() - t0
    for k in reversed(keys[:-1]):
        page.keyboard.up(k)
    return held


#: The display's frames while a key is held: every requestAnimationFrame tick with the
#: lab's redraw count then, and the key's press and release (page clock).
TICKS = """() => {
  const w = window;
  w.__hold = {ticks: [], down: null, up: null};
  if (!w.__holdKeys) {
    w.__holdKeys = true;
    document.addEventListener('keydown', e => { if (w.__hold.down === null && !e.repeat &&
      (e.key || '').toLowerCase() === 'q') { w.__hold.down = performance.now(); } }, true);
    document.addEventListener('keyup', e => { if ((e.key || '').toLowerCase() === 'q') {
      w.__hold.up = performance.now(); } }, true);
  }
  const hold = w.__hold;
  const tick = t => {
    if (w.__hold !== hold) { return; }
    hold.ticks.push([t, w.pgLab.frames]);
    if (hold.up === null || t < hold.up + 100) { requestAnimationFrame(tick); }
  };
  requestAnimationFrame(tick);
}"""

#: The display frames from the first repeat (the press plus the repeat delay) to the
#: release, and the redraws in them. A display frame whose tick the page missed (its main
#: thread still busy: Chromium then skips that requestAnimationFrame) counts too: the
#: frames are the window's length over the display's period, the median interval between
#: the idle page's ticks before the press (a busy page's own ticks would slow with it).
TICK_COUNT = """() => {
  const h = window.__hold, start = h.down + window.pgLab.repeatDelay;
  const inside = h.ticks.filter(t => t[0] >= start && t[0] <= h.up);
  const idle = h.ticks.filter(t => t[0] < h.down);
  if (inside.length < 3 || idle.length < 6) { return [0, 0]; }
  const gaps = idle.slice(1).map((t, i) => t[0] - idle[i][0]).sort((a, b) => a - b);
  const period = gaps[Math.floor(gaps.length / 2)];
  const frames = Math.round((inside[inside.length - 1][0] - inside[0][0]) / period);
  return [frames, inside[inside.length - 1][1] - inside[0][1]];
}"""


def held_rate(page: Any, key: str, ticks: bool = True) -> tuple[float, int, int]:
    """Redraws a second while ``key`` is held for 2 s, and (with ``ticks``) the display's
    frames (its requestAnimationFrame ticks) once the key repeats with the redraws among
    them (else 0, 0)."""
    frames0 = page.evaluate("window.pgLab.frames")
    page.evaluate("window.pgLab.drawTimes = []")
    if ticks:
        page.evaluate(TICKS)
        page.wait_for_timeout(300)  # idle ticks first: the display's own period
    held = hold(page, key, 2000)
    settle(page)
    count, redraws = page.evaluate(TICK_COUNT) if ticks else (0, 0)
    # The first step comes at the press, the repeats after the repeat delay (0.2 s).
    delay = page.evaluate("window.pgLab.repeatDelay") / 1000.0
    rate = float((page.evaluate("window.pgLab.frames") - frames0 - 1) / (held - delay))
    return rate, int(count), int(redraws)


def measure(page: Any, base: str, sheet: Any, param: str | None = None) -> None:
    """One row: Q held on ``param`` (the page's default selection when None)."""
    page.goto(f"{base}/{sheet.name}" + (f"?_sel={param}" if param else ""))
    page.wait_for_selector("#pg-graph .js-plotly-plot .main-svg", timeout=60_000)
    page.wait_for_function(
        "n => window.pgLab && window.pgLab.sheet === n && window.Plotly", arg=sheet.name
    )
    param = page.evaluate("window.pgLab.selected")
    page.mouse.click(5, 990)  # focus the page, not a field
    key = room_to_move(page)
    hold(page, key, 400)  # warm up: a few frames
    settle(page)
    before, ticks0, redraws0 = held_rate(page, key)
    page.evaluate("window.pgLab.direct = false")  # the peer: every frame through Plotly
    through_plotly = held_rate(page, key, ticks=False)[0]
    page.evaluate("window.pgLab.direct = true")
    after, ticks1, redraws1 = held_rate(page, key)
    rate = 0.5 * (before + after)  # A B A: warming up favours neither
    ticks, redraws = ticks0 + ticks1, redraws0 + redraws1
    share = redraws / ticks if ticks else float("nan")
    page.evaluate("window.pgLab.latencies = []")
    for i in range(8):
        page.keyboard.press("q" if i % 2 else "Shift+Q")
        settle(page)
        page.wait_for_timeout(60)
    latencies = page.evaluate("window.pgLab.latencies")
    latency = statistics.median(latencies) if latencies else float("nan")
    react = page.evaluate(REACT_ONLY, 10)
    dash_rate = 1000.0 / page.evaluate(DASH_PEER, 8)
    errors = page.evaluate("window.pgLab.errors")
    note = f"  ({errors} draw errors)" if errors else ""
    light = sheet.name in LIGHT_SHEETS
    ok = share >= LIGHT_SHARE_GOAL if light else rate >= RATE_GOAL
    print(
        f"{sheet.name:<18}{param[:13]:<14}{rate:>10.1f}{f'{redraws}/{ticks} {share:.1%}':>23}"
        f"  {verdict(ok)}"
        f"{latency:>8.0f}ms  {verdict(latency <= LATENCY_GOAL_MS)}{through_plotly:>10.1f}"
        f"{react:>10.0f}ms{(1000 / max(rate, 1e-9)) / react:>12.1f}x"
        f"{dash_rate:>10.1f}{rate / dash_rate:>9.1f}x{note}",
        flush=True,
    )


def main() -> int:
    from photogeom.lab.sheets import all_sheets, get_sheet

    args = [a for a in sys.argv[1:] if a != "photo"]
    photo = len(args) < len(sys.argv[1:]) or not args  # "photo": the photo tool's part alone
    if photo and not args and len(sys.argv) > 1:
        return _photo_tool()
    only = {a for a in args if ":" not in a}
    asked = [tuple(a.split(":", 1)) for a in args if ":" in a]
    sheets = [s for s in all_sheets() if not args or s.name in only]
    names = {s.name for s in all_sheets()}
    chosen = {s.name for s in sheets}
    pairs = asked or [h for h in OTHER_HOLDS if h[0] in names and h[0] in chosen]
    holds = [(get_sheet(name), param) for name, param in pairs]
    if not sheets and not holds:
        print("no sheets to measure")
        return 1
    if sheets:
        compute(sheets)
    browser(sheets, holds)
    return _photo_tool() if photo else 0


def _photo_tool() -> int:
    """The photo tool's edit -> redrawn results (issue 12), in a fresh process."""
    import subprocess

    print("\nphoto tool (benchmarks/lab_photo.py):", flush=True)
    return subprocess.call([sys.executable, str(Path(__file__).with_name("lab_photo.py"))])


if __name__ == "__main__":
    sys.exit(main())
