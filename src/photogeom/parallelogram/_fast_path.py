"""The fast path of :func:`~photogeom.parallelogram.orient_parallelogram`: one problem
solved by one call of the compiled kernel (and, with ``refine=True``, one call of the
compiled refinement), the result built from views of their rows.

:func:`solve_single` answers the problems it can (one problem, a given focal length, whole
or no object points, no second image; refined only with whole object points) and returns
None for every other one, which then goes the general way of ``_orient`` (the stages);
both give the same numbers (tests/parallelogram/test_kernel.py, test_refine_kernel.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._problem import Problem
from photogeom.parallelogram._result import (
    ExteriorOrientationResult,
    OrientationResult,
    RectangularityResult,
    SecondSolution,
    build_result,
    construct,
    rejected_rectangle_warning,
)

__all__ = ["EXTERIOR", "SECOND", "solve_single"]

EXTERIOR = ("projection_centre", "rotation_matrix", "omega_phi_kappa_deg", "scale")
#: the fields of SecondSolution, in the order of the general path
SECOND = (
    "model_points",
    "rotation_matrix",
    "projection_centre",
    "residual_rms",
    "found",
    "omega_phi_kappa_deg",
)
_ARRAYS = ("distances", "model_points", "width_height_ratio", "angle_deg")
_SINGLE = ("statistic", "p_value", "accepted", *_ARRAYS)
_SINGLE_EO = (*_SINGLE, *EXTERIOR)
_COVARIANCE = kr.COVARIANCE_NAMES
_SECOND_COLUMNS = tuple(f"second_{k}" for k in SECOND if k != "found")


def _handled(inp: Problem) -> bool:
    """A problem the kernel takes whole: one, with a given focal length, whole or no object
    points, no second image; the refinement only with whole object points."""
    whole = inp.object_points is not None and inp.object_points.ndim == 2 and bool(inp.complete)
    return (
        inp.kernel_ready
        and (whole if inp.refine else inp.object_points is None or whole)
        and inp.second_image is None
        and inp.xy.ndim == 2
        and not inp.sigma.ndim
        and inp.focal_length is not None
        and not inp.focal_length.ndim
    )


def _refined(
    inp: Problem, table: Any, c: Any
) -> tuple[dict[str, Any], SecondSolution | None] | None:
    """The compiled refinement of the kernel's row (in place): the covariances and the
    second solution, or None where the numpy engine must decide (it gives the message)."""
    assert inp.kernel_objects is not None  # whole object points (_handled)
    out = kr.run_refine(table, inp.xy, c, inp.sigma, inp.kernel_objects)
    if out.codes[0] != kr.REFINE_OK:
        return None
    row = out.extra[0]
    cov = dict(zip(_COVARIANCE, kr.refine_row(row, _COVARIANCE), strict=True))
    if row[kr.SECOND_FOUND] != 1.0:
        return cov, None
    model, R, X0, rms, opk = kr.refine_row(row, _SECOND_COLUMNS)
    values = dict(zip(SECOND, (model, R, X0, rms, np.array(True), opk), strict=True))
    return cov, construct(SecondSolution, values)


def solve_single(inp: Problem) -> OrientationResult | None:
    """One problem with a given focal length and whole (or no) object points and no second
    image; refined only with whole object points: one call of the kernel (and one of the
    refinement), the result from views of their rows. None for any other problem, and
    when a compiled stage did not finish it, so that the general path gives the result or
    the message."""
    if not _handled(inp):
        return None
    c = np.array(inp.focal_length, dtype=np.float64)
    impose = inp.kind == "rectangle"
    kernel = kl.run_kernel(
        inp.xy, c, inp.sigma, inp.kernel_objects, test=True, impose=impose, alpha=inp.alpha
    )
    if kernel.codes[0] != kl.CODE_OK:
        return None
    covariance, second = None, None
    if inp.refine:
        refined = _refined(inp, kernel.table, c)
        if refined is None:
            return None
        covariance, second = refined
    names = _SINGLE if inp.kernel_objects is None else _SINGLE_EO
    statistic, p_value, accepted, distances, model, ratio, angle, *pose = kl.row_columns(
        kernel.table[0], names
    )
    accepted = np.array(float(accepted) == 1.0)
    warnings = {}
    if impose and not accepted:
        warnings[0] = [rejected_rectangle_warning(inp.alpha, float(p_value))]
    exterior = None
    if pose:
        exterior = construct(ExteriorOrientationResult, dict(zip(EXTERIOR, pose, strict=True)))
    rectangularity: dict[str, Any] = {"statistic": statistic, "p_value": p_value}
    rectangularity["accepted"] = accepted
    rectangularity["alpha"] = inp.alpha
    return build_result(
        lead=(),
        distances=distances,
        model_points=model,
        width_height_ratio=ratio,
        angle_deg=angle,
        focal_length=c,
        focal_length_source="given",
        rectangularity=construct(RectangularityResult, rectangularity),
        exterior_orientation=exterior,
        second_solution=second,
        covariance=covariance,
        failures={},
        warnings=warnings,
    )
