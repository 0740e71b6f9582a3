"""Sheet "pushbroom_events": a series of line imaging events of a push-broom scanner whose
flight path and attitude are second-order polynomials of time (version 2 of
Grabmaier (ITC), sheet "Push broom scanner(s)").

parameters -> trajectory polynomials (core.pushbroom) -> events (sensor line, two extreme
rays, imaged ground line) -> overview; a ground grid imaged by iteration -> image, read-out.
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
from photogeom.lab.drawing import Drawing, Item, Panel, Polyline, Style, Table
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.pushbroom import (
    error_parameters,
    rays_to_plane,
    restitution_panel,
    restitution_rows,
    with_errors,
)
from photogeom.lab.sheets.viewing import LayerSpec, model_key, overview_panel, view_parameters
from photogeom.remote_sensing import (
    LineSensor,
    PolynomialTrajectory,
    PushbroomScanner,
    restitute_pair,
)

__all__ = ["SHEET", "draw", "restitution_images", "scanner", "second_scanner"]


#: Nominal speed (m/s) that sets the line period: one line per ground pixel at nadir.
NOMINAL_SPEED = 100.0

CAPTION = (
    "A push-broom scanner as a series of line imaging events (version 2 of Grabmaier's ITC "
    "sheet 'Push broom scanner(s)'). The "
    "flight path X0(t), Y0(t), Z0(t) and the attitude angles omega(t), phi(t), kappa(t) "
    "are second-order polynomials of time: a0 + a1 t + a2 t^2. Each event is drawn with "
    "four lines, as in Grabmaier's sheet: the sensor line (enlarged, in the positive position "
    "below the projection centre), the two imaging rays of its extreme pixels, and the straight "
    "ground line they image on a horizontal plane. Change a coefficient with Q: the zero "
    "order terms shift, the first order terms tilt and the second order terms bend the "
    "pattern; their increments differ by order (a second-order term at t = 10 s acts 100 "
    "times). Beyond that sheet, the image panel shows a square ground grid as this scanner "
    "records it: ground to image needs iteration here, since the orientation depends on the "
    "line in which a point is imaged. Newton's method on the scan-plane condition runs to "
    "1e-6 lines; the read-out gives the iterations used and the error Grabmaier's fixed "
    "three iterations would leave. Switch 'restitute with a second look' on for the "
    "restitution of version 1 here: a second sensor on the same platform looks at the "
    "angle you set, both images of the ground grid are found by iteration and intersected "
    "strictly (Grabmaier (ITC), eq. (4)) with the orientation errors of each look; the "
    "parallaxes left are drawn exaggerated."
)

G_POS, G_ATT, G_EVENTS, G_SENSOR = "flight path", "attitude", "events", "sensor"
G_REST, G_ERR_1, G_ERR_2 = "restitution", "errors look 1", "errors look 2"

_ORDERS = ((0, "", 1.0), (1, "/s", 0.1), (2, "/s^2", 0.01))


def _poly_parameters() -> tuple[Parameter, ...]:
    out: list[Parameter] = []
    # Defaults with a little of several orders, so that the first picture shows the model.
    pos_default = {("x", 1): NOMINAL_SPEED, ("y", 2): 1.0, ("z", 0): 2000.0, ("z", 1): 2.0}
    pos_step = {0: 10.0, 1: 1.0, 2: 0.1}
    for axis in ("x", "y", "z"):
        for order, per, _ in _ORDERS:
            out.append(
                Parameter(
                    f"{axis}{order}",
                    f"{axis.upper()}0: a{order} (t^{order})",
                    pos_default.get((axis, order), 0.0),
                    f"m{per}",
                    -1e5,
                    1e5,
                    pos_step[order],
                    group=G_POS,
                )
            )
    att_step = {0: 0.5, 1: 0.05, 2: 0.005}
    att_default = {("omega", 1): 0.2, ("phi", 0): 2.0, ("kappa", 2): 0.01}
    att_range = {0: 45.0, 1: 5.0, 2: 0.5}
    for angle in ("omega", "phi", "kappa"):
        for order, per, _ in _ORDERS:
            r = att_range[order]
            out.append(
                Parameter(
                    f"{angle}{order}",
                    f"{angle}: b{order} (t^{order})",
                    att_default.get((angle, order), 0.0),
                    f"deg{per}",
                    -r,
                    r,
                    att_step[order],
                    group=G_ATT,
                )
            )
    return tuple(out)


PARAMETERS = (
    *_poly_parameters(),
    Parameter("events", "number of events", 12.0, "", 2.0, 60.0, 1.0, kind="int", group=G_EVENTS),
    Parameter("interval", "time between events", 2.0, "s", 0.1, 30.0, 0.1, group=G_EVENTS),
    Parameter("t_first", "time of the first event", -11.0, "s", -300.0, 300.0, 0.5, group=G_EVENTS),
    Parameter("ground", "ground height", 0.0, "m", -1000.0, 5000.0, 10.0, group=G_EVENTS),
    Parameter("focal_length", "focal length", 60.0, "mm", 10.0, 1000.0, 5.0, group=G_SENSOR),
    Parameter("pixel_size", "pixel size", 10.0, "um", 1.0, 50.0, 1.0, group=G_SENSOR),
    Parameter(
        "pixels", "pixels per line", 4000.0, "", 100.0, 30_000.0, 100.0, kind="int", group=G_SENSOR
    ),
    Parameter("tilt", "look angle (forward +)", 0.0, "deg", -45.0, 45.0, 1.0, group=G_SENSOR),
    Parameter("grid", "ground grid spacing", 200.0, "m", 10.0, 5000.0, 10.0, group=G_SENSOR),
    Parameter(
        "restitution",
        "restitute with a second look",
        False,
        kind="bool",
        group=G_REST,
        help="A second line sensor on the same platform (look angle below) images the "
        "ground grid too; the two images are restituted by the strict intersection with "
        "the orientation errors of both looks (as on sheet 'pushbroom').",
    ),
    Parameter(
        "tilt_2", "second look angle (forward +)", -20.0, "deg", -45.0, 45.0, 1.0, group=G_REST
    ),
    Parameter(
        "parallax_factor", "parallax exaggeration", 20.0, "x", 1.0, 10_000.0, 5.0, group=G_REST
    ),
    *error_parameters("r1", G_ERR_1, "look 1"),
    *error_parameters("r2", G_ERR_2, "look 2"),
    *view_parameters(view_kappa=-55.0, view_omega=-25.0, view_distance=2.2, view_size=75.0),
)

SENSOR = Style(color="#000000", width=2.5)
RAY = Style(color="#1f77b4", width=1.0)
GROUND_LINE = Style(color="#d62728", width=2.0)
PATH = Style(color="#333333", width=1.2, dash="dash")
GRID = Style(color="#6b8e23", width=1.0)
GRID_IMAGE = Style(color="#6b8e23", width=1.2)


def scanner(params: Mapping[str, ParamValue]) -> PushbroomScanner:
    """The scanner of the parameter values (coefficients in m, m/s, m/s^2 and degrees).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.pushbroom_events import scanner
    >>> scanner(get_sheet("pushbroom_events").resolve()).sensor.pixels
    4000
    """
    pos = [[float(params[f"{a}{k}"]) for k in range(3)] for a in ("x", "y", "z")]
    att = [
        [math.radians(float(params[f"{a}{k}"])) for k in range(3)]
        for a in ("omega", "phi", "kappa")
    ]
    c = float(params["focal_length"]) * 1e-3 / (float(params["pixel_size"]) * 1e-6)
    h = float(params["z0"]) - float(params["ground"])
    period = max(abs(h), 1.0) / c / NOMINAL_SPEED
    sensor = LineSensor(
        c, int(float(params["pixels"])), math.radians(float(params["tilt"])), period
    )
    return PushbroomScanner(sensor, PolynomialTrajectory(pos, att))


def second_scanner(params: Mapping[str, ParamValue], first: PushbroomScanner) -> PushbroomScanner:
    """The second look: the first scanner's sensor turned to the look angle ``tilt_2`` on
    the same platform (same trajectory polynomials, focal length, pixels, line period).

    Examples
    --------
    >>> import math
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.pushbroom_events import scanner, second_scanner
    >>> params = get_sheet("pushbroom_events").resolve()
    >>> round(math.degrees(second_scanner(params, scanner(params)).sensor.tilt), 1)
    -20.0
    """
    s = first.sensor
    sensor = LineSensor(
        s.principal_distance, s.pixels, math.radians(float(params["tilt_2"])), s.line_period
    )
    return PushbroomScanner(sensor, first.trajectory)


def restitution_images(
    params: Mapping[str, ParamValue], first: PushbroomScanner, points: FloatArray
) -> tuple[NDArray[np.bool_], tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
    """The ground points (N, 3) imaged by both looks, ground -> image by iteration (1e-6
    lines): the mask of the points both see (converged, in front), and the (line, pixel) of
    those points in each image."""
    second = second_scanner(params, first)
    im1 = first.ground_to_image(points, tolerance=1e-6, max_iterations=30)
    im2 = second.ground_to_image(points, tolerance=1e-6, max_iterations=30)
    ok = im1.converged & im1.in_front & im2.converged & im2.in_front
    return ok, (im1.line[ok], im1.pixel[ok]), (im2.line[ok], im2.pixel[ok])


#: What :func:`restitution_panel` draws: (true grid, rows restituted, the restitution,
#: (centre, size) of the view, title).
_RestitutionView = tuple[FloatArray, NDArray[np.bool_], Intersection, tuple[FloatArray, float], str]


def _restitution(
    params: Mapping[str, ParamValue], sc: PushbroomScanner, grid: FloatArray
) -> tuple[_RestitutionView, list[tuple[str, str]]]:
    """The ground grid restituted from the two looks with the errors of both (the strict
    intersection, Grabmaier (ITC), eq. (4)), as on sheet "pushbroom" for version 1: what
    the panel draws, and the read-out rows."""
    rows_ok = ~np.isnan(grid[:, 0])
    seen, image1, image2 = restitution_images(params, sc, grid[rows_ok])
    ok = np.zeros(len(grid), dtype=bool)
    ok[np.flatnonzero(rows_ok)[seen]] = True
    first = with_errors(sc, params, "r1", "look 1")
    second = with_errors(second_scanner(params, sc), params, "r2", "look 2")
    res = restitute_pair(first, image1, second, image2)
    pts = grid[rows_ok]
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    size = float(np.max(pts.max(axis=0) - pts.min(axis=0))) + 1.0
    title = "Ground grid restituted from the two looks (brown) over the true one (grey)"
    bh = math.tan(sc.sensor.tilt) - math.tan(math.radians(float(params["tilt_2"])))
    rows = [("base / height ratio of the two looks", f"{bh:.3f}")]
    for a in (grid, ok, res.points, res.parallax):
        a.flags.writeable = False
    return (grid, ok, res, (centre, size), title), rows + list(restitution_rows(res, grid[ok]))


def _events(
    sc: PushbroomScanner, times: FloatArray, h: float
) -> tuple[FloatArray, FloatArray, list[LayerSpec]]:
    """The projection centres (E, 3), the extreme rays' ground points (E, 2, 3) on the
    plane Z = ``h`` at the event ``times`` (s), and the layers that draw each event: the
    sensor line (enlarged), the two extreme rays and the imaged ground line."""
    n_ev, lp, n = len(times), sc.sensor.line_period, sc.sensor.pixels
    lines = np.repeat(times / lp, 2)
    pixels = np.tile([0.0, n - 1.0], n_ev)
    X0, d = sc.rays(lines, pixels)
    G = rays_to_plane(X0, d, h).reshape(n_ev, 2, 3)
    X0 = X0.reshape(n_ev, 2, 3)[:, 0]
    d = d.reshape(n_ev, 2, 3)
    height = np.maximum(X0[:, 2] - h, 1.0)
    k = (0.12 * height / sc.sensor.principal_distance)[:, None, None]
    S = X0[:, None, :] + k * d  # the sensor line, enlarged, in the positive position
    nan = np.full((n_ev, 1, 3), np.nan)
    sensor_lines = np.concatenate([S, nan], axis=1).reshape(-1, 3)
    rays = np.concatenate([X0[:, None], G[:, :1], nan, X0[:, None], G[:, 1:], nan], axis=1)
    ground_lines = np.concatenate([G, nan], axis=1).reshape(-1, 3)
    path = sc.trajectory.position_at(np.linspace(times[0], times[-1], 100))
    layers: list[LayerSpec] = [
        (path, PATH, "flight path"),
        (sensor_lines, SENSOR, "sensor lines (enlarged)"),
        (rays.reshape(-1, 3), RAY, "extreme rays"),
        (ground_lines, GROUND_LINE, "imaged ground lines"),
    ]
    return X0, G, layers


def _ground_grid(g: FloatArray, spacing: float, h: float) -> FloatArray:
    """Grid lines of ``spacing`` (m) on the plane Z = ``h`` around the ground points ``g``
    (N, 3), at most 25 each way, 13 samples a line, NaN rows between lines."""
    lo = np.floor(g[:, :2].min(axis=0) / spacing) * spacing
    hi = np.ceil(g[:, :2].max(axis=0) / spacing) * spacing
    count = np.minimum(((hi - lo) / spacing).astype(int) + 1, 25)
    xs = np.linspace(lo[0], hi[0], count[0])
    ys = np.linspace(lo[1], hi[1], count[1])
    m = 13  # samples along each grid line (straight on the ground, curved in the image)
    sx, sy = np.linspace(lo[0], hi[0], m), np.linspace(lo[1], hi[1], m)
    gx = np.stack(np.broadcast_arrays(xs[:, None], sy[None, :], h), axis=-1)
    gy = np.stack(np.broadcast_arrays(sx[None, :], ys[:, None], h), axis=-1)
    return np.concatenate(
        [
            np.concatenate([gx, np.full((len(xs), 1, 3), np.nan)], axis=1).reshape(-1, 3),
            np.concatenate([gy, np.full((len(ys), 1, 3), np.nan)], axis=1).reshape(-1, 3),
        ]
    )


def _grid_in_image(
    sc: PushbroomScanner, grid: FloatArray, times: FloatArray
) -> tuple[list[Item], list[tuple[str, str]]]:
    """The image of the ground grid (ground -> image by iteration), the strip of the
    events and their lines; read-out rows on the iterations."""
    n_ev, lp, n = len(times), sc.sensor.line_period, sc.sensor.pixels
    ok = ~np.isnan(grid[:, 0])
    img = sc.ground_to_image(grid[ok], tolerance=1e-6, max_iterations=30)
    # Grabmaier's plan, three fixed iterations, on every fifth point.
    fixed3 = sc.ground_to_image(grid[ok][::5], tolerance=1e-12, max_iterations=3)
    xy = np.full((len(grid), 2), np.nan)
    good = img.converged & img.in_front
    xy[ok] = np.where(good[:, None], np.stack([img.pixel, img.line], axis=-1), np.nan)
    l0, l1 = times[0] / lp, times[-1] / lp
    strip = np.array([[0, l0], [n - 1, l0], [n - 1, l1], [0, l1], [0, l0]])
    ev = np.stack([np.tile([0.0, n - 1.0, np.nan], n_ev), np.repeat(times / lp, 3)], axis=-1)
    items: list[Item] = [
        Polyline(strip, Style(color="#777777", width=1.0), "events"),
        Polyline(xy, GRID_IMAGE, "ground grid"),
        Polyline(ev, Style(color="#d62728", width=1.0), "event lines"),
    ]
    err3 = np.abs(fixed3.line - img.line[::5])[good[::5]]
    rows = [
        (
            "iterations used (max / mean)",
            f"{int(img.iterations.max())} / {float(img.iterations.mean()):.2f}",
        ),
        ("points not converged", f"{int((~img.converged).sum())} of {len(img.line)}"),
        (
            "error after Grabmaier's 3 iterations",
            f"{float(err3.max()):.2e} lines" if err3.size else "no converged point",
        ),
    ]
    return items, rows


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Overview of the imaging events, the image of a ground grid, read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.pushbroom_events import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'image', 'readout']
    """
    m = _model(model_key(params))
    overview = overview_panel(
        params, m.layers, centre=m.centre, size=m.size, title="Line imaging events"
    )
    restitution = tuple(restitution_panel(params, *view) for view in m.restitution)
    return Drawing(
        title="Push-broom scanner: line imaging events",
        panels=(overview, m.image, *restitution, m.readout),
        caption=CAPTION,
    )


@dataclass(frozen=True, eq=False)
class _Model:
    """What the sheet draws that the view does not change (see :func:`_model`)."""

    layers: list[LayerSpec]  # the overview's, in object space
    centre: FloatArray
    size: float
    image: Panel
    restitution: tuple[_RestitutionView, ...]  # none, or what its panel draws
    readout: Panel


@lru_cache(maxsize=8)
def _model(key: tuple[tuple[str, ParamValue], ...]) -> _Model:
    """The events, the ground grid and its image (ground -> image by iteration), the
    restitution and the read-out for the values ``key``
    (:func:`~photogeom.lab.sheets.viewing.model_key`): computed once while only the view
    moves."""
    params = dict(key)
    sc = scanner(params)
    n_ev = int(float(params["events"]))
    t_first, interval = float(params["t_first"]), float(params["interval"])
    times = np.asarray(t_first + interval * np.arange(n_ev), dtype=np.float64)
    lp = sc.sensor.line_period
    h = float(params["ground"])
    X0, G, event_layers = _events(sc, times, h)
    # a ground grid around the imaged area, and its image
    g = G.reshape(-1, 3)
    g = g[~np.isnan(g[:, 0])]
    layers: list[LayerSpec] = []
    image_items: list[Item] = []
    rows: list[tuple[str, str]] = []
    restitution: tuple[_RestitutionView, ...] = ()
    if len(g):
        grid = _ground_grid(g, float(params["grid"]), h)
        layers.append((grid, GRID, "ground grid"))
        image_items, rows = _grid_in_image(sc, grid, times)
        if bool(params["restitution"]):
            view, more = _restitution(params, sc, grid)
            restitution, rows = (view,), rows + more
    else:
        rows.append(("ground", "no ray reaches the ground plane"))
    layers += event_layers
    allg = np.concatenate([g, X0]) if len(g) else X0
    centre = 0.5 * (np.nanmin(allg, axis=0) + np.nanmax(allg, axis=0))
    size = float(np.nanmax(np.nanmax(allg, axis=0) - np.nanmin(allg, axis=0))) * 1.5 + 1.0
    image = Panel(
        key="image",
        title="The ground grid in the image",
        kind="image",
        items=tuple(image_items),
        x_label="pixel",
        y_label="line",
        equal_aspect=True,
    )
    rows = [
        ("events", f"{n_ev}, every {float(params['interval']):g} s"),
        ("ground pixel at nadir (t = 0)", f"{lp * NOMINAL_SPEED:.3f} m"),
        ("speed at t = 0", f"{float(np.linalg.norm(sc.trajectory.velocity_at(0.0))):.1f} m/s"),
        *rows,
    ]
    readout = Panel(
        key="readout",
        title="Read-out",
        kind="readout",
        items=(Table(("quantity", "value"), tuple(rows), title="Imaging events"),),
        frame=False,
    )
    return _Model(layers, centre, size, image, restitution, readout)


SHEET = Sheet(
    name="pushbroom_events",
    title="Push-broom imaging events (polynomial orientation)",
    summary="Line imaging events with flight path and attitude as 2nd-order polynomials.",
    parameters=PARAMETERS,
    draw_function=draw,
    order=55,
)
