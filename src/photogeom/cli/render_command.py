"""``photogeom render SHEET [--set name=value ...] --out FILE``: a slide-quality figure.

Needs the extra ``[lab]``: the lab is imported inside :func:`run`.
"""

from __future__ import annotations

import argparse
from typing import Any

from photogeom.cli._bounds import bounded_float
from photogeom.cli.sheet_options import add_set_option, parse_sets

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``render`` subcommand to the subparsers of :func:`photogeom.cli.build_parser`.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> args = build_parser().parse_args(["render", "perspective", "--out", "p.svg"])
    >>> args.sheet, args.sets, args.out, args.dpi
    ('perspective', [], 'p.svg', 150.0)
    """
    parser = subparsers.add_parser(
        "render",
        needs_extra="lab",
        help="write a sheet as SVG, PDF or PNG",
        description="Draw SHEET for the given parameters and write it as a 16:9 figure: "
        ".svg, .pdf or .png by the extension of --out (SVG and PDF are vector).",
    )
    parser.add_argument("sheet", help="sheet name (see `photogeom sheets`)")
    add_set_option(parser)
    parser.add_argument("--out", required=True, help="output file (.svg, .pdf or .png)")
    parser.add_argument(
        "--dpi",
        type=bounded_float(10.0, 1200.0),
        default=150.0,
        help="PNG resolution, 10 to 1200 (default 150)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Draw the sheet and write the figure; prints the path written and returns 0.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from photogeom.cli import build_parser
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "box.svg"
    >>> run(build_parser().parse_args(["render", "perspective", "--set", "scene=box",
    ...                                "--out", str(out)]))
    /.../box.svg
    0
    """
    from photogeom.lab.render.matplotlib import save
    from photogeom.lab.sheets import get_sheet

    sheet = get_sheet(args.sheet)
    values = parse_sets(sheet, args.sets)
    path = save(sheet.draw(values), args.out, dpi=args.dpi)
    print(path)
    return 0
