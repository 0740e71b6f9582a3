"""The lab's sheets. Every module of this package that defines ``SHEET`` is a sheet.

Adding a sheet means adding a module; nothing here needs editing.
"""

from __future__ import annotations

import importlib
import pkgutil
from functools import cache

from photogeom.errors import InputError
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet, one_sentence, quote

__all__ = ["ParamValue", "Parameter", "Sheet", "all_sheets", "get_sheet"]


@cache
def all_sheets() -> tuple[Sheet, ...]:
    """All sheets, sorted by their ``order`` then name.

    Returns
    -------
    tuple of Sheet
        Every module of this package that defines ``SHEET``.

    Examples
    --------
    >>> from photogeom.lab.sheets import all_sheets
    >>> [sheet.name for sheet in all_sheets()][:3]
    ['perspective', 'cameras', 'restitution']
    """
    found: list[Sheet] = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_") or info.name == "base":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        sheet = getattr(module, "SHEET", None)
        if isinstance(sheet, Sheet):
            found.append(sheet)
    return tuple(sorted(found, key=lambda s: (s.order, s.name)))


def get_sheet(name: str) -> Sheet:
    """The sheet called ``name``.

    Raises
    ------
    InputError
        For an unknown name; the message lists the sheets there are.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> get_sheet("parallelogram").title
    'Parallelogram orientation'
    """
    for sheet in all_sheets():
        if sheet.name == name:
            return sheet
    names = [s.name for s in all_sheets()]
    head = f"unknown sheet {quote(name)}"
    raise InputError(one_sentence(head, "the sheets are", names, "photogeom sheets"))
