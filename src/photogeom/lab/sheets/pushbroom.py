"""Sheet "pushbroom": two push-broom sensors, forward and backward looking, on a straight
flight (version 1 of Grabmaier (ITC), sheet "Push broom scanner(s)"), with the images and the
restitution of the pair with orientation errors by the strict intersection.

parameters -> scene -> scanners (core.pushbroom: parallel projection along the flight,
central across it) -> overview, two images, restituted model with parallaxes, read-out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.intersection import Intersection
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.lab.drawing import Drawing, Item, Panel, Polyline, Style, Table, steady_range
from photogeom.lab.scenes import Scene, get_scene, polyline3d, scene_names
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import (
    LayerSpec,
    model_key,
    overview_panel,
    role_style,
    scene_layers,
    view_parameters,
)
from photogeom.remote_sensing import (
    LineSensor,
    PolynomialTrajectory,
    PushbroomScanner,
    ground_to_image_parallel,
    restitute_pair,
)

__all__ = [
    "SHEET",
    "SPEED",
    "draw",
    "error_parameters",
    "rays_to_plane",
    "restitution_panel",
    "restitution_rows",
    "restitution_scanners",
    "scanners",
    "with_errors",
]


#: Ground speed of the platform, m/s (only sets the time scale; the line period follows
#: from it so that one line advances by one ground pixel at nadir).
SPEED = 100.0

CAPTION = (
    "Two push-broom (line) sensors on one platform flying a straight line at constant "
    "attitude: one looks forward, one backward (version 1 of Grabmaier's ITC sheet 'Push "
    "broom scanner(s)'). Each images one "
    "line of the ground at a time through its lens, so across the flight the image is a "
    "central projection (relief displacement across track) while along the flight it is a "
    "parallel projection: every line is taken from a new position. The forward image sees "
    "each point earlier than the backward one; the difference of the two looks gives the "
    "stereo parallax from which heights are restituted. The overview shows the flight "
    "line, the platform at the chosen time with the two sensor lines' extreme rays and "
    "imaged ground lines, and each sensor's strip. The images show the object as each "
    "sensor records it (line number upwards in flight direction, pixel to the right). "
    "Restitution intersects the two rays of every point strictly (the common "
    "perpendicular, Grabmaier (ITC), eq. (4)) with the orientation you give, true values plus the "
    "errors of the exterior (position, angles) and of the interior orientation (focal "
    "length, principal point across and along the sensor line); the parallaxes left are "
    "drawn exaggerated. Hold Q on 'time' to fly."
)

G_FLIGHT, G_SENSOR, G_ERR_F, G_ERR_B, G_REST = (
    "flight",
    "sensors",
    "errors forward",
    "errors backward",
    "restitution",
)


def error_parameters(prefix: str, group: str, who: str = "") -> tuple[Parameter, ...]:
    """The exterior (position, angles) and interior (focal length, principal point)
    orientation errors of one sensor, named ``<prefix>_d...``, labelled ``who``."""
    who = who or ("forward" if prefix == "f" else "backward")
    return (
        Parameter(f"{prefix}_domega", f"{who}: d omega", 0.0, "deg", -5.0, 5.0, 0.01, group=group),
        Parameter(f"{prefix}_dphi", f"{who}: d phi", 0.0, "deg", -5.0, 5.0, 0.01, group=group),
        Parameter(f"{prefix}_dkappa", f"{who}: d kappa", 0.0, "deg", -5.0, 5.0, 0.01, group=group),
        Parameter(f"{prefix}_dx", f"{who}: d X0", 0.0, "m", -500.0, 500.0, 1.0, group=group),
        Parameter(f"{prefix}_dy", f"{who}: d Y0", 0.0, "m", -500.0, 500.0, 1.0, group=group),
        Parameter(f"{prefix}_dz", f"{who}: d Z0", 0.0, "m", -500.0, 500.0, 1.0, group=group),
        # Interior orientation: principal distance, principal point (x_h across the sensor
        # line, i.e. along the flight; y_h along the sensor line).
        Parameter(
            f"{prefix}_dc",
            f"{who}: d focal length",
            0.0,
            "mm",
            -5.0,
            5.0,
            0.02,
            group=group,
            help="Error of the principal distance: scales the across-track angles.",
        ),
        Parameter(
            f"{prefix}_dxh",
            f"{who}: d x_h (across the line)",
            0.0,
            "px",
            -200.0,
            200.0,
            1.0,
            group=group,
            help="Principal point error along the flight, across the sensor line: "
            "turns the look angle by atan(dx_h / c).",
        ),
        Parameter(
            f"{prefix}_dyh",
            f"{who}: d y_h (along the line)",
            0.0,
            "px",
            -200.0,
            200.0,
            1.0,
            group=group,
            help="Principal point error along the sensor line: turns the rays "
            "across the flight, like a roll of about dy_h / c.",
        ),
    )


PARAMETERS = (
    Parameter("scene", "object", "landscape", kind="choice", choices=scene_names(), group=G_FLIGHT),
    Parameter(
        "time",
        "time (platform position)",
        0.0,
        "s",
        -60.0,
        60.0,
        0.5,
        group=G_FLIGHT,
        help=f"The platform flies along +X at {SPEED:g} m/s; X0 = {SPEED:g} m/s x t.",
    ),
    Parameter("height", "flying height", 2000.0, "m", 300.0, 20_000.0, 50.0, group=G_FLIGHT),
    Parameter(
        "flight_y", "flight line offset (Y)", 0.0, "m", -2000.0, 2000.0, 10.0, group=G_FLIGHT
    ),
    Parameter("omega", "platform omega (roll)", 0.0, "deg", -30.0, 30.0, 0.5, group=G_FLIGHT),
    Parameter("phi", "platform phi (pitch)", 0.0, "deg", -30.0, 30.0, 0.5, group=G_FLIGHT),
    Parameter("kappa", "platform kappa (yaw)", 0.0, "deg", -30.0, 30.0, 0.5, group=G_FLIGHT),
    Parameter("focal_length", "focal length", 60.0, "mm", 10.0, 1000.0, 5.0, group=G_SENSOR),
    Parameter("pixel_size", "pixel size", 10.0, "um", 1.0, 50.0, 1.0, group=G_SENSOR),
    Parameter(
        "pixels", "pixels per line", 4000.0, "", 100.0, 30_000.0, 100.0, kind="int", group=G_SENSOR
    ),
    Parameter("tilt_forward", "forward look angle", 20.0, "deg", 0.0, 45.0, 1.0, group=G_SENSOR),
    Parameter("tilt_backward", "backward look angle", 20.0, "deg", 0.0, 45.0, 1.0, group=G_SENSOR),
    *error_parameters("f", G_ERR_F),
    *error_parameters("b", G_ERR_B),
    Parameter(
        "parallax_factor", "parallax exaggeration", 20.0, "x", 1.0, 10_000.0, 5.0, group=G_REST
    ),
    *view_parameters(view_kappa=-50.0, view_omega=-20.0, view_distance=2.2, view_size=90.0),
)

FORWARD = Style(color="#d62728", width=1.5)
BACKWARD = Style(color="#1f77b4", width=1.5)
FLIGHT = Style(color="#333333", width=1.5, dash="dash")
PLATFORM = Style(color="#000000", marker="diamond", width=0.0, size=9.0)
TRUE_FAINT = Style(color="#b0b0b0", width=1.0)
RESTITUTED = Style(color="#7f3f00", width=1.3)
PARALLAX = Style(color="#d62728", width=1.5)


def scanners(params: Mapping[str, ParamValue]) -> tuple[PushbroomScanner, PushbroomScanner]:
    """The forward and backward scanners (true orientation) for the parameter values.

    Examples
    --------
    >>> import math
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.pushbroom import scanners
    >>> forward, backward = scanners(get_sheet("pushbroom").resolve())
    >>> forward.sensor.pixels, round(math.degrees(forward.sensor.tilt), 1)
    (4000, 20.0)
    """
    H = float(params["height"])
    c = float(params["focal_length"]) * 1e-3 / (float(params["pixel_size"]) * 1e-6)  # px
    gsd = H / c  # ground pixel at nadir, m
    period = gsd / SPEED
    att = np.radians([float(params["omega"]), float(params["phi"]), float(params["kappa"])])
    path = PolynomialTrajectory.straight([0.0, float(params["flight_y"]), H], [SPEED, 0, 0], att)
    n = int(float(params["pixels"]))
    fwd = LineSensor(c, n, math.radians(float(params["tilt_forward"])), period)
    bwd = LineSensor(c, n, -math.radians(float(params["tilt_backward"])), period)
    return PushbroomScanner(fwd, path), PushbroomScanner(bwd, path)


def rays_to_plane(X0: FloatArray, d: FloatArray, height: float) -> FloatArray:
    """Ray-plane intersections (..., 3) with ``Z = height``; NaN where a ray does not go
    down to the plane (a wide-angle sensor rolled far enough sees the horizon).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets.pushbroom import rays_to_plane
    >>> rays_to_plane(np.array([[0.0, 0.0, 100.0]]), np.array([[0.0, 0.6, -0.8]]), 0.0)
    array([[ 0., 75.,  0.]])
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (height - X0[..., 2]) / d[..., 2]
    s = np.where((d[..., 2] < 0) & (s > 0), s, np.nan)
    return X0 + s[..., None] * d


def with_errors(
    scanner: PushbroomScanner, params: Mapping[str, ParamValue], prefix: str, who: str = ""
) -> PushbroomScanner:
    """The scanner with the orientation errors of parameter group ``prefix`` added:
    exterior (m, deg) to the trajectory, interior (mm, px) to the sensor; ``who`` names
    the sensor in a refusal."""
    dpos = [float(params[f"{prefix}_{k}"]) for k in ("dx", "dy", "dz")]
    datt = np.radians([float(params[f"{prefix}_{k}"]) for k in ("domega", "dphi", "dkappa")])
    dc = float(params[f"{prefix}_dc"]) * 1e3 / float(params["pixel_size"])  # mm -> px
    dpp = [float(params[f"{prefix}_dxh"]), float(params[f"{prefix}_dyh"])]  # px
    try:
        sensor = scanner.sensor.perturbed(dc, dpp)
    except (DegenerateConfigurationError, InputError) as exc:
        who = who or ("forward" if prefix == "f" else "backward")
        raise DegenerateConfigurationError(f"{who} restitution sensor: {exc}") from exc
    return PushbroomScanner(sensor, scanner.trajectory.perturbed(dpos, datt))


def restitution_scanners(
    params: Mapping[str, ParamValue],
) -> tuple[PushbroomScanner, PushbroomScanner]:
    """The forward and backward scanners used for restitution: the true ones (from
    :func:`scanners`) with the exterior and interior orientation errors added.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.pushbroom import restitution_scanners
    >>> forward, backward = restitution_scanners(get_sheet("pushbroom").resolve())
    >>> forward.sensor.pixels
    4000
    """
    fwd, bwd = scanners(params)
    return with_errors(fwd, params, "f"), with_errors(bwd, params, "b")


def _image_of(scanner: PushbroomScanner, lines: FloatArray) -> FloatArray:
    """(pixel, line) (N, 2) of a polyline with NaN breaks; NaN behind the sensor."""
    ok = ~np.isnan(lines[:, 0])
    out = np.full((len(lines), 2), np.nan)
    img = ground_to_image_parallel(scanner, lines[ok])
    xy = np.stack([img.pixel, img.line], axis=-1)
    xy[~img.in_front] = np.nan
    out[ok] = xy
    return out


def _all_points(scene: Scene) -> FloatArray:
    """All layers' lines in one (N, 3) array, a NaN row between layers."""
    return polyline3d([layer.lines for layer in scene.layers])


def _image_panel(
    key: str,
    title: str,
    scanner: PushbroomScanner,
    scene: Scene,
    image: FloatArray,
    t_now: float,
    style: Style,
) -> tuple[Panel, tuple[float, float]]:
    """The image panel from the (pixel, line) of all layers' points, joined in scene order."""
    items: list[Item] = []
    start = 0
    for layer in scene.layers:
        stop = start + len(layer.lines)
        items.append(Polyline(image[start:stop], role_style(layer.role), layer.name))
        start = stop + 1  # skip the NaN row between layers
    lo, hi = float(np.nanmin(image[:, 1])), float(np.nanmax(image[:, 1]))
    n = scanner.sensor.pixels
    margin = 0.05 * (hi - lo + 1.0)
    frame = np.array(
        [
            [0, lo - margin],
            [n - 1, lo - margin],
            [n - 1, hi + margin],
            [0, hi + margin],
            [0, lo - margin],
        ],
        dtype=float,
    )
    items.insert(0, Polyline(frame, Style(color="#777777", width=1.0), "image strip"))
    now = t_now / scanner.sensor.line_period
    items.append(Polyline(np.array([[0.0, now], [n - 1.0, now]]), style, "line imaged now"))
    panel = Panel(
        key=key,
        title=title,
        kind="image",
        items=tuple(items),
        x_label="pixel",
        y_label="line",
        equal_aspect=True,
        y_range=steady_range(lo - 2 * margin, hi + 2 * margin),
    )
    return panel, (lo, hi)


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Overview, forward and backward images, restitution with errors, read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.pushbroom import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'image_forward', 'image_backward', 'restitution', 'readout']
    """
    m = _model(model_key(params))
    overview = overview_panel(params, m.layers, centre=m.centre, size=m.size, title="Overview")
    restitution = restitution_panel(
        params,
        m.allp,
        m.ok,
        m.res,
        (m.scene.centre, m.scene.size),
        "Restituted model (brown) over the true one (grey)",
    )
    return Drawing(
        title="Push-broom scanner: forward and backward images",
        panels=(overview, m.img_f, m.img_b, restitution, m.readout),
        caption=CAPTION,
    )


@dataclass(frozen=True, eq=False)
class _Model:
    """What the sheet draws that the view does not change (see :func:`_model`)."""

    scene: Scene
    layers: list[LayerSpec]  # the overview's, in object space
    centre: FloatArray
    size: float
    img_f: Panel
    img_b: Panel
    allp: FloatArray
    ok: NDArray[np.bool_]
    res: Intersection
    readout: Panel


@lru_cache(maxsize=8)
def _model(key: tuple[tuple[str, ParamValue], ...]) -> _Model:
    """The images, the restitution and the overview's layers for the values ``key``
    (:func:`~photogeom.lab.sheets.viewing.model_key`): computed once while only the view
    moves."""
    params = dict(key)
    scene = get_scene(str(params["scene"]))
    fwd, bwd = scanners(params)
    t = float(params["time"])
    z_ground = float(scene.centre[2])
    # All layers in one array (NaN rows between them): one projection per sensor.
    allp = _all_points(scene)
    im_f, im_b = _image_of(fwd, allp), _image_of(bwd, allp)
    for image in (im_f, im_b):  # before the panels' views of them: frozen, their payload
        image.flags.writeable = False  # is worked out once while the view moves
    ok = ~(np.isnan(im_f[:, 0]) | np.isnan(im_b[:, 0]))  # breaks, and points behind
    img_f, (lo_f, hi_f) = _image_panel(
        "image_forward", "Forward image", fwd, scene, im_f, t, FORWARD
    )
    img_b, (lo_b, hi_b) = _image_panel(
        "image_backward", "Backward image", bwd, scene, im_b, t, BACKWARD
    )
    t_lo = min(lo_f * fwd.sensor.line_period, lo_b * bwd.sensor.line_period, t)
    t_hi = max(hi_f * fwd.sensor.line_period, hi_b * bwd.sensor.line_period, t)
    layers, centre, size = _overview_layers(params, scene, (fwd, bwd), (t, t_lo, t_hi))
    fwd_e, bwd_e = with_errors(fwd, params, "f"), with_errors(bwd, params, "b")
    # The measured images are the true ones: ground -> image with the true orientation.
    res = restitute_pair(fwd_e, (im_f[ok, 1], im_f[ok, 0]), bwd_e, (im_b[ok, 1], im_b[ok, 0]))
    readout = _readout(float(params["height"]), z_ground, (fwd, bwd), res, allp[ok])
    for a in (allp, ok, res.points, res.parallax):
        a.flags.writeable = False
    return _Model(scene, layers, centre, size, img_f, img_b, allp, ok, res, readout)


def _overview_layers(
    params: Mapping[str, ParamValue],
    scene: Scene,
    pair: tuple[PushbroomScanner, PushbroomScanner],
    times: tuple[float, float, float],
) -> tuple[list[LayerSpec], FloatArray, float]:
    """The overview's layers (the object, the flight line over the strip's times
    ``(t, t_lo, t_hi)`` and each sensor's extreme rays and imaged line now), centre and
    size."""
    fwd, bwd = pair
    t, t_lo, t_hi = times
    H = float(params["height"])
    z_ground = float(scene.centre[2])
    n = fwd.sensor.pixels
    path = fwd.trajectory
    flight = path.position_at(np.array([t_lo, t_hi]))
    layers: list[LayerSpec] = [*scene_layers(scene), (flight, FLIGHT, "flight line")]
    X0 = path.position_at(np.array([t]))
    layers.append((X0, PLATFORM, "platform"))
    nan3 = np.full(3, np.nan)
    for sc, style, name in ((fwd, FORWARD, "forward"), (bwd, BACKWARD, "backward")):
        # One call: the extreme pixels now, and at the start and the end of the strip.
        lp = sc.sensor.line_period
        lines = np.array([t, t, t_lo, t_hi, t_lo, t_hi]) / lp
        pixels = np.array([0.0, n - 1.0, 0.0, 0.0, n - 1.0, n - 1.0])
        G = rays_to_plane(*sc.rays(lines, pixels), z_ground)
        now = np.stack([X0[0], G[0], G[1], X0[0], nan3, G[2], G[3], nan3, G[4], G[5]])
        layers.append((now, style, f"{name}: extreme rays, imaged line; strip edges"))
    centre = np.array([scene.centre[0], scene.centre[1], 0.5 * (z_ground + H)])
    size = 1.3 * max(scene.size, H)
    return layers, centre, size


def restitution_panel(
    params: Mapping[str, ParamValue],
    allp: FloatArray,
    ok: NDArray[np.bool_],
    res_all: Intersection,
    frame: tuple[FloatArray, float],
    title: str,
) -> Panel:
    """The restituted object over the true one ``allp`` (N, 3, NaN breaks; ``ok`` the
    rows restituted in ``res_all``), with parallax vectors at ~150 points, seen by the view
    camera about ``frame`` = (centre, size)."""
    P = np.full_like(allp, np.nan)
    P[ok] = res_all.points
    rest_layers: list[LayerSpec] = [
        (allp, TRUE_FAINT, "true object"),
        (P, RESTITUTED, "restituted object"),
    ]
    # Parallax vectors at about 150 of the points.
    step = max(1, int(ok.sum()) // 150)
    foot, par = res_all.points[::step], res_all.parallax[::step]
    k = float(params["parallax_factor"])
    vec = np.stack([foot, foot + k * par, np.full_like(foot, np.nan)], axis=1).reshape(-1, 3)
    rest_layers.append((vec, PARALLAX, "parallax (exaggerated)"))
    return overview_panel(
        params, rest_layers, centre=frame[0], size=frame[1], key="restitution", title=title
    )


def _readout(
    H: float,
    z_ground: float,
    pair: tuple[PushbroomScanner, PushbroomScanner],
    res: Intersection,
    true_points: FloatArray,
) -> Panel:
    """Ground pixel, swath, base/height ratio and the restitution's RMS errors."""
    fwd, bwd = pair
    n = fwd.sensor.pixels
    gsd = H / fwd.sensor.principal_distance
    swath = n * gsd
    bh = math.tan(fwd.sensor.tilt) - math.tan(bwd.sensor.tilt)
    rows = (
        ("ground pixel at nadir", f"{gsd:.3f} m"),
        ("swath width at nadir", f"{swath:,.0f} m"),
        ("base / height ratio (tan f + tan b)", f"{bh:.3f}"),
        ("time between the two looks", f"{bh * (H - z_ground) / SPEED:.1f} s"),
        *restitution_rows(res, true_points),
    )
    return Panel(
        key="readout",
        title="Read-out",
        kind="readout",
        items=(Table(("quantity", "value"), rows, title="Push-broom pair"),),
        frame=False,
    )


def restitution_rows(res: Intersection, true_points: FloatArray) -> tuple[tuple[str, str], ...]:
    """RMS parallax, y-parallax and errors of the restituted points against the true ones
    (N, 3), and how many were restituted.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.intersection import intersect_strict
    >>> from photogeom.lab.sheets.pushbroom import restitution_rows
    >>> res = intersect_strict([0, 0, 10], [1, 0, -1], [20, 0, 10], [-1, 0, -1])
    >>> restitution_rows(res, np.array([10.0, 0.0, 0.0]))[-1]
    ('points restituted', '1 of 1')
    """
    d = np.atleast_2d(res.points - true_points)
    good = np.atleast_1d(res.ok)

    def rms(v: FloatArray) -> float:
        return float(np.sqrt(np.mean(np.atleast_1d(v)[good] ** 2)))

    stats: tuple[tuple[str, str], ...]
    if good.any():
        stats = (
            ("RMS parallax (common perpendicular)", f"{rms(res.distance):.3f} m"),
            ("RMS y-parallax", f"{rms(res.y_parallax):.3f} m"),
            (
                "RMS error X / Y / Z",
                f"{rms(d[:, 0]):.2f} / {rms(d[:, 1]):.2f} / {rms(d[:, 2]):.2f} m",
            ),
        )
    else:
        stats = (("restitution", "none: the two rays of every point are parallel"),)
    return (*stats, ("points restituted", f"{int(good.sum())} of {len(good)}"))


SHEET = Sheet(
    name="pushbroom",
    title="Push-broom scanner (forward / backward)",
    summary="Line sensors looking forward and backward: images and restitution with errors.",
    parameters=PARAMETERS,
    draw_function=draw,
    order=50,
)
