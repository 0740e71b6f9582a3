"""``photogeom sheets [--json]``: the lab's sheets with their parameters.

Needs the extra ``[lab]``: the lab is imported inside :func:`run`.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from photogeom.cli.sheet_options import parameter_record

if TYPE_CHECKING:
    from photogeom.lab.sheets import Parameter

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``sheets`` subcommand to the subparsers of :func:`photogeom.cli.build_parser`.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> build_parser().parse_args(["sheets", "--json"]).json
    True
    """
    parser = subparsers.add_parser(
        "sheets",
        needs_extra="lab",
        help="list the lab's sheets and their parameters",
        description="List the sheets with their parameters: name, unit, default, range, "
        "increment (the step of the Q key).",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")
    parser.set_defaults(func=run)


def _range(p: Parameter) -> str:
    if p.kind == "choice":
        return " | ".join(p.choices)
    if p.kind == "bool":
        return "true | false"
    lo = "-inf" if p.minimum == float("-inf") else f"{p.minimum:g}"
    hi = "inf" if p.maximum == float("inf") else f"{p.maximum:g}"
    return f"{lo} .. {hi}" + (" (wraps)" if p.wrap else "")


def _default(p: Parameter) -> str:
    if isinstance(p.default, bool):
        return "true" if p.default else "false"
    if isinstance(p.default, float):
        return f"{p.default:g}"
    return str(p.default)


def run(args: argparse.Namespace) -> int:
    """Print the sheets and their parameters (tables, or JSON with ``--json``); returns 0.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> run(build_parser().parse_args(["sheets"]))
    perspective: Perspective view
    ...
      view_kappa ... deg   30 ... -180 .. 180 (wraps)  5
    ...
    0
    """
    from photogeom.lab import sheets as registry

    sheets = registry.all_sheets()  # looked up at call time
    if args.json:
        records = [
            {
                "name": s.name,
                "title": s.title,
                "summary": s.summary,
                "order": s.order,
                "parameters": [parameter_record(p) for p in s.parameters],
            }
            for s in sheets
        ]
        json.dump(records, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    for s in sheets:
        print(f"{s.name}: {s.title}")
        print(f"  {s.summary}")
        rows = [("name", "unit", "default", "range", "increment")]
        for p in s.parameters:
            inc = f"{p.increment:g}" if p.numeric else ""
            rows.append((p.name, p.unit, _default(p), _range(p), inc))
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        for r in rows:
            print("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        print()
    return 0
