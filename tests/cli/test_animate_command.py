"""``photogeom animate``: a movie of a parameter sweep, one-line errors with exit 2."""

import imageio.v3 as iio
import pytest

from photogeom.cli import main
from photogeom.lab.render.movie import MOVIE_FORMATS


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
        (
            "animate perspective --param scene --from 0 --to 1 --frames 2 --out x.gif",
            "only numbers can be swept",
        ),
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


def test_bounds_are_checked_before_the_work(capsys, tmp_path, monkeypatch):
    # --frames is bounded by argparse (1 to 10,000, stated in --help): one line, exit 2
    monkeypatch.chdir(tmp_path)
    for frames in ("0", "100000000", "1e400", "9" * 5000):
        argv = f"animate perspective --param view_kappa --from 0 --to 1 --frames {frames}"
        code, _, err = run_exit(capsys, *argv.split(), "--out", "x.gif")
        assert code == 2 and err.count("\n") == 1 and "frames" in err and len(err) < 200
    assert not list(tmp_path.iterdir())  # nothing half-written
    for option in ("--fps 1e9", "--size 100000000x10", "--from nan"):
        code, _, err = run_exit(capsys, *f"{ANIMATE} {option} --out x.gif".split())
        assert code == 2 and err.count("\n") == 1


def test_the_help_names_every_format(capsys):
    # the help text is written out (the lab is imported by run() only): it must stay in step
    with pytest.raises(SystemExit) as info:
        main(["animate", "--help"])
    assert info.value.code == 0
    help_text = capsys.readouterr().out
    assert all(ext in help_text for ext in MOVIE_FORMATS)
