"""A lab sheet: a parameter declaration and a pure ``draw(params) -> Drawing``.

The app builds its controls from :attr:`Sheet.parameters`; ``photogeom render`` and
``animate``, the notebooks and the tests use the same declaration. Parameter values are
floats for "float" and "int" parameters, strings for "choice" and bools for "bool", in the
units that :attr:`Parameter.unit` names (degrees at this edge; radians in the core).
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Literal

from photogeom.core.validation import QUOTE_CHARS, quote
from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing

__all__ = [
    "INCREMENT_LIMITS",
    "MAX_NUMBER_CHARS",
    "QUOTE_CHARS",
    "RESOLUTION",
    "ParamValue",
    "Parameter",
    "Sheet",
    "as_number",
    "one_sentence",
    "quote",
]

#: A parameter value: a float ("float" and "int" parameters), a str ("choice") or a bool.
ParamValue = float | str | bool
#: The W macro multiplies the increment by 10, Shift+W divides it, never outside these.
INCREMENT_LIMITS = (0.001, 1000.0)


#: The longest text read as a number (a value with more characters is refused unread).
MAX_NUMBER_CHARS = 64
#: Values quoted in messages are cut to this many characters.
#: Non-zero values smaller than this fraction of a parameter's increment are read as 0:
#: below any resolution the lab shows, and the subnormal numbers among them overflow
#: the sheets' arithmetic (1 / 1e-310 is infinite).
RESOLUTION = 1e-9

# ASCII digits only (float() also takes "٥", "５", "1_0", " 1 " and "infinity").
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]{1,4})?")
_BOOLS = {"true": True, "on": True, "yes": True, "1": True}
_BOOLS.update({"false": False, "off": False, "no": False, "0": False})


def one_sentence(head: str, listing: str, names: list[str], where: str) -> str:
    """``head; <listing> a, b, c`` when that fits in 200 characters, else the names
    closest to the one asked (quoted last in ``head``) and where to find them all.

    Examples
    --------
    >>> from photogeom.lab.sheets.base import one_sentence
    >>> one_sentence("no parameter 'kapa'", "the parameters are", ["kappa", "phi"], "x")
    "no parameter 'kapa'; the parameters are kappa, phi"
    >>> names = [f"name_{i}" for i in range(40)]
    >>> one_sentence("no parameter 'name_x1'", "the parameters are", names, "the docs")
    "no parameter 'name_x1'; did you mean name_1, name_31, name_21? the docs lists them all"
    """
    text = f"{head}; {listing} {', '.join(names)}"
    if len(text) <= 200:
        return text
    asked = head.rsplit("'", 2)[-2] if head.count("'") >= 2 else ""
    close = difflib.get_close_matches(asked, names, n=3, cutoff=0.6)
    hint = f"did you mean {', '.join(close)}? " if close else ""
    return f"{head}; {hint}{where} lists them all"[:200]


def as_number(value: object, where: str) -> float:
    """``value`` (a number or its text, from the URL, JSON or the CLI) as a float.

    Text must be a plain ASCII decimal number (digits 0-9, an optional sign, point and
    exponent, no spaces, at most :data:`MAX_NUMBER_CHARS` characters).

    Raises
    ------
    InputError
        "<where>: expected a number, got ..." for a bool, text that is not a plain
        decimal number, or anything else; the value is quoted to 40 characters.

    Examples
    --------
    >>> from photogeom.lab.sheets.base import as_number
    >>> as_number("2.5", "parameter 'x'"), as_number("-1e3", "parameter 'x'")
    (2.5, -1000.0)
    >>> as_number("1_0", "parameter 'x'")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: parameter 'x': expected a number, got '1_0'
    """
    if type(value) is float:  # the common case (values resolved once already): as it is
        return value
    if isinstance(value, bool):
        raise InputError(f"{where}: expected a number, got {quote(value)}")
    if isinstance(value, str):
        if len(value) > MAX_NUMBER_CHARS or not _NUMBER.fullmatch(value):
            raise InputError(f"{where}: expected a number, got {quote(value)}")
    elif not isinstance(value, numbers.Real):
        raise InputError(f"{where}: expected a number, got {quote(value)}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: expected a number, got {quote(value)}") from None


@dataclass(frozen=True)
class Parameter:
    """One parameter of a sheet.

    Parameters
    ----------
    name : str
        The key in the URL, the JSON state and ``--set NAME=VALUE``.
    label : str
        What the lab's control says.
    default : float, str or bool
    unit : str
        The unit of the value ("m", "deg", "mm", ...; degrees at this edge).
    minimum, maximum : float
        The range; values outside it are refused (or wrapped, see ``wrap``).
    increment : float
        What one press of Q adds (Shift+Q subtracts), as in Grabmaier's macros.
    kind : {"float", "int", "choice", "bool"}
    choices : tuple of str
        The values of a "choice" parameter.
    group : str
        The heading the lab shows the parameter under.
    help : str
        A sentence for the tooltip.
    wrap : bool
        The value is cyclic over [minimum, maximum) (angles); otherwise it is clamped.

    Examples
    --------
    >>> from photogeom.lab.sheets import Parameter
    >>> kappa = Parameter("kappa", "kappa", 0.0, "deg", -180.0, 180.0, 5.0, wrap=True)
    >>> kappa.coerce("190")
    -170.0
    >>> kappa.step(175.0, 2)
    -175.0
    """

    name: str
    label: str
    default: ParamValue
    unit: str = ""
    minimum: float = -math.inf
    maximum: float = math.inf
    increment: float = 1.0
    kind: Literal["float", "int", "choice", "bool"] = "float"
    choices: tuple[str, ...] = ()
    group: str = ""
    help: str = ""
    wrap: bool = False

    @property
    def numeric(self) -> bool:
        """True for "float" and "int" parameters."""
        return self.kind in ("float", "int")

    def record(self) -> dict[str, object]:
        """The declaration as a JSON-ready dict, the one used by ``photogeom sheets
        --json``, ``/api/sheets`` and the lab's page script: name, label, kind, unit,
        default, minimum, maximum and increment (null for choices and on/off, infinite
        bounds as null), wrap, choices, group, help."""

        def bound(x: float) -> float | None:
            return x if self.numeric and math.isfinite(x) else None

        return {
            "name": self.name,
            "label": self.label,
            "kind": self.kind,
            "unit": self.unit,
            "default": self.default,
            "minimum": bound(self.minimum),
            "maximum": bound(self.maximum),
            "increment": self.increment if self.numeric else None,
            "wrap": self.wrap,
            "choices": list(self.choices),
            "group": self.group,
            "help": self.help,
        }

    def coerce(self, value: object) -> ParamValue:
        """Check and convert one value (from the URL, JSON or the CLI); raise InputError.

        Booleans are ``true``/``false`` (or ``on``/``off``, ``yes``/``no``, ``1``/``0``,
        any case, no spaces); numbers are plain ASCII decimals within the range (wrapped
        for cyclic parameters); a non-zero number smaller than :data:`RESOLUTION` times
        the increment reads as 0, and -0 as 0.

        Examples
        --------
        >>> from photogeom.lab.sheets import get_sheet
        >>> sigma = get_sheet("parallelogram").parameter("sigma")
        >>> sigma.coerce("1e-310"), sigma.coerce("-0"), sigma.coerce("0.25")
        (0.0, 0.0, 0.25)
        """
        where = f"parameter {self.name!r}"
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            text = value.lower() if isinstance(value, str) and value.isascii() else None
            if text in _BOOLS:
                return _BOOLS[text]
            raise InputError(f"{where}: expected true or false, got {quote(value)}")
        if self.kind == "choice":
            text = str(value) if isinstance(value, str | int | float) else ""
            if text not in self.choices:
                raise InputError(
                    f"{where}: unknown value {quote(value)}; valid choices are "
                    + ", ".join(self.choices)
                )
            return text
        number = as_number(value, where)
        if not math.isfinite(number):
            raise InputError(f"{where}: expected a finite number, got {quote(value)}")
        if self.wrap and math.isfinite(self.minimum) and math.isfinite(self.maximum):
            span = self.maximum - self.minimum
            number = self.minimum + (number - self.minimum) % span
        elif not self.minimum <= number <= self.maximum:
            raise InputError(
                f"{where}: {number:g} is outside the range {self.minimum:g} to {self.maximum:g}"
            )
        if abs(number) < RESOLUTION * abs(self.increment):
            number = 0.0
        if self.kind == "int":
            number = float(round(number))
        return number + 0.0  # -0.0 -> 0.0

    def step(self, value: float, increments: float) -> float:
        """``value + increments * increment``, wrapped or clamped to the range."""
        number = value + increments * self.increment
        if self.wrap and math.isfinite(self.minimum) and math.isfinite(self.maximum):
            span = self.maximum - self.minimum
            return self.minimum + (number - self.minimum) % span
        return min(max(number, self.minimum), self.maximum)


#: The most parameter texts a sheet keeps read (see ``Sheet.resolve``).
_READ_TEXTS_BOUND = 4096


@dataclass(frozen=True)
class Sheet:
    """A lab sheet: its parameters and a pure ``draw_function(params) -> Drawing``.

    Parameters
    ----------
    name : str
        The sheet's key (``/sheet/<name>``, ``photogeom render <name>``).
    title : str
    summary : str
        One sentence for the sheet list, citing the paper it follows.
    parameters : tuple of Parameter
    draw_function : callable
        Resolved parameter values -> :class:`~photogeom.lab.drawing.Drawing`.
    order : int
        Sorts the sheets in the lab's menu.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> sheet = get_sheet("perspective")
    >>> sheet.parameter("view_kappa").unit
    'deg'
    >>> drawing = sheet.draw({"scene": "box", "view_kappa": 40})
    >>> [panel.key for panel in drawing.panels]
    ['overview', 'readout']
    """

    name: str
    title: str
    summary: str
    parameters: tuple[Parameter, ...]
    draw_function: Callable[[Mapping[str, ParamValue]], Drawing]
    order: int = 100

    @cached_property
    def _by_name(self) -> dict[str, Parameter]:
        """Name -> parameter (the first of a name), built once: every frame looks up each
        of its values."""
        return {p.name: p for p in reversed(self.parameters)}

    def parameter(self, name: str) -> Parameter:
        """The parameter called ``name``; InputError lists the sheet's parameters."""
        p = self._by_name.get(name) if isinstance(name, str) else None
        if p is not None:
            return p
        names = [p.name for p in self.parameters]
        head = f"sheet {self.name!r} has no parameter {quote(name)}"
        raise InputError(
            one_sentence(head, "its parameters are", names, f"photogeom sheets {self.name}")
        )

    @cached_property
    def _defaults(self) -> dict[str, ParamValue]:
        return {p.name: p.default for p in self.parameters}

    def defaults(self) -> dict[str, ParamValue]:
        """Parameter name -> default value (a new dict)."""
        return dict(self._defaults)

    @cached_property
    def _read_texts(self) -> dict[tuple[str, str], ParamValue]:
        """(name, text) -> the value it reads as: a frame's URL repeats the texts of every
        parameter but the held one. Cleared when it reaches :data:`_READ_TEXTS_BOUND`."""
        return {}

    def resolve(self, values: Mapping[str, object] | None = None) -> dict[str, ParamValue]:
        """Defaults overridden by ``values``, each checked; unknown names are refused."""
        params = self.defaults()
        read = self._read_texts
        for name, value in (values or {}).items():
            if not isinstance(value, str):
                params[name] = self.parameter(name).coerce(value)
                continue
            got = read.get((name, value))
            if got is None:  # refused texts raise here, so they are never kept
                got = self.parameter(name).coerce(value)
                if len(read) >= _READ_TEXTS_BOUND:
                    read.clear()
                read[(name, value)] = got
            params[name] = got
        return params

    def draw(self, values: Mapping[str, object] | None = None) -> Drawing:
        """Draw the sheet for these parameter values (defaults for the rest); the
        drawing's ``source`` names the sheet and the values that differ from the
        defaults."""
        params = self.resolve(values)
        drawing = self.draw_function(params)
        defaults = self._defaults
        changed = tuple((k, v) for k, v in params.items() if v != defaults.get(k))
        return replace(drawing, source=(self.name, changed))
