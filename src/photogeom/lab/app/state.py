"""The lab's state: a sheet, its parameter values, the increments and the selection.

The state lives in the URL's query string, so that a shared or bookmarked link restores
it exactly, and in JSON files (save / load). Both forms are written and read here:

- query string: one ``name=value`` per parameter (all of them, so that a link does not
  depend on defaults that may change), ``_sel=name`` for the selected parameter,
  ``_inc.name=value`` for each increment that differs from the sheet's declaration and
  ``_view=present`` for the presenter view (docs/classroom.md);
- JSON: ``{"photogeom_lab": 1, "sheet": ..., "values": {...}, "increments": {...},
  "selected": ...}``.

Reading a URL is lenient (a bad entry gives a message and falls back to the default);
reading a file or a frame request is strict (InputError with one sentence).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl, urlencode

import orjson

from photogeom.errors import InputError
from photogeom.lab import sheets as registry
from photogeom.lab.sheets import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.base import INCREMENT_LIMITS, as_number, quote

__all__ = [
    "FILE_FORMAT",
    "INC_PREFIX",
    "MAX_STATE_BYTES",
    "SELECT_KEY",
    "VIEWS",
    "VIEW_KEY",
    "LabState",
    "coerce_increment",
    "default_selection",
    "format_query",
    "format_value",
    "parse_query",
    "state_from_json",
    "state_to_json",
    "values_from_query",
]

#: A saved lab state larger than this is refused unread (a real one is a few KB).
MAX_STATE_BYTES = 2**19  # 512 KiB: its base64 in a callback stays under the 1 MiB body limit
SELECT_KEY = "_sel"
INC_PREFIX = "_inc."
#: The query key of the page's view, and its values: "" the controls beside the pictures,
#: "present" the presenter view (controls hidden, pictures and read-outs large).
VIEW_KEY = "_view"
VIEWS = ("", "present")
FILE_FORMAT = 1


@dataclass
class LabState:
    """One state of the lab. ``increments`` holds only those that differ from the sheet's.

    Examples
    --------
    >>> from photogeom.lab.app.state import LabState
    >>> from photogeom.lab.sheets import get_sheet
    >>> sheet = get_sheet("perspective")
    >>> state = LabState(sheet, sheet.resolve({"view_kappa": 40}), selected="view_kappa")
    >>> state.values["view_kappa"], state.selected
    (40.0, 'view_kappa')
    """

    sheet: Sheet
    values: dict[str, ParamValue]
    increments: dict[str, float] = field(default_factory=dict)
    selected: str = ""
    view: str = ""  # one of VIEWS

    def increment(self, name: str) -> float:
        return self.increments.get(name, self.sheet.parameter(name).increment)


def format_value(value: ParamValue) -> str:
    """A value as it appears in a URL: numbers with 12 significant digits.

    Examples
    --------
    >>> from photogeom.lab.app.state import format_value
    >>> format_value(30.0), format_value(True), format_value("box"), format_value(0.1 + 0.2)
    ('30', 'true', 'box', '0.3')
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | int):
        text = f"{float(value):.12g}"
        return "0" if text == "-0" else text
    return str(value)


def default_selection(sheet: Sheet) -> str:
    """The parameter selected when nothing else is asked: the first cyclic one (an angle,
    whose motion shows most), else the first numeric one, else the first.

    Examples
    --------
    >>> from photogeom.lab.app.state import default_selection
    >>> from photogeom.lab.sheets import get_sheet
    >>> default_selection(get_sheet("perspective"))
    'view_kappa'
    """
    for p in sheet.parameters:
        if p.numeric and p.wrap:
            return p.name
    for p in sheet.parameters:
        if p.numeric:
            return p.name
    return sheet.parameters[0].name if sheet.parameters else ""


def coerce_increment(parameter: Parameter, value: object) -> float:
    """Check an increment: a number within INCREMENT_LIMITS (at least 1 for "int").

    Examples
    --------
    >>> from photogeom.lab.app.state import coerce_increment
    >>> from photogeom.lab.sheets import get_sheet
    >>> coerce_increment(get_sheet("perspective").parameter("view_kappa"), "10")
    10.0
    """
    where = f"increment of {parameter.name!r}"
    number = as_number(value, where)
    low, high = INCREMENT_LIMITS
    if parameter.kind == "int":
        low = max(low, 1.0)
    if not (math.isfinite(number) and low <= number <= high):
        raise InputError(f"{where}: {quote(value)} is outside {low:g} to {high:g}")
    return number


#: The most entries read from one query (a sheet has at most a few dozen parameters).
MAX_QUERY_FIELDS = 1000


def _split(query: object) -> list[tuple[str, str]]:
    """(name, value) pairs of a query string or mapping; InputError for anything else."""
    try:
        if query is None:
            return []
        if isinstance(query, str):
            return parse_qsl(
                query.lstrip("?"), keep_blank_values=True, max_num_fields=MAX_QUERY_FIELDS
            )
        if isinstance(query, Mapping):
            if len(query) > MAX_QUERY_FIELDS:
                raise ValueError("too many fields")
            return [(str(k), str(v)) for k, v in query.items()]
    except ValueError:
        raise InputError(f"the query has more than {MAX_QUERY_FIELDS} entries") from None
    raise InputError(f"expected a query string, got {quote(query)}")


def parse_query(sheet: Sheet, query: str | Mapping[str, str]) -> tuple[LabState, list[str]]:
    """Read a URL query leniently: every bad entry gives a message and its default.

    Examples
    --------
    >>> from photogeom.lab.app.state import parse_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> state, messages = parse_query(get_sheet("perspective"), "view_kappa=40&nonsense=1")
    >>> state.values["view_kappa"], messages[0][:47]
    (40.0, "sheet 'perspective' has no parameter 'nonsense'")
    """
    state = LabState(sheet, sheet.defaults(), {}, default_selection(sheet))
    messages: list[str] = []
    names = {p.name for p in sheet.parameters}
    try:
        pairs = _split(query)
    except InputError as exc:
        return state, [str(exc)]
    for key, raw in pairs:
        try:
            if key == SELECT_KEY:
                if raw not in names:
                    raise InputError(
                        f"cannot select {quote(raw)}: sheet {sheet.name!r} has no such parameter"
                    )
                state.selected = raw
            elif key == VIEW_KEY:
                if raw not in VIEWS:
                    raise InputError(f"{VIEW_KEY}: expected 'present' or nothing, got {quote(raw)}")
                state.view = raw
            elif key.startswith(INC_PREFIX):
                param = sheet.parameter(key[len(INC_PREFIX) :])
                state.increments[param.name] = coerce_increment(param, raw)
            else:
                state.values[key] = sheet.parameter(key).coerce(raw)
        except InputError as exc:
            messages.append(str(exc))
    for name, inc in list(state.increments.items()):
        if inc == sheet.parameter(name).increment:
            del state.increments[name]
    return state, messages


def values_from_query(sheet: Sheet, query: str | Mapping[str, str]) -> dict[str, ParamValue]:
    """Read the parameter values of a frame request strictly (InputError on the first bad
    one); selection and increments are ignored.

    Examples
    --------
    >>> from photogeom.lab.app.state import values_from_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> values_from_query(get_sheet("perspective"), {"view_kappa": "40"})["view_kappa"]
    40.0
    """
    values: dict[str, object] = {}
    for key, raw in _split(query):
        if key in (SELECT_KEY, VIEW_KEY) or key.startswith(INC_PREFIX):
            continue
        values[key] = raw
    return sheet.resolve(values)


def format_query(state: LabState) -> str:
    """The state as a URL query string (without the leading "?").

    Examples
    --------
    >>> from photogeom.lab.app.state import format_query, parse_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> state, _ = parse_query(get_sheet("perspective"), "view_kappa=40")
    >>> format_query(state)[:40]
    'scene=buildings&view_u=0&view_v=0&view_w'
    """
    pairs = [(p.name, format_value(state.values[p.name])) for p in state.sheet.parameters]
    if state.selected:
        pairs.append((SELECT_KEY, state.selected))
    for p in state.sheet.parameters:
        if p.name in state.increments and state.increments[p.name] != p.increment:
            pairs.append((INC_PREFIX + p.name, format_value(state.increments[p.name])))
    if state.view:
        pairs.append((VIEW_KEY, state.view))
    return urlencode(pairs)


def state_to_json(state: LabState) -> bytes:
    """The state as a JSON file (indented, UTF-8).

    Examples
    --------
    >>> from photogeom.lab.app.state import parse_query, state_from_json, state_to_json
    >>> from photogeom.lab.sheets import get_sheet
    >>> state, _ = parse_query(get_sheet("perspective"), "view_kappa=40")
    >>> state_from_json(state_to_json(state)) == state
    True
    """
    doc = {
        "photogeom_lab": FILE_FORMAT,
        "sheet": state.sheet.name,
        "values": {p.name: state.values[p.name] for p in state.sheet.parameters},
        "increments": dict(state.increments),
        "selected": state.selected,
    }
    return orjson.dumps(doc, option=orjson.OPT_INDENT_2)


def state_from_json(text: str | bytes) -> LabState:
    """Read a saved state strictly; one InputError sentence names the first problem.

    Examples
    --------
    >>> from photogeom.lab.app.state import state_from_json
    >>> state = state_from_json(b'{"photogeom_lab": 1, "sheet": "perspective", "values": {}}')
    >>> state.sheet.name, state.values["view_kappa"]
    ('perspective', 30.0)
    """
    if not isinstance(text, str | bytes) or len(text) > MAX_STATE_BYTES:
        raise InputError(f"the file is not a lab state of at most {MAX_STATE_BYTES:,} bytes")
    try:
        doc: Any = orjson.loads(text)
    except orjson.JSONDecodeError as exc:
        raise InputError(f"the file is not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(doc, dict) or "sheet" not in doc or "values" not in doc:
        raise InputError("the file is not a photogeom lab state: it needs 'sheet' and 'values'")
    if doc.get("photogeom_lab", FILE_FORMAT) != FILE_FORMAT:
        raise InputError(f"unsupported lab file version {quote(doc.get('photogeom_lab'))}")
    if not isinstance(doc["sheet"], str):
        raise InputError(f"'sheet' must be the name of a sheet, got {quote(doc['sheet'])}")
    sheet = registry.get_sheet(doc["sheet"])
    values, increments = doc["values"], doc.get("increments") or {}
    if not isinstance(values, dict) or not isinstance(increments, dict):
        raise InputError("'values' and 'increments' must be JSON objects of name: value")
    state = LabState(sheet, sheet.resolve(values), {}, default_selection(sheet))
    for name, inc in increments.items():
        param = sheet.parameter(name)
        number = coerce_increment(param, inc)
        if number != param.increment:
            state.increments[param.name] = number
    selected = doc.get("selected") or state.selected
    if not isinstance(selected, str):
        raise InputError(f"'selected' must be a parameter name, got {quote(selected)}")
    state.selected = sheet.parameter(selected).name
    return state
