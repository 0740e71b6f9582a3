"""The public solver: van den Heuvel's (1997) orientation from a parallelogram, in stages.

:func:`orient_parallelogram` takes the keyword arguments named as the fields of the input
JSON and returns an :class:`~photogeom.parallelogram.OrientationResult` named as the output
JSON, with the leading dimensions of ``image_points``. The stages, each a function below:

1. parse and validate the input (``_problem``), pixel -> photo frame;
2. the focal length: given, or eq. (19) for a rectangle, eq. (17) for a known ratio;
3. the direct solution in the compiled kernel (``_kernel_layout``): the rectangularity test
   (eq. 20) and, for a rectangle that passes it, the adjustment of the corners; distance
   ratios (eq. 4), the model (eq. 5), shape (eqs. 17, 18), step 2 (eqs. 22-26); the rows
   the kernel did not finish go to the general numpy functions, which give the message
   where one fails;
4. step 2 where the object coordinates are partly unknown (section 6);
5. the relative orientation with a second image (section 7);
6. the least-squares refinement with covariances (``_refine_stage``);
7. the result (``_result.build_result``, the same for one problem and for a batch).

A plain single problem (four corners, a given focal length, whole or no object points,
nothing more) goes none of these ways: ``_single`` reads its arguments in one pass,
``_fast_path`` solves it by one call of the kernel (and one of the compiled refinement)
and ``_single_result`` makes its result from their rows. What that path does not take or
finish (a bad argument included) comes here, which gives the result or the message.

With ``errors="status"`` a bad problem of a batch gets NaN outputs, a status and a message
instead of failing the batch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.quadrilateral import quadrilateral_status
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram._batch import Batch
from photogeom.parallelogram._fast_path import EXTERIOR, solve_single
from photogeom.parallelogram._images import relative_stage
from photogeom.parallelogram._kernel_covariance import shaped_covariances
from photogeom.parallelogram._problem import Problem, parse_problem
from photogeom.parallelogram._rectangularity import impose_rectangle, rectangularity_test
from photogeom.parallelogram._refine_stage import impose_rows, refine_stage, refined_in_kernel
from photogeom.parallelogram._result import (
    ExteriorOrientationResult,
    OrientationResult,
    RectangularityResult,
    RelativeOrientationResult,
    SecondSolution,
    build_result,
    rejected_rectangle_warning,
    shaped,
    shaped_part,
)
from photogeom.parallelogram._scale import scale_stage
from photogeom.parallelogram._shape_lines_only import orient_from_lines
from photogeom.parallelogram._shape_outputs import extra_outputs, shape_covariance_stage
from photogeom.parallelogram._shape_stage import shape_conditions_stage, uses_conditions
from photogeom.parallelogram._single import single_from_problem, single_problem
from photogeom.parallelogram._step1 import (
    angle_at_p1,
    distance_ratios_volumetric,
    distances_from_ratios,
    image_vectors,
    model_points,
    width_height_ratio,
)
from photogeom.parallelogram._step2 import exterior_orientation
from photogeom.parallelogram._work import Work, flatten

__all__ = ["orient_parallelogram"]


# --------------------------------------------------------------------------------------
# 2. focal length
# --------------------------------------------------------------------------------------
def _fail_invalid(
    batch: Batch, codes: NDArray[np.int8], name: str, pts: FloatArray
) -> NDArray[np.intp]:
    """Fail the problems whose corners the kernel found not finite or not a convex
    quadrilateral, with the message of the general classifier. Returns the rows that the
    kernel refused but the classifier accepts (at its tolerance), for the general path."""
    for i in np.flatnonzero((codes == kl.CODE_NOT_FINITE) & batch.ok):
        batch.fail(int(i), InputError(f"{name}: contains NaN or inf"))
    rows = np.flatnonzero((codes == kl.CODE_QUADRILATERAL) & batch.ok)
    if rows.size == 0:
        return rows
    status, messages = quadrilateral_status(pts[rows])
    for j in np.flatnonzero(status):
        text = messages[j].replace("photo_points", name)
        batch.fail(int(rows[j]), DegenerateConfigurationError(text))
    return rows[status == 0]


def _focal_length(w: Work) -> None:
    """The focal length where not given, and the shape conditions (``_shape_stage``): eq. (19)
    for a rectangle, eq. (17) for a known ratio, else least squares over every condition."""
    if w.inp.focal_length is not None and not uses_conditions(w):
        return
    valid = kl.run_kernel(w.xy, w.c, w.sigma, None, validate_only=True)
    _fail_invalid(w.batch, valid.codes, "image_points", w.xy)
    if w.batch.good.size:
        shape_conditions_stage(w)


# --------------------------------------------------------------------------------------
# 3. the direct solution: the kernel, then the general functions for what it left
# --------------------------------------------------------------------------------------
def _general_test(w: Work, impose: bool, idx: NDArray[np.intp]) -> dict[str, Any]:
    """Eq. (20) and the adjustment to a right angle by the general functions."""
    xy, c, sig = w.xy[idx], w.c[idx], w.sigma[idx]
    used, m = xy.copy(), idx.size
    z, p = np.full(m, np.nan), np.full(m, np.nan)
    acc, done = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    if w.source == "given":
        t = rectangularity_test(xy, c, sigma=sig, alpha=w.inp.alpha)
        z, p, acc = t.statistic, t.p_value, t.accepted
        adjust = acc & ~w.complete[idx] if w.impose_deferred else acc  # see _direct
        if impose and np.any(adjust):
            used[adjust] = impose_rectangle(xy[adjust], c[adjust], sigma=sig[adjust])[0]
            done = adjust
    return {"statistic": z, "p_value": p, "accepted": acc, "xy": used, "imposed": done}


def _general_step1(w: Work, idx: NDArray[np.intp]) -> dict[str, Any]:
    """Step 1 (eqs. 4, 5, 17, 18) by the general functions."""
    assert w.xy_used is not None
    h = image_vectors(w.xy_used[idx], w.c[idx])
    C = distance_ratios_volumetric(h)
    m = model_points(C, h)
    return {
        "distances": distances_from_ratios(C, h),
        "model_points": m,
        "width_height_ratio": width_height_ratio(m),
        "angle_deg": np.degrees(angle_at_p1(m)),
    }


def _direct(w: Work) -> None:
    """The kernel on every problem; its codes sent to messages or to the general path."""
    test = w.source == "given"
    impose = test and w.inp.kind == "rectangle"
    if impose and refined_in_kernel(w):
        # the compiled refinement replaces the direct solution, from any start (and the
        # object points fix the shape): the adjustment only for the rows it does not take
        impose, w.impose_deferred = False, True
    kernel = w.run_kernel(test=test, impose=impose)
    if w.impose_deferred and not np.all(w.complete):
        impose_rows(w, np.flatnonzero(~w.complete), all_rows=True)
        assert w.kernel is not None
        kernel = w.kernel
    codes, batch = kernel.codes, w.batch
    codes[~batch.ok] = kl.CODE_OK  # failed already (focal length)
    retest = _fail_invalid(batch, codes, "image_points", w.xy)
    for i in np.flatnonzero(codes == kl.CODE_FLAT_ANGLE):
        batch.fail(
            int(i),
            DegenerateConfigurationError("the angle does not depend on the image coordinates"),
        )
    for image in w.images:
        valid = kl.run_kernel(image.xy, w.c, w.sigma, None, validate_only=True)
        _fail_invalid(batch, valid.codes, image.name, image.xy)
    w.xy_used = w.xy if kernel.adjusted is None else kernel.adjusted
    if w.xy_direct is not None:
        w.xy_used = w.xy_direct
    rows = np.concatenate([retest, np.flatnonzero(codes == kl.CODE_IMPOSE)])
    rows = rows[batch.ok[rows]]
    if rows.size:
        rows, res = batch.run(partial(_general_test, w, impose or w.impose_deferred), np.sort(rows))
        if rows.size:
            for name in ("statistic", "p_value", "imposed"):  # accepted: p >= alpha
                w.column(name)[rows] = res[name]
            if kernel.adjusted is not None:
                kernel.adjusted[rows] = res["xy"]
    rows = np.sort(np.concatenate([rows, np.flatnonzero(codes == kl.CODE_STEP1)]))
    rows, res = batch.run(partial(_general_step1, w), rows[batch.ok[rows]])
    if rows.size:
        for name, values in res.items():
            w.column(name)[rows] = values
    w.general_rows = rows
    _rectangularity(w)


def _rectangularity(w: Work) -> None:
    """The test of eq. (20) (with a given focal length), and the warning of a rectangle
    whose right angle it rejected."""
    if w.source != "given":
        return
    w.rectangularity = {  # accepted: p >= alpha, made when read (RectangularityResult)
        "statistic": w.column("statistic"),
        "p_value": w.column("p_value"),
        "alpha": w.inp.alpha,
    }
    if w.inp.kind == "rectangle":
        rows = np.flatnonzero(w.batch.ok & ~(w.column("p_value") >= w.inp.alpha))
        alpha, p_values = w.inp.alpha, w.rectangularity["p_value"][rows].tolist()
        w.batch.warnings.add_rows(rows, _rejected_warnings(alpha, p_values))


def _rejected_warnings(alpha: float, p_values: list[float]) -> list[str]:
    """``rejected_rectangle_warning`` of many rows, alpha formatted once."""
    head, tail = rejected_rectangle_warning(alpha, 0.0).split("(p = 0): ")
    return [f"{head}(p = {p:.3g}): {tail}" for p in p_values]


# --------------------------------------------------------------------------------------
# 4. step 2 (section 6)
# --------------------------------------------------------------------------------------


def _general_step2(w: Work, idx: NDArray[np.intp]) -> dict[str, Any]:
    assert w.objects is not None
    res = exterior_orientation(w.column("model_points")[idx], w.objects[idx])
    for i in idx[np.asarray(res.ambiguous).reshape(-1)]:
        w.batch.warnings[i].extend(res.warnings)
    return {
        "projection_centre": res.projection_centre,
        "rotation_matrix": res.rotation_matrix,
        "scale": res.scale,
    }


def _step2(w: Work) -> None:
    """The kernel's step 2, redone by the general functions where step 1 was, where some
    object coordinates are unknown, and where the kernel did not finish it."""
    if w.objects is None:
        return
    w.exterior = {name: w.views[name] for name in EXTERIOR}
    assert w.kernel is not None
    assert w.general_rows is not None
    rows = np.concatenate(
        [
            w.general_rows,
            np.flatnonzero(~w.complete),
            np.flatnonzero(w.kernel.codes == kl.CODE_STEP2),
        ]
    )
    rows, res = w.batch.run(partial(_general_step2, w), np.unique(rows[w.batch.ok[rows]]))
    if rows.size:
        for name, values in res.items():
            w.exterior[name][rows] = values


# --------------------------------------------------------------------------------------
# 7. the result
# --------------------------------------------------------------------------------------
def _fail_not_finite(w: Work) -> None:
    """A problem whose solution overflowed (coordinates near the float limits) fails.

    The rows the kernel finished have finite outputs of step 1 (it hands the others to the
    general functions); only the rows the numpy functions wrote are read again."""
    if w.kernel is None or w.general_rows is None:  # nothing was solved
        return
    finite = np.isfinite(w.c)
    rows = np.concatenate([w.general_rows, *w.rewritten])
    if rows.size:
        finite[rows] &= kl.step1_finite(w.kernel.table[rows])
    for i in np.flatnonzero(w.batch.ok & ~finite).tolist():
        message = "the solution is not finite: the coordinates overflow the arithmetic"
        w.batch.fail(i, DegenerateConfigurationError(message))


def _result(w: Work) -> OrientationResult:
    """Bad rows to NaN, the relative angles, and the one result builder."""
    v, lead = w.views, w.batch.shape
    _fail_not_finite(w)
    if w.batch.failures:
        bad = ~w.batch.ok
        for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
            v[name][bad] = np.nan
        w.c[bad] = np.nan
        for arr in (w.exterior or {}).values():
            arr[bad] = np.nan
        if w.rectangularity is not None:
            for key in ("statistic", "p_value"):
                w.rectangularity[key][bad] = np.nan  # and so not accepted
    for ro in w.relatives or ():
        for arr in ro.values():
            arr[~w.batch.ok] = np.nan
        R = ro["rotation_matrix"]
        fine = ~np.isnan(R[:, 0, 0])
        if np.any(fine):
            ro["omega_phi_kappa_deg"][fine] = np.degrees(opk_from_matrix(R[fine]))
    exterior = shaped_part(ExteriorOrientationResult, w.exterior, lead)
    return build_result(
        lead=lead,
        distances=shaped(v["distances"], lead),
        model_points=shaped(v["model_points"], lead),
        width_height_ratio=shaped(v["width_height_ratio"], lead),
        angle_deg=shaped(v["angle_deg"], lead),
        focal_length=shaped(w.c, lead),
        focal_length_source=w.source,
        rectangularity=shaped_part(RectangularityResult, w.rectangularity, lead),
        exterior_orientation=exterior,
        relative_orientation=shaped_part(RelativeOrientationResult, w.relative, lead),
        relative_orientations=None
        if w.relatives is None
        else [shaped_part(RelativeOrientationResult, ro, lead) for ro in w.relatives],
        image_tests=w.image_tests,
        second_solution=shaped_part(SecondSolution, w.second, lead),
        covariance=shaped_covariances(w.covariance, lead),
        failures=w.batch.failures,
        warnings=w.batch.warnings,
        **extra_outputs(w, exterior),
    )


def orient_parallelogram(
    image_points: ArrayLike | None = None,
    *,
    frame: str = "pixel",
    principal_point: ArrayLike | None = None,
    focal_length: ArrayLike | None = None,
    shape: str | Mapping[str, float] = "parallelogram",
    object_points: ArrayLike | None = None,
    sigma: ArrayLike = 1.0,
    alpha: float = 0.05,
    second_image: Mapping[str, Any] | None = None,
    refine: bool = True,
    errors: str = "raise",
    images: Sequence[Mapping[str, Any]] | None = None,
    known_distance: Mapping[str, Any] | None = None,
    sides: ArrayLike | None = None,
    lines: Mapping[str, Any] | None = None,
) -> OrientationResult:
    """Exterior orientation from the four image corners of a parallelogram.

    Parameters
    ----------
    image_points : array-like, shape (..., 4, 2)
        Corners P1..P4 in cyclic order; pixels (u right, v down) or photo coordinates.
    frame : {"pixel", "photo"}
    principal_point : array-like, shape (2,) or (..., 2)
        (u0, v0) pixels; required for frame "pixel" (for "photo": an optional offset).
    focal_length : float or array-like, shape (...), optional
        Image units. None: estimated from the shape (eqs. 17-19) or the object points.
    shape : "parallelogram", "rectangle" or a dict of known shape parameters (``_problem``)
    object_points : array-like, shape (4, 3) or (..., 4, 3), optional
        Object coordinates (metres), NaN (null) for unknown ones; at least 7 that fix the
        datum -> ``exterior_orientation`` (eqs. 21-26).
    sigma : float or array-like, shape (...)
        Standard deviation of each image coordinate (image units).
    alpha : float
        Significance level of the rectangularity (eq. 20) and shape tests.
    second_image : dict, optional
        {"image_points", "principal_point", "focal_length", "frame"} of a second image (a
        missing frame, principal point: the first's; focal length: estimated from its
        shape) -> ``relative_orientation`` (section 7).
    refine : bool
        Run the least-squares refinement (covariances, optimal pose).
    errors : {"raise", "status"}
        "raise": a bad problem raises; "status": it gets NaN, a ``status`` and ``message``.
    images : list of dict, optional
        Further images as ``second_image`` (not with it) -> ``relative_orientations`` (one
        per image; the first also as ``relative_orientation``) and ``image_tests``.
    known_distance : dict, optional
        ``{"between": ["P1", "P2"], "value": d}``: the scale (``_scale``).
    sides : array-like, shape (..., 4, 4), optional
        Instead of image_points: segments on P1P2, P2P3, P3P4, P4P1 (``_shape_lines``).
    lines : dict, optional
        ``{"direction_1": [...], "direction_2": [...]}``: segments parallel to P1->P2, P1->P4.

    Returns
    -------
    OrientationResult
        Named as the output JSON.

    Raises
    ------
    InputError, DegenerateConfigurationError

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> xy = [[-80.0, -60.0], [90.0, -50.0], [70.0, 70.0], [-60.0, 50.0]]  # a rectangle
    >>> res = orient_parallelogram(xy, frame="photo", shape="rectangle", refine=False)
    >>> res.focal_length_source, round(float(res.focal_length), 2), res.distances.shape
    ('rectangle', 257.14, (4,))
    >>> line = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
    >>> orient_parallelogram([xy, line], frame="photo", focal_length=200.0, errors="status").status
    array(['ok', 'degenerate'], dtype='<U10')
    """
    args = (image_points, frame, principal_point, focal_length, shape, object_points, sigma)
    more = (alpha, second_image, refine, errors, images, known_distance, sides, lines)
    one = solve_single(single_problem(*args, *more))  # a plain problem, else None
    return _general(*args, *more) if one is None else one


def _general(*args: Any) -> OrientationResult:
    """Lines alone, or the stages; the arguments of orient_parallelogram in their order."""
    image_points, sides, lines = args[0], args[13], args[14]
    if image_points is None and sides is None and lines is not None:
        return _lines_alone(*args)
    return _solve(parse_problem(*args))


def _lines_alone(*args: Any) -> OrientationResult:
    """Lines without corners or sides (``_shape_lines_only``), the arguments of
    orient_parallelogram in their order."""
    _, frame, pp, focal, shape, obj, sigma, alpha, second, refine, _, images, known, _, lines = args
    if obj is not None or second is not None or images is not None or known is not None:
        raise InputError(
            "lines: lines alone (without image_points or sides) give no distances, so they "
            "take no object_points, further images or known_distance"
        )
    kw = {"frame": frame, "principal_point": pp, "focal_length": focal, "shape": shape}
    return orient_from_lines(lines, sigma=sigma, alpha=alpha, refine=refine, **kw)


def _solve(inp: Problem) -> OrientationResult:
    """The stages: one kernel call for a single plain problem, else the batch path."""
    if (one := solve_single(single_from_problem(inp))) is not None:
        return one
    # hostile values (near the float limits, subnormal) overflow on their way; every
    # stage checks its results and the last check (_fail_not_finite) catches the rest
    with np.errstate(all="ignore"):
        w = flatten(inp)
        _focal_length(w)
        _direct(w)
        _step2(w)
        relative_stage(w)
        if inp.refine and inp.kind != "general" and not inp.measured_lines:
            refine_stage(w)
        elif inp.refine:
            shape_covariance_stage(w)
        scale_stage(w)
        return _result(w)
