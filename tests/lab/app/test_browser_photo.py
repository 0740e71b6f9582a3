"""The photo tool's photos: the upload checks and the corner analysis of photo_model
(directly, no browser), and in headless Chromium the upload through the tool (a PNG loaded
and measured, a non-image, too many pixels, another type and an oversized file refused while
the tool keeps working) and the Middlebury example.

Screenshots go to /tmp/photogeom-shots/.
"""

from __future__ import annotations

import base64
import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from lab_support import SHOTS, open_photo_tool, settle_photo
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.lab.app import photo as ph

# A synthetic photo: a 4 m x 3 m rectangle seen obliquely by a camera with c = 900 px,
# principal point in the middle of a 800 x 600 image.
FOCAL = 900.0
SIZE = (800, 600)


def synthetic_corners() -> np.ndarray:
    cam = FrameCamera(FOCAL, [1.0, -6.0, 5.0], matrix_from_opk(np.radians([48.0, 8.0, 12.0])))
    obj = np.array([[-2.0, -1.5, 0.0], [2.0, -1.5, 0.0], [2.0, 1.5, 0.0], [-2.0, 1.5, 0.0]])
    xy = cam.project(obj)
    u0, v0 = (SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2
    return np.column_stack([xy[:, 0] + u0, v0 - xy[:, 1]])


def synthetic_png(path: Path) -> Path:
    from PIL import ImageDraw

    img = Image.new("RGB", SIZE, (200, 210, 220))
    ImageDraw.Draw(img).polygon([tuple(p) for p in synthetic_corners()], fill=(60, 90, 160))
    img.save(path, format="PNG")
    return path


def data_url(raw: bytes, mime: str = "image/png") -> str:
    return f"data:{mime};base64," + base64.b64encode(raw).decode()


def image_bytes(fmt: str, shape: tuple[int, int] = (64, 48)) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", shape, (90, 120, 200)).save(buf, format=fmt)
    return buf.getvalue()


def png_bytes(shape: tuple[int, int], mode: str = "L") -> bytes:
    buf = io.BytesIO()
    Image.new(mode, shape).save(buf, format="PNG")
    return buf.getvalue()


# --- the upload checks and the analysis, without a browser -------------------------------
def test_decode_upload_refusals() -> None:
    with pytest.raises(InputError, match="not an image"):
        ph.decode_upload(data_url(b"hello, this is text"), "notes.png")
    with pytest.raises(InputError, match="only PNG and JPEG"):
        buf = io.BytesIO()
        Image.new("RGB", (40, 40)).save(buf, format="GIF")
        ph.decode_upload(data_url(buf.getvalue(), "image/gif"), "anim.gif")
    with pytest.raises(InputError, match=r"5000 x 4000 pixels \(20.0 Mpx\); the limit is 16"):
        ph.decode_upload(data_url(png_bytes((5000, 4000))), "big.png")
    with pytest.raises(InputError, match="the limit is 8 MB"):
        ph.decode_upload(data_url(b"\0" * (ph.MAX_UPLOAD_BYTES + 10)), "huge.png")
    with pytest.raises(InputError, match="corrupt or truncated"):
        ph.decode_upload(data_url(png_bytes((300, 200), "RGB")[:-40]), "cut.png")
    with pytest.raises(InputError, match="could not be decoded"):
        ph.decode_upload("data:image/png;base64,@@@@", "bad.png")


def test_decode_upload_accepts_png_and_jpeg() -> None:
    buf = io.BytesIO()
    Image.new("RGB", (64, 48), (10, 20, 30)).save(buf, format="JPEG")
    photo = ph.decode_upload(data_url(buf.getvalue(), "image/jpeg"), "a.jpg")
    assert photo.size == (64, 48) and photo.mimetype == "image/jpeg"
    assert photo.principal_point == (31.5, 23.5) and photo.focal_length is None
    photo = ph.decode_upload(data_url(png_bytes((30, 20))), "g.png")
    assert photo.image.shape == (20, 30, 3) and photo.image.dtype == np.uint8


def test_analysis_recovers_the_synthetic_camera(tmp_path: Path) -> None:
    raw = synthetic_png(tmp_path / "s.png").read_bytes()
    photo = ph.decode_upload(data_url(raw), "s.png")
    an = ph.analyse(photo, synthetic_corners(), mode="estimate", sigma=0.5)
    assert an.estimated is not None and an.used is an.estimated
    assert float(an.estimated.focal_length) == pytest.approx(FOCAL, rel=1e-6)
    assert float(an.estimated.width_height_ratio) == pytest.approx(4 / 3, rel=1e-6)
    assert an.rectified is not None
    r = an.rectified.image.shape
    assert (r[1] - 1) / (r[0] - 1) == pytest.approx(4 / 3, rel=0.02)
    out = an.to_json()
    # the pose call gives the rectangle of eq. (17)'s ratio as object points, from which the
    # library now takes c too (the same value: asserted above)
    assert out["focal_length_source"] == "object_points" and out["status"] == "ok"
    assert {"distances", "model_points", "exterior_orientation", "covariance"} <= out.keys()
    # with the calibration known the rectangularity test is run
    an2 = ph.analyse(photo, synthetic_corners(), mode="calibrated", focal_length=FOCAL)
    assert an2.used is an2.calibrated and bool(an2.calibrated.rectangularity["accepted"])


def test_default_photo_analysis_and_bad_corners() -> None:
    photo = ph.default_photo()
    assert photo.size == (741, 500) and photo.focal_length == ph.MOTORCYCLE_FOCAL
    an = ph.analyse(photo, ph.DEFAULT_CORNERS)
    assert an.used is not None and an.rectified is not None
    assert any(r[0].startswith("rectangularity test") and "accepted" in r[1] for r in an.rows)
    an = ph.analyse(photo, [[0, 0], [10, 10], [20, 20], [0, 30]])  # three on one line
    assert an.used is None and "one line" in an.message
    with pytest.raises(InputError, match="four pairs"):
        ph.parse_corners("1 2; 3 4")
    assert ph.parse_principal_point("311.193, 254.877") == (311.193, 254.877)
    with pytest.raises(InputError, match="two numbers"):
        ph.parse_principal_point("311")


def test_principal_point_override(tmp_path: Path) -> None:
    raw = synthetic_png(tmp_path / "s.png").read_bytes()
    photo = ph.decode_upload(data_url(raw), "s.png")
    uv = synthetic_corners()
    same = ph.analyse(photo, uv, principal_point=photo.principal_point)
    assert float(same.used.focal_length) == pytest.approx(FOCAL, rel=1e-6)
    # a wrong principal point gives a different focal length (eq. 19 is not shift-invariant)
    off = ph.analyse(photo, uv, principal_point=(300.0, 250.0))
    assert abs(float(off.used.focal_length) - FOCAL) > 1.0


# --- the browser: uploads through the photo tool ------------------------------------------
def message(page: Any) -> str:
    return page.inner_text("#pgm-message")


@pytest.mark.browser
def test_uploads_bad_ones_refused_and_a_png_loaded_and_measured(
    lab_server: Any, page: Any, tmp_path: Path
) -> None:
    import json

    open_photo_tool(page, lab_server.url)
    name_shown = page.inner_text("#pgm-photo-name")
    bad = [
        ("notes.png", b"these are not pixels\n" * 20, "not an image"),
        ("big.png", png_bytes((5000, 4000)), "the limit is 16 Mpx"),
        ("photo.webp", image_bytes("WEBP"), "only PNG and JPEG photos"),
        # over the size limit: refused in the page before it is sent
        ("huge.jpg", b"\xff\xd8" + b"\0" * (ph.MAX_UPLOAD_BYTES + 10), "over the limit of"),
    ]
    for name, raw, refusal in bad:
        path = tmp_path / name
        path.write_bytes(raw)
        page.set_input_files("#pgm-upload", str(path))
        page.wait_for_function(
            "m => document.querySelector('#pgm-message').innerText.includes(m)", arg=refusal
        )
        text = message(page)
        assert text.startswith(f"Could not load {name}:") and "The photo shown is kept." in text
        assert len(text) <= 300 and page.inner_text("#pgm-photo-name") == name_shown
    page.screenshot(path=str(SHOTS / "photo_match_refused.png"), full_page=True)

    png = synthetic_png(tmp_path / "rectangle.png")
    page.set_input_files("#pgm-upload", str(png))
    page.wait_for_function("window.pgPhoto.photo.name === 'rectangle.png'")
    settle_photo(page)
    key = page.evaluate("window.pgPhoto.photo.key")
    assert page.evaluate("window.pgPhoto.photo.size") == list(SIZE)
    href = page.get_attribute("#pgm-image", "href")
    assert href == f"/api/photo/{key}"
    # its corners as a saved measurement of that photo: the focal length of the camera
    doc = {
        "frame": "pixel",
        "principal_point": [(SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2],
        "focal_length": None,
        "sigma": 0.5,
        "parallelograms": [{"image_points": synthetic_corners().tolist(), "shape": "rectangle"}],
        "_photo": {"key": key, "name": "rectangle.png", "size": list(SIZE)},
    }
    target = tmp_path / "rectangle.json"
    target.write_text(json.dumps(doc))
    page.set_input_files("#pgm-load", str(target))
    page.wait_for_function("window.pgPhoto.rects.length === 1")
    settle_photo(page)
    assert page.evaluate("window.pgPhoto.result.ok"), message(page)
    c = page.evaluate("window.pgPhoto.result.camera.focal_length")
    assert c == pytest.approx(FOCAL, rel=1e-6)
    # the rectified plane, once the edits settle: the 4 m x 3 m rectangle's shape
    page.wait_for_function(
        "(() => { const i = document.getElementById('pgm-rectified');"
        " return i.naturalWidth > 0 && !i.classList.contains('pgm-stale'); })()"
    )
    w, h = page.evaluate(
        "(() => { const i = document.getElementById('pgm-rectified');"
        " return [i.naturalWidth, i.naturalHeight]; })()"
    )
    assert (w - 1) / (h - 1) == pytest.approx(4 / 3, rel=0.02)
    page.screenshot(path=str(SHOTS / "photo_match_loaded.png"), full_page=True)
    assert [e for e in page.console_errors if "status of 400" not in e] == []


@pytest.mark.browser
def test_the_middlebury_example_is_the_second_photo(lab_server: Any, page: Any) -> None:
    open_photo_tool(page, lab_server.url)
    buttons = page.locator(".pgm-example")
    assert buttons.count() == 3 and "(default)" in buttons.nth(0).inner_text()
    # the third, the rendered chessboard: one rectangle gives its camera's c = 800 px
    buttons.nth(2).click()
    page.wait_for_function("window.pgPhoto.photo.key === 'chessboard'")
    settle_photo(page)
    assert page.evaluate("window.pgPhoto.result.ok"), message(page)
    c = page.evaluate("window.pgPhoto.result.camera.focal_length")
    assert c == pytest.approx(ph.SAMPLE_FOCAL, abs=1e-6)
    buttons.nth(1).click()
    page.wait_for_function("window.pgPhoto.photo.key === 'motorcycle'")
    settle_photo(page)
    assert page.evaluate("window.pgPhoto.photo.size") == [741, 500]
    assert page.evaluate("window.pgPhoto.rects.length") == 1
    assert message(page).strip()  # the shelf seen nearly face-on: the page says so
    page.screenshot(path=str(SHOTS / "photo_match_motorcycle.png"), full_page=True)
    assert page.console_errors == []


def test_default_shelf_reads_as_a_teaching_point_not_an_error() -> None:
    """The default shelf is seen nearly face-on: the estimate is refused as degenerate, the
    calibrated focal length is used, and the message is neutral information in one
    sentence naming the reason (the plane is nearly parallel to the image)."""
    photo = ph.default_photo()
    an = ph.analyse(photo, ph.DEFAULT_CORNERS, mode="estimate", sigma=1.0)
    assert an.estimate_degenerate and an.estimated is None
    assert an.used is an.calibrated and an.used is not None
    assert an.message_kind == "info"
    assert "nearly parallel to the image" in an.message
    assert not re.search(r"[a-z)]\. [A-Z]", an.message)  # one sentence
    # a real error keeps the error look
    bad = ph.analyse(photo, [[10, 10], [20, 10], [20, 10.0000001], [10, 20]], sigma=1.0)
    assert bad.message_kind == "error"


def test_chessboard_sample_gives_the_focal_length_beside_the_known_one() -> None:
    """The second embedded sample (a chessboard rendered by a camera with c = 800 px):
    through the page's own analysis its outer corners give a finite estimate within 1 %
    of 800 px, with a stated sd that makes sense (a few percent at sigma 1 px), and the
    rendered corners lie on the picture's black/white edge."""
    photo = ph.sample_photo()
    assert photo.size == (640, 480) and photo.focal_length == ph.SAMPLE_FOCAL
    corners = ph.sample_corners()
    an = ph.analyse(photo, corners, mode="estimate", sigma=1.0)
    assert an.estimated is not None and an.used is an.estimated and not an.message
    c = float(an.estimated.focal_length)
    assert c == pytest.approx(ph.SAMPLE_FOCAL, rel=0.01)  # exact corners: ~1e-9 in fact
    sd = math.sqrt(float(an.estimated.covariance["focal_length"]))
    assert 0.005 * c < sd < 0.1 * c
    assert float(an.estimated.width_height_ratio) == pytest.approx(7 / 5, rel=1e-6)
    row = next(r for r in an.rows if r[0].startswith("focal length from the rectangle"))
    assert "800.00 px" in row[1] and "800.000 px (calibrated)" in row[2]
    # the rendering is consistent with the corners: black just inside each corner (a step
    # of 4 px towards the centroid), white margin just outside
    uv = np.asarray(corners)
    centre = uv.mean(axis=0)
    grey = photo.image.mean(axis=-1)
    for p in uv:
        d = (centre - p) / np.linalg.norm(centre - p)
        inside, outside = np.rint(p + 4 * d).astype(int), np.rint(p - 4 * d).astype(int)
        assert grey[inside[1], inside[0]] < 60 and grey[outside[1], outside[0]] > 200
    assert ph.PHOTOS.get("chessboard") is photo
