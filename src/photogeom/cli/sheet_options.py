"""Options shared by ``photogeom render`` and ``photogeom animate``: ``--set name=value``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from photogeom.errors import InputError

if TYPE_CHECKING:  # the lab is the extra [lab]: imported by the commands' run() only
    from photogeom.lab.sheets import Parameter, Sheet

__all__ = ["add_set_option", "parameter_record", "parse_sets"]


def add_set_option(parser: Any) -> None:
    """Add the repeatable ``--set NAME=VALUE`` option."""
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter (repeatable); `photogeom sheets` lists them",
    )


def parse_sets(sheet: Sheet, items: Sequence[str]) -> dict[str, object]:
    """``["view_kappa=40", "clip=off"]`` -> checked values; InputError names a bad item."""
    values: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set {item!r}: expected NAME=VALUE")
        name = name.strip()
        values[name] = sheet.parameter(name).coerce(value.strip())
    return values


def parameter_record(p: Parameter) -> dict[str, object]:
    """One parameter as a JSON-ready dict (infinite bounds as null): :meth:`Parameter.record`."""
    return p.record()
