"""The photo tool's hot path: an edit to redrawn results in headless Chromium.

The lab is served on a free port of 127.0.0.1 (werkzeug, one process) and Debian Chromium
opens ``/photo`` (the rendered scene and its default measurement). An endpoint of the first
segment is selected and nudged by the arrow keys (0.1 px right, then left, alternately), one
edit at a time: each edit posts the measurement to ``/api/photo/solve`` and draws the answer
(read-out, vanishing points, residual halos, the check overlay). Measured in the page
(``performance.now()`` marks in assets/photo_model.js and photo_api.js), median over the edits:

- edit -> results in the DOM (``pgPhoto.domLatencies``), of which the solve request
  (``pgPhoto.fetchLatencies``; the rest is the page's own work: building the document,
  parsing the answer, drawing it), and
- edit -> the next animation frame after that (``pgPhoto.latencies``: the results painted);

twice: as the page is (the rectified plane asked for 0.6 s after the last edit, so that a
slow sequence of edits also pays for it on the server) and with that refresh off;

the peers, in the same page on the same bodies: ``fetch`` of ``/api/photo/solve`` alone
(the request and the server's work, nothing drawn: the floor of any redraw path), and the
server's own ``solve_ms`` (``orient_camera`` and the overlay; no HTTP).

Goal (issue 12): edit -> redrawn results <= 50 ms median. The machine's cores and load
average are printed beside the figures: on a shared machine they are upper bounds.
Usage: python benchmarks/lab_photo.py [EDITS]  (default 40).
"""

from __future__ import annotations

import os
import statistics
import sys
import threading
from typing import Any

from photogeom.lab.app.chromium import CHROMIUM, CHROMIUM_ARGS

GOAL_MS = 50.0
EDITS = 40

_FETCH_ONLY = """async (n) => {
  const P = window.pgPhoto, body = JSON.stringify(P.lastBody), out = [];
  for (let i = 0; i < n; i += 1) {
    const t0 = performance.now();
    const r = await fetch('/api/photo/solve', {method: 'POST', body,
      headers: {'Content-Type': 'application/json'}});
    await r.json();
    out.push(performance.now() - t0);
  }
  return out;
}"""


def _settle(page: Any) -> None:
    page.wait_for_function(
        "(() => { const P = window.pgPhoto; return !P.inflight && P.drawnVersion === P.version"
        " && P.painted === P.version; })()",
        timeout=30_000,
    )


def _select_an_endpoint(page: Any) -> None:
    """Click the first segment's second end (the default measurement's first line)."""
    xy = page.evaluate(
        """() => { const P = window.pgPhoto, s = document.getElementById('pgm-svg');
        const seg = P.rects.length && P.rects[0].lines ? P.rects[0].lines.direction_1[0]
          : P.axisLines.x[0];
        const m = s.getScreenCTM(); return [m.a * seg[2] + m.e, m.d * seg[3] + m.f]; }"""
    )
    page.mouse.click(xy[0], xy[1])
    _settle(page)
    if page.evaluate("window.pgPhoto.sel && window.pgPhoto.sel.end") is None:
        raise SystemExit("could not select an endpoint of the default measurement")


def measure(url: str, edits: int, settle_ms: float) -> dict[str, list[float]]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(url + "/photo")
        page.wait_for_function("window.pgPhoto && window.pgPhoto.drawnVersion > 0", timeout=60_000)
        _settle(page)
        _select_an_endpoint(page)
        page.evaluate(
            "(s) => { const P = window.pgPhoto; P.settleMs = s;"
            " P.latencies = []; P.domLatencies = []; P.fetchLatencies = []; }",
            settle_ms,
        )
        solve_ms = []
        for k in range(edits):
            page.keyboard.press("ArrowRight" if k % 2 == 0 else "ArrowLeft")
            _settle(page)
            solve_ms.append(page.evaluate("window.pgPhoto.result.solve_ms"))
        painted = page.evaluate("window.pgPhoto.latencies")
        dom = page.evaluate("window.pgPhoto.domLatencies")
        in_page_fetch = page.evaluate("window.pgPhoto.fetchLatencies")
        fetch_only = page.evaluate(_FETCH_ONLY, edits)
        browser.close()
    return {
        "painted": painted,
        "dom": dom,
        "request": in_page_fetch,
        "fetch": fetch_only,
        "solve": solve_ms,
    }


def report(name: str, figures: dict[str, list[float]]) -> None:
    median = {k: statistics.median(v) for k, v in figures.items()}
    verdict = "PASS" if median["painted"] <= GOAL_MS else "MISS"
    print(f"{name}:")
    print(
        f"  edit -> redrawn results (painted)    {median['painted']:7.1f} ms median  {verdict}"
        f" (goal <= {GOAL_MS:g} ms)"
    )
    print(f"  edit -> results in the DOM           {median['dom']:7.1f} ms median")
    print(f"  of which the solve request (in page) {median['request']:7.1f} ms median")
    own = statistics.median(d - r for d, r in zip(figures["dom"], figures["request"], strict=True))
    print(f"  the page's own work (DOM - request)  {own:7.1f} ms median")
    print(
        f"  peer: fetch /api/photo/solve alone   {median['fetch']:7.1f} ms median "
        f"(redraw path / fetch = {median['painted'] / median['fetch']:.2f})"
    )
    print(f"  peer: the server's solve_ms          {median['solve']:7.1f} ms median")


def main(argv: list[str]) -> int:
    from photogeom.lab.app import create_app
    from photogeom.lab.app.serving import make_lab_server

    edits = int(argv[0]) if argv else EDITS
    app = create_app()
    server = make_lab_server("127.0.0.1", 0, app.server, quiet=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{server.port}"
    try:
        load = os.getloadavg()
        print(
            f"photo tool, {edits} edits (arrow-key nudges) a run, {os.cpu_count()} cores "
            f"(server and browser on the same machine), load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
        )
        report(
            "the page as it is (the rectified plane asked for 0.6 s after an edit)",
            measure(url, edits, 600.0),
        )
        report("the rectified plane off (solve alone on the server)", measure(url, edits, 1e9))
    finally:
        server.shutdown()
        server.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
