"""The photo tool's JSON API (issue 12): solve and examples through the lab's own Flask
app (its guard included), the answers checked against the rendered scene's camera and
OpenCV; every refusal one sentence with status 400, never a 500 (Hypothesis fuzz)."""

from __future__ import annotations

import copy
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.lab.app._photo_scene import default_measurement, panel_segments, scene_truth
from photogeom.lab.app._security import BODY_LIMIT
from photogeom.parallelogram import camera_problem_from_json, orient_camera

EXAMPLES = int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 40))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
OPENCV_FLIP = np.diag([1.0, -1.0, -1.0])


def post(client: Any, doc: Any, path: str = "/api/photo/solve", **kw: Any) -> Any:
    body = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
    return client.post(path, data=body, content_type="application/json", **kw)


def row(out: dict, label: str) -> list[str]:
    """The read-out's row of a quantity."""
    (found,) = [r for r in out["readout"] if r[0] == label]
    return found


def refused(response: Any) -> str:
    assert response.status_code == 400, response.get_data()[:300]
    error = response.get_json()["error"]
    assert isinstance(error, str) and 0 < len(error) <= 400 and "\n" not in error
    assert "Traceback" not in error
    return error


def opencv_pixels(points: np.ndarray) -> np.ndarray:
    """The scene camera's images of object points by cv2.projectPoints (R_cv = D R^T)."""
    t = scene_truth()
    (u0, v0), c = t.principal_point, t.focal_length
    K = np.array([[c, 0, u0], [0, c, v0], [0, 0, 1.0]])
    R_cv = OPENCV_FLIP @ t.rotation.T
    rvec, _ = cv2.Rodrigues(R_cv)
    pix, _ = cv2.projectPoints(
        np.asarray(points, float), rvec, -R_cv @ t.projection_centre, K, None
    )
    return pix.reshape(-1, 2)


def test_the_default_measurement_solves_to_the_scene_camera(client: Any) -> None:
    out = post(client, default_measurement()).get_json()
    assert out["ok"] is True
    t = scene_truth()
    cam = out["camera"]
    sd_c = math.sqrt(cam["covariance"]["focal_length"])
    assert abs(cam["focal_length"] - t.focal_length) < 1e-6  # noise-free lines: exact
    assert 1.0 < sd_c < 200.0  # sigma 0.5 px propagated: a real, finite spread
    np.testing.assert_allclose(cam["omega_phi_kappa_deg"], t.omega_phi_kappa_deg, atol=1e-9)
    np.testing.assert_allclose(
        cam["projection_centre"], out["truth"]["projection_centre"], atol=1e-9
    )
    doc = {k: v for k, v in default_measurement().items() if k != "_photo"}
    block = orient_camera(**camera_problem_from_json(doc)).to_json()["camera"]
    assert cam.keys() == block.keys()
    for key in ("focal_length", "principal_point", "rotation_matrix", "projection_centre"):
        np.testing.assert_allclose(cam[key], block[key], rtol=1e-12)
    assert "±" in row(out, "Focal length")[1]
    assert "p = " in row(out, "Global test")[1]
    # the principal point, estimated from the three axes, exact on noise-free lines
    np.testing.assert_allclose(cam["principal_point"], t.principal_point, atol=1e-6)
    assert "estimated" in row(out, "Principal point")[2]
    assert out["solve_ms"] > 0


def test_vanishing_points_and_horizon_match_opencv(client: Any) -> None:
    """The vanishing points of X and Y are cv2.projectPoints of points far along each
    axis; the horizon passes through both."""
    out = post(client, default_measurement()).get_json()
    X0 = scene_truth().projection_centre
    far = X0 + np.array([[1e9, 0, 0], [0, 1e9, 0]])
    expected = opencv_pixels(far)
    by_axis = {e["axis"]: e for e in out["vanishing_points"]}
    for k, axis in enumerate("xy"):
        np.testing.assert_allclose(by_axis[axis]["uv"], expected[k], atol=1e-3)  # 1e-3 px
        assert 0 < by_axis[axis]["sigma_px"] < 1e3 and by_axis[axis]["inside"] is False
    (a, b) = np.array(out["horizon"])
    for p in expected:
        cross = (b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0]
        assert abs(cross) / np.linalg.norm(b - a) < 1e-3  # distance from the horizon, px


def test_a_bad_line_stands_out_in_the_residuals(client: Any) -> None:
    doc = default_measurement()
    seg = doc["parallelograms"][0]["lines"]["direction_1"][2]
    seg[3] += 6.0  # one endpoint of the tile edge 6 px off
    out = post(client, doc).get_json()
    res = out["residuals"]["parallelograms"][0]
    assert res["direction_1"][2] == max(res["direction_1"] + res["direction_2"])
    assert res["direction_1"][2] > 1.0
    assert "rejected" in row(out, "Global test")[1]


def test_not_enough_lines_is_progress_not_an_error(client: Any) -> None:
    doc = default_measurement()
    lines = doc["parallelograms"][0]["lines"]
    lines["direction_2"] = lines["direction_2"][:1]
    response = post(client, doc)
    assert response.status_code == 200
    out = response.get_json()
    assert out["ok"] is False and "1 of direction 2" in out["message"]
    # the paving's direction 1 has three segments: its vanishing point is already there
    (vp,) = [e for e in out["vanishing_points"] if e["parallelogram"] == 0]
    expected = opencv_pixels(scene_truth().projection_centre + np.array([[1e9, 0, 0]]))[0]
    np.testing.assert_allclose(vp["uv"], expected, atol=1e-3)
    assert vp["axis"] == "x" and {e["axis"] for e in out["vanishing_points"]} == {"x", "z"}


def test_one_line_of_an_axis_is_progress_too(client: Any) -> None:
    doc = default_measurement()
    doc["axis_lines"]["z"] = doc["axis_lines"]["z"][:1]
    out = post(client, doc).get_json()
    assert out["ok"] is False and "second line along the Z axis" in out["message"]
    doc["principal_point"] = list(scene_truth().principal_point)  # two axes suffice then
    out = post(client, doc).get_json()
    assert out["ok"] is True and out["residuals"]["axis_lines"]["z"] == [None]
    assert any("Z axis" in w for w in out["warnings"])


def test_a_second_rectangle_in_a_perpendicular_plane_gives_the_principal_point(
    client: Any,
) -> None:
    """The paving alone (one plane) with "estimate" is refused as progress; the wall
    panel as a second rectangle in the plane XZ shows the principal point."""
    doc = default_measurement()
    del doc["axis_lines"]
    one = post(client, doc).get_json()
    assert one["ok"] is False and "three axes" in one["message"]
    panel = panel_segments()
    doc["parallelograms"].append(
        {
            "lines": {"direction_1": panel["direction_1"], "direction_2": panel["direction_3"]},
            "shape": "rectangle",
            "plane": "xz",
        }
    )
    two = post(client, doc).get_json()
    assert two["ok"] is True
    t = scene_truth()
    np.testing.assert_allclose(two["camera"]["principal_point"], t.principal_point, atol=1e-6)
    assert "truth 449.5, 299.5" in row(two, "Principal point")[2]
    sd = np.sqrt(np.diag(two["camera"]["covariance"]["principal_point"]))
    assert (sd > 0.1).all() and (sd < 300).all()  # px: stated, finite
    assert two["camera"]["focal_length"] == pytest.approx(t.focal_length, abs=1e-6)
    # with the principal point given there is nothing to show for it
    doc["principal_point"] = list(t.principal_point)
    given = post(client, doc).get_json()
    assert given["ok"] and not [r for r in given["readout"] if r[0] == "Principal point"]


def test_axis_lines_alone(client: Any) -> None:
    """fSpy's three-point mode: lines along X, Y and Z, no rectangle."""
    doc = json.loads(Path("examples/camera_axes.json").read_text())
    doc["_photo"] = {"key": "scene"}
    out = post(client, doc).get_json()
    assert out["ok"] is True and out["camera"]["focal_length"] == pytest.approx(1000.0)
    assert sorted(e["axis"] for e in out["vanishing_points"]) == ["x", "y", "z"]
    assert [len(v) for v in out["residuals"]["axis_lines"].values()] == [6, 4, 3]
    assert out["horizon"] is not None and out["overlay"]["grid"]


def test_an_incomplete_second_rectangle_is_left_out(client: Any) -> None:
    doc = default_measurement()
    doc["parallelograms"].append({"lines": {"direction_1": [[10, 10, 200, 30]]}})
    out = post(client, doc).get_json()
    assert out["ok"] is True and out["residuals"]["parallelograms"][1] is None
    assert any("rectangle 2" in w for w in out["warnings"])


def test_the_examples(client: Any) -> None:
    examples = client.get("/api/photo/examples").get_json()
    assert [e["key"] for e in examples] == ["scene", "motorcycle", "chessboard"]
    assert examples[0]["truth"]["focal_length"] == 1000.0
    for e in examples:
        assert client.get(f"/api/photo/{e['key']}").status_code == 200
        # each measurement names the photo it is paired with (no store lookup builds them)
        assert e["measurement"]["_photo"]["key"] == e["key"]
        assert e["measurement"]["_photo"]["size"] == e["size"]
        out = post(client, e["measurement"]).get_json()
        assert out["ok"] is True, out
    motorcycle = post(client, examples[1]["measurement"]).get_json()
    assert motorcycle["camera"]["focal_length"] == pytest.approx(994.978)


def test_the_chessboard_example_gives_the_camera_that_rendered_it(client: Any) -> None:
    """One rectangle of exact corners: c by eq. (19) and the pose are the rendering camera
    (its truth, shown beside the estimate); the truth itself checked by OpenCV, whose
    projection of the board's corners through it gives the example's corners."""
    import cv2

    from photogeom.core.rotation import matrix_from_opk

    board = [e for e in client.get("/api/photo/examples").get_json() if e["key"] == "chessboard"]
    truth, doc = board[0]["truth"], board[0]["measurement"]
    out = post(client, doc).get_json()
    assert out["ok"] is True, out
    cam = out["camera"]
    assert cam["focal_length"] == pytest.approx(truth["focal_length"], abs=1e-6)
    assert cam["omega_phi_kappa_deg"] == pytest.approx(truth["omega_phi_kappa_deg"], abs=1e-8)
    assert cam["projection_centre"] == pytest.approx(truth["projection_centre"], abs=1e-9)
    R = matrix_from_opk(np.radians(truth["omega_phi_kappa_deg"]))
    X0 = np.array(truth["projection_centre"])
    D = np.diag([1.0, -1.0, -1.0])  # photo frame (y up, looking down -z) -> OpenCV's
    rvec, _ = cv2.Rodrigues(D @ R.T)
    c, (u0, v0) = truth["focal_length"], truth["principal_point"]
    K = np.array([[c, 0.0, u0], [0.0, c, v0], [0.0, 0.0, 1.0]])
    side = doc["parallelograms"][0]["known_distance"]["value"]
    corners = np.array([[0, 0, 0], [side, 0, 0], [side, 0.25, 0], [0, 0.25, 0]], float)
    uv, _ = cv2.projectPoints(corners, rvec, -D @ R.T @ X0, K, None)
    assert uv[:, 0] == pytest.approx(np.array(doc["parallelograms"][0]["image_points"]), abs=1e-9)


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d.pop("_photo"), "_photo"),
        (lambda d: d["_photo"].update(key="nope"), "not held by the lab"),
        (lambda d: d.update(colour=1), "unknown field 'colour'"),
        (lambda d: d.update(sigma=-1), "sigma"),
        (lambda d: d.update(principal_point="middle"), "principal_point"),
        (lambda d: d["parallelograms"][0]["lines"]["direction_1"][0].append(3), "direction_1"),
        (lambda d: d["parallelograms"][0].update(shape="circle"), "shape"),
        (lambda d: d.update(parallelograms={"a": 1}), "parallelograms"),
    ],
)
def test_bad_measurements_are_refused_in_one_sentence(client: Any, change: Any, words: str) -> None:
    doc = default_measurement()
    change(doc)
    assert words in refused(post(client, doc))


def test_bad_bodies_are_refused(client: Any) -> None:
    assert "not JSON" in refused(post(client, b"{"))
    assert "no body" in refused(post(client, b""))
    assert "JSON object" in refused(post(client, [1, 2]))
    assert "not JSON" in refused(post(client, b"[" * 5000))
    big = post(client, b" " * (BODY_LIMIT + 1))
    assert big.status_code == 413 and "limit" in big.get_json()["error"]
    cross = post(client, default_measurement(), headers={"Sec-Fetch-Site": "cross-site"})
    assert cross.status_code == 403
    evil = post(client, default_measurement(), headers={"Host": "evil.example"})
    assert evil.status_code == 403
    assert client.put("/api/photo/solve").status_code == 405


numbers = (
    st.floats(allow_nan=False, allow_infinity=False)
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.sampled_from([0, -0.0, 1e308, -1e308, 5e-324, 1e6, 449.5])
)
json_values = st.recursive(
    st.none() | st.booleans() | numbers | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=20,
)
segments = st.lists(numbers, min_size=4, max_size=4) | json_values
fields = st.sampled_from(
    [
        "principal_point",
        "focal_length",
        "sigma",
        "alpha",
        "refine",
        "frame",
        "parallelograms",
        "axis_lines",
        "_photo",
    ]
)
item_fields = st.sampled_from(
    ["shape", "known_distance", "image_points", "sides", "plane", "object_points", "lines"]
)


@st.composite
def measurements(draw: st.DrawFn) -> Any:
    """The default measurement with up to four hostile changes: any field replaced by any
    JSON value, a segment of a direction or an axis replaced, an axis cut to one or no
    line, a parallelogram's field replaced, a further parallelogram of any JSON."""
    doc = default_measurement()
    item, axes = doc["parallelograms"][0], doc["axis_lines"]
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.integers(0, 5))
        if kind == 0:
            doc[draw(fields)] = draw(json_values)
        elif kind == 1 and isinstance(item.get("lines"), dict):
            segs = item["lines"].get(draw(st.sampled_from(["direction_1", "direction_2"])))
            if isinstance(segs, list) and segs:
                segs[draw(st.integers(0, len(segs) - 1))] = draw(segments)
        elif kind == 2:
            segs = axes[draw(st.sampled_from(["x", "z"]))]
            if segs:
                segs[draw(st.integers(0, len(segs) - 1))] = draw(segments)
        elif kind == 3:
            axis = draw(st.sampled_from(["x", "y", "z"]))
            axes[axis] = axes.get(axis, [])[: draw(st.integers(0, 1))]
        elif kind == 4:
            item[draw(item_fields)] = draw(json_values)
        elif isinstance(doc.get("parallelograms"), list):
            doc["parallelograms"].append(draw(json_values))
    return doc


@FUZZ
@given(doc=measurements())
def test_fuzzed_measurements_never_fail_the_server(client: Any, doc: Any) -> None:
    response = post(client, copy.deepcopy(doc))
    assert response.status_code in (200, 400), response.get_data()[:300]
    out = response.get_json()
    if response.status_code == 400:
        refused(response)
    else:
        assert isinstance(out["ok"], bool) and out["solve_ms"] >= 0
        if not out["ok"]:
            assert out["message"] and "\n" not in out["message"]


@settings(FUZZ, max_examples=max(10, EXAMPLES // 4))
@given(
    doc=measurements(),
    fmt=st.sampled_from(["opencv", "orient", "rectified", "colmap", "blender", "maya"]),
)
def test_fuzzed_exports_never_fail_the_server(client: Any, doc: Any, fmt: str) -> None:
    response = post(client, copy.deepcopy(doc), f"/api/photo/export/{fmt}")
    assert response.status_code in (200, 400), response.get_data()[:300]
    if response.status_code == 400:
        refused(response)
    else:
        assert response.get_data() and "attachment" in response.headers["Content-Disposition"]


@settings(FUZZ, max_examples=max(10, EXAMPLES // 4))
@given(
    body=st.binary(max_size=2000)
    | st.sampled_from([b"\x89PNG\r\n\x1a\n" + b"\0" * 64, b"\xff\xd8\xff" + b"\0" * 64]),
    name=st.text(max_size=60),
)
def test_fuzzed_uploads_never_fail_the_server(client: Any, body: bytes, name: str) -> None:
    from urllib.parse import quote

    response = client.post(f"/api/photo/upload?name={quote(name)}", data=body)
    assert response.status_code == 400, response.get_data()[:300]  # none of these is a photo
    refused(response)


class _ResetStream(io.RawIOBase):
    """A request body whose connection is reset on the first read."""

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        raise ConnectionResetError("connection reset by peer")


@pytest.mark.parametrize("path", ["/api/photo/upload?name=a.png", "/api/photo/solve"])
@pytest.mark.parametrize("stream", ["short", "reset"])
def test_a_body_cut_off_is_named_not_called_unreadable(client: Any, path: str, stream: str) -> None:
    body = io.BytesIO(b"\x89PNG\r\n\x1a\n" * 10) if stream == "short" else _ResetStream()
    environ = {"CONTENT_LENGTH": "5000", "CONTENT_TYPE": "image/png", "wsgi.input": body}
    answer = client.post(path, environ_overrides=environ)
    got = 80 if stream == "short" else 0
    assert answer.status_code == 400
    assert answer.get_json() == {
        "error": f"the request's body ended after {got} of its 5,000 bytes "
        "(the upload was cut off): send it again"
    }
