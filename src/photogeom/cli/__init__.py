"""The ``photogeom`` command line.

Each subcommand lives in its own module of this package and provides ``register(subparsers)``
which adds its parser and sets ``func``. Errors of the package (and bad arguments) end with
exit code 2 and one line on stderr that names the problem, never a traceback; every numeric
option has a range stated in ``--help`` and checked before the work starts.

``pip install photogeom`` has what ``photogeom orient`` and ``photogeom export-camera``
need; the lab commands (``sheets``, ``render``, ``animate``, ``lab``) need the extra
``[lab]``. Their modules import the lab inside ``run()`` only and register their parser
with ``needs_extra="lab"``: without the extra they say in one line how to install it
(exit 2), ``--help`` included.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from photogeom import __version__
from photogeom.errors import PhotogeomError

__all__ = [
    "COMMAND_MODULES",
    "EXTRA_MODULES",
    "build_parser",
    "extra_message",
    "main",
    "missing_module",
]

#: The subcommands, in the order ``photogeom --help`` lists them; the module of each is
#: ``photogeom.cli.<name>_command`` with "-" written "_" (export-camera: export_camera_command).
COMMAND_MODULES = ("orient", "export-camera", "sheets", "render", "animate", "lab")


#: The modules each extra brings, by import name (pyproject.toml lists the distributions).
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "lab": (
        "dash",
        "flask",
        "plotly",
        "orjson",
        "matplotlib",
        "imageio",
        "imageio_ffmpeg",
        "PIL",
        "skimage",
        "scipy",
        "sgp4",
        "global_land_mask",
    ),
    "parquet": ("pyarrow",),
}
_WHAT = {"lab": "the lab", "parquet": "Parquet I/O"}


def extra_message(extra: str, module: str) -> str:
    """The one line that says how to install a missing extra.

    Examples
    --------
    >>> extra_message("lab", "dash")
    "the lab needs the extra: pip install 'photogeom[lab]' (module dash is missing)"
    """
    return (
        f"{_WHAT.get(extra, extra)} needs the extra: pip install 'photogeom[{extra}]' "
        f"(module {module} is missing)"
    )


def _importable(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def missing_module(extra: str) -> str | None:
    """The first module of ``extra`` that cannot be imported, or None when all can.

    Examples
    --------
    >>> missing_module("lab") is None  # the extra is installed here
    True
    """
    return next((m for m in EXTRA_MODULES[extra] if not _importable(m)), None)


def _extra_of(exc: ModuleNotFoundError) -> str | None:
    top = (exc.name or "").partition(".")[0]
    return next((e for e, mods in EXTRA_MODULES.items() if top in mods), None)


class _Parser(argparse.ArgumentParser):
    """One-line errors; ``needs_extra`` refuses a command whose extra is not installed."""

    def __init__(self, *args: Any, needs_extra: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.needs_extra = needs_extra

    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(2, f"photogeom: error: {message}\n")

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        if self.needs_extra is not None:
            missing = missing_module(self.needs_extra)
            if missing is not None:
                self.exit(2, f"{self.prog}: error: {extra_message(self.needs_extra, missing)}\n")
        return super().parse_known_args(args, namespace)


def build_parser() -> argparse.ArgumentParser:
    """The ``photogeom`` parser with every subcommand of :data:`COMMAND_MODULES`.

    Examples
    --------
    >>> args = build_parser().parse_args(["orient", "examples/facade_known_focal.json"])
    >>> args.command, args.input
    ('orient', 'examples/facade_known_focal.json')
    """
    parser = _Parser(
        prog="photogeom",
        description="Geometry of photogrammetry and remote sensing.",
    )
    parser.add_argument("--version", action="version", version=f"photogeom {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        module_name = f"photogeom.cli.{name.replace('-', '_')}_command"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``photogeom`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 for bad input or any other failure (one line on stderr, at most
        200 characters, never a traceback; PHOTOGEOM_TRACEBACK=1 re-raises an internal
        error), 130 when interrupted (SIGINT; SIGTERM while a batch output is written).

    Examples
    --------
    >>> main(["orient", "no-such-file.json"])  # the message goes to stderr
    2
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        # Floating-point warnings (overflow on absurd coordinates, ...) are not for the user:
        # every command validates its results and reports a problem as one line.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except BrokenPipeError:  # `photogeom sheets | head`: the reader left, say nothing
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:  # SIGINT (and SIGTERM while a batch output is written)
        _say(args.command, "interrupted")
        return 130
    except BaseException as exc:  # the last line of defence: see _failure
        if isinstance(exc, SystemExit) or os.environ.get("PHOTOGEOM_TRACEBACK"):
            raise
        _say(args.command, _failure(exc))
        return 2


#: The longest message the command line prints for an error (after "photogeom CMD: ").
MAX_MESSAGE = 200


def _say(command: str, text: str) -> None:
    text = " ".join(text.split())
    if len(text) > MAX_MESSAGE:
        text = text[: MAX_MESSAGE - 3] + "..."
    print(f"photogeom {command}: {text}", file=sys.stderr)


def _failure(exc: BaseException) -> str:
    """The one line for an error: the package's and the system's (bad input, a missing
    file, a missing extra, no memory) as they are; anything else is a defect, named as an
    internal error (PHOTOGEOM_TRACEBACK=1 shows the traceback instead)."""
    if isinstance(exc, (PhotogeomError, OSError)):
        return f"error: {exc}"
    if isinstance(exc, ModuleNotFoundError) and (extra := _extra_of(exc)) is not None:
        return f"error: {extra_message(extra, exc.name or '?')}"
    if isinstance(exc, MemoryError):
        return "error: out of memory"
    if isinstance(exc, RecursionError):
        return "error: the input is nested too deeply"
    return f"internal error: {type(exc).__name__}: {exc} (please report it)"


if __name__ == "__main__":
    sys.exit(main())
