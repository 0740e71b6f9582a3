"""The photo mode (/photo) in headless Chromium: the default photo, dragging a corner,
loading a PNG, and refusing a non-image and an oversized photo while the page keeps
working. The upload checks and the analysis are also tested directly (no browser).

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

from lab_support import SHOTS
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.lab.app import photo as ph

GRAPH = "#pgp-graph .main-svg"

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


# --- the browser ----------------------------------------------------------------------------
def open_photo(page: Any, base: str) -> None:
    page.goto(base + "/photo")
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_selector("#pgp-table")
    # the corner graph stands below the segment section: in view, so the mouse reaches it
    page.locator("#pgp-graph").scroll_into_view_if_needed()


def table_text(page: Any) -> str:
    return page.inner_text("#pgp-table")


def corners_value(page: Any) -> str:
    return page.input_value("#pgp-corners")


def wait_changed(page: Any, selector: str, before: str, prop: str = "innerText") -> None:
    page.wait_for_function(
        "([sel, old, prop]) => { const e = document.querySelector(sel);"
        " return e && e[prop] !== old; }",
        arg=[selector, before, prop],
        timeout=20_000,
    )


def drag(page: Any, index: int, dx: float, dy: float) -> None:
    """Drag corner circle ``index`` by (dx, dy) screen pixels in small steps."""
    box = page.locator("#pgp-graph .shapelayer path").nth(index).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 11):
        page.mouse.move(x + dx * k / 10, y + dy * k / 10)
    page.mouse.up()


def upload(page: Any, path: Path) -> None:
    page.set_input_files("#pgp-upload input[type=file]", str(path))


def type_corners(page: Any, text: str) -> None:
    before = table_text(page)
    page.fill("#pgp-corners", text)
    page.press("#pgp-corners", "Enter")
    wait_changed(page, "#pgp-table", before)


@pytest.mark.browser
def test_default_photo_drag_and_export(lab_server: Any, page: Any) -> None:
    import json

    open_photo(page, lab_server.url)
    text = table_text(page)
    assert "focal length from the rectangle (eq. 19)" in text
    assert "994.978 px (calibrated)" in text and "accepted" in text
    src = page.get_attribute("#pgp-rectified", "src")
    assert src and src.startswith("data:image/png;base64,")
    assert page.locator("#pgp-graph .shapelayer path").count() == 4
    page.screenshot(path=str(SHOTS / "photo_default.png"), full_page=True)

    # dragging P3 right and down moves only P3 and updates the read-out
    before_table, before = table_text(page), corners_value(page)
    drag(page, 2, 40.0, 50.0)
    wait_changed(page, "#pgp-table", before_table)
    after = corners_value(page)
    p3_before = [float(v) for v in before.split(";")[2].split()]
    p3_after = [float(v) for v in after.split(";")[2].split()]
    assert p3_after[0] > p3_before[0] + 5 and p3_after[1] > p3_before[1] + 5
    assert [c.split() for c in after.split(";")[:2]] == [c.split() for c in before.split(";")[:2]]
    assert table_text(page) != before_table
    page.screenshot(path=str(SHOTS / "photo_dragged.png"), full_page=True)

    # export: the output JSON (OrientationResult.to_json) of the solution shown, and the
    # rectified PNG
    with page.expect_download() as info:
        page.click("#pgp-save-json")
    assert info.value.suggested_filename == "photogeom-photo.json"
    out = json.loads(Path(info.value.path()).read_text())
    for key in (
        "distances",
        "model_points",
        "width_height_ratio",
        "angle_deg",
        "focal_length",
        "focal_length_source",
        "rectangularity",
        "exterior_orientation",
        "covariance",
        "warnings",
    ):
        assert key in out, key
    corners = [[float(v) for v in c.split()] for c in after.split(";")]
    np.testing.assert_allclose(out["image_points"], corners, atol=0.05)  # px, as displayed
    expected = ph.analyse(ph.default_photo(), out["image_points"])
    assert out["focal_length"] == pytest.approx(float(expected.used.focal_length), rel=1e-9)
    with page.expect_download() as info:
        page.click("#pgp-save-png")
    raw = Path(info.value.path()).read_bytes()
    assert raw.startswith(b"\x89PNG")
    assert expected.rectified is not None
    assert Image.open(io.BytesIO(raw)).size == expected.rectified.image.shape[1::-1]
    assert page.console_errors == []


@pytest.mark.browser
def test_uploads_bad_ones_refused_and_a_png_loaded(
    lab_server: Any, page: Any, tmp_path: Path
) -> None:
    open_photo(page, lab_server.url)
    bad = [
        ("notes.png", b"these are not pixels\n" * 20, "not an image"),
        ("big.png", png_bytes((5000, 4000)), "the limit is 16 Mpx"),
        # other types reach the server (no accept filter drops them without a word)
        ("notes.txt", b"plain text\n", "not an image"),
        ("drawing.svg", b"<svg xmlns='http://www.w3.org/2000/svg'/>", "not an image"),
        ("photo.webp", image_bytes("WEBP"), "only PNG and JPEG photos"),
        # over the size limit: refused in the page before it is sent
        ("huge.jpg", b"\xff\xd8" + b"\0" * (ph.MAX_UPLOAD_BYTES + 10), "over the limit of 8 MB"),
    ]
    for k, (name, raw, message) in enumerate(bad):
        path = tmp_path / name
        path.write_bytes(raw)
        upload(page, path)
        page.wait_for_function(
            "msg => document.querySelector('#pgp-message').innerText.includes(msg)",
            arg=message,
            timeout=20_000,
        )
        text = page.inner_text("#pgp-message")
        assert text.startswith(f"Could not load {name}:") and "The photo shown is kept." in text
        refusal = text.split(" The photo shown is kept.")[0]  # (a teaching point may follow)
        assert len(refusal) <= 200 and page.is_visible("#pgp-message")
        assert page.inner_text("#pgp-photo-name") == "Middlebury motorcycle (scikit-image)"
        page.screenshot(path=str(SHOTS / f"photo_refused_{name}.png"), full_page=True)
        # the page still works: typed corners update the read-out
        type_corners(page, f"344 93; 701 {110 + k}; 701 170; 344 158")
        assert page.input_value("#pgp-corners").startswith(f"344.0 93.0; 701.0 {110 + k}.0")
        assert "Could not load" not in page.inner_text("#pgp-message")

    png = synthetic_png(tmp_path / "rectangle.png")
    upload(page, png)
    page.wait_for_function(
        "document.querySelector('#pgp-photo-name').innerText === 'rectangle.png'",
        timeout=20_000,
    )
    assert page.input_value("#pgp-focal") == ""
    assert page.input_value("#pgp-pp") == "399.5 299.5"  # the centre of the 800 x 600 photo
    type_corners(page, "; ".join(f"{u:.3f} {v:.3f}" for u, v in synthetic_corners()))
    table = table_text(page)
    match = re.search(r"focal length from the rectangle \(eq. 19\)\s+([\d,.]+) px", table)
    assert match, table
    assert float(match.group(1).replace(",", "")) == pytest.approx(FOCAL, abs=0.5)  # px
    image = page.get_attribute("#pgp-graph image", "href")
    assert image and image.startswith("/api/photo/")
    page.screenshot(path=str(SHOTS / "photo_loaded.png"), full_page=True)
    assert page.console_errors == []


@pytest.mark.browser
def test_clicking_moves_the_nearest_corner(lab_server: Any, page: Any) -> None:
    open_photo(page, lab_server.url)
    before_table, before = table_text(page), corners_value(page)
    # a click 30 screen px left of P4 (and clear of its circle) moves P4 there
    box = page.locator("#pgp-graph .shapelayer path").nth(3).bounding_box()
    page.mouse.click(box["x"] - 30, box["y"] + box["height"] / 2)
    wait_changed(page, "#pgp-table", before_table)
    after = corners_value(page)
    p4_before = [float(v) for v in before.split(";")[3].split()]
    p4_after = [float(v) for v in after.split(";")[3].split()]
    assert p4_after[0] < p4_before[0] - 5  # moved left
    assert abs(p4_after[1] - p4_before[1]) < 5  # on the same row, within the click grid
    assert after.split(";")[:3] == before.split(";")[:3]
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
    from photogeom.lab.app.photo import INFO_STYLE, page

    bar = [c for c in _walk(page()) if getattr(c, "id", None) == "pgp-message"]
    assert bar and bar[0].style == INFO_STYLE
    # a real error keeps the error look
    bad = ph.analyse(photo, [[10, 10], [20, 10], [20, 10.0000001], [10, 20]], sigma=1.0)
    assert bad.message_kind == "error"


def _walk(node: object) -> list[object]:
    out = [node]
    children = getattr(node, "children", None)
    if isinstance(children, (list, tuple)):
        for c in children:
            out.extend(_walk(c))
    elif children is not None and not isinstance(children, str):
        out.extend(_walk(children))
    return out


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


@pytest.mark.browser
def test_chessboard_sample_button(lab_server: Any, page: Any) -> None:
    open_photo(page, lab_server.url)
    before = table_text(page)
    page.click("#pgp-sample")
    wait_changed(page, "#pgp-table", before)
    text = table_text(page)
    assert "800.00 px ±" in text and "800.000 px (calibrated)" in text
    assert page.input_value("#pgp-focal") == "800"
    assert page.inner_text("#pgp-message").strip() == ""
    page.screenshot(path=str(SHOTS / "photo_chessboard.png"), full_page=True)
