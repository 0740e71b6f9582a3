"""Sheet "restitution": stereo restitution with orientation errors, y-parallaxes, and the
relative orientation as an exercise (Grabmaier (ITC), sheet "Restitution", eqs. (2)-(4)).

parameters -> scene (3-D polylines) -> original cameras (image points by the collinearity
equations) -> restitution cameras (original + errors) -> back-projection, eq. (2) ->
intersection, eq. (3) simplified (the default, as Grabmaier's sheet opens) or eq. (4)
strict -> Drawing.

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

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.core.intersection import (
    BEHIND_1,
    BEHIND_2,
    PARALLEL,
    Intersection,
)
from photogeom.core.relative import PARAMETER_NAMES
from photogeom.lab.drawing import Drawing, Panel, Style, Table
from photogeom.lab.scenes import Scene
from photogeom.lab.sheets._restitution_model import (
    CAMERA_PARAMETERS,
    DEFAULT_ERRORS,
    ELEMENTS,
    RestitutionState,
    frames,
    gruber_points,
    hidden_errors,
    original_cameras,
    restitution_cameras,
    restitution_state,
)
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.cameras import SHEET as CAMERAS_SHEET
from photogeom.lab.sheets.viewing import LayerSpec, overview_panel, view_parameters

__all__ = [
    "DEFAULT_ERRORS",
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


def _error_parameters() -> tuple[Parameter, ...]:
    out: list[Parameter] = []
    for i in (1, 2):
        g = f"restitution camera {i}"
        for name, label, unit, inc in ELEMENTS:
            limit = {"m": 1e4, "deg": 180.0, "mm": 100.0}[unit]
            out.append(
                Parameter(
                    f"err{i}_{name}",
                    f"camera {i}: error of {label}",
                    DEFAULT_ERRORS.get(f"err{i}_{name}", 0.0),
                    unit,
                    -limit,
                    limit,
                    inc,
                    group=g,
                    wrap=unit == "deg",
                    help="Added to the original value in the restitution.",
                )
            )
    return tuple(out)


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
    y-parallaxes at the von Gruber points, and the exercise read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.restitution import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'gruber', 'readout']
    """
    st = restitution_state(params)
    return Drawing(
        title="Restitution with orientation errors",
        panels=(_overview(params, st), _gruber_panel(params, st), _readout(params, st)),
        caption=_caption(params, st),
    )


def _overview(params: Mapping[str, ParamValue], st: RestitutionState) -> Panel:
    """The original and restituted object and cameras, the parallaxes, flagged points."""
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
        layers.append(
            (
                _parallax_segments(pres, good, k),
                Style(color=PARALLAX, width=1.2),
                "parallaxes (exaggerated)",
            )
        )
    bad_pts = st.points[st.points_seen & ~pres.ok]
    flagged.append(bad_pts)
    flag_pts = np.concatenate(flagged) if flagged else np.empty((0, 3))
    if len(flag_pts):
        layers.append(
            (
                flag_pts,
                Style(color=FLAGGED, marker="x", width=0.0, size=7),
                "flagged: near-parallel or behind a camera",
            )
        )
    for cams, color, name in (
        (st.originals, ORIGINAL, "original cameras"),
        (st.restitution, RESTITUTED, "restitution cameras"),
    ):
        parts = [_camera_lines(c, f, length) for c, f in zip(cams, frames(params), strict=True)]
        base = np.array([cams[0].projection_centre, cams[1].projection_centre])
        gap = np.full((1, 3), np.nan)
        layers.append(
            (
                np.concatenate([parts[0], gap, parts[1], gap, base]),
                Style(color=color, width=1.5),
                name,
            )
        )
    gr = st.gruber_result
    layers.append(
        (gr.points, Style(color=PARALLAX, marker="circle", width=0.0, size=7), "von Gruber points")
    )
    centre, size = _view_frame(scene, st.originals)
    title = (
        "Original and restituted object and cameras (anaglyph)"
        if bool(params["anaglyph"])
        else "Original (grey) and restituted (red) object and cameras"
    )
    return overview_panel(params, layers, centre=centre, size=size, title=title)


def _gruber_panel(params: Mapping[str, ParamValue], st: RestitutionState) -> Panel:
    """The y-parallaxes at the six von Gruber points."""
    gr = st.gruber_result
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
    columns = (
        ("pt", "p_y [m]", "perp. [m]", "image p_y [µm]")
        if strict
        else ("pt", "V2 - V1 [m]", "image p_y [µm]")
    )
    gruber_table = Table(columns, tuple(rows), "y-parallaxes at the six von Gruber points")
    return Panel(
        key="gruber", title="von Gruber points", kind="readout", items=(gruber_table,), frame=False
    )


def _readout(params: Mapping[str, ParamValue], st: RestitutionState) -> Panel:
    """The method, its suitability, the flagged vertices, rms p_y and the exercise."""
    method = str(params["method"])
    pres = st.points_result
    good = st.points_seen & pres.ok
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
    return Panel(
        key="readout",
        title="Restitution",
        kind="readout",
        items=(Table(("", "value"), tuple(status_rows), "Restitution"),),
        frame=False,
    )


def _exercise_rows(params: Mapping[str, ParamValue], st: RestitutionState) -> list[tuple[str, str]]:
    """Read-out rows of the exercise and of "solve": one row per element of the pair, with
    the hidden error (when revealed) and the least-squares correction (when solved)."""
    rows: list[tuple[str, str]] = []
    exercise = str(params["mode"]) == "exercise"
    reveal = exercise and bool(params["reveal"])
    if exercise:
        rows.append(("exercise", f"{params['pair']} pair, number {int(params['exercise_seed'])}"))
        if not reveal:
            rows.append(("hidden errors", "set reveal to show them"))
    ro = st.solution
    if ro is not None:
        rows.append(
            ("least squares", f"{ro.pair}, {ro.iterations} it., sigma0 {1000 * ro.sigma0:.2f} µm")
        )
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
            parts.append(
                f"hidden {_fmt(value)}{unit}"
                if solved
                else f"{_fmt(value)}{unit} (set {_fmt(-value)})"
            )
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
        "intersected (Grabmaier (ITC), eq. (2)). The simplified method (eq. (3)) intersects in the "
        "(U, W) plane and takes the difference of the two V values as the y-parallax; the "
        "strict method (eq. 4) takes the midpoint of the common perpendicular and the "
        "perpendicular as the parallax vector. Parallaxes are drawn exaggerated (purple); "
        "orange crosses mark points whose rays are near-parallel or meet behind a camera."
    )
    if str(params["method"]) == "simplified":
        text += (
            " The sheet opens, as Grabmaier's does, on the simplified intersection, which "
            "suits this frame-camera pair (base along U, axes near vertical); the strict one "
            "is a switch away (intersection: strict)."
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
        Parameter(
            "method",
            "intersection",
            "simplified",
            kind="choice",
            choices=("simplified", "strict"),
            group="restitution",
            help="simplified (the default, as Grabmaier's sheet opens): eq. (3), in the "
            "(U, W) plane, for a frame-camera pair with a base along U; strict: eq. (4), "
            "the common perpendicular, for any pair.",
        ),
        Parameter(
            "exaggeration", "parallax exaggeration", 50.0, "x", 0.0, 1e5, 5.0, group="restitution"
        ),
        Parameter(
            "mode",
            "mode",
            "explore",
            kind="choice",
            choices=("explore", "exercise"),
            group="exercise",
        ),
        Parameter(
            "exercise_seed", "exercise number", 1.0, "", 0.0, 1e6, 1.0, kind="int", group="exercise"
        ),
        Parameter(
            "pair",
            "relative orientation",
            "dependent",
            kind="choice",
            choices=("dependent", "independent"),
            group="exercise",
        ),
        Parameter("solve", "solve by least squares", False, kind="bool", group="exercise"),
        Parameter("reveal", "reveal the hidden errors", False, kind="bool", group="exercise"),
        *CAMERA_PARAMETERS,
        *_error_parameters(),
        *view_parameters(view_kappa=25.0, view_omega=-35.0, view_distance=3.0),
    )


SHEET = Sheet(
    name="restitution",
    title="Restitution and y-parallax",
    summary="Restitution with errors in every orientation parameter, the simplified and the "
    "strict intersection, y-parallaxes at the von Gruber points, relative orientation as an "
    "exercise (Grabmaier (ITC), sheet 'Restitution', eqs. (2)-(4)).",
    parameters=_parameters(),
    draw_function=draw,
    order=30,
)
