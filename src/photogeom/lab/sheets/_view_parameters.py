"""The view group of parameters of every sheet with an overview (Grabmaier's view camera,
see :mod:`photogeom.lab.sheets.viewing`, which exports these names), and the key of the
values that are not of the view.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

from photogeom.errors import InputError
from photogeom.lab.sheets.base import Parameter, ParamValue

__all__ = ["VIEW_GROUP", "VIEW_NAMES", "anaglyph_parameters", "model_key", "view_parameters"]

VIEW_GROUP = "view"


# --- sheet parameters (degrees at this edge) ------------------------------------------
def _angle(name: str, label: str, default: float) -> Parameter:
    """A view angle: degrees, wrapping over [-180, 180), 5 degrees a step."""
    return Parameter(name, label, default, "deg", -180.0, 180.0, 5.0, group=VIEW_GROUP, wrap=True)


#: The view group without the anaglyph parameters (see :func:`view_parameters`).
_VIEW = (
    Parameter(
        "view_u",
        "M: U offset",
        0.0,
        "m",
        -1e6,
        1e6,
        10.0,
        group=VIEW_GROUP,
        help="View point M = object centre + (U, V, W) offset.",
    ),
    Parameter("view_v", "M: V offset", 0.0, "m", -1e6, 1e6, 10.0, group=VIEW_GROUP),
    Parameter("view_w", "M: W offset", 0.0, "m", -1e6, 1e6, 10.0, group=VIEW_GROUP),
    Parameter(
        "view_distance",
        "object distance D",
        2.5,
        "x object size",
        0.1,
        100.0,
        0.1,
        group=VIEW_GROUP,
        help="D = this times the object's size; changes the perspective, not "
        "the size of the image at M.",
    ),
    Parameter(
        "view_size",
        "image scale s (image size of the object)",
        100.0,
        "mm",
        1.0,
        5000.0,
        5.0,
        group=VIEW_GROUP,
        help="s = this / object size; principal distance c = s * D.",
    ),
    Parameter("view_xm", "x_m (image of M)", 0.0, "mm", -1000.0, 1000.0, 5.0, group=VIEW_GROUP),
    Parameter("view_ym", "y_m (image of M)", 0.0, "mm", -1000.0, 1000.0, 5.0, group=VIEW_GROUP),
    _angle("view_kappa", "kappa (turn about the vertical)", 30.0),
    _angle("view_omega", "omega (inclination, < 0 looks down)", -25.0),
    _angle("view_phi", "phi (turn about the viewing axis)", 0.0),
    Parameter(
        "clip",
        "clip at the critical plane",
        True,
        kind="bool",
        group=VIEW_GROUP,
        help="Off shows the unclipped mathematics: false long lines.",
    ),
)


def view_parameters(**defaults: ParamValue) -> tuple[Parameter, ...]:
    """The view group of parameters, with the anaglyph ones; ``defaults`` override any
    default by parameter name (e.g. ``view_parameters(view_kappa=40.0, view_omega=-35.0)``).

    Names: ``view_u``, ``view_v``, ``view_w`` (M as offset from the object's centre, m),
    ``view_distance`` (D in object sizes), ``view_size`` (image size of the object, mm:
    s = view_size / object size), ``view_xm``, ``view_ym`` (mm), ``view_kappa``,
    ``view_omega``, ``view_phi`` (degrees, wrapping), ``clip``, and those of
    :func:`anaglyph_parameters`.

    Examples
    --------
    >>> from photogeom.lab.sheets.viewing import view_parameters
    >>> params = view_parameters(view_kappa=40.0)
    >>> [p.name for p in params][:4], params[7].name, params[7].default
    (['view_u', 'view_v', 'view_w', 'view_distance'], 'view_kappa', 40.0)
    """
    return _with_defaults((*_VIEW, *anaglyph_parameters()), defaults)


def model_key(params: Mapping[str, ParamValue]) -> tuple[tuple[str, ParamValue], ...]:
    """The parameter values that are not of the view group, as a hashable key: what a
    sheet's 3-D model depends on, so that it can be kept (a small ``lru_cache``) while
    only the view moves.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.viewing import model_key
    >>> params = get_sheet("perspective").resolve()
    >>> model_key(params) == model_key({**params, "view_kappa": 75.0})
    True
    >>> model_key({"scene": "box", "view_kappa": 10.0})
    (('scene', 'box'),)
    """
    return tuple(sorted((k, v) for k, v in params.items() if k not in VIEW_NAMES))


def anaglyph_parameters(**defaults: ParamValue) -> tuple[Parameter, ...]:
    """``anaglyph`` (bool) and ``eye_base`` (% of D), part of the view group.

    Examples
    --------
    >>> from photogeom.lab.sheets.viewing import anaglyph_parameters
    >>> [(p.name, p.default) for p in anaglyph_parameters()]
    [('anaglyph', False), ('eye_base', 6.0), ('glasses', 'red lens left')]
    """
    params = (
        Parameter("anaglyph", "anaglyph (red-cyan glasses)", False, kind="bool", group=VIEW_GROUP),
        Parameter(
            "eye_base",
            "eye base",
            6.0,
            "% of D",
            0.0,
            50.0,
            1.0,
            group=VIEW_GROUP,
            help="Separation of the two view cameras along the image x axis.",
        ),
        Parameter(
            "glasses",
            "anaglyph glasses",
            "red lens left",
            kind="choice",
            choices=("red lens left", "red lens right"),
            group=VIEW_GROUP,
            help="Which eye has the red lens; each eye sees the lines of the other "
            "colour, so its picture is drawn in the colour of the other lens.",
        ),
    )
    return _with_defaults(params, defaults)


def _with_defaults(
    params: tuple[Parameter, ...], defaults: Mapping[str, ParamValue]
) -> tuple[Parameter, ...]:
    names = {p.name for p in params}
    unknown = sorted(set(defaults) - names)
    if unknown:
        raise InputError(
            f"view parameters: unknown name {unknown[0]!r}; they are {', '.join(sorted(names))}"
        )
    out = []
    for p in params:
        if p.name in defaults:
            p = replace(p, default=p.coerce(defaults[p.name]))
        out.append(p)
    return tuple(out)


#: The names of the view group's parameters (:func:`view_parameters`).
VIEW_NAMES = frozenset(p.name for p in (*_VIEW, *anaglyph_parameters()))
