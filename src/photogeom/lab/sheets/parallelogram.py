"""Sheet "parallelogram": van den Heuvel's (1997) direct orientation at work
(van den Heuvel (1997), sections 2-4).

parameters -> scene (a parallelogram on the ground Z = 0 and a frame camera aimed at its
centre) -> the camera's photo (true corners plus noise) -> the library's solution
(:func:`photogeom.orient_parallelogram` and the step-1 functions of
:mod:`photogeom.parallelogram._step1`) -> Drawing with four pictures and a read-out:

- *image*: the photo (pixels, photo frame: origin at the principal point, x right, y up)
  with the four corners, the two vanishing points of the pairs of parallel sides and the
  image lines through them. A vanishing point far outside the panel (or at infinity, when
  a pair of sides is parallel to the image plane) is not drawn; its lines run to the
  panel's edge and a label there says where it is;
- *overview*: the view camera of Grabmaier (ITC), eq. (1), looking at the scene: the
  projection centre O, the rays to the corners, the image plane with the image points,
  the plane's normal, the direction vectors r1, r2 and the normal n of the
  vanishing-point approach drawn at O (van den Heuvel (1997), figure 2, eq. (6)), the
  model recovered at an arbitrary scale (half the true one: it lies on the rays, similar
  to the object), and the Monte Carlo cloud of O;
- *focal_histogram*: the focal lengths of 200 noisy repetitions beside the normal density
  with the standard deviation stated for the same estimator (the direct solution's own,
  propagated through its Jacobian, or the refinement's when ``mc_refine`` is on);
- *centre_cloud*: the projection centres of the repetitions in the plane of the two
  largest principal axes of the stated covariance, with its 1- and 2-sigma ellipses;
- *readout*: every result beside its true value.

The noise comes from an rng seeded by the parameter ``seed`` and is scaled by sigma (one
standard-normal pattern per seed value), so moving sigma makes the cloud grow smoothly. The
Monte Carlo runs through the batch API (no Python loop over samples) in van den Heuvel's
two steps: the focal length and the model from the shape alone (eqs. 4-19) for all 200
photos in one call, then the model placed on the object (eqs. 21-26) with each photo's
focal length in another, which gives the projection centre.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.lab.drawing import Drawing, Item, Label, Panel, Points, Polyline, Style, Table
from photogeom.lab.sheets._parallelogram_adjust import (
    ADJUSTMENT_PARAMETERS,
    adjust_rectangle,
    adjustment_items,
    adjustment_table,
)
from photogeom.lab.sheets._parallelogram_model import (
    FRAME_SIZE,
    MC_SAMPLES,
    Scene,
    Solution,
    scene_from_params,
    solve,
    vanishing_points,
)
from photogeom.lab.sheets._parallelogram_pair import PAIR_PARAMETERS, PairSolution, solve_pair
from photogeom.lab.sheets._parallelogram_pair_view import (
    pair_cloud_panel,
    pair_overview_layers,
    pair_photo_panel,
    pair_table,
)
from photogeom.lab.sheets._parallelogram_photo import FRAME, OUTLINE, image_panel
from photogeom.lab.sheets._parallelogram_ranges import (
    ROOM,
    OptimumSpread,
    nice_ceil,
    optimum_spread,
)
from photogeom.lab.sheets._parallelogram_readout import readout_rows
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import overview_panel, view_parameters

__all__ = [
    "FRAME_SIZE",
    "MC_SAMPLES",
    "SHEET",
    "Scene",
    "Solution",
    "draw",
    "nice_ceil",
    "readout_rows",
    "scene_from_params",
    "solve",
    "vanishing_points",
]

_RAY = Style(color="#888888", width=0.8)
_MODEL = Style(color="#ff7f0e", width=1.8, dash="dash")
_CLOUD = Style(color="#17becf", marker="circle", width=0.0, size=3, opacity=0.7)
_CENTRE = Style(color="#222222", marker="diamond", width=0.0, size=9)
_NORMAL = Style(color="#8c564b", width=2.0)
_ELLIPSE = Style(color="#d62728", width=1.5)
_TRUE = Style(color="#d62728", width=1.5, dash="dot")
_NAN3 = np.full((1, 3), np.nan)
_NAN3.flags.writeable = False
_NAN2 = np.full((1, 2), np.nan)


def _ellipsoid_lines(centre: FloatArray, cov: FloatArray, k: float) -> FloatArray:
    """Three principal ellipses (k sigma) of a 3-D covariance, polylines (N, 3)."""
    vals, vecs = np.linalg.eigh(cov)
    axes = vecs * (k * np.sqrt(np.maximum(vals, 0.0)))
    t = np.linspace(0.0, 2 * np.pi, 49)
    parts = []
    for a, b in ((0, 1), (1, 2), (0, 2)):
        ring = centre + np.outer(np.cos(t), axes[:, a]) + np.outer(np.sin(t), axes[:, b])
        parts.extend([ring, np.full((1, 3), np.nan)])
    return np.concatenate(parts)


def _overview_panel(
    sol: Solution, params: Mapping[str, ParamValue], pair: PairSolution | None = None
) -> Panel:
    sc = sol.scene
    cam = sc.camera
    X0 = cam.projection_centre
    R = cam.rotation_matrix
    D = float(params["cam_distance"])
    gap = np.full((1, 3), np.nan)
    outline = np.vstack([sc.corners, sc.corners[:1]])
    rays = np.concatenate([np.vstack([X0, p, gap[0]]) for p in sc.corners])
    # the image plane (positive) at 15 % of the distance, with the image points on it
    k = 0.15 * D / sc.focal_length
    W, H = FRAME_SIZE
    frame_xy = np.array(
        [[-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2], [-W / 2, -H / 2]]
    )
    frame3 = cam.photo_to_object(frame_xy, k)
    image_pts = cam.photo_to_object(sol.observed, k)
    # figure 2: r1, r2 and n = r1 x r2 at the projection centre (camera frame -> object)
    r, _ = vanishing_points(sol.observed, float(sol.result.focal_length))
    n = np.cross(r[0], r[1])
    n = n / np.linalg.norm(n)
    L = 0.25 * D
    vec = np.concatenate([np.vstack([X0, X0 + L * (R @ v), gap[0]]) for v in (*r, n)])
    centre = sc.corners.mean(axis=0)
    size = max(sc.width, sc.height)
    normal = np.vstack([centre, centre + np.array([0.0, 0.0, 0.6 * size])])
    # the model at an arbitrary scale: half the true one, on the rays
    eo = sol.result.exterior_orientation
    # the object's layers first: a held camera key moves the traces from the first that
    # changed to the last
    layers: list[tuple[Any, Style, str]] = [
        (outline, OUTLINE, "parallelogram"),
        (normal, _NORMAL, "plane normal"),
        (rays, _RAY, "rays"),
        (frame3, FRAME, "image plane"),
        (image_pts, Style(color="#d62728", marker="circle", width=0.0, size=5), "image points"),
        (vec, Style(color="#2ca02c", width=2.0), "r1, r2, n (eq. 6)"),
    ]
    # The same layers in every frame (what is missing as a gap): a held key only moves
    # coordinates, the lab's fast path.
    model = _NAN3
    if eo is not None:
        m = np.asarray(sol.result.model_points)
        scale = 0.5 * float(np.asarray(eo["scale"]))
        model = X0 + scale * m @ R.T
        model = np.vstack([model, model[:1]])
    layers.append((model, _MODEL, "model at arbitrary scale"))
    layers.append((_mc_rows(sol), _CLOUD, "Monte Carlo centres"))
    ellipsoid = _NAN3
    if sol.stated_centre_cov is not None and sol.sigma > 0:
        ellipsoid = _ellipsoid_lines(X0, sol.stated_centre_cov, 2.0)
    layers.append((ellipsoid, _ELLIPSE, "stated 2-sigma ellipsoid"))
    layers.append((X0[None, :], _CENTRE, "projection centre"))
    mid = 0.5 * (centre + X0)
    extent = 0.5 * (D + size)
    if pair is not None:  # both cameras and the object in the picture
        layers.extend(pair_overview_layers(pair, sc))
        box = np.vstack([sc.corners, X0, pair.camera.projection_centre])
        lo, hi = box.min(axis=0), box.max(axis=0)
        mid, extent = 0.5 * (lo + hi), 1.25 * float(np.max(hi - lo))
    return overview_panel(
        params,
        layers,
        centre=mid,
        size=extent,
        title="Overview: rays, r1, r2, n and the model",
    )


def _gauss(x: FloatArray, mean: float, sd: float) -> FloatArray:
    return np.exp(-0.5 * ((x - mean) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))


def _histogram(items: list[Item], x_range: tuple[float, float], y_top: float, title: str) -> Panel:
    """The panel of the focal lengths' histogram (c - c_true in px, counts)."""
    return Panel(
        key="focal_histogram",
        title=title,
        kind="plot",
        items=tuple(items),
        x_label="c - c_true [px]",
        y_label="count",
        equal_aspect=False,
        x_range=x_range,
        y_range=(0.0, y_top),
    )


def _histogram_axes(sol: Solution, spread: OptimumSpread | None) -> tuple[float, float]:
    """The half range (px) and the top (count) of the histogram.

    The half range is 4 ROOM times the optimum's sd of c averaged over the azimuths
    (:mod:`~photogeom.lab.sheets._parallelogram_ranges`), at most c/2, the top the
    expected count of the highest of the 40 bins for a normal of that sd with room for
    the noise of the counts (2 sd of a Poisson count): the same for every sd. Steps of
    :func:`nice_ceil`; the same at every azimuth, roll and seed."""
    c = sol.scene.focal_length
    expected = MC_SAMPLES * (8.0 * ROOM / 40) / math.sqrt(2 * math.pi)
    if sol.sigma <= 0:  # no noise: nothing but the true c
        half = nice_ceil(0.005 * c)
    elif spread is None or not math.isfinite(spread.focal_sd):  # c nowhere determined
        half = 0.5 * c
    else:
        half = min(nice_ceil(max(4.0 * ROOM * spread.focal_sd * sol.sigma, 0.005 * c)), 0.5 * c)
    return half, nice_ceil(1.2 * (expected + 2.0 * math.sqrt(expected)))


def _histogram_panel(sol: Solution, spread: OptimumSpread | None) -> Panel:
    """The Monte Carlo's focal lengths beside the stated normal density, on the axes of
    :func:`_histogram_axes` (a held key on the azimuth moves the bars and the curve, not
    the axes: towards 0, 90, ... degrees the bars flatten and spread out of the panel).
    Should a bin be higher than the top, the top is raised to hold it."""
    c = sol.scene.focal_length
    items: list[Item] = []
    title = f"c of {MC_SAMPLES} noisy photos"
    if sol.source == "given":
        items.append(Label((0.0, 0.5), "focal length given: nothing to estimate", anchor="center"))
        return _histogram(items, (-1.0, 1.0), 1.0, title)
    sd = sol.stated_focal_sd
    half, top = _histogram_axes(sol, spread)
    edges = np.linspace(-half, half, 41)
    dev = sol.mc_focal - c
    counts, _ = np.histogram(dev, bins=edges)
    if counts.max(initial=0) > 0.9 * top:
        top = nice_ceil(1.2 * counts.max())
    outside = int(np.count_nonzero((dev < -half) | (dev > half)))
    step = np.stack([edges[:-1], edges[1:]], axis=-1).reshape(-1)
    outline = np.column_stack(
        [
            np.concatenate([[edges[0]], step, [edges[-1]]]),
            np.concatenate([[0.0], np.repeat(counts, 2), [0.0]]),
        ]
    )
    # the true c first (it stays while a key is held), under the bars
    items.append(Polyline(np.array([[0.0, 0.0], [0.0, 0.8 * top]]), _TRUE, "true c"))
    items.append(
        Polyline(
            outline, Style(color="#17becf", width=1.5, fill="rgba(23,190,207,0.3)"), "histogram"
        )
    )
    density = _NAN2
    if sd is not None and sd > 0 and sol.sigma > 0:
        x = np.linspace(-half, half, 121)
        density = np.column_stack([x, MC_SAMPLES * (edges[1] - edges[0]) * _gauss(x, 0.0, sd)])
    items.append(Polyline(density, _ELLIPSE, "stated normal density"))
    if sol.sigma <= 0:
        items.append(Label((-half, 0.94 * top), "sigma = 0: no noise", anchor="left"))
        return _histogram(items, (-half, half), top, title)
    # the numbers in the title, which the lab rewrites in place while a key is held
    notes = [f"stated sd {'not determinable' if sd is None else f'{sd:,.2f} px'}"]
    if outside:
        notes.append(f"{outside} outside")
    if sol.mc_failed:
        notes.append(f"{sol.mc_failed} failed")
    return _histogram(items, (-half, half), top, f"{title}: {', '.join(notes)}")


def _cloud_panel(sol: Solution, spread: OptimumSpread | None) -> Panel:
    """The Monte Carlo's centres in the plane of the stated covariance's two largest
    principal axes with its 1- and 2-sigma ellipses; the range 3 ROOM times the
    optimum's largest principal sd averaged over the azimuths
    (:mod:`~photogeom.lab.sheets._parallelogram_ranges`), in the steps of
    :func:`nice_ceil`: the same at every azimuth, roll and seed, so a held key moves the
    cloud and the ellipses, not the axes."""
    X0 = sol.scene.camera.projection_centre
    cov = sol.stated_centre_cov
    rings = [_NAN2, _NAN2]
    basis = np.eye(3)[:, :2]
    if cov is not None and sol.sigma > 0:
        vals, vecs = np.linalg.eigh(cov)
        basis = vecs[:, ::-1][:, :2]
        t = np.linspace(0, 2 * np.pi, 97)
        circle = np.column_stack([np.cos(t), np.sin(t)])
        rings = [100 * circle * (k * np.sqrt(vals[::-1][:2])) for k in (1.0, 2.0)]
    half = 0.01  # m: no noise, or no view in which X0 is determined
    if spread is not None and sol.sigma > 0:
        half = 3.0 * ROOM * spread.centre_sd * sol.sigma
    items: list[Item] = [Points(np.zeros((1, 2)), _CENTRE, "true projection centre")]
    items.extend(
        Polyline(ring, _ELLIPSE, f"stated {k}-sigma ellipse")
        for k, ring in zip("12", rings, strict=True)
    )
    items.append(Points(100 * (_mc_rows(sol) - X0) @ basis, _CLOUD, "Monte Carlo centres"))
    h = nice_ceil(100 * half)
    return Panel(
        key="centre_cloud",
        title="Projection centres (principal axes)",
        kind="plot",
        items=tuple(items),
        x_label="axis 1 [cm]",
        y_label="axis 2 [cm]",
        x_range=(-h, h),
        y_range=(-h, h),
        equal_aspect=True,
    )


def _mc_rows(sol: Solution) -> FloatArray:
    """The Monte Carlo's centres (MC_SAMPLES, 3), a NaN row for every sample not
    solved: as many markers in every frame, so a cloud drawn as one image stays one
    image when some samples are refused (the lab's fast path keeps the structure)."""
    rows = np.full((MC_SAMPLES, 3), np.nan)
    rows[: len(sol.mc_centres)] = sol.mc_centres
    return rows


CAPTION = (
    "van den Heuvel (1997): the distance ratios from the projection centre to the corners "
    "follow from parallelism alone, either from the volumes of four tetrahedra (eq. 4) or "
    "from the vanishing points, whose directions r1, r2 span the plane with normal n = r1 x "
    "r2 (eqs. 6-8); both give the same numbers. The model at arbitrary scale (dashed, "
    "orange) lies on the rays; the shape (eqs. 17, 18) needs the focal length, which in "
    "turn follows from a known shape (eq. 19 for a rectangle). Hold Q on tilt down to 0: "
    "with the optical axis perpendicular to the plane every ratio is 1 and the focal length "
    "drops out of eq. (19): the histogram spreads and the read-out says it is not "
    "determinable. It is just as lost when a pair of sides is parallel to the image plane "
    "(azimuth 0, 90, ...): that vanishing point goes to infinity."
)


def _readout_panel(key: str, title: str, table: Table) -> Panel:
    return Panel(key=key, title=title, kind="readout", frame=False, items=(table,))


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The four pictures and the read-out for one set of parameter values.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.parallelogram import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['image', 'overview', 'focal_histogram', 'centre_cloud', 'readout']
    """
    sol = solve(params)
    spread = optimum_spread(params)
    table = Table(
        ("quantity", "recovered", "true"),
        readout_rows(sol),
        title="Recovered beside true; eq. (N): van den Heuvel (1997)",
    )
    readout = _readout_panel("readout", "Read-out", table)
    extra: tuple[Item, ...] = ()
    more: list[Panel] = []
    if bool(params["adjust_show"]):
        adjustment, magnify = adjust_rectangle(sol), float(params["adjust_magnify"])
        extra = adjustment_items(adjustment, magnify)
        table = adjustment_table(adjustment, magnify)
        more.append(_readout_panel("adjustment", "Rectangle adjustment", table))
    pair = solve_pair(params, sol) if bool(params["cam2_show"]) else None
    if pair is not None:
        more.append(_readout_panel("relative", "Relative orientation", pair_table(pair)))
    caption = CAPTION
    if sol.focal_message:
        caption = (
            "The focal length is not determinable here: " + sol.focal_message + ". The "
            "orientation is shown with the camera's focal length. " + CAPTION
        )
    return Drawing(
        title="Exterior orientation from a parallelogram (van den Heuvel 1997)",
        panels=(
            image_panel(sol, extra),
            *(() if pair is None else (pair_photo_panel(pair),)),
            _overview_panel(sol, params, pair),
            _histogram_panel(sol, spread),
            _cloud_panel(sol, spread),
            *(() if pair is None else (pair_cloud_panel(pair),)),
            readout,
            *more,
        ),
        caption=caption,
    )


def _parameters() -> tuple[Parameter, ...]:
    o, c, s = "parallelogram", "camera", "solution"
    return (
        Parameter("pg_width", "width |P1P2|", 4.0, "m", 0.1, 100.0, 0.1, group=o),
        Parameter("pg_height", "height |P1P4|", 3.0, "m", 0.1, 100.0, 0.1, group=o),
        Parameter(
            "pg_angle",
            "angle at P1",
            90.0,
            "deg",
            20.0,
            160.0,
            1.0,
            group=o,
            help="90: a rectangle.",
        ),
        Parameter("cam_focal", "focal length c", 1200.0, "px", 100.0, 20000.0, 50.0, group=c),
        Parameter("cam_distance", "distance to the centre", 10.0, "m", 1.0, 1000.0, 0.5, group=c),
        Parameter(
            "cam_tilt",
            "tilt of the axis from the plane normal",
            40.0,
            "deg",
            0.0,
            85.0,
            1.0,
            group=c,
            help="0: the optical axis is perpendicular to the plane.",
        ),
        Parameter(
            "cam_azimuth",
            "azimuth",
            30.0,
            "deg",
            -180.0,
            180.0,
            5.0,
            group=c,
            wrap=True,
            help="0: seen from -Y, sides P1P2 parallel to the image plane.",
        ),
        Parameter(
            "cam_roll", "roll about the axis", 0.0, "deg", -180.0, 180.0, 5.0, group=c, wrap=True
        ),
        Parameter(
            "focal_source",
            "focal length",
            "rectangle",
            kind="choice",
            choices=("rectangle", "ratio", "angle", "diagonal", "given"),
            group=s,
            help="Estimate c from rectangularity (eq. 19), from the known width/height "
            "ratio (eq. 17), from the known angle at P1 (any angle, eq. 18), from the known "
            "ratio of the diagonals |P1P3| / |P2P4| (eq. 17), or use the camera's.",
        ),
        Parameter("sigma", "image noise sigma", 0.5, "px", 0.0, 20.0, 0.1, group=s),
        Parameter("seed", "noise seed", 1.0, "", 0.0, 1e6, 1.0, kind="int", group=s),
        Parameter(
            "mc_refine",
            "Monte Carlo through the refinement",
            False,
            kind="bool",
            group=s,
            help="Off: the direct solution of the paper, beside its own covariance "
            "(propagated through eqs. 4-26); on: the least-squares refinement, "
            "beside its covariance (about twice the frame time).",
        ),
        *ADJUSTMENT_PARAMETERS,
        *PAIR_PARAMETERS,
        *view_parameters(view_kappa=35.0, view_omega=-30.0, view_distance=3.0),
    )


SHEET = Sheet(
    name="parallelogram",
    title="Parallelogram orientation",
    summary="van den Heuvel (1997): distance ratios, vanishing points, shape, focal length and "
    "pose from the four corners of a parallelogram, with a Monte Carlo of the noise.",
    parameters=_parameters(),
    draw_function=draw,
    order=60,
)
