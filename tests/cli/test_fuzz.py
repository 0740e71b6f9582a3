"""Fuzzing ``photogeom orient`` with malformed JSON, CSV and Parquet (issue 15, goal 1).

Every input ends with exit 0, or with exit 2 and one line on stderr: no traceback, a
message of at most 200 characters (after "photogeom orient: ") that quotes at most ~40
characters of a bad value. In-process through ``main`` (capsys) for speed, and a few
cases as subprocesses for the exit code and stderr of the real console script.
``PHOTOGEOM_FUZZ_EXAMPLES`` sets the number of examples (``make fuzz``).
"""

import csv
import datetime
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.cli import main
from photogeom.cli.orient_command import INPUT_COLUMNS, read_table

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "facade_known_focal.json"
GOOD = json.loads(EXAMPLE.read_text())
FUZZ = settings(
    max_examples=int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 40)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
PREFIX = "photogeom orient: "
LONG = "x" * 1000  # a long bad value: a message may quote ~40 characters of it, not all


def _run(argv, capsys):
    """main(argv) -> (exit code, stdout, stderr); argparse errors leave by SystemExit."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _check(code, err):
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1, err
        message = lines[0].removeprefix(PREFIX)
        assert len(message) <= 200, message
        assert LONG[:60] not in message, message


json_scalars = (
    st.none()
    | st.booleans()
    | st.floats()
    | st.integers()
    | st.sampled_from([10**400, -(10**30), 1e308, 5e-324, LONG, "", "٥", "1_0"])
    | st.text(max_size=8)
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner),
    max_leaves=25,
)
fields = st.sampled_from([*GOOD, "shape", "object_points", "second_image", "refine", LONG])


@FUZZ
@given(
    base=st.booleans(),
    changes=st.dictionaries(fields, json_values, max_size=3),
    whole=json_values,
)
def test_malformed_json_is_one_line(tmp_path, capsys, base, changes, whole):
    doc = (GOOD | changes) if base else whole
    path = tmp_path / "in.json"
    path.write_text(json.dumps(doc, allow_nan=True))
    code, out, err = _run(["orient", str(path)], capsys)
    _check(code, err)
    if code == 0:
        assert json.loads(out)["status"] == "ok"


@FUZZ
@given(text=st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_malformed_json_text_is_one_line(tmp_path, capsys, text):
    path = tmp_path / "in.json"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    code, _, err = _run(["orient", str(path)], capsys)
    _check(code, err)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"image_points": ' + "[" * 5000 + "]" * 5000 + "}", "nested too deeply"),
        ('{"image_points": [[1e400, 0], [1, 0], [1, 1], [0, 1]]}', "NaN or inf"),
        ('{"focal_length": 1' + "0" * 5000 + "}", "not valid JSON"),
        (json.dumps(GOOD | {"focal_length": 10**400}), "beyond the range of a float"),
        (json.dumps(GOOD | {"frame": LONG}), "frame"),
        (json.dumps({"image_points": [[0, 0]] * 200_000}), "bytes, the maximum"),
    ],
)
def test_hostile_json_documents(tmp_path, capsys, text, needle):
    path = tmp_path / "in.json"
    path.write_text(text)
    code, _, err = _run(["orient", str(path)], capsys)
    _check(code, err)
    assert code == 2 and needle in err, err


HEADER = [f"{a}{i}" for i in range(1, 5) for a in "uv"] + ["focal_length"]
GOOD_ROW = [-80.0, -60.0, 90.0, -50.0, 70.0, 70.0, -60.0, 50.0, 200.0]
cells = (
    st.floats().map(repr)
    | st.sampled_from(["", " ", "abc", "1e400", "9" * 5000, '"', "\n", "٥", "TRUE ", LONG])
    | st.text(max_size=6)
)


@FUZZ
@given(
    header=st.lists(st.sampled_from([*INPUT_COLUMNS, "u1", "w", "\ufeffid"]), max_size=12)
    | st.just(HEADER),
    rows=st.lists(st.lists(cells | st.sampled_from(GOOD_ROW).map(repr), max_size=11), max_size=6),
    bom=st.booleans(),
)
def test_malformed_csv_is_one_line_or_a_status_per_row(tmp_path, capsys, header, rows, bom):
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    with open(src, "w", newline="", encoding="utf-8-sig" if bom else "utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    argv = ["orient", "--batch", str(src), "--out", str(out), "--frame", "photo", "--quiet"]
    code, _, err = _run(argv, capsys)
    _check(code, err)
    if code == 0:
        status = read_table(str(out))["status"]
        assert all(s in ("ok", "invalid_input", "degenerate") for s in status)


parquet_columns = st.sampled_from(
    [
        pa.array([1.5, None, -3.0]),
        pa.array([1, 2, 3]),
        pa.array([True, False, True]),
        pa.array(["1.5", "x", ""]),
        pa.array([None, None, None]),
        pa.array([[1.0], [], None]),
        pa.array([datetime.date(2026, 1, 1)] * 3),
        pa.array([b"\x00", b"1", b""]),
        pa.array([1e308, -1e308, np.nan]),
    ]
)


@FUZZ
@given(columns=st.dictionaries(st.sampled_from([*INPUT_COLUMNS, "w"]), parquet_columns))
def test_malformed_parquet_is_one_line_or_a_status_per_row(tmp_path, capsys, columns):
    src, out = tmp_path / "in.parquet", tmp_path / "out.csv"
    pq.write_table(pa.table(columns) if columns else pa.table({"u1": pa.array([1.0])}), src)
    argv = ["orient", "--batch", str(src), "--out", str(out), "--frame", "photo", "--quiet"]
    code, _, err = _run(argv, capsys)
    _check(code, err)


SUBPROCESS = [
    ["orient", "{deep}"],
    ["orient", str(EXAMPLE), "--indent", "100000000"],
    ["orient", str(EXAMPLE), "--indent", "9" * 5000],
    ["orient", "--batch", "in.csv", "--out", "x.txt"],
    ["orient", "--batch", "in.csv", "--out", "o.csv", "--alpha", "1e400"],
    [
        "animate",
        "perspective",
        "--param",
        "view_kappa",
        "--from",
        "0",
        "--to",
        "1",
        "--frames",
        "100000000",
        "--out",
        "x.gif",
    ],
    ["render", "perspective", "--dpi", "1e400", "--out", "x.png"],
]


@pytest.mark.parametrize("argv", SUBPROCESS, ids=lambda a: " ".join(a)[:40])
def test_hostile_arguments_exit_2_without_a_traceback(tmp_path, argv):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000)
    argv = [str(deep) if a == "{deep}" else a for a in argv]
    proc = subprocess.run(
        [sys.executable, "-m", "photogeom.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not list(tmp_path.glob("x.*")) and not list(tmp_path.glob(".*.part"))
