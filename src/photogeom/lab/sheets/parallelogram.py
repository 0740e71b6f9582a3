"""Sheet "parallelogram": van den Heuvel's (1997) direct orientation at work (seed 000).

parameters -> scene (a parallelogram on the ground Z = 0 and a frame camera aimed at its
centre) -> the camera's photo (true corners plus noise) -> the library's solution
(:func:`photogeom.orient_parallelogram` and the step-1 functions of
:mod:`photogeom.parallelogram._step1`) -> Drawing with four pictures and a read-out:

- *image*: the photo (pixels, photo frame: origin at the principal point, x right, y up)
  with the four corners, the two vanishing points of the pairs of parallel sides and the
  image lines through them. A vanishing point far outside the panel (or at infinity, when
  a pair of sides is parallel to the image plane) is not drawn; its lines run to the
  panel's edge and a label there says where it is;
- *overview*: seed 001's view camera looking at the scene: the projection centre O, the
  rays to the corners, the image plane with the image points, the plane's normal, the
  direction vectors r1, r2 and the normal n of the vanishing-point approach drawn at O
  (the seed's figure 2, eq. 6), the model recovered at an arbitrary scale (half the true
  one: it lies on the rays, similar to the object), and the Monte Carlo cloud of O;
- *focal_histogram*: the focal lengths of 200 noisy repetitions beside the normal density
  with the standard deviation stated for the same estimator (the direct solution's own,
  propagated through its Jacobian, or the refinement's when ``mc_refine`` is on);
- *centre_cloud*: the projection centres of the repetitions in the plane of the two
  largest principal axes of the stated covariance, with its 1- and 2-sigma ellipses;
- *readout*: every result beside its true value.

The noise is seeded and scaled by sigma (one standard-normal pattern per seed), so moving
sigma makes the cloud grow smoothly. The Monte Carlo runs through the batch API (one call
for 200 problems, no Python loop over samples) without object coordinates, and fits each
recovered model to the object by the batched similarity (:mod:`photogeom.core.similarity`),
whose translation is the projection centre.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.lab.drawing import Drawing, Item, Label, Panel, Points, Polyline, Style, Table
from photogeom.lab.sheets._parallelogram_model import (
    ALPHA,
    FRAME_SIZE,
    MC_SAMPLES,
    Scene,
    Solution,
    scene_from_params,
    solve,
    vanishing_points,
)
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import overview_panel, view_parameters

__all__ = [
    "FRAME_SIZE",
    "MC_SAMPLES",
    "SHEET",
    "Scene",
    "Solution",
    "draw",
    "readout_rows",
    "scene_from_params",
    "solve",
    "vanishing_points",
]


#: A vanishing point farther than this (in frame widths) from the principal point counts
#: as "far": its lines run to the panel edge.
_FAR = 40.0

_CORNER = Style(color="#d62728", marker="circle", width=0.0, size=8)
_OUTLINE = Style(color="#1f4e79", width=2.2)
_VP1 = Style(color="#2ca02c", width=1.0, dash="dash")
_VP2 = Style(color="#9467bd", width=1.0, dash="dash")
_RAY = Style(color="#888888", width=0.8)
_MODEL = Style(color="#ff7f0e", width=1.8, dash="dash")
_CLOUD = Style(color="#17becf", marker="circle", width=0.0, size=3, opacity=0.7)
_CENTRE = Style(color="#222222", marker="diamond", width=0.0, size=9)
_NORMAL = Style(color="#8c564b", width=2.0)
_ELLIPSE = Style(color="#d62728", width=1.5)
_FRAME = Style(color="#444444", width=1.0)
_TRUE = Style(color="#d62728", width=1.5, dash="dot")


def _clip(p: FloatArray, q: FloatArray, box: tuple[float, float, float, float]) -> FloatArray:
    """Liang-Barsky: the part of segment p -> q (2,) inside box (x0, x1, y0, y1); (2, 2)
    or (0, 2) when nothing is inside."""
    d = q - p
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-d[0], p[0] - box[0]), (d[0], box[1] - p[0]),
                   (-d[1], p[1] - box[2]), (d[1], box[3] - p[1])):  # fmt: skip
        if pk == 0.0:
            if qk < 0.0:
                return np.empty((0, 2))
            continue
        t = qk / pk
        if pk < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
    if t0 > t1:
        return np.empty((0, 2))
    return np.stack([p + t0 * d, p + t1 * d])


#: Estimated size of a label in panel units, as fractions of the panel's span: a
#: character's width and a line's height (10-11 pt in a panel some 400 px wide; a
#: generous estimate, so a label placed clear of the obstacles stays clear in the app too).
_CHAR_W = 0.028
_LINE_H = 0.075


def _label_box(
    pos: tuple[float, float],
    text: str,
    anchor: str,
    box: tuple[float, float, float, float],
    lines: int = 1,
) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of a label's estimated extent (panel units): ``lines`` lines of at
    most ``len(text)`` characters centred on ``pos[1]``."""
    w = _CHAR_W * (box[1] - box[0]) * len(text)
    h = _LINE_H * (box[3] - box[2]) * lines
    x0 = {"left": pos[0], "right": pos[0] - w, "center": pos[0] - w / 2}[anchor]
    return (x0, x0 + w, pos[1] - h / 2, pos[1] + h / 2)


def _obstacle_points(items: list[Item], box: tuple[float, float, float, float]) -> FloatArray:
    """Points (N, 2) sampled every ~1/120 of the panel along every polyline and at every
    marker of ``items`` (NaN gaps skipped): what a label must not cover."""
    step = max(box[1] - box[0], box[3] - box[2]) / 120.0
    out = [np.empty((0, 2))]
    for it in items:
        if isinstance(it, Points):
            out.append(np.asarray(it.points, dtype=float)[:, :2])
        elif isinstance(it, Polyline):
            pts = np.asarray(it.points, dtype=float)[:, :2]
            a, b = pts[:-1], pts[1:]
            good = np.all(np.isfinite(a) & np.isfinite(b), axis=-1)
            for p, q in zip(a[good], b[good], strict=True):
                n = max(2, int(np.linalg.norm(q - p) / step) + 1)
                out.append(p + np.linspace(0.0, 1.0, n)[:, None] * (q - p))
    return np.concatenate(out)


def _spots(
    texts: list[str],
    near: tuple[float, float],
    obstacles: FloatArray,
    box: tuple[float, float, float, float],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Candidate positions of a block of ``texts`` (one per line) on a grid over the
    inside of the panel (along the left and right edges anchored so that the text reads
    inwards): positions (K, 2), boxes (K, 4) = (x0, x1, y0, y1), anchor signs (K,) (+1
    left, -1 right) and the score (K, 2): obstacle points covered (with a margin of a
    third of a line) and the distance of the box centre from ``near``. One broadcast, no
    loop over candidates."""
    sx, sy = box[1] - box[0], box[3] - box[2]
    n = len(texts)
    m = 0.02 * sx
    w = _CHAR_W * sx * max(len(t) for t in texts)
    h = _LINE_H * sy * n
    ys = np.linspace(box[2] + 0.03 * sy + h / 2, box[3] - 0.03 * sy - h / 2, 13)
    xs = np.linspace(box[0] + m, max(box[0] + m, box[1] - m - w), 7)[1:-1]
    x_left = np.concatenate([np.full(len(ys), box[0] + m), np.repeat(xs, len(ys))])
    y_all = np.concatenate([ys, np.tile(ys, len(xs)), ys])
    x_pos = np.concatenate([x_left, np.full(len(ys), box[1] - m)])
    sign = np.concatenate([np.ones(len(x_left)), -np.ones(len(ys))])
    x0 = np.where(sign > 0, x_pos, x_pos - w)
    boxes = np.column_stack([x0, x0 + w, y_all - h / 2, y_all + h / 2])
    pad = _LINE_H * sy / 3
    ox, oy = obstacles[None, :, 0], obstacles[None, :, 1]
    inside = ((ox > boxes[:, :1] - pad) & (ox < boxes[:, 1:2] + pad)
              & (oy > boxes[:, 2:3] - pad) & (oy < boxes[:, 3:4] + pad))  # fmt: skip
    hits = np.count_nonzero(inside, axis=1).astype(float)
    dist = np.hypot(x0 + w / 2 - near[0], y_all - near[1])
    return np.column_stack([x_pos, y_all]), boxes, sign, np.column_stack([hits, dist])


def _best_spot(
    spots: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    taken: list[tuple[float, float, float, float]],
    pad: float,
) -> tuple[tuple[float, float], tuple[float, float, float, float], float, float]:
    """The best of the candidates of :func:`_spots` given the labels already placed
    (each overlap counts as 1000 covered points): (pos, box, anchor sign, hits)."""
    pos, boxes, sign, score = spots
    hits = score[:, 0].copy()
    if taken:
        t = np.asarray(taken)[None, :, :]  # (1, T, 4)
        c = boxes[:, None, :]  # (K, 1, 4)
        overlap = ((c[..., 0] < t[..., 1]) & (t[..., 0] < c[..., 1])
                   & (c[..., 2] - pad < t[..., 3]) & (t[..., 2] < c[..., 3] + pad))  # fmt: skip
        hits += 1e3 * np.count_nonzero(overlap, axis=1)
    k = int(np.lexsort((score[:, 1], hits))[0])
    b = boxes[k]
    return ((float(pos[k, 0]), float(pos[k, 1])),
            (float(b[0]), float(b[1]), float(b[2]), float(b[3])), float(sign[k]),
            float(hits[k]))  # fmt: skip


def _place_labels(
    labels: list[tuple[str, Style, tuple[float, float]]],
    obstacles: FloatArray,
    taken: list[tuple[float, float, float, float]],
    box: tuple[float, float, float, float],
) -> list[Label]:
    """The vanishing-point labels inside the panel, clear of the obstacle points, of the
    labels already placed (``taken``) and of each other, each as near as possible to its
    point. Each label is on one line or broken after the name ("V2 at" over the
    coordinates); every order of placement and choice of breaks is tried (at most 2 x 4
    combinations) and the one covering the fewest points (a margin of a third of a line)
    wins, one-line labels preferred on a tie."""
    variants: list[list[list[str]]] = []
    for text, _, _ in labels:
        v = [[text]]
        if " at (" in text:
            head, tail = text.split(" at (", 1)
            v.append([head + " at", "(" + tail])
        variants.append(v)
    spots = [[_spots(v, lab[2], obstacles, box) for v in vs]
             for vs, lab in zip(variants, labels, strict=True)]  # fmt: skip
    pad = _LINE_H * (box[3] - box[2]) / 3
    best: tuple[float, int] | None = None
    plan: list[tuple[int, list[str], tuple[float, float], float]] = []
    orders = [list(range(len(labels))), list(range(len(labels)))[::-1]]
    for order in orders:
        for breaks in itertools.product(*(range(len(variants[i])) for i in order)):
            placed = list(taken)
            total, trial = 0.0, []
            for i, b in zip(order, breaks, strict=True):
                lines = variants[i][b]
                pos, lb, sign, hits = _best_spot(spots[i][b], placed, pad)
                placed.append(lb)
                total += hits
                trial.append((i, lines, pos, sign))
            score = (total, sum(breaks))
            if best is None or score < best:
                best, plan = score, trial
            if best == (0.0, 0):  # every label clear on one line: nothing beats it
                break
        if best == (0.0, 0):
            break
    out: list[Label] = []
    dy = _LINE_H * (box[3] - box[2])
    for i, lines, (x, y), sign in sorted(plan, key=lambda t: t[0]):
        anchor: Literal["left", "right"] = "left" if sign > 0 else "right"
        top = y + 0.5 * dy * (len(lines) - 1)
        out.extend(Label((x, top - k * dy), t, labels[i][1], anchor) for k, t in enumerate(lines))
    return out


def _vp_items(
    photo: FloatArray, vp: FloatArray, box: tuple[float, float, float, float]
) -> tuple[list[Item], list[tuple[str, Style, tuple[float, float]]]]:
    """Lines from the corners to each vanishing point, clipped to the box, the marker of a
    vanishing point inside the box, and the labels still to be placed (text, style, the
    point they belong near): placed by :func:`_image_panel` once every line is known."""
    items: list[Item] = []
    labels: list[tuple[str, Style, tuple[float, float]]] = []
    span = max(box[1] - box[0], box[3] - box[2])
    pairs = (((0, 1), (3, 2)), ((0, 3), (1, 2)))
    for k, (style, pair) in enumerate(zip((_VP1, _VP2), pairs, strict=True)):
        x, y, w = vp[k]
        finite = abs(w) > 1e-12 and math.hypot(x / w, y / w) < _FAR * span
        parts: list[FloatArray] = []
        exits: list[FloatArray] = []
        for i, j in pair:
            a, b = photo[i], photo[j]
            if finite:
                target = np.array([x / w, y / w])
                # from the corner farther from the vanishing point to the vanishing point
                start = a if np.linalg.norm(a - target) > np.linalg.norm(b - target) else b
                seg = _clip(start, target, box)
            else:
                direction = b - a
                direction = direction / np.linalg.norm(direction)
                if abs(w) > 1e-12:  # far: point the lines towards it
                    towards = np.array([x / w, y / w]) - a
                    direction = direction * (1.0 if direction @ towards > 0 else -1.0)
                seg = _clip(a - 4 * span * direction, a + 4 * span * direction, box)
            if len(seg):
                parts.append(seg)
                exits.append(seg[-1])
            parts.append(np.full((1, 2), np.nan))
        name = f"V{k + 1}"
        items.append(Polyline(np.concatenate(parts), style, f"lines through {name}"))
        inside = finite and box[0] <= x / w <= box[1] and box[2] <= y / w <= box[3]
        text_style = Style(color=style.color, size=10)
        if inside:
            items.append(
                Points(
                    np.array([[x / w, y / w]]),
                    Style(color=style.color, marker="x", width=0.0, size=10),
                    name,
                )
            )
            labels.append((name, text_style, (float(x / w), float(y / w))))
        elif exits:
            where = ("at infinity" if abs(w) <= 1e-12 else
                     f"at ({x / w:,.0f}, {y / w:,.0f})")  # fmt: skip
            labels.append((f"{name} {where}", text_style, (float(exits[0][0]),
                                                            float(exits[0][1]))))  # fmt: skip
    return items, labels


def _corner_labels(photo: FloatArray, box: tuple[float, float, float, float]) -> list[Item]:
    """P1..P4 beside their markers, pushed outwards along the diagonal from the centroid:
    the outward diagonal lies between the two sides (and their extensions to the vanishing
    points) that meet at the corner, and away from the principal point inside."""
    centre = photo.mean(axis=0)
    off = 0.035 * max(box[1] - box[0], box[3] - box[2])
    out: list[Item] = []
    for i, p in enumerate(photo):
        d = p - centre
        n = float(np.linalg.norm(d))
        d = d / n if n > 0 else np.array([1.0, 0.0])
        pos = p + off * d
        anchor: Literal["left", "right", "center"] = (
            "left" if d[0] > 0.3 else "right" if d[0] < -0.3 else "center"
        )
        out.append(Label((float(pos[0]), float(pos[1])), f"P{i + 1}", anchor=anchor))
    return out


# --------------------------------------------------------------------------------------
# panels
# --------------------------------------------------------------------------------------
def _image_panel(sol: Solution) -> Panel:
    W, H = FRAME_SIZE
    box = (-W, W, -0.75 * W, 0.75 * W)
    c = float(sol.result.focal_length)
    _, vp = vanishing_points(sol.observed, c)
    frame = np.array([[-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2],
                      [-W / 2, -H / 2]])  # fmt: skip
    quad = np.vstack([sol.observed, sol.observed[:1]])
    vp_lines, vp_labels = _vp_items(sol.observed, vp, box)
    corner_labels = _corner_labels(sol.observed, box)
    items: list[Item] = [
        Polyline(frame, _FRAME, "photo frame"),
        *vp_lines,
        Polyline(quad, _OUTLINE, "parallelogram"),
        Points(sol.observed, _CORNER, "corners"),
        *corner_labels,
        Points(np.zeros((1, 2)), Style(color="#444444", marker="cross", width=0.0, size=8),
               "principal point"),
    ]  # fmt: skip
    obstacles = _obstacle_points(items, box)
    taken = [
        _label_box(lab.position, lab.text, lab.anchor, box)
        for lab in corner_labels
        if isinstance(lab, Label)
    ]
    items.extend(_place_labels(vp_labels, obstacles, taken, box))
    return Panel(
        key="image", title="Photo: corners and vanishing points", kind="image",
        items=tuple(items), x_label="x [px]", y_label="y [px]", x_range=box[:2],
        y_range=box[2:],
    )  # fmt: skip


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


def _overview_panel(sol: Solution, params: Mapping[str, ParamValue]) -> Panel:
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
    frame_xy = np.array([[-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2],
                         [-W / 2, -H / 2]])  # fmt: skip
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
    layers: list[tuple[Any, Style, str]] = [
        (outline, _OUTLINE, "parallelogram"),
        (rays, _RAY, "rays"),
        (frame3, _FRAME, "image plane"),
        (image_pts, Style(color="#d62728", marker="circle", width=0.0, size=5), "image points"),
        (normal, _NORMAL, "plane normal"),
        (vec, Style(color="#2ca02c", width=2.0), "r1, r2, n (eq. 6)"),
    ]
    if eo is not None:
        m = np.asarray(sol.result.model_points)
        scale = 0.5 * float(np.asarray(eo["scale"]))
        model = X0 + scale * m @ R.T
        layers.append((np.vstack([model, model[:1]]), _MODEL, "model at arbitrary scale"))
    if len(sol.mc_centres):
        layers.append((sol.mc_centres, _CLOUD, "Monte Carlo centres"))
    if sol.stated_centre_cov is not None and sol.sigma > 0:
        layers.append((_ellipsoid_lines(X0, sol.stated_centre_cov, 2.0), _ELLIPSE,
                       "stated 2-sigma ellipsoid"))  # fmt: skip
    layers.append((X0[None, :], _CENTRE, "projection centre"))
    mid = 0.5 * (centre + X0)
    return overview_panel(params, layers, centre=mid, size=0.5 * (D + size),
                          title="Overview: rays, r1, r2, n and the model")  # fmt: skip


def _gauss(x: FloatArray, mean: float, sd: float) -> FloatArray:
    return np.exp(-0.5 * ((x - mean) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))


def _histogram_panel(sol: Solution) -> Panel:
    c = sol.scene.focal_length
    items: list[Item] = []
    title = "Focal length of 200 noisy photos"
    if sol.source == "given":
        items.append(Label((0.0, 0.5), "focal length given: nothing to estimate",
                           anchor="center"))  # fmt: skip
        return Panel(key="focal_histogram", title=title, kind="plot", items=tuple(items),
                     x_label="c - c_true [px]", y_label="count", equal_aspect=False,
                     x_range=(-1.0, 1.0), y_range=(0.0, 1.0))  # fmt: skip
    sd = sol.stated_focal_sd
    half = 0.5 * c if sd is None else min(max(4.0 * sd, 0.005 * c), 0.5 * c)
    edges = np.linspace(-half, half, 41)
    dev = sol.mc_focal - c
    counts, _ = np.histogram(dev, bins=edges)
    outside = int(np.count_nonzero((dev < -half) | (dev > half)))
    step = np.stack([edges[:-1], edges[1:]], axis=-1).reshape(-1)
    top = max(float(counts.max(initial=0)), 1.0)
    outline = np.column_stack([np.concatenate([[edges[0]], step, [edges[-1]]]),
                               np.concatenate([[0.0], np.repeat(counts, 2), [0.0]])])  # fmt: skip
    items.append(Polyline(outline, Style(color="#17becf", width=1.5, fill="rgba(23,190,207,0.3)"),
                          "histogram"))  # fmt: skip
    ymax = top
    if sd is not None and sd > 0 and sol.sigma > 0:
        x = np.linspace(-half, half, 121)
        dens = MC_SAMPLES * (edges[1] - edges[0]) * _gauss(x, 0.0, sd)
        ymax = max(ymax, float(dens.max()))
        items.append(Polyline(np.column_stack([x, dens]), _ELLIPSE, "stated normal density"))
    items.append(Polyline(np.array([[0.0, 0.0], [0.0, 1.05 * ymax]]), _TRUE, "true c"))
    ok = len(sol.mc_focal)
    note = [f"{ok} of {MC_SAMPLES} solved"]
    if outside:
        note.append(f"{outside} outside ±{half:,.0f} px")
    if sol.mc_failed:
        note.append(f"{sol.mc_failed} failed")
    if sol.sigma <= 0:
        note = ["sigma = 0: no noise"]
    items.append(Label((-half, 1.12 * ymax), ", ".join(note), anchor="left"))
    sd_text = "not determinable" if sd is None else f"{sd:,.2f} px"
    items.append(Label((half, 1.2 * ymax), f"stated sd {sd_text}", anchor="right"))
    return Panel(key="focal_histogram", title=title, kind="plot", items=tuple(items),
                 x_label="c - c_true [px]", y_label="count", equal_aspect=False,
                 x_range=(-half, half), y_range=(0.0, 1.3 * ymax))  # fmt: skip


def _cloud_panel(sol: Solution) -> Panel:
    X0 = sol.scene.camera.projection_centre
    cov = sol.stated_centre_cov
    items: list[Item] = []
    if cov is None or sol.sigma <= 0:
        basis = np.eye(3)[:, :2]
        half = 0.01
    else:
        vals, vecs = np.linalg.eigh(cov)
        basis = vecs[:, ::-1][:, :2]
        half = 3.0 * math.sqrt(max(float(vals[-1]), 1e-30))
        t = np.linspace(0, 2 * np.pi, 97)
        for k in (1.0, 2.0):
            ring = np.column_stack([np.cos(t), np.sin(t)]) * (k * np.sqrt(vals[::-1][:2]))
            items.append(Polyline(100 * ring, _ELLIPSE, f"stated {k:g}-sigma ellipse"))
    if len(sol.mc_centres):
        xy = (sol.mc_centres - X0) @ basis
        items.append(Points(100 * xy, _CLOUD, "Monte Carlo centres"))
    items.append(Points(np.zeros((1, 2)), _CENTRE, "true projection centre"))
    h = 100 * half
    return Panel(key="centre_cloud", title="Projection centres (principal axes)", kind="plot",
                 items=tuple(items), x_label="axis 1 [cm]", y_label="axis 2 [cm]",
                 x_range=(-h, h), y_range=(-h, h), equal_aspect=True)  # fmt: skip


def _f(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}f}" if math.isfinite(v) else "—"


def _vec(v: FloatArray, digits: int = 3) -> str:
    return ", ".join(_f(float(x), digits) for x in v)


def readout_rows(sol: Solution) -> tuple[tuple[str, str, str], ...]:
    """The read-out rows (quantity, recovered, true) as formatted strings."""
    sc = sol.scene
    cam = sc.camera
    true_d = np.linalg.norm(sc.corners - cam.projection_centre, axis=-1)
    true_d = true_d / true_d[0]
    res = sol.result
    rows: list[tuple[str, str, str]] = [
        ("distances d2, d3, d4 / d1, volumetric (eq. 4)", _vec(sol.distances_volumetric[1:], 5),
         _vec(true_d[1:], 5)),
        ("distances d2, d3, d4 / d1, vanishing points (eq. 8)",
         _vec(sol.distances_vanishing[1:], 5), _vec(true_d[1:], 5)),
        ("width/height ratio (eq. 17)", _f(float(res.width_height_ratio)),
         _f(sc.width / sc.height)),
        ("angle at P1 (eq. 18)", _f(float(res.angle_deg), 3) + "°", _f(sc.angle_deg, 3) + "°"),
    ]  # fmt: skip
    eq = {"rectangle": "rectangularity (eq. 19)", "ratio": "known ratio (eq. 17)",
          "given": "given"}[sol.source]  # fmt: skip
    if sol.focal_message:
        rows.append((f"focal length from {eq}", "not determinable: " + sol.focal_message,
                     _f(sc.focal_length, 2) + " px"))  # fmt: skip
    elif sol.source != "given" and sol.stated_message:
        rows.append((f"focal length, {eq}", _f(float(res.focal_length), 2) + " px, but not "
                     "determinable without noise: " + sol.stated_message,
                     _f(sc.focal_length, 2) + " px"))  # fmt: skip
    else:
        rows.append((f"focal length, {eq}", _f(float(res.focal_length), 2) + " px",
                     _f(sc.focal_length, 2) + " px"))  # fmt: skip
    if sol.source == "rectangle":
        # eq. (19) at P1 divides by (C2 - 1)(C4 - 1): zero when the axis is perpendicular
        den = (sol.ratios[1] - 1.0) * (sol.ratios[3] - 1.0)
        den_true = (sol.true_ratios[1] - 1.0) * (sol.true_ratios[3] - 1.0)
        rows.append(("(C2 - 1)(C4 - 1), the denominator of eq. (19)", f"{den:.3e}",
                     f"{den_true + 0.0:.3e}"))  # fmt: skip
    t = sol.rect_test
    verdict = "accepted" if bool(t.accepted) else "rejected"
    rows.append((f"rectangularity test (eq. 20, c true, alpha {ALPHA:g})",
                 f"z = {_f(float(t.statistic), 3)}, p = {_f(float(t.p_value), 3)}: {verdict}",
                 "rectangle" if sc.rectangle else f"not a rectangle ({sc.angle_deg:g}°)"),
                )  # fmt: skip
    eo = res.exterior_orientation
    if eo is not None:
        rows.append(("projection centre X0 [m]", _vec(np.asarray(eo["projection_centre"])),
                     _vec(cam.projection_centre)))  # fmt: skip
        rows.append(("omega, phi, kappa [deg]", _vec(np.asarray(eo["omega_phi_kappa_deg"])),
                     _vec(np.degrees(opk_from_matrix(cam.rotation_matrix)))))  # fmt: skip
    if sol.sigma > 0 and len(sol.mc_centres) > 1:
        # like for like: the Monte Carlo of an estimator beside that estimator's stated sd
        how = ("the refinement", "refinement covariance") if sol.refined_mc else (
            "the direct solution", "its own, propagated through eqs. 4-19")  # fmt: skip
        sd_mc = np.std(sol.mc_centres, axis=0, ddof=1)
        stated = ("—" if sol.stated_centre_cov is None
                  else _vec(100 * np.sqrt(np.diag(sol.stated_centre_cov)), 2))  # fmt: skip
        rows.append((f"sd of X0 [cm]: Monte Carlo of {how[0]} | stated ({how[1]})",
                     _vec(100 * sd_mc, 2), stated))  # fmt: skip
        if sol.source != "given" and len(sol.mc_focal) > 1:
            stated_c = ("not determinable" if sol.stated_focal_sd is None
                        else _f(sol.stated_focal_sd, 2) + " px")  # fmt: skip
            rows.append((f"sd of c: Monte Carlo of {how[0]} | stated ({how[1]})",
                         _f(float(np.std(sol.mc_focal, ddof=1)), 2) + " px", stated_c))  # fmt: skip
        if not sol.refined_mc and sol.refined_centre_cov is not None:
            best = _vec(100 * np.sqrt(np.diag(sol.refined_centre_cov)), 2)
            if sol.source != "given" and sol.refined_focal_sd is not None:
                best += f"; c {_f(sol.refined_focal_sd, 2)} px"
            rows.append(("sd stated by the least-squares refinement (the optimum; "
                         "mc_refine samples it)", best, "—"))  # fmt: skip
    if sol.mc_failed:
        rows.append(("Monte Carlo samples refused", f"{sol.mc_failed} of {MC_SAMPLES}",
                     sol.mc_failure))  # fmt: skip
    return tuple(rows)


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


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The four pictures and the read-out for one set of parameter values."""
    sol = solve(params)
    readout = Panel(
        key="readout", title="Read-out", kind="readout", frame=False,
        items=(Table(("quantity", "recovered", "true"), readout_rows(sol),
                     title="Recovered beside true"),),
    )  # fmt: skip
    caption = CAPTION
    if sol.focal_message:
        caption = (
            "The focal length is not determinable here: " + sol.focal_message + ". The "
            "orientation is shown with the camera's focal length. " + CAPTION
        )
    return Drawing(
        title="Exterior orientation from a parallelogram (van den Heuvel 1997)",
        panels=(_image_panel(sol), _overview_panel(sol, params), _histogram_panel(sol),
                _cloud_panel(sol), readout),
        caption=caption,
    )  # fmt: skip


def _parameters() -> tuple[Parameter, ...]:
    o, c, s = "parallelogram", "camera", "solution"
    return (
        Parameter("pg_width", "width |P1P2|", 4.0, "m", 0.1, 100.0, 0.1, group=o),
        Parameter("pg_height", "height |P1P4|", 3.0, "m", 0.1, 100.0, 0.1, group=o),
        Parameter("pg_angle", "angle at P1", 90.0, "deg", 20.0, 160.0, 1.0, group=o,
                  help="90: a rectangle."),
        Parameter("cam_focal", "focal length c", 1200.0, "px", 100.0, 20000.0, 50.0, group=c),
        Parameter("cam_distance", "distance to the centre", 10.0, "m", 1.0, 1000.0, 0.5,
                  group=c),
        Parameter("cam_tilt", "tilt of the axis from the plane normal", 40.0, "deg", 0.0,
                  85.0, 1.0, group=c, help="0: the optical axis is perpendicular to the plane."),
        Parameter("cam_azimuth", "azimuth", 30.0, "deg", -180.0, 180.0, 5.0, group=c,
                  wrap=True, help="0: seen from -Y, sides P1P2 parallel to the image plane."),
        Parameter("cam_roll", "roll about the axis", 0.0, "deg", -180.0, 180.0, 5.0,
                  group=c, wrap=True),
        Parameter("focal_source", "focal length", "rectangle", kind="choice",
                  choices=("rectangle", "ratio", "given"), group=s,
                  help="Estimate c from rectangularity (eq. 19), from the known ratio "
                  "(eq. 17), or use the camera's."),
        Parameter("sigma", "image noise sigma", 0.5, "px", 0.0, 20.0, 0.1, group=s),
        Parameter("seed", "noise seed", 1.0, "", 0.0, 1e6, 1.0, kind="int", group=s),
        Parameter("mc_refine", "Monte Carlo through the refinement", False,
                  kind="bool", group=s,
                  help="Off: the direct solution of the paper, beside its own covariance "
                  "(propagated through eqs. 4-19); on: the least-squares refinement, "
                  "beside its covariance (about twice the frame time)."),
        *view_parameters(view_kappa=35.0, view_omega=-30.0, view_distance=3.0),
    )  # fmt: skip


SHEET = Sheet(
    name="parallelogram",
    title="Parallelogram orientation",
    summary="Seed 000: distance ratios, vanishing points, shape, focal length and pose from "
    "the four corners of a parallelogram, with a Monte Carlo of the noise.",
    parameters=_parameters(),
    draw_function=draw,
    order=60,
)
