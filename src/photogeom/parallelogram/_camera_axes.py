"""The object frame's axes in the camera problem: lines parallel to X, Y and Z (fSpy's
red, green and blue lines) and parallelograms whose sides run along two of them
(``plane``).

Every segment of an axis, from ``axis_lines`` or from the sides and lines of a
parallelogram with a ``plane``, passes through the axis's vanishing point ``M R^T e_k``
(docs/cameras.md). Here: the start values from those vanishing points, the conditions of
a plane and of the datum of the axes, and the axes' outputs.

- Vanishing points: the linear estimate from each axis's segments
  (:func:`~photogeom.parallelogram._lines.linear_vanishing_point`; the joint adjustment
  then gives the maximum-likelihood ones).
- Principal point (``"estimate"``, three axes): the orthocentre H of the three vanishing
  points, and ``c^2 = -(v_i - H) . (v_j - H)`` (Caprile & Torre 1990).
- Focal length (principal point p given): ``c^2 = -(v_i - p) . (v_j - p)`` for each pair of
  perpendicular axes (van den Heuvel 1997, eq. 19 written with vanishing points), the median.
- Rotation: the columns of ``R^T`` are the axes' unit directions ``(x, y, -c w)`` in the
  photo camera frame, made orthonormal (the nearest rotation). A vanishing point gives a
  direction up to its sign; the signs are those of the first parallelogram with a plane
  (its P1 -> P2 runs along +first axis, P1 -> P4 along +second), else the convention: X
  (Y when no X is seen) points away from the camera, Z up in the image (also when Z is
  not seen and follows as X x Y); the third axis makes the frame right-handed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._camera_model import Arr, JointModel, jacobian
from photogeom.parallelogram._camera_problem import AXES, CameraProblem
from photogeom.parallelogram._camera_start import (
    direction_segments,
    homogeneous_to_photo,
    image_corners,
    orthocentre,
)
from photogeom.parallelogram._camera_vanishing import (
    _cross3,
    direction_of_vanishing_point,
    focal_length_from_vanishing_points,
)
from photogeom.parallelogram._lines import linear_vanishing_point, oriented_like

__all__ = [
    "AxesStart",
    "add_axes_conditions",
    "align_plane_sides",
    "axes_datum_warning",
    "axes_start",
    "axis_outputs",
    "axis_segments",
    "check_axes_against_rotation",
    "seen_axes",
]

#: An axis's lines whose vanishing point is farther than this (degrees, as object
#: directions) from the axis of the object points' frame are a gross error, refused.
AXIS_MISFIT_DEG = 10.0
#: Two vanishing points closer than this (unit homogeneous, in coordinates scaled by the
#: size of the measured segments) are one point: the two axes cannot be perpendicular.
COINCIDENT = 1e-6


@dataclass(frozen=True)
class AxesStart:
    """Start values from the axes: the principal point (None: not from the axes), the
    focal length (None: not from the axes), R (photo frame -> object) and the vanishing
    points of the seen axes (internal frame, unit homogeneous)."""

    principal_point: FloatArray | None
    focal_length: float | None
    rotation: FloatArray
    vanishing_points: dict[int, FloatArray]


def axis_segments(problem: CameraProblem) -> list[FloatArray]:
    """Per axis, every segment (n, 4) along it: its axis_lines, then the direction-1 and
    direction-2 segments of each parallelogram with a plane along it."""
    pooled = [[segs] for segs in problem.axis_lines]
    for item in problem.items:
        if item.plane is not None:
            d1, d2 = direction_segments(item, image_corners(item))
            pooled[item.plane[0]].append(d1)
            pooled[item.plane[1]].append(d2)
    return [np.vstack(p) for p in pooled]


def seen_axes(problem: CameraProblem, segments: list[FloatArray]) -> list[int]:
    """The axes with at least two segments; one segment only is refused."""
    for k, segs in enumerate(segments):
        if len(segs) == 1:
            raise InputError(
                f"axis_lines.{AXES[k]}: an axis needs at least 2 segments (two lines fix "
                "its vanishing point), got 1"
            )
    seen = [k for k, segs in enumerate(segments) if len(segs) >= 2]
    if len(seen) < 2 and not any(item.known for item in problem.items):
        raise InputError(
            f"axis_lines: one axis only ({AXES[seen[0]]}) does not fix the rotation: give "
            "the lines of a second axis (or a parallelogram with a plane)"
        )
    return seen


def _conditioned(V: FloatArray, centre: FloatArray, span: float) -> FloatArray:
    W = np.array([(V[0] - centre[0] * V[2]) / span, (V[1] - centre[1] * V[2]) / span, V[2]])
    return W / np.linalg.norm(W)


def _vanishing_points(
    problem: CameraProblem, segments: list[FloatArray], seen: list[int]
) -> dict[int, FloatArray]:
    """The (linear) vanishing point of each seen axis; coincident ones are refused."""
    vps = {k: linear_vanishing_point(segments[k], f"axis_lines.{AXES[k]}") for k in seen}
    ends = np.vstack([segments[k].reshape(-1, 2) for k in seen])
    centre, span = ends.mean(axis=0), max(float(np.ptp(ends, axis=0).max()), 1e-300)
    for n, i in enumerate(seen):
        for j in seen[n + 1 :]:
            gap = _cross3(_conditioned(vps[i], centre, span), _conditioned(vps[j], centre, span))
            if float(np.linalg.norm(gap)) < COINCIDENT:
                raise DegenerateConfigurationError(
                    f"axis_lines: the vanishing points of {AXES[i]} and {AXES[j]} coincide "
                    "(their lines meet in one point), so they cannot be two perpendicular "
                    "axes; check which axis each line belongs to"
                )
    return vps


def _principal_point(vps: dict[int, FloatArray]) -> tuple[FloatArray, float]:
    """Caprile & Torre (1990): the orthocentre of three finite vanishing points, and c."""
    points = []
    for k in range(3):
        V = vps[k]
        if abs(V[2]) < 1e-12 * float(np.linalg.norm(V[:2])):
            raise DegenerateConfigurationError(
                f'principal_point: "estimate" needs three finite vanishing points, but the '
                f"lines of {AXES[k]} are parallel in the image (its vanishing point is at "
                "infinity); give principal_point"
            )
        points.append(V[:2] / V[2])
    H = orthocentre(*points)
    c2 = None if H is None else -float((points[0] - H) @ (points[1] - H))
    if H is None or c2 is None or not c2 > 0:
        raise DegenerateConfigurationError(
            "principal_point: the three vanishing points do not form an acute triangle, so "
            "no principal point makes the axes perpendicular; check which axis each line "
            "belongs to"
        )
    return H, math.sqrt(c2)


def _focal_length(vps: dict[int, FloatArray], pp: FloatArray) -> float:
    """The median of ``c^2 = -(v_i - p) . (v_j - p)`` over the pairs of seen axes."""
    found, failure = [], None
    seen = sorted(vps)
    for n, i in enumerate(seen):
        for j in seen[n + 1 :]:
            try:
                found.append(
                    focal_length_from_vanishing_points(
                        homogeneous_to_photo(vps[i], pp),
                        homogeneous_to_photo(vps[j], pp),
                        names=(AXES[i], AXES[j]),
                    )
                )
            except DegenerateConfigurationError as exc:
                failure = failure or exc
    if not found:
        assert failure is not None
        raise failure
    return float(np.median(found))


def _flip_unless(d: FloatArray, primary: float, secondary: float) -> FloatArray:
    """d, or -d when the primary test (the secondary if the primary is ~0) is negative."""
    score = primary if abs(primary) > 1e-12 else secondary
    return -d if score < 0 else d


def _rotation(
    problem: CameraProblem, vps: dict[int, FloatArray], pp: FloatArray, c: float
) -> FloatArray:
    """R from the oriented axis directions (their signs: the module docstring)."""
    plane_items = [item for item in problem.items if item.plane is not None]
    d: dict[int, FloatArray] = {}
    if plane_items:
        item = plane_items[0]
        d1, d2 = direction_segments(item, image_corners(item))
        i, j = item.plane  # type: ignore[misc]
        for k, seg in ((i, d1[0]), (j, d2[0])):
            d[k] = direction_of_vanishing_point(
                homogeneous_to_photo(oriented_like(vps[k], seg), pp), c
            )
        pair = (i, j)
    else:
        for k, V in vps.items():
            d[k] = direction_of_vanishing_point(homogeneous_to_photo(V, pp), c)
        h = 0 if 0 in d else 1
        d[h] = _flip_unless(d[h], -d[h][2], d[h][0])  # away from the camera (-z), else right
        if 2 in d:
            d[2] = _flip_unless(d[2], d[2][1], d[2][2])  # up in the image, else backwards
            pair = (h, 2)
        else:
            z = _cross3(d[0], d[1])
            d[1] = _flip_unless(d[1], z[1], z[2])  # X x Y up in the image
            pair = (0, 1)
    third = ({0, 1, 2} - set(pair)).pop()
    cross = _cross3(d[(third + 1) % 3], d[(third + 2) % 3])  # right-handed
    if third in vps:  # seen: its measured direction, with the sign of the cross product
        measured = direction_of_vanishing_point(homogeneous_to_photo(vps[third], pp), c)
        d[third] = measured if measured @ cross > 0 else -measured
    else:
        d[third] = cross
    Rt = np.stack([d[0], d[1], d[2]], axis=-1)  # columns: R^T e_k
    U, _, Vt = np.linalg.svd(Rt)
    Rt = U @ Vt
    return np.asarray(Rt.T, dtype=np.float64)


def axes_start(problem: CameraProblem) -> AxesStart:
    """The principal point, focal length and rotation from the axes' vanishing points.

    With three axes and ``"estimate"``, the principal point is their orthocentre; with
    fewer, an estimated principal point is left to the object points (None), or refused
    when there are none. The focal length is the given one, or from the vanishing points.
    """
    try:
        segments = axis_segments(problem)
        return _axes_start(problem, segments, seen_axes(problem, segments))
    except np.linalg.LinAlgError:
        raise DegenerateConfigurationError(
            "the vanishing points of the axes cannot be computed (coordinates beyond the "
            "float range?)"
        ) from None


def _axes_start(problem: CameraProblem, segments: list[FloatArray], seen: list[int]) -> AxesStart:
    vps = _vanishing_points(problem, segments, seen)
    if not all(np.isfinite(V).all() for V in vps.values()):
        raise np.linalg.LinAlgError("not finite")
    pp, c = problem.principal_point, problem.focal_length
    if pp is None and len(seen) == 3:
        pp, c_vp = _principal_point(vps)
        c = c or c_vp
    elif pp is None:
        if not any(item.known for item in problem.items):
            raise InputError(
                'principal_point: "estimate" needs three axes (lines of x, y and z, or planes '
                f"that show them), got {', '.join(AXES[k] for k in seen)}"
            )
        return AxesStart(None, None, np.eye(3), vps)
    if c is None and len(seen) >= 2:
        try:
            c = _focal_length(vps, pp)
        except DegenerateConfigurationError:
            if not any(item.known for item in problem.items):
                raise
            # object points fix the rotation, and may fix c (their homography)
    R = np.eye(3) if c is None else _rotation(problem, vps, pp, c)
    return AxesStart(pp, c, R, vps)


def check_axes_against_rotation(
    problem: CameraProblem, R: FloatArray, pp: FloatArray, c: float
) -> None:
    """With object points the start's R says where the axes are: the lines of an axis
    that run elsewhere (by more than AXIS_MISFIT_DEG) are refused in one sentence."""
    for k, segs in enumerate(problem.axis_lines):
        if len(segs) < 2:
            continue
        V = linear_vanishing_point(segs, f"axis_lines.{AXES[k]}")
        d = direction_of_vanishing_point(homogeneous_to_photo(V, pp), c)
        angle = math.degrees(math.acos(min(1.0, abs(float(d @ R[k])))))
        if angle > AXIS_MISFIT_DEG:
            raise InputError(
                f"axis_lines.{AXES[k]}: its lines meet at a vanishing point {angle:.3g} deg "
                f"from the {AXES[k]} axis of the object points; check which axis each line "
                "belongs to, or the object points"
            )


def add_axes_conditions(model: JointModel, problem: CameraProblem, datum: str) -> None:
    """The planes' sides along their axes; the datum of the axes (no object points):
    P1 of the first parallelogram at the origin and ``|P1P2| = 1`` unless its
    known_distance scales it, or without parallelograms the projection centre at 0."""
    if datum in ("axes", "axes+known_distance"):
        if not problem.items:
            model.add("datum", lambda x: x[..., 6:9])
        else:
            s = model.layout.item_start[0]
            model.add("datum", lambda x, s=s: x[..., s : s + 3])
            if datum == "axes":
                model.add("datum", lambda x, s=s: np.sum(x[..., s + 3 : s + 6] ** 2, -1) - 1.0)
    for k, item in enumerate(problem.items):
        if item.plane is not None:
            s = model.layout.item_start[k]
            i, j = item.plane
            index = [s + 3 + m for m in range(3) if m != i] + [
                s + 6 + m for m in range(3) if m != j
            ]
            model.add(f"{item.name}.plane", lambda x, index=index: x[..., index])


def align_plane_sides(model: JointModel, problem: CameraProblem, x: FloatArray) -> None:
    """The start's sides a, b of each plane parallelogram projected on their axes, so that
    the start meets the plane conditions exactly (and the right angle is seen to depend
    on them)."""
    for k, item in enumerate(problem.items):
        if item.plane is not None:
            s = model.layout.item_start[k]
            for first, axis in ((s + 3, item.plane[0]), (s + 6, item.plane[1])):
                along = x[first + axis]
                x[first : first + 3] = 0.0
                x[first + axis] = along


def _axis_vanishing_points(model: JointModel) -> Any:
    def vps(x: Arr) -> Arr:
        h = model.image(x, np.eye(3), point=False)  # (..., 3, 3): M R^T e_k
        norm = np.sqrt(np.sum(h * h, axis=-1, keepdims=True))
        return (h / norm).reshape(*h.shape[:-2], 9)

    return vps


def axis_outputs(
    model: JointModel, x: FloatArray, Q: FloatArray | None, frame: str
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The vanishing points of X, Y, Z (unit homogeneous ``M R^T e_k / |M R^T e_k|``,
    input frame), their covariances (None without an adjustment) and the endpoint
    residuals of every axis segment (image units)."""
    func = _axis_vanishing_points(model)
    V = func(x).real.reshape(3, 3)
    cov9 = None
    if Q is not None:
        J = jacobian(func, x, range(6))  # the directions' images: c, u0, v0, q alone
        cov9 = J @ Q @ J.T
    flip = np.diag([1.0, -1.0, 1.0]) if frame == "photo" else np.eye(3)
    points, covariances = {}, {}
    for k, axis in enumerate(AXES):
        points[axis] = flip @ V[k]
        covariances[axis] = (
            None if cov9 is None else flip @ cov9[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] @ flip
        )
    residuals = {axis: np.real(r) for axis, r in model.axis_residual_parts(x).items()}
    return points, covariances, residuals


def axes_datum_warning(problem: CameraProblem, datum: str) -> str:
    """What the object frame of the axes is, and what is therefore not determined."""
    signs = (
        "the signs of the axes are a convention (X, or Y without X lines, away from the "
        "camera; Z up in the image)"
        if not any(item.plane for item in problem.items)
        else f"the signs of the axes are those of {_first_plane(problem)}'s P1->P2 and P1->P4"
    )
    if not problem.items:
        return (
            f"no object points: the rotation is relative to the axes of axis_lines, {signs}; "
            "the projection centre is not determined"
        )
    if datum == "axes+known_distance":
        return (
            "no object points: the pose and the object points are in the frame of the axes "
            f"(origin parallelograms[0].P1), scaled by its known_distance; {signs}"
        )
    return (
        "no object points: the rotation is relative to the axes (origin parallelograms[0].P1,"
        f" |P1P2| = 1), {signs}; the projection centre and the object points are not "
        "determined"
    )


def _first_plane(problem: CameraProblem) -> str:
    return next(item.name for item in problem.items if item.plane is not None)
