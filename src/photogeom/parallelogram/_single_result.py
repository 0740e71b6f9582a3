"""The result of the one-problem path (``_fast_path``), its fields made on first access.

:func:`single_result` returns an :class:`~photogeom.parallelogram.OrientationResult` that
holds its constant fields (the focal length, its source, status "ok", the absent parts),
the pose (views of the kernel's row, as every caller with object points reads it) and a
:class:`PendingFields`: the kernel's output row, the refinement's row and what the other
fields need. Each other field (views of the rows, the rectangularity test, the
covariances, the second solution, the camera, the warnings) is made when it is first read
and kept (``_result._OnFirstAccess``). The public fields, their types and values, and
``to_json`` are those of the stages of ``_orient`` (tests/parallelogram/test_single.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from photogeom._typing import FloatArray
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._result import (
    ExteriorOrientationResult,
    OrientationResult,
    PoseCamera,
    RectangularityResult,
    SecondSolution,
    construct,
    problem_texts,
    rejected_rectangle_warning,
)
from photogeom.parallelogram._shape_result import EXTRA_FIELDS
from photogeom.parallelogram._single import Single

__all__ = ["PendingFields", "single_result"]


def _where(name: str) -> slice | tuple[int, Any]:
    """The index of the kernel's column ``name`` in a row: a slice, or (k, ...) (a 0-d
    view) for a number."""
    _, shape, start = next(col for col in kl.OUTPUT_COLUMNS if col[0] == name)
    return slice(start, start + math.prod(shape)) if shape else (start, Ellipsis)


_CENTRE, _ROTATION = _where("projection_centre"), _where("rotation_matrix")
_SCALE = _where("scale")
_RECTANGULARITY = ("statistic", "p_value")
#: the fields of SecondSolution and the refinement's columns they are read from
_SECOND = ("model_points", "rotation_matrix", "projection_centre", "residual_rms")
_SECOND_COLUMNS = tuple(f"second_{k}" for k in _SECOND)
_NO_TEXTS = problem_texts((), {}, {})  # the shared warnings, status, message of an ok problem


class PendingFields(NamedTuple):
    """What the fields of one problem's result are made of, on first access."""

    table: FloatArray  # (N_OUT,): the kernel's row (refined in place with refine=True)
    extra: FloatArray | None  # (N_REF,): the refinement's row, or None
    second: FloatArray | None  # (N_SECOND,): its second minimum's row (where one was found)
    one: Single

    def field(self, name: str, result: OrientationResult) -> Any:
        """The value of the field ``name`` of ``result``."""
        return _FIELDS[name](self, result)


def _rectangularity(p: PendingFields, _: OrientationResult) -> RectangularityResult:
    statistic, p_value = kl.row_columns(p.table, _RECTANGULARITY)
    values = {"statistic": statistic, "p_value": p_value, "alpha": p.one.alpha}
    return construct(RectangularityResult, values)  # accepted: made when read


def _exterior(p: PendingFields, _: object) -> ExteriorOrientationResult | None:
    if p.one.object_points is None:
        return None
    t = p.table
    values = {"projection_centre": t[_CENTRE], "rotation_matrix": t[_ROTATION].reshape(3, 3)}
    values["scale"] = t[_SCALE]  # the angles: made from the rotation when read (_result)
    return construct(ExteriorOrientationResult, values)


def _camera(p: PendingFields, result: OrientationResult) -> PoseCamera | None:
    """The camera block of ``_shape_outputs.camera_block``, of the same arrays."""
    eo = result.exterior_orientation
    if eo is None:
        return None
    own = {"focal_length": result.focal_length}
    if p.one.principal_point is not None:
        own["principal_point"] = np.array(p.one.principal_point, dtype=np.float64)
    return PoseCamera(own, eo)


def _covariance(p: PendingFields, _: OrientationResult) -> dict[str, FloatArray]:
    return {} if p.extra is None else kr.row_covariances(p.extra)


def _second(p: PendingFields, _: OrientationResult) -> SecondSolution | None:
    if p.extra is None or p.extra[kr.SECOND_FOUND] != 1.0:
        return None
    assert p.second is not None  # given with extra
    model, R, X0, rms = kr.refine_row(p.second, _SECOND_COLUMNS)
    values = {"model_points": model, "rotation_matrix": R, "projection_centre": X0}
    values |= {"residual_rms": rms, "found": np.array(True)}  # the angles: made when read
    return construct(SecondSolution, values)


def _warnings(p: PendingFields, result: OrientationResult) -> Any:
    """The warning of a rectangle whose test (eq. 20) rejected the right angle."""
    test = result.rectangularity
    if not p.one.impose or test is None or bool(test.accepted):
        return _NO_TEXTS[0]
    text = rejected_rectangle_warning(p.one.alpha, float(test.p_value))
    return problem_texts((), {}, {0: [text]})[0]


def _column(name: str) -> Callable[[PendingFields, OrientationResult], FloatArray]:
    return lambda p, _: kl.column(p.table, name)


_FIELDS: dict[str, Callable[[PendingFields, OrientationResult], Any]] = {
    "distances": _column("distances"),
    "model_points": _column("model_points"),
    "width_height_ratio": _column("width_height_ratio"),
    "angle_deg": _column("angle_deg"),
    "rectangularity": _rectangularity,
    "exterior_orientation": _exterior,
    "covariance": _covariance,
    "warnings": _warnings,
    "second_solution": _second,
    "camera": _camera,
}
#: the fields every result of the single path has as they are
_CONSTANT: dict[str, Any] = {
    "focal_length_source": "given",
    "relative_orientation": None,
    "status": _NO_TEXTS[1],
    "message": _NO_TEXTS[2],
    **{k: None for k in EXTRA_FIELDS if k != "camera"},
}


def single_result(
    one: Single, table: FloatArray, extra: FloatArray | None, second: FloatArray | None
) -> OrientationResult:
    """The result of ``one`` from the kernel's row ``table`` and the refinement's ``extra``
    and ``second``: the pose, which every caller with object points reads, at once; its
    other fields on first access (:class:`PendingFields`)."""
    pending = tuple.__new__(PendingFields, (table, extra, second, one))  # without a frame
    values = _CONSTANT.copy()
    values["focal_length"] = one.focal_length
    values["_pending"] = pending
    if one.object_points is not None:
        values["exterior_orientation"] = _exterior(pending, None)
    return construct(OrientationResult, values)
