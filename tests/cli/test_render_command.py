"""``photogeom render``: a figure per sheet, one-line errors with exit 2."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from photogeom.cli import main
from photogeom.lab.render.matplotlib import FORMATS


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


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


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        ("render nosuch --out x.svg", "unknown sheet 'nosuch'; the sheets are"),
        ("render perspective --set kappa --out x.svg", "expected NAME=VALUE"),
        ("render perspective --set view_distance=-3 --out x.svg", "outside the range"),
        ("render perspective --set clip=maybe --out x.svg", "expected true or false"),
        ("render perspective --out x.jpg", "valid extensions are .svg, .pdf, .png"),
    ],
)
def test_errors_are_one_line_with_exit_2(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv.split())
    assert code == 2
    assert err.count("\n") == 1 and needle in err
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_the_help_names_every_format(capsys):
    # the help text is written out (the lab is imported by run() only): it must stay in step
    with pytest.raises(SystemExit) as info:
        main(["render", "--help"])
    assert info.value.code == 0
    help_text = capsys.readouterr().out
    assert all(ext in help_text for ext in FORMATS)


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
