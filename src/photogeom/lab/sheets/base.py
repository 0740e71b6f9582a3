"""A lab sheet: a parameter declaration and a pure ``draw(params) -> Drawing``.

The app builds its controls from :attr:`Sheet.parameters`; ``photogeom render`` and
``animate``, the notebooks and the tests use the same declaration. Parameter values are
floats for "float" and "int" parameters, strings for "choice" and bools for "bool", in the
units that :attr:`Parameter.unit` names (degrees at this edge; radians in the core).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Literal

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing

__all__ = ["INCREMENT_LIMITS", "ParamValue", "Parameter", "Sheet", "as_number"]

#: A parameter value: a float ("float" and "int" parameters), a str ("choice") or a bool.
ParamValue = float | str | bool
#: The W macro multiplies the increment by 10, Shift+W divides it, never outside these.
INCREMENT_LIMITS = (0.001, 1000.0)


def as_number(value: object, where: str) -> float:
    """``value`` (a number or its text, from the URL, JSON or the CLI) as a float.

    Raises
    ------
    InputError
        "<where>: expected a number, got ..." for a bool or anything ``float`` refuses.

    Examples
    --------
    >>> from photogeom.lab.sheets.base import as_number
    >>> as_number("2.5", "parameter 'x'")
    2.5
    >>> as_number(True, "parameter 'x'")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: parameter 'x': expected a number, got True
    """
    if isinstance(value, bool):
        raise InputError(f"{where}: expected a number, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected a number, got {value!r}") from None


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
        """Check and convert one value (from the URL, JSON or the CLI); raise InputError."""
        where = f"parameter {self.name!r}"
        if self.kind == "bool":
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower()
            if text in ("1", "true", "on", "yes"):
                return True
            if text in ("0", "false", "off", "no"):
                return False
            raise InputError(f"{where}: expected true or false, got {value!r}")
        if self.kind == "choice":
            text = str(value)
            if text not in self.choices:
                raise InputError(
                    f"{where}: unknown value {text!r}; valid choices are {', '.join(self.choices)}"
                )
            return text
        number = as_number(value, where)
        if not math.isfinite(number):
            raise InputError(f"{where}: expected a finite number, got {value!r}")
        if self.wrap and math.isfinite(self.minimum) and math.isfinite(self.maximum):
            span = self.maximum - self.minimum
            number = self.minimum + (number - self.minimum) % span
        elif not self.minimum <= number <= self.maximum:
            raise InputError(
                f"{where}: {number:g} is outside the range {self.minimum:g} to {self.maximum:g}"
            )
        if self.kind == "int":
            number = float(round(number))
        return number

    def step(self, value: float, increments: float) -> float:
        """``value + increments * increment``, wrapped or clamped to the range."""
        number = value + increments * self.increment
        if self.wrap and math.isfinite(self.minimum) and math.isfinite(self.maximum):
            span = self.maximum - self.minimum
            return self.minimum + (number - self.minimum) % span
        return min(max(number, self.minimum), self.maximum)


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

    def parameter(self, name: str) -> Parameter:
        """The parameter called ``name``; InputError lists the sheet's parameters."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise InputError(
            f"sheet {self.name!r} has no parameter {name!r}; "
            f"its parameters are {', '.join(p.name for p in self.parameters)}"
        )

    def defaults(self) -> dict[str, ParamValue]:
        """Parameter name -> default value."""
        return {p.name: p.default for p in self.parameters}

    def resolve(self, values: Mapping[str, object] | None = None) -> dict[str, ParamValue]:
        """Defaults overridden by ``values``, each checked; unknown names are refused."""
        params = self.defaults()
        for name, value in (values or {}).items():
            params[name] = self.parameter(name).coerce(value)
        return params

    def draw(self, values: Mapping[str, object] | None = None) -> Drawing:
        """Draw the sheet for these parameter values (defaults for the rest); the
        drawing's ``source`` names the sheet and the values that differ from the
        defaults."""
        params = self.resolve(values)
        drawing = self.draw_function(params)
        defaults = self.defaults()
        changed = tuple((k, v) for k, v in params.items() if v != defaults.get(k))
        return replace(drawing, source=(self.name, changed))
