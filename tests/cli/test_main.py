"""The command line's own contract: one line on stderr and exit 2 for bad input."""

import csv
import json
import subprocess
import sys

import pytest

from photogeom.cli import COMMAND_MODULES, build_parser, main


def test_every_command_is_registered():
    help_text = build_parser().format_help()
    for name in COMMAND_MODULES:
        assert name in help_text


def test_unknown_command_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice" in err[0]


def test_floating_point_warnings_do_not_reach_the_user(tmp_path):
    # absurd coordinates overflow inside the solver; the user sees one line, no warning
    problem = {
        "image_points": [[-1e300, -5], [1e300, -5], [10, 5], [-10, 5]],
        "frame": "photo",
        "focal_length": 1000,
    }
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(problem))
    run = subprocess.run(
        [sys.executable, "-m", "photogeom.cli", "orient", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith("photogeom orient: error: image_points")
    assert "Warning" not in run.stderr


def test_the_batch_example_gives_a_status_per_row(tmp_path):
    out = tmp_path / "results.csv"
    code = main(
        [
            "orient",
            "--batch",
            "examples/batch_facades.csv",
            "--out",
            str(out),
            "--shape",
            "rectangle",
            "--quiet",
        ]
    )
    assert code == 0
    with out.open(newline="") as f:
        rows = {r["id"]: r for r in csv.DictReader(f)}
    assert rows["facade_known_focal"]["status"] == "ok"
    assert float(rows["facade_rectangle_unknown_focal"]["focal_length"]) == pytest.approx(
        994.978, rel=2e-5
    )  # c from eq. 19; the corners are rounded to 0.001 px in the file
    bad = rows["three_corners_on_a_line"]
    assert bad["status"] == "degenerate" and "line" in bad["message"]


def test_version_is_the_package_version(capsys):
    import photogeom

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"photogeom {photogeom.__version__}"
