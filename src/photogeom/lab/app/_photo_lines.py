"""The photo page's segment measurement: segments along edges, each of direction 1 or 2,
solved as the lines of one rectangle by the joint camera adjustment of
:mod:`photogeom.parallelogram` (van den Heuvel 1997: coplanar parallel lines; the first
two segments of each direction are the sides, the others refine the vanishing points).

No Dash here. :func:`solve_segments` gives the camera (focal length +- sigma, its 35 mm
equivalent, the rotation +- sigma in the rectangle's plane frame), the global test of the
right angle and the parallel lines (chi^2 on the redundancy, its p-value), the vanishing
points in pixels and every segment's residual (the largest distance of its endpoints from
its adjusted line, pixels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from photogeom.errors import InputError, PhotogeomError
from photogeom.parallelogram import orient_camera

__all__ = [
    "DIRECTIONS",
    "MAX_SEGMENTS",
    "SegmentAnalysis",
    "camera_problem",
    "check_segment_list",
    "solve_segments",
]

#: The directions a segment may be assigned to (fSpy's colours: red, green).
DIRECTIONS = (1, 2)
#: At most this many segments in one measurement.
MAX_SEGMENTS = 64
#: The diagonal of a 35 mm frame (36 mm x 24 mm), for the equivalent focal length.
FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)


def check_segment_list(value: Any) -> list[dict[str, Any]]:
    """The page's segments ``[{"direction": 1 | 2, "uv": [u1, v1, u2, v2]}, ...]``,
    checked; InputError names the first bad one.

    Examples
    --------
    >>> from photogeom.lab.app._photo_lines import check_segment_list
    >>> check_segment_list([{"direction": 2, "uv": [0, 0, 10, 5]}])
    [{'direction': 2, 'uv': [0.0, 0.0, 10.0, 5.0]}]
    >>> check_segment_list([{"direction": 3, "uv": [0, 0, 1, 1]}])
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: segment 1: direction must be 1 or 2, got 3
    """
    if not isinstance(value, list):
        raise InputError("segments: expected a list of {direction, uv}")
    if len(value) > MAX_SEGMENTS:
        raise InputError(f"segments: at most {MAX_SEGMENTS}, got {len(value)}")
    out = []
    for i, item in enumerate(value, start=1):
        if not isinstance(item, dict):
            raise InputError(f"segment {i}: expected {{direction, uv}}")
        d = item.get("direction")
        if isinstance(d, bool) or d not in DIRECTIONS:
            raise InputError(f"segment {i}: direction must be 1 or 2, got {d!r}")
        raw = item.get("uv")
        values = list(raw) if isinstance(raw, list | tuple) else []
        numbers = [
            float(x) for x in values if isinstance(x, int | float) and not isinstance(x, bool)
        ]
        if len(values) != 4 or len(numbers) != 4:
            raise InputError(f"segment {i}: uv must be four finite numbers u1 v1 u2 v2")
        if not all(math.isfinite(x) and abs(x) <= 1e6 for x in numbers):
            raise InputError(f"segment {i}: uv must be four finite numbers u1 v1 u2 v2")
        if math.hypot(numbers[2] - numbers[0], numbers[3] - numbers[1]) < 2.0:
            raise InputError(f"segment {i}: shorter than 2 px; drag it along an edge")
        out.append({"direction": int(d), "uv": numbers})
    return out


def camera_problem(
    segments: list[dict[str, Any]], principal_point: tuple[float, float], sigma: float
) -> dict[str, Any]:
    """The input JSON of the camera problem (one rectangle from lines), as
    ``examples/camera_two_rectangles.json`` has it.

    Examples
    --------
    >>> from photogeom.lab.app._photo_lines import camera_problem
    >>> doc = camera_problem([{"direction": 1, "uv": [0, 0, 9, 1]}], (5.0, 4.0), 0.5)
    >>> doc["parallelograms"][0]["lines"]["direction_1"], doc["principal_point"]
    ([[0, 0, 9, 1]], [5.0, 4.0])
    """
    lines: dict[str, list[list[float]]] = {"direction_1": [], "direction_2": []}
    for seg in segments:
        lines[f"direction_{seg['direction']}"].append(list(seg["uv"]))
    return {
        "frame": "pixel",
        "principal_point": [float(principal_point[0]), float(principal_point[1])],
        "focal_length": None,
        "sigma": float(sigma),
        "parallelograms": [{"lines": lines, "shape": "rectangle"}],
    }


@dataclass(eq=False)
class SegmentAnalysis:
    """What the segment read-out shows (``result`` None when it could not be solved).

    ``residuals`` has one value per segment in the order given (pixels, NaN when not
    solved); ``vanishing_points`` the two points in pixels ((u, v), None at infinity)
    with ``homogeneous`` their unit vectors [u, v, w].
    """

    problem: dict[str, Any]
    result: Any = None
    message: str = ""
    residuals: list[float] = field(default_factory=list)
    vanishing_points: list[tuple[float, float] | None] = field(default_factory=list)
    homogeneous: list[list[float]] = field(default_factory=list)
    rows: list[tuple[str, str, str]] = field(default_factory=list)


def _residuals(segments: list[dict[str, Any]], res: dict[str, Any]) -> list[float]:
    """Per segment (in the page's order) the largest endpoint distance: the first two
    of each direction are the sides [d1[0], d2[1], d1[1], d2[0]], the rest the lines."""
    sides = np.abs(np.asarray(res["sides"], float)).max(axis=1)
    side_of = {(1, 0): 0, (2, 1): 1, (1, 1): 2, (2, 0): 3}
    extra = {d: np.abs(np.asarray(res.get(f"direction_{d}", []), float)) for d in DIRECTIONS}
    count = {1: 0, 2: 0}
    out = []
    for seg in segments:
        d = seg["direction"]
        k = count[d]
        count[d] += 1
        out.append(float(sides[side_of[d, k]]) if k < 2 else float(extra[d][k - 2].max()))
    return out


def solve_segments(
    segments: list[dict[str, Any]],
    *,
    principal_point: tuple[float, float],
    image_size: tuple[int, int],
    sigma: float = 0.5,
    truth: Any = None,
) -> SegmentAnalysis:
    """Solve the camera from segments of two perpendicular directions of one plane.

    Parameters
    ----------
    segments : list of dict
        ``{"direction": 1 | 2, "uv": [u1, v1, u2, v2]}``, pixels; at least two of each.
    principal_point : (float, float)
        (u0, v0) pixels.
    image_size : (int, int)
        (columns, rows), for the 35 mm equivalent focal length.
    sigma : float
        Standard deviation of an endpoint coordinate, pixels.
    truth : SceneTruth, optional
        The camera that rendered the photo, shown beside the estimate.

    Returns
    -------
    SegmentAnalysis
        Never raises for bad geometry: ``message`` says what could not be computed.

    Examples
    --------
    >>> from photogeom.lab.app._photo_lines import solve_segments
    >>> from photogeom.lab.app._photo_scene import SCENE_PP, SCENE_SIZE, ground_segments
    >>> segs = [{"direction": int(k[-1]), "uv": s} for k, v in ground_segments().items()
    ...         for s in v]
    >>> an = solve_segments(segs, principal_point=SCENE_PP, image_size=SCENE_SIZE)
    >>> round(an.result.camera.focal_length, 3), an.message
    (1000.0, '')
    """
    an = SegmentAnalysis(camera_problem(segments, principal_point, sigma))
    an.residuals = [math.nan] * len(segments)
    counts = [sum(s["direction"] == d for s in segments) for d in DIRECTIONS]
    if min(counts) < 2:
        an.message = (
            f"Draw at least two segments of each direction (now {counts[0]} of direction 1, "
            f"{counts[1]} of direction 2)."
        )
    else:
        doc = an.problem
        try:
            an.result = orient_camera(
                doc["parallelograms"],
                frame="pixel",
                principal_point=doc["principal_point"],
                sigma=doc["sigma"],
            )
        except PhotogeomError as exc:
            an.message = f"No camera from these segments: {exc}"
    if an.result is not None:
        item = an.result.parallelograms[0]
        an.residuals = _residuals(segments, item.residuals)
        for h in np.asarray(item.vanishing_points, float):
            an.homogeneous.append([float(x) for x in h])
            far = abs(h[2]) < 1e-12 * max(abs(h[0]), abs(h[1]), 1.0)
            an.vanishing_points.append(None if far else (h[0] / h[2], h[1] / h[2]))
    an.rows = _rows(an, image_size, sigma, truth)
    return an


def _pm(value: float, variance: Any, digits: int = 2) -> str:
    text = f"{value:,.{digits}f}"
    if variance is not None and math.isfinite(float(variance)) and float(variance) >= 0:
        text += f" ± {math.sqrt(float(variance)):,.{digits}f}"
    return text


def _rows(
    an: SegmentAnalysis, size: tuple[int, int], sigma: float, truth: Any
) -> list[tuple[str, str, str]]:
    """(quantity, estimate, truth) rows of the read-out."""
    if an.result is None:
        return [("camera from segments", an.message or "—", "")]
    cam = an.result.camera
    cov = cam.covariance
    mm = FULL_FRAME_DIAGONAL_MM / math.hypot(*size)
    var_c = cov.get("focal_length")
    t_c = "" if truth is None else f"{truth.focal_length:,.2f} px (rendered)"
    t_mm = "" if truth is None else f"{truth.focal_length * mm:,.2f} mm"
    opk = np.asarray(cam.omega_phi_kappa_deg, float)
    opk_cov = cov.get("omega_phi_kappa_deg")
    sd = [None] * 3 if opk_cov is None else np.diag(np.asarray(opk_cov, float))
    t_opk = "" if truth is None else ", ".join(f"{v:.2f}" for v in truth.omega_phi_kappa_deg)
    test = an.result.global_test
    if test.dof == 0 or test.p_value is None:
        verdict = "no redundancy: draw a third segment of a direction to test"
    else:
        word = "accepted" if test.accepted else "rejected"
        verdict = f"chi² = {test.chi2:.3g} on {test.dof}, p = {test.p_value:.3g}: {word}"
    worst = max(an.residuals) if an.residuals else math.nan
    return [
        ("focal length c [px]", _pm(cam.focal_length, var_c), t_c),
        (
            "35 mm equivalent (diagonal) [mm]",
            _pm(cam.focal_length * mm, None if var_c is None else var_c * mm * mm),
            t_mm,
        ),
        (
            "omega, phi, kappa [deg] (plane frame: X along direction 1, Z its normal)",
            ", ".join(_pm(v, s) for v, s in zip(opk, sd, strict=True)),
            t_opk,
        ),
        ("test of the right angle and the parallels", verdict, f"alpha = {test.alpha:g}"),
        ("largest segment residual [px]", f"{worst:.3f} (sigma {sigma:g})", ""),
    ]
