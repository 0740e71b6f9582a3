"""The photo panel of sheet "parallelogram": corners, vanishing points and the lines through
them, and labels placed where they hide nothing.

While a key is held the labels keep their texts and anchors (P1..P4, V1, V2, centred):
only their positions move, which the lab draws without working out the traces again.
Where the vanishing points are ("V1 at (-3,145, 1,393)", "V2 at infinity") is said by the
panel's title, which the lab rewrites in place."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.lab.drawing import Item, Label, Panel, Points, Polyline, Style
from photogeom.lab.sheets._parallelogram_model import FRAME_SIZE, Solution, vanishing_points

__all__ = ["FRAME", "OUTLINE", "image_panel", "photo_panel"]


#: A vanishing point farther than this (in frame widths) from the principal point counts
#: as "far": its lines run to the panel edge.
_FAR = 40.0

_CORNER = Style(color="#d62728", marker="circle", width=0.0, size=8)
OUTLINE = Style(color="#1f4e79", width=2.2)
_VP1 = Style(color="#2ca02c", width=1.0, dash="dash")
_VP2 = Style(color="#9467bd", width=1.0, dash="dash")
FRAME = Style(color="#444444", width=1.0)


def _clip(p: FloatArray, q: FloatArray, box: tuple[float, float, float, float]) -> FloatArray:
    """Liang-Barsky: the part of segment p -> q (2,) inside box (x0, x1, y0, y1); (2, 2)
    or (0, 2) when nothing is inside."""
    d = q - p
    t0, t1 = 0.0, 1.0
    for pk, qk in (
        (-d[0], p[0] - box[0]),
        (d[0], box[1] - p[0]),
        (-d[1], p[1] - box[2]),
        (d[1], box[3] - p[1]),
    ):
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
            out.append(_sampled_segments(a[good], b[good], step))
    return np.concatenate(out)


def _sampled_segments(a: FloatArray, b: FloatArray, step: float) -> FloatArray:
    """Each segment a -> b (N, 2) at n = max(2, |b - a| / step + 1) evenly spaced points
    with both ends, segment after segment (``np.linspace(0, 1, n)`` of each, in one go)."""
    d = b - a
    n = np.maximum(2, (np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) / step).astype(np.intp) + 1)
    seg = np.repeat(np.arange(len(a)), n)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n)  # 0 .. n - 1 in each segment
    t = k * (1.0 / (n - 1))[seg]
    t[np.cumsum(n) - 1] = 1.0  # linspace's exact end
    return a[seg] + t[:, None] * d[seg]


class _Grid(NamedTuple):
    """The candidate places of a block of text in a panel (see :func:`_spots`)."""

    pos: FloatArray  # (K, 2) where the label is anchored
    boxes: FloatArray  # (K, 4) its box (x0, x1, y0, y1)
    sign: FloatArray  # (K,) +1 anchored left, -1 right
    cols: FloatArray  # the distinct x0 of the boxes, and each box's index into them
    col_of: NDArray[np.intp]
    rows: FloatArray  # the distinct centre heights, and each box's index into them
    row_of: NDArray[np.intp]
    w: float
    h: float


@lru_cache(maxsize=32)
def _grid(box: tuple[float, float, float, float], lines: int, chars: int) -> _Grid:
    """The candidates of a block of ``lines`` lines of at most ``chars`` characters: a
    grid over the inside of the panel, along the left and right edges anchored so that
    the text reads inwards. The same for every frame of a panel: kept, read-only."""
    sx, sy = box[1] - box[0], box[3] - box[2]
    m = 0.02 * sx
    w = _CHAR_W * sx * chars
    h = _LINE_H * sy * lines
    ys = np.linspace(box[2] + 0.03 * sy + h / 2, box[3] - 0.03 * sy - h / 2, 13)
    xs = np.linspace(box[0] + m, max(box[0] + m, box[1] - m - w), 7)[1:-1]
    x_left = np.concatenate([np.full(len(ys), box[0] + m), np.repeat(xs, len(ys))])
    y_all = np.concatenate([ys, np.tile(ys, len(xs)), ys])
    x_pos = np.concatenate([x_left, np.full(len(ys), box[1] - m)])
    sign = np.concatenate([np.ones(len(x_left)), -np.ones(len(ys))])
    x0 = np.where(sign > 0, x_pos, x_pos - w)
    cols, col_of = np.unique(x0, return_inverse=True)
    rows, row_of = np.unique(y_all, return_inverse=True)
    grid = _Grid(
        np.column_stack([x_pos, y_all]),
        np.column_stack([x0, x0 + w, y_all - h / 2, y_all + h / 2]),
        sign,
        cols,
        col_of,
        rows,
        row_of,
        w,
        h,
    )
    for a in grid[:7]:
        a.flags.writeable = False
    return grid


def _spots(
    texts: list[str],
    near: tuple[float, float],
    obstacles: FloatArray,
    box: tuple[float, float, float, float],
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Candidate positions of a block of ``texts`` (one per line) on the grid of
    :func:`_grid`: positions (K, 2), boxes (K, 4) = (x0, x1, y0, y1), anchor signs (K,)
    (+1 left, -1 right) and the score (K, 2): obstacle points covered (with a margin of a
    third of a line) and the distance of the box centre from ``near``. One broadcast, no
    loop over candidates."""
    g = _grid(box, len(texts), max(len(t) for t in texts))
    pad = _LINE_H * (box[3] - box[2]) / 3
    # A point is inside a (padded) box when it is inside its columns and its rows: with
    # the few distinct columns and rows of the grid, the count per box is a matrix
    # product of the two tests (exact: sums of ones), not a test per box and point.
    ox, oy = obstacles[None, :, 0], obstacles[None, :, 1]
    in_col = (ox > g.cols[:, None] - pad) & (ox < (g.cols[:, None] + g.w) + pad)
    in_row = (oy > (g.rows[:, None] - g.h / 2) - pad) & (oy < (g.rows[:, None] + g.h / 2) + pad)
    hits = (in_col.astype(float) @ in_row.T.astype(float))[g.col_of, g.row_of]
    dist = np.hypot(g.boxes[:, 0] + g.w / 2 - near[0], g.pos[:, 1] - near[1])
    return g.pos, g.boxes, g.sign, np.column_stack([hits, dist])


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
        overlap = (
            (c[..., 0] < t[..., 1])
            & (t[..., 0] < c[..., 1])
            & (c[..., 2] - pad < t[..., 3])
            & (t[..., 2] < c[..., 3] + pad)
        )
        hits += 1e3 * np.count_nonzero(overlap, axis=1)
    k = int(np.lexsort((score[:, 1], hits))[0])
    b = boxes[k]
    return (
        (float(pos[k, 0]), float(pos[k, 1])),
        (float(b[0]), float(b[1]), float(b[2]), float(b[3])),
        float(sign[k]),
        float(hits[k]),
    )


def _place_labels(
    labels: list[tuple[str, Style, tuple[float, float]]],
    obstacles: FloatArray,
    taken: list[tuple[float, float, float, float]],
    box: tuple[float, float, float, float],
) -> list[Label]:
    """The vanishing-point labels inside the panel, clear of the obstacle points, of the
    labels already placed (``taken``) and of each other, each as near as possible to its
    point (a label whose point is NaN: at NaN, drawn nowhere). Both orders of placement
    are tried and the one covering the fewest points (a margin of a third of a line)
    wins. Each label is anchored at its centre, so that the anchor never changes."""
    placeable = [i for i, lab in enumerate(labels) if np.isfinite(lab[2]).all()]
    spots = {i: _spots([labels[i][0]], labels[i][2], obstacles, box) for i in placeable}
    pad = _LINE_H * (box[3] - box[2]) / 3
    best: tuple[float, list[tuple[int, tuple[float, float, float, float]]]] | None = None
    for order in (placeable, placeable[::-1]):
        placed, total, trial = list(taken), 0.0, []
        for i in order:
            _, lb, _, hits = _best_spot(spots[i], placed, pad)
            placed.append(lb)
            total += hits
            trial.append((i, lb))
        if best is None or total < best[0]:
            best = (total, trial)
        if total == 0.0:  # every label clear: nothing beats it
            break
    where = dict(best[1]) if best is not None else {}
    out: list[Label] = []
    for i, (text, style, _) in enumerate(labels):
        b = where.get(i, (math.nan,) * 4)
        out.append(Label(((b[0] + b[1]) / 2, (b[2] + b[3]) / 2), text, style, "center"))
    return out


def _vp_items(
    photo: FloatArray, vp: FloatArray, box: tuple[float, float, float, float]
) -> tuple[list[Item], list[tuple[str, Style, tuple[float, float]]], str]:
    """Lines from the corners to each vanishing point, clipped to the box, the marker of a
    vanishing point inside the box, the labels still to be placed (text, style, the point
    they belong near: the vanishing point inside the panel, else where its lines leave
    it), placed by :func:`photo_panel` once every line is known, and where the vanishing
    points are ("V1 at (-3,145, 1,393), V2 at infinity")."""
    items: list[Item] = []
    labels: list[tuple[str, Style, tuple[float, float]]] = []
    where: list[str] = []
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
        # the marker in every frame (a gap when outside): a held key moves coordinates only
        items.append(
            Points(
                np.array([[x / w, y / w]]) if inside else np.full((1, 2), np.nan),
                Style(color=style.color, marker="x", width=0.0, size=10),
                name,
            )
        )
        near = (math.nan, math.nan)  # no line in the panel: the label is drawn nowhere
        if inside:
            near = (float(x / w), float(y / w))
        elif exits:
            near = (float(exits[0][0]), float(exits[0][1]))
        labels.append((name, text_style, near))
        where.append(
            f"{name} at infinity" if abs(w) <= 1e-12 else f"{name} at ({x / w:,.0f}, {y / w:,.0f})"
        )
    return items, labels, ", ".join(where)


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
        # beside the marker on the side it points to (the text's half width further
        # out), anchored at its centre: the anchor stays while the corner moves
        side = 1.0 if d[0] > 0.3 else -1.0 if d[0] < -0.3 else 0.0
        text = f"P{i + 1}"
        x = float(pos[0]) + side * 0.5 * _CHAR_W * (box[1] - box[0]) * len(text)
        out.append(Label((x, float(pos[1])), text, anchor="center"))
    return out


def image_panel(sol: Solution, extra: tuple[Item, ...] = ()) -> Panel:
    """The photo (pixels, origin at the principal point, x right, y up): the frame, the
    corners, the vanishing points and the lines through them, labels placed clear of
    every line; ``extra`` items (the rectangle adjustment) drawn over them."""
    return photo_panel(
        sol.observed,
        float(sol.result.focal_length),
        key="image",
        title="Photo",
        extra=extra,
    )


def photo_panel(
    observed: FloatArray,
    focal_length: float,
    *,
    key: str,
    title: str,
    extra: tuple[Item, ...] = (),
) -> Panel:
    """A photo of the parallelogram (corners ``observed`` (4, 2) in pixels, y up) with
    its frame, vanishing points (for ``focal_length``) and labels, as :func:`image_panel`
    draws it, titled ``title`` and where the vanishing points are; ``extra`` items are
    drawn last and kept clear of the labels."""
    W, H = FRAME_SIZE
    box = (-W, W, -0.75 * W, 0.75 * W)
    _, vp = vanishing_points(observed, focal_length)
    frame = np.array(
        [[-W / 2, -H / 2], [W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2], [-W / 2, -H / 2]]
    )
    quad = np.vstack([observed, observed[:1]])
    vp_lines, vp_labels, where = _vp_items(observed, vp, box)
    corner_labels = _corner_labels(observed, box)
    # what stays while a key is held first (the frame, the principal point and the
    # vanishing points' markers, mostly outside): the lab moves a panel's traces from
    # the first that changed to the last
    items: list[Item] = [
        Polyline(frame, FRAME, "photo frame"),
        Points(
            np.zeros((1, 2)),
            Style(color="#444444", marker="cross", width=0.0, size=8),
            "principal point",
        ),
        *(it for it in vp_lines if isinstance(it, Points)),
        *(it for it in vp_lines if not isinstance(it, Points)),
        Polyline(quad, OUTLINE, "parallelogram"),
        Points(observed, _CORNER, "corners"),
        *corner_labels,
        *extra,
    ]
    obstacles = _obstacle_points(items, box)
    taken = [
        _label_box(lab.position, lab.text, lab.anchor, box)
        for lab in corner_labels
        if isinstance(lab, Label)
    ]
    items.extend(_place_labels(vp_labels, obstacles, taken, box))
    return Panel(
        key=key,
        title=f"{title}: {where}",
        kind="image",
        items=tuple(items),
        x_label="x [px]",
        y_label="y [px]",
        x_range=box[:2],
        y_range=box[2:],
    )
