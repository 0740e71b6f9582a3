"""Several parallelograms, one camera: the joint least-squares orientation of one image
from several parallelograms (facade windows, a wall and the ground, two walls).

Each parallelogram contributes its corners, sides or lines (van den Heuvel 1997: coplanar
parallel lines), its known shape parameters (eqs. 17-18) and object points in the one
object frame of all. One adjustment (:mod:`._camera_model`) gives the focal length, the
pose and, when three mutually perpendicular directions are present, the principal point:
the orthocentre of their three vanishing points (Caprile & Torre 1990, as in fSpy's
three-point mode) is the start, and the adjustment refines it together with everything
else. Lines along the object frame's axes (``axis_lines``) and parallelograms whose sides
run along two axes (``plane``) are observations of the same camera (:mod:`._camera_axes`).
docs/cameras.md has the JSON in and out and the equations.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.core.statistics import chi2_sf
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._camera_axes import (
    add_axes_conditions,
    align_plane_sides,
    axes_datum_warning,
    axes_start,
    axis_outputs,
    check_axes_against_rotation,
)
from photogeom.parallelogram._camera_model import (
    Adjustment,
    Arr,
    JointModel,
    adjust,
    cayley_complex,
    jacobian,
)
from photogeom.parallelogram._camera_problem import (
    CAMERA_FIELDS,
    CameraProblem,
    parse_camera_problem,
)
from photogeom.parallelogram._camera_result import (
    CameraBlock,
    CameraResult,
    GlobalTest,
    ParallelogramResult,
)
from photogeom.parallelogram._camera_start import (
    UNSCALED_DATUMS,
    Start,
    focal_length_start,
    principal_point_candidates,
    start_values,
)
from photogeom.parallelogram._problem import check_fields

__all__ = [
    "camera_problem_from_json",
    "camera_problem_of_json",
    "orient_camera",
    "orient_camera_problem",
]

_FLIP = np.diag([1.0, -1.0, 1.0])  # internal (u, v down) <-> photo (x, y up) frame


def orient_camera(
    parallelograms: Sequence[Mapping[str, Any]] = (),
    *,
    axis_lines: Mapping[str, Any] | None = None,
    frame: str = "pixel",
    principal_point: ArrayLike | str | None = None,
    focal_length: float | None = None,
    sigma: float = 1.0,
    alpha: float = 0.05,
    refine: bool = True,
) -> CameraResult:
    """One camera from several parallelograms seen in one image.

    Parameters
    ----------
    parallelograms : list of dict
        Each {``image_points`` | ``sides`` | ``lines``, ``shape``, ``object_points`` (in
        one common object frame, null unknown), ``known_distance``, ``plane`` ("xy",
        "xz", "yz": P1 -> P2 along the first axis, P1 -> P4 along the second)}, as in
        docs/cameras.md. May be empty with ``axis_lines``.
    axis_lines : dict, optional
        {"x": [...], "y": [...], "z": [...]}: segments [u1, v1, u2, v2] of object lines
        parallel to the object frame's X, Y and Z axes (two or more per axis).
    frame : {"pixel", "photo"}
        Of every image measurement.
    principal_point : [u0, v0] or "estimate"
        Required for frame "pixel"; "estimate" needs three mutually perpendicular
        directions (two right-angled parallelograms tied by object points).
    focal_length : float, optional
        Image units; None: estimated (a shape or the object points must fix it).
    sigma : float
        Standard deviation of each measured image coordinate (corners and endpoints).
    alpha : float
        Significance level of the global test.
    refine : bool
        False: the direct start values only (no adjustment, no covariances).

    Returns
    -------
    CameraResult

    Raises
    ------
    InputError
        A bad field, named (``parallelograms[1].lines.direction_2``).
    DegenerateConfigurationError
        Input that does not determine the camera; the message names what is free.

    Examples
    --------
    >>> import json
    >>> from photogeom.parallelogram._camera import camera_problem_from_json, orient_camera
    >>> with open("examples/camera_two_rectangles.json") as f:
    ...     kwargs = camera_problem_from_json(json.load(f))
    >>> res = orient_camera(**kwargs)
    >>> round(res.camera.focal_length, 3), [round(float(v), 3) for v in res.camera.principal_point]
    (1500.0, [960.0, 540.0])
    >>> res.redundancy, res.datum
    (7, 'object_points')
    """
    problem = parse_camera_problem(
        parallelograms, frame, principal_point, focal_length, sigma, alpha, refine, axis_lines
    )
    return orient_camera_problem(problem)


def orient_camera_problem(problem: CameraProblem) -> CameraResult:
    """:func:`orient_camera` of a problem already parsed (:func:`camera_problem_of_json`,
    ``parse_camera_problem``): the photo tool parses each edit's measurement once.

    Examples
    --------
    >>> import json
    >>> from photogeom.parallelogram._camera import camera_problem_of_json
    >>> with open("examples/camera_two_rectangles.json") as f:
    ...     problem = camera_problem_of_json(json.load(f))
    >>> round(orient_camera_problem(problem).camera.focal_length, 3)
    1500.0
    """
    with np.errstate(all="ignore"):  # hostile values: the results are checked instead
        if problem.has_axes:
            result = _result(problem, *_solve_with_axes(problem))
        elif not problem.estimate_principal_point:
            assert problem.principal_point is not None
            pp = problem.principal_point
            c = problem.focal_length or focal_length_start(problem, pp)
            result = _result(problem, *_solve(problem, pp, c))
        else:
            result = _result(problem, *_solve_with_principal_point(problem))
    cam = result.camera
    if not (np.isfinite(cam.focal_length) and np.isfinite(cam.rotation_matrix).all()):
        raise DegenerateConfigurationError(
            "the input does not give a finite camera (coordinates beyond the float range?)"
        )
    return result


def _solve_with_principal_point(
    problem: CameraProblem,
) -> tuple[JointModel, Start, Adjustment | None]:
    """The principal point estimated: an adjustment from every orthocentre start (one per
    triangle of vanishing points that can be mutually perpendicular); the best fit wins."""
    _check_estimate(problem)
    candidates = principal_point_candidates(problem)
    if not candidates:
        raise InputError(
            'principal_point: "estimate" needs three mutually perpendicular directions, and '
            "no right-angled parallelogram's vanishing points form an acute triangle with a "
            "vanishing point of another one"
        )
    best, failure = None, None
    for pp, c in candidates:
        try:
            solved = _solve(problem, pp, problem.focal_length or c)
        except DegenerateConfigurationError as exc:
            failure = exc
            continue
        cost = _cost(*solved)
        if best is None or cost < best[0]:
            best = (cost, solved)
    if best is None:
        assert failure is not None
        raise failure
    return best[1]


def _solve_with_axes(problem: CameraProblem) -> tuple[JointModel, Start, Adjustment | None]:
    """Start values from the axes' vanishing points (the orthocentre for an estimated
    principal point, with three axes); an estimated principal point with fewer axes is
    left to the object points' starts."""
    axes = axes_start(problem)
    if axes.principal_point is None:
        return _solve_with_principal_point(problem)
    pp = axes.principal_point
    c = axes.focal_length or focal_length_start(problem, pp)
    return _solve(problem, pp, c, axes.rotation)


def _check_estimate(problem: CameraProblem) -> None:
    if len(problem.items) < 2:
        raise InputError(
            'principal_point: "estimate" needs three mutually perpendicular directions: at '
            "least two parallelograms (a facade and the ground, two walls), got 1"
        )
    if not any(item.known for item in problem.items):
        raise InputError(
            'principal_point: "estimate" needs the parallelograms tied together by '
            "object_points in one object frame (so that their directions are known to be "
            "perpendicular)"
        )


def _cost(model: JointModel, start: Start, adj: Adjustment | None) -> float:
    r = adj.residuals if adj is not None else model.residuals(start.x)
    return float(np.sum(r**2))


def _solve(
    problem: CameraProblem, pp: FloatArray, c: float, axes_rotation: FloatArray | None = None
) -> tuple[JointModel, Start, Adjustment | None]:
    model = JointModel(problem.items, problem.sigma, np.eye(3), problem.axis_lines)
    start = start_values(problem, model, pp, c, axes_rotation)
    align_plane_sides(model, problem, start.x)
    if start.datum == "object_points":
        check_axes_against_rotation(problem, start.R0, pp, c)
    _add_conditions(model, problem, start)
    if not problem.refine:
        return model, start, None
    return model, start, adjust(model, start.x)


def _add_conditions(model: JointModel, problem: CameraProblem, start: Start) -> None:
    """Fixed camera values, the datum, the sizes nothing fixes, known coordinates, shapes."""
    if problem.focal_length is not None:
        model.add("focal_length", lambda x, c=problem.focal_length: x[..., 0] - c)
    if problem.principal_point is not None:
        pp = problem.principal_point
        model.add("principal_point", lambda x, v=pp: x[..., 1:3] - v)
    if start.datum == "first parallelogram":  # P1 = 0, a = (1, 0, 0), b in the XY plane
        index = model.layout.item_start[0] + np.array([0, 1, 2, 3, 4, 5, 8])
        values = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        model.add("datum", lambda x, i=index, v=values: x[..., i] - v)
    if start.datum == "known_distance":  # P1 = 0, a along X, b in the XY plane; the scale:
        index = model.layout.item_start[0] + np.array([0, 1, 2, 4, 5, 8])
        model.add("datum", lambda x, i=index: x[..., i])  # the known distance below
    add_axes_conditions(model, problem, start.datum)
    for k in start.free_scale:
        s = model.layout.item_start[k]
        d2 = float(np.sum((start.x[s : s + 3] - start.x[6:9]) ** 2))
        model.add(f"size of {problem.items[k].name}", lambda x, s=s, d2=d2: _dist2(x, s) - d2)
    for k, item in enumerate(problem.items):
        if item.known:
            assert item.object_points is not None
            mask = np.isfinite(item.object_points)
            values = item.object_points[mask]
            model.add(
                f"{item.name}.object_points",
                lambda x, k=k, m=mask, v=values: model.corners(x, k)[..., m] - v,
            )
        for cond in item.conditions:
            model.add(f"{item.name}.shape", _shape_condition(model, k, cond.kind, cond))
        if item.known_distance is not None and not _given_by_object_points(item):
            _check_distance_against_start(model, start, k, item)
            model.add(f"{item.name}.known_distance", _distance_condition(model, k, item))


def _given_by_object_points(item: Any) -> bool:
    """Both corners of the known distance known: checked against it when parsed."""
    i, j, _ = item.known_distance
    P = item.object_points
    return P is not None and bool(np.isfinite(P[[i, j]]).all())


#: A known distance off by more than this fraction from what the object points and the
#: image give at the start is a gross error (a wrong value or pair of corners), refused.
DISTANCE_MISFIT = 0.25


def _check_distance_against_start(model: JointModel, start: Start, k: int, item: Any) -> None:
    """With object points the start places every sized parallelogram: a known distance
    far from the start's is refused with both values (the adjustment would diverge)."""
    if start.datum != "object_points" or k in start.free_scale:
        return
    i, j, d = item.known_distance
    P = model.corners(start.x, k)
    found = float(np.linalg.norm(P[j] - P[i]))
    if abs(found - d) > DISTANCE_MISFIT * d:
        raise InputError(
            f"{item.name}.known_distance: {d:g} between P{i + 1} and P{j + 1}, but the object "
            f"points and the image give about {found:.4g}; remove one or correct it"
        )


def _distance_condition(model: JointModel, k: int, item: Any) -> Any:
    """``|P_j - P_i|^2 - d^2``: the scale from one known distance (eq. 21's lambda)."""
    i, j, d = item.known_distance

    def distance(x: Arr) -> Arr:
        P = model.corners(x, k)
        e = P[..., j, :] - P[..., i, :]
        return np.sum(e * e, axis=-1) - d * d

    return distance


def _dist2(x: Arr, s: int) -> Arr:
    d = x[..., s : s + 3] - x[..., 6:9]
    return d[..., 0] ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2


def _shape_condition(model: JointModel, k: int, kind: str, cond: Any) -> Any:
    """Eq. (18) ``a . b = |a| |b| cos(angle)`` or eq. (17) ``|PiPj|^2 = r^2 |PkPl|^2``."""
    if kind == "angle":
        cos_a = math.cos(cond.value)

        def angle(x: Arr) -> Arr:
            _, a, b = model.sides_of(x, k)
            ab, aa, bb = (np.sum(p * q, axis=-1) for p, q in ((a, b), (a, a), (b, b)))
            return ab - cos_a * np.sqrt(aa * bb) if abs(cos_a) > 1e-15 else ab

        return angle
    (i, j), (m, n) = cond.segments
    r2 = cond.value**2

    def ratio(x: Arr) -> Arr:
        P = model.corners(x, k)
        num, den = P[..., j, :] - P[..., i, :], P[..., n, :] - P[..., m, :]
        return np.sum(num * num, axis=-1) - r2 * np.sum(den * den, axis=-1)

    return ratio


# --------------------------------------------------------------------------------------
# the result
# --------------------------------------------------------------------------------------
def _opk_deg(model: JointModel, x: Arr) -> Arr:
    """omega, phi, kappa (degrees) of R0 cayley(q), complex-safe (for the complex step)."""
    R = model.R0 @ cayley_complex(x[..., 3:6])
    omega = np.arctan(-R[..., 1, 2] / R[..., 2, 2])
    phi = np.arcsin(R[..., 0, 2])
    kappa = np.arctan(-R[..., 0, 1] / R[..., 0, 0])
    return np.stack([omega, phi, kappa], axis=-1) * (180.0 / math.pi)


def _opk_exact(R: FloatArray) -> FloatArray:
    return np.asarray(np.degrees(opk_from_matrix(R)), dtype=np.float64)


#: The unknowns that the direction images depend on: c, u0, v0 and the rotation q.
_CAMERA_ROTATION = (0, 1, 2, 3, 4, 5)


def _propagate(
    func: Any, x: FloatArray, Q: FloatArray | None, columns: Any = None
) -> FloatArray | None:
    """``J Q J^T`` of func at x; ``columns``: the only unknowns func depends on."""
    if Q is None:
        return None
    J = jacobian(func, x, columns)
    return np.asarray(J @ Q @ J.T, dtype=np.float64)


def _vanishing_points(model: JointModel, k: int, sign: FloatArray) -> Any:
    def vps(x: Arr) -> Arr:
        _, a, b = model.sides_of(x, k)
        h = model.image(x, np.stack([a, b], axis=-2), point=False)
        norm = np.sqrt(np.sum(h * h, axis=-1, keepdims=True))
        return (h / norm * sign[:, None]).reshape(*h.shape[:-2], 6)

    return vps


def _item_result(
    model: JointModel,
    x: FloatArray,
    Q: FloatArray | None,
    k: int,
    problem: CameraProblem,
    placed: bool,
    parts: dict[str, Any],
    opk: FloatArray,
) -> ParallelogramResult:
    frame = problem.frame
    _, a, b = (v.real for v in model.sides_of(x, k))
    h = model.image(x, np.stack([a, b]), point=False)
    sign = np.where(h[:, 2] < 0, -1.0, 1.0)
    func = _vanishing_points(model, k, sign)
    V = func(x).reshape(2, 3)
    first = model.layout.item_start[k]  # the directions a and b of item k, the camera
    cov6 = _propagate(func, x, Q, [*_CAMERA_ROTATION, *range(first + 3, first + 9)])
    cov = None if cov6 is None else np.stack([cov6[:3, :3], cov6[3:, 3:]])
    if frame == "photo":
        V = V @ _FLIP
        cov = None if cov is None else _FLIP @ cov @ _FLIP
    X = model.corners(x, k)
    _, _, R, X0 = (np.real(v) for v in model.frame_parts(x))
    d = X - X0
    dist = float(np.linalg.norm(d[0]))
    m = d @ R / dist
    eo = None
    if placed:
        eo = {
            "projection_centre": X0,
            "rotation_matrix": R,
            "omega_phi_kappa_deg": opk.copy(),  # the camera's R: one camera
            "scale": dist,
        }
    residuals = {key: np.real(v) for key, v in parts.items()}
    if frame == "photo" and "image_points" in residuals:
        residuals["image_points"] = residuals["image_points"] * [1.0, -1.0]
    return ParallelogramResult(
        vanishing_points=V,
        covariance={"vanishing_points": cov},
        object_points=X if placed else None,
        model_points=m,
        exterior_orientation=eo,
        width_height_ratio=float(np.linalg.norm(a) / np.linalg.norm(b)),
        angle_deg=math.degrees(math.acos(float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b))))),
        residuals=residuals,
    )


def _camera_block(
    model: JointModel, x: FloatArray, Q: FloatArray | None, frame: str, datum: str
) -> CameraBlock:
    c, pp, R, X0 = (np.real(v) for v in model.frame_parts(x))
    flip = np.array([1.0, -1.0]) if frame == "photo" else np.ones(2)
    cov: dict[str, Any] = {}
    if Q is not None:
        cov["focal_length"] = float(Q[0, 0])
        cov["principal_point"] = Q[1:3, 1:3] * np.outer(flip, flip)
        cov["rotation"] = 4.0 * Q[3:6, 3:6]  # rotation vector = 2 q to first order
        cov["omega_phi_kappa_deg"] = _propagate(lambda z: _opk_deg(model, z), x, Q, [3, 4, 5])
        if datum not in UNSCALED_DATUMS:
            cov["projection_centre"] = Q[6:9, 6:9]
    return CameraBlock(
        focal_length=float(c),
        principal_point=pp * flip,
        projection_centre=X0 if datum not in UNSCALED_DATUMS else None,
        rotation_matrix=R,
        omega_phi_kappa_deg=_opk_exact(R),
        covariance=cov,
    )


def _result(
    problem: CameraProblem, model: JointModel, start: Start, adj: Adjustment | None
) -> CameraResult:
    x = start.x if adj is None else adj.x
    Q = None if adj is None else adj.covariance
    warnings = list(problem.warnings)
    placed_all = start.placed
    if start.datum.startswith("axes"):
        warnings.append(axes_datum_warning(problem, start.datum))
    elif start.datum == "known_distance":
        warnings.append(
            "no object points: the pose and the object points are in the first "
            "parallelogram's plane frame (origin P1, X along P1->P2, Z its normal), scaled "
            "by its known_distance"
        )
    elif not placed_all:
        warnings.append(
            "no object points: the rotation is relative to the first parallelogram's plane "
            "frame (X along P1->P2, Z its normal); the projection centre and the object "
            "points are not determined"
        )
    for k in start.free_scale:
        if placed_all:
            warnings.append(
                f"{problem.items[k].name}: no object points fix its size, so its object_points "
                "are not determined"
            )
    parts = model.residual_parts(x)
    camera = _camera_block(model, x, Q, problem.frame, start.datum)
    items = tuple(
        _item_result(
            model,
            x,
            Q,
            k,
            problem,
            placed_all and k not in start.free_scale,
            parts[k],
            camera.omega_phi_kappa_deg,
        )
        for k in range(len(problem.items))
    )
    r = model.residuals(x) if adj is None else adj.residuals
    dof = 0 if adj is None else adj.redundancy
    if adj is not None and adj.dropped and adj.dropped_misclosure > 1e-6:
        warnings.append(
            f"the conditions {', '.join(sorted(set(adj.dropped)))} depend on the others and "
            f"miss by up to {adj.dropped_misclosure:.3g} at the solution"
        )
    chi2 = float(np.sum(np.real(r) ** 2))
    p = float(chi2_sf(chi2, dof)) if dof > 0 else None
    test = GlobalTest(
        sigma0=math.sqrt(chi2 / dof) if dof > 0 else None,
        chi2=chi2,
        dof=dof,
        p_value=p,
        alpha=problem.alpha,
        accepted=None if p is None else bool(p >= problem.alpha),
    )
    if test.accepted is False:
        warnings.append(
            f"the global test rejects the model (chi2 = {chi2:.4g} with {dof} degrees of "
            f"freedom, p = {p:.3g} < alpha = {problem.alpha:g}): look at the residuals"
        )
    axis_points, axis_cov, axis_residuals = axis_outputs(model, x, Q, problem.frame)
    return CameraResult(
        status="ok",
        message=None,
        frame=problem.frame,
        datum=start.datum,
        camera=camera,
        parallelograms=items,
        redundancy=dof,
        global_test=test,
        iterations=0 if adj is None else adj.iterations,
        warnings=tuple(warnings),
        axis_vanishing_points=axis_points,
        axis_vanishing_point_covariance=axis_cov,
        axis_line_residuals=axis_residuals,
    )


def camera_problem_from_json(data: object) -> dict[str, Any]:
    """Keyword arguments of :func:`orient_camera` from the input JSON (a top-level
    ``parallelograms`` list and/or ``axis_lines``, and the shared camera fields), checked.

    Examples
    --------
    >>> from photogeom.parallelogram._camera import camera_problem_from_json
    >>> camera_problem_from_json({"parallelograms": [], "colour": 1})
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: input: unknown field 'colour'; valid fields are parallelograms, axis_lines, frame, principal_point, focal_length, sigma, alpha, refine
    """  # noqa: E501
    kwargs = _json_kwargs(data)
    parse_camera_problem(**kwargs)  # every field checked here, once
    return kwargs


def camera_problem_of_json(data: object) -> CameraProblem:
    """The input JSON of :func:`camera_problem_from_json` parsed and checked, for
    :func:`orient_camera_problem` (one parse where ``orient_camera(**kwargs)`` makes two).

    Examples
    --------
    >>> from photogeom.parallelogram._camera import camera_problem_of_json
    >>> camera_problem_of_json({"axis_lines": {"x": [[0, 0, 9, 1]]}}).frame
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: principal_point: required with frame "pixel" ([u0, v0] pixels, or "estimate")
    """  # noqa: E501
    return parse_camera_problem(**_json_kwargs(data))


def _json_kwargs(data: object) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise InputError(f"input: expected a JSON object, got {type(data).__name__}")
    check_fields(data, CAMERA_FIELDS, "input")
    if data.get("parallelograms") is None and data.get("axis_lines") is None:
        raise InputError("parallelograms: required (a list of parallelograms), or axis_lines")
    return {k: data[k] for k in CAMERA_FIELDS if data.get(k) is not None}
