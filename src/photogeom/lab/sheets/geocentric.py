"""Sheet "geocentric": local and geocentric coordinates (Grabmaier (ITC), sheet "Local and global
coordinates").

parameters -> scene (globe graticule, geocentric axes, local meridian, local east-north-up
axes and a horizontal square about the local origin) -> view camera -> Drawing.

As in Grabmaier's sheet, the geocentric axes are 10 % longer than the globe's radius and the local
axes are as long as the sides of the square. Beyond that sheet: the sphere can be replaced by
an ellipsoid of revolution (WGS84's flattening, exaggerated for teaching), on which the
local "up" is the ellipsoid normal at the geodetic latitude and does not pass through the
centre (the normal is drawn down to the polar axis: its length is the prime-vertical radius
N); and a read-out gives the origin's geodetic and geocentric coordinates on the real
WGS84 ellipsoid (:mod:`photogeom.geodesy`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from functools import cache, lru_cache

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.geodesy import WGS84, Ellipsoid, enu_rotation, geodetic_to_ecef
from photogeom.lab.drawing import Drawing, Item, Label, Panel, Style, Table, squeeze_breaks
from photogeom.lab.scenes.globe import coastlines, graticule, meridian, split_front_back
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import (
    VIEW_NAMES,
    LayerSpec,
    overview_panel,
    view_camera,
    view_parameters,
)

__all__ = ["SHEET", "draw", "local_frame"]

NAN3 = np.full((1, 3), np.nan)
AXIS_COLORS = {"east": "#d62728", "north": "#2ca02c", "up": "#1f77b4"}

CAPTION = (
    "A geocentric (earth-centred, earth-fixed) Cartesian system X, Y, Z — origin at the "
    "centre, Z to the north pole, X to longitude 0 on the equator — and a local system at a "
    "point of the surface: east, north and up, with a horizontal square about the local "
    "origin (Grabmaier (ITC), sheet 'Local and global coordinates'). The geocentric axes are "
    "10 % longer than the radius, the local axes as long as the square's sides; the local "
    "meridian is drawn in red. Move the origin with longitude and latitude and watch the "
    "local system turn: up follows the radius on a sphere. Switch on the ellipsoid (flattening "
    "exaggerated) to see that the local up is the ellipsoid normal, which meets the polar "
    "axis below the centre (northern hemisphere) at the distance N, the prime-vertical "
    "radius; the read-out gives the coordinates on the real WGS84 ellipsoid."
)


def _ellipsoid(params: Mapping[str, ParamValue]) -> Ellipsoid:
    radius = 1000.0 * float(params["radius"])
    if not bool(params["ellipsoid"]):
        return Ellipsoid(radius, 0.0, f"sphere, R = {radius / 1000:g} km")
    f = min(WGS84.flattening * float(params["exaggeration"]), 0.5)
    return Ellipsoid(radius, f, f"WGS84 shape, flattening x {float(params['exaggeration']):g}")


def local_frame(params: Mapping[str, ParamValue]) -> tuple[FloatArray, FloatArray, Ellipsoid]:
    """The local origin (ECEF, metres, shape (3,)) and its east, north, up rows (3, 3).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.geocentric import local_frame
    >>> origin, axes, ellipsoid = local_frame(get_sheet("geocentric").resolve())
    >>> axes.round(3)  # rows: east, north, up
    array([[-0.5  ,  0.866,  0.   ],
           [-0.663, -0.383,  0.643],
           [ 0.557,  0.321,  0.766]])
    >>> ellipsoid.name
    'sphere, R = 6371 km'
    """
    ell = _ellipsoid(params)
    origin = np.array(
        [math.radians(float(params["latitude"])), math.radians(float(params["longitude"])), 0.0]
    )
    return geodetic_to_ecef(origin, ell), enu_rotation(origin), ell


@cache
def _unit_graticule() -> FloatArray:
    """The graticule on the unit sphere, built once (the radius scales it: a cache keyed
    by the radius would grow with every distinct radius asked)."""
    return graticule(1.0, 30.0, 73)


@cache
def _unit_coast() -> FloatArray:
    """The coastlines on the unit sphere, built once."""
    return coastlines(1.0)


def _graticule(radius: float) -> FloatArray:
    return radius * _unit_graticule()


def _coast(radius: float) -> FloatArray:
    return radius * _unit_coast()


@lru_cache(maxsize=16)  # (a, f, lon) follow the parameters: a few recent ones
def _meridian_ellipse(a: float, f: float, lon: float) -> FloatArray:
    """The meridian ellipse at longitude ``lon`` as a closed polyline (N, 3)."""
    ell = Ellipsoid(a, f)
    half = ell.meridian(91)
    ring = np.concatenate([half, half[-2::-1] * np.array([-1.0, 1.0])])
    return np.stack([ring[:, 0] * math.cos(lon), ring[:, 0] * math.sin(lon), ring[:, 1]], -1)


def _segments(*pairs: tuple[FloatArray, FloatArray]) -> FloatArray:
    parts = []
    for a, b in pairs:
        parts += [a[None], b[None], NAN3]
    return np.concatenate(parts[:-1])


def _front_back(
    lines: FloatArray, eye: FloatArray, radius: float, style: Style, name: str
) -> list[LayerSpec]:
    front, back = (squeeze_breaks(p) for p in split_front_back(lines, eye, radius))
    hidden = replace(style, dash="dot", opacity=0.45, width=max(0.6, style.width * 0.6))
    return [(front, style, name), (back, hidden, f"{name} (hidden)")]


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The globe with both coordinate systems, and the read-out of the origin.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.geocentric import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'readout']
    """
    radius = 1000.0 * float(params["radius"])
    side = 1000.0 * float(params["square"])
    size = 2.2 * radius
    cam = view_camera(params, centre=(0.0, 0.0, 0.0), size=size)
    eye = cam.projection_centre
    origin, axes, ell = local_frame(params)
    title = "Geocentric and local coordinates"
    layers = _globe_layers(params, eye, radius, origin, axes, ell)
    layers += _frame_layers(radius, side, origin, axes)
    coast = bool(params["coastlines"])
    if bool(params["anaglyph"]):  # each eye's lines joined into one: all layers at once
        layers = _static_layers(coast, eye, radius) + layers
        panel = overview_panel(params, layers, centre=(0.0, 0.0, 0.0), size=size, title=title)
    else:  # the graticule and coastlines as the view sees them, kept while the origin moves
        view = tuple(sorted((k, v) for k, v in params.items() if k in VIEW_NAMES))
        static = _static_items(radius, coast, view)
        panel = overview_panel(params, layers, centre=(0.0, 0.0, 0.0), size=size, title=title)
        panel = replace(panel, items=(*static, *panel.items))
    if not bool(params["anaglyph"]):
        panel = replace(panel, items=(*panel.items, *_axis_labels(cam, radius, side, origin, axes)))
    readout = Panel(
        key="readout", title="Origin", kind="readout", items=(_readout(params, ell),), frame=False
    )
    return Drawing(
        title="Local and geocentric coordinates", panels=(panel, readout), caption=CAPTION
    )


def _static_layers(coast: bool, eye: FloatArray, radius: float) -> list[LayerSpec]:
    """Graticule and coastlines (front solid, back dotted): they do not move with the
    origin."""
    layers = _front_back(
        _graticule(radius), eye, radius, Style(color="#8ea3b8", width=0.8), "graticule"
    )
    if coast:
        layers += _front_back(
            _coast(radius), eye, radius, Style(color="#6b8e23", width=0.9), "coastlines"
        )
    return layers


@lru_cache(maxsize=8)
def _static_items(
    radius: float, coast: bool, view: tuple[tuple[str, ParamValue], ...]
) -> tuple[Item, ...]:
    """The items of :func:`_static_layers` as the view camera of the values ``view``
    sees them (computed once while only the origin moves)."""
    params = dict(view)
    size = 2.2 * radius
    eye = view_camera(params, centre=(0.0, 0.0, 0.0), size=size).projection_centre
    layers = _static_layers(coast, eye, radius)
    return overview_panel(params, layers, centre=(0.0, 0.0, 0.0), size=size).items


def _globe_layers(
    params: Mapping[str, ParamValue],
    eye: FloatArray,
    radius: float,
    origin: FloatArray,
    axes: FloatArray,
    ell: Ellipsoid,
) -> list[LayerSpec]:
    """The local meridian (front solid, back dotted); the ellipsoid's meridian and the
    normal N; the geocentric radius to the origin."""
    lon = math.radians(float(params["longitude"]))
    layers: list[LayerSpec] = []
    layers += _front_back(
        meridian(lon, radius, 91), eye, radius, Style(color="#d62728", width=2.0), "local meridian"
    )
    if ell.flattening > 0:
        rings = _meridian_ellipse(radius, ell.flattening, lon)
        layers.append((rings, Style(color="#ff7f0e", width=1.6), "ellipsoid meridian"))
        # the normal from the origin to the polar axis (length N) and the geocentric radius
        n = ell.semi_major_axis / math.sqrt(
            1 - ell.eccentricity_squared * math.sin(math.radians(float(params["latitude"]))) ** 2
        )
        foot = origin - n * axes[2]
        layers.append(
            (
                _segments((origin, foot)),
                Style(color="#1f77b4", width=1.2, dash="dash"),
                "normal (N)",
            )
        )
    layers.append(
        (_segments((np.zeros(3), origin)), Style(color="#555555", width=1.0, dash="dash"), "radius")
    )
    return layers


def _frame_layers(
    radius: float, side: float, origin: FloatArray, axes: FloatArray
) -> list[LayerSpec]:
    """The geocentric axes, the local east-north-up axes, the square and the origin."""
    layers: list[LayerSpec] = []
    # geocentric axes, 10 % longer than the radius: inside the globe dotted, outside solid
    unit = np.eye(3)
    inside = _segments(*((np.zeros(3), radius * u) for u in unit))
    outside = _segments(*((radius * u, 1.1 * radius * u) for u in unit))
    axis_style = Style(color="#222222", width=2.0)
    layers.append((inside, replace(axis_style, dash="dot", width=1.0), "geocentric axes inside"))
    layers.append((outside, axis_style, "geocentric axes"))

    # local east-north-up axes as long as the square's sides, and the square about the origin
    for row, name in zip(axes, ("east", "north", "up"), strict=True):
        layers.append(
            (
                _segments((origin, origin + side * row)),
                Style(color=AXIS_COLORS[name], width=2.5),
                name,
            )
        )
    e, nn = 0.5 * side * axes[0], 0.5 * side * axes[1]
    square = np.stack(
        [origin - e - nn, origin + e - nn, origin + e + nn, origin - e + nn, origin - e - nn]
    )
    layers.append(
        (
            square,
            Style(color="#9467bd", width=2.0, fill="rgba(148,103,189,0.25)"),
            "horizontal square",
        )
    )
    layers.append(
        (origin[None], Style(color="#9467bd", marker="circle", width=0.0, size=8), "local origin")
    )
    return layers


def _axis_labels(
    cam: FrameCamera, radius: float, side: float, origin: FloatArray, axes: FloatArray
) -> tuple[Label, ...]:
    """X, Y, Z and E, N, U at the tips of the axes, where they are in front of the view."""
    tips = np.concatenate([1.16 * radius * np.eye(3), origin + 1.15 * side * axes])
    xy = cam.project(tips)
    names = ("X", "Y", "Z", "E", "N", "U")
    colors = ("#222222",) * 3 + tuple(AXIS_COLORS.values())
    return tuple(
        Label((float(p[0]), float(p[1])), t, Style(color=c, size=13.0), anchor="center")
        for p, t, c in zip(xy, names, colors, strict=True)
        if cam.depth(tips[names.index(t)][None])[0] > 0
    )


def _readout(params: Mapping[str, ParamValue], drawn: Ellipsoid) -> Table:
    lat_deg, lon_deg = float(params["latitude"]), float(params["longitude"])
    lat = math.radians(lat_deg)
    geo = np.array([lat, math.radians(lon_deg), 0.0])
    x, y, z = geodetic_to_ecef(geo, WGS84)
    psi = math.degrees(math.atan2(z, math.hypot(x, y)))
    n = WGS84.semi_major_axis / math.sqrt(1 - WGS84.eccentricity_squared * math.sin(lat) ** 2)
    rows = (
        ("geodetic lat, lon, h", f"{lat_deg:.4f} deg, {lon_deg:.4f} deg, 0 m"),
        ("ECEF X (WGS84)", f"{x:,.3f} m"),
        ("ECEF Y", f"{y:,.3f} m"),
        ("ECEF Z", f"{z:,.3f} m"),
        ("geocentric latitude", f"{psi:.4f} deg"),
        ("geodetic - geocentric", f"{(lat_deg - psi) * 60:.3f} arcmin"),
        ("distance from centre", f"{math.sqrt(x * x + y * y + z * z):,.1f} m"),
        ("prime-vertical radius N", f"{n:,.1f} m"),
        ("drawn", drawn.name),
    )
    return Table(columns=("origin", "value"), rows=rows, title="Local origin")


SHEET = Sheet(
    name="geocentric",
    title="Local and geocentric coordinates",
    summary="Globe, geocentric axes, local meridian and east-north-up system with its square.",
    parameters=(
        Parameter(
            "radius", "globe size (radius)", 6371.0, "km", 100.0, 50000.0, 100.0, group="globe"
        ),
        Parameter(
            "longitude",
            "longitude of the origin",
            30.0,
            "deg",
            -180.0,
            180.0,
            5.0,
            group="globe",
            wrap=True,
        ),
        Parameter(
            "latitude", "latitude of the origin", 50.0, "deg", -90.0, 90.0, 5.0, group="globe"
        ),
        Parameter(
            "square",
            "side of the square",
            2500.0,
            "km",
            10.0,
            20000.0,
            100.0,
            group="globe",
            help="Also the length of the local axes.",
        ),
        Parameter(
            "coastlines",
            "coastlines",
            False,
            kind="bool",
            group="globe",
            help="From global-land-mask; the first use takes about 2 s.",
        ),
        Parameter(
            "ellipsoid", "ellipsoid instead of sphere", False, kind="bool", group="ellipsoid"
        ),
        Parameter(
            "exaggeration",
            "flattening exaggeration",
            30.0,
            "x",
            1.0,
            150.0,
            5.0,
            group="ellipsoid",
            help="WGS84's f = 1/298.26 times this (at most 0.5).",
        ),
        *view_parameters(view_kappa=140.0, view_omega=-25.0, view_distance=3.0, view_size=110.0),
    ),
    draw_function=draw,
    order=76,
)
