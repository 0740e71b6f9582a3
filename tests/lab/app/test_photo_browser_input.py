"""The photo tool (/photo) in headless Chromium with the other ways people point and bring
files: a finger (touch emulated through the DevTools protocol, Input.dispatchTouchEvent),
a pen (Input.dispatchMouseEvent with pointerType "pen"), and files dropped onto the page.

- lines drawn by touch or pen give the very measurement that the mouse gives;
- two fingers pinch to zoom about their midpoint and pan, and draw nothing;
- a second finger cancels the first one's stroke;
- a dropped photo is uploaded, a dropped measurement is loaded, a wrong file is named in
  one sentence.
"""

from __future__ import annotations

import base64
import io
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from lab_support import SHOTS, open_photo_tool, settle_photo
from photogeom.lab.app._photo_scene import PAVING, scene_truth

pytestmark = pytest.mark.browser


@pytest.fixture
def touch_page(browser: Any) -> Iterator[Any]:
    """A page of a touch-screen context (1400 x 1000), its console errors recorded."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, has_touch=True)
    page = context.new_page()
    page.console_errors = []
    page.on("pageerror", lambda exc: page.console_errors.append(f"uncaught: {exc}"))
    SHOTS.mkdir(parents=True, exist_ok=True)
    try:
        yield page
    finally:
        context.close()


def tool(page: Any, expr: str) -> Any:
    """Evaluate ``expr`` with ``P`` bound to the tool's state (window.pgPhoto)."""
    return page.evaluate(f"(() => {{ const P = window.pgPhoto; return {expr}; }})()")


def screen(page: Any, uv: Any) -> tuple[int, int]:
    """The page position of the photo pixel ``uv``, rounded to whole CSS pixels (where a
    mouse, a pen and a finger all land alike)."""
    x, y = page.evaluate(
        "([u, v]) => { const m = document.getElementById('pgm-svg').getScreenCTM();"
        " return [m.a * u + m.e, m.d * v + m.f]; }",
        [float(uv[0]), float(uv[1])],
    )
    return round(x), round(y)


def photo_at(page: Any, xy: Any) -> list[float]:
    """The photo pixel under the page position ``xy``."""
    return page.evaluate(
        "([x, y]) => { const s = document.getElementById('pgm-svg');"
        " const q = new DOMPoint(x, y).matrixTransform(s.getScreenCTM().inverse());"
        " return [q.x, q.y]; }",
        [float(xy[0]), float(xy[1])],
    )


def path(a: Any, b: Any, steps: int = 12) -> list[tuple[int, int]]:
    return [
        (round(a[0] + (b[0] - a[0]) * k / steps), round(a[1] + (b[1] - a[1]) * k / steps))
        for k in range(steps + 1)
    ]


def mouse_stroke(page: Any, a: Any, b: Any) -> None:
    points = path(a, b)
    page.mouse.move(*points[0])
    page.mouse.down()
    for p in points[1:]:
        page.mouse.move(*p)
    page.mouse.up()


def pen_stroke(cdp: Any, a: Any, b: Any) -> None:
    def send(kind: str, p: Any, buttons: int) -> None:
        cdp.send(
            "Input.dispatchMouseEvent",
            {
                "type": kind,
                "x": p[0],
                "y": p[1],
                "button": "left",
                "buttons": buttons,
                "clickCount": 1,
                "pointerType": "pen",
            },
        )

    points = path(a, b)
    send("mouseMoved", points[0], 0)
    send("mousePressed", points[0], 1)
    for p in points[1:]:
        send("mouseMoved", p, 1)
    send("mouseReleased", points[-1], 0)


def frames(page: Any) -> None:
    """Two animation frames: Chromium hands pointer moves to the page once a frame."""
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def fingers(cdp: Any, kind: str, points: list[Any]) -> None:
    """One touch event: ``points`` are the fingers on the screen after it (id = index)."""
    cdp.send(
        "Input.dispatchTouchEvent",
        {
            "type": kind,
            "touchPoints": [{"x": p[0], "y": p[1], "id": i} for i, p in enumerate(points)],
        },
    )


def touch_stroke(cdp: Any, a: Any, b: Any) -> None:
    points = path(a, b)
    fingers(cdp, "touchStart", [points[0]])
    for p in points[1:]:
        fingers(cdp, "touchMove", [p])
    fingers(cdp, "touchEnd", [])


def paving_lines() -> list[tuple[Any, Any]]:
    """Two X and two Y lines along the paving's sides (photo pixels), as drawn by hand."""
    x0, x1, y0, y1 = PAVING
    c = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
    out = []
    for p, q in ((c[0], c[1]), (c[3], c[2]), (c[0], c[3]), (c[1], c[2])):
        uv = scene_truth().project(np.array([p + 0.15 * (q - p), p + 0.85 * (q - p)]))
        out.append((uv[0], uv[1]))
    return out


def draw_lines(page: Any, stroke: Any) -> dict[str, Any]:
    """Clear, then two X and two Y lines with ``stroke``; the measurement sent and the
    camera solved from it."""
    page.click("#pgm-clear")
    page.check("input[name=pgm-pp][value=centre]")
    settle_photo(page)
    for k, (a, b) in enumerate(paving_lines()):
        page.keyboard.press("1" if k < 2 else "2")
        stroke(screen(page, a), screen(page, b))
        settle_photo(page)
    assert tool(page, "P.result && P.result.ok") is True, page.inner_text("#pgm-message")
    return tool(page, "({ body: P.lastBody, camera: P.result.camera })")


def test_lines_drawn_by_touch_and_by_pen_are_those_drawn_by_the_mouse(
    lab_server: Any, touch_page: Any
) -> None:
    page = touch_page
    open_photo_tool(page, lab_server.url)
    cdp = page.context.new_cdp_session(page)
    by_mouse = draw_lines(page, lambda a, b: mouse_stroke(page, a, b))
    by_touch = draw_lines(page, lambda a, b: touch_stroke(cdp, a, b))
    by_pen = draw_lines(page, lambda a, b: pen_stroke(cdp, a, b))
    assert by_touch["body"]["axis_lines"] == by_mouse["body"]["axis_lines"]
    assert by_pen["body"]["axis_lines"] == by_mouse["body"]["axis_lines"]
    assert [len(v) for v in by_touch["body"]["axis_lines"].values()] == [2, 2]
    c = by_mouse["camera"]["focal_length"]
    assert abs(c - 1000.0) < 3 * np.sqrt(by_mouse["camera"]["covariance"]["focal_length"])
    assert by_touch["camera"]["focal_length"] == c == by_pen["camera"]["focal_length"]
    # the pinch, the pan and the cancelled stroke below leave the lines as they are
    lines = tool(page, "JSON.stringify(P.axisLines)")
    undo_steps = tool(page, "P.undo.length")

    # two fingers spread from 100 to 200 px apart about one point: twice the zoom there
    mid = screen(page, (450.0, 380.0))
    under = photo_at(page, mid)
    k0 = tool(page, "document.getElementById('pgm-svg').getScreenCTM().a")
    steps = [(50 + 5 * i) for i in range(11)]
    fingers(cdp, "touchStart", [(mid[0] - 50, mid[1]), (mid[0] + 50, mid[1])])
    for h in steps[1:]:
        fingers(cdp, "touchMove", [(mid[0] - h, mid[1]), (mid[0] + h, mid[1])])
    frames(page)
    k1 = tool(page, "document.getElementById('pgm-svg').getScreenCTM().a")
    assert k1 / k0 == pytest.approx(2.0, rel=1e-6)
    assert np.allclose(photo_at(page, mid), under, atol=0.5 / k1)
    # and moved together by (40, 25) px: the photo goes with them
    for t in range(1, 6):
        dx, dy = 8 * t, 5 * t
        fingers(
            cdp,
            "touchMove",
            [(mid[0] - 100 + dx, mid[1] + dy), (mid[0] + 100 + dx, mid[1] + dy)],
        )
    frames(page)
    fingers(cdp, "touchEnd", [])
    assert np.allclose(photo_at(page, (mid[0] + 40, mid[1] + 25)), under, atol=0.5 / k1)
    page.screenshot(path=str(SHOTS / "photo_touch_pinch.png"))

    # a stroke that a second finger joins is cancelled: nothing is drawn
    a = screen(page, (300.0, 420.0))
    fingers(cdp, "touchStart", [a])
    for p in path(a, (a[0] + 120, a[1] + 30))[1:]:
        fingers(cdp, "touchMove", [p])
    assert tool(page, "P.axisLines.x.length + P.axisLines.y.length") == 5  # drawing it
    fingers(cdp, "touchStart", [(a[0] + 120, a[1] + 30), (a[0] + 300, a[1] + 30)])
    fingers(cdp, "touchMove", [(a[0] + 130, a[1] + 30), (a[0] + 310, a[1] + 30)])
    fingers(cdp, "touchEnd", [])
    settle_photo(page)
    assert tool(page, "JSON.stringify(P.axisLines)") == lines
    assert tool(page, "P.undo.length") == undo_steps
    assert tool(page, "P.result.camera.focal_length") == c
    assert not page.console_errors, page.console_errors


DROP = """async ([target, files, types]) => {
  const dt = new DataTransfer();
  for (const f of files) {
    const bytes = Uint8Array.from(atob(f.b64), (c) => c.charCodeAt(0));
    dt.items.add(new File([bytes], f.name, { type: f.type }));
  }
  const at = document.querySelector(target), app = document.getElementById("pgm-app");
  const shown = [];
  for (const type of types) {
    at.dispatchEvent(new DragEvent(type, { bubbles: true, cancelable: true, dataTransfer: dt }));
    shown.push(app.classList.contains("pgm-dropping"));
  }
  return shown;
}"""


def dropped(page: Any, name: str, data: bytes, mimetype: str, target: str = "#pgm-stage") -> Any:
    """Drag the file over ``target`` and drop it, as the browser does for a file from the
    desktop; whether the page showed the drop zone after each event."""
    files = [{"name": name, "type": mimetype, "b64": base64.b64encode(data).decode()}]
    return page.evaluate(DROP, [target, files, ["dragenter", "dragover", "drop"]])


def message(page: Any) -> str:
    return page.inner_text("#pgm-message").strip()


def png(width: int, height: int) -> bytes:
    yy, xx = np.mgrid[0:height, 0:width]
    rgb = np.stack([xx % 256, yy % 256, (xx // 8 + yy // 8) % 2 * 255], axis=-1)
    out = io.BytesIO()
    Image.fromarray(rgb.astype(np.uint8)).save(out, format="PNG")
    return out.getvalue()


def test_a_dropped_photo_is_uploaded_a_dropped_measurement_loaded_a_wrong_file_named(
    lab_server: Any, page: Any, tmp_path: Path
) -> None:
    open_photo_tool(page, lab_server.url)
    scene = tool(page, "P.examples[0].measurement")

    # a photo: uploaded, shown, an empty measurement on it
    assert dropped(page, "dropped.png", png(320, 240), "image/png") == [True, True, False]
    page.wait_for_function("window.pgPhoto.photo.name === 'dropped.png'", timeout=20_000)
    settle_photo(page)
    assert tool(page, "P.photo.size") == [320, 240]
    assert tool(page, "P.rects.length + P.axisLines.x.length + P.axisLines.z.length") == 0
    key = tool(page, "P.photo.key")
    served = page.request.get(f"{lab_server.url}/api/photo/{key}")
    with Image.open(io.BytesIO(served.body())) as img:
        assert img.size == (320, 240)

    # a measurement, dropped on the panel: what Load gives for the same file
    doc = {**scene, "sigma": 0.7}
    raw = json.dumps(doc).encode()
    dropped(page, "measurement.json", raw, "application/json", target="#pgm-readout")
    page.wait_for_function("window.pgPhoto.photo.key === 'scene'", timeout=20_000)
    settle_photo(page)
    by_drop = tool(page, "({ body: P.lastBody, c: P.result.camera.focal_length })")
    assert by_drop["body"]["sigma"] == 0.7
    assert by_drop["body"]["parallelograms"] == scene["parallelograms"]
    page.click("#pgm-clear")
    settle_photo(page)
    file = tmp_path / "measurement.json"
    file.write_bytes(raw)
    page.set_input_files("#pgm-load", str(file))
    page.wait_for_function("window.pgPhoto.rects.length === 1", timeout=20_000)
    settle_photo(page)
    by_load = tool(page, "({ body: P.lastBody, c: P.result.camera.focal_length })")
    assert by_load == by_drop
    assert abs(by_drop["c"] - 1000.0) < 1e-3  # the scene's lines are noise-free

    # wrong files: one sentence each, the photo and the measurement kept
    before = tool(page, "JSON.stringify(P.lastBody)")
    dropped(page, "notes.txt", b"a list of things", "text/plain")
    assert message(page) == (
        "Could not use notes.txt: drop a photo (PNG or JPEG) or a measurement (.json) onto "
        "the page."
    )
    dropped(page, "list.json", b"[1, 2]", "application/json")
    page.wait_for_function(
        "document.getElementById('pgm-message').textContent.includes('not a measurement')"
    )
    assert message(page) == (
        "Could not load the measurement: the file is not a measurement (a JSON object)."
    )
    dropped(page, "broken.png", b"not a png at all", "image/png")
    page.wait_for_function(
        "document.getElementById('pgm-message').textContent.startsWith('Could not load broken')"
    )
    assert message(page).startswith("Could not load broken.png: ")
    assert message(page).endswith("The photo shown is kept.")
    two = [
        {"name": n, "type": "application/json", "b64": base64.b64encode(raw).decode()}
        for n in ("a.json", "b.json")
    ]
    page.evaluate(DROP, ["#pgm-stage", two, ["dragenter", "dragover", "drop"]])
    assert message(page).startswith("Drop one file at a time")
    settle_photo(page)
    assert tool(page, "P.photo.key") == "scene"
    assert tool(page, "JSON.stringify(P.lastBody)") == before
    # while a file is held over the page, the drop zone shows; it goes when the file leaves
    assert page.evaluate(DROP, ["#pgm-stage", two[:1], ["dragenter", "dragover"]]) == [True, True]
    page.screenshot(path=str(SHOTS / "photo_drop_zone.png"))
    assert page.evaluate(DROP, ["#pgm-stage", two[:1], ["dragleave"]]) == [False]
    # the one error the console shows is the upload refused (status 400) for broken.png
    errors = [e for e in page.console_errors if "status of 400" not in e]
    assert len(page.console_errors) == 1 and not errors, page.console_errors
