"""The lab's frame payload per sheet: build time and size, this renderer against the peer
(issue 14: "the Plotly payloads cheaper to build, to send and to draw").

For every sheet, its selected parameter (the one the lab selects first) is stepped by one
increment a frame, as while a key is held, and the drawings are made once. Then
``frame_payload`` (what ``/api/frame`` sends: the figure built as dicts, rounded,
simplified, rasters and marker clouds encoded, orjson) is timed on each drawing, in CPU
time of the building thread (the machine is shared; wall time counts the other processes'
turns too).

The peer is the renderer of commit ``PEER_COMMIT`` (``lab/render/plotly.py``,
``_plotly_traces.py``, ``_plotly_rasters.py``, ``simplify.py`` as they were, in a copy of
today's tree): the same sheets, drawings and inputs, only the renderer differs. Each tree
runs ``ROUNDS`` times in fresh processes, alternating, and the best round counts. One core
(a frame is built by one thread). Goal: at least 2x cheaper on the sheets whose peer
payload takes more than 2 ms.

``python benchmarks/lab_payload.py [--browser]``: with ``--browser``, also the question of
typed arrays in headless Chromium (:func:`browser`): the same moving frames with their
coordinates as JSON lists, or as plotly.js typed arrays (``{"dtype": "f4"|"f8",
"bdata": base64}``), timed in ``JSON.parse`` and ``Plotly.react`` (median of every frame,
best of ``BROWSER_ROUNDS`` interleaved rounds).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The renderer before issue 14's payload work (session 6).
PEER_COMMIT = "48cc962"
RENDER = "src/photogeom/lab/render"
#: What the peer tree takes from PEER_COMMIT.
PEER_FILES = ("plotly.py", "_plotly_traces.py", "_plotly_rasters.py", "simplify.py")
#: What the peer tree does not have (modules added since PEER_COMMIT).
NEW_FILES = ("_plotly_clouds.py", "_plotly_png.py")
FRAMES = 15
ROUNDS = 3
GOAL_RATIO = 2.0
GOAL_ABOVE_MS = 2.0
BROWSER_SHEETS = ("cameras", "pushbroom", "restitution")
BROWSER_ROUNDS = 4


def _worker() -> None:
    """In a fresh process: per sheet, the median payload ms and mean kB, as JSON."""
    from photogeom.lab.app.server import RASTER_URL
    from photogeom.lab.app.state import default_selection, values_from_query
    from photogeom.lab.render.plotly import frame_payload
    from photogeom.lab.sheets import all_sheets

    out: dict[str, object] = {}
    for sheet in all_sheets():
        name = default_selection(sheet)
        parameter = sheet.parameter(name)
        value, drawings = parameter.default, []
        for _ in range(FRAMES + 1):
            value = parameter.step(float(value), 1.0)  # type: ignore[arg-type]
            drawings.append(sheet.draw(values_from_query(sheet, {name: repr(value)})))
        frame_payload(drawings[0], raster_url=RASTER_URL)  # imports, first-call caches
        cpu, size = [], []
        for drawing in drawings[1:]:
            start = time.thread_time()
            body = frame_payload(drawing, raster_url=RASTER_URL)
            cpu.append(time.thread_time() - start)
            size.append(len(body))
        out[sheet.name] = {
            "selected": name,
            "ms": statistics.median(cpu) * 1e3,
            "kB": statistics.mean(size) / 1e3,
            "traces": len(json.loads(body)["data"]),
        }
    print(json.dumps(out))


def _peer_tree(where: Path) -> Path:
    """A copy of today's src/ with the renderer files of PEER_COMMIT."""
    src = where / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__"))
    for name in NEW_FILES:
        (where / RENDER / name).unlink(missing_ok=True)
    paths = [f"{RENDER}/{name}" for name in PEER_FILES]
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", PEER_COMMIT, *paths], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return src


def _run(src: Path) -> dict[str, dict[str, float]]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run([sys.executable, __file__, "--worker"], env=env, capture_output=True)
    if done.returncode != 0:  # say why (a crash's traceback with PYTHONFAULTHANDLER=1)
        tail = done.stderr.decode(errors="replace")[-3000:]
        raise SystemExit(f"the worker on {src} ended with {done.returncode}:\n{tail}")
    return json.loads(done.stdout)  # type: ignore[no-any-return]


def _best(rounds: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    best: dict[str, dict[str, float]] = {}
    for figures in rounds:
        for sheet, f in figures.items():
            if sheet not in best or f["ms"] < best[sheet]["ms"]:
                best[sheet] = f
    return best


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="photogeom-payload-peer-") as tmp:
        peer_src = _peer_tree(Path(tmp))
        peer_rounds, now_rounds = [], []
        for _ in range(ROUNDS):
            peer_rounds.append(_run(peer_src))
            now_rounds.append(_run(ROOT / "src"))
    peer, now = _best(peer_rounds), _best(now_rounds)
    load = os.getloadavg()
    print(
        f"lab frame payloads: frame_payload median of {FRAMES} moving frames, CPU ms of the "
        f"building thread, best of {ROUNDS} rounds; one core; {os.cpu_count()} cores on the "
        f"machine, load average {load[0]:.2f} {load[1]:.2f}"
    )
    print(f"peer: the renderer of {PEER_COMMIT} ({', '.join(PEER_FILES)}), the rest today's")
    print(
        f"{'sheet':<17} {'selected':<13} {'ms peer/now':>15} {'ratio':>6} "
        f"{'kB peer/now':>14} {'traces':>8}  goal"
    )
    misses = 0
    for sheet, n in now.items():
        p = peer[sheet]
        ratio = p["ms"] / n["ms"]
        goal = "-"
        if p["ms"] > GOAL_ABOVE_MS:
            goal = f">= {GOAL_RATIO:g}x " + ("PASS" if ratio >= GOAL_RATIO else "MISS")
            misses += ratio < GOAL_RATIO
        print(
            f"{sheet:<17} {n['selected']!s:<13} {p['ms']:6.2f} / {n['ms']:5.2f} {ratio:5.1f}x "
            f"{p['kB']:6.1f}/{n['kB']:6.1f} {int(p['traces']):3d}/{int(n['traces']):<3d}  {goal}"
        )
    print(f"{misses} sheet(s) under the goal")
    return 0


def _typed(frame: dict[str, Any], dtype: str) -> dict[str, Any]:
    """The frame with every numeric x / y list of more than 8 values as a typed array of
    ``dtype`` ("f4" or "f8", numpy's and plotly.js's name alike; NaN for the gaps)."""
    import base64

    import numpy as np

    out = json.loads(json.dumps(frame))
    for trace in out["data"]:
        for axis in ("x", "y"):
            values = trace.get(axis)
            if isinstance(values, list) and len(values) > 8:
                if not all(v is None or isinstance(v, int | float) for v in values):
                    continue
                array = np.array([np.nan if v is None else v for v in values], dtype=dtype)
                trace[axis] = {"dtype": dtype, "bdata": base64.b64encode(array).decode()}
    return out


_REACT = """async ([texts, rounds]) => {
  const gd = document.getElementById('g');
  const first = JSON.parse(texts[0]);
  await Plotly.newPlot(gd, first.data, first.layout);
  const parse = [], react = [];
  for (let r = 0; r < rounds; r++) for (const t of texts) {
    const t0 = performance.now(); const f = JSON.parse(t); const t1 = performance.now();
    await Plotly.react(gd, f.data, f.layout); const t2 = performance.now();
    parse.push(t1 - t0); react.push(t2 - t1);
  }
  const med = a => { const s = [...a].sort((x, y) => x - y); return s[Math.floor(s.length / 2)]; };
  return [med(parse), med(react)];
}"""


def browser() -> None:
    """JSON lists against typed arrays for the frames of BROWSER_SHEETS, in Chromium."""
    import plotly
    from playwright.sync_api import sync_playwright

    from photogeom.lab.app.state import default_selection, values_from_query
    from photogeom.lab.render.plotly import frame_payload
    from photogeom.lab.sheets import get_sheet

    bundle = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    load = os.getloadavg()
    print(
        f"typed arrays in headless Chromium (plotly.js of plotly {plotly.__version__}): "
        f"JSON.parse and Plotly.react of {FRAMES} moving frames, median, best of "
        f"{BROWSER_ROUNDS} rounds; load average {load[0]:.2f} {load[1]:.2f}"
    )
    with sync_playwright() as pw:
        chromium = pw.chromium.launch(
            executable_path="/usr/bin/chromium",
            args=["--no-sandbox", "--disable-gpu", "--no-first-run"],
        )
        page = chromium.new_page()
        page.set_content("<div id='g' style='width:1200px;height:460px'></div>")
        page.add_script_tag(content=bundle.read_text())
        for name in BROWSER_SHEETS:
            sheet = get_sheet(name)
            selected = default_selection(sheet)
            parameter = sheet.parameter(selected)
            value, frames = parameter.default, []
            for _ in range(FRAMES):
                value = parameter.step(float(value), 1.0)  # type: ignore[arg-type]
                drawing = sheet.draw(values_from_query(sheet, {selected: repr(value)}))
                frames.append(json.loads(frame_payload(drawing, raster_url=None)))
            kinds = {
                "JSON lists": [json.dumps(f) for f in frames],
                "typed f4": [json.dumps(_typed(f, "f4")) for f in frames],
                "typed f8": [json.dumps(_typed(f, "f8")) for f in frames],
            }
            best: dict[str, list[float]] = {}
            for _ in range(BROWSER_ROUNDS):
                for kind, texts in kinds.items():
                    parse, react = page.evaluate(_REACT, [texts, 1])
                    if kind not in best or parse + react < sum(best[kind]):
                        best[kind] = [parse, react]
            for kind, texts in kinds.items():
                size = statistics.mean(len(t) for t in texts) / 1e3
                parse, react = best[kind]
                print(
                    f"  {name:<12} {kind:<11} {size:6.1f} kB  JSON.parse {parse:5.2f} ms  "
                    f"Plotly.react {react:6.1f} ms"
                )
        chromium.close()


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        _worker()
    else:
        status = main()
        if "--browser" in sys.argv[1:]:
            browser()
        sys.exit(status)
