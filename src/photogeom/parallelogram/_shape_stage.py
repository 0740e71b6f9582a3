"""The stage of :func:`~photogeom.parallelogram.orient_parallelogram` that takes the known
shape and the known object points to the focal length and the corners used by step 1
(van den Heuvel 1997, eqs. 17-20, generalised in ``_focal_conditions``).

- A single condition (a right angle, eq. 19, or a width/height ratio, eq. 17) and no whole
  object points, c unknown: the closed forms of ``_step1`` (no redundancy).
- Whole object points (all four known), c unknown: the two conditions of their homography
  (``focal_length_source`` "object_points"); a ``shape`` given beside them is implied by the
  points (a warning if the points disagree with it).
- Any other shape (a known angle, any segment ratio, two conditions), c given or not: the
  Gauss-Helmert adjustment of the corners with c; ``shape_test`` is its chi-square test
  (the redundancy is the number of conditions, less one when c is estimated). When the test
  accepts, step 1 uses the adjusted corners, which have the known shape exactly.
"""

from __future__ import annotations

from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.statistics import chi2_sf
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram import _focal_conditions as fc
from photogeom.parallelogram._shape_conditions import (
    CornerConditions,
    ShapeCondition,
    condition_values,
    model_condition_values,
)
from photogeom.parallelogram._shape_lines import Layout, corners_of, line_conditions
from photogeom.parallelogram._step1 import (
    FOCAL_NO_REAL,
    FOCAL_NOT_DETERMINED,
    focal_failure_message,
    focal_ratio_status,
    focal_rectangle_status,
)

if TYPE_CHECKING:
    from photogeom.parallelogram._work import Work

__all__ = ["adjust_rows", "shape_conditions_stage", "uses_conditions", "uses_objects"]

#: A focal length whose standard deviation exceeds this fraction of it gets a warning.
POOR_FOCAL = 0.2


def corner_conditions(obs: NDArray, c: NDArray, conditions: tuple[ShapeCondition, ...]) -> NDArray:
    """The shape conditions on the corners of each row of obs (n, 8) at focal lengths c."""
    return condition_values(obs.reshape(*obs.shape[:-1], 4, 2), c, conditions)


def _with_lines(obs: NDArray, c: NDArray, *params: NDArray, base: Any, layout: Layout) -> NDArray:
    """The conditions ``base`` on the corners of obs, then one per further line."""
    corners = corners_of(obs, layout)
    parts = [] if base is None else [base(corners.reshape(*corners.shape[:-2], 8), c, *params)]
    if layout.n1 + layout.n2:
        parts.append(line_conditions(obs, layout))
    return np.concatenate(parts, axis=-1)


def uses_conditions(w: Work) -> bool:
    """Whether the problem needs this stage (else the closed forms and the kernel do)."""
    if w.inp.kind == "general" or w.layout is not None:
        return True
    return uses_objects(w)


def _what(conditions: tuple[ShapeCondition, ...], objects: bool) -> str:
    if objects:
        return "object points"
    if conditions == (ShapeCondition("angle", 90.0),):
        return "rectangle"
    return "shape " + ", ".join(c.name for c in conditions)


def _object_shape_warning(w: Work, rows: NDArray[np.intp]) -> None:
    """Warn where a given shape disagrees with the object points that replace it."""
    conditions = w.inp.spec.conditions
    if not conditions or w.objects is None:
        return
    values = model_condition_values(w.objects[rows], conditions)
    for i in rows[np.max(np.abs(values), axis=-1) > 1e-3].tolist():
        w.batch.warnings[i].append(
            "shape: the object points do not have the given shape (to 1e-3); "
            "the object points were used"
        )


def _fail_codes(
    w: Work, rows: NDArray[np.intp], code: NDArray[np.int_], what: str, xy: FloatArray
) -> None:
    step1 = {fc.CODE_NOT_DETERMINED: FOCAL_NOT_DETERMINED, fc.CODE_NO_SOLUTION: FOCAL_NO_REAL}
    for j in np.flatnonzero(code).tolist():
        if code[j] == fc.CODE_DEPENDENT:
            text = f"the conditions of the {what} are dependent: they do not fix the focal length"
        else:
            text = focal_failure_message(step1[int(code[j])], what, xy[j])
        w.batch.fail(int(rows[j]), DegenerateConfigurationError(text))


def _closed_form(w: Work, rows: NDArray[np.intp]) -> None:
    """Eq. (19) for a rectangle, eq. (17) for a known ratio (one condition, no redundancy)."""
    xy = w.xy[rows]
    if w.inp.kind == "rectangle":
        c_est, code = focal_rectangle_status(xy)
        what = "rectangle"
    else:
        assert w.inp.ratio is not None
        c_est, code = focal_ratio_status(xy, w.inp.ratio)
        what = "width/height ratio"
    for j in np.flatnonzero(code).tolist():
        message = focal_failure_message(int(code[j]), what, xy[j])
        w.batch.fail(int(rows[j]), DegenerateConfigurationError(message))
    w.c[rows] = c_est


def adjust_rows(
    w: Work, rows: NDArray[np.intp], objects: bool, obs: FloatArray | None = None
) -> dict[str, Any]:
    """The Gauss-Helmert adjustment of the rows (observations ``obs``, (rows.size, m), by
    default the observed ones: the corners, or sides and lines)."""
    layout = w.layout
    if obs is None:
        obs = w.xy[rows].reshape(rows.size, 8) if layout is None else w.obs[rows]  # type: ignore[index]
    given = None if w.inp.focal_length is None else w.c[rows]
    params: tuple[FloatArray, ...] = ()
    base: Any = None
    if objects:
        assert w.objects is not None
        params, base = (fc.plane_coordinates(w.objects[rows]),), fc.PLANE_CONDITIONS
    elif w.inp.spec.conditions:
        base = CornerConditions(w.inp.spec.conditions)
    if layout is not None and base is None and layout.n1 + layout.n2 == 0:
        assert given is not None  # sides, no condition: the corners are the intersections
        n = rows.size
        zero = np.zeros(n)
        corners = corners_of(obs, layout)
        return {
            "c": given,
            "adjusted": corners,
            "adjusted_obs": obs,
            "chi2": zero,
            "dof": np.zeros(n, dtype=int),
            "sigma_c": zero,
            "code": np.zeros(n, dtype=int),
        }
    fn = base if layout is None else partial(_with_lines, base=base, layout=layout)
    sol = fc.solve_conditions(obs, fn, w.sigma[rows], given, params)
    adjusted = sol.adjusted if layout is None else corners_of(sol.adjusted, layout)
    return {
        "c": sol.focal_length,
        "adjusted": adjusted.reshape(rows.size, 4, 2),
        "adjusted_obs": sol.adjusted,
        "chi2": sol.chi2,
        "dof": np.full(rows.size, sol.dof),
        "sigma_c": sol.sigma_focal,
        "code": sol.code,
    }


def _test(w: Work, chi2: FloatArray, dof: int) -> dict[str, Any]:
    p = chi2_sf(chi2, dof) if dof >= 1 else np.full(chi2.shape, np.nan)
    return {
        "statistic": chi2,
        "dof": dof,
        "p_value": p,
        "accepted": p >= w.inp.alpha if dof >= 1 else np.ones(chi2.shape, dtype=bool),
        "alpha": w.inp.alpha,
    }


def uses_objects(w: Work) -> bool:
    """Whether the object points give the conditions (all known, c to estimate)."""
    return w.inp.focal_length is None and w.objects is not None and bool(np.all(w.complete))


def shape_conditions_stage(w: Work) -> None:
    """The focal length (where not given) and the corners for step 1 of the good rows."""
    good = w.batch.good
    objects = uses_objects(w)
    if not objects and w.inp.kind in ("rectangle", "ratio") and w.layout is None:
        w.source = w.inp.kind
        _closed_form(w, good)
        return
    conditions = () if objects else w.inp.spec.conditions
    what = _what(conditions, objects)
    if w.inp.focal_length is None:
        w.source = "object_points" if objects else "shape"
    if objects:
        _object_shape_warning(w, good)
    rows, res = w.batch.run(partial(adjust_rows, w, objects=objects), good)
    if not rows.size:
        return
    code = res["code"]
    if objects and w.inp.kind in ("rectangle", "ratio"):
        # the shape alone (eq. 19 or 17) where the points do not fix c, with a warning;
        # the refinement (with the shape and the points) has the last word on these
        lost = code == fc.CODE_NOT_DETERMINED
        _closed_form(w, rows[lost])
        for i in rows[lost & w.batch.ok[rows]].tolist():
            w.batch.warnings[i].append(
                "the object points do not fix the focal length (the optical axis is nearly "
                f"perpendicular to the plane): it is from the {w.inp.kind} alone"
            )
        code = np.where(lost, fc.CODE_OK, code)
    _fail_codes(w, rows, code, what, w.xy[rows])
    keep = (res["code"] == fc.CODE_OK) & w.batch.ok[rows]
    rows = rows[keep]
    res = {k: v[keep] for k, v in res.items()}
    dof = int(res["dof"][0]) if rows.size else 0
    test = _test(w, res["chi2"], dof)
    w.c[rows] = res["c"]
    w.sigma_focal = np.full(w.n, np.nan)
    w.sigma_focal[rows] = res["sigma_c"]
    names = [c.name for c in conditions] or (["object points"] if objects else [])
    if w.layout is not None and w.layout.n1 + w.layout.n2:
        names.append(f"lines through the vanishing points ({w.layout.n1} + {w.layout.n2})")
    _store_test(w, rows, test, names)
    accepted = np.asarray(test["accepted"], dtype=bool)
    w.xy_direct = w.xy.copy()
    w.xy_direct[rows[accepted]] = res["adjusted"][accepted]
    if w.layout is not None:
        assert w.obs is not None
        w.adjusted_obs = w.obs.copy()
        w.adjusted_obs[rows] = res["adjusted_obs"]
    for i, p in zip(rows[~accepted].tolist(), test["p_value"][~accepted].tolist(), strict=True):
        w.batch.warnings[i].append(
            f"shape conditions rejected at alpha = {w.inp.alpha:g} (p = {p:.3g}): "
            "the known shape was not imposed"
        )
    poor = rows[res["sigma_c"] > POOR_FOCAL * res["c"]]
    for i in poor.tolist():
        share = 100 * w.sigma_focal[i] / w.c[i]
        w.batch.warnings[i].append(
            f"the focal length is poorly determined by the data (standard deviation {share:.0f} %)"
        )


def _store_test(w: Work, rows: NDArray[np.intp], test: dict[str, Any], names: list[str]) -> None:
    full = {
        "statistic": np.full(w.n, np.nan),
        "p_value": np.full(w.n, np.nan),
        "accepted": np.zeros(w.n, dtype=bool),
    }
    for key, arr in full.items():
        arr[rows] = test[key]
    w.shape_test = full | {"dof": test["dof"], "alpha": test["alpha"], "conditions": names}
