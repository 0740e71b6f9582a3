"""Start values of the joint camera adjustment: the direct solution of each parallelogram
(van den Heuvel 1997, step 1 eqs. 4-5 and step 2 eqs. 21-26), the focal length from the
vanishing points (eqs. 17-19) and, for an unknown principal point, the orthocentre of three
vanishing points of mutually perpendicular directions (Caprile & Torre 1990; fSpy's
three-point mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.similarity import similarity_transform
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._camera_model import JointModel
from photogeom.parallelogram._camera_problem import CameraProblem, Condition, Item
from photogeom.parallelogram._camera_vanishing import _cross3
from photogeom.parallelogram._lines import (
    corner_points,
    fit_vanishing_point,
    focal_length_from_vanishing_points,
    oriented_like,
)
from photogeom.parallelogram._step1 import (
    distance_ratios_volumetric,
    focal_length_from_ratio,
    image_vectors,
    model_points,
)
from photogeom.parallelogram._step2 import exterior_orientation

__all__ = [
    "UNSCALED_DATUMS",
    "Start",
    "direction_segments",
    "focal_length_start",
    "homogeneous_to_photo",
    "image_corners",
    "item_vanishing_points",
    "orthocentre",
    "principal_point_candidates",
    "start_values",
]


@dataclass
class Start:
    """x0 and R0 of the adjustment; the items whose size nothing fixes; the datum used."""

    x: FloatArray
    R0: FloatArray
    free_scale: list[int]
    #: "object_points", "known_distance", "first parallelogram", "axes" or
    #: "axes+known_distance" (docs/cameras.md)
    datum: str

    @property
    def placed(self) -> bool:
        """True when the object frame has a scale: the projection centre is determined."""
        return self.datum not in UNSCALED_DATUMS


#: The datums without a scale: the projection centre and object points are not determined.
UNSCALED_DATUMS = ("first parallelogram", "axes")


def image_corners(item: Item) -> FloatArray:
    """The image corners (4, 2), measured or intersected from the sides (internal frame)."""
    if item.corners is not None:
        return item.corners
    assert item.sides is not None
    try:
        return corner_points(item.sides)
    except DegenerateConfigurationError as exc:
        raise DegenerateConfigurationError(f"{item.name}.{exc}") from None


def direction_segments(item: Item, corners: FloatArray) -> tuple[FloatArray, FloatArray]:
    """All segments of direction 1 (P1 -> P2) and 2 (P1 -> P4), oriented from P1 along the
    direction first: the sides (or corner pairs) and then the further lines."""
    if item.sides is not None:
        s = item.sides
        d1 = [_oriented(s[0], corners[0], corners[1]), _oriented(s[2], corners[3], corners[2])]
        d2 = [_oriented(s[3], corners[0], corners[3]), _oriented(s[1], corners[1], corners[2])]
    else:
        d1 = [np.r_[corners[0], corners[1]], np.r_[corners[3], corners[2]]]
        d2 = [np.r_[corners[0], corners[3]], np.r_[corners[1], corners[2]]]
    return np.vstack([np.array(d1), item.lines[0]]), np.vstack([np.array(d2), item.lines[1]])


def _oriented(seg: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """The segment with its endpoints in the order of the corners a -> b."""
    return seg if (seg[2:] - seg[:2]) @ (b - a) >= 0 else np.r_[seg[2:], seg[:2]]


def item_vanishing_points(item: Item, sigma: float) -> tuple[FloatArray, FloatArray]:
    """The two vanishing points (internal frame, unit homogeneous, oriented P1 -> P2 and
    P1 -> P4) of an item from all its segments."""
    corners = image_corners(item)
    d1, d2 = direction_segments(item, corners)
    v1 = fit_vanishing_point(d1, sigma, name=f"{item.name}.lines.direction_1").point
    v2 = fit_vanishing_point(d2, sigma, name=f"{item.name}.lines.direction_2").point
    return oriented_like(v1, d1[0]), oriented_like(v2, d2[0])


def homogeneous_to_photo(v: FloatArray, pp: FloatArray) -> FloatArray:
    """Internal (u, v, w) -> photo (x, y, w) about the principal point."""
    return np.array([v[0] - pp[0] * v[2], -(v[1] - pp[1] * v[2]), v[2]])


def focal_length_start(problem: CameraProblem, pp: FloatArray) -> float:
    """The median of the focal lengths that the items' shapes give (eqs. 17-19)."""
    found, failures = [], []
    for item in problem.items:
        for cond in item.conditions:
            try:
                if cond.kind == "angle":
                    v1, v2 = item_vanishing_points(item, problem.sigma)
                    found.append(
                        focal_length_from_vanishing_points(
                            homogeneous_to_photo(v1, pp), homogeneous_to_photo(v2, pp), cond.value
                        )
                    )
                elif cond.segments == ((0, 1), (0, 3)):
                    xy = _photo_corners(image_corners(item), pp)
                    found.append(float(focal_length_from_ratio(xy, cond.value)))
                else:
                    found += _focal_from_segment_ratio(
                        _photo_corners(image_corners(item), pp), cond
                    )
            except DegenerateConfigurationError as exc:
                failures.append(f"{item.name}: {exc}")
    if not found:  # the known object points of a parallelogram (its homography)
        found = [c for c in (_focal_from_plane(it, pp) for it in problem.items) if c]
    if found:
        return float(np.median(found))
    if failures:
        raise DegenerateConfigurationError(failures[0])
    raise InputError(
        "focal_length: required unless a parallelogram's shape fixes it (rectangle, "
        "angle_deg or width_height_ratio)"
    )


def _focal_from_segment_ratio(xy: FloatArray, cond: Condition) -> list[float]:
    """Eq. (17) for any two segments: the c whose model (eqs. 4-5) has the known ratio,
    found by a scan of c over five decades around the image size and bisection; the root
    where the ratio is most sensitive to c is returned (none: an empty list)."""
    (i, j), (k, m) = cond.segments

    def misfit(c: float) -> float:
        h = image_vectors(xy, c)
        X = model_points(distance_ratios_volumetric(h), h)
        return float(np.linalg.norm(X[j] - X[i]) / np.linalg.norm(X[m] - X[k])) - cond.value

    span = float(np.ptp(xy, axis=0).max())
    grid = span * np.logspace(-1.5, 2.5, 81)
    values = np.array([misfit(c) for c in grid])
    roots = []
    for n in np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]:
        lo, hi = float(grid[n]), float(grid[n + 1])
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if np.sign(misfit(mid)) == np.sign(values[n]) else (lo, mid)
        roots.append((abs(values[n + 1] - values[n]), math.sqrt(lo * hi)))
    return [max(roots)[1]] if roots else []


def _focal_from_plane(item: Item, pp: FloatArray) -> float | None:
    """c from the homography H of a parallelogram whose four corners are known (Zhang
    2000): the columns h1, h2 of ``diag(1/c, 1/c, 1) H`` are orthogonal and of equal length,
    two equations linear in 1/c^2, solved by least squares. None when not determined."""
    if item.object_points is None or item.known < 12:
        return None
    P = item.object_points
    e1 = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
    n = _cross3(P[1] - P[0], P[3] - P[0])
    e2 = _cross3(n / np.linalg.norm(n), e1)
    plane = np.stack([(P - P[0]) @ e1, (P - P[0]) @ e2], axis=-1)
    xy = _photo_corners(image_corners(item), pp)
    rows = []
    for (X, Y), (x, y) in zip(plane, xy, strict=True):  # DLT, x ~ H (X, Y, 1)
        rows.append([X, Y, 1, 0, 0, 0, -x * X, -x * Y, -x])
        rows.append([0, 0, 0, X, Y, 1, -y * X, -y * Y, -y])
    A = np.array(rows)
    if not np.all(np.isfinite(A)):  # a principal point near the float range overflows
        return None
    H = np.linalg.svd(A)[2][-1].reshape(3, 3)
    h1, h2 = H[:, 0], H[:, 1]
    a = np.array([h1[0] * h2[0] + h1[1] * h2[1], h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2])
    b = np.array([h1[2] * h2[2], h1[2] ** 2 - h2[2] ** 2])
    inv_c2 = -float(a @ b) / float(a @ a) if float(a @ a) > 0 else 0.0
    return 1.0 / math.sqrt(inv_c2) if inv_c2 > 0 else None


def _photo_corners(corners: FloatArray, pp: FloatArray) -> FloatArray:
    return np.stack([corners[:, 0] - pp[0], -(corners[:, 1] - pp[1])], axis=-1)


def orthocentre(A: FloatArray, B: FloatArray, C: FloatArray) -> FloatArray | None:
    """The orthocentre of a triangle of finite points, or None if degenerate."""
    M = np.array([A - B, B - C])
    rhs = np.array([C @ (A - B), A @ (B - C)])
    if abs(np.linalg.det(M)) < 1e-9 * float(np.sum(M * M)):
        return None
    return np.asarray(np.linalg.solve(M, rhs), dtype=np.float64)


def principal_point_candidates(problem: CameraProblem) -> list[tuple[FloatArray, float]]:
    """(principal point, c) from every triangle of vanishing points made of a right-angled
    item's two and one of another item: the orthocentre, ``c^2 = -(A - H) . (B - H)``.

    Examples
    --------
    >>> import json
    >>> from photogeom.parallelogram._camera_problem import parse_camera_problem
    >>> from photogeom.parallelogram._camera_start import principal_point_candidates
    >>> with open("examples/camera_two_rectangles.json") as f:
    ...     data = json.load(f)
    >>> problem = parse_camera_problem(data["parallelograms"], principal_point="estimate")
    >>> [(pp.round(6).tolist(), round(c, 6)) for pp, c in principal_point_candidates(problem)]
    [([960.0, 540.0], 1500.0)]
    """
    vps = [item_vanishing_points(it, problem.sigma) for it in problem.items]
    out: list[tuple[FloatArray, float]] = []
    for k, item in enumerate(problem.items):
        if not any(
            c.kind == "angle" and abs(c.value - math.pi / 2) < 1e-12 for c in item.conditions
        ):
            continue
        A, B = vps[k]
        for j, pair in enumerate(vps):
            for C in pair if j != k else ():
                if min(abs(A[2]), abs(B[2]), abs(C[2])) < 1e-12:
                    continue
                a, b, c = A[:2] / A[2], B[:2] / B[2], C[:2] / C[2]
                span = float(np.linalg.norm(a - b))
                if min(np.linalg.norm(c - a), np.linalg.norm(c - b)) < 1e-3 * span:
                    continue  # the same direction as one of the rectangle's
                H = orthocentre(a, b, c)
                c2 = None if H is None else -float((a - H) @ (b - H))
                if H is None or c2 is None or c2 <= 0:
                    continue
                if not any(np.linalg.norm(H - h) < 0.05 * math.sqrt(c2) for h, _ in out):
                    out.append((H, math.sqrt(c2)))  # the same within 5 % of c: one start
    return out


def _lines_start(model: JointModel, x: FloatArray) -> None:
    """The offsets s of the further segments: where each segment's image line crosses the
    image of the side it is measured from (``h(P1) + s h(b)`` is linear in s)."""
    for k, item in enumerate(model.items):
        P1, a, b = model.sides_of(x, k)
        h1 = model.image(x, P1[None, :])[0]
        for j, across in enumerate((b, a)):
            segs = item.lines[j]
            if not len(segs):
                continue
            hd = model.image(x, across[None, :], point=False)[0]
            p = np.concatenate([segs[:, :2], np.ones((len(segs), 1))], -1)
            q = np.concatenate([segs[:, 2:], np.ones((len(segs), 1))], -1)
            lines = _cross3(p, q)
            s0 = model.layout.line_start[k][j]
            x[s0 : s0 + len(segs)] = -(lines @ h1) / (lines @ hd)


def start_values(
    problem: CameraProblem,
    model: JointModel,
    pp: FloatArray,
    c: float,
    axes_rotation: FloatArray | None = None,
) -> Start:
    """x0 from the direct solution of each item, placed by the first item whose object
    points fix the datum (else the object frame is that of the axes, ``axes_rotation``,
    with its origin at the first item's P1, or the first item's plane frame)."""
    models = []
    for item in problem.items:
        h = image_vectors(_photo_corners(image_corners(item), pp), c)
        try:
            models.append(model_points(distance_ratios_volumetric(h), h))
        except DegenerateConfigurationError as exc:
            raise DegenerateConfigurationError(f"{item.name}: {exc}") from None
    R, X0, scale, anchor = _anchor(problem, models, axes_rotation)
    x = np.zeros(model.layout.size)
    x[0], x[1:3], x[6:9] = c, pp, X0
    free = []
    datum_item = anchor if anchor >= 0 else 0  # without object points: the first item
    for k, item in enumerate(problem.items):
        s = scale if k == datum_item else _scale_from_known(item, models[k], R, X0)
        s = _scale_from_distance(item, models[k]) if s is None else s
        if s is None:
            s = scale
            free.append(k)
        X = X0 + s * models[k] @ R.T
        first = model.layout.item_start[k]
        x[first : first + 9] = np.r_[X[0], X[1] - X[0], X[3] - X[0]]
    model.R0 = R
    _lines_start(model, x)
    datum = "object_points" if anchor >= 0 else "first parallelogram"
    if anchor < 0 and axes_rotation is not None:
        datum = "axes"
    if anchor < 0 and problem.items and problem.items[0].known_distance is not None:
        datum = "known_distance" if axes_rotation is None else "axes+known_distance"
    return Start(x, R, free, datum)


def _scale_from_distance(item: Item, m: FloatArray) -> float | None:
    """The scale of the model m (camera frame) that its known distance gives, or None."""
    if item.known_distance is None:
        return None
    i, j, d = item.known_distance
    return d / float(np.linalg.norm(m[j] - m[i]))


def _anchor(
    problem: CameraProblem, models: list[FloatArray], axes_rotation: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, float, int]:
    """R, X0, scale and the index of the item that fixes the datum (-1: none given)."""
    failure = None
    for k, item in enumerate(problem.items):
        if item.known >= 7:
            assert item.object_points is not None
            if item.known == 12:  # all corners known: the similarity directly (eq. 21)
                try:
                    fit = similarity_transform(models[k], item.object_points)
                except DegenerateConfigurationError:
                    pass
                else:
                    return fit.rotation_matrix, fit.translation, float(fit.scale), k
            try:
                eo = exterior_orientation(models[k], item.object_points)
            except DegenerateConfigurationError as exc:
                failure = f"{item.name}.object_points: {exc}"
                continue
            return eo.rotation_matrix, eo.projection_centre, float(eo.scale), k
    if any(item.known for item in problem.items):
        raise InputError(
            failure
            or "object_points: at least one parallelogram needs object points that fix the "
            "datum (7 or more coordinates), or give none"
        )
    if not models:  # axis lines alone: the projection centre at the origin
        assert axes_rotation is not None
        return axes_rotation, np.zeros(3), 1.0, -1
    m = models[0]
    e1 = (m[1] - m[0]) / np.linalg.norm(m[1] - m[0])
    e3 = _cross3(m[1] - m[0], m[3] - m[0])
    e3 /= np.linalg.norm(e3)
    R = np.stack([e1, _cross3(e3, e1), e3])  # rows: the plane frame's axes
    R = R if axes_rotation is None else axes_rotation
    scale = _scale_from_distance(problem.items[0], m) or 1.0 / float(np.linalg.norm(m[1] - m[0]))
    return R, -scale * (R @ m[0]), scale, -1


def _scale_from_known(item: Item, m: FloatArray, R: FloatArray, X0: FloatArray) -> float | None:
    """The scale s of ``X = X0 + s R m`` fitted to the known coordinates (None if none)."""
    if not item.known:
        return None
    assert item.object_points is not None
    Rm = m @ R.T
    known = np.isfinite(item.object_points)
    num = float(np.sum(Rm[known] * (item.object_points - X0)[known]))
    den = float(np.sum(Rm[known] ** 2))
    return num / den if den > 0 and num > 0 else None
