"""The photo tool (/photo) in headless Chromium, driven as a person would: segments drawn
with the mouse on the rendered scene of a known camera (c = 1000 px), an endpoint nudged
with the arrow keys and the nudges undone, rectangles in two perpendicular planes placed by
their corners, the measurement saved and loaded back, every export downloaded and read by
its own reader (OpenCV, pycolmap, json, PIL).

Screenshots go to /tmp/photogeom-shots/ (photo_match_*.png).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from blender_support import blender_report
from lab_support import SHOTS, open_photo_tool, settle_photo
from photogeom.lab.app._photo_scene import PANEL, PAVING, scene_truth

pytestmark = pytest.mark.browser


def tool(page: Any, expr: str) -> Any:
    """Evaluate ``expr`` with ``P`` bound to the tool's state (window.pgPhoto)."""
    return page.evaluate(f"(() => {{ const P = window.pgPhoto; return {expr}; }})()")


def screen(page: Any, uv: Any) -> tuple[float, float]:
    """The page position (CSS px) of the photo pixel ``uv``."""
    return tuple(  # type: ignore[return-value]
        page.evaluate(
            "([u, v]) => { const s = document.getElementById('pgm-svg');"
            " const m = s.getScreenCTM(); return [m.a * u + m.e, m.d * v + m.f]; }",
            [float(uv[0]), float(uv[1])],
        )
    )


def drag(page: Any, a: Any, b: Any, steps: int = 12) -> None:
    """Press at photo pixel a, move to b in ``steps`` steps, release."""
    (x1, y1), (x2, y2) = screen(page, a), screen(page, b)
    page.mouse.move(x1, y1)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(x1 + (x2 - x1) * k / steps, y1 + (y2 - y1) * k / steps)
    page.mouse.up()


def click(page: Any, uv: Any) -> None:
    x, y = screen(page, uv)
    page.mouse.click(x, y)


def clear(page: Any) -> None:
    page.click("#pgm-clear")
    settle_photo(page)


def along(p: np.ndarray, q: np.ndarray, t0: float = 0.15, t1: float = 0.85) -> list[np.ndarray]:
    """Two pixels on the image of the object segment p -> q (its inner stretch)."""
    uv = scene_truth().project(np.array([p + t0 * (q - p), p + t1 * (q - p)]))
    return [uv[0], uv[1]]


def paving() -> np.ndarray:
    """The paved rectangle's corners P1..P4: P1 -> P2 along X, P1 -> P4 along Y (plane xy)."""
    x0, x1, y0, y1 = PAVING
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)


def panel() -> np.ndarray:
    """The wall panel's corners: P1 -> P2 along X, P1 -> P4 along Z (plane xz)."""
    x0, x1, z0, z1 = PANEL
    return np.array([[x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1]], float)


def focal(page: Any) -> tuple[float, float]:
    """The solved focal length and its standard deviation."""
    cam = tool(page, "P.result.camera")
    return cam["focal_length"], math.sqrt(cam["covariance"]["focal_length"])


def draw_two_axes(page: Any) -> None:
    """Two X lines (the paving's near and far sides) and two Y lines, with the mouse."""
    c = paving()
    page.click(".pgm-tool[data-tool=x]")
    drag(page, *along(c[0], c[1]))
    drag(page, *along(c[3], c[2]))
    page.keyboard.press("2")
    drag(page, *along(c[0], c[3]))
    drag(page, *along(c[1], c[2]))
    settle_photo(page)


def test_two_segments_per_axis_drawn_with_the_mouse_give_the_focal_length(
    lab_server: Any, page: Any
) -> None:
    open_photo_tool(page, lab_server.url)
    clear(page)
    page.check("input[name=pgm-pp][value=centre]")  # two axes: the principal point given
    page.fill("#pgm-distance", "")
    page.press("#pgm-distance", "Enter")
    settle_photo(page)
    assert tool(page, "P.lastBody.principal_point") == [449.5, 299.5]
    assert tool(page, "P.result.ok") is False  # nothing measured: says what to add
    assert page.inner_text("#pgm-message").strip()
    draw_two_axes(page)
    assert tool(page, "[P.axisLines.x.length, P.axisLines.y.length, P.axisLines.z.length]") == [
        2,
        2,
        0,
    ]
    assert tool(page, "P.result.ok") is True, page.inner_text("#pgm-message")
    c, sigma = focal(page)
    # the mouse lands on CSS pixels (about 1.1 photo px here): within the stated sigma
    assert 0.5 < sigma < 100.0 and abs(c - 1000.0) < sigma, (c, sigma)
    text = page.inner_text("#pgm-readout")
    assert "Focal length" in text and "±" in text
    # every drawn segment has its residual drawn as a halo, well within 3 sigma here
    halos = page.eval_on_selector_all(".pgm-halo", "hs => hs.map(h => Number(h.dataset.r))")
    assert len(halos) == 4 and max(abs(r) for r in halos) < 3.0
    # a third X line drawn 6 px off its edge at one end stands out: the largest residual,
    # beyond 3 sigma, its halo red and wider than the others
    c = paving()
    a, b = along(c[0], c[1], 0.3, 0.7)
    page.keyboard.press("1")
    drag(page, a, b + np.array([0.0, 6.0]))
    settle_photo(page)
    sigma = tool(page, "P.result.residuals.sigma")
    halos = page.eval_on_selector_all(
        ".pgm-halo",
        "hs => hs.map(h => [Number(h.dataset.r), h.getAttribute('stroke'),"
        " Number(h.getAttribute('stroke-width'))])",
    )
    worst = max(halos, key=lambda h: abs(h[0]))
    assert len(halos) == 5 and abs(worst[0]) > 3 * sigma, halos
    assert worst[1] == "hsl(0, 85%, 45%)" and worst[2] == max(h[2] for h in halos)
    page.screenshot(path=str(SHOTS / "photo_match_lines.png"), full_page=True)
    assert page.console_errors == []


def test_a_nudged_endpoint_moves_by_tenths_and_undo_brings_the_numbers_back(
    lab_server: Any, page: Any
) -> None:
    open_photo_tool(page, lab_server.url)  # the default measurement: the paving's lines
    lines = "JSON.stringify(P.rects[0].lines)"
    before, readout = tool(page, lines), page.inner_text("#pgm-readout")
    end = tool(page, "P.rects[0].lines.direction_1[0].slice(2)")
    click(page, end)  # select the end of the first line
    assert tool(page, "P.sel") == {"kind": "line", "set": "r0.direction_1", "index": 0, "end": 1}
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    page.keyboard.press("Shift+ArrowUp")
    settle_photo(page)
    moved = tool(page, "P.rects[0].lines.direction_1[0].slice(2)")
    assert moved[0] == pytest.approx(end[0] + 0.3, abs=1e-9)
    assert moved[1] == pytest.approx(end[1] - 1.0, abs=1e-9)
    assert page.inner_text("#pgm-readout") != readout
    for _ in range(4):
        page.keyboard.press("Control+z")
    settle_photo(page)
    assert tool(page, lines) == before
    assert page.inner_text("#pgm-readout") == readout  # the numbers return exactly
    page.keyboard.press("Control+Shift+z")
    page.keyboard.press("Control+y")
    settle_photo(page)
    again = tool(page, "P.rects[0].lines.direction_1[0].slice(2)")
    assert again[0] == pytest.approx(end[0] + 0.2, abs=1e-9) and again[1] == end[1]
    # delete the selected segment, and undo the delete
    page.keyboard.press("Delete")
    settle_photo(page)
    assert tool(page, "P.rects[0].lines.direction_1.length") == 2
    page.keyboard.press("Control+z")
    settle_photo(page)
    assert tool(page, "P.rects[0].lines.direction_1.length") == 3
    assert page.console_errors == []


def test_dragging_an_end_shows_the_loupe_and_the_wheel_zooms(lab_server: Any, page: Any) -> None:
    open_photo_tool(page, lab_server.url)
    clear(page)
    draw_two_axes(page)
    end = tool(page, "P.axisLines.y[1].slice(0, 2)")
    x, y = screen(page, end)
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 20, y + 10, steps=5)
    assert page.eval_on_selector("#pgm-loupe", "e => getComputedStyle(e).display") == "block"
    page.screenshot(path=str(SHOTS / "photo_match_loupe.png"))
    page.mouse.up()
    settle_photo(page)
    assert page.eval_on_selector("#pgm-loupe", "e => getComputedStyle(e).display") == "none"
    moved = tool(page, "P.axisLines.y[1].slice(0, 2)")
    assert moved[0] > end[0] + 10 and moved[1] > end[1] + 5
    # the wheel zooms about the pointer: the pixel under it stays under it
    width = tool(page, "P.view[2]")
    page.mouse.move(x, y)
    page.mouse.wheel(0, -400)
    page.wait_for_function(f"window.pgPhoto.view[2] < {width * 0.8}")
    assert screen(page, end) == pytest.approx((x, y), abs=1.0)
    # a middle-button drag pans: the photo follows the pointer
    view = tool(page, "P.view")
    page.mouse.down(button="middle")
    page.mouse.move(x + 50, y + 30, steps=5)
    page.mouse.up(button="middle")
    assert screen(page, end) == pytest.approx((x + 50, y + 30), abs=1.0)
    assert tool(page, "P.view[2]") == pytest.approx(view[2])
    page.keyboard.press("f")
    assert tool(page, "P.view[2]") == pytest.approx(width)
    assert page.console_errors == []


def place(page: Any, corners: np.ndarray) -> None:
    for uv in scene_truth().project(corners):
        click(page, uv)
    settle_photo(page)


def test_a_second_rectangle_in_a_perpendicular_plane_gives_the_principal_point(
    lab_server: Any, page: Any
) -> None:
    open_photo_tool(page, lab_server.url)
    clear(page)
    page.check("input[name=pgm-pp][value=estimate]")
    page.keyboard.press("r")
    page.select_option("#pgm-plane", "xy")
    place(page, paving())
    assert tool(page, "P.rects.length") == 1 and tool(page, "P.rects[0].plane") == "xy"
    assert tool(page, "P.result.ok") is False  # two axes: the principal point is not yet known
    page.select_option("#pgm-plane", "xz")
    place(page, panel())
    assert tool(page, "P.rects.length") == 2 and tool(page, "P.rects[1].plane") == "xz"
    assert tool(page, "P.result.ok") is True, page.inner_text("#pgm-message")
    cam = tool(page, "P.result.camera")
    pp, cov = np.array(cam["principal_point"]), np.array(cam["covariance"]["principal_point"])
    sd = np.sqrt(np.diag(cov))
    assert np.all(sd > 0.05) and np.all(np.abs(pp - (449.5, 299.5)) < 4 * sd + 1.0), (pp, sd)
    assert "rincipal point" in page.inner_text("#pgm-readout")
    # the check overlay: grid and box drawn through the solved camera, and toggled off
    assert page.locator("#pgm-layer-overlay polyline").count() > 4
    page.screenshot(path=str(SHOTS / "photo_match_rectangles.png"), full_page=True)
    page.keyboard.press("o")
    assert page.locator("#pgm-layer-overlay polyline").count() == 0
    # a placed rectangle's plane changed through its selected corner, and undone
    readout = page.inner_text("#pgm-readout")
    click(page, tool(page, "P.rects[0].corners[0]"))
    assert tool(page, "P.sel") == {"kind": "rect", "index": 0, "end": 0}
    page.select_option("#pgm-plane", "yz")
    settle_photo(page)
    assert tool(page, "P.rects[0].plane") == "yz" and tool(page, "P.rects[1].plane") == "xz"
    page.keyboard.press("Control+z")
    settle_photo(page)
    assert tool(page, "P.rects[0].plane") == "xy" and page.inner_text("#pgm-readout") == readout
    # the second rectangle deleted through a corner, and brought back
    click(page, tool(page, "P.rects[1].corners[2]"))
    page.keyboard.press("Delete")
    settle_photo(page)
    assert tool(page, "P.rects.length") == 1 and tool(page, "P.result.ok") is False
    page.keyboard.press("Control+z")
    settle_photo(page)
    assert tool(page, "P.rects.length") == 2 and page.inner_text("#pgm-readout") == readout
    assert page.console_errors == []


def meet(a: Any, b: Any) -> np.ndarray:
    """Where the lines through the segments a and b ([u1, v1, u2, v2]) meet (homogeneous
    cross products, independent of the page's own intersection)."""
    la = np.cross([a[0], a[1], 1.0], [a[2], a[3], 1.0])
    lb = np.cross([b[0], b[1], 1.0], [b[2], b[3], 1.0])
    x = np.cross(la, lb)
    return x[:2] / x[2]


def test_a_rectangle_by_its_four_sides_gives_the_camera_of_the_corners_where_they_meet(
    lab_server: Any, page: Any
) -> None:
    open_photo_tool(page, lab_server.url)
    clear(page)
    page.check("input[name=pgm-pp][value=centre]")
    page.fill("#pgm-distance", "3.5")
    page.press("#pgm-distance", "Enter")
    page.click(".pgm-tool[data-tool=sides]")
    page.select_option("#pgm-plane", "xy")
    c = paving()
    # the inner stretch of each side, P1P2, P2P3, P3P4, P4P1: no corner is clicked
    for k in range(4):
        drag(page, *along(c[k], c[(k + 1) % 4], 0.2, 0.8))
        if k < 3:
            assert tool(page, "[P.rects.length, P.pendingSides.length]") == [0, k + 1]
    settle_photo(page)
    assert tool(page, "[P.rects.length, P.pendingSides.length]") == [1, 0]
    body = tool(page, "P.lastBody")
    (item,) = body["parallelograms"]
    assert "image_points" not in item and len(item["sides"]) == 4 and item["plane"] == "xy"
    assert tool(page, "P.result.ok") is True, page.inner_text("#pgm-message")
    by_sides = tool(page, "P.result.camera")
    # the corners where the drawn sides meet, placed as image_points, solved by the API
    sides = item["sides"]
    corners = [meet(sides[(k + 3) % 4], sides[k]) for k in range(4)]
    assert np.allclose(corners, scene_truth().project(c), atol=3.0)  # the mouse's rounding
    doc = {**body, "parallelograms": [{**item, "image_points": [list(p) for p in corners]}]}
    del doc["parallelograms"][0]["sides"]
    answer = page.request.post(lab_server.url + "/api/photo/solve", data=json.dumps(doc)).json()
    by_corners = answer["camera"]
    for key in ("focal_length", "omega_phi_kappa_deg", "projection_centre"):
        assert np.allclose(by_sides[key], by_corners[key], rtol=1e-9, atol=1e-9), key
    f, sigma = by_sides["focal_length"], math.sqrt(by_sides["covariance"]["focal_length"])
    assert abs(f - 1000.0) < 3 * sigma, (f, sigma)
    # drawn: the four sides with their halos, the corners where they meet (not handles)
    assert page.locator("#pgm-layer-edit .pgm-corner.pgm-derived").count() == 4
    assert page.locator("#pgm-layer-edit line.pgm-halo").count() == 4
    page.screenshot(path=str(SHOTS / "photo_match_sides.png"))
    # a side nudged moves a corner; a side deleted deletes the rectangle; undo brings both back
    readout = page.inner_text("#pgm-readout")
    mid = np.add(sides[1][:2], sides[1][2:]) / 2
    click(page, mid)
    assert tool(page, "P.sel") == {"kind": "line", "set": "r0.sides", "index": 1, "end": None}
    page.keyboard.press("Shift+ArrowRight")
    settle_photo(page)
    assert tool(page, "P.lastBody.parallelograms[0].sides[1][0]") == sides[1][0] + 1
    page.keyboard.press("Delete")
    settle_photo(page)
    assert tool(page, "P.rects.length") == 0
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+z")
    settle_photo(page)
    assert tool(page, "P.lastBody.parallelograms[0].sides") == sides
    assert page.inner_text("#pgm-readout") == readout
    # the saved document read back (as Load does) keeps the sides as sides
    read = tool(page, "window.pgPhotoTool.readMeasurement(P.lastBody).rects[0]")
    assert read["sides"] == sides and read["corners"] is None and read["plane"] == "xy"
    assert page.console_errors == []


def download(page: Any, selector: str) -> Path:
    with page.expect_download(timeout=30_000) as info:
        page.click(selector)
    return Path(info.value.path())


def test_save_and_load_give_the_same_measurement_and_numbers(
    lab_server: Any, page: Any, tmp_path: Path
) -> None:
    posted: list[Any] = []
    page.on(
        "request",
        lambda r: posted.append(r.post_data_json) if r.url.endswith("/api/photo/solve") else None,
    )
    open_photo_tool(page, lab_server.url)
    saved = download(page, "#pgm-save")
    doc = json.loads(saved.read_text())
    assert doc["_photo"]["key"] == "scene" and doc["frame"] == "pixel"
    assert doc == posted[-1]  # the file is exactly the document the page solves
    readout = page.inner_text("#pgm-readout")
    clear(page)
    assert page.inner_text("#pgm-readout") != readout
    target = tmp_path / "measurement.json"
    target.write_text(saved.read_text())
    page.set_input_files("#pgm-load", str(target))
    page.wait_for_function("window.pgPhoto.rects.length > 0")
    settle_photo(page)
    assert page.inner_text("#pgm-readout") == readout
    again = download(page, "#pgm-save")
    assert json.loads(again.read_text()) == doc
    # files that are not measurements: one sentence each, the measurement kept
    kept = tool(page, "JSON.stringify(P.lastBody)")
    for name, text, why in [
        ("notes.json", "this is not json", "notes.json is not JSON"),
        ("list.json", "[1, 2]", "not a measurement"),
        ("bad.json", json.dumps({"parallelograms": [{"image_points": [[1, 2]]}]}), "four corners"),
        ("axes.json", json.dumps({"axis_lines": {"x": [[1, 2, 3]]}}), "four numbers"),
    ]:
        target = tmp_path / name
        target.write_text(text)
        page.set_input_files("#pgm-load", str(target))
        page.wait_for_function(
            "m => document.getElementById('pgm-message').innerText.includes(m)", arg=why
        )
        assert page.inner_text("#pgm-message").startswith("Could not load the measurement:")
        assert tool(page, "JSON.stringify(P.lastBody)") == kept
    assert page.console_errors == []


def test_every_export_downloads_and_its_reader_finds_the_scene_camera(
    lab_server: Any, page: Any, tmp_path: Path
) -> None:
    import zipfile

    import cv2
    import pycolmap
    from PIL import Image

    open_photo_tool(page, lab_server.url)
    truth = tool(page, "P.result.truth")
    camera = tool(page, "P.result.camera")
    X0 = np.array(truth["projection_centre"])
    assert camera["focal_length"] == pytest.approx(1000.0, rel=1e-6)  # noise-free default
    R = np.array(camera["rotation_matrix"])

    path = download(page, ".pgm-export[data-fmt=opencv]")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K, R_cv = fs.getNode("camera_matrix").mat(), fs.getNode("rotation_matrix").mat()
    tvec = fs.getNode("tvec").mat().ravel()
    fs.release()
    np.testing.assert_allclose(K[[0, 1, 0, 1], [0, 1, 2, 2]], [1000, 1000, 449.5, 299.5], atol=1e-6)
    D = np.diag([1.0, -1.0, -1.0])
    R_cv_expected = D @ R.T
    np.testing.assert_allclose(R_cv, R_cv_expected, atol=1e-9)
    np.testing.assert_allclose(-R_cv.T @ tvec, X0, atol=1e-6)  # m

    path = download(page, ".pgm-export[data-fmt=colmap]")
    model = tmp_path / "colmap"
    with zipfile.ZipFile(path) as archive:
        archive.extractall(model)
    folder = next(p.parent for p in model.rglob("cameras.txt"))
    rec = pycolmap.Reconstruction(str(folder))
    assert (rec.num_cameras(), rec.num_images()) == (1, 1)
    cam, image = next(iter(rec.cameras.values())), next(iter(rec.images.values()))
    assert (cam.width, cam.height) == (900, 600)
    np.testing.assert_allclose(cam.focal_length_x, 1000.0, rtol=1e-6)
    np.testing.assert_allclose(image.projection_center(), X0, atol=1e-6)

    path = download(page, ".pgm-export[data-fmt=orient]")
    doc = json.loads(path.read_text())  # the measurement, the result as its comment _result
    result = doc.pop("_result")
    assert doc == tool(page, "P.lastBody")
    assert result["camera"]["focal_length"] == pytest.approx(camera["focal_length"], rel=1e-12)

    path = download(page, ".pgm-export[data-fmt=rectified]")
    with Image.open(path) as png:
        assert png.format == "PNG" and min(png.size) > 50

    path = download(page, ".pgm-export[data-fmt=blender]")
    assert path.read_text().lstrip().startswith(("#", "import", '"""'))
    report = blender_report(path)
    assert report["size"][:2] == [900, 600]
    c = report["lens"] / report["sensor"] * 900  # sensor fit across the longer side
    assert c == pytest.approx(1000.0, rel=1e-6)
    np.testing.assert_allclose(report["location"], X0, atol=1e-5)
    # the rectified plane is also shown in the page once the edits have settled
    page.wait_for_function("document.getElementById('pgm-rectified').naturalWidth > 0")
    assert page.console_errors == []


def test_light_and_dark_themes_and_the_sheets_untouched(lab_server: Any, page: Any) -> None:
    page.goto(lab_server.url + "/")
    page.wait_for_selector("#pg-root", timeout=30_000)
    page.wait_for_timeout(500)
    assert page.evaluate("window.pgPhoto && window.pgPhoto.root") is None  # inert on a sheet
    page.click("#pg-menu-photo")  # into the tool without a reload
    page.wait_for_function("window.pgPhoto.photo && window.pgPhoto.drawnVersion > 0")
    settle_photo(page)
    light = page.eval_on_selector(".pgm-panel", "e => getComputedStyle(e).backgroundColor")
    page.screenshot(path="/tmp/p1_light.png", full_page=True)
    page.emulate_media(color_scheme="dark")
    dark = page.eval_on_selector(".pgm-panel", "e => getComputedStyle(e).backgroundColor")
    assert light == "rgb(255, 255, 255)" and dark != light
    page.screenshot(path="/tmp/p1_dark.png", full_page=True)
    page.emulate_media(color_scheme="light")
    assert page.console_errors == []


def test_rapid_edits_keep_one_request_in_flight_and_the_newest_wins(
    lab_server: Any, page: Any
) -> None:
    open_photo_tool(page, lab_server.url)
    flight = {"now": 0, "most": 0, "sent": 0}

    def sent(request: Any) -> None:
        if request.url.endswith("/api/photo/solve"):
            flight["now"] += 1
            flight["sent"] += 1
            flight["most"] = max(flight["most"], flight["now"])

    def done(request: Any) -> None:
        if request.url.endswith("/api/photo/solve"):
            flight["now"] -= 1

    page.on("request", sent)
    page.on("requestfinished", done)
    page.on("requestfailed", done)
    end = tool(page, "P.rects[0].lines.direction_2[1].slice(0, 2)")
    click(page, end)
    settle_photo(page)
    flight["sent"] = 0
    for _ in range(25):  # as fast as the keyboard repeats, without waiting for answers
        page.keyboard.press("ArrowDown", delay=0)
    settle_photo(page)
    assert flight["most"] == 1 and 1 <= flight["sent"] < 25
    moved = tool(page, "P.rects[0].lines.direction_2[1].slice(0, 2)")
    assert moved[1] == pytest.approx(end[1] + 2.5, abs=1e-9)
    # what is drawn is the answer to the newest measurement: the same as asking again
    shown = page.inner_text("#pgm-readout")
    again = page.evaluate(
        "async () => { const r = await fetch('/api/photo/solve', {method: 'POST',"
        " headers: {'Content-Type': 'application/json'},"
        " body: JSON.stringify(window.pgPhoto.lastBody)}); return await r.json(); }"
    )
    assert tool(page, "P.lastBody.parallelograms[0].lines.direction_2[1][1]") == moved[1]
    assert again["ok"] and all(row[1] in shown for row in again["readout"])
    assert page.console_errors == []
