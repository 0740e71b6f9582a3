"""The photo page's segment measurement: the rendered scene (its camera known), segments
solved as the lines of a rectangle, checked against the scene's camera and OpenCV; in
headless Chromium, segments drawn with the mouse give the focal length within its stated
sigma of the truth.

Screenshots go to /tmp/photogeom-shots/.
"""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from dash import no_update

from lab_support import SHOTS
from photogeom.errors import InputError
from photogeom.lab.app._photo_lines import check_segment_list, solve_segments
from photogeom.lab.app._photo_scene import (
    PAVING,
    SCENE_PP,
    SCENE_SIZE,
    ground_segments,
    render_scene,
    scene_truth,
)
from photogeom.lab.app._photo_segments import _update, default_segments
from photogeom.parallelogram import camera_problem_from_json, orient_camera

OPENCV_FLIP = np.diag([1.0, -1.0, -1.0])


def truth_vanishing_points() -> np.ndarray:
    """The images of the directions X and Y of the scene by OpenCV: K R_cv d, with
    R_cv = D R^T (the project's convention)."""
    t = scene_truth()
    K = np.array(
        [
            [t.focal_length, 0, t.principal_point[0]],
            [0, t.focal_length, t.principal_point[1]],
            [0, 0, 1.0],
        ]
    )
    R_cv = OPENCV_FLIP @ t.rotation.T
    out = []
    for d in ([1.0, 0, 0], [0, 1.0, 0]):
        h = K @ R_cv @ np.array(d)
        out.append(h[:2] / h[2])
    # the same from cv2.projectPoints of a point far along each direction
    rvec, _ = cv2.Rodrigues(R_cv)
    tvec = -R_cv @ t.projection_centre
    far = np.array([[1e9, 0, 0], [0, 1e9, 0]], float) + t.projection_centre
    pix, _ = cv2.projectPoints(far, rvec, tvec, K, None)
    np.testing.assert_allclose(pix.reshape(2, 2), np.array(out), atol=1e-3)
    return np.array(out)


def test_the_scene_is_rendered_by_its_camera() -> None:
    """The paved rectangle's corners fall on the edges of the rendered tiles: the pixel
    inside each corner is a tile colour, the one outside is the plain ground."""
    image = render_scene().astype(int)
    x0, x1, y0, y1 = PAVING
    centre = np.array([[(x0 + x1) / 2, (y0 + y1) / 2, 0.0]])
    c_uv = scene_truth().project(centre)[0]
    ground = np.array([128, 128, 120])
    for X, Y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
        uv = scene_truth().project(np.array([[X, Y, 0.0]]))[0]
        step = (c_uv - uv) / np.linalg.norm(c_uv - uv)
        inside = np.round(uv + 4 * step).astype(int)
        outside = np.round(uv - 4 * step).astype(int)
        assert np.abs(image[outside[1], outside[0]] - ground).max() <= 2
        assert np.abs(image[inside[1], inside[0]] - ground).max() > 30


def test_default_segments_give_the_scene_camera() -> None:
    an = solve_segments(
        default_segments(), principal_point=SCENE_PP, image_size=SCENE_SIZE, truth=scene_truth()
    )
    assert an.message == "" and an.result is not None
    cam = an.result.camera
    # noise-free endpoints: the truth to rounding
    assert cam.focal_length == pytest.approx(1000.0, abs=1e-6)
    np.testing.assert_allclose(
        cam.omega_phi_kappa_deg, scene_truth().omega_phi_kappa_deg, atol=1e-7
    )
    np.testing.assert_allclose(np.array(an.vanishing_points), truth_vanishing_points(), rtol=1e-8)
    assert max(an.residuals) < 1e-8
    assert an.rows[0][1].startswith("1,000.0") and "(rendered)" in an.rows[0][2]
    assert "no redundancy" in an.rows[3][1]


def test_a_third_segment_is_tested_and_a_bad_one_stands_out() -> None:
    rng = np.random.default_rng(7)
    segs = default_segments()
    x0, x1, y0, y1 = PAVING
    mid = scene_truth().project(
        np.array([[x0 + 0.3, 0.5 * (y0 + y1), 0], [x1 - 0.3, 0.5 * (y0 + y1), 0]])
    )
    segs.append({"direction": 1, "uv": mid.ravel().tolist()})
    for s in segs:
        s["uv"] = (np.array(s["uv"]) + rng.normal(0, 0.3, 4)).tolist()
    an = solve_segments(segs, principal_point=SCENE_PP, image_size=SCENE_SIZE, sigma=0.3)
    assert an.result.global_test.dof == 1 and an.result.global_test.accepted
    assert "p = " in an.rows[3][1] and "accepted" in an.rows[3][1]
    bad = [dict(s) for s in segs]
    bad[4] = {"direction": 1, "uv": (np.array(segs[4]["uv"]) + np.array([0, 0, 0, 12.0])).tolist()}
    an = solve_segments(bad, principal_point=SCENE_PP, image_size=SCENE_SIZE, sigma=0.3)
    assert not an.result.global_test.accepted and "rejected" in an.rows[3][1]
    assert int(np.argmax(an.residuals)) == 4 and an.residuals[4] > 3.0


def test_too_few_and_bad_segments_are_said() -> None:
    an = solve_segments(default_segments()[:3], principal_point=SCENE_PP, image_size=SCENE_SIZE)
    assert an.result is None and "at least two segments of each direction" in an.message
    assert "(now 2 of direction 1, 1 of direction 2)" in an.message
    with pytest.raises(InputError, match="segment 1: direction must be 1 or 2"):
        check_segment_list([{"direction": "1", "uv": [0, 0, 5, 5]}])
    with pytest.raises(InputError, match="four finite numbers"):
        check_segment_list([{"direction": 1, "uv": [0, 0, math.nan, 5]}])
    with pytest.raises(InputError, match="shorter than 2 px"):
        check_segment_list([{"direction": 1, "uv": [0, 0, 1, 1]}])
    # all four segments on one line: a sentence, no traceback
    line = [{"direction": 1 + (i % 2), "uv": [0, 0, 100 + i, 100 + i]} for i in range(4)]
    an = solve_segments(line, principal_point=SCENE_PP, image_size=SCENE_SIZE)
    assert an.result is None and an.message.startswith("No camera from these segments: ")


def test_the_callback_reads_moves_and_refuses_hostile_state(monkeypatch: Any) -> None:
    import photogeom.lab.app._photo_segments as seg

    class Ctx:
        triggered_id = "pgp-seg-graph"

    monkeypatch.setattr(seg, "ctx", Ctx)
    state = {"key": "scene", "segments": default_segments()}
    store, _fig, _table, msg = _update({"shapes[1].y1": 400.0}, 1, None, None, "0.5", state)
    assert store["segments"][1]["uv"][3] == 400.0 and msg == ""
    store, _fig, _table, msg = _update({"shapes": [{"type": "line"}]}, 1, None, None, "x", state)
    assert store["segments"] == [] and "sigma of an endpoint" in msg
    store, _fig, _table, msg = _update({"shapes": "x"}, 1, None, None, "0.5", {"segments": 5})
    assert store == {"key": "scene", "segments": []} and "could not be read" in msg
    assert _update({"autosize": True}, 1, None, None, "0.5", state)[0] is no_update


# --- the browser ----------------------------------------------------------------------------
SEG_GRAPH = "#pgp-seg-graph .js-plotly-plot"


def shape_count(page: Any) -> int:
    return int(
        page.evaluate(
            "() => (document.querySelector('#pgp-seg-graph .js-plotly-plot').layout.shapes || [])"
            ".length"
        )
    )


def wait_shapes(page: Any, n: int) -> None:
    page.wait_for_function(
        "n => { const gd = document.querySelector('#pgp-seg-graph .js-plotly-plot');"
        " return gd && gd._fullLayout && (gd.layout.shapes || []).length === n"
        " && !document.querySelector('#pgp-seg-graph[data-dash-is-loading]'); }",
        arg=n,
        timeout=20_000,
    )


def seg_table(page: Any) -> str:
    return page.inner_text("#pgp-seg-table")


def wait_table_changed(page: Any, before: str) -> None:
    page.wait_for_function(
        "old => { const e = document.querySelector('#pgp-seg-table');"
        " return e && e.innerText !== old; }",
        arg=before,
        timeout=20_000,
    )


def focal_and_sigma(text: str) -> tuple[float, float]:
    m = re.search(r"focal length c \[px\]\s+([\d,.]+) ± ([\d,.]+)", text)
    assert m, text
    return float(m.group(1).replace(",", "")), float(m.group(2).replace(",", ""))


@pytest.mark.browser
def test_segments_in_the_browser_give_the_focal_length(lab_server: Any, page: Any) -> None:
    page.goto(lab_server.url + "/photo")
    page.wait_for_selector(SEG_GRAPH + " .main-svg", timeout=30_000)
    page.wait_for_selector("#pgp-seg-table")
    text = seg_table(page)
    assert "1,000.00 px (rendered)" in text
    c, sd = focal_and_sigma(text)
    assert abs(c - 1000.0) < 0.05 and 20 < sd < 60
    assert shape_count(page) == 4
    colours = page.evaluate(
        "() => document.querySelector('#pgp-seg-graph .js-plotly-plot')"
        ".layout.shapes.map(s => s.line.color)"
    )
    assert colours == ["#e8322b", "#e8322b", "#2fb344", "#2fb344"]
    # (a full-page screenshot resizes the page and leaves Plotly's drawing offsets stale)
    page.screenshot(path=str(SHOTS / "photo_segments_default.png"))

    # an end moved as Plotly reports a drag of it; the time until the results are redrawn
    segs = ground_segments()
    times = []
    for k in range(12):
        before = seg_table(page)
        start = time.perf_counter()
        page.evaluate(
            "y => Plotly.relayout(document.querySelector('#pgp-seg-graph .js-plotly-plot'),"
            " {'shapes[0].y1': y})",
            segs["direction_1"][0][3] + 0.5 + 0.25 * k,
        )
        wait_table_changed(page, before)
        times.append(1e3 * (time.perf_counter() - start))
    print(f"edit -> redrawn results: median {np.median(times):.1f} ms of {len(times)}")
    c_moved, sd_moved = focal_and_sigma(seg_table(page))
    assert c_moved != c and abs(c_moved - 1000.0) < 3 * sd_moved
    page.screenshot(path=str(SHOTS / "photo_segments_moved.png"))

    before = seg_table(page)
    page.click("#pgp-seg-clear")
    wait_table_changed(page, before)
    assert "Draw at least two segments" in page.inner_text("#pgp-seg-message")
    wait_shapes(page, 0)
    before = seg_table(page)
    page.click("#pgp-seg-default")
    wait_table_changed(page, before)
    wait_shapes(page, 4)
    assert focal_and_sigma(seg_table(page)) == (c, sd)

    # the measurement saved as the orient JSON is solved alike by the library
    with page.expect_download() as info:
        page.click("#pgp-seg-save")
    doc = json.loads(Path(info.value.path()).read_text())
    res = orient_camera(**camera_problem_from_json(doc))
    assert res.camera.focal_length == pytest.approx(1000.0, abs=1e-6)
    assert not page.console_errors, page.console_errors
