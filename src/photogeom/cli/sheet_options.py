"""Options shared by ``photogeom render`` and ``photogeom animate``: ``--set name=value``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from photogeom.errors import InputError

if TYPE_CHECKING:  # the lab is the extra [lab]: imported by the commands' run() only
    from photogeom.lab.sheets import Parameter, Sheet

__all__ = ["add_set_option", "parameter_record", "parse_sets"]


def add_set_option(parser: Any) -> None:
    """Add the repeatable ``--set NAME=VALUE`` option (``dest="sets"``, a list of str).

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> add_set_option(parser)
    >>> parser.parse_args(["--set", "view_kappa=40", "--set", "clip=off"]).sets
    ['view_kappa=40', 'clip=off']
    """
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter (repeatable); `photogeom sheets` lists them",
    )


def parse_sets(sheet: Sheet, items: Sequence[str]) -> dict[str, object]:
    """``["view_kappa=40", "clip=off"]`` -> checked values; InputError names a bad item.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> parse_sets(get_sheet("perspective"), ["view_kappa=40", "clip=off"])
    {'view_kappa': 40.0, 'clip': False}
    >>> parse_sets(get_sheet("perspective"), ["kappa"])
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: --set 'kappa': expected NAME=VALUE
    """
    values: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set {item!r}: expected NAME=VALUE")
        name = name.strip()
        values[name] = sheet.parameter(name).coerce(value)
    return values


def parameter_record(p: Parameter) -> dict[str, object]:
    """One parameter as a JSON-ready dict (infinite bounds as null): :meth:`Parameter.record`.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> record = parameter_record(get_sheet("perspective").parameter("view_kappa"))
    >>> record["unit"], record["default"], record["minimum"], record["wrap"]
    ('deg', 30.0, -180.0, True)
    """
    return p.record()
