"""Known shape parameters of the parallelogram as conditions on the image and the focal
length: van den Heuvel (1997), eq. (17) (any ratio of two segments) and eq. (18) (a known
angle at P1, 90 degrees for a rectangle, eqs. 19-20).

A parallelogram has two shape parameters (a ratio and an angle), so at most two shape
conditions are independent. Its six segments are four distinct lengths: ``P3P4 = P1P2``
and ``P4P1 = P2P3`` (opposite sides), and the diagonals ``P1P3`` and ``P2P4``; a ratio
naming two equal segments is refused, and two conditions naming the same pair twice too.

Every condition is a complex-analytic function of the corners (..., 4, 2) in the photo
frame and c, zero when the condition holds, scale-free (the model of step 1, eqs. 4-5, is
at arbitrary scale):

- an angle ``a`` at P1: ``cos(P1P2, P1P4) - cos(a)`` (eq. 18);
- a ratio ``r`` of segments ``s_n / s_d``: ``ln(|s_n| / |s_d|) - ln r`` (eq. 17).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import quote
from photogeom.errors import InputError
from photogeom.parallelogram._step1 import _ratios_2d

__all__ = [
    "SEGMENT_NAMES",
    "SHAPE_CHOICES",
    "SHAPE_FIELDS",
    "CornerConditions",
    "ShapeCondition",
    "ShapeSpec",
    "condition_values",
    "model_condition_values",
    "parse_shape_spec",
]

#: The six segments a ``segment_ratio`` may name (either order of the corners).
SEGMENT_NAMES = ("P1P2", "P2P3", "P3P4", "P4P1", "P1P3", "P2P4")
#: The valid spellings of ``shape``.
SHAPE_CHOICES = (
    "parallelogram",
    "rectangle",
    '{"width_height_ratio": r}',
    '{"angle_deg": a}',
    '{"segment_ratio": {"numerator": s, "denominator": s, "value": r}}',
)
#: The fields of a ``shape`` object.
SHAPE_FIELDS = ("width_height_ratio", "angle_deg", "segment_ratio")
#: The segment each name stands for in a parallelogram: opposite sides are equal.
_CANONICAL = {"P1P2": "P1P2", "P3P4": "P1P2", "P2P3": "P2P3", "P4P1": "P2P3"}
_CANONICAL |= {"P1P3": "P1P3", "P2P4": "P2P4"}
#: The corners (0-based, from, to) of each canonical segment in the model.
_ENDS = {"P1P2": (0, 1), "P2P3": (1, 2), "P1P3": (0, 2), "P2P4": (1, 3)}
_MAX_RATIO = 1e6


@dataclass(frozen=True)
class ShapeCondition:
    """One known shape parameter: ``kind`` "angle" (``value`` the angle in degrees) or
    "ratio" (``numerator``/``denominator`` canonical segment names, ``value`` the ratio)."""

    kind: str
    value: float
    numerator: str = ""
    denominator: str = ""

    @property
    def name(self) -> str:
        """How the condition is named in outputs and messages."""
        if self.kind == "angle":
            return f"angle_deg = {self.value:g}"
        return f"{self.numerator}/{self.denominator} = {self.value:g}"


@dataclass(frozen=True)
class ShapeSpec:
    """The parsed ``shape``: its conditions and the legacy kind ("parallelogram",
    "rectangle", "ratio" for a width/height ratio alone, "general" for any other)."""

    kind: str
    conditions: tuple[ShapeCondition, ...]

    @property
    def ratio(self) -> float | None:
        """The width/height ratio of kind "ratio"."""
        return self.conditions[0].value if self.kind == "ratio" else None


def _number(value: object, name: str, low: float, high: float) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not ok or not low <= float(value) <= high:  # type: ignore[arg-type]
        what = "an angle in degrees" if name == "angle_deg" else "a positive number"
        raise InputError(
            f"shape: {name}: expected {what}, got {quote(value)} (from {low:g} to {high:g})"
        )
    return float(value)  # type: ignore[arg-type]


def _segment(name: object, where: str) -> str:
    if isinstance(name, str):
        key = name if name in _CANONICAL else name[2:] + name[:2]
        if key in _CANONICAL:
            return _CANONICAL[key]
    raise InputError(
        f"shape: segment_ratio.{where}: expected one of {', '.join(SEGMENT_NAMES)}, "
        f"got {quote(name)}"
    )


def _segment_ratio(value: object) -> ShapeCondition:
    if not isinstance(value, Mapping) or set(value) != {"numerator", "denominator", "value"}:
        raise InputError(
            "shape: segment_ratio: expected an object with numerator, denominator and value, "
            f"got {quote(value)}"
        )
    num = _segment(value["numerator"], "numerator")
    den = _segment(value["denominator"], "denominator")
    if num == den:
        raise InputError(
            f"shape: segment_ratio: {value['numerator']} and {value['denominator']} are equal "
            "in every parallelogram (P3P4 = P1P2, P4P1 = P2P3), so their ratio is always 1"
        )
    r = _number(value["value"], "segment_ratio.value", 1.0 / _MAX_RATIO, _MAX_RATIO)
    return ShapeCondition("ratio", r, num, den)


def _conditions_of(shape: Mapping[object, object]) -> list[ShapeCondition]:
    unknown = [k for k in shape if k not in SHAPE_FIELDS]
    if unknown or not shape:
        raise InputError(
            f"shape: unknown field {quote(unknown[0] if unknown else '')}; valid fields are "
            f"{', '.join(SHAPE_FIELDS)}"
        )
    out = []
    if "width_height_ratio" in shape:
        r = _number(shape["width_height_ratio"], "width_height_ratio", 1e-6, 1e6)
        out.append(ShapeCondition("ratio", r, "P1P2", "P2P3"))
    if "angle_deg" in shape:
        out.append(
            ShapeCondition("angle", _number(shape["angle_deg"], "angle_deg", 1e-6, 180.0 - 1e-6))
        )
    ratios = shape.get("segment_ratio")
    if ratios is not None:
        items = ratios if isinstance(ratios, Sequence) and not isinstance(ratios, str) else [ratios]
        out.extend(_segment_ratio(item) for item in items)
    return out


def _check_independent(conditions: Sequence[ShapeCondition]) -> None:
    pairs = [frozenset((c.numerator, c.denominator)) for c in conditions if c.kind == "ratio"]
    if len(set(pairs)) < len(pairs):
        raise InputError("shape: the same ratio of segments is given twice")
    if len(conditions) > 2:
        raise InputError(
            f"shape: {len(conditions)} conditions given, but a parallelogram has two shape "
            "parameters (a ratio and an angle): at most two are independent"
        )


def parse_shape_spec(shape: object) -> ShapeSpec:
    """``shape`` (as orient_parallelogram takes it) -> :class:`ShapeSpec`.

    Examples
    --------
    >>> from photogeom.parallelogram._shape_conditions import parse_shape_spec
    >>> spec = parse_shape_spec({"width_height_ratio": 1.5, "angle_deg": 80})
    >>> spec.kind, [c.name for c in spec.conditions]
    ('general', ['P1P2/P2P3 = 1.5', 'angle_deg = 80'])
    >>> parse_shape_spec({"angle_deg": 90}).kind
    'rectangle'
    >>> ratio = {"numerator": "P3P4", "denominator": "P1P2", "value": 1}
    >>> parse_shape_spec({"segment_ratio": ratio})
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: shape: segment_ratio: P3P4 and P1P2 are equal in every parallelogram (P3P4 = P1P2, P4P1 = P2P3), so their ratio is always 1
    """  # noqa: E501
    if shape == "parallelogram":
        return ShapeSpec("parallelogram", ())
    if shape == "rectangle":
        return ShapeSpec("rectangle", (ShapeCondition("angle", 90.0),))
    if isinstance(shape, str):
        raise InputError(
            f"shape: unknown value {quote(shape)}; valid choices are {', '.join(SHAPE_CHOICES)}"
        )
    if not isinstance(shape, Mapping):
        raise InputError(f"shape: expected one of {', '.join(SHAPE_CHOICES)}, got {quote(shape)}")
    conditions = _conditions_of(shape)
    _check_independent(conditions)
    if len(conditions) == 1 and conditions[0] == ShapeCondition("angle", 90.0):
        return ShapeSpec("rectangle", tuple(conditions))
    if set(shape) == {"width_height_ratio"}:
        return ShapeSpec("ratio", tuple(conditions))
    return ShapeSpec("general", tuple(conditions))


def _model(xy: NDArray, c: NDArray) -> NDArray:
    """The model of step 1 (eqs. 4, 5) at arbitrary scale, (..., 4, 3), complex-safe."""
    C = _ratios_2d(xy)
    h = np.concatenate([xy, -np.broadcast_to(c[..., None, None], (*xy.shape[:-1], 1))], -1)
    return C[..., None] * h


def _norm(v: NDArray) -> NDArray:
    return np.sqrt(np.sum(v * v, axis=-1))


def condition_values(xy: NDArray, c: NDArray, conditions: Sequence[ShapeCondition]) -> NDArray:
    """The misclosures (..., k) of the shape conditions at corners (..., 4, 2) and focal
    length c (...); complex-safe (for the complex-step derivatives).

    Examples
    --------
    >>> from photogeom.parallelogram._shape_conditions import condition_values, parse_shape_spec
    >>> xy = np.array([[-80, -60], [90, -50], [70, 70], [-60, 50.0]])
    >>> spec = parse_shape_spec("rectangle")
    >>> np.round(condition_values(xy, np.array(257.13704847), spec.conditions), 6)
    array([0.])
    """
    return model_condition_values(_model(xy, c), conditions)


def model_condition_values(model: NDArray, conditions: Sequence[ShapeCondition]) -> NDArray:
    """The misclosures (..., k) of the shape conditions on points (..., 4, 3) of any scale
    (the model of step 1, or object points)."""
    m = model
    out = []
    for cond in conditions:
        if cond.kind == "angle":
            u, v = m[..., 1, :] - m[..., 0, :], m[..., 3, :] - m[..., 0, :]
            cos = np.sum(u * v, axis=-1) / (_norm(u) * _norm(v))
            out.append(cos - math.cos(math.radians(cond.value)))  # eq. (18)
        else:
            a, b = _ENDS[cond.numerator], _ENDS[cond.denominator]
            sn = m[..., a[1], :] - m[..., a[0], :]
            sd = m[..., b[1], :] - m[..., b[0], :]
            out.append(
                0.5 * np.log(np.sum(sn * sn, -1) / np.sum(sd * sd, -1)) - math.log(cond.value)
            )
    return np.stack(out, axis=-1)


class CornerConditions:
    """The shape conditions on corners obs (..., 8) (photo frame) as
    :func:`~photogeom.parallelogram._focal_conditions.solve_conditions` takes them, with
    their linearisation at many focal lengths at once.

    Every segment of the model (eqs. 4-5) is ``s = (p, c z)``, p and z functions of the
    corners alone (the ratios C_i do not depend on c), so every inner product of two
    segments is ``s.t = P + c^2 Q``: P, Q and their derivatives by the corners come from
    one complex step per corner, and the conditions (eqs. 17-18) and their derivatives at
    any c are algebra on them.

    Examples
    --------
    >>> from photogeom.parallelogram._shape_conditions import CornerConditions, parse_shape_spec
    >>> rect = CornerConditions(parse_shape_spec("rectangle").conditions)
    >>> xy = np.array([[-80, -60, 90, -50, 70, 70, -60, 50.0]])
    >>> g, B, A = rect.linearise(xy, np.log([[257.13704847]]), ())
    >>> np.round(g[0, 0], 6), B.shape
    (array([0.]), (1, 1, 1, 8))
    """

    def __init__(self, conditions: Sequence[ShapeCondition]) -> None:
        self.conditions = tuple(conditions)

    def __call__(self, obs: NDArray, c: NDArray) -> NDArray:
        """The misclosures (..., k) at focal lengths c (...); complex-safe."""
        return condition_values(obs.reshape(*obs.shape[:-1], 4, 2), c, self.conditions)

    def linearise(
        self, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...] = ()
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Misclosures g (n, G, k), B = dg/dx (n, G, k, 8) and A = dg/dt (n, G, k) at the
        corners obs (n, 8) and ``t = ln c`` (n, G)."""
        P, Q, E = self._products(obs)
        c2 = np.exp(2.0 * t)
        g, terms = self._conditions_at(P, Q, c2)
        A = np.empty_like(g)
        coef = np.zeros((*t.shape, len(terms), E.shape[1]))
        for k, products in enumerate(terms):
            A[..., k] = sum(2.0 * w * (c2 * Q[:, i, None]) for i, w in products)
            for i, w in products:  # d(P + c^2 Q)/dx = dP/dx + c^2 dQ/dx
                coef[..., k, 2 * i], coef[..., k, 2 * i + 1] = w, w * c2
        B = (coef.reshape(obs.shape[0], -1, E.shape[1]) @ E).reshape(*coef.shape[:-1], -1)
        return g, B, A

    def grid(
        self, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...] = ()
    ) -> tuple[FloatArray, FloatArray]:
        """Misclosures (n, G, k) and ``M = B B^T`` (n, G, k, k) at obs (n, 8), t (n, G),
        without B: from the inner products of the directions dP/dx, dQ/dx per row."""
        P, Q, E = self._products(obs)
        G = E @ np.swapaxes(E, -1, -2)
        c2 = np.exp(2.0 * t)
        g, terms = self._conditions_at(P, Q, c2)
        cache: dict[tuple[int, int], FloatArray] = {}

        def product(i: int, j: int) -> FloatArray:  # d(P_i + c^2 Q_i)/dx . d(P_j + c^2 Q_j)/dx
            key = (min(i, j), max(i, j))
            if key not in cache:
                a, b = 2 * key[0], 2 * key[1]
                mixed = G[:, a, b + 1, None] + G[:, a + 1, b, None]
                cache[key] = G[:, a, b, None] + c2 * (mixed + c2 * G[:, a + 1, b + 1, None])
            return cache[key]

        M = np.empty((*t.shape, len(terms), len(terms)))
        for k, row in enumerate(terms):
            for k2, col in enumerate(terms):
                M[..., k, k2] = sum(wi * wj * product(i, j) for i, wi in row for j, wj in col)
        return g, M

    def _products(self, obs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """P, Q (n, p) of the p inner products of segments the conditions are made of (in
        their order) and their derivatives E (n, 2 p, 8): rows dP_j/dx, dQ_j/dx."""
        n, m = obs.shape
        xy = (obs[:, None, :] + 1j * _STEP * np.eye(m)).reshape(n, m, 4, 2)
        C = _ratios_2d(xy)
        p, z = C[..., None] * xy, -C  # the model point i is (p_i, c z_i)
        P, Q, E = [], [], []
        for s1, s2 in (pair for cond in self.conditions for pair in _pairs_of(cond)):
            a, b = _segment_vectors(p, z, s1), _segment_vectors(p, z, s2)
            dot, zz = np.sum(a[0] * b[0], -1), a[1] * b[1]
            P.append(dot.real[:, 0])
            Q.append(zz.real[:, 0])
            E += [dot.imag / _STEP, zz.imag / _STEP]
        return np.stack(P, -1), np.stack(Q, -1), np.stack(E, 1)

    def _conditions_at(
        self, P: FloatArray, Q: FloatArray, c2: FloatArray
    ) -> tuple[FloatArray, list[list[tuple[int, FloatArray]]]]:
        """g (n, G, k) at c^2 (n, G), and per condition its products (index, dg/d(product))."""
        g = np.empty((*c2.shape, len(self.conditions)))
        terms, start = [], 0
        for k, cond in enumerate(self.conditions):
            index = range(start, start + len(_pairs_of(cond)))
            start = index.stop
            g[..., k], weights = _condition_of(
                cond, [P[:, i, None] + c2 * Q[:, i, None] for i in index]
            )
            terms.append(list(zip(index, weights, strict=True)))
        return g, terms


#: The complex step of the derivatives by the corners.
_STEP = 1e-30


def _pairs_of(cond: ShapeCondition) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The inner products of segments (from, to) a condition is made of."""
    if cond.kind == "angle":
        u, v = (0, 1), (0, 3)
        return [(u, v), (u, u), (v, v)]
    sn, sd = _ENDS[cond.numerator], _ENDS[cond.denominator]
    return [(sn, sn), (sd, sd)]


def _segment_vectors(p: NDArray, z: NDArray, ends: tuple[int, int]) -> tuple[NDArray, NDArray]:
    return p[..., ends[1], :] - p[..., ends[0], :], z[..., ends[1]] - z[..., ends[0]]


def _condition_of(
    cond: ShapeCondition, prods: list[FloatArray]
) -> tuple[FloatArray, list[FloatArray]]:
    """The misclosure of a condition from its inner products, and its derivatives by them."""
    if cond.kind == "angle":  # eq. (18)
        uv, uu, vv = prods
        root = np.sqrt(uu * vv)
        cos = uv / root
        return cos - math.cos(math.radians(cond.value)), [
            1.0 / root,
            -0.5 * cos / uu,
            -0.5 * cos / vv,
        ]
    nn, dd = prods  # eq. (17)
    return 0.5 * np.log(nn / dd) - math.log(cond.value), [0.5 / nn, -0.5 / dd]
