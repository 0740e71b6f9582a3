"""``photogeom sheets``, ``render`` and ``animate``: output and one-line errors with exit 2."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import imageio.v3 as iio
import pytest

import photogeom.lab.sheets as registry
from photogeom.cli import main
from photogeom.lab.sheets import all_sheets


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_exit(capsys, *argv):
    """argparse errors leave by SystemExit."""
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    out, err = capsys.readouterr()
    return info.value.code, out, err


def test_sheets_lists_every_sheet_with_parameters(capsys):
    code, out, _ = run(capsys, "sheets")
    assert code == 0
    for sheet in all_sheets():
        assert f"{sheet.name}: {sheet.title}" in out
    assert "view_kappa" in out and "-180 .. 180 (wraps)" in out
    assert "name" in out and "increment" in out


def test_sheets_json(capsys):
    code, out, _ = run(capsys, "sheets", "--json")
    assert code == 0
    data = json.loads(out)
    names = [s["name"] for s in data]
    # the registry as the command sees it (the browser fixtures add a demo sheet meanwhile)
    assert names == [s.name for s in registry.all_sheets()]
    persp = data[names.index("perspective")]
    kappa = next(p for p in persp["parameters"] if p["name"] == "view_kappa")
    assert kappa == {
        **kappa,
        "unit": "deg",
        "default": 30.0,
        "minimum": -180.0,
        "maximum": 180.0,
        "increment": 5.0,
        "wrap": True,
    }
    scene = next(p for p in persp["parameters"] if p["name"] == "scene")
    assert scene["kind"] == "choice" and "dem" in scene["choices"]


def test_render_svg_with_set(capsys, tmp_path):
    out_file = tmp_path / "p.svg"
    code, out, err = run(
        capsys,
        "render",
        "perspective",
        "--set",
        "scene=box",
        "--set",
        "view_kappa=60",
        "--set",
        "anaglyph=on",
        "--out",
        str(out_file),
    )
    assert code == 0, err
    assert out.strip() == str(out_file)
    ET.parse(out_file)
    assert "#00ffff" in out_file.read_text().lower()  # the anaglyph's left-eye colour


def test_animate_gif_with_n_frames(capsys, tmp_path):
    out_file = tmp_path / "k.gif"
    code, _, err = run(
        capsys,
        "animate",
        "perspective",
        "--param",
        "view_kappa",
        "--from",
        "0",
        "--to",
        "45",
        "--frames",
        "3",
        "--fps",
        "5",
        "--size",
        "96x54",
        "--set",
        "scene=box",
        "--quiet",
        "--out",
        str(out_file),
    )
    assert code == 0, err
    assert iio.imread(out_file, index=None).shape == (3, 54, 96, 3)


#: The start of an ``animate`` call that is valid so far.
ANIMATE = "animate perspective --param view_kappa --from 0 --to 1 --frames 2"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        ("render nosuch --out x.svg", "unknown sheet 'nosuch'; the sheets are"),
        ("render perspective --set kappa --out x.svg", "expected NAME=VALUE"),
        ("render perspective --set view_distance=-3 --out x.svg", "outside the range"),
        ("render perspective --set clip=maybe --out x.svg", "expected true or false"),
        ("render perspective --out x.jpg", "valid extensions are .svg, .pdf, .png"),
        (
            "animate perspective --param scene --from 0 --to 1 --frames 2 --out x.gif",
            "only numbers can be swept",
        ),
        ("animate perspective --param view_kappa --from 0 --to 1 --frames 0 --out x.gif", "frames"),
        (f"{ANIMATE} --size 99x50 --out x.mp4", "even number of pixels"),
        (f"{ANIMATE} --set view_kappa=3 --out x.gif", "cannot also be set"),
    ],
)
def test_errors_are_one_line_with_exit_2(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv.split())
    assert code == 2
    assert err.count("\n") == 1 and needle in err
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_argparse_errors_are_one_line_with_exit_2(capsys):
    no_param = "animate perspective --from 0 --to 1 --frames 2 --out x.gif"
    code, _, err = run_exit(capsys, *no_param.split())
    assert code == 2 and err.count("\n") == 1 and "--param" in err
    code, _, err = run_exit(capsys, *f"{ANIMATE} --size big --out x.gif".split())
    assert code == 2 and err.count("\n") == 1 and "WIDTHxHEIGHT" in err


def test_console_script_exit_code(tmp_path):
    """The real process: exit status 2 and a single line on stderr, no traceback."""
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from photogeom.cli import main; sys.exit(main())",
            "render",
            "perspective",
            "--set",
            "x=1",
            "--out",
            str(tmp_path / "x.svg"),
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "has no parameter 'x'" in proc.stderr
    assert "Traceback" not in proc.stderr
