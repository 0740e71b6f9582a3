"""The outputs of the shape-conditions path of
:func:`~photogeom.parallelogram.orient_parallelogram`: the shape test and camera blocks
(``_shape_result``) from a batch's arrays, and the covariances of a problem of a general
known shape (a known angle, a segment ratio, two conditions).

The least-squares solution of such a problem is the Gauss-Helmert adjustment of
``_focal_conditions`` itself (the corners carry pose and shape; the conditions are all the
redundancy there is), followed by the direct steps 1 and 2 (van den Heuvel 1997, eqs. 4-5,
17-18, 21-26) on the adjusted corners. Its covariances are those of that whole map from
the observed corners, propagated to first order: ``Cov = sigma^2 J J^T`` with J by central
differences (step 1e-6 of the image size) through adjustment and steps.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import PhotogeomError
from photogeom.parallelogram._problem import Problem
from photogeom.parallelogram._result import ExteriorOrientationResult, PoseCamera, shaped
from photogeom.parallelogram._shape_lines import residuals_of, vanishing_points_pixel
from photogeom.parallelogram._shape_result import ShapeTestResult
from photogeom.parallelogram._shape_stage import adjust_rows, uses_objects
from photogeom.parallelogram._step1 import (
    angle_at_p1,
    distance_ratios_volumetric,
    image_vectors,
    model_points,
    width_height_ratio,
)
from photogeom.parallelogram._step2 import exterior_orientation

if TYPE_CHECKING:
    from photogeom.parallelogram._work import Work

__all__ = ["camera_block", "extra_outputs", "shape_covariance_stage"]

_STEP = 1e-6


def camera_block(inp: Problem, focal_length: FloatArray, exterior: Mapping[str, Any]) -> PoseCamera:
    """The camera of each problem where a pose exists (arrays of the exterior's shape): the
    focal length, the principal point of pixel input, and the pose read from ``exterior``
    (the result's part, whose angles are made when first read)."""
    own = {"focal_length": focal_length}
    if inp.frame == "pixel" and inp.principal_point is not None:
        pp = np.asarray(inp.principal_point, dtype=np.float64)
        lead = np.shape(focal_length)
        own["principal_point"] = np.array(np.broadcast_to(pp, (*lead, 2)))
    return PoseCamera(own, exterior)


def extra_outputs(w: Work, exterior: ExteriorOrientationResult | None) -> dict[str, Any]:
    """The optional result fields of the batch ``w``, shaped to its leading dimensions; the
    camera block from the result's ``exterior`` orientation."""
    lead = w.batch.shape
    out: dict[str, Any] = {}
    t = w.shape_test
    if t is not None:
        bad = ~w.batch.ok
        statistic, p_value = t["statistic"].copy(), t["p_value"].copy()
        statistic[bad] = p_value[bad] = np.nan
        out["shape_test"] = ShapeTestResult(
            statistic=shaped(statistic, lead),
            p_value=shaped(p_value, lead),
            accepted=shaped(t["accepted"] & w.batch.ok, lead),
            dof=int(t["dof"]),
            alpha=float(t["alpha"]),
            conditions=tuple(t["conditions"]),
        )
    if w.layout is not None:
        corners = w.xy if w.xy_direct is None else w.xy_direct
        vp = np.full((w.n, 2, 3), np.nan)
        good = w.batch.good
        if good.size:
            vp[good] = _unit_vanishing_points(w, corners[good])
        out["vanishing_points"] = shaped(vp, lead)
        if w.adjusted_obs is not None and w.n == 1 and w.batch.ok[0]:
            assert w.obs is not None
            res = residuals_of(w.obs[0], w.adjusted_obs[0], w.layout)
            out["line_residuals"] = _pixel_residuals(res)
    if w.plane_objects is not None:
        objects = w.plane_objects
        objects[~w.batch.ok] = np.nan
        out["object_points"] = shaped(objects, lead)
    if exterior is not None:
        out["camera"] = camera_block(w.inp, shaped(w.c, lead), exterior)
    return out


def _pixel_residuals(res: dict[str, FloatArray]) -> dict[str, FloatArray]:
    """The residuals are distances: the same in pixels and in the photo frame."""
    return {k: np.asarray(v) for k, v in res.items()}


def _outputs(w: Work, rows: NDArray[np.intp], obs: FloatArray) -> dict[str, FloatArray]:
    """The direct solution of ``rows`` from observations obs (rows.size, m): the map whose
    Jacobian gives the covariances."""
    res = adjust_rows(w, rows, uses_objects(w), obs)
    c = res["c"]
    h = image_vectors(res["adjusted"], c)
    m = model_points(distance_ratios_volumetric(h), h)
    out = {
        "width_height_ratio": width_height_ratio(m),
        "angle_deg": np.degrees(angle_at_p1(m)),
    }
    if w.inp.focal_length is None:
        out["focal_length"] = c
    if w.layout is not None:
        vp = _unit_vanishing_points(w, res["adjusted"])
        out["vanishing_point_1"], out["vanishing_point_2"] = vp[:, 0], vp[:, 1]
    if w.objects is not None and bool(np.all(w.complete[rows])):
        eo = exterior_orientation(m, w.objects[rows])
        out["omega_phi_kappa_deg"] = np.degrees(opk_from_matrix(eo.rotation_matrix))
        out["projection_centre"] = eo.projection_centre
    return out


def _unit_vanishing_points(w: Work, corners: FloatArray) -> FloatArray:
    """Unit-norm vanishing points (n, 2, 3) of corners (n, 4, 2), pixels for pixel input."""
    pp = None
    if w.inp.frame == "pixel" and w.inp.principal_point is not None:
        pp = np.asarray(w.inp.principal_point, dtype=np.float64)
    return np.stack([vanishing_points_pixel(xy, pp) for xy in corners])


def _covariance(w: Work, rows: NDArray[np.intp]) -> dict[str, FloatArray]:
    k = rows.size
    obs = w.xy[rows].reshape(k, 8) if w.obs is None else w.obs[rows]
    m = obs.shape[-1]
    h = _STEP * np.max(np.abs(obs), axis=-1)
    steps = h[:, None, None] * np.eye(m)
    both = np.concatenate([obs[:, None] + steps, obs[:, None] - steps], axis=1)  # (k, 2m, m)
    rep = np.repeat(rows, 2 * m)
    outs = _outputs(w, rep, both.reshape(k * 2 * m, m))
    cov = {}
    for key, val in outs.items():
        v = val.reshape(k, 2, m, -1)
        d = v[:, 0] - v[:, 1]
        if key == "omega_phi_kappa_deg":
            d = (d + 180.0) % 360.0 - 180.0
        J = np.swapaxes(d / (2.0 * h[:, None, None]), -1, -2)  # (k, q, m)
        C = (w.sigma[rows] ** 2)[:, None, None] * (J @ np.swapaxes(J, -1, -2))
        cov[key] = C[:, 0, 0] if C.shape[-1] == 1 else C
    return cov


def shape_covariance_stage(w: Work) -> None:
    """The covariances of the good rows of a general known shape (``w.covariance``); a row
    whose propagation fails keeps its solution, with a warning."""
    good = w.batch.good
    if good.size == 0 or w.shape_test is None:
        return
    parts: list[tuple[NDArray[np.intp], dict[str, FloatArray]]] = []
    for idx in [good] if good.size == 1 else [good[:1], good[1:]]:
        try:
            parts.append((idx, _covariance(w, idx)))
        except (PhotogeomError, np.linalg.LinAlgError) as exc:
            for i in idx.tolist():
                w.batch.warnings[i].append(f"the covariance could not be propagated ({exc})")
    for idx, cov in parts:
        for key, values in cov.items():
            if key not in w.covariance:
                w.covariance[key] = np.full((w.n, *values.shape[1:]), np.nan)
            w.covariance[key][idx] = values
