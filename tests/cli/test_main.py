"""The command line's own contract: one line on stderr and exit 2 for bad input."""

import argparse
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


def _subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def test_every_numeric_option_is_bounded_and_says_so():
    # issue 15, defect 7: no bare int/float option; the bound is in the help text
    for name, parser in _subparsers().items():
        for action in parser._actions:
            assert action.type not in (int, float), f"{name} {action.option_strings}"
            if getattr(action.type, "__qualname__", "").startswith("bounded_"):
                assert " to " in action.help, f"{name} {action.option_strings}: {action.help}"


HOSTILE = [
    "orient examples/facade_known_focal.json --indent 100000000",
    "orient examples/facade_known_focal.json --indent -1",
    "orient --batch in.csv --out o.csv --alpha nan",
    "orient --batch in.csv --out o.csv --alpha 1e400",
    "render perspective --out x.png --dpi 1e9",
    "render perspective --out x.png --dpi ٥٠",
    "animate perspective --param view_kappa --from 0 --to 1e400 --frames 2 --out x.gif",
    "animate perspective --param view_kappa --from 0 --to 1 --frames 1_0 --out x.gif",
    "animate perspective --param view_kappa --from 0 --to 1 --frames 2 --fps 0 --out x.gif",
    "animate perspective --param view_kappa --from 0 --to 1 --frames 2 --size 9x9 --out x.gif",
    "sheets --json --bogus 1e400",
]


@pytest.mark.parametrize("argv", HOSTILE)
def test_hostile_arguments_are_one_line_with_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv.split())
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and len(err) < 250, err


def test_any_failure_is_one_line_and_exit_2(capsys, monkeypatch):
    import photogeom.cli.orient_command as orient

    for exc, needle in [
        (MemoryError(), "out of memory"),
        (RecursionError(), "nested too deeply"),
        (OSError(28, "No space left on device"), "No space left"),
        (ZeroDivisionError("x" * 10_000), "internal error: ZeroDivisionError"),
    ]:

        def boom(args, exc=exc):
            raise exc

        monkeypatch.setattr(orient, "run", boom)  # looked up by register() in main()
        assert main(["orient", "examples/facade_known_focal.json"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err and len(err) < 250, err
    monkeypatch.setattr(orient, "run", lambda args: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(["orient", "examples/facade_known_focal.json"]) == 130
    assert capsys.readouterr().err == "photogeom orient: interrupted\n"
