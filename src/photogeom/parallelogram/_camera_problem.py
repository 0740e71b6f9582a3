"""The input of :func:`~photogeom.parallelogram._camera.orient_camera`: several
parallelograms seen in one image, validated once for the API and the JSON.

Each parallelogram gives its corners (``image_points``), its four sides (``sides``) or
lines alone (``lines``: the first two segments of each direction then stand for the sides,
P1P2 and P4P3 of direction 1, P1P4 and P2P3 of direction 2), plus any number of further
segments parallel to P1 -> P2 (``direction_1``) and P1 -> P4 (``direction_2``); its
``shape``; its ``object_points`` in the one object frame of all of them (NaN / null:
unknown). The camera fields (``frame``, ``principal_point``, ``focal_length``) are shared
and given once, at the top.

Internally every image measurement is held in one frame, u right and v down (the pixel
frame; a photo-frame input (x, y) is held as (x, -y)), so that one projection serves both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array, quote
from photogeom.errors import InputError
from photogeom.parallelogram._lines import check_segments
from photogeom.parallelogram._problem import check_alpha, check_fields, check_frame, check_refine
from photogeom.parallelogram._scale import KnownDistance, parse_known_distance

__all__ = [
    "AXES",
    "CAMERA_FIELDS",
    "ITEM_FIELDS",
    "PLANES",
    "SEGMENT_NAMES",
    "CameraProblem",
    "Condition",
    "Item",
    "check_known_distances",
    "check_plane_against_points",
    "parse_axis_lines",
    "parse_camera_problem",
    "parse_item",
    "parse_shape_conditions",
]

#: The top-level fields of a camera problem (= the keywords of orient_camera).
CAMERA_FIELDS = (
    "parallelograms",
    "axis_lines",
    "frame",
    "principal_point",
    "focal_length",
    "sigma",
    "alpha",
    "refine",
)
#: The fields of one item of ``parallelograms``.
ITEM_FIELDS = (
    "image_points",
    "sides",
    "lines",
    "shape",
    "object_points",
    "known_distance",
    "plane",
)
#: The object frame's axes, as ``axis_lines`` names them.
AXES = ("x", "y", "z")
#: A parallelogram's ``plane``: the axes of P1 -> P2 and of P1 -> P4 (indices into AXES).
PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
#: The six segments between corners that a ``segment_ratio`` may name.
SEGMENT_NAMES = ("P1P2", "P1P3", "P1P4", "P2P3", "P2P4", "P3P4")
_SHAPE_KEYS = ("width_height_ratio", "angle_deg", "segment_ratio")
_SHARED = ("frame", "principal_point", "focal_length", "sigma")
MAX_ITEMS = 64
MAX_SEGMENTS = 1000
#: Relative disagreement of a known distance with the object points that is refused.
KNOWN_DISTANCE_AGREEMENT = 1e-3
MIN_DISTANCE, MAX_DISTANCE = 1e-6, 1e9  # a known distance beyond these is a unit error


@dataclass(frozen=True)
class Condition:
    """One known shape parameter of a parallelogram (van den Heuvel 1997, eqs. 17-18).

    ``kind`` "angle": the angle at P1 is ``value`` radians; "ratio": the segment
    ``|Pi Pj| / |Pk Pl|`` (corner numbers 0..3 in ``segments``) is ``value``.
    """

    kind: str
    value: float
    segments: tuple[tuple[int, int], tuple[int, int]] = ((0, 1), (0, 3))


@dataclass(frozen=True)
class Item:
    """One parallelogram, its measurements in the internal frame (u right, v down)."""

    index: int
    corners: FloatArray | None  # (4, 2), measured corners
    sides: FloatArray | None  # (4, 4), segments on P1P2, P2P3, P3P4, P4P1
    lines: tuple[FloatArray, FloatArray]  # further segments of direction 1 and 2, (n, 4)
    conditions: tuple[Condition, ...]
    object_points: FloatArray | None  # (4, 3), NaN unknown
    from_lines: bool = False  # the sides are the first two lines of each direction
    known_distance: KnownDistance | None = None  # (i, j, d): |P_i P_j| = d, corners 0..3
    plane: tuple[int, int] | None = None  # the axes of P1 -> P2 and P1 -> P4 (PLANES)

    @property
    def name(self) -> str:
        """``parallelograms[k]``, as messages name it."""
        return f"parallelograms[{self.index}]"

    @property
    def known(self) -> int:
        """The number of known object coordinates."""
        if self.object_points is None:
            return 0
        return int(np.isfinite(self.object_points).sum())


_NO_SEGMENTS = np.zeros((0, 4))


@dataclass(frozen=True)
class CameraProblem:
    """The validated arguments of orient_camera."""

    items: tuple[Item, ...]
    frame: str
    principal_point: FloatArray | None  # internal frame; None: "estimate"
    focal_length: float | None
    sigma: float
    alpha: float
    refine: bool
    warnings: list[str] = field(default_factory=list)
    #: Segments (n, 4) of object lines parallel to the object frame's X, Y and Z axes.
    axis_lines: tuple[FloatArray, ...] = (_NO_SEGMENTS, _NO_SEGMENTS, _NO_SEGMENTS)

    @property
    def estimate_principal_point(self) -> bool:
        """True when the principal point is an unknown of the adjustment."""
        return self.principal_point is None

    @property
    def has_axes(self) -> bool:
        """True when the object frame's axes are observed: axis_lines or a plane."""
        return any(len(s) for s in self.axis_lines) or any(it.plane for it in self.items)


def _number(value: object, name: str, low: float = -math.inf, high: float = math.inf) -> float:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    try:
        v = float(value) if ok else math.nan  # type: ignore[arg-type]
    except OverflowError:
        v = math.nan
    if not (math.isfinite(v) and low <= v <= high):
        raise InputError(f"{name}: expected a number from {low:g} to {high:g}, got {quote(value)}")
    return v


def parse_shape_conditions(shape: object, name: str) -> tuple[Condition, ...]:
    """``shape`` -> its conditions: "parallelogram" (none), "rectangle" (90 degrees), or a
    mapping of any of ``width_height_ratio``, ``angle_deg``, ``segment_ratio``.

    Examples
    --------
    >>> from photogeom.parallelogram._camera_problem import parse_shape_conditions
    >>> [c.kind for c in parse_shape_conditions({"width_height_ratio": 2, "angle_deg": 90}, "s")]
    ['ratio', 'angle']
    >>> parse_shape_conditions("square", "shape")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: shape: unknown value 'square'; valid choices are parallelogram, rectangle, or an object of width_height_ratio, angle_deg, segment_ratio
    """  # noqa: E501
    choices = "parallelogram, rectangle, or an object of " + ", ".join(_SHAPE_KEYS)
    if shape == "parallelogram":
        return ()
    if shape == "rectangle":
        return (Condition("angle", math.pi / 2),)
    if not isinstance(shape, Mapping) or not shape:
        raise InputError(f"{name}: unknown value {quote(shape)}; valid choices are {choices}")
    check_fields(shape, _SHAPE_KEYS, name)
    out = []
    if "width_height_ratio" in shape:
        r = _number(shape["width_height_ratio"], f"{name}.width_height_ratio", 1e-6, 1e6)
        out.append(Condition("ratio", r))
    if "angle_deg" in shape:
        a = _number(shape["angle_deg"], f"{name}.angle_deg", 1.0, 179.0)
        out.append(Condition("angle", math.radians(a)))
    if "segment_ratio" in shape:
        out.append(_segment_ratio(shape["segment_ratio"], f"{name}.segment_ratio"))
    return tuple(out)


def _segment_ratio(spec: object, name: str) -> Condition:
    if not isinstance(spec, Mapping) or set(spec) - {"numerator", "denominator", "value"}:
        raise InputError(f"{name}: expected {{numerator, denominator, value}}, got {quote(spec)}")
    ends = []
    for part in ("numerator", "denominator"):
        seg = spec.get(part)
        if seg not in SEGMENT_NAMES:
            raise InputError(
                f"{name}.{part}: unknown value {quote(seg)}; valid choices are "
                + ", ".join(SEGMENT_NAMES)
            )
        ends.append((int(seg[1]) - 1, int(seg[3]) - 1))
    if ends[0] == ends[1]:
        raise InputError(f"{name}: numerator and denominator are the same segment")
    value = _number(spec.get("value"), f"{name}.value", 1e-6, 1e6)
    return Condition("ratio", value, (ends[0], ends[1]))


def _to_internal(a: FloatArray, frame: str) -> FloatArray:
    """Points (..., 2k) as [u, v, ...] (pixel) or [x, y, ...] (photo, y flipped)."""
    if frame == "pixel":
        return a
    out = a.copy()
    out[..., 1::2] *= -1.0
    return out


def parse_item(data: object, index: int, frame: str) -> Item:
    """One item of ``parallelograms``, checked; its measurements in the internal frame."""
    name = f"parallelograms[{index}]"
    if not isinstance(data, Mapping):
        raise InputError(f"{name}: expected an object with image_points, sides or lines")
    for key in _SHARED:
        if key in data:
            raise InputError(
                f"{name}.{key}: the camera fields ({', '.join(_SHARED)}) are shared by all "
                "parallelograms: give them once, at the top"
            )
    check_fields(data, ITEM_FIELDS, name)
    corners = sides = None
    if data.get("image_points") is not None and data.get("sides") is not None:
        raise InputError(f"{name}: give image_points or sides, not both")
    if data.get("image_points") is not None:
        corners = _exact(data["image_points"], f"{name}.image_points", (4, 2))
        corners = _to_internal(corners, frame)
    if data.get("sides") is not None:
        raw = _plain(data["sides"], f"{name}.sides")
        sides = _to_internal(check_segments(raw, f"{name}.sides", minimum=4), frame)
        if sides.shape != (4, 4):
            raise InputError(f"{name}.sides: expected four segments, got shape {sides.shape}")
    lines = _lines(
        data.get("lines"), f"{name}.lines", frame, need=corners is None and sides is None
    )
    from_lines = corners is None and sides is None
    if from_lines:
        d1, d2 = lines
        sides = np.stack([d1[0], d2[1], d1[1], d2[0]])
        lines = (d1[2:], d2[2:])
    conditions = parse_shape_conditions(data.get("shape", "parallelogram"), f"{name}.shape")
    if from_lines and any(c.kind == "ratio" for c in conditions):
        raise InputError(
            f"{name}.shape: a ratio of segments needs the corners (image_points or sides); "
            'with lines alone give "rectangle" or {"angle_deg": a}'
        )
    obj = None
    if data.get("object_points") is not None:
        obj = _exact(data["object_points"], f"{name}.object_points", (4, 3), nulls=True)
        if np.isinf(obj).any():
            raise InputError(f"{name}.object_points: contains inf (use null for unknown ones)")
    plane = _plane(data.get("plane"), f"{name}.plane")
    if plane is not None:
        conditions = _with_right_angle(conditions, name)
        if obj is not None:
            check_plane_against_points(plane, obj, name)
    known = None
    if data.get("known_distance") is not None:
        try:
            known = parse_known_distance(data["known_distance"])
        except InputError as exc:  # "known_distance...: ..." named inside its item
            raise InputError(f"{name}.{exc}") from None
        if not MIN_DISTANCE <= known[2] <= MAX_DISTANCE:
            raise InputError(
                f"{name}.known_distance.value: expected a distance from {MIN_DISTANCE:g} to "
                f"{MAX_DISTANCE:g} (object units), got {known[2]:g}"
            )
    return Item(index, corners, sides, lines, conditions, obj, from_lines, known, plane)


def _plane(value: object, name: str) -> tuple[int, int] | None:
    if value is None:
        return None
    if not isinstance(value, str) or value not in PLANES:
        raise InputError(
            f"{name}: unknown value {quote(value)}; valid choices are {', '.join(PLANES)}"
        )
    return PLANES[str(value)]


def _with_right_angle(conditions: tuple[Condition, ...], name: str) -> tuple[Condition, ...]:
    """A plane's sides run along two axes: the angle at P1 is a right angle (the shape
    condition is added if not given; the adjustment drops it as dependent)."""
    for cond in conditions:
        if cond.kind == "angle" and abs(cond.value - math.pi / 2) > 1e-12:
            raise InputError(
                f"{name}.plane: the sides of a plane parallelogram run along two axes, so its "
                f"angle at P1 is 90 deg, but its shape says {math.degrees(cond.value):g} deg"
            )
    if any(cond.kind == "angle" for cond in conditions):
        return conditions
    return (*conditions, Condition("angle", math.pi / 2))


def check_plane_against_points(plane: tuple[int, int], points: FloatArray, name: str) -> None:
    """Refuse object points that contradict a plane: along the side P1 -> P2 (and P4 -> P3)
    only the first axis's coordinate may change, along P1 -> P4 (and P2 -> P3) only the
    second's (checked where both coordinates are known, to 1e-6 of their size).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._camera_problem import check_plane_against_points
    >>> P = np.array([[0, 0, 0], [4, 0, 0], [4, 0.5, 3], [0, 0.5, 3.0]])
    >>> check_plane_against_points((0, 2), P, "parallelograms[1]")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: parallelograms[1].plane: "xz" says P1 -> P4 is parallel to the z axis, but the object_points of P1 and P4 differ in y (0 and 0.5); correct one of them
    """  # noqa: E501
    known = points[np.isfinite(points)]
    tol = 1e-6 * max(1.0, float(np.abs(known).max()) if known.size else 1.0)
    label = next(key for key, axes in PLANES.items() if axes == plane)
    for axis, pairs, corner in ((plane[0], ((0, 1), (3, 2)), 2), (plane[1], ((0, 3), (1, 2)), 4)):
        for i, j in pairs:
            for other in sorted({0, 1, 2} - {axis}):
                a, b = points[i, other], points[j, other]
                if np.isfinite(a) and np.isfinite(b) and abs(a - b) > tol:
                    raise InputError(
                        f'{name}.plane: "{label}" says P1 -> P{corner} is parallel to the '
                        f"{AXES[axis]} axis, but the object_points of P{i + 1} and P{j + 1} "
                        f"differ in {AXES[other]} ({a:g} and {b:g}); correct one of them"
                    )


def _lines(value: object, name: str, frame: str, *, need: bool) -> tuple[FloatArray, FloatArray]:
    empty = np.zeros((0, 4))
    if value is None:
        if need:
            raise InputError(f"{name.rsplit('.', 1)[0]}: give image_points, sides or lines")
        return empty, empty
    if not isinstance(value, Mapping):
        raise InputError(f"{name}: expected {{direction_1: [...], direction_2: [...]}}")
    check_fields(value, ("direction_1", "direction_2"), name)
    out = []
    for key in ("direction_1", "direction_2"):
        segs = value.get(key)
        segs = [] if segs is None else segs
        if not isinstance(segs, list | tuple | np.ndarray):
            raise InputError(
                f"{name}.{key}: expected a list of segments [u1, v1, u2, v2], got {quote(segs)}"
            )
        if need and len(segs) < 2:
            raise InputError(
                f"{name}.{key}: at least 2 segments are needed when lines alone give the "
                f"parallelogram, got {len(segs)}"
            )
        if len(segs) > MAX_SEGMENTS:
            raise InputError(f"{name}.{key}: at most {MAX_SEGMENTS} segments, got {len(segs)}")
        if not len(segs):
            out.append(empty)
            continue
        arr = check_segments(_plain(segs, f"{name}.{key}"), f"{name}.{key}")
        out.append(_to_internal(arr.reshape(-1, 4), frame))
    return out[0], out[1]


def _plain(value: object, name: str, *, nulls: bool = False) -> FloatArray:
    """Nested lists of numbers (null -> NaN with ``nulls``) as a float array."""

    def conv(v: object) -> object:
        if isinstance(v, list | tuple | np.ndarray):
            return [conv(x) for x in v]
        if v is None and nulls:
            return math.nan
        if isinstance(v, bool | str | bytes) or v is None:
            raise InputError(
                f"{name}: expected numbers{' or null' if nulls else ''}, got {quote(v)}"
            )
        return v

    try:
        return np.asarray(conv(value), dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: expected nested lists of numbers of equal lengths") from None


def _exact(value: object, name: str, shape: tuple[int, ...], *, nulls: bool = False) -> FloatArray:
    """Numbers of exactly ``shape``, finite (NaN allowed with ``nulls``)."""
    arr = as_array(_plain(value, name, nulls=nulls), name, shape, finite=not nulls)
    if arr.shape != shape:
        raise InputError(f"{name}: expected an array of shape {shape}, got shape {arr.shape}")
    return arr


def check_known_distances(items: Sequence[Item]) -> None:
    """Refuse a known distance that cannot scale anything or that contradicts the object
    points: without object points the scale of the object frame (the first
    parallelogram's plane frame) comes from the first parallelogram's known_distance; with
    both corners of a known distance given in object_points they must agree (to 1e-3)."""
    tied = any(item.known for item in items)
    for item in items:
        if item.known_distance is None:
            continue
        i, j, d = item.known_distance
        if not tied and item.index > 0 and items[0].known_distance is None:
            raise InputError(
                f"{item.name}.known_distance: without object points the object frame is the "
                "plane frame of parallelograms[0], so its scale needs a known_distance on "
                "parallelograms[0] first"
            )
        P = item.object_points
        if P is not None and np.isfinite(P[[i, j]]).all():
            given = float(np.linalg.norm(P[j] - P[i]))
            if abs(given - d) > KNOWN_DISTANCE_AGREEMENT * d:
                raise InputError(
                    f"{item.name}.known_distance: {d:g} between P{i + 1} and P{j + 1}, but "
                    f"its object points give {given:g}; remove one or correct it"
                )


def parse_camera_problem(
    parallelograms: Sequence[Mapping[str, Any]] = (),
    frame: str = "pixel",
    principal_point: ArrayLike | str | None = None,
    focal_length: float | None = None,
    sigma: float = 1.0,
    alpha: float = 0.05,
    refine: bool = True,
    axis_lines: Mapping[str, Any] | None = None,
) -> CameraProblem:
    """The arguments of orient_camera checked: an InputError naming the first bad field.

    Examples
    --------
    >>> from photogeom.parallelogram._camera_problem import parse_camera_problem
    >>> rect = {"image_points": [[100, 400], [700, 420], [760, 100], [80, 120]]}
    >>> problem = parse_camera_problem([rect], principal_point=[320, 240])
    >>> problem.items[0].name, problem.estimate_principal_point
    ('parallelograms[0]', False)
    >>> parse_camera_problem([{**rect, "frame": "photo"}], principal_point=[320, 240])
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: parallelograms[0].frame: the camera fields (frame, principal_point, focal_length, sigma) are shared by all parallelograms: give them once, at the top
    """  # noqa: E501
    frame = check_frame(frame)
    if isinstance(parallelograms, Mapping | str | bytes) or not isinstance(
        parallelograms, Sequence
    ):
        raise InputError("parallelograms: expected a list of parallelograms")
    axes = parse_axis_lines(axis_lines, frame)
    fewest = 0 if any(len(s) for s in axes) else 1
    if not fewest <= len(parallelograms) <= MAX_ITEMS:
        raise InputError(
            f"parallelograms: expected {fewest} to {MAX_ITEMS}, got {len(parallelograms)}"
            + (" (or give axis_lines)" if fewest else "")
        )
    items = tuple(parse_item(p, k, frame) for k, p in enumerate(parallelograms))
    check_known_distances(items)
    pp: FloatArray | None
    if isinstance(principal_point, str):
        if principal_point != "estimate":
            raise InputError(
                f'principal_point: expected [u0, v0] or "estimate", got {quote(principal_point)}'
            )
        pp = None
    elif principal_point is None:
        if frame == "pixel":
            raise InputError(
                'principal_point: required with frame "pixel" ([u0, v0] pixels, or "estimate")'
            )
        pp = np.zeros(2)
    else:
        pp = _to_internal(_exact(principal_point, "principal_point", (2,)), frame)
    c = None if focal_length is None else _number(focal_length, "focal_length", 1e-9, 1e12)
    if c is not None and c <= 0:
        raise InputError(f"focal_length: must be positive, got {c:g}")
    s = _number(sigma, "sigma", 1e-12, 1e6)
    if s <= 0:
        raise InputError(f"sigma: must be positive, got {s:g}")
    return CameraProblem(
        items, frame, pp, c, s, check_alpha(alpha), check_refine(refine), axis_lines=axes
    )


def parse_axis_lines(value: object, frame: str) -> tuple[FloatArray, ...]:
    """``axis_lines`` {"x": [...], "y": [...], "z": [...]} -> three arrays (n, 4) of
    segments ``[u1, v1, u2, v2]`` (internal frame); an absent axis has none.

    Examples
    --------
    >>> from photogeom.parallelogram._camera_problem import parse_axis_lines
    >>> [len(a) for a in parse_axis_lines({"x": [[0, 0, 9, 1], [0, 5, 9, 5.5]]}, "pixel")]
    [2, 0, 0]
    >>> parse_axis_lines({"up": []}, "pixel")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: axis_lines: unknown field 'up'; valid fields are x, y, z
    """
    if value is None:
        return (_NO_SEGMENTS, _NO_SEGMENTS, _NO_SEGMENTS)
    if not isinstance(value, Mapping):
        raise InputError(
            'axis_lines: expected {"x": [...], "y": [...], "z": [...]} (segments '
            f"[u1, v1, u2, v2]), got {quote(value)}"
        )
    check_fields(value, AXES, "axis_lines")
    out = []
    for axis in AXES:
        segs = value.get(axis)
        name = f"axis_lines.{axis}"
        if segs is None or (isinstance(segs, list | tuple) and not segs):
            out.append(_NO_SEGMENTS)
            continue
        if not isinstance(segs, list | tuple | np.ndarray):
            raise InputError(
                f"{name}: expected a list of segments [u1, v1, u2, v2], got {quote(segs)}"
            )
        if len(segs) > MAX_SEGMENTS:
            raise InputError(f"{name}: at most {MAX_SEGMENTS} segments, got {len(segs)}")
        arr = check_segments(_plain(segs, name), name)
        if arr.ndim != 2:
            raise InputError(
                f"{name}: expected a list of segments [u1, v1, u2, v2], got an array of shape "
                f"{arr.shape}"
            )
        out.append(_to_internal(arr, frame))
    return tuple(out)
