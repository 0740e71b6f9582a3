"""The ``photogeom`` command line.

Each subcommand lives in its own module of this package and provides ``register(subparsers)``
which adds its parser and sets ``func``. Errors of the package (and bad arguments) end with
exit code 2 and one line on stderr that names the problem, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from photogeom.errors import PhotogeomError

#: Subcommand modules, in the order ``photogeom --help`` lists them.
COMMAND_MODULES = ("orient", "sheets", "render", "animate", "lab")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(2, f"photogeom: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="photogeom",
        description="Geometry of photogrammetry and remote sensing.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"photogeom.cli.{name}_command")
        except ModuleNotFoundError as exc:
            if exc.name != f"photogeom.cli.{name}_command":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        # Floating-point warnings (overflow on absurd coordinates, ...) are not for the user:
        # every command validates its results and reports a problem as one line.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except (PhotogeomError, OSError) as exc:
        print(f"photogeom {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"photogeom {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
