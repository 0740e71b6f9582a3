"""Sheet "restitution": stereo restitution with orientation errors, y-parallaxes, and the
relative orientation as an exercise (seed 001, section "Restitution", eqs. (2)-(4)).

parameters -> scene (3-D polylines) -> original cameras (image points by the collinearity
equations) -> restitution cameras (original + errors) -> back-projection, eq. (2) ->
intersection, eq. (3) simplified or eq. (4) strict -> Drawing.

Every vertex of the scene's lines and every characteristic point is imaged by the two
original cameras; the image coordinates are then projected back with the restitution
cameras, whose nine parameters each (X0, Y0, Z0, omega, phi, kappa, c, x_h, y_h) carry an
error, and the rays are intersected. The overview shows the original object and cameras
(grey) beside the restituted object and cameras (red), and the parallaxes (the common
perpendiculars, or the V differences of the simplified method) exaggerated by a factor.

Exercise: hidden random errors of the five elements of relative orientation (dependent pair:
by, bz, omega_2, phi_2, kappa_2; independent pair: phi_1, kappa_1, omega_2, phi_2, kappa_2)
are added to the restitution cameras; the student removes the y-parallaxes at the six von
Gruber points by moving the error parameters with the keys, as on an analogue plotter.
"solve" does it by least squares (:func:`photogeom.core.relative.relative_orientation`),
"reveal" shows the hidden errors.
"""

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
    BEHIND_1,
    BEHIND_2,
    PARALLEL,
    Intersection,
    intersect_cameras,
    simplified_unsuitability,
)
from photogeom.core.relative import (
    PAIRS,
    PARAMETER_NAMES,
    RelativeOrientation,
    relative_orientation,
    y_parallaxes,
)
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.core.validation import as_array, as_positive, check_choice
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import Drawing, Panel, Style, Table
from photogeom.lab.scenes import Scene, get_scene
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.cameras import SHEET as CAMERAS_SHEET
from photogeom.lab.sheets.cameras import camera_from_params
from photogeom.lab.sheets.viewing import LayerSpec, overview_panel, view_parameters

__all__ = [
    "ELEMENTS",
    "SHEET",
    "RestitutionState",
    "draw",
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


def _error_parameters() -> tuple[Parameter, ...]:
    out: list[Parameter] = []
    for i in (1, 2):
        g = f"restitution camera {i}"
        for name, label, unit, inc in ELEMENTS:
            limit = {"m": 1e4, "deg": 180.0, "mm": 100.0}[unit]
            out.append(
                Parameter(f"err{i}_{name}", f"camera {i}: error of {label}",
                          DEFAULT_ERRORS.get(f"err{i}_{name}", 0.0), unit,
                          -limit, limit, inc, group=g, wrap=unit == "deg",
                          help="Added to the original value in the restitution.")
            )  # fmt: skip
    return tuple(out)


def original_cameras(params: Mapping[str, ParamValue]) -> tuple[FrameCamera, FrameCamera]:
    """The two original cameras of the cameras sheet (photo coordinates in mm, metres)."""
    return camera_from_params(params, 1), camera_from_params(params, 2)


def _frames(params: Mapping[str, ParamValue]) -> tuple[float, float]:
    return float(params["cam1_frame"]), float(params["cam2_frame"])


def hidden_errors(seed: int, pair: str, base_length: float) -> dict[str, float]:
    """The exercise's hidden errors: parameter name (``err2_Y0`` ...) -> value, in the
    parameters' units (m, deg), for the five elements of the pair."""
    check_choice(pair, "pair", PAIRS)
    as_positive(base_length, "base_length")
    rng = np.random.default_rng(int(seed))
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
    """The originals with the errors ``err{i}_{element}`` added (m, deg, mm)."""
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
    """
    height = float(as_array(height, "height"))
    X1, X2 = cam1.projection_centre, cam2.projection_centre
    b = X2[:2] - X1[:2]
    nb = float(np.hypot(*b))
    if nb == 0.0:
        raise DegenerateConfigurationError("the two cameras stand above each other: no base")
    across = np.array([-b[1], b[0]])  # length nb, perpendicular to the base
    P = np.array([X1[:2], X2[:2], X1[:2] + across, X2[:2] + across, X1[:2] - across,
                  X2[:2] - across])  # fmt: skip
    return np.column_stack([P, np.full(6, height)])


# --- the computation -------------------------------------------------------------------
@dataclass(frozen=True)
class RestitutionState:
    """Everything the sheet draws, computed from the parameters."""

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


def restitution_state(params: Mapping[str, ParamValue]) -> RestitutionState:
    """Image, restitute and (optionally) solve, for resolved sheet parameters."""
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
    try:  # image y-parallax (mm): distance of each point of image 2 from its epipolar line
        g_py = y_parallaxes(rest[0], xy1[g_sl], rest[1], xy2[g_sl])
    except DegenerateConfigurationError:
        g_py = np.full(6, np.nan)
    # a von Gruber point is an image point: in front of both original cameras and inside
    # both image frames (under a horizontal camera it lies on the critical plane)
    half = np.array(_frames(params)) / 2
    with np.errstate(invalid="ignore"):
        inside = (np.abs(xy1[g_sl]) <= half[0]).all(axis=1) & (np.abs(xy2[g_sl]) <= half[1]).all(
            axis=1
        )
    g_seen = seen[g_sl] & inside
    g_py = np.where(g_seen, g_py, np.nan)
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


# --- drawing ---------------------------------------------------------------------------
ORIGINAL = "#9a9a9a"
RESTITUTED = "#c0392b"
PARALLAX = "#8e44ad"
FLAGGED = "#e67e22"


def _camera_lines(cam: FrameCamera, frame: float, length: float) -> FloatArray:
    """A camera as a pyramid: projection centre to the four corners of its image frame
    (side ``frame`` mm), the frame placed ``length`` metres before the centre."""
    h = frame / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
    P = cam.photo_to_object(corners, length / float(cam.principal_distance))
    X0 = cam.projection_centre
    gap = np.full(3, np.nan)
    parts = [P[0], P[1], P[2], P[3], P[4], gap]
    for k in range(4):
        parts += [X0, P[k], gap]
    return np.array(parts[:-1])


def _restituted_lines(
    result: Intersection, seen: NDArray[np.bool_]
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Restituted vertices, broken (NaN) wherever a vertex was not imaged or is flagged."""
    good = seen & result.ok
    return np.where(good[:, None], result.points, np.nan), seen & ~result.ok


def _parallax_segments(result: Intersection, good: NDArray[np.bool_], k: float) -> FloatArray:
    P = result.points[good]
    half = 0.5 * k * result.parallax[good]
    gap = np.full_like(P, np.nan)
    return np.stack([P - half, P + half, gap], axis=1).reshape(-1, 3)


def _view_frame(scene: Scene, cams: tuple[FrameCamera, FrameCamera]) -> tuple[FloatArray, float]:
    """Centre and size for the view camera: the object and the original cameras, framed
    tightly. The centre sits 33 % of the way up from the object's base to the cameras
    (the object's near edge reaches further down the picture than the cameras reach up,
    when the view looks down), and the size is 1.45 times the largest extent."""
    lo, hi = scene.bounds()
    X = np.array([cams[0].projection_centre, cams[1].projection_centre])
    lo, hi = np.minimum(lo, X.min(axis=0)), np.maximum(hi, X.max(axis=0))
    centre = 0.5 * (lo + hi)
    centre[2] = lo[2] + 0.33 * (hi[2] - lo[2])
    return centre, 1.45 * float(max(np.max(hi - lo), scene.size))


def _fmt(x: float, digits: int = 3) -> str:
    """Signed, fixed digits; "—" for NaN; no sign where the value rounds to zero."""
    if not math.isfinite(x):
        return "—"
    text = f"{x:+.{digits}f}"
    return text[1:] if float(text) == 0.0 else text


def _flag_text(status: int) -> str:
    if status & PARALLEL:
        return "near-parallel rays"
    if status & (BEHIND_1 | BEHIND_2):
        return "behind a camera"
    return ""


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The overview (original and restituted object, both camera pairs, parallaxes), the
    y-parallaxes at the von Gruber points, and the exercise read-out."""
    st = restitution_state(params)
    scene = st.scene
    k = float(params["exaggeration"])
    length = 0.12 * scene.size
    layers: list[LayerSpec] = []
    for lines, _, _ in st.lines:
        layers.append((lines, Style(color=ORIGINAL, width=0.8), "original object"))
    flagged: list[FloatArray] = []
    for lines, result, seen in st.lines:
        rl, bad = _restituted_lines(result, seen)
        layers.append((rl, Style(color=RESTITUTED, width=1.0), "restituted object"))
        flagged.append(lines[bad])
    pres = st.points_result
    good = st.points_seen & pres.ok
    if k > 0:
        layers.append((_parallax_segments(pres, good, k), Style(color=PARALLAX, width=1.2),
                       f"parallaxes x {k:g}"))  # fmt: skip
    bad_pts = st.points[st.points_seen & ~pres.ok]
    flagged.append(bad_pts)
    flag_pts = np.concatenate(flagged) if flagged else np.empty((0, 3))
    if len(flag_pts):
        layers.append((flag_pts, Style(color=FLAGGED, marker="x", width=0.0, size=7),
                       "flagged: near-parallel or behind a camera"))  # fmt: skip
    for cams, color, name in ((st.originals, ORIGINAL, "original cameras"),
                              (st.restitution, RESTITUTED, "restitution cameras")):  # fmt: skip
        parts = [_camera_lines(c, f, length) for c, f in zip(cams, _frames(params), strict=True)]
        base = np.array([cams[0].projection_centre, cams[1].projection_centre])
        gap = np.full((1, 3), np.nan)
        layers.append((np.concatenate([parts[0], gap, parts[1], gap, base]),
                       Style(color=color, width=1.5), name))  # fmt: skip
    gr = st.gruber_result
    layers.append((gr.points, Style(color=PARALLAX, marker="circle", width=0.0, size=7),
                   "von Gruber points"))  # fmt: skip
    centre, size = _view_frame(scene, st.originals)
    title = ("Original and restituted object and cameras (anaglyph)" if bool(params["anaglyph"])
             else "Original (grey) and restituted (red) object and cameras")  # fmt: skip
    overview = overview_panel(params, layers, centre=centre, size=size, title=title)

    # the von Gruber table
    # Model y-parallax (V component, m), for the strict method also the signed length of
    # the common perpendicular (m), and the image y-parallax (µm; photo units are mm).
    method = str(params["method"])
    strict = method == "strict"
    rows = []
    for i in range(6):
        flag = _flag_text(int(gr.status[i])) if st.gruber_seen[i] else "not imaged"
        row = [str(i + 1), flag or _fmt(float(gr.y_parallax[i]))]
        if strict:
            row.append("—" if flag else _fmt(float(gr.distance[i])))
        row.append(_fmt(1000.0 * float(st.gruber_image_py[i]), 1))
        rows.append(tuple(row))
    columns = ("pt", "p_y [m]", "perp. [m]", "image p_y [µm]") if strict else (
        "pt", "V2 - V1 [m]", "image p_y [µm]")  # fmt: skip
    gruber_table = Table(columns, tuple(rows), "y-parallaxes at the six von Gruber points")
    gruber_panel = Panel(key="gruber", title="von Gruber points", kind="readout",
                         items=(gruber_table,), frame=False)  # fmt: skip

    # status and exercise read-out
    n_flag = int(np.sum([np.sum(seen & ~r.ok) for _, r, seen in st.lines]))
    n_par = int(np.sum([np.sum(seen & (r.status & PARALLEL > 0)) for _, r, seen in st.lines]))
    rms = float(np.sqrt(np.mean(pres.y_parallax[good] ** 2))) if good.any() else math.nan
    status_rows: list[tuple[str, str]] = [
        ("intersection", "simplified, eq. (3)" if method == "simplified" else "strict, eq. (4)"),
        ("suitability", "does not suit: see below" if st.unsuitable else "suits this pair"),
        ("flagged vertices", f"{n_flag} ({n_par} near-parallel, {n_flag - n_par} behind)"),
        ("rms p_y, points", f"{rms:.3f} m" if math.isfinite(rms) else "—"),
    ]
    status_rows += _exercise_rows(params, st)
    readout = Panel(key="readout", title="Restitution", kind="readout",
                    items=(Table(("", "value"), tuple(status_rows), "Restitution"),),
                    frame=False)  # fmt: skip
    return Drawing(
        title="Restitution with orientation errors",
        panels=(overview, gruber_panel, readout),
        caption=_caption(params, st),
    )


def _exercise_rows(params: Mapping[str, ParamValue], st: RestitutionState) -> list[tuple[str, str]]:
    """Read-out rows of the exercise and of "solve": one row per element of the pair, with
    the hidden error (when revealed) and the least-squares correction (when solved)."""
    rows: list[tuple[str, str]] = []
    exercise = str(params["mode"]) == "exercise"
    reveal = exercise and bool(params["reveal"])
    if exercise:
        rows.append(("exercise", f"{params['pair']} pair, seed {int(params['exercise_seed'])}"))
        if not reveal:
            rows.append(("hidden errors", "set reveal to show them"))
    ro = st.solution
    if ro is not None:
        rows.append(("least squares", f"{ro.pair}, {ro.iterations} it., "
                     f"sigma0 {1000 * ro.sigma0:.2f} µm"))  # fmt: skip
    elif st.solve_error:
        rows.append(("least squares", st.solve_error))
    hidden = list(st.hidden.items()) if reveal else []
    solved = list(zip(ro.names, ro.corrections, ro.standard_deviations, strict=True)) if ro else []
    for k in range(max(len(hidden), len(solved))):
        parts, label = [], ""
        if hidden:  # the same order as PARAMETER_NAMES: err2_Y0 ~ by, ..., err2_kappa ~ kappa2
            name, value = hidden[k]
            unit = " m" if name.endswith(("Y0", "Z0")) else "°"
            label = name if solved else f"hidden {name}"
            parts.append(f"hidden {_fmt(value)}{unit}" if solved else
                         f"{_fmt(value)}{unit} (set {_fmt(-value)})")  # fmt: skip
        if solved:
            name, dx, sd = solved[k]
            label = label or f"correction {name}"
            metres = name in ("by", "bz")
            value, sd = (dx, sd) if metres else (math.degrees(dx), math.degrees(sd))
            text = f"{_fmt(value)} m" if metres else f"{_fmt(value, 4)}°"
            # beside the hidden error, the correction alone (its ± without reveal)
            parts.append(f"LSQ {text}" if hidden else f"{text} ± {sd:.{3 if metres else 4}f}")
        rows.append((label, ", ".join(parts)))
    return rows


def _caption(params: Mapping[str, ParamValue], st: RestitutionState) -> str:
    text = (
        "Each image point of the two original cameras (grey) is projected back with the "
        "restitution cameras (red), whose exterior (X0, Y0, Z0, omega, phi, kappa) and "
        "interior (c, x_h, y_h) orientation carry the errors you set, and the two rays are "
        "intersected (seed 001, eq. 2). The simplified method (eq. 3) intersects in the "
        "(U, W) plane and takes the difference of the two V values as the y-parallax; the "
        "strict method (eq. 4) takes the midpoint of the common perpendicular and the "
        "perpendicular as the parallax vector. Parallaxes are drawn exaggerated (purple); "
        "orange crosses mark points whose rays are near-parallel or meet behind a camera."
    )
    if st.unsuitable:
        text += " " + st.unsuitable
    if str(params["mode"]) == "exercise":
        text += (
            f" Exercise ({params['pair']} pair): hidden errors of the five elements "
            f"{', '.join(PARAMETER_NAMES[str(params['pair'])])} deform the model. Select the "
            "error parameters of these elements and hold Q / Shift+Q until the y-parallaxes "
            "at the six von Gruber points vanish, as on an analogue plotter; 'solve' computes "
            "the relative orientation by least squares and shows what remains, 'reveal' "
            "shows the hidden errors."
        )
    return text


def _parameters() -> tuple[Parameter, ...]:
    return (
        CAMERAS_SHEET.parameter("scene"),
        Parameter("method", "intersection", "strict", kind="choice",
                  choices=("simplified", "strict"), group="restitution",
                  help="simplified: eq. (3), in the (U, W) plane; strict: eq. (4)."),
        Parameter("exaggeration", "parallax exaggeration", 50.0, "x", 0.0, 1e5, 5.0,
                  group="restitution"),
        Parameter("mode", "mode", "explore", kind="choice", choices=("explore", "exercise"),
                  group="exercise"),
        Parameter("exercise_seed", "exercise number", 1.0, "", 0.0, 1e6, 1.0, kind="int",
                  group="exercise"),
        Parameter("pair", "relative orientation", "dependent", kind="choice",
                  choices=("dependent", "independent"), group="exercise"),
        Parameter("solve", "solve by least squares", False, kind="bool", group="exercise"),
        Parameter("reveal", "reveal the hidden errors", False, kind="bool", group="exercise"),
        *CAMERA_PARAMETERS,
        *_error_parameters(),
        *view_parameters(view_kappa=25.0, view_omega=-35.0, view_distance=3.0),
    )  # fmt: skip


SHEET = Sheet(
    name="restitution",
    title="Restitution and y-parallax",
    summary="Restitution with errors in every orientation parameter, the simplified and the "
    "strict intersection, y-parallaxes at the von Gruber points, relative orientation as an "
    "exercise (seed 001, eqs. 2-4).",
    parameters=_parameters(),
    draw_function=draw,
    order=30,
)
