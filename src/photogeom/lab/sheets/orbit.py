"""Sheet "orbit": a satellite orbiting a rotating globe (Grabmaier (ITC), sheet
"Orbiting Satellite").

parameters -> orbit (core.orbit: circular, or a real TLE with sgp4) and globe (scenes.globe)
-> swath footprint, sub-satellite track -> view camera overview, map, read-out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import (
    Drawing,
    Item,
    Label,
    Panel,
    Points,
    Polyline,
    Style,
    Table,
    squeeze_breaks,
)
from photogeom.lab.scenes import globe
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import LayerSpec, overview_panel, view_camera, view_parameters
from photogeom.remote_sensing import (
    EARTH_ROTATION_RATE,
    CircularOrbit,
    TLEOrbit,
    inertial_from_earth_fixed,
    latlon_from_xyz,
    sgp4_verification_tles,
    swath_footprint,
)

__all__ = ["SHEET", "TLE_SATELLITES", "draw"]


#: Satellites of sgp4's verification file offered as real orbits (catalogue number ->
#: description): near-circular low orbits.
TLE_SATELLITES = {
    "28057": "sun-synchronous, i = 98.4 deg, 14.35 rev/day",
    "06251": "Delta 1 debris, i = 58.1 deg, 15.56 rev/day",
    "29238": "i = 51.6 deg (like the ISS), 15.74 rev/day",
}

CAPTION = (
    "A satellite on a circular orbit around a spherical, rotating globe (Grabmaier (ITC), "
    "sheet 'Orbiting Satellite'). The "
    "orbit is fixed in space (inertial frame); the globe turns under it at its rotation "
    "speed, so each revolution's ground track lies further west. Time (minutes) moves the "
    "satellite and turns the globe: select it and hold Q. The orbit has a height, an "
    "inclination (the highest latitude the track reaches; above 90 degrees the orbit is "
    "retrograde, like the sun-synchronous orbits of Earth-observation satellites), the "
    "position of the satellite at time zero (argument of latitude, from the ascending "
    "node) and an angular speed (Kepler's law for the height, or your own). A line sensor "
    "looks down with a swath angle across the track; the forward and sideward look angles "
    "tilt it along and across the track. The swath footprint (orange) and the sub-satellite "
    "track (red) are drawn on the globe and on the map. Source 'TLE (sgp4)' flies a real "
    "satellite from sgp4's verification element sets instead: time counts from the "
    "element set's epoch, the globe is sgp4's WGS72 sphere turning with Greenwich sidereal "
    "time, and the orbit, propagated with SGP4, is no longer exactly circular."
)

G_TIME, G_EARTH, G_ORBIT, G_SENSOR, G_SHOW = "time", "globe", "orbit", "sensor", "show"


def _view_params() -> tuple[Parameter, ...]:
    # The view offsets of the shared view group step by 10 m: on a globe we need 100 km. The
    # default view looks down on Europe at t = 0 (Grabmaier's figure 9 shows The Netherlands).
    out = []
    for p in view_parameters(view_kappa=95.0, view_omega=-45.0, view_distance=2.5, view_size=100.0):
        if p.name in ("view_u", "view_v", "view_w"):
            p = replace(
                p,
                unit="km",
                minimum=-50_000.0,
                maximum=50_000.0,
                increment=100.0,
                help="View point M = Earth's centre + (U, V, W), km.",
            )
        out.append(p)
    return tuple(out)


PARAMETERS = (
    Parameter(
        "time",
        "time",
        0.0,
        "min",
        -100_000.0,
        100_000.0,
        1.0,
        group=G_TIME,
        help="Moves the satellite and turns the globe. Hold Q.",
    ),
    Parameter(
        "source",
        "orbit source",
        "circular",
        kind="choice",
        choices=("circular", "TLE (sgp4)"),
        group=G_ORBIT,
    ),
    Parameter(
        "satellite",
        "TLE satellite (sgp4 verification set)",
        "28057",
        kind="choice",
        choices=tuple(TLE_SATELLITES),
        group=G_ORBIT,
        help="; ".join(f"{k}: {v}" for k, v in TLE_SATELLITES.items()),
    ),
    Parameter("earth_radius", "globe radius", 6371.0, "km", 1000.0, 20_000.0, 100.0, group=G_EARTH),
    Parameter(
        "earth_rotation",
        "globe rotation speed",
        0.2507,
        "deg/min",
        -10.0,
        10.0,
        0.05,
        group=G_EARTH,
        help="The Earth: 360 deg per sidereal day = 0.2507 deg/min.",
    ),
    Parameter("height", "orbit height", 700.0, "km", 100.0, 40_000.0, 10.0, group=G_ORBIT),
    Parameter("inclination", "inclination", 98.0, "deg", 0.0, 180.0, 1.0, group=G_ORBIT),
    Parameter(
        "position0",
        "position at time zero (from the node)",
        0.0,
        "deg",
        -180.0,
        180.0,
        5.0,
        group=G_ORBIT,
        wrap=True,
    ),
    Parameter(
        "node",
        "longitude of the ascending node at time zero",
        0.0,
        "deg",
        -180.0,
        180.0,
        5.0,
        group=G_ORBIT,
        wrap=True,
    ),
    Parameter("kepler", "angular speed from Kepler's law", True, kind="bool", group=G_ORBIT),
    Parameter(
        "angular_speed",
        "angular speed (if not Kepler)",
        3.6,
        "deg/min",
        0.01,
        100.0,
        0.1,
        group=G_ORBIT,
    ),
    Parameter("swath", "swath angle", 20.0, "deg", 0.5, 170.0, 1.0, group=G_SENSOR),
    Parameter("forward_look", "forward look angle", 0.0, "deg", -70.0, 70.0, 1.0, group=G_SENSOR),
    Parameter(
        "sideward_look",
        "sideward look angle (right +)",
        0.0,
        "deg",
        -70.0,
        70.0,
        1.0,
        group=G_SENSOR,
    ),
    Parameter(
        "trail", "track shown (before and after now)", 100.0, "min", 1.0, 3000.0, 10.0, group=G_SHOW
    ),
    Parameter("coastlines", "coastlines", True, kind="bool", group=G_SHOW),
    *_view_params(),
)

COAST = Style(color="#2f6f3f", width=1.0)
GRATICULE = Style(color="#9fb6cd", width=0.7)
LIMB = Style(color="#1f4e79", width=1.5)
ORBIT = Style(color="#555555", width=1.2)
ORBIT_HIDDEN = Style(color="#555555", width=0.8, dash="dot", opacity=0.5)
TRACK = Style(color="#d62728", width=2.0)
TRACK_FUTURE = Style(color="#d62728", width=1.2, dash="dash")
SWATH = Style(color="#ff7f0e", width=1.5)
SWATH_NOW = Style(color="#ff7f0e", width=3.0)
RAY = Style(color="#ff7f0e", width=1.0, dash="dash")
SATELLITE = Style(color="#000000", marker="diamond", width=0.0, size=10.0)
SATELLITE_HIDDEN = replace(SATELLITE, opacity=0.35)
SUBPOINT = Style(color="#d62728", marker="circle", width=0.0, size=7.0)


def _orbit(params: Mapping[str, ParamValue]) -> CircularOrbit | TLEOrbit:
    if params["source"] == "TLE (sgp4)":
        line1, line2 = sgp4_verification_tles()[str(params["satellite"])]
        return _tle(line1, line2)
    rate = math.radians(float(params["earth_rotation"])) / 60.0
    speed = None if bool(params["kepler"]) else math.radians(float(params["angular_speed"])) / 60
    return CircularOrbit(
        height=float(params["height"]) * 1e3,
        inclination=math.radians(float(params["inclination"])),
        argument_of_latitude0=math.radians(float(params["position0"])),
        node=math.radians(float(params["node"])),
        angular_speed=speed,
        earth_radius=float(params["earth_radius"]) * 1e3,
        earth_rotation_rate=rate,
    )


_TLE_CACHE: dict[tuple[str, str], TLEOrbit] = {}


def _tle(line1: str, line2: str) -> TLEOrbit:
    key = (line1, line2)
    if key not in _TLE_CACHE:
        _TLE_CACHE[key] = TLEOrbit(line1, line2)
    return _TLE_CACHE[key]


@lru_cache(maxsize=8)
def _globe_lines(radius: float, coast: bool) -> tuple[FloatArray, FloatArray]:
    """Graticule and coastlines (Earth-fixed, metres) for a globe radius, cached."""
    g = globe.graticule(radius, 30.0, samples=49)
    c = globe.coastlines(radius) if coast else np.empty((0, 3))
    return g, c


def _nan_rows(mask: NDArray[np.bool_], points: FloatArray) -> FloatArray:
    return np.where(mask[:, None], np.nan, points)


def _break_dateline(lonlat_deg: FloatArray) -> FloatArray:
    """Insert NaN rows where a (lon, lat) polyline jumps across +-180 degrees."""
    jumps = np.flatnonzero(np.abs(np.diff(lonlat_deg[:, 0])) > 180.0)
    return np.insert(lonlat_deg, jumps + 1, np.nan, axis=0)


def _limb(eye: FloatArray, R: float, samples: int = 181) -> FloatArray:
    """The silhouette of the sphere seen from ``eye``: the circle of points P with
    P . E = R^2 (tangent sight lines)."""
    d2 = float(eye @ eye)
    centre = eye * (R * R / d2)
    rho = R * math.sqrt(max(1.0 - R * R / d2, 0.0))
    e = eye / math.sqrt(d2)
    a = np.cross(e, [0.0, 0.0, 1.0] if abs(e[2]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(e, a)
    ang = np.linspace(0.0, 2.0 * np.pi, samples)
    return centre + rho * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)


def _time_label(here: FloatArray, obstacles: FloatArray, text: str) -> Label:
    """The time label beside the sub-satellite point ``here`` (lat, lon in degrees), where
    it stays clearest of the drawn ``obstacles`` (M, 2) (lon, lat; NaN rows ignored).

    Eight directions around the point at 9, 16 and 24 deg, each with the text running
    away from the point; the text's box (about 5 deg a character, 10 deg high, in the
    map's degrees) is sampled at 15 points and scored by its smallest distance to an
    obstacle vertex, up to 8 deg (clear enough: the nearest such place wins); boxes that
    leave the map score lowest. All candidates in one k-d tree query."""
    pts = obstacles[~np.isnan(obstacles[:, 0])]
    angles = np.tile(np.radians(np.arange(0.0, 360.0, 45.0)), 3)
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    radius = np.repeat([9.0, 16.0, 24.0], 8)
    pos = np.array([here[1], here[0]]) + radius[:, None] * u  # (24, 2) lon, lat
    width = 5.0 * len(text)
    start = np.where(u[:, 0] > 0.3, 0.0, np.where(u[:, 0] < -0.3, -width, -width / 2))
    fx, fy = np.meshgrid(np.linspace(0.0, 1.0, 5), np.array([-5.0, 0.0, 5.0]))
    box = np.stack(
        [pos[:, None, 0] + start[:, None] + width * fx.ravel(), pos[:, None, 1] + fy.ravel()],
        axis=-1,
    )  # (24, 15, 2)
    if len(pts):
        from scipy.spatial import cKDTree  # nearest obstacle vertex of each box sample

        dist = cKDTree(pts).query(box.reshape(-1, 2))[0].reshape(box.shape[:2]).min(axis=1)
    else:
        dist = np.full(len(pos), np.inf)
    outside = (np.abs(box[..., 0]) > 180.0).any(axis=1) | (np.abs(box[..., 1]) > 90.0).any(axis=1)
    score = np.where(outside, -1.0, np.minimum(dist, 8.0))
    k = int(np.argmax(score))  # the first best: nearest, east first
    anchor: Literal["left", "center", "right"] = (
        "left" if u[k, 0] > 0.3 else ("right" if u[k, 0] < -0.3 else "center")
    )
    return Label((float(pos[k, 0]), float(pos[k, 1])), text, anchor=anchor)


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Overview of globe and orbit, the map with the ground track, and a read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.orbit import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve({"coastlines": False})).panels]
    ['overview', 'map', 'readout']
    """
    orbit = _orbit(params)
    try:
        return _draw(params, orbit)
    except DegenerateConfigurationError as exc:
        if not isinstance(orbit, TLEOrbit):
            raise
        # SGP4 gives up far from the epoch (e.g. the modelled orbit has decayed): say so.
        return _out_of_reach(params, orbit, str(exc))


def _out_of_reach(params: Mapping[str, ParamValue], orbit: TLEOrbit, why: str) -> Drawing:
    """The globe alone and a read-out that says why there is no satellite."""
    R = orbit.earth_radius
    t = float(params["time"]) * 60.0
    view = _view_in_metres(params)
    size = 2.3 * (R + 700e3)
    eye = view_camera(view, centre=(0.0, 0.0, 0.0), size=size).projection_centre
    grat_ef, coast_ef = _globe_lines(R, bool(params["coastlines"]))
    angle = float(orbit.earth_angle(t))
    layers: list[LayerSpec] = [
        (
            squeeze_breaks(
                globe.split_front_back(inertial_from_earth_fixed(grat_ef, angle), eye, R)[0]
            ),
            GRATICULE,
            "graticule",
        ),
        (
            squeeze_breaks(
                globe.split_front_back(inertial_from_earth_fixed(coast_ef, angle), eye, R)[0]
            ),
            COAST,
            "coastlines",
        ),
        (_limb(eye, R), LIMB, "globe outline"),
    ]
    overview = overview_panel(
        view, layers, centre=(0.0, 0.0, 0.0), size=size, title="Globe (no satellite at this time)"
    )
    rows = (
        ("satellite", f"{params['satellite']}: not propagated"),
        ("why", why.split(": ", 1)[-1]),
        ("advice", "choose a time closer to the element set's epoch (time 0)"),
    )
    readout = Panel(
        key="readout",
        title="Read-out",
        kind="readout",
        items=(Table(("quantity", "value"), rows, title="Orbit"),),
        frame=False,
    )
    return Drawing(title="Orbiting satellite", panels=(overview, readout), caption=CAPTION)


def _view_in_metres(params: Mapping[str, ParamValue]) -> dict[str, ParamValue]:
    """The parameters with the view point (U, V, W) from km to metres."""
    view = {**params}
    for k in ("view_u", "view_v", "view_w"):
        view[k] = float(params[k]) * 1e3
    return view


@dataclass(frozen=True)
class _Pass:
    """The satellite at time ``t`` (s), its orbit ring, track and swath around it."""

    orbit: CircularOrbit | TLEOrbit
    t: float
    past: FloatArray  # (K,) times of the trail before t, s
    future: FloatArray  # (K,) times of the trail after t, s
    angle_now: float  # the Earth's rotation angle at t, rad
    sat: FloatArray  # (3,) satellite, inertial, m
    ring: FloatArray  # (121, 3) one revolution around t, inertial, m
    track_ef: FloatArray  # (K, 3) sub-satellite track of the past, Earth-fixed, m
    edges_ef: FloatArray  # (M, 2, 3) the swath's edges over the past, Earth-fixed, m
    line_ef: FloatArray  # (1, 21, 3) the line imaged at t, Earth-fixed, m
    line_hit: NDArray[np.bool_]  # (1, 21) which rays of that line meet the Earth


def _pass(params: Mapping[str, ParamValue], orbit: CircularOrbit | TLEOrbit) -> _Pass:
    t = float(params["time"]) * 60.0
    trail = float(params["trail"]) * 60.0
    period = orbit.period
    n_trail = int(min(max(60, 200 * trail / period), 400))
    past = np.linspace(t - trail, t, n_trail)
    future = np.linspace(t, t + trail, n_trail)
    fwd = math.radians(float(params["forward_look"]))
    side = math.radians(float(params["sideward_look"]))
    swath = math.radians(float(params["swath"]))
    sat = orbit.position_inertial(np.array([t]))[0]
    ring = orbit.position_inertial(t + np.linspace(-0.5, 0.5, 121) * period)
    edges_ef, _ = swath_footprint(orbit, past[:: max(1, n_trail // 100)], fwd, side, swath, 2)
    line_ef, line_hit = swath_footprint(orbit, np.array([t]), fwd, side, swath, 21)
    return _Pass(
        orbit,
        t,
        past,
        future,
        float(orbit.earth_angle(t)),
        sat,
        ring,
        orbit.ground_track(past),
        edges_ef,
        line_ef,
        line_hit,
    )


def _swath_edges(s: _Pass) -> FloatArray:
    """Left and right edge of the swath footprint, joined by a NaN break."""
    return np.concatenate([s.edges_ef[:, 0], np.full((1, 3), np.nan), s.edges_ef[:, -1]])


def _overview(params: Mapping[str, ParamValue], s: _Pass) -> Panel:
    """The globe and the orbit in the inertial frame at time t."""
    orbit, sat, angle_now = s.orbit, s.sat, s.angle_now
    R = orbit.earth_radius
    size = 2.3 * float(np.linalg.norm(sat))  # the orbit fills most of the panel
    centre = (0.0, 0.0, 0.0)
    view = _view_in_metres(params)
    eye = view_camera(view, centre=centre, size=size).projection_centre

    def on_globe(ef: FloatArray) -> FloatArray:
        front, _ = globe.split_front_back(inertial_from_earth_fixed(ef, angle_now), eye, R)
        return squeeze_breaks(front)  # the far side's runs of NaN rows as one break

    grat_ef, coast_ef = _globe_lines(R, bool(params["coastlines"]))
    layers: list[LayerSpec] = [(on_globe(grat_ef), GRATICULE, "graticule")]
    if bool(params["coastlines"]):
        layers.append((on_globe(coast_ef), COAST, "coastlines"))
    layers.append((_limb(eye, R), LIMB, "globe outline"))
    hidden = globe.occluded_by_sphere(s.ring, eye, R)
    layers.append((squeeze_breaks(_nan_rows(hidden, s.ring)), ORBIT, "orbit"))
    layers.append((squeeze_breaks(_nan_rows(~hidden, s.ring)), ORBIT_HIDDEN, "orbit (hidden)"))
    layers.append((on_globe(s.track_ef), TRACK, "sub-satellite track"))
    layers.append((on_globe(_swath_edges(s)), SWATH, "swath footprint"))
    now_in = inertial_from_earth_fixed(s.line_ef[0], angle_now)
    layers.append((globe.split_front_back(now_in, eye, R)[0], SWATH_NOW, "imaged line"))
    ends = now_in[[0, -1]]
    sub_now = inertial_from_earth_fixed(orbit.ground_track(np.array([s.t]))[0], angle_now)
    gap1 = [np.nan] * 3
    rays = np.array([sat, ends[0], gap1, sat, ends[1], gap1, sat, sub_now])
    layers.append((rays, RAY, "extreme rays and nadir"))
    # Both satellite layers and the sub-satellite point are there at every time, a point
    # hidden as a NaN row: a held key keeps the frame's structure (lab.js's direct path).
    points = np.stack([sat, sub_now])
    behind = globe.occluded_by_sphere(points, eye, R)
    layers.append((_nan_rows(behind[:1], points[:1]), SATELLITE, "satellite"))
    layers.append((_nan_rows(~behind[:1], points[:1]), SATELLITE_HIDDEN, "satellite (behind)"))
    layers.append((_nan_rows(behind[1:], points[1:]), SUBPOINT, "sub-satellite point"))
    return overview_panel(
        view, layers, centre=centre, size=size, title="Globe and orbit (inertial frame)"
    )


def _lonlat(ef: FloatArray) -> FloatArray:
    """Earth-fixed points (N, 3) as (longitude, latitude) in degrees, broken at the
    dateline; NaN rows stay NaN."""
    ok = ~np.isnan(ef[:, 0])
    out = np.full((len(ef), 2), np.nan)
    ll = latlon_from_xyz(ef[ok])
    out[ok] = np.rad2deg(ll[:, ::-1])
    return _break_dateline(out)


def _map(coastlines: bool, s: _Pass) -> Panel:
    """The ground track, swath and sub-satellite point on a longitude-latitude map."""
    map_items: list[Item] = []
    grat = np.arange(-180.0, 181.0, 30.0)
    glines = [np.array([[x, -90.0], [x, 90.0], [np.nan, np.nan]]) for x in grat]
    glines += [np.array([[-180.0, y], [180.0, y], [np.nan, np.nan]]) for y in grat[2:-2]]
    map_items.append(Polyline(np.concatenate(glines), GRATICULE, "graticule"))
    if coastlines:
        coast = np.rad2deg(globe.coastlines_latlon()[:, ::-1])
        map_items.append(Polyline(coast, COAST, "coastlines"))
    map_items.append(Polyline(_lonlat(s.track_ef), TRACK, "ground track (past)"))
    map_items.append(
        Polyline(_lonlat(s.orbit.ground_track(s.future)), TRACK_FUTURE, "ground track (to come)")
    )
    map_items.append(Polyline(_lonlat(_swath_edges(s)), SWATH, "swath"))
    map_items.append(Polyline(_lonlat(s.line_ef[0]), SWATH_NOW, "imaged line"))
    sub_ll = np.rad2deg(s.orbit.subsatellite_point(np.array([s.t]))[0])
    map_items.append(Points(np.array([[sub_ll[1], sub_ll[0]]]), SUBPOINT, "sub-satellite point"))
    drawn = np.concatenate(
        [it.points for it in map_items[2 if coastlines else 1 :] if isinstance(it, Polyline)]
    )
    map_items.append(_time_label(sub_ll, drawn, f"t = {s.t / 60:.0f} min"))
    return Panel(
        key="map",
        title="Ground track (longitude, spherical latitude)",
        kind="map",
        items=tuple(map_items),
        x_label="longitude [deg]",
        y_label="latitude [deg]",
        x_range=(-180.0, 180.0),
        y_range=(-90.0, 90.0),
    )


def _readout(params: Mapping[str, ParamValue], s: _Pass) -> Panel:
    """Period, radius, speed, inclination, sub-satellite point, swath width."""
    orbit, t, sat = s.orbit, s.t, s.sat
    R, period = orbit.earth_radius, orbit.period
    v = float(np.linalg.norm(orbit.velocity_inertial(np.array([t]))[0]))
    a = float(np.linalg.norm(sat))
    sub_ll = np.rad2deg(orbit.subsatellite_point(np.array([t]))[0])
    rows: list[tuple[str, str]] = []
    if isinstance(orbit, TLEOrbit):
        rows.append(
            ("satellite", f"{params['satellite']} ({TLE_SATELLITES[str(params['satellite'])]})")
        )
        rows.append(("epoch (JD, UTC)", f"{orbit.epoch_jd:.5f}"))
        rows.append(("height now", f"{(a - R) / 1e3:,.1f} km"))
    rows += [
        ("period", f"{period / 60:.2f} min"),
        ("orbit radius", f"{a / 1e3:,.1f} km"),
        ("orbital speed", f"{v / 1e3:.3f} km/s"),
        ("inclination", f"{math.degrees(orbit.inclination):.2f} deg"),
        ("sub-satellite point", f"{sub_ll[0]:.2f} N, {sub_ll[1]:.2f} E"),
        ("globe rotation since t = 0", f"{math.degrees(s.angle_now) % 360:.2f} deg"),
        ("revolutions per day", f"{86400 / period:.3f}"),
        ("shift west per revolution", f"{math.degrees(_rate(orbit) * period):.2f} deg"),
    ]
    if bool(s.line_hit[0, 0] and s.line_hit[0, -1]):
        p, q = s.line_ef[0, 0], s.line_ef[0, -1]
        width = R * math.acos(min(1.0, float(p @ q) / (R * R)))
        rows.append(("swath width on the ground", f"{width / 1e3:,.1f} km"))
    else:
        rows.append(("swath width on the ground", "the swath reaches beyond the horizon"))
    return Panel(
        key="readout",
        title="Read-out",
        kind="readout",
        items=(Table(("quantity", "value"), tuple(rows), title="Orbit"),),
        frame=False,
    )


def _draw(params: Mapping[str, ParamValue], orbit: CircularOrbit | TLEOrbit) -> Drawing:
    s = _pass(params, orbit)
    panels = (_overview(params, s), _map(bool(params["coastlines"]), s), _readout(params, s))
    return Drawing(title="Orbiting satellite", panels=panels, caption=CAPTION)


def _rate(orbit: CircularOrbit | TLEOrbit) -> float:
    if isinstance(orbit, CircularOrbit):
        return orbit.earth_rotation_rate
    return EARTH_ROTATION_RATE


SHEET = Sheet(
    name="orbit",
    title="Orbiting satellite",
    summary="A satellite over a rotating globe: orbit, swath footprint, ground track.",
    parameters=PARAMETERS,
    draw_function=draw,
    order=70,
)
