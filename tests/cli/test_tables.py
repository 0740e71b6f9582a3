"""``photogeom orient --batch`` tables (issue 15, defect 6): nothing lost, nothing partial.

The output is written to a temporary file and renamed; an interrupted run (SIGINT, SIGTERM,
an error while writing) leaves the old output byte-identical and no temporary file. A bad
row costs only that row; a BOM header is read; a duplicate column and a bool Parquet column
are refused in one line; the output type is checked before the work.
"""

import csv
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pg_cases import random_cases
from photogeom.cli import _tables, main
from photogeom.cli.orient_command import read_table

HEADER = [*(f"{a}{i}" for i in range(1, 5) for a in "uv"), "focal_length"]
PHOTO = ["--frame", "photo", "--quiet"]


def _rows(n, seed=41):
    case = random_cases(np.random.default_rng(seed), n, rectangle=True)
    return np.concatenate([case.photo_points.reshape(n, 8), case.focal_length[:, None]], 1)


def _write(path, rows, header=HEADER, bom=False):
    with open(path, "w", newline="", encoding="utf-8-sig" if bom else "utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _bad(argv, capsys, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and needle in err, err
    return err


def test_a_short_row_and_a_text_cell_cost_only_their_rows(tmp_path, capsys):
    rows = [[repr(v) for v in r] for r in _rows(5).tolist()]
    rows[1] = rows[1][:4]  # a short row
    rows[3][8] = "٥"  # an Arabic-Indic five: not an ASCII number
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    _write(src, rows)
    assert main(["orient", "--batch", str(src), "--out", str(out), *PHOTO]) == 0
    table = read_table(str(out))
    assert table["status"] == ["ok", "invalid_input", "ok", "invalid_input", "ok"]
    assert table["message"][1] == "line 3: 4 cells, the header has 9"
    assert table["message"][3] == "column focal_length, line 5: not a number: '٥'"


def test_an_excel_bom_header_is_read(tmp_path, capsys):
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    _write(src, _rows(3).tolist(), bom=True)
    assert src.read_bytes().startswith(b"\xef\xbb\xbfu1")
    assert main(["orient", "--batch", str(src), "--out", str(out), *PHOTO]) == 0
    assert read_table(str(out))["status"] == ["ok"] * 3


def test_a_duplicate_column_is_one_line(tmp_path, capsys):
    src = tmp_path / "in.csv"
    _write(src, _rows(2).tolist(), header=[*HEADER[:-1], "u1"])
    argv = ["orient", "--batch", str(src), "--out", str(tmp_path / "o.csv"), *PHOTO]
    _bad(argv, capsys, "duplicate column 'u1'")


def test_a_bool_parquet_column_is_refused(tmp_path, capsys):
    cols = {h: _rows(2)[:, k].tolist() for k, h in enumerate(HEADER)}
    cols["focal_length"] = [True, False]
    src = tmp_path / "in.parquet"
    pq.write_table(pa.table(cols), src)
    argv = ["orient", "--batch", str(src), "--out", str(tmp_path / "o.csv"), *PHOTO]
    _bad(argv, capsys, "column 'focal_length': expected numbers, got bool")


def test_the_output_is_checked_before_the_work(tmp_path, capsys):
    missing = str(tmp_path / "no-such-input.csv")  # never read: --out fails first
    _bad(["orient", "--batch", missing, "--out", str(tmp_path / "x.txt")], capsys, "'.txt'")
    nodir = str(tmp_path / "no" / "o.csv")
    _bad(["orient", "--batch", missing, "--out", nodir], capsys, "no directory")
    _bad(["orient", "--batch", missing, "--out", "o.csv", "--shape", "x"], capsys, "--shape")


def test_an_error_while_writing_leaves_the_old_output(tmp_path, monkeypatch):
    out = tmp_path / "out.csv"
    out.write_bytes(b"the old output\n")
    os.chmod(out, 0o640)

    def half_then_interrupt(columns, f):
        f.write("id,status\n1,ok\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(_tables, "_write_csv", half_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        _tables.write_atomic({"id": [1], "status": ["ok"]}, str(out))
    assert out.read_bytes() == b"the old output\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    monkeypatch.undo()
    _tables.write_atomic({"id": [1], "status": ["ok"]}, str(out))
    assert out.read_text() == "id,status\n1,ok\n"
    assert (out.stat().st_mode & 0o777) == 0o640  # the old file's permissions kept


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_batch_leaves_the_old_output_intact(tmp_path, sig):
    rows = _rows(1000)
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    _write(src, np.tile(rows, (40, 1)).tolist())  # 40,000 rows: a progress bar, ~10 s
    old = b"id,status\nold,ok\n" * 1000
    out.write_bytes(old)
    argv = [sys.executable, "-m", "photogeom.cli", "orient", "--batch", str(src)]
    proc = subprocess.Popen(
        [*argv, "--out", str(out), "--frame", "photo", "--shape", "rectangle"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stderr is not None
        proc.stderr.read(1)  # the progress bar has started: the work is under way
        time.sleep(0.5)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert b"Traceback" not in err and err.rstrip().endswith(b"photogeom orient: interrupted")
    assert out.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv", "out.csv"]
