"""The fast path of :func:`~photogeom.parallelogram.orient_parallelogram`: one problem
solved by one call of the compiled kernel, the result built from views of its row.

:func:`solve_single` answers the problems it can (one problem, a given focal length, whole
or no object points, no second image, no refinement) and returns None for every other
one, which then goes the general way of ``_orient`` (the stages); both give the same
numbers (tests/parallelogram/test_kernel.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram._problem import Problem
from photogeom.parallelogram._result import (
    ExteriorOrientationResult,
    OrientationResult,
    RectangularityResult,
    build_result,
    construct,
    rejected_rectangle_warning,
)

__all__ = ["EXTERIOR", "solve_single"]

EXTERIOR = ("projection_centre", "rotation_matrix", "omega_phi_kappa_deg", "scale")
_ARRAYS = ("distances", "model_points", "width_height_ratio", "angle_deg")
_SINGLE = ("statistic", "p_value", "accepted", *_ARRAYS)
_SINGLE_EO = (*_SINGLE, *EXTERIOR)


def solve_single(inp: Problem) -> OrientationResult | None:
    """One problem with a given focal length and whole (or no) object points (and neither
    refinement nor second image): one call of the kernel, the result from views of its
    row. None for any other problem, and when the kernel did not finish it, so that the
    general path gives the result or the message."""
    if (
        not inp.kernel_ready
        or inp.refine
        or inp.second_image is not None
        or inp.xy.ndim != 2
        or inp.sigma.ndim
        or inp.focal_length is None
        or inp.focal_length.ndim
        or (inp.object_points is not None and (inp.object_points.ndim != 2 or not inp.complete))
    ):
        return None
    c = np.array(inp.focal_length, dtype=np.float64)
    impose = inp.kind == "rectangle"
    kernel = kl.run_kernel(
        inp.xy, c, inp.sigma, inp.kernel_objects, test=True, impose=impose, alpha=inp.alpha
    )
    if kernel.codes[0] != kl.CODE_OK:
        return None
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
        failures={},
        warnings=warnings,
    )
