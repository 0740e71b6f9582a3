"""The model of sheet "restitution": the original cameras, the restitution cameras with
errors (and the exercise's hidden ones), the von Gruber points, imaging, intersection and
the least-squares relative orientation (see :mod:`photogeom.lab.sheets.restitution`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.core.intersection import (
    Intersection,
    intersect_cameras,
    simplified_unsuitability,
)
from photogeom.core.relative import (
    PAIRS,
    RelativeOrientation,
    relative_orientation,
    y_parallaxes,
)
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.core.validation import as_array, as_positive, check_choice
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.scenes import Scene, get_scene
from photogeom.lab.sheets.base import ParamValue
from photogeom.lab.sheets.cameras import SHEET as CAMERAS_SHEET
from photogeom.lab.sheets.cameras import camera_from_params

__all__ = [
    "CAMERA_PARAMETERS",
    "DEFAULT_ERRORS",
    "ELEMENTS",
    "MAX_PARALLAX_POINTS",
    "MIN_INTERSECTION_ANGLE_DEG",
    "RestitutionState",
    "frames",
    "gruber_points",
    "hidden_errors",
    "original_cameras",
    "restitution_cameras",
    "restitution_state",
]

#: The nine parameters of each camera that carry an error: (name, label, unit, increment).
ELEMENTS = (
    ("X0", "X0", "m", 1.0),
    ("Y0", "Y0", "m", 1.0),
    ("Z0", "Z0", "m", 1.0),
    ("omega", "omega", "deg", 0.05),
    ("phi", "phi", "deg", 0.05),
    ("kappa", "kappa", "deg", 0.05),
    ("c", "principal distance c", "mm", 0.1),
    ("xh", "principal point x_h", "mm", 0.05),
    ("yh", "principal point y_h", "mm", 0.05),
)
#: Rays meeting at less than this angle are flagged as near-parallel (critical).
MIN_INTERSECTION_ANGLE_DEG = 0.5
#: At most this many characteristic points carry a parallax vector (and enter "solve").
MAX_PARALLAX_POINTS = 160
#: The hidden errors of the exercise: base components up to 3 % of the base, angles up to
#: 1.5 degrees.
HIDDEN_BASE_SHARE = 0.03
HIDDEN_ANGLE_DEG = 1.5
#: The errors set when the sheet opens, so that the first picture shows its point: an omega
#: error of camera 2 deforms the model and gives y-parallaxes at every von Gruber point.
DEFAULT_ERRORS = {"err2_omega": 0.2}


# --- cameras ---------------------------------------------------------------------------
#: The original cameras' parameters, those of the cameras sheet.
CAMERA_PARAMETERS = tuple(
    p for p in CAMERAS_SHEET.parameters if p.group in ("camera 1", "camera 2")
)


def original_cameras(params: Mapping[str, ParamValue]) -> tuple[FrameCamera, FrameCamera]:
    """The two original cameras of the cameras sheet (photo coordinates in mm, metres).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.restitution import original_cameras
    >>> cameras = original_cameras(get_sheet("restitution").resolve())
    >>> [cam.projection_centre.tolist() for cam in cameras]
    [[-270.0, 0.0, 970.0], [270.0, 0.0, 970.0]]
    """
    return camera_from_params(params, 1), camera_from_params(params, 2)


def frames(params: Mapping[str, ParamValue]) -> tuple[float, float]:
    """The two cameras' frame sizes (mm)."""
    return float(params["cam1_frame"]), float(params["cam2_frame"])


def hidden_errors(rng_seed: int, pair: str, base_length: float) -> dict[str, float]:
    """The exercise's hidden errors: parameter name (``err2_Y0`` ...) -> value, in the
    parameters' units (m, deg), for the five elements of the pair.

    Examples
    --------
    >>> from photogeom.lab.sheets.restitution import hidden_errors
    >>> errors = hidden_errors(7, "dependent", 540.0)  # rng seed 7, base 540 m
    >>> {name: round(value, 3) for name, value in errors.items()}  # doctest: +NORMALIZE_WHITESPACE
    {'err2_Y0': -11.949, 'err2_Z0': 15.034, 'err2_omega': 1.264,
     'err2_phi': -0.686, 'err2_kappa': -0.765}
    """
    check_choice(pair, "pair", PAIRS)
    as_positive(base_length, "base_length")
    rng = np.random.default_rng(int(rng_seed))
    names = {
        "dependent": ("err2_Y0", "err2_Z0", "err2_omega", "err2_phi", "err2_kappa"),
        "independent": ("err1_phi", "err1_kappa", "err2_omega", "err2_phi", "err2_kappa"),
    }[pair]
    sizes = rng.uniform(0.3, 1.0, 5) * rng.choice([-1.0, 1.0], 5)
    out = {}
    for name, s in zip(names, sizes, strict=True):
        unit_m = name.endswith(("Y0", "Z0"))
        out[name] = float(s * (HIDDEN_BASE_SHARE * base_length if unit_m else HIDDEN_ANGLE_DEG))
    return out


def restitution_cameras(
    originals: tuple[FrameCamera, FrameCamera], errors: Mapping[str, float]
) -> tuple[FrameCamera, FrameCamera]:
    """The originals with the errors ``err{i}_{element}`` added (m, deg, mm).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.restitution import original_cameras, restitution_cameras
    >>> originals = original_cameras(get_sheet("restitution").resolve())
    >>> first, second = restitution_cameras(originals, {"err2_Z0": 5.0})
    >>> float(second.projection_centre[2] - originals[1].projection_centre[2])
    5.0
    """
    out = []
    for i, cam in zip((1, 2), originals, strict=True):
        e = {name: errors.get(f"err{i}_{name}", 0.0) for name, *_ in ELEMENTS}
        values = as_array(list(e.values()), f"errors of camera {i}", (len(ELEMENTS),))
        e = dict(zip(e, (float(v) for v in values), strict=True))
        opk = opk_from_matrix(cam.rotation_matrix) + np.radians([e["omega"], e["phi"], e["kappa"]])
        c = float(cam.principal_distance) + e["c"]
        if c <= 0:
            raise DegenerateConfigurationError(
                f"restitution camera {i}: the principal distance with its error is {c:g} mm; "
                "it must stay positive"
            )
        out.append(
            FrameCamera(
                c,
                cam.projection_centre + np.array([e["X0"], e["Y0"], e["Z0"]]),
                matrix_from_opk(opk),
                cam.principal_point + np.array([e["xh"], e["yh"]]),
            )
        )
    return out[0], out[1]


def gruber_points(cam1: FrameCamera, cam2: FrameCamera, height: float) -> FloatArray:
    """The six standard (von Gruber) points, shape (6, 3), on the plane Z = height.

    Points 1 and 2 lie under the projection centres (where the camera axes would meet the
    plane for vertical photographs); points 3 and 4 lie one base length to the left of the
    base (seen from camera 1 towards camera 2: +Y for a base along +X) beside 1 and 2,
    points 5 and 6 one base length to the right, in the usual layout::

        3   4
        1   2
        5   6

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.restitution import gruber_points, original_cameras
    >>> gruber_points(*original_cameras(get_sheet("restitution").resolve()), 0.0)
    array([[-270.,    0.,    0.],
           [ 270.,    0.,    0.],
           [-270.,  540.,    0.],
           [ 270.,  540.,    0.],
           [-270., -540.,    0.],
           [ 270., -540.,    0.]])
    """
    height = float(as_array(height, "height"))
    X1, X2 = cam1.projection_centre, cam2.projection_centre
    b = X2[:2] - X1[:2]
    nb = float(np.hypot(*b))
    if nb == 0.0:
        raise DegenerateConfigurationError("the two cameras stand above each other: no base")
    across = np.array([-b[1], b[0]])  # length nb, perpendicular to the base
    P = np.array(
        [X1[:2], X2[:2], X1[:2] + across, X2[:2] + across, X1[:2] - across, X2[:2] - across]
    )
    return np.column_stack([P, np.full(6, height)])


# --- the computation -------------------------------------------------------------------
@dataclass(frozen=True)
class RestitutionState:
    """Everything the sheet draws, computed from the parameters.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.restitution import restitution_state
    >>> st = restitution_state(get_sheet("restitution").resolve())  # omega error 0.2 deg, camera 2
    >>> st.gruber_result.y_parallax.round(3)  # V2 - V1 (m, eq. 3) at the von Gruber points
    array([3.142, 3.142, 4.273, 4.281, 4.273, 4.264])
    """

    scene: Scene
    originals: tuple[FrameCamera, FrameCamera]
    restitution: tuple[FrameCamera, FrameCamera]  # after "solve", the solved cameras
    hidden: dict[str, float]
    errors: dict[str, float]  # the total errors applied (hidden + the student's)
    lines: list[tuple[FloatArray, Intersection, NDArray[np.bool_]]]  # per layer
    points: FloatArray  # (K, 3) characteristic points, original
    points_result: Intersection
    points_seen: NDArray[np.bool_]  # (K,) imaged by both cameras
    gruber: FloatArray  # (6, 3)
    gruber_result: Intersection
    gruber_seen: NDArray[np.bool_]  # (6,) inside both original images
    gruber_image_py: FloatArray  # (6,) image y-parallax, mm (NaN where not seen)
    unsuitable: str
    solution: RelativeOrientation | None
    solve_error: str


def _image(
    cam1: FrameCamera, cam2: FrameCamera, X: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Photo coordinates (N, 2) in both originals, and (N,) where both cameras image the
    point (in front of both; as on the cameras sheet, nothing is cut at the frame)."""
    xy1 = cam1.project(X)
    xy2 = cam2.project(X)
    with np.errstate(invalid="ignore"):
        seen = (cam1.depth(X) > 0) & (cam2.depth(X) > 0) & ~np.isnan(X).any(axis=1)
    return xy1, xy2, seen


def _intersect(
    rest: tuple[FrameCamera, FrameCamera], xy1: FloatArray, xy2: FloatArray, method: str
) -> Intersection:
    tol = math.sin(math.radians(MIN_INTERSECTION_ANGLE_DEG))
    return intersect_cameras(
        rest[0],
        np.nan_to_num(xy1),
        rest[1],
        np.nan_to_num(xy2),
        method=method,
        parallel_tolerance=tol,
    )


def _take(result: Intersection, part: slice) -> Intersection:
    """The rows ``part`` of an intersection of shape (N,)."""
    return Intersection(
        points=result.points[part],
        parallax=result.parallax[part],
        distance=result.distance[part],
        y_parallax=result.y_parallax[part],
        scale=result.scale[part],
        status=result.status[part],
        method=result.method,
    )


@lru_cache(maxsize=8)
def _imaged(
    scene_name: str, camera_values: tuple[float, ...]
) -> tuple[tuple[FloatArray, ...], FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """The image points of the original cameras, computed once per scene and cameras
    (they do not change while only the restitution errors move): every layer's vertices,
    the characteristic points and the von Gruber points, in one imaging."""
    scene = get_scene(scene_name)
    names = [p.name for p in CAMERA_PARAMETERS if p.numeric]
    originals = original_cameras(dict(zip(names, camera_values, strict=True)))
    gruber = gruber_points(*originals, float(scene.centre[2]))
    points = scene.points
    if len(points) > MAX_PARALLAX_POINTS:
        points = points[:: math.ceil(len(points) / MAX_PARALLAX_POINTS)]
    parts = [np.asarray(layer.lines) for layer in scene.layers] + [points, gruber]
    bounds = np.cumsum([0] + [len(a) for a in parts])
    xy1, xy2, seen = _image(*originals, np.concatenate(parts))
    for a in (xy1, xy2, seen, gruber, bounds):
        a.flags.writeable = False
    return tuple(parts), bounds, xy1, xy2, seen


def _gruber_image_parallaxes(
    params: Mapping[str, ParamValue],
    rest: tuple[FrameCamera, FrameCamera],
    xy1: FloatArray,
    xy2: FloatArray,
    seen: NDArray[np.bool_],
) -> tuple[NDArray[np.bool_], FloatArray]:
    """Which von Gruber points are imaged, and their image y-parallaxes (mm; NaN where
    not imaged): the distance of each point of image 2 from its epipolar line."""
    try:
        g_py = y_parallaxes(rest[0], xy1, rest[1], xy2)
    except DegenerateConfigurationError:
        g_py = np.full(6, np.nan)
    # a von Gruber point is an image point: in front of both original cameras and inside
    # both image frames (under a horizontal camera it lies on the critical plane)
    half = np.array(frames(params)) / 2
    with np.errstate(invalid="ignore"):
        inside = (np.abs(xy1) <= half[0]).all(axis=1) & (np.abs(xy2) <= half[1]).all(axis=1)
    g_seen = seen & inside
    return g_seen, np.where(g_seen, g_py, np.nan)


def restitution_state(params: Mapping[str, ParamValue]) -> RestitutionState:
    """Image, restitute and (optionally) solve, for resolved sheet parameters.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.restitution import restitution_state
    >>> st = restitution_state(get_sheet("restitution").resolve({"err2_omega": 0.0}))
    >>> float(abs(st.gruber_result.y_parallax).max()) < 1e-9  # no error: no y-parallax
    True
    """
    scene = get_scene(str(params["scene"]))
    method = str(params["method"])
    originals = original_cameras(params)
    base = originals[1].projection_centre - originals[0].projection_centre
    student = {k: float(v) for k, v in params.items() if k.startswith("err")}
    hidden: dict[str, float] = {}
    if str(params["mode"]) == "exercise":
        hidden = hidden_errors(
            int(params["exercise_seed"]), str(params["pair"]), float(np.linalg.norm(base))
        )
    errors = {k: student.get(k, 0.0) + hidden.get(k, 0.0) for k in student}
    rest = restitution_cameras(originals, errors)
    key = tuple(float(params[p.name]) for p in CAMERA_PARAMETERS if p.numeric)
    parts, bounds, xy1, xy2, seen = _imaged(scene.name, key)
    points, gruber = parts[-2], parts[-1]
    p_sl = slice(bounds[-3], bounds[-2])
    g_sl = slice(bounds[-2], bounds[-1])
    solution: RelativeOrientation | None = None
    solve_error = ""
    if bool(params["solve"]):
        use = seen[p_sl]
        obs1 = np.concatenate([xy1[g_sl], xy1[p_sl][use]])
        obs2 = np.concatenate([xy2[g_sl], xy2[p_sl][use]])
        try:
            solution = relative_orientation(rest[0], obs1, rest[1], obs2, pair=str(params["pair"]))
            rest = (solution.camera1, solution.camera2)
        except DegenerateConfigurationError as exc:
            solve_error = str(exc)
    result = _intersect(rest, xy1, xy2, method)
    lines = [
        (parts[i], _take(result, slice(bounds[i], bounds[i + 1])), seen[bounds[i] : bounds[i + 1]])
        for i in range(len(scene.layers))
    ]
    unsuitable = ""
    if method == "simplified":
        unsuitable = simplified_unsuitability(
            rest[0].projection_centre,
            -rest[0].rotation_matrix[:, 2],
            rest[1].projection_centre,
            -rest[1].rotation_matrix[:, 2],
        )
    g_seen, g_py = _gruber_image_parallaxes(params, rest, xy1[g_sl], xy2[g_sl], seen[g_sl])
    return RestitutionState(
        scene=scene,
        originals=originals,
        restitution=rest,
        hidden=hidden,
        errors=errors,
        lines=lines,
        points=points,
        points_result=_take(result, p_sl),
        points_seen=seen[p_sl],
        gruber=gruber,
        gruber_result=_take(result, g_sl),
        gruber_seen=g_seen,
        gruber_image_py=g_py,
        unsuitable=unsuitable,
        solution=solution,
        solve_error=solve_error,
    )
