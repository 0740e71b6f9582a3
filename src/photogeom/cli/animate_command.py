"""``photogeom animate SHEET --param NAME --from A --to B --frames N --out FILE``: a movie.

Needs the extra ``[lab]``: the lab is imported inside :func:`run`.
"""

from __future__ import annotations

import argparse
import re
from typing import Any

from photogeom.cli._bounds import bounded_float, bounded_int
from photogeom.cli.sheet_options import add_set_option, parse_sets
from photogeom.core.validation import quote
from photogeom.errors import InputError

__all__ = ["register", "run"]


MAX_FRAMES = 10_000  # as photogeom.lab.render.movie.write_movie
MAX_SIZE = (7680, 7680)
_SWEEP = 1e6  # |--from|, |--to| at most this (the sheet's own range then applies)


def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*", text, re.ASCII)
    w, h = (int(m.group(1)), int(m.group(2))) if m is not None else (0, 0)
    if not (16 <= w <= MAX_SIZE[0] and 16 <= h <= MAX_SIZE[1]):
        raise argparse.ArgumentTypeError(
            f"size must be WIDTHxHEIGHT pixels from 16x16 to {MAX_SIZE[0]}x{MAX_SIZE[1]}, "
            f"got {quote(text)}"
        )
    return w, h


def register(subparsers: Any) -> None:
    """Add the ``animate`` subcommand to the subparsers of :func:`photogeom.cli.build_parser`.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> argv = "animate perspective --param view_kappa --from 0 --to 90 --frames 10 --out k.gif"
    >>> args = build_parser().parse_args(argv.split())
    >>> args.param, args.start, args.stop, args.frames, args.fps, args.size
    ('view_kappa', 0.0, 90.0, 10, 12.0, (1280, 720))
    """
    parser = subparsers.add_parser(
        "animate",
        needs_extra="lab",
        help="write a movie (GIF or MP4) of a parameter sweep",
        description="Sweep one parameter of SHEET from A to B over N frames and write "
        ".gif or .mp4 (MP4: H.264 by imageio-ffmpeg), with a progress bar.",
    )
    parser.add_argument("sheet", help="sheet name (see `photogeom sheets`)")
    parser.add_argument("--param", required=True, help="the parameter to sweep")
    sweep = bounded_float(-_SWEEP, _SWEEP)
    parser.add_argument(
        "--from", dest="start", type=sweep, required=True, help="first value, -1e6 to 1e6"
    )
    parser.add_argument(
        "--to", dest="stop", type=sweep, required=True, help="last value, -1e6 to 1e6"
    )
    parser.add_argument(
        "--frames",
        type=bounded_int(1, MAX_FRAMES),
        required=True,
        help=f"number of frames, 1 to {MAX_FRAMES:,}",
    )
    parser.add_argument(
        "--fps",
        type=bounded_float(0.1, 120.0),
        default=12.0,
        help="frames per second, 0.1 to 120 (12)",
    )
    parser.add_argument(
        "--size",
        type=_size,
        default=(1280, 720),
        help=f"frame size WIDTHxHEIGHT in pixels, 16x16 to {MAX_SIZE[0]}x{MAX_SIZE[1]} "
        "(default 1280x720)",
    )
    add_set_option(parser)
    parser.add_argument("--out", required=True, help="output file (.gif or .mp4)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Sweep the parameter and write the movie; prints the path written and returns 0.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from photogeom.cli import build_parser
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "turn.gif"
    >>> argv = "animate perspective --param view_kappa --from 0 --to 10 --frames 2"
    >>> run(build_parser().parse_args([*argv.split(), "--size", "64x36", "--quiet",
    ...                                "--out", str(out)]))
    /.../turn.gif
    0
    """
    from photogeom.lab.render.movie import write_movie
    from photogeom.lab.sheets import get_sheet

    sheet = get_sheet(args.sheet)
    fixed = parse_sets(sheet, args.sets)
    if args.param in fixed:
        raise InputError(f"--set {args.param}: the swept parameter cannot also be set")
    width, height = args.size
    path = write_movie(
        sheet,
        args.param,
        args.start,
        args.stop,
        args.frames,
        args.out,
        fps=args.fps,
        width=width,
        height=height,
        fixed=fixed,
        progress=not args.quiet,
    )
    print(path)
    return 0
