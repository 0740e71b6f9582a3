"""What the photo tool draws over the photo from a solved camera: the vanishing points
with their standard deviations, the horizon, and the check overlay (the grid of the first
rectangle's plane and a box standing on it, projected through the camera).

Pixels throughout (u right, v down, the centre of the top-left pixel at (0, 0)). A
vanishing point is the image of a direction: for the unit homogeneous point V with
covariance C_V (3, 3) the pixel (u, v) = (V_1 / V_3, V_2 / V_3) has the covariance
J C_V J^T with J = [[1/w, 0, -u/w], [0, 1/w, -v/w]] (first-order propagation); its
``sigma_px`` is the semi-major axis of the standard ellipse, sqrt of the larger
eigenvalue. The horizon of a plane is the image of its line at infinity: the line through
the vanishing points of two of its directions, l = V_1 x V_2.

The overlay's grid lies in the plane of the first parallelogram: with a scale (a known
distance or object points) one line every metre (object unit; every 2, 5, 10, ... when
that would be more than :data:`MAX_GRID_LINES`), without one every |P1P2| / 4; it reaches
one rectangle beyond each side. With axis lines alone (no rectangle: no plane is placed)
the grid is the ground Z = 0 one unit below the camera, about the point it looks at. The
box stands on the rectangle, its corners P1..P4 the
base, as tall as |P1P2|, on the side of the plane where the camera is. Every segment is
clipped at the critical plane (:func:`photogeom.core.camera.clip_segments_to_front`: the
part behind the camera is dropped) and then to the photo's box.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera, clip_segments_to_front, photo_to_pixel
from photogeom.parallelogram import CameraResult

__all__ = [
    "GRID_DIVISIONS",
    "MAX_GRID_LINES",
    "check_overlay",
    "clip_segments",
    "horizon_segment",
    "overlay_lines",
    "project_segments",
    "vanishing_point_entry",
]

#: Without a scale the grid has this many lines per |P1P2|.
GRID_DIVISIONS = 4
#: At most this many grid lines per direction.
MAX_GRID_LINES = 48
#: With axis lines alone the ground square is at most this far away (camera heights).
GROUND_REACH = 20.0
#: The horizon is clipped to this many times the photo's box (about its centre).
HORIZON_BOX = 3.0
_AT_INFINITY = 1e-9


def _box(size: tuple[int, int], times: float = 1.0) -> tuple[float, float, float, float]:
    """(u_min, v_min, u_max, v_max) of the photo's box (pixel edges) scaled about its
    centre."""
    w, h = size
    cu, cv = (w - 1) / 2.0, (h - 1) / 2.0
    return (cu - times * w / 2, cv - times * h / 2, cu + times * w / 2, cv + times * h / 2)


def vanishing_point_entry(
    V: Any,
    cov: Any,
    size: tuple[int, int],
    axis: str | None,
    item: int | None,
    direction: int | None,
) -> dict[str, Any]:
    """One vanishing point as the page draws it.

    ``uv`` (None at infinity), ``direction`` the unit image direction from the photo's
    centre towards it (along the image lines when at infinity), ``sigma_px`` (None when
    at infinity or unknown), ``inside`` the photo.

    Examples
    --------
    >>> e = vanishing_point_entry([2000.0, 300.0, 1.0], None, (900, 600), "x", 0, 1)
    >>> e["uv"], e["inside"], [round(d, 3) for d in e["direction"]]
    ([2000.0, 300.0], False, [1.0, 0.0])
    """
    h = np.asarray(V, dtype=np.float64)
    h = h / np.linalg.norm(h)
    w_ = float(h[2])
    centre = np.array([(size[0] - 1) / 2.0, (size[1] - 1) / 2.0])
    entry: dict[str, Any] = {"axis": axis, "parallelogram": item, "line_direction": direction}
    if abs(w_) < _AT_INFINITY * max(abs(h[0]), abs(h[1]), 1.0):
        d = h[:2]
        entry.update(uv=None, sigma_px=None, inside=False)
    else:
        uv = h[:2] / w_
        d = uv - centre
        sigma = None
        if cov is not None and np.isfinite(np.asarray(cov, float)).all():
            J = np.array([[1.0, 0.0, -uv[0]], [0.0, 1.0, -uv[1]]]) / w_
            S = J @ np.asarray(cov, float) @ J.T
            sigma = float(math.sqrt(max(float(np.linalg.eigvalsh(S)[-1]), 0.0)))
        u_min, v_min, u_max, v_max = _box(size)
        inside = bool(u_min <= uv[0] <= u_max and v_min <= uv[1] <= v_max)
        entry.update(uv=[float(uv[0]), float(uv[1])], sigma_px=sigma, inside=inside)
    norm = float(np.hypot(*d))
    entry["direction"] = [float(d[0] / norm), float(d[1] / norm)] if norm > 0 else [0.0, 0.0]
    return entry


def clip_segments(
    p: FloatArray, q: FloatArray, box: tuple[float, float, float, float]
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """The parts of the segments p -> q (each (n, 2)) inside ``box`` (Liang-Barsky, all
    at once): (start, end, kept), ``kept`` False where a segment misses the box.

    Examples
    --------
    >>> import numpy as np
    >>> a, b, kept = clip_segments(np.array([[-10.0, 5.0], [20, 20]]),
    ...                            np.array([[20.0, 5.0], [30, 30]]), (0, 0, 10, 10))
    >>> a[0].tolist(), b[0].tolist(), kept.tolist()
    ([0.0, 5.0], [10.0, 5.0], [True, False])
    """
    d = q - p
    lo = np.zeros(len(p))
    hi = np.ones(len(p))
    kept = np.isfinite(p).all(axis=1) & np.isfinite(q).all(axis=1)
    for k, (a, b) in enumerate(((box[0], box[2]), (box[1], box[3]))):
        flat = np.abs(d[:, k]) < 1e-300
        kept &= ~flat | ((p[:, k] >= a) & (p[:, k] <= b))
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (a - p[:, k]) / d[:, k], (b - p[:, k]) / d[:, k]
        lo = np.where(flat, lo, np.maximum(lo, np.minimum(t1, t2)))
        hi = np.where(flat, hi, np.minimum(hi, np.maximum(t1, t2)))
    kept &= lo <= hi
    return p + lo[:, None] * d, p + hi[:, None] * d, kept


def horizon_segment(pair: list[dict[str, Any]], size: tuple[int, int]) -> list[list[float]] | None:
    """The horizon of a plane: the line through the vanishing points of two of its
    directions (two entries of :func:`vanishing_point_entry`), clipped to
    :data:`HORIZON_BOX` times the photo's box; None when it misses the box (a view
    straight down) or without two points.

    Examples
    --------
    >>> vps = [vanishing_point_entry([-500.0, 200.0, 1.0], None, (900, 600), "x", 0, 1),
    ...        vanishing_point_entry([1500.0, 220.0, 1.0], None, (900, 600), "y", 0, 2)]
    >>> [[round(v, 1) for v in p] for p in horizon_segment(vps, (900, 600))]
    [[-900.5, 196.0], [1799.5, 223.0]]
    """
    if len(pair) != 2:
        return None
    h = []
    for e in pair:
        if e["uv"] is None:
            h.append(np.array([e["direction"][0], e["direction"][1], 0.0]))
        else:
            h.append(np.array([e["uv"][0], e["uv"][1], 1.0]))
    line = np.cross(h[0], h[1])
    a, b, c = line
    if not np.isfinite(line).all() or math.hypot(a, b) < 1e-300:
        return None
    box = _box(size, HORIZON_BOX)
    # a point of the line and its direction, then clipped as a long segment
    p0 = -c * np.array([a, b]) / (a * a + b * b)
    d = np.array([-b, a]) / math.hypot(a, b)
    span = 4.0 * HORIZON_BOX * max(size) + float(np.hypot(*p0))
    a_, b_, kept = clip_segments((p0 - span * d)[None], (p0 + span * d)[None], box)
    if not kept[0]:
        return None
    ends = sorted(([float(v) for v in p[0]] for p in (a_, b_)), key=lambda p: (p[0], p[1]))
    return ends  # left to right


def _nice_step(length: float, count: int) -> float:
    """The step of 1, 2 or 5 x 10^k (>= 1 unit) giving at most ``count`` lines."""
    step = 1.0
    while length / step > count:
        for f in (2.0, 2.5, 2.0):
            step *= f
            if length / step <= count:
                break
    return step


def _plane_frame(result: CameraResult) -> tuple[FrameCamera, FloatArray, bool]:
    """The camera and the first parallelogram's corners (4, 3) in one frame: the object
    frame when the corners are placed (a scale is known), else the photo camera frame
    (R = I, X0 = 0) with the model points (|P1| = 1). And whether a scale is known."""
    cam = result.camera
    if not result.parallelograms:
        return _ground_under_camera(result)
    item = result.parallelograms[0]
    if item.object_points is not None and cam.projection_centre is not None:
        camera = FrameCamera(
            cam.focal_length,
            np.asarray(cam.projection_centre, float),
            np.asarray(cam.rotation_matrix, float),
        )
        return camera, np.asarray(item.object_points, float), True
    camera = FrameCamera(cam.focal_length, np.zeros(3), np.eye(3))
    return camera, np.asarray(item.model_points, float), False


def _ground_under_camera(result: CameraResult) -> tuple[FrameCamera, FloatArray, bool]:
    """Axis lines alone fix no plane's place: the ground (Z = 0) is drawn one unit below
    the camera, with a unit square about the point the optical axis meets it (at most
    :data:`GROUND_REACH` units away; ahead of the camera when it looks up)."""
    R = np.asarray(result.camera.rotation_matrix, float)
    camera = FrameCamera(result.camera.focal_length, np.array([0.0, 0.0, 1.0]), R)
    axis = -R[:, 2]  # the viewing direction in object space
    if axis[2] < -1e-3 and -1.0 / axis[2] <= GROUND_REACH:
        centre = camera.projection_centre + (-1.0 / axis[2]) * axis
    else:
        ahead = np.array([axis[0], axis[1], 0.0])
        norm = float(np.linalg.norm(ahead))
        ahead = ahead / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        centre = np.array([0.0, 0.0, 1.0]) + min(GROUND_REACH, 5.0) * ahead
    centre[2] = 0.0
    square = centre + np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]])
    return camera, square, False


def overlay_lines(result: CameraResult) -> tuple[FrameCamera, dict[str, FloatArray]]:
    """The check overlay as object-space segments, ``grid`` and ``box`` each (n, 2, 3),
    in the frame of the camera returned (see the module's docstring)."""
    camera, P, scaled = _plane_frame(result)
    a, b = P[1] - P[0], P[3] - P[0]
    la, lb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    ea, eb = a / la, b / lb
    step = _nice_step(3 * max(la, lb), MAX_GRID_LINES) if scaled else la / GRID_DIVISIONS
    grid = []
    for along, across, l_along, l_across in ((ea, eb, la, lb), (eb, ea, lb, la)):
        # lines parallel to `along` at every step of `across`, from one side beyond to one
        first = math.ceil(-l_across / step - 1e-9)  # 1e-9: 2.4999999999 m is 2.5 m
        t = np.arange(first, math.floor(2 * l_across / step + 1e-9) + 1)[:, None]
        start = P[0] + t * step * across - l_along * along
        grid.append(np.stack([start, start + 3 * l_along * along], axis=1))
    normal = np.cross(a, b)
    normal /= np.linalg.norm(normal)
    if normal @ (camera.projection_centre - P[0]) < 0:
        normal = -normal  # the box stands on the side the camera sees
    top = P + la * normal
    nxt = [1, 2, 3, 0]
    box = np.concatenate(
        [np.stack([P, P[nxt]], axis=1), np.stack([top, top[nxt]], axis=1), np.stack([P, top], 1)]
    )
    return camera, {"grid": np.concatenate(grid), "box": box}


def project_segments(
    camera: FrameCamera, segments: Any, pp: FloatArray, size: tuple[int, int]
) -> list[list[list[float]]]:
    """Each object segment (2, 3) cut at the critical plane (the part behind the camera
    dropped, :func:`photogeom.core.camera.clip_segments_to_front`), projected by the
    collinearity equations and clipped to the photo's box: polylines of two pixels."""
    ends = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 3)
    if not len(ends):
        return []
    A, B, front = clip_segments_to_front(camera, ends[:, 0], ends[:, 1])
    a = photo_to_pixel(camera.project(A), pp)
    b = photo_to_pixel(camera.project(B), pp)
    a, b, inside = clip_segments(a, b, _box(size))
    keep = front & inside
    return np.stack([a[keep], b[keep]], axis=1).tolist()


def check_overlay(result: CameraResult, size: tuple[int, int]) -> dict[str, Any]:
    """``{"grid": [polyline, ...], "box": [...]}`` in pixels, clipped to the photo.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> from photogeom.parallelogram import camera_problem_from_json, orient_camera
    >>> doc = {k: v for k, v in default_measurement().items() if k != "_photo"}
    >>> overlay = check_overlay(orient_camera(**camera_problem_from_json(doc)), (900, 600))
    >>> len(overlay["box"]), len(overlay["grid"]) > 10  # two top edges are above the photo
    (10, True)
    """
    camera, parts = overlay_lines(result)
    pp = np.asarray(result.camera.principal_point, float)
    with np.errstate(all="ignore"):
        return {name: project_segments(camera, segs, pp, size) for name, segs in parts.items()}
