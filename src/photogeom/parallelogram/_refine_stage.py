"""The refinement stage of :func:`~photogeom.parallelogram.orient_parallelogram`: the direct
solution of van den Heuvel (1997) (eqs. 4-5, 17-26) refined by least squares
(:func:`~photogeom.parallelogram.refine_parallelogram`), with the covariances and the second
solution of the planar ambiguity, written into the batch's arrays.

The problems of the default call (every object point known, the focal length given) are
refined by the compiled kernel (``_kernel_refine``), in place in the kernel's table; the
others, and those the kernel hands back, by the numpy engine. A rectangle that failed its
test (eq. 20) is refined as a parallelogram; one that passed (or whose focal length came
from it, eq. 19) keeps the right angle. A problem whose
refinement fails or does not converge keeps its direct solution, with a warning; one whose
refinement diverges (the focal length went to 0, values became infinite or NaN: the data
do not determine the solution the direct one claimed) fails with that message, alone.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError, PhotogeomError
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._kernel_covariance import KernelCovariances, put_rows
from photogeom.parallelogram._refinement import RefinedSolution, refine_parallelogram

if TYPE_CHECKING:
    from photogeom.parallelogram._work import Work

__all__ = ["impose_rows", "refine_stage", "refined_in_kernel"]


def _groups(w: Work, good: NDArray[np.intp]) -> list[tuple[NDArray[np.intp], object]]:
    """The rows to refine together, each with its shape condition."""
    kind = w.inp.kind
    if kind == "rectangle" and w.source == "given":
        imposed = w.column("imposed")[good] == 1.0
        return [(good[imposed], "rectangle"), (good[~imposed], "parallelogram")]
    if kind == "ratio":
        return [(good, {"width_height_ratio": w.inp.ratio})]
    return [(good, kind)]


def _refine_rows(
    w: Work, idx: NDArray[np.intp], shape: object, covariance: MutableMapping[str, FloatArray]
) -> RefinedSolution | None:
    """refine_parallelogram on the rows idx; None (and a warning per row) if it fails.
    A numerical failure of LAPACK (not expected: the engine solves only finite systems)
    fails the rows concerned alone: the group is bisected down to them."""
    kwargs: dict[str, Any] = {}
    if w.objects is not None and w.exterior is not None:
        kwargs = {
            "object_points": w.objects[idx],
            "initial_rotation": w.exterior["rotation_matrix"][idx],
            "initial_centre": w.exterior["projection_centre"][idx],
            "initial_scale": w.exterior["scale"][idx],
        }
    try:
        return refine_parallelogram(
            w.xy[idx],
            w.c[idx],
            estimate_focal=w.source != "given",
            shape=shape,
            initial_model_points=w.column("model_points")[idx],
            sigma=w.sigma[idx],
            **kwargs,
        )
    except PhotogeomError as exc:
        for i in idx:
            w.batch.warnings[i].append(f"refinement failed ({exc}); direct solution reported")
        return None
    except np.linalg.LinAlgError as exc:
        if idx.size == 1:
            message = f"the refinement failed: numerical failure ({exc})"
            w.batch.fail(int(idx[0]), DegenerateConfigurationError(message))
            return None
        half = idx.size // 2
        for part in (idx[:half], idx[half:]):
            _refine_and_store(w, part, shape, covariance)
        return None


def _store(
    w: Work,
    use: NDArray[np.intp],
    sel: NDArray[np.intp],
    sol: RefinedSolution,
    covariance: MutableMapping[str, FloatArray],
) -> None:
    """The refined values of the rows ``use`` (rows ``sel`` of ``sol``) over the direct ones."""
    # renormalise exactly: distances[0] == 1 and |P1| == 1
    mp = sol.model_points[sel]
    w.rewritten.append(use)  # for the finite check of the result (_orient._fail_not_finite)
    w.column("model_points")[use] = mp / np.linalg.norm(mp[:, :1], axis=-1, keepdims=True)
    w.column("distances")[use] = sol.distances[sel] / sol.distances[sel][:, :1]
    w.column("width_height_ratio")[use] = sol.width_height_ratio[sel]
    w.column("angle_deg")[use] = sol.angle_deg[sel]
    w.c[use] = sol.focal_length[sel]
    eo = w.exterior
    if eo is not None and sol.rotation_matrix is not None and sol.projection_centre is not None:
        eo["rotation_matrix"][use] = sol.rotation_matrix[sel]  # the angles follow it (_result)
        eo["projection_centre"][use] = sol.projection_centre[sel]
        if sol.scale is not None:
            eo["scale"][use] = sol.scale[sel]
    for k, v in sol.covariance.items():
        put_rows(covariance, k, use, v[sel], w.n)


def _store_second(
    w: Work, use: NDArray[np.intp], sel: NDArray[np.intp], sol: RefinedSolution
) -> None:
    """The second solution of the planar ambiguity of the rows ``use``."""
    if sol.second_solution is None:
        return
    if w.second is None:
        w.second = {}
    for k, v in sol.second_solution.items():
        if v is None:
            continue
        arr = np.asarray(v)
        if k not in w.second:
            fill: Any = False if arr.dtype == bool else np.nan
            w.second[k] = np.full((w.n, *arr.shape[1:]), fill, dtype=arr.dtype)
        w.second[k][use] = arr[sel]


def _refine_and_store(
    w: Work, idx: NDArray[np.intp], shape: object, covariance: MutableMapping[str, FloatArray]
) -> None:
    """Refine the rows ``idx`` and store what converged; a diverged row fails with the
    reason, one that did not converge keeps its direct solution with a warning."""
    sol = _refine_rows(w, idx, shape, covariance)
    if sol is None:
        return
    conv = np.asarray(sol.converged, dtype=bool).reshape(idx.size)
    failure = np.asarray(sol.failure).reshape(idx.size)
    for i, why in zip(idx[~conv].tolist(), failure[~conv].tolist(), strict=True):
        if why:
            w.batch.fail(i, DegenerateConfigurationError(why))
        else:
            w.batch.warnings[i].append("refinement did not converge; direct solution reported")
    use, sel = idx[conv], np.flatnonzero(conv)
    _store(w, use, sel, sol, covariance)
    _store_second(w, use, sel, sol)


#: the second solution's fields and the refinement's columns that hold them
_SECOND = (
    ("model_points", "second_model_points"),
    ("rotation_matrix", "second_rotation_matrix"),
    ("projection_centre", "second_projection_centre"),
    ("residual_rms", "second_residual_rms"),
)


def refined_in_kernel(w: Work) -> bool:
    """Whether the rows of ``w`` whose object points are all known go to the compiled
    refinement (the default call: refined, object points, the focal length given), which
    replaces their direct solution: it is only its start."""
    inp = w.inp
    return bool(
        inp.refine
        and inp.kind != "general"
        and not inp.measured_lines
        and w.source == "given"
        and inp.kernel_ready
        and inp.object_points is not None
    )


def impose_rows(w: Work, rows: NDArray[np.intp], *, all_rows: bool) -> None:
    """The kernel's direct solution of ``rows`` again, with the right angle imposed where
    the test of eq. (20) passes: the adjustment that ``refined_in_kernel`` let the batch
    skip, for the rows that need it after all (their object points partly unknown, or
    handed back to the numpy engine by the compiled refinement). Each problem is solved
    alone, so these rows get the bits of a batch that imposed the angle everywhere. With
    ``all_rows`` False only the rows it adjusted are replaced (the others keep their
    solution, from the general functions too). A handed-back row whose adjustment the
    kernel does not finish (``CODE_IMPOSE``; a batch that imposed everywhere adjusts it by
    the general ``impose_rectangle``) keeps its unadjusted start: every object point is
    known, so the numpy engine reaches the same minimum from it, to its step tolerance
    rather than bit for bit (5e-8 m in a case found)."""
    k = w.kernel
    assert k is not None and w.kernel_objects is not None
    obj = w.kernel_objects if w.kernel_objects.size == 12 else w.kernel_objects[rows]
    xy = w.xy if w.xy_direct is None else w.xy_direct  # the corners run_kernel solves
    again = kl.run_kernel(
        xy[rows], w.c[rows], w.sigma[rows], obj, test=True, impose=True, alpha=w.inp.alpha
    )
    assert again.adjusted is not None
    if not all_rows:
        keep = (again.codes == kl.CODE_OK) & (kl.column(again.table, "imposed") == 1.0)
        k.table[rows[keep]] = again.table[keep]
        return
    adjusted = xy.copy() if k.adjusted is None else k.adjusted
    k.table[rows], k.codes[rows], adjusted[rows] = again.table, again.codes, again.adjusted
    w.kernel = k._replace(adjusted=adjusted)


def _compiled(
    w: Work, good: NDArray[np.intp]
) -> tuple[NDArray[np.intp], MutableMapping[str, FloatArray]]:
    """The compiled refinement of the rows of ``good`` it takes (every object point known,
    the focal length given), in place in the kernel's table; returns the rows left for the
    numpy engine and the covariances (the compiled rows', made when first read)."""
    if (
        w.objects is None
        or w.source != "given"
        or w.kernel is None
        or not w.inp.kernel_ready
        or w.inp.object_points is None
    ):
        return good, {}
    todo = np.zeros(w.n, dtype=bool)
    todo[good] = True
    todo &= w.complete
    if not todo.any():
        return good, {}
    objects = w.inp.object_points if w.inp.object_points.ndim == 2 else w.objects
    out = kr.run_refine(w.kernel.table, w.xy, w.c, w.sigma, objects, todo)
    cols = kr.refine_columns(out.extra)
    found = cols["second_found"] == 1.0
    if found.any():  # the kernel wrote the second minimum's row of these rows alone
        rows = np.flatnonzero(found)
        second = kr.second_columns(out.second[rows])
        w.second = {"found": found}
        for name, column in _SECOND:
            w.second[name] = np.full((w.n, *second[column].shape[1:]), np.nan)
            w.second[name][rows] = second[column]
    back = good[out.codes[good] != kr.REFINE_OK]
    handed_back = back[out.codes[back] == kr.REFINE_GENERAL]  # not those it did not take
    if w.impose_deferred and handed_back.size:
        impose_rows(w, handed_back, all_rows=False)
    return back, KernelCovariances(out.extra)


def refine_stage(w: Work) -> None:
    """Refine every good problem of the batch ``w`` (with object points: those whose
    step 2 succeeded); the covariances go to ``w.covariance`` before those already there."""
    good = w.batch.good
    if w.exterior is not None:
        good = good[~np.isnan(w.exterior["rotation_matrix"][:, 0, 0][good])]
    if good.size == 0:
        return
    good, covariance = _compiled(w, good)
    for idx, shape in _groups(w, good):
        if idx.size:
            _refine_and_store(w, idx, shape, covariance)
    for name, value in w.covariance.items():  # those of the stages before, as dict's |
        covariance[name] = value
    w.covariance = covariance  # the second solution's angles: made when read (_result_parts)
