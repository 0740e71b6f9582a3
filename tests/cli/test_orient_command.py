"""``photogeom orient``: JSON in/out, exit code 2 with one stderr line, batch tables."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from pg_cases import random_cases
from photogeom.cli import main
from photogeom.cli.orient_command import OUTPUT_COLUMNS, read_table, solve_table
from photogeom.core.camera import photo_to_pixel

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "facade_known_focal.json"
PP = (640.0, 480.0)
SCRIPT = "import sys; from photogeom.cli import main; sys.exit(main())"


def _bad(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert message in err, err


def test_console_script_prints_json():
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, "orient", str(EXAMPLE)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["distances"][0] == 1.0


def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    good = json.loads(EXAMPLE.read_text())
    cases = {
        "not json": ("{", "not valid JSON"),
        "list": ("[1]", "expected a JSON object"),
        "field": (json.dumps(good | {"colour": 1}), "unknown field 'colour'"),
        "focal": (json.dumps(good | {"focal_length": -1}), "focal_length"),
        "line": (
            json.dumps(good | {"image_points": [[0, 0], [1, 0], [2, 0], [0, 1]]}),
            "one line",
        ),
        "behind": (
            json.dumps(good | {"image_points": [[0, 0], [400, 0], [100, 100], [0, 400]]}),
            "behind the camera",
        ),
        "datum": (
            json.dumps(good | {"object_points": [[0, 0, 0], [8, 0, 0], [None] * 3, [None] * 3]}),
            "at least 7",
        ),
        "nan": ('{"image_points": [[NaN, 1], [2, 3], [4, 5], [6, 7]]}', "image_points"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(text)
        _bad(["orient", str(path)], capsys, message)
    _bad(["orient", str(tmp_path / "missing.json")], capsys, "No such file")
    (tmp_path / "binary.json").write_bytes(b"\xff\xfe\x00")
    _bad(["orient", str(tmp_path / "binary.json")], capsys, "not a UTF-8 text file")
    _bad(["orient"], capsys, "give INPUT.json")


def _write_csv(path, rows, header):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


@pytest.mark.parametrize("ext", ["csv", "parquet"])
def test_batch_round_trip(tmp_path, ext, capsys):
    case = random_cases(np.random.default_rng(31), 30, rectangle=True)
    uv = photo_to_pixel(case.photo_points, PP).reshape(30, 8)
    header = ["id"] + [f"{a}{i}" for i in range(1, 5) for a in "uv"]
    header += ["u0", "v0", "focal_length", "sigma"]
    header += [f"{a}{i}" for i in range(1, 5) for a in "XYZ"]
    rows = []
    for n in range(30):
        f = "" if n % 3 == 0 else str(float(case.focal_length[n]))  # every third: estimated
        obj = [str(v) for v in case.object_points[n].ravel().tolist()]
        obj[9:] = ["", "", ""]  # P4 unknown
        rows.append([f"p{n}", *map(str, uv[n].tolist()), *map(repr, PP), f, "0.5", *obj])
    src = tmp_path / "in.csv"
    rows[5][1] = ""  # an empty corner -> that row's status
    rows[6][2] = "abc"  # not a number -> that row's status (issue 15: not the whole batch)
    rows[7][1:9] = ["0", "0", "1", "0", "2", "0", "0", "1"]  # collinear
    _write_csv(src, rows, header)
    out = tmp_path / f"out.{ext}"
    argv = ["orient", "--batch", str(src), "--out", str(out), "--shape", "rectangle", "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    table = read_table(str(out)) if ext == "csv" else pq.read_table(out).to_pydict()
    assert list(table) == OUTPUT_COLUMNS
    status = table["status"]
    assert status[5] == "invalid_input" and status[7] == "degenerate"
    assert "one line" in table["message"][7]
    assert status[6] == "invalid_input"
    assert table["message"][6] == "column v1, line 8: not a number: 'abc'"
    good = [n for n in range(30) if n not in (5, 6, 7)]
    assert all(status[n] == "ok" for n in good)
    f = np.array([float(table["focal_length"][n]) for n in good])
    np.testing.assert_allclose(f, case.focal_length[good], rtol=1e-9)
    X0 = np.array([[float(table[k][n]) for k in ("X0", "Y0", "Z0")] for n in good])
    np.testing.assert_allclose(X0, case.projection_centre[good], atol=1e-7)  # m
    assert table["id"][0] == "p0"


def test_solve_table_checks_columns():
    from photogeom.errors import InputError

    with pytest.raises(InputError, match="missing column u1"):
        solve_table({"v1": [1.0]})
    cols = {f"{a}{i}": [0.0] for i in range(1, 5) for a in "uv"}
    with pytest.raises(InputError, match="unknown column 'w'"):
        solve_table(cols | {"w": [1]})
    with pytest.raises(InputError, match="u0 and v0"):
        solve_table(cols)


def test_help_lists_the_columns(capsys):
    with pytest.raises(SystemExit):
        main(["orient", "--help"])
    text = capsys.readouterr().out
    assert "focal_length" in text and "rect_p_value" in text and "status" in text


def test_progress_bar_on_request(capsys):
    case = random_cases(np.random.default_rng(32), 12, rectangle=True)
    cols = {
        f"{a}{i}": case.photo_points[:, i - 1, k].tolist()
        for i in range(1, 5)
        for k, a in enumerate("uv")
    }
    cols["focal_length"] = case.focal_length.tolist()
    out = solve_table(cols, frame="photo", shape="rectangle", refine=False, progress=True)
    assert "photogeom orient" in capsys.readouterr().err
    assert out["status"] == ["ok"] * 12
    assert "X0" not in out  # no object coordinates, no exterior orientation columns


def test_shape_option_has_one_spelling_of_the_ratio(tmp_path, capsys):
    case = random_cases(np.random.default_rng(33), 6, rectangle=True)
    header = [*(f"{a}{i}" for i in range(1, 5) for a in "uv"), "focal_length"]
    rows = np.concatenate([case.photo_points.reshape(6, 8), case.focal_length[:, None]], 1)
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    _write_csv(src, rows.tolist(), header)
    base = ["orient", "--batch", str(src), "--out", str(out), "--frame", "photo", "--quiet"]
    ratio = case.width_height_ratio[0]
    assert main([*base, "--shape", f"width_height_ratio={ratio}"]) == 0
    assert read_table(str(out))["status"][0] == "ok"
    _bad([*base, "--shape", "ratio=1.5"], capsys, "valid choices are parallelogram, rectangle")
    _bad([*base, "--shape", "width_height_ratio=-1"], capsys, "expected a positive number")


def test_parquet_without_pyarrow_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    src = tmp_path / "in.csv"
    _write_csv(src, [[0.0] * 8], [f"{a}{i}" for i in range(1, 5) for a in "uv"])
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    message = "reading/writing Parquet needs pyarrow: pip install 'photogeom[parquet]'"
    _bad(["orient", "--batch", str(tmp_path / "in.parquet"), "--out", "x.csv"], capsys, message)
    out = str(tmp_path / "out.parquet")
    _bad(["orient", "--batch", str(src), "--out", out, "--frame", "photo"], capsys, message)


def test_parquet_decimal_columns_are_numbers(tmp_path):
    from decimal import Decimal

    import pyarrow as pa

    case = random_cases(np.random.default_rng(34), 4, rectangle=True)
    cols = {
        f"{a}{i}": case.photo_points[:, i - 1, k].tolist()
        for i in range(1, 5)
        for k, a in enumerate("uv")
    }
    cols["focal_length"] = [Decimal(f"{f:.6f}") for f in case.focal_length]
    src = tmp_path / "in.parquet"
    pq.write_table(pa.table(cols), src)  # focal_length: decimal128
    assert pa.types.is_decimal(pq.read_schema(src).field("focal_length").type)
    out = solve_table(read_table(str(src)), frame="photo", shape="rectangle", progress=False)
    assert out["status"] == ["ok"] * 4
    assert out["focal_length"] == [float(f) for f in cols["focal_length"]]  # as given


def test_a_file_of_several_parallelograms_is_solved_as_one_camera(capsys):
    """``parallelograms`` at the top level: orient_camera, the same numbers as the API."""
    from photogeom.parallelogram import camera_problem_from_json, orient_camera

    path = EXAMPLE.parent / "camera_two_rectangles.json"
    assert main(["orient", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = orient_camera(**camera_problem_from_json(json.loads(path.read_text())))
    assert out == json.loads(json.dumps(expected.to_json()))
    assert out["camera"]["focal_length"] == pytest.approx(1500.0, rel=1e-9)
    assert len(out["parallelograms"]) == 2


def test_a_bad_item_of_parallelograms_is_one_line(tmp_path, capsys):
    data = json.loads((EXAMPLE.parent / "camera_two_rectangles.json").read_text())
    data["parallelograms"][1]["shape"] = "circle"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    _bad(["orient", str(path)], capsys, "shape")
