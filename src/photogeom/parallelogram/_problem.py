"""The input of :func:`photogeom.parallelogram.orient_parallelogram`, validated once for the
API and for the JSON of ``photogeom orient``.

The keyword arguments of the API are the fields of the input JSON. :func:`problem_from_json`
checks the JSON types (numbers, null, objects) and hands every value to the same checks as
the API, so that one bad value gets one message, whichever way it came in; keys starting
with ``_`` are comments, in the JSON and in ``second_image`` of the API alike.

The shape condition is ``"parallelogram"``, ``"rectangle"`` (van den Heuvel 1997,
eqs. 19-20) or an object of known shape parameters: ``width_height_ratio`` (eq. 17),
``angle_deg`` (eq. 18), ``segment_ratio`` (eq. 17, any two of the six segments), alone or
together (``_shape_conditions``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array, as_positive, check_choice, quote
from photogeom.errors import InputError
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram._lines import segments_to_photo
from photogeom.parallelogram._scale import KnownDistance, parse_known_distance
from photogeom.parallelogram._shape_conditions import SHAPE_CHOICES, ShapeSpec, parse_shape_spec
from photogeom.parallelogram._shape_lines import LINE_FIELDS, Layout, corners_of, parse_lines

__all__ = [
    "INPUT_FIELDS",
    "SECOND_IMAGE_FIELDS",
    "SHAPE_CHOICES",
    "Problem",
    "ShapeKind",
    "check_alpha",
    "check_fields",
    "check_frame",
    "check_refine",
    "parse_problem",
    "parse_shape",
    "positive",
    "problem_from_json",
    "second_image_fields",
    "to_photo",
]

#: The JSON input fields (= the keywords of orient_parallelogram); keys starting with "_"
#: (comments) are ignored.
INPUT_FIELDS = (
    "image_points",
    "frame",
    "principal_point",
    "focal_length",
    "shape",
    "object_points",
    "sigma",
    "alpha",
    "second_image",
    "refine",
    "images",
    "known_distance",
    "sides",
    "lines",
)
#: The fields of ``second_image`` and of each of ``images``; a missing frame or principal
#: point is the first image's; a missing focal length is estimated from that image.
SECOND_IMAGE_FIELDS = ("image_points", "frame", "principal_point", "focal_length")
#: The largest width/height ratio (and 1/MAX_RATIO the smallest) of a known shape.
MAX_RATIO = 1e6
#: The shape condition after parsing: "ratio" is a known width/height ratio alone,
#: "general" any other known shape (``_shape_conditions``).
ShapeKind = Literal["parallelogram", "rectangle", "ratio", "general"]


def _float(value: Any, name: str) -> float:
    """``float(value)`` of a number; an integer beyond the float range is an InputError."""
    try:
        return float(value)
    except OverflowError:
        raise InputError(f"{name}: {quote(value)} is beyond the range of a float") from None


def _is_number(value: object) -> bool:
    if type(value) is float or type(value) is int:
        return True
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def check_fields(data: Mapping[Any, Any], valid: Sequence[str], where: str) -> None:
    """Refuse a key of ``data`` that is not in ``valid`` (keys starting with "_" are
    comments)."""
    for key in data:
        if key not in valid and not str(key).startswith("_"):
            raise InputError(
                f"{where}: unknown field {quote(key)}; valid fields are {', '.join(valid)}"
            )


def parse_shape(shape: object) -> tuple[ShapeKind, float | None]:
    """``shape`` -> (kind, ratio): ("parallelogram" | "rectangle", None), ("ratio", r) for a
    width/height ratio alone, ("general", None) for any other known shape (its conditions:
    :func:`~photogeom.parallelogram._shape_conditions.parse_shape_spec`)."""
    spec = parse_shape_spec(shape)
    return cast(ShapeKind, spec.kind), spec.ratio


def check_alpha(alpha: object) -> float:
    """The significance level of the rectangularity test (eq. 20), 0 < alpha < 1."""
    if not _is_number(alpha) or not 0 < alpha < 1:  # type: ignore[operator]
        raise InputError(f"alpha: expected a number between 0 and 1, got {quote(alpha)}")
    return float(alpha)  # type: ignore[arg-type]


def check_refine(refine: object) -> bool:
    """The ``refine`` switch: True or False."""
    if not isinstance(refine, bool):
        raise InputError(f"refine: expected true or false, got {quote(refine)}")
    return refine


def check_frame(frame: object, name: str = "frame") -> str:
    """``"pixel"`` or ``"photo"``."""
    if not isinstance(frame, str):
        raise InputError(f'{name}: expected "pixel" or "photo", got {quote(frame)}')
    if frame not in ("pixel", "photo"):
        raise InputError(f"{name}: unknown value {quote(frame)}; valid choices are pixel, photo")
    return frame


def positive(value: ArrayLike, name: str) -> FloatArray:
    """A positive finite number or array of them (``as_positive``), with a shortcut for a
    plain positive float (the common single-problem call). Text and booleans are refused."""
    if type(value) is float and 0.0 < value < math.inf:
        return np.array(value)
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise InputError(f"{name}: expected a positive number, got {quote(value)}")
    if isinstance(value, int):
        value = _float(value, name)
    return as_positive(value, name)


def to_photo(
    points: ArrayLike, frame: str, principal_point: ArrayLike | None, name: str
) -> FloatArray:
    """Corners (..., 4, 2) in the photo frame (origin at the principal point, y up)."""
    xy = as_array(points, name, (4, 2), finite=False)
    check_frame(frame)
    if frame == "photo":
        if principal_point is not None:
            pp = as_array(principal_point, "principal_point", (2,))
            return xy - pp[..., None, :]
        return xy
    if principal_point is None:
        raise InputError('principal_point: required with frame "pixel" (u0, v0 in pixels)')
    pp = as_array(principal_point, "principal_point", (2,))
    # pixel (u right, v down) -> photo (x right, y up): x = u - u0, y = -(v - v0)
    return np.stack([xy[..., 0] - pp[..., None, 0], -(xy[..., 1] - pp[..., None, 1])], axis=-1)


def second_image_fields(second: object) -> Mapping[str, Any]:
    """``second_image`` checked: a mapping with image_points and only known fields."""
    if not isinstance(second, Mapping):
        raise InputError("second_image: expected a mapping (a JSON object) with image_points")
    check_fields(second, SECOND_IMAGE_FIELDS, "second_image")
    if "image_points" not in second:
        raise InputError("second_image.image_points: required")
    return second


#: The spec of shape "parallelogram" (no shape condition).
PARALLELOGRAM = ShapeSpec("parallelogram", ())


def images_of(
    second_image: object, images: object, spec: ShapeSpec
) -> tuple[tuple[str, Mapping[str, Any]], ...]:
    """The further images as (name, fields): mappings with image_points and known fields,
    and a focal length where the shape cannot give one."""
    if second_image is not None and images is not None:
        raise InputError("images: give either images or second_image (a list of one), not both")
    if images is None:
        items = [] if second_image is None else [("second_image", second_image)]
    elif isinstance(images, (str, bytes, Mapping)) or not isinstance(images, Sequence):
        raise InputError("images: expected a list of images (JSON objects with image_points)")
    else:
        items = [(f"images[{k}]", item) for k, item in enumerate(images)]
    for name, item in items:
        if not isinstance(item, Mapping):
            raise InputError(f"{name}: expected a mapping (a JSON object) with image_points")
        check_fields(item, SECOND_IMAGE_FIELDS, name)
        if "image_points" not in item:
            raise InputError(f"{name}.image_points: required")
        if item.get("focal_length") is None and not spec.conditions:
            raise InputError(
                f'{name}.focal_length: required: with shape "parallelogram" an image cannot '
                "give its own focal length (give it, or a known shape)"
            )
    return tuple((name, cast(Mapping[str, Any], item)) for name, item in items)


# --------------------------------------------------------------------------------------
# the arguments of orient_parallelogram
# --------------------------------------------------------------------------------------
@dataclass(eq=False, slots=True)
class Problem:
    """The validated arguments of orient_parallelogram, leading dimensions ``lead`` not yet
    flattened."""

    kind: ShapeKind
    ratio: float | None
    alpha: float
    refine: bool
    errors: str
    xy: FloatArray  # (*lead, 4, 2) photo frame
    focal_length: FloatArray | None
    sigma: FloatArray
    object_points: FloatArray | None  # (4, 3) or (..., 4, 3), NaN unknown
    kernel_objects: FloatArray | None  # (12,) for all problems, or (..., 4, 3)
    complete: Any  # bool or (...) bools: every object coordinate known; None: the kernel's
    second_image: Mapping[str, Any] | None
    frame: str
    principal_point: ArrayLike | None
    spec: ShapeSpec = PARALLELOGRAM
    images: tuple[tuple[str, Mapping[str, Any]], ...] = ()
    known_distance: KnownDistance | None = None
    sides: FloatArray | None = None  # (*lead, 4, 4) photo frame
    lines: tuple[FloatArray, FloatArray] | None = None  # (N1, 4), (N2, 4) photo frame

    @property
    def measured_lines(self) -> bool:
        """Whether sides or lines were measured (the corners are not the observations)."""
        return self.sides is not None or self.lines is not None

    @property
    def lead(self) -> tuple[int, ...]:
        """The leading dimensions of image_points."""
        return tuple(self.xy.shape[:-2])

    @property
    def kernel_ready(self) -> bool:
        """True for a problem the compiled kernel can take whole: four corners, a shape of
        "parallelogram", "rectangle" or a width/height ratio, and nothing more to adjust."""
        return (
            self.kind != "general"
            and not self.images
            and self.known_distance is None
            and not self.measured_lines
        )


def _corners_and_lines(
    image_points: ArrayLike | None,
    sides: ArrayLike | None,
    lines: object,
    frame: str,
    principal_point: ArrayLike | None,
) -> tuple[FloatArray, FloatArray | None, tuple[FloatArray, FloatArray] | None]:
    """The corners (photo frame) from image_points or sides, and the further lines."""
    if image_points is not None and sides is not None:
        raise InputError("sides: give either image_points or sides (the corners), not both")
    if image_points is None and sides is None:
        if lines is not None:
            raise InputError(
                "lines: lines alone (without image_points or sides) give no distances, so "
                "they take no object_points, further images or known_distance"
            )
        raise InputError("image_points: required (four [u, v] corners in cyclic order), or sides")
    side_segments = None
    if sides is not None:
        side_segments = segments_to_photo(sides, check_frame(frame), principal_point, "sides")
        if side_segments.shape[-2] != 4:
            raise InputError(
                f"sides: expected four segments (on P1P2, P2P3, P3P4, P4P1), got "
                f"{side_segments.shape[-2]}"
            )
        lead = side_segments.shape[:-2]
        xy = corners_of(side_segments.reshape(*lead, 16), Layout(sides=True))
    else:
        xy = to_photo(image_points, frame, principal_point, "image_points")  # type: ignore[arg-type]
    further = None
    if lines is not None:
        if xy.ndim != 2:
            raise InputError(
                f"lines: for one problem only (a batch of shape {xy.shape[:-2]} cannot take "
                "lines of variable number)"
            )
        further = parse_lines(lines, frame, principal_point)
    return xy, side_segments, further


def parse_problem(
    image_points: ArrayLike | None,
    frame: str,
    principal_point: ArrayLike | None,
    focal_length: ArrayLike | None,
    shape: object,
    object_points: ArrayLike | None,
    sigma: ArrayLike,
    alpha: object,
    second_image: Mapping[str, Any] | None,
    refine: bool,
    errors: str,
    images: Sequence[Mapping[str, Any]] | None = None,
    known_distance: object = None,
    sides: ArrayLike | None = None,
    lines: object = None,
) -> Problem:
    """The arguments of orient_parallelogram checked (InputError naming the first bad one);
    the corners in the photo frame."""
    check_choice(errors, "errors", ("raise", "status"))
    alpha = check_alpha(alpha)
    refine = check_refine(refine)
    spec = parse_shape_spec(shape)
    kind, ratio = cast(ShapeKind, spec.kind), spec.ratio
    xy, side_segments, further_lines = _corners_and_lines(
        image_points, sides, lines, frame, principal_point
    )
    c = None if focal_length is None else positive(focal_length, "focal_length")
    sig = positive(sigma, "sigma")
    obj = kernel_obj = None
    complete: Any = None
    if object_points is not None:
        obj = as_array(object_points, "object_points", (4, 3), finite=False)
        kernel_obj = obj.reshape(12) if obj.ndim == 2 else obj
        more = (sides, lines, known_distance, second_image or images or None)
        per_problem = obj.shape[:-2] == xy.shape[:-2] and obj.ndim > 2  # the batch's shape
        if not per_problem or c is None or kind == "general" or any(m is not None for m in more):
            complete = _known_rows(obj)
        # else (points per problem, a given focal length, nothing but the kernel's stages
        # before it: Problem.kernel_ready) None: the kernel finds it in its own pass over
        # the points (Work.run_kernel), one pass over them fewer
    if c is None and kind == "parallelogram" and not np.all(complete):
        if obj is not None and np.isinf(obj).any():
            raise InputError(OBJECT_INF_MESSAGE)  # the first thing to mend
        raise InputError(
            "focal_length: required unless the shape is known (a rectangle, a ratio, an "
            "angle) or all four object points are"
        )
    further = images_of(second_image, images, spec) if second_image or images else ()
    return Problem(  # positional, in the order of the fields (the one-problem path is timed)
        kind,
        ratio,
        alpha,
        refine,
        errors,
        xy,
        c,
        sig,
        obj,
        kernel_obj,
        complete,
        second_image,
        frame,
        principal_point,
        spec,
        further,
        None if known_distance is None else parse_known_distance(known_distance),
        side_segments,
        further_lines,
    )


OBJECT_INF_MESSAGE = "object_points: contains inf (use null/NaN for unknown ones)"


def _known_rows(obj: FloatArray) -> Any:
    """Whether every object coordinate is known: one bool for one set of points (4, 3)
    (InputError for an inf: every problem's), a bool per problem for points per problem
    (..., 4, 3) (a row with an inf is not known; ``flatten`` fails it alone)."""
    rows_known = kl.rows_finite(obj.reshape(-1, 12)).reshape(obj.shape[:-2])
    if obj.ndim > 2:
        return rows_known
    whole = bool(rows_known.all())
    if not whole and np.isinf(obj).any():
        raise InputError(OBJECT_INF_MESSAGE)
    return whole


# --------------------------------------------------------------------------------------
# JSON input
# --------------------------------------------------------------------------------------
def _json_array(
    value: object, name: str, shape: tuple[int, ...], *, nulls: bool = False
) -> FloatArray:
    """Nested JSON lists of numbers (null -> NaN with ``nulls``) of exactly ``shape``."""

    def conv(v: object) -> object:
        if isinstance(v, list):
            return [conv(x) for x in v]
        if v is None and nulls:
            return float("nan")
        if not _is_number(v):
            raise InputError(
                f"{name}: expected numbers{' or null' if nulls else ''}, got {quote(v)}"
            )
        return _float(v, name)

    numbers = conv(value)
    try:
        arr = np.asarray(numbers, dtype=np.float64)
    except ValueError:  # nested lists of unequal lengths
        raise InputError(
            f"{name}: expected an array of shape {shape}, got nested lists of unequal lengths"
        ) from None
    if arr.shape != shape:
        raise InputError(f"{name}: expected an array of shape {shape}, got shape {arr.shape}")
    if not nulls and not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or inf")
    return arr


def _json_positive(value: object, name: str) -> float | None:
    """A JSON number or null; the value checked as the API checks it."""
    if value is None:
        return None
    if not _is_number(value):
        raise InputError(f"{name}: expected a positive number or null, got {quote(value)}")
    return float(positive(_float(value, name), name))


def _json_second_image(second: object, name: str = "second_image") -> dict[str, Any]:
    if not isinstance(second, Mapping):
        raise InputError(f"{name}: expected a mapping (a JSON object) with image_points")
    check_fields(second, SECOND_IMAGE_FIELDS, name)
    if "image_points" not in second:
        raise InputError(f"{name}.image_points: required")
    out: dict[str, Any] = {
        "image_points": _json_array(second["image_points"], f"{name}.image_points", (4, 2))
    }
    if second.get("principal_point") is not None:
        out["principal_point"] = _json_array(
            second["principal_point"], f"{name}.principal_point", (2,)
        )
    if "frame" in second:
        out["frame"] = check_frame(second["frame"], f"{name}.frame")
    focal = _json_positive(second.get("focal_length"), f"{name}.focal_length")
    if focal is not None:
        out["focal_length"] = focal
    return out


def _json_lines(lines: object) -> dict[str, Any]:
    if not isinstance(lines, Mapping):
        raise InputError('lines: expected {"direction_1": [[u1, v1, u2, v2], ...], ...}')
    check_fields(lines, LINE_FIELDS, "lines")
    out: dict[str, Any] = {}
    for key in LINE_FIELDS:
        value = lines.get(key, [])
        if not isinstance(value, list):
            raise InputError(f"lines.{key}: expected a list of segments [u1, v1, u2, v2]")
        out[key] = _json_array(value, f"lines.{key}", (len(value), 4)) if value else []
    return out


def problem_from_json(data: object) -> dict[str, Any]:
    """Keyword arguments of :func:`~photogeom.parallelogram.orient_parallelogram` from the
    input JSON of one problem (parsed, e.g. by ``json.load``).

    Parameters
    ----------
    data : dict
        The JSON object: the fields of :data:`INPUT_FIELDS` (``image_points`` required;
        keys starting with "_" are comments).

    Returns
    -------
    dict
        The keyword arguments, arrays as float64 ndarrays (null object coordinates as
        NaN), defaults filled in.

    Raises
    ------
    InputError
        One line naming the first bad field.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram, problem_from_json
    >>> kwargs = problem_from_json({
    ...     "image_points": [[-80, -60], [90, -50], [70, 70], [-60, 50]],
    ...     "frame": "photo", "focal_length": 200, "_note": "a comment"})
    >>> sorted(kwargs)[:4]
    ['alpha', 'focal_length', 'frame', 'image_points']
    >>> round(float(orient_parallelogram(**kwargs).width_height_ratio), 4)
    1.1762
    >>> problem_from_json({"image_points": [[0, 0]], "colour": 1})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: input: unknown field 'colour'; valid fields are image_points, ...
    """
    if not isinstance(data, Mapping):
        raise InputError(f"input: expected a JSON object, got {type(data).__name__}")
    check_fields(data, INPUT_FIELDS, "input")
    if "image_points" not in data and "sides" not in data and "lines" not in data:
        raise InputError("image_points: required (four [u, v] corners in cyclic order), or sides")
    out: dict[str, Any] = {"frame": check_frame(data.get("frame", "pixel"))}
    if "image_points" in data:
        out["image_points"] = _json_array(data["image_points"], "image_points", (4, 2))
    if data.get("sides") is not None:
        out["sides"] = _json_array(data["sides"], "sides", (4, 4))
    if data.get("lines") is not None:
        out["lines"] = _json_lines(data["lines"])
    if data.get("principal_point") is not None:
        out["principal_point"] = _json_array(data["principal_point"], "principal_point", (2,))
    out["focal_length"] = _json_positive(data.get("focal_length"), "focal_length")
    out["shape"] = data.get("shape", "parallelogram")
    parse_shape(out["shape"])
    if data.get("object_points") is not None:
        out["object_points"] = _json_array(
            data["object_points"], "object_points", (4, 3), nulls=True
        )
    sigma = _json_positive(data.get("sigma", 1.0), "sigma")
    out["sigma"] = 1.0 if sigma is None else sigma
    out["alpha"] = check_alpha(data.get("alpha", 0.05))
    out["refine"] = check_refine(data.get("refine", True))
    if data.get("second_image") is not None:
        out["second_image"] = _json_second_image(data["second_image"])
    if data.get("images") is not None:
        if not isinstance(data["images"], list):
            raise InputError("images: expected a list of images (JSON objects with image_points)")
        out["images"] = [
            _json_second_image(v, f"images[{k}]") for k, v in enumerate(data["images"])
        ]
    images_of(out.get("second_image"), out.get("images"), parse_shape_spec(out["shape"]))
    if data.get("known_distance") is not None:
        out["known_distance"] = data["known_distance"]
        parse_known_distance(out["known_distance"])
    return out
