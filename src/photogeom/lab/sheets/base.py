"""A lab sheet: a parameter declaration and a pure ``draw(params) -> Drawing``.

The app builds its controls from :attr:`Sheet.parameters`; ``photogeom render`` and
``animate``, the notebooks and the tests use the same declaration. Parameter values are
floats for "float" and "int" parameters, strings for "choice" and bools for "bool", in the
units that :attr:`Parameter.unit` names (degrees at this edge; radians in the core).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing

__all__ = ["INCREMENT_LIMITS", "ParamValue", "Parameter", "Sheet"]

ParamValue = float | str | bool
#: The W macro multiplies the increment by 10, Shift+W divides it, never outside these.
INCREMENT_LIMITS = (0.001, 1000.0)


@dataclass(frozen=True)
class Parameter:
    """One parameter of a sheet.

    ``increment`` is what one press of Q adds; ``wrap`` makes the value cyclic over
    [minimum, maximum) (angles); otherwise values are clamped to the range.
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
        if isinstance(value, bool):
            raise InputError(f"{where}: expected a number, got {value!r}")
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InputError(f"{where}: expected a number, got {value!r}") from None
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
    """A lab sheet. ``order`` sorts the sheets in the lab's menu."""

    name: str
    title: str
    summary: str
    parameters: tuple[Parameter, ...]
    draw_function: Callable[[Mapping[str, ParamValue]], Drawing]
    order: int = 100

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise InputError(
            f"sheet {self.name!r} has no parameter {name!r}; "
            f"its parameters are {', '.join(p.name for p in self.parameters)}"
        )

    def defaults(self) -> dict[str, ParamValue]:
        return {p.name: p.default for p in self.parameters}

    def resolve(self, values: Mapping[str, object] | None = None) -> dict[str, ParamValue]:
        """Defaults overridden by ``values``, each checked; unknown names are refused."""
        params = self.defaults()
        for name, value in (values or {}).items():
            params[name] = self.parameter(name).coerce(value)
        return params

    def draw(self, values: Mapping[str, object] | None = None) -> Drawing:
        """Draw the sheet for these parameter values (defaults for the rest)."""
        return self.draw_function(self.resolve(values))
