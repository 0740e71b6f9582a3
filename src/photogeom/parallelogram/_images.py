"""Further images of the parallelogram: the relative orientation of each to the first
(van den Heuvel 1997, section 7), with the known shape among the conditions of the
adjustment, a shape test and, where it is not given, the focal length of each image.

``images`` is a list of further images (``second_image`` is shorthand for a list of one),
each {image_points, principal_point, focal_length, frame}; a missing principal point or
frame is the first image's. A missing focal length is estimated from that image alone
when the shape fixes it (a rectangle, a known angle or ratio: eqs. 17-19 and their least
squares, ``_focal_conditions``); with shape "parallelogram" it is required (never silently
the first image's).

The section-7 adjustment of each pair takes the observed corners of both images and the
conditions: equal width/height ratio (eq. 17), equal angle (eq. 18), and the known shape
on image 1 (so on both), e.g. the right angle of a rectangle, so that the adjusted models
of both are exactly of the known shape. Where the first image's shape test rejected the
shape, only the equalities are imposed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.statistics import chi2_sf
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram import _focal_conditions as fc
from photogeom.parallelogram._batch import flat
from photogeom.parallelogram._problem import positive, to_photo
from photogeom.parallelogram._relative import (
    parallelogram_relative_orientation,
    relative_orientation_covariance,
)
from photogeom.parallelogram._result import shaped
from photogeom.parallelogram._shape_result import ShapeTestResult
from photogeom.parallelogram._shape_stage import corner_conditions

if TYPE_CHECKING:
    from photogeom.parallelogram._problem import Problem
    from photogeom.parallelogram._work import Work

__all__ = ["FurtherImage", "flatten_images", "relative_stage"]

_RELATIVE = ("rotation_matrix", "base_direction", "base", "scale_ratio", "omega_phi_kappa_deg")


@dataclass(eq=False)
class FurtherImage:
    """One further image, flattened to the batch's n rows."""

    name: str  # "second_image" or "images[k]"
    xy: FloatArray  # (n, 4, 2) photo frame
    c: FloatArray | None  # (n,), None: to be estimated


def flatten_images(inp: Problem, n: int) -> list[FurtherImage]:
    """The further images of ``inp`` broadcast to the batch's n rows."""
    out = []
    for name, item in inp.images:
        xy = to_photo(
            item["image_points"],
            item.get("frame", inp.frame),
            item.get("principal_point", inp.principal_point),
            name,
        )
        f = item.get("focal_length")
        c = None if f is None else flat(positive(f, f"{name}.focal_length"), inp.lead, n, ())
        out.append(FurtherImage(name, flat(xy, inp.lead, n, (4, 2)), c))
    return out


def _image_focal(w: Work, image: FurtherImage, idx: NDArray[np.intp]) -> dict[str, Any]:
    """c of a further image (estimated where not given) and its shape test, rows idx."""
    conditions = w.inp.spec.conditions
    fn = partial(corner_conditions, conditions=conditions)
    obs = image.xy[idx].reshape(idx.size, 8)
    c = None if image.c is None else image.c[idx]
    sol = fc.solve_conditions(obs, fn, w.sigma[idx], c)
    if image.c is None and np.any(sol.code):
        raise DegenerateConfigurationError(
            f"{image.name}: focal_length cannot be estimated from the shape in this image "
            "(its vanishing points give no real focal length); give it"
        )
    chi2 = np.where(sol.code == fc.CODE_OK, sol.chi2, np.nan)
    return {"c": sol.focal_length, "chi2": chi2, "dof": np.full(idx.size, sol.dof)}


def _image_test(w: Work, chi2: FloatArray, dof: int, ok: NDArray[np.bool_]) -> ShapeTestResult:
    lead = w.batch.shape
    p = chi2_sf(chi2, dof) if dof >= 1 else np.full(chi2.shape, np.nan)
    chi2, p = np.where(ok, chi2, np.nan), np.where(ok, p, np.nan)
    accepted = (p >= w.inp.alpha) if dof >= 1 else ok
    return ShapeTestResult(
        statistic=shaped(chi2, lead),
        p_value=shaped(p, lead),
        accepted=shaped(accepted & ok, lead),
        dof=dof,
        alpha=w.inp.alpha,
        conditions=tuple(c.name for c in w.inp.spec.conditions),
    )


def _first_accepted(w: Work) -> NDArray[np.bool_]:
    """Rows whose first image accepted its known shape (or had nothing to test)."""
    if w.shape_test is not None:
        return np.asarray(w.shape_test["accepted"], dtype=bool) | np.isnan(w.shape_test["p_value"])
    if w.rectangularity is not None and w.inp.kind == "rectangle":
        return np.asarray(w.rectangularity["p_value"] >= w.rectangularity["alpha"])
    return np.ones(w.n, dtype=bool)


def _pair(
    w: Work, image: FurtherImage, c2: FloatArray, shaped_rows: bool, idx: NDArray[np.intp]
) -> dict[str, Any]:
    """The adjusted relative orientation of the rows idx, and its covariances."""
    conditions = w.inp.spec.conditions if shaped_rows else ()
    c1, sig = w.c[idx], w.sigma[idx]
    res = parallelogram_relative_orientation(
        w.xy[idx], c1, image.xy[idx], c2[idx], sigma=sig, conditions=conditions
    )
    out = {
        "rotation_matrix": res.rotation_matrix,
        "base": res.base,
        "base_direction": res.base_direction,
        "scale_ratio": res.scale_ratio,
    }
    if w.inp.refine:
        cov = relative_orientation_covariance(res, c1, c2[idx], sigma=sig)
        out.update({f"cov_{k}": v for k, v in cov.items()})
    return out


def _one_image(w: Work, k: int, image: FurtherImage) -> tuple[dict[str, FloatArray], Any]:
    """The relative orientation (n-first arrays) and shape test of further image k."""
    n = w.n
    ro = {k: np.full((n, 3, 3) if k == "rotation_matrix" else (n, 3), np.nan) for k in _RELATIVE}
    ro["scale_ratio"] = np.full(n, np.nan)
    test = None
    c2 = image.c
    if w.inp.spec.conditions:
        rows, res = w.batch.run(partial(_image_focal, w, image), w.batch.good)
        chi2 = np.full(n, np.nan)
        chi2[rows] = res.get("chi2", ())
        if c2 is None:
            c2 = np.full(n, np.nan)
            c2[rows] = res["c"]
        dof = len(w.inp.spec.conditions) - (1 if image.c is None else 0)
        ok = np.zeros(n, dtype=bool)
        ok[rows] = True
        test = _image_test(w, chi2, dof, ok)
    assert c2 is not None
    accepted = _first_accepted(w)
    for shaped_rows in (True, False):
        sel = w.batch.good[accepted[w.batch.good] == shaped_rows]
        rows, res = w.batch.run(partial(_pair, w, image, c2, shaped_rows), sel)
        for key, values in res.items():
            if key.startswith("cov_"):
                name = key[4:]
                cov_key = f"relative_{name}" if k == 0 else f"relative{k + 1}_{name}"
                if cov_key not in w.covariance:
                    w.covariance[cov_key] = np.full((n, *values.shape[1:]), np.nan)
                w.covariance[cov_key][rows] = values
            else:
                ro[key][rows] = values
    ro["focal_length"] = c2
    return ro, test


def relative_stage(w: Work) -> None:
    """Section 7 for every further image: ``w.relative`` (the first), ``w.relatives`` and
    ``w.image_tests``."""
    if not w.images:
        return
    relatives, tests = [], []
    for k, image in enumerate(w.images):
        ro, test = _one_image(w, k, image)
        relatives.append(ro)
        tests.append(test)
    w.relatives = relatives
    w.relative = {key: relatives[0][key] for key in _RELATIVE}
    w.image_tests = tests if any(t is not None for t in tests) else None
