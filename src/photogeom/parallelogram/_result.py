"""The typed result of :func:`~photogeom.parallelogram.orient_parallelogram` and its JSON.

:class:`OrientationResult` and its parts are frozen dataclasses named as the output JSON
fields of ``photogeom orient``; arrays carry the leading dimensions of the problem(s).
The parts (rectangularity test of van den Heuvel 1997, eq. 20; exterior orientation,
eqs. 21-26; relative orientation, section 7; the second solution of the planar ambiguity:
``_result_parts``) also read as mappings (``result.exterior_orientation["rotation_matrix"]``),
as the JSON does. :func:`build_result` is the one place where a result is assembled, for one problem
and for a batch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, MutableMapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import quote
from photogeom.errors import InputError
from photogeom.parallelogram._batch import warning_texts
from photogeom.parallelogram._kernel_covariance import own_covariances
from photogeom.parallelogram._result_parts import (
    ExteriorOrientationResult,
    Part,
    PoseCamera,
    RectangularityResult,
    RelativeOrientationResult,
    SecondSolution,
    field_names,
)
from photogeom.parallelogram._shape_result import (
    EXTRA_FIELDS,
    ShapeTestResult,
    extra_from_json,
    extra_to_json,
)

__all__ = [
    "STATUS_CHOICES",
    "ExteriorOrientationResult",
    "OrientationResult",
    "PoseCamera",
    "RectangularityResult",
    "RelativeOrientationResult",
    "SecondSolution",
    "Status",
    "build_result",
    "construct",
    "problem_texts",
    "rejected_rectangle_warning",
    "shaped",
    "shaped_part",
]

#: The status of one problem.
Status = Literal["ok", "invalid_input", "degenerate"]
STATUS_CHOICES: tuple[Status, ...] = ("ok", "invalid_input", "degenerate")


_DEFAULTS: dict[type, dict[str, Any]] = {}  # filled below the classes
_PARTS: dict[str, type[Part]] = {
    "rectangularity": RectangularityResult,
    "exterior_orientation": ExteriorOrientationResult,
    "relative_orientation": RelativeOrientationResult,
    "second_solution": SecondSolution,
}


@dataclass(frozen=True, eq=False)
class OrientationResult:
    """The outputs of :func:`~photogeom.parallelogram.orient_parallelogram`; leading
    dimensions ``(...)`` are those of ``image_points`` (``()`` for one problem). Names are
    the JSON output fields.

    Attributes
    ----------
    distances : ndarray, shape (..., 4)
        Distances from the projection centre to P1..P4 divided by the one to P1 (eq. 4).
    model_points : ndarray, shape (..., 4, 3)
        Corners in the photo camera frame (z < 0 in front), scaled to ``|P1| = 1`` (eq. 5).
    width_height_ratio : ndarray, shape (...)
        ``|P1P2| / |P1P4|`` (eq. 17).
    angle_deg : ndarray, shape (...)
        Interior angle at P1, degrees (eq. 18).
    focal_length : ndarray, shape (...)
        In the units of the image coordinates.
    focal_length_source : str
        "given", "rectangle" (eq. 19) or "ratio" (eq. 17).
    rectangularity : RectangularityResult or None
        The test of eq. (20); None when the focal length was estimated (no redundancy).
    exterior_orientation : ExteriorOrientationResult or None
        Step 2 (eqs. 21-26); None without object_points.
    relative_orientation : RelativeOrientationResult or None
        Section 7; None without a second image.
    covariance : dict
        From the refinement (``refine_parallelogram``): name -> covariance matrix (...,
        k, k) or variance (...); with a second image also "relative_omega_phi_kappa_deg",
        "relative_base", "relative_base_direction" (..., 3, 3) and
        "relative_scale_ratio" (...); {} with refine=False.
    warnings : ndarray of object, shape (...)
        A tuple of str per problem (empty when there is none).
    status : ndarray of str, shape (...)
        A :data:`Status` per problem: "ok", "invalid_input" or "degenerate".
    message : ndarray of str, shape (...)
        Why a problem failed ("" when ok).
    second_solution : SecondSolution or None
        The other solution of the two-fold planar ambiguity, when the refinement found one.
    shape_test, camera, vanishing_points, line_residuals, relative_orientations, image_tests,
    object_points
        The outputs of known shapes, poses, lines and further images, None when absent
        (``_shape_result``; in the JSON only when present).

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> res = orient_parallelogram(
    ...     [[-80, -60], [90, -50], [70, 70], [-60, 50]], frame="photo", focal_length=200.0,
    ...     shape="rectangle", object_points=[[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    >>> res.shape, str(res.status), round(float(res.angle_deg), 3)
    ((), 'ok', 90.0)
    >>> out = res.to_json()
    >>> out["status"], out["focal_length_source"]
    ('ok', 'given')
    >>> OrientationResult.from_json(out).to_json() == out
    True
    """

    distances: FloatArray
    model_points: FloatArray
    width_height_ratio: FloatArray
    angle_deg: FloatArray
    focal_length: FloatArray
    focal_length_source: str
    rectangularity: RectangularityResult | None
    exterior_orientation: ExteriorOrientationResult | None
    relative_orientation: RelativeOrientationResult | None
    covariance: MutableMapping[str, FloatArray]
    warnings: NDArray[np.object_]
    status: NDArray[np.str_]
    message: NDArray[np.str_]
    second_solution: SecondSolution | None = field(default=None)
    shape_test: ShapeTestResult | None = field(default=None)
    camera: Mapping[str, FloatArray] | None = field(default=None)
    vanishing_points: FloatArray | None = field(default=None)
    line_residuals: dict[str, FloatArray] | None = field(default=None)
    relative_orientations: list[RelativeOrientationResult] | None = field(default=None)
    image_tests: list[ShapeTestResult | None] | None = field(default=None)
    object_points: FloatArray | None = field(default=None)

    @property
    def shape(self) -> tuple[int, ...]:
        """The leading dimensions (the batch shape)."""
        return tuple(self.status.shape)

    def to_json(self, index: int | tuple[int, ...] | None = None) -> dict[str, Any]:
        """The output JSON (plain Python types) of one problem.

        Parameters
        ----------
        index : int or tuple, optional
            Which problem of a batch; omit for a single problem. NaN becomes null.

        Returns
        -------
        dict
            The output fields; ``second_solution`` only where one was found.
        """
        if index is None:
            if self.shape != ():
                raise InputError(
                    f"to_json: the result holds a batch of shape {self.shape}; pass index="
                )
            idx: tuple[int, ...] = ()
        else:
            idx = (index,) if isinstance(index, int) else tuple(index)

        def pick(a: ArrayLike) -> Any:
            return _plain(np.asarray(a)[idx])

        out: dict[str, Any] = {
            "distances": pick(self.distances),
            "model_points": pick(self.model_points),
            "width_height_ratio": pick(self.width_height_ratio),
            "angle_deg": pick(self.angle_deg),
            "focal_length": pick(self.focal_length),
            "focal_length_source": self.focal_length_source,
            "rectangularity": None,
            "exterior_orientation": None,
            "relative_orientation": None,
            "covariance": {k: pick(v) for k, v in self.covariance.items()},
            "warnings": list(self.warnings[idx]),
            "status": str(self.status[idx]),
            "message": str(self.message[idx]),
        }
        if self.rectangularity is not None:
            r = self.rectangularity
            out["rectangularity"] = {
                "statistic": pick(r.statistic),
                "p_value": pick(r.p_value),
                "alpha": r.alpha,
                "accepted": pick(r.accepted),
            }
        for key in ("exterior_orientation", "relative_orientation"):
            part = getattr(self, key)
            if part is not None:
                out[key] = {k: pick(v) for k, v in part.items()}
        second = self.second_solution
        if second is not None and bool(np.asarray(second.found)[idx]):
            out["second_solution"] = {k: pick(v) for k, v in second.items() if k != "found"}
        out.update(extra_to_json(self, pick))
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> OrientationResult:
        """The result of one problem read back from its output JSON (:meth:`to_json`).

        Parameters
        ----------
        data : dict
            The output JSON (null as NaN); fields that are not result fields (e.g. the
            ``image_points`` a caller added) are ignored.

        Returns
        -------
        OrientationResult
            Leading shape ``()``; ``to_json()`` gives ``data`` back.
        """
        if not isinstance(data, Mapping):
            raise InputError(f"result: expected a JSON object, got {type(data).__name__}")
        missing = [k for k in _REQUIRED if k not in data]
        if missing:
            raise InputError(f"result: missing field {quote(missing[0])}")
        parts = {key: _part_from_json(kind, data.get(key)) for key, kind in _PARTS.items()}
        warnings = np.empty((), dtype=object)
        warnings[()] = tuple(str(w) for w in data.get("warnings", ()))
        return cls(
            distances=_array(data["distances"]),
            model_points=_array(data["model_points"]),
            width_height_ratio=_array(data["width_height_ratio"]),
            angle_deg=_array(data["angle_deg"]),
            focal_length=_array(data["focal_length"]),
            focal_length_source=str(data["focal_length_source"]),
            rectangularity=parts["rectangularity"],
            exterior_orientation=parts["exterior_orientation"],
            relative_orientation=parts["relative_orientation"],
            covariance={k: _array(v) for k, v in (data.get("covariance") or {}).items()},
            warnings=warnings,
            status=np.array(str(data["status"])),
            message=np.array(str(data.get("message", ""))),
            second_solution=parts["second_solution"],
            **_extra_parts(data),
        )


def _extra_parts(data: Mapping[str, Any]) -> dict[str, Any]:
    """The optional outputs (``_shape_result``), relative orientations as their dataclass."""
    extra = extra_from_json(data)
    if "relative_orientations" in extra:
        extra["relative_orientations"] = [
            _part_from_json(RelativeOrientationResult, r) for r in data["relative_orientations"]
        ]
    return extra


def _part_from_json(kind: type[Part], part: Mapping[str, Any] | None) -> Any:
    """One part of the output JSON (a JSON object, or null) as its dataclass."""
    if part is None:
        return None
    if not isinstance(part, Mapping):
        raise InputError(f"result: expected a JSON object or null, got {quote(part)}")
    names = field_names(kind)
    values: dict[str, Any] = {k: _array(v) for k, v in part.items() if k in names}
    if kind is RectangularityResult:
        values["alpha"] = float(part["alpha"])
        values["accepted"] = np.array(bool(part["accepted"]))
    if kind is SecondSolution:
        values["found"] = np.array(True)
    return kind(**values)


class _OnFirstAccess:
    """A field of OrientationResult; a result holding a ``_pending`` builder (the one-problem
    path, ``_single_result``) gets it from that on first access, kept in its ``__dict__``."""

    __slots__ = ("default", "name")

    def __init__(self, name: str, default: Any) -> None:
        self.name, self.default = name, default

    def __get__(self, obj: object, owner: type | None = None) -> Any:
        pending = None if obj is None else obj.__dict__.get("_pending")
        if pending is None:
            if self.default is MISSING:
                raise AttributeError(self.name)
            return self.default
        value = obj.__dict__[self.name] = pending.field(self.name, obj)
        return value


for _field in fields(OrientationResult):
    setattr(OrientationResult, _field.name, _OnFirstAccess(_field.name, _field.default))

_DEFAULTS[RelativeOrientationResult] = {"focal_length": None}
_DEFAULTS[SecondSolution] = {  # the angles not: made from the rotation when first read
    f.name: f.default
    for f in fields(SecondSolution)
    if f.default is not MISSING and f.name != "omega_phi_kappa_deg"
}

_ARRAYS = ("distances", "model_points", "width_height_ratio", "angle_deg", "focal_length")
_REQUIRED = (*_ARRAYS, "focal_length_source", "status")


def _array(value: Any) -> FloatArray:
    """JSON numbers (null as NaN) -> float64 ndarray."""
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"result: expected numbers or null, got {quote(value)}") from None


def _plain(a: Any) -> Any:
    """ndarray -> nested lists of float/bool/str with NaN as None (``tolist``, then a pass
    over the lists only where a number may not be finite)."""
    if isinstance(a, np.ndarray | np.generic):  # an array, or a number of one
        v, kind = a.tolist(), a.dtype.kind
        if a.ndim and (kind not in "fO" or (kind == "f" and np.isfinite(a).all())):
            return v  # bools, texts, finite numbers
        a = v
    if isinstance(a, list):
        return [_plain(x) for x in a]
    return None if isinstance(a, float) and not math.isfinite(a) else a


def rejected_rectangle_warning(alpha: float, p_value: float) -> str:
    """The warning of a rectangle whose test (eq. 20) rejected the right angle."""
    return (
        f"rectangularity rejected at alpha = {alpha:g} (p = {p_value:.3g}): the right angle "
        "was not imposed"
    )


def shaped(a: NDArray[Any], lead: tuple[int, ...]) -> NDArray[Any]:
    """n-first ``a`` (n, ...) as (*lead, ...), a view; unchanged when lead is (n,)."""
    if len(lead) == 1:
        return a
    return a.reshape((*lead, *a.shape[1:]))


def shaped_part(kind: type[Part], values: Mapping[str, Any] | None, lead: tuple[int, ...]) -> Any:
    """A part (RectangularityResult, ...) from n-first arrays, or None."""
    if values is None:
        return None
    return construct(kind, {k: (v if k == "alpha" else shaped(v, lead)) for k, v in values.items()})


def construct(kind: type[Any], values: dict[str, Any]) -> Any:
    """``kind(**values)`` for the frozen result dataclasses without the per-field
    ``object.__setattr__`` of their ``__init__``; every field must be given, except those
    with defaults (or, for OrientationResult, a ``_pending`` builder). ``values`` is taken."""
    obj = object.__new__(kind)
    defaults = _DEFAULTS.get(kind)
    object.__setattr__(obj, "__dict__", values if defaults is None else defaults | values)
    return obj


def _read_only(value: object) -> NDArray[Any]:
    """A shared 0-d array holding ``value`` (a str, or a tuple as an object)."""
    a = np.empty((), dtype=object) if isinstance(value, tuple) else np.array(value)
    a[()] = value
    a.flags.writeable = False
    return a


# the status, message and warnings of one problem that went well (shared, read-only)
_OK, _NO_MESSAGE, _NO_WARNINGS = _read_only("ok"), _read_only(""), _read_only(())


def problem_texts(
    lead: tuple[int, ...],
    failures: Mapping[int, tuple[str, str]],
    warnings: Mapping[int, list[str]],
) -> tuple[NDArray[np.object_], NDArray[np.str_], NDArray[np.str_]]:
    """The warnings, status and message arrays of shape ``lead``."""
    if not lead and not failures:  # one problem (the quick path)
        if not warnings.get(0):
            return _NO_WARNINGS, _OK, _NO_MESSAGE
        one = np.empty((), dtype=object)
        one[()] = tuple(dict.fromkeys(warnings[0]))
        return one, _OK, _NO_MESSAGE
    n = math.prod(lead)
    texts = warning_texts(n, warnings)
    if not failures:
        return texts.reshape(lead), np.full(lead, "ok"), np.full(lead, "")
    st, msg = np.full(n, "ok", dtype=object), np.full(n, "", dtype=object)
    for row, (why, text) in failures.items():
        st[row], msg[row] = why, text
    return texts.reshape(lead), st.astype(str).reshape(lead), msg.astype(str).reshape(lead)


def build_result(
    *,
    lead: tuple[int, ...],
    distances: FloatArray,
    model_points: FloatArray,
    width_height_ratio: FloatArray,
    angle_deg: FloatArray,
    focal_length: FloatArray,
    focal_length_source: str,
    rectangularity: RectangularityResult | None = None,
    exterior_orientation: ExteriorOrientationResult | None = None,
    relative_orientation: RelativeOrientationResult | None = None,
    second_solution: SecondSolution | None = None,
    covariance: Mapping[str, FloatArray] | None = None,
    failures: Mapping[int, tuple[str, str]],
    warnings: Mapping[int, list[str]],
    **extra: Any,
) -> OrientationResult:
    """The result of problems of leading shape ``lead`` (arrays and parts already of that
    shape), with the status and message of the failed rows (flat index -> (status,
    message)) and the rows' warnings (flat index -> texts, repeated ones dropped)."""
    texts, status, message = problem_texts(lead, failures, warnings)
    return construct(
        OrientationResult,
        {
            "distances": distances,
            "model_points": model_points,
            "width_height_ratio": width_height_ratio,
            "angle_deg": angle_deg,
            "focal_length": focal_length,
            "focal_length_source": focal_length_source,
            "rectangularity": rectangularity,
            "exterior_orientation": exterior_orientation,
            "relative_orientation": relative_orientation,
            "covariance": {} if covariance is None else own_covariances(covariance),
            "warnings": texts,
            "status": status,
            "message": message,
            "second_solution": second_solution,
            **{k: extra.get(k) for k in EXTRA_FIELDS},
        },
    )
