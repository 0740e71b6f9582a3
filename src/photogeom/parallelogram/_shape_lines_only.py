"""Lines alone (no corners, no sides): ``lines`` with at least two segments per direction
give the two vanishing points (eq. 6, fitted by least squares to every segment of a
direction: ``_lines.fit_vanishing_point``), the focal length from their right angle or a
known angle (eqs. 18-19 written with vanishing points) and the rotation of the plane frame
(X along direction 1, Z the normal, ``_camera_vanishing``); no distances (the corners are
unknown), so ``distances``, ``model_points`` and the width/height ratio are NaN.

The covariances (``refine=True``) of the focal length, the rotation angles and the
vanishing points are propagated to first order from the endpoints (central differences of
the whole map, step 1e-6 of the image size).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import InputError
from photogeom.parallelogram._camera_vanishing import (
    direction_of_vanishing_point,
    focal_length_from_vanishing_points,
    rotation_from_vanishing_points,
)
from photogeom.parallelogram._lines import (
    fit_vanishing_point,
    oriented_like,
    vanishing_point_to_pixel,
)
from photogeom.parallelogram._problem import check_alpha, check_frame, parse_shape_spec, positive
from photogeom.parallelogram._result import OrientationResult, build_result
from photogeom.parallelogram._shape_lines import parse_lines

__all__ = ["orient_from_lines"]

_STEP = 1e-6


def _angle(shape: object) -> float:
    spec = parse_shape_spec(shape)
    angles = [c.value for c in spec.conditions if c.kind == "angle"]
    if not angles:
        raise InputError(
            "lines: lines alone fix the focal length from a right angle or a known angle "
            '(shape "rectangle" or {"angle_deg": a}), or give focal_length'
        )
    return math.radians(angles[0])


def _solve(
    seg1: FloatArray, seg2: FloatArray, sigma: float, c: float | None, angle: float | None
) -> tuple[Any, Any, float, FloatArray]:
    v1 = fit_vanishing_point(seg1, sigma, name="lines.direction_1")
    v2 = fit_vanishing_point(seg2, sigma, name="lines.direction_2")
    p1, p2 = oriented_like(v1.point, seg1[0]), oriented_like(v2.point, seg2[0])
    if c is None:
        assert angle is not None
        c = focal_length_from_vanishing_points(p1, p2, angle)
    R = rotation_from_vanishing_points(p1, p2, c)
    return v1, v2, float(c), R


def _outputs(seg1: FloatArray, seg2: FloatArray, sigma: float, c: Any, angle: Any) -> FloatArray:
    v1, v2, f, R = _solve(seg1, seg2, sigma, c, angle)
    p1, p2 = oriented_like(v1.point, seg1[0]), oriented_like(v2.point, seg2[0])
    return np.r_[f, np.degrees(opk_from_matrix(R)), p1, p2]


def _covariance(seg1: FloatArray, seg2: FloatArray, sigma: float, c: Any, angle: Any) -> FloatArray:
    obs = np.r_[seg1.ravel(), seg2.ravel()]
    h = _STEP * float(np.max(np.abs(obs)))
    n1 = seg1.size
    cols = []
    for j in range(obs.size):
        d = np.zeros(obs.size)
        d[j] = h
        plus, minus = obs + d, obs - d
        a = _outputs(plus[:n1].reshape(-1, 4), plus[n1:].reshape(-1, 4), sigma, c, angle)
        b = _outputs(minus[:n1].reshape(-1, 4), minus[n1:].reshape(-1, 4), sigma, c, angle)
        diff = a - b
        diff[1:4] = (diff[1:4] + 180.0) % 360.0 - 180.0
        cols.append(diff / (2.0 * h))
    J = np.stack(cols, axis=-1)
    return sigma**2 * J @ J.T


def orient_from_lines(
    lines: Mapping[str, Any],
    *,
    frame: str,
    principal_point: ArrayLike | None,
    focal_length: ArrayLike | None,
    shape: object,
    sigma: ArrayLike,
    alpha: float,
    refine: bool,
) -> OrientationResult:
    """The focal length, rotation and vanishing points from lines alone (one problem).

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> lines = {"direction_1": [[0, 0, 100, 10], [0, 50, 100, 55]],
    ...          "direction_2": [[0, 0, 10, 100], [100, 10, 105, 100]]}
    >>> res = orient_parallelogram(frame="photo", lines=lines, focal_length=500.0)
    >>> res.vanishing_points.shape, bool(np.isnan(res.distances).all())
    ((2, 3), True)
    """
    check_frame(frame)
    check_alpha(alpha)
    seg1, seg2 = parse_lines(lines, frame, principal_point)
    for name, seg in (("direction_1", seg1), ("direction_2", seg2)):
        if len(seg) < 2:
            raise InputError(
                f"lines.{name}: lines alone need at least 2 segments per direction, got {len(seg)}"
            )
    sig = float(positive(sigma, "sigma"))
    c = None if focal_length is None else float(positive(focal_length, "focal_length"))
    angle = None if c is not None else _angle(shape)
    v1, v2, f, R = _solve(seg1, seg2, sig, c, angle)
    pp = None if frame == "photo" or principal_point is None else np.asarray(principal_point)
    points, covs = [], {}
    for k, (v, seg) in enumerate(((v1, seg1), (v2, seg2)), start=1):
        p, C = oriented_like(v.point, seg[0]), v.covariance
        if pp is not None:
            p, C = vanishing_point_to_pixel(p, C, pp)
        elif p[2] < 0:
            p = -p
        points.append(p)
        covs[f"vanishing_point_{k}"] = C
    if refine:
        full = _covariance(seg1, seg2, sig, c, angle)
        if c is None:
            covs["focal_length"] = np.array(full[0, 0])
        covs["omega_phi_kappa_deg"] = full[1:4, 1:4]
    opk = np.degrees(opk_from_matrix(R))
    camera = {"focal_length": np.array(f), "rotation_matrix": R, "omega_phi_kappa_deg": opk}
    if pp is not None:
        camera["principal_point"] = np.asarray(pp, dtype=np.float64)
    d = [
        direction_of_vanishing_point(oriented_like(v.point, s[0]), f)
        for v, s in ((v1, seg1), (v2, seg2))
    ]
    cos = float(np.dot(d[0], d[1]))
    nan = np.array(np.nan)
    return build_result(
        lead=(),
        distances=np.full(4, np.nan),
        model_points=np.full((4, 3), np.nan),
        width_height_ratio=nan,
        angle_deg=np.array(math.degrees(math.acos(max(-1.0, min(1.0, cos))))),
        focal_length=np.array(f),
        focal_length_source="given" if c is not None else "vanishing_points",
        covariance=covs,
        failures={},
        warnings={},
        vanishing_points=np.stack(points),
        line_residuals={"direction_1": v1.residuals, "direction_2": v2.residuals},
        camera=camera,
    )
