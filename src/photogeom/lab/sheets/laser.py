"""Sheet "laser": a laser beam deflected by a rotating polygon mirror (Grabmaier (ITC), sheet
"Laser Scanning").

parameters -> mirror, beam (core.laser: active facet by clipping, reflection) -> side view,
ground plan, read-out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.lab.drawing import (
    Drawing,
    Item,
    Label,
    Panel,
    Points,
    Polyline,
    Style,
    Table,
    join_polylines,
)
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.remote_sensing import PolygonMirror, beam_to_ground, hit_mirror

__all__ = ["SHEET", "draw"]

CAPTION = (
    "A laser beam deflected by a rotating regular polygon mirror (Grabmaier (ITC), sheet 'Laser "
    "Scanning'). The geometry "
    "modelled: the beam lies in the plane of rotation of the mirror, and each facet is a "
    "plane mirror, so the angle of reflection equals the angle of incidence and turning "
    "the mirror by an angle turns the reflected beam by twice that angle - one facet sweeps "
    "the beam over 720/n degrees. The active facet (red) is found from the polygon and the "
    "beam line: the beam meets the facet through which it enters the polygon, so the "
    "reflection point always lies on that facet, also right after you change the number of "
    "facets. When the next facet enters the beam the spot jumps back: a polygon scanner "
    "draws parallel scan lines, all in one direction (see the ground plan, where the "
    "platform moves forward while the mirror turns). Select 'step' and hold Q to turn the "
    "mirror; 'steps per facet' sets the speed (3 fast to 30 slow). Distances are at model "
    "scale (metres); real scanners fly hundreds of metres high with the same angles."
)

G_MIRROR, G_BEAM, G_SCAN = "mirror", "beam", "scan"

PARAMETERS = (
    Parameter(
        "step",
        "step (mirror rotation)",
        40.0,
        "steps",
        0.0,
        1e6,
        1.0,
        kind="int",
        group=G_MIRROR,
        help="Each step turns the mirror by 360 / (facets x steps per "
        "facet) degrees. Hold Q to rotate.",
    ),
    Parameter("facets", "number of facets", 6.0, "", 3.0, 20.0, 1.0, kind="int", group=G_MIRROR),
    Parameter(
        "steps_per_facet",
        "steps per facet (speed)",
        12.0,
        "",
        3.0,
        30.0,
        1.0,
        kind="int",
        group=G_MIRROR,
        help="30: slow motion, 3: fast.",
    ),
    Parameter(
        "radius", "mirror radius (centre to corner)", 0.15, "m", 0.02, 0.5, 0.01, group=G_MIRROR
    ),
    Parameter(
        "beam_offset",
        "beam height above the mirror axis",
        -0.06,
        "m",
        -0.5,
        0.5,
        0.005,
        group=G_BEAM,
        help="Where the incoming horizontal beam passes the axis.",
    ),
    Parameter("beam_angle", "beam inclination (up +)", 0.0, "deg", -60.0, 60.0, 1.0, group=G_BEAM),
    Parameter(
        "source_distance",
        "source distance left of the axis",
        0.5,
        "m",
        0.1,
        5.0,
        0.05,
        group=G_BEAM,
        help="Kept outside the mirror (at least 1.1 x its radius plus the beam height).",
    ),
    Parameter("height", "mirror height above the ground", 0.8, "m", 0.2, 100.0, 0.1, group=G_SCAN),
    Parameter(
        "advance",
        "platform advance per facet",
        0.08,
        "m",
        0.0,
        2.0,
        0.01,
        group=G_SCAN,
        help="Forward motion while one facet sweeps: the spacing of the scan lines on the ground.",
    ),
    Parameter(
        "history", "facets traced on the ground", 5.0, "", 1.0, 40.0, 1.0, kind="int", group=G_SCAN
    ),
)

GREY = Style(color="#9a9a9a", width=1.2)
MIRROR = Style(color="#1f4e79", width=2.0, fill="rgba(31,78,121,0.12)")
ACTIVE = Style(color="#d62728", width=4.0)
BEAM_IN = Style(color="#2ca02c", width=2.0)
BEAM_OUT = Style(color="#d62728", width=1.5)
NORMAL = Style(color="#555555", width=1.0, dash="dash")
GROUND = Style(color="#6b8e23", width=2.0)
TRACE = Style(color="#ff7f0e", width=3.0)
TRACE_OLD = Style(color="#ff7f0e", width=1.5, opacity=0.6)
SPOT = Style(color="#d62728", marker="circle", width=0.0, size=9.0)
SOURCE = Style(color="#2ca02c", marker="square", width=0.0, size=9.0)


@dataclass(frozen=True)
class _Scan:
    """The mirror, the beam and where it falls now and over the traced history."""

    n: int  # facets
    per: int  # steps per facet
    k_hist: int  # steps traced
    mirror: PolygonMirror
    H: float  # mirror height above the ground, m
    source: FloatArray  # (2,) laser source, m
    beam: FloatArray  # (2,) unit direction of the incoming beam
    theta: float  # mirror rotation, rad
    hit: Any  # the beam on the mirror now (hit_mirror)
    spot: FloatArray  # (2,) laser spot on the ground
    on_ground: bool
    steps: FloatArray  # (K,) the traced steps
    hits: Any  # the beam on the mirror at every traced step
    spots: FloatArray  # (K, 2) their spots
    ok: NDArray[np.bool_]  # (K,) which spots reach the ground


#: A spot farther from the nadir than this many mirror heights counts as no return: the
#: beam runs within 0.6 degrees of the horizon (a spot 10^14 m away at a grazing step).
MAX_SPOT_RANGE = 100.0


def _returns(spots: FloatArray, H: float) -> Any:
    """Whether each spot (a (2,) or (K, 2) array, y across, z) lies within
    :data:`MAX_SPOT_RANGE` heights of the nadir."""
    return np.abs(np.asarray(spots)[..., 0]) <= MAX_SPOT_RANGE * H


def _scan(params: Mapping[str, ParamValue]) -> _Scan:
    n = int(float(params["facets"]))
    per = int(float(params["steps_per_facet"]))
    step = float(params["step"])
    mirror = PolygonMirror(n, float(params["radius"]))
    H = float(params["height"])
    angle = math.radians(float(params["beam_angle"]))
    beam = np.array([math.cos(angle), math.sin(angle)])
    # The source lies on the beam line that passes the axis at height beam_offset.
    through = np.array([0.0, float(params["beam_offset"])])
    # Keep the source outside the mirror: more than its circumradius from the axis.
    dist = float(params["source_distance"]) / max(beam[0], 1e-9)
    dist = max(dist, 1.1 * (mirror.radius + abs(through[1])))
    source = through - dist * beam
    dtheta = mirror.facet_angle / per
    theta = step * dtheta
    hit = hit_mirror(mirror, theta, source, beam)
    spot, on_ground = beam_to_ground(hit, -H)
    on_ground = on_ground and _returns(spot, H)
    # The history: every step of the last `history` facets, and where each spot fell.
    k_hist = int(float(params["history"])) * per
    steps = step - np.arange(k_hist, -1, -1, dtype=np.float64)
    steps = steps[steps >= 0]
    hits = hit_mirror(mirror, steps * dtheta, source, beam)
    spots, ok = beam_to_ground(hits, -H)
    ok = ok & _returns(spots, H)
    return _Scan(
        n,
        per,
        k_hist,
        mirror,
        H,
        source,
        beam,
        theta,
        hit,
        spot,
        bool(on_ground),
        steps,
        hits,
        spots,
        ok,
    )


def _side_panel(s: _Scan, source_distance: float) -> Panel:
    """Side view in the plane of rotation (y across track, z up)."""
    H, ground_z, hit, source = s.H, -s.H, s.hit, s.source
    items: list[Item] = [
        Polyline(
            np.array([[-2.0 * H - 1.0, ground_z], [2.0 * H + 1.0, ground_z]]), GROUND, "ground"
        ),
        Polyline(s.mirror.outline(s.theta), MIRROR, "polygon mirror"),
        Points(source[None], SOURCE, "laser source"),
    ]
    reach = 3.0 * H + source_distance
    # The same items in every frame (a missing one as a gap), so that a held key only
    # moves coordinates and the lab's fast path draws the frame.
    gap = np.full((2, 2), np.nan)
    if bool(hit.hit):
        f = int(hit.facet)
        v = s.mirror.vertices(s.theta)
        facet, beam_in = np.stack([v[f], v[(f + 1) % s.n]]), np.stack([source, hit.point])
        end = s.spot if s.on_ground else hit.point + reach * hit.reflected
        beam_out = np.stack([hit.point, end])
        normal = np.stack([hit.point, hit.point + 0.6 * s.mirror.radius * hit.normal])
    else:
        beam_in = np.stack([source, source + reach * s.beam])
        facet, beam_out, normal = gap, gap, gap
    items.append(Polyline(facet, ACTIVE, "active facet"))
    items.append(Polyline(beam_in, BEAM_IN, "incoming beam"))
    items.append(Polyline(beam_out, BEAM_OUT, "reflected beam"))
    items.append(Polyline(normal, NORMAL, "facet normal"))
    # The current facet's sweep so far: the run of steps since the facet last changed.
    other = np.flatnonzero(s.hits.facet != s.hits.facet[-1])
    start = int(other[-1]) + 1 if other.size else 0
    trace = np.where(s.ok[:, None], s.spots, np.nan)[start:]
    items.append(Polyline(trace, TRACE, "scan line (this facet)"))
    spot = s.spot if s.on_ground else np.full(2, np.nan)
    items.append(Points(spot[None], SPOT, "laser spot"))
    return Panel(
        key="side",
        title="In the plane of rotation (across track)",
        kind="plot",
        items=tuple(items),
        x_label="y across track [m]",
        y_label="z [m]",
        equal_aspect=True,
        x_range=(-max(1.2 * H, 0.6), max(1.2 * H, 0.6)),
        y_range=(ground_z - 0.1 * H, max(0.3 * H, 2.0 * s.mirror.radius, source[1] + 0.1)),
    )


def _plan_panel(s: _Scan, advance: float) -> Panel:
    """Ground plan of the scan lines (y across, x along track), drawn as the platform
    sees them: x from the platform's nadir, so the axes stay while the mirror turns and
    the scan lines fall behind."""
    adv = max(advance, 1e-3)
    per, k_hist = s.per, s.k_hist
    x_along = s.steps / per * adv
    x_back = x_along - float(x_along[-1])  # 0 at the platform now, negative behind it
    plan_pts = np.stack([s.spots[:, 0], x_back], axis=-1)
    # Break the polyline where the facet changes (the jump back) or the beam misses.
    breaks = np.concatenate([[False], np.diff(s.hits.facet) != 0])
    plan_pts = np.where(s.ok[:, None], plan_pts, np.nan)
    parts: list[ArrayLike] = list(np.split(plan_pts, np.flatnonzero(breaks)))
    behind = k_hist / per * adv
    spot = [s.spot[0], 0.0] if s.on_ground else [np.nan, np.nan]
    ymax = max(1.2 * s.H, 0.6)
    plan_items: list[Item] = [
        Polyline(
            np.array([[0.0, -behind], [0.0, 0.0]]),
            Style(color="#555555", width=0.8, dash="dot"),
            "nadir track",
        ),
        Polyline(join_polylines(parts), TRACE_OLD, "scan lines"),
        Points(np.array([spot]), SPOT, "laser spot"),
        Label((-ymax * 0.95, 0.0), "flight direction ↑", anchor="left"),
    ]
    return Panel(
        key="ground",
        title="Ground plan: scan lines while the platform moves",
        kind="map",
        items=tuple(plan_items),
        x_label="y across track [m]",
        y_label="x along track from the platform [m]",
        equal_aspect=False,
        x_range=(-ymax, ymax),
        y_range=(-behind - 0.1 * adv, 0.3 * adv),
    )


def _deg(a: float) -> str:
    return f"{math.degrees(a):.2f} deg"


def _readout(s: _Scan) -> Panel:
    """Active facet, angles, the sweep per facet and the spot."""
    hit, n = s.hit, s.n
    if bool(hit.hit):
        out = hit.reflected
        nadir = math.atan2(out[0], -out[1])
        rows = [
            ("active facet", f"{int(hit.facet) + 1} of {n}"),
            ("mirror rotation", _deg(s.theta % (2 * math.pi))),
            ("angle of incidence = reflection", _deg(float(hit.incidence))),
            ("reflected beam from nadir", _deg(nadir)),
            ("position on the facet", f"{float(hit.position):.3f} (0..1)"),
        ]
    else:
        rows = [("active facet", "none: the beam passes beside the mirror")]
    rows.append(("sweep per facet (2 x 360/n)", f"{720.0 / n:.1f} deg"))
    rows.append(("laser spot on the ground", f"y = {s.spot[0]:.3f} m" if s.on_ground else "none"))
    return Panel(
        key="readout",
        title="Read-out",
        kind="readout",
        items=(Table(("quantity", "value"), tuple(rows), title="Laser scanner"),),
        frame=False,
    )


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Side view in the plane of rotation, ground plan of the scan lines, read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.laser import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['side', 'ground', 'readout']
    """
    s = _scan(params)
    side = _side_panel(s, float(params["source_distance"]))
    plan = _plan_panel(s, float(params["advance"]))
    return Drawing(title="Laser scanner", panels=(side, plan, _readout(s)), caption=CAPTION)


SHEET = Sheet(
    name="laser",
    title="Laser scanner (polygon mirror)",
    summary="A beam deflected by a rotating polygon mirror: active facet, scan lines.",
    parameters=PARAMETERS,
    draw_function=draw,
    order=75,
)
