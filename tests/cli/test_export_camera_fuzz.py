"""Fuzzing ``photogeom export-camera`` with malformed result JSON and photo files.

Every input ends with exit 0 (the files written) or exit 2 and one line on stderr (after
any warning lines): no traceback, a message of at most 200 characters that quotes at most
~40 characters of a bad value. ``PHOTOGEOM_FUZZ_EXAMPLES`` sets the number of examples.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from export.export_cases import SHOTS, camera_block_result, orient_result
from photogeom.cli import main

FUZZ = settings(
    max_examples=int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 40)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
PREFIX = "photogeom export-camera: "
LONG = "x" * 1000
GOOD = {
    "single": orient_result(SHOTS["landscape"]),
    "camera": camera_block_result(SHOTS["landscape"]),
}

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.sampled_from([10**400, -(10**400), 1e308, -1e308, 1e-320])
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["", "ok", "pixel", "photo", LONG, "1e400", "nan"]),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


def _paths(result):
    """(key path, value) of every node of the result, to pick one to replace."""
    out = []

    def walk(node, path):
        out.append(path)
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, (*path, i))

    walk(result, ())
    return out


def _replaced(result, path, value):
    if not path:
        return value
    copy = json.loads(json.dumps(result))
    node = copy
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return copy


def _check(code, err):
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        lines = [line for line in err.splitlines() if ": warning: " not in line]
        assert len(lines) == 1, err
        message = lines[0].removeprefix(PREFIX)
        assert len(message) <= 200, message
        assert LONG[:60] not in message, message


def _export(capsys, result_text, fmt, extra=()):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "result.json"
        path.write_text(result_text)
        out = Path(tmp) / {"blender": "c.py", "colmap": "m", "opencv": "c.yml"}[fmt]
        argv = ["export-camera", str(path), "--format", fmt, "--out", str(out), *extra]
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        _, err = capsys.readouterr()
        _check(code, err)
        if code == 0:
            assert out.exists()


@FUZZ
@given(
    data=st.data(),
    kind=st.sampled_from(sorted(GOOD)),
    fmt=st.sampled_from(["blender", "colmap", "opencv"]),
)
def test_a_result_with_one_value_replaced_is_written_or_refused_in_one_line(
    capsys, data, kind, fmt
):
    good = GOOD[kind]
    path = data.draw(st.sampled_from(_paths(good)))
    result = _replaced(good, path, data.draw(json_values))
    extra = ["--image-size", "1280", "960"]
    if kind == "single":
        extra += ["--principal-point", "652.25", "471.5"]
    if kind == "single" and isinstance(result, dict) and isinstance(result.get("camera"), dict):
        del result["camera"]  # a result of the old style: the principal point given
    _export(capsys, json.dumps(result, allow_nan=True), fmt, extra)


@FUZZ
@given(text=st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_any_text_as_the_result_is_refused_in_one_line(capsys, text):
    _export(capsys, text, "opencv", ["--image-size", "64", "48", "--principal-point", "1", "1"])


@FUZZ
@given(
    head=st.sampled_from([b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"GIF8", b""]),
    body=st.binary(max_size=300),
)
def test_any_photo_bytes_are_read_or_refused_in_one_line(capsys, head, body):
    with tempfile.TemporaryDirectory() as tmp:
        photo = Path(tmp) / "photo.jpg"
        photo.write_bytes(head + body)
        result = Path(tmp) / "result.json"
        result.write_text(json.dumps(GOOD["camera"]))
        try:
            code = main(
                [
                    "export-camera",
                    str(result),
                    "--format",
                    "blender",
                    "--image",
                    str(photo),
                    "--out",
                    str(Path(tmp) / "c.py"),
                ]
            )
        except SystemExit as exc:
            code = exc.code
        _, err = capsys.readouterr()
        _check(code, err)
