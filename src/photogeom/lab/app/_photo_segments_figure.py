"""The segment measurement's Plotly figure: the photo, the segments as editable lines
(direction 1 red, direction 2 green, as fSpy colours them), each segment's line extended
across the photo towards its vanishing point, the vanishing points and the horizon (an
arrow at the photo's border when a point lies outside), and each segment's residual
written at its middle (green within 2 sigma, orange within 4, red beyond)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from photogeom.lab.app._photo_figure import photo_image
from photogeom.lab.app._photo_sources import Photo

__all__ = ["COLOURS", "segments_figure"]

#: Line colour of each direction (and of a third, vertical one, for later use).
COLOURS = {1: "#e8322b", 2: "#2fb344", 3: "#2f6fdf"}


def _clip(p: np.ndarray, d: np.ndarray, w: int, h: int) -> list[tuple[float, float]] | None:
    """The part of the line p + t d inside the photo's rectangle (two points) or None."""
    lo, hi = -math.inf, math.inf
    for k, (a, b) in enumerate(((-0.5, w - 0.5), (-0.5, h - 0.5))):
        if abs(d[k]) < 1e-12:
            if not a <= p[k] <= b:
                return None
            continue
        t1, t2 = (a - p[k]) / d[k], (b - p[k]) / d[k]
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    if lo > hi:
        return None
    return [(float(p[0] + t * d[0]), float(p[1] + t * d[1])) for t in (lo, hi)]


def _extensions(segments: list[dict[str, Any]], w: int, h: int) -> dict[str, Any]:
    """Each segment's line across the photo, thin and dotted (None breaks the trace)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    for seg in segments:
        u1, v1, u2, v2 = seg["uv"]
        part = _clip(np.array([u1, v1]), np.array([u2 - u1, v2 - v1]), w, h)
        if part is not None:
            xs += [part[0][0], part[1][0], None]
            ys += [part[0][1], part[1][1], None]
    return {
        "type": "scatter",
        "x": xs,
        "y": ys,
        "mode": "lines",
        "line": {"color": "rgba(255, 255, 255, 0.7)", "width": 1, "dash": "dot"},
        "hoverinfo": "skip",
        "name": "extensions",
    }


def _residual_labels(
    segments: list[dict[str, Any]], residuals: list[float], sigma: float
) -> dict[str, Any]:
    """Each segment's residual (pixels) at its middle, coloured by its size in sigma."""
    xs, ys, texts, colours = [], [], [], []
    for seg, r in zip(segments, residuals, strict=True):
        u1, v1, u2, v2 = seg["uv"]
        xs.append((u1 + u2) / 2)
        ys.append((v1 + v2) / 2)
        texts.append("—" if not math.isfinite(r) else f"{r:.2f} px")
        colours.append(
            "#cccccc"
            if not math.isfinite(r)
            else "#2fb344"
            if r <= 2 * sigma
            else "#ff9f1a"
            if r <= 4 * sigma
            else "#ff2020"
        )
    return {
        "type": "scatter",
        "x": xs,
        "y": ys,
        "mode": "text",
        "text": texts,
        "textposition": "top center",
        "textfont": {"color": colours, "size": 12},
        "hoverinfo": "skip",
        "name": "residuals",
    }


def _vanishing(
    points: list[tuple[float, float] | None], homogeneous: list[list[float]], w: int, h: int
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The vanishing points inside the photo as markers; an arrow annotation at the
    border for each one outside (or at infinity), pointing towards it."""
    xs, ys, texts, notes = [], [], [], []
    centre = np.array([(w - 1) / 2, (h - 1) / 2])
    for k, (vp, hom) in enumerate(zip(points, homogeneous, strict=True), start=1):
        inside = vp is not None and -0.5 <= vp[0] <= w - 0.5 and -0.5 <= vp[1] <= h - 0.5
        if inside and vp is not None:
            xs.append(vp[0])
            ys.append(vp[1])
            texts.append(f"VP{k}")
            continue
        if vp is not None:
            d = np.array(vp) - centre
            label = f"VP{k} ({vp[0]:,.0f}, {vp[1]:,.0f})"
        else:  # at infinity: the direction of the point
            d = np.array(hom[:2])
            label = f"VP{k} at infinity"
        part = _clip(centre, d / max(np.linalg.norm(d), 1e-12), w, h)
        if part is None:
            continue
        edge = part[1]
        unit = d / max(np.linalg.norm(d), 1e-12)
        notes.append(
            {
                "x": edge[0],
                "y": edge[1],
                "ax": float(-60 * unit[0]),
                "ay": float(-60 * unit[1]),
                "xref": "x",
                "yref": "y",
                "text": label,
                "showarrow": True,
                "arrowhead": 3,
                "arrowsize": 1.5,
                "arrowcolor": COLOURS[k],
                "font": {"color": COLOURS[k], "size": 13},
                "bgcolor": "rgba(0, 0, 0, 0.55)",
                "name": f"VP{k}",
            }
        )
    trace = {
        "type": "scatter",
        "x": xs,
        "y": ys,
        "mode": "markers+text",
        "text": texts,
        "textposition": "bottom right",
        "marker": {"symbol": "x", "size": 12, "color": "#ffd400"},
        "textfont": {"color": "#ffd400"},
        "hoverinfo": "skip",
        "name": "vanishing points",
    }
    return trace, notes


def _horizon(homogeneous: list[list[float]], w: int, h: int) -> dict[str, Any]:
    """The vanishing line of the plane (the horizon of a level plane) across the photo:
    the line through both vanishing points, l = V1 x V2 (homogeneous pixels)."""
    xs: list[float] = []
    ys: list[float] = []
    if len(homogeneous) == 2:
        a, b, c = np.cross(homogeneous[0], homogeneous[1])
        n = math.hypot(a, b)
        if n > 1e-15:
            p = -c * np.array([a, b]) / (n * n)
            part = _clip(p, np.array([-b, a]), w, h)
            if part is not None:
                xs, ys = [part[0][0], part[1][0]], [part[0][1], part[1][1]]
    return {
        "type": "scatter",
        "x": xs,
        "y": ys,
        "mode": "lines",
        "line": {"color": "#ffd400", "width": 2, "dash": "dash"},
        "hoverinfo": "skip",
        "name": "horizon",
    }


def segments_figure(
    photo: Photo, segments: list[dict[str, Any]], an: Any, direction: int, sigma: float
) -> dict[str, Any]:
    """The photo with the segments (editable lines), their extensions, residuals, the
    vanishing points and the horizon; new lines are drawn in ``direction``'s colour.

    Examples
    --------
    >>> from photogeom.lab.app._photo_lines import solve_segments
    >>> from photogeom.lab.app._photo_scene import SCENE_PP, scene_photo
    >>> segs = [{"direction": 1, "uv": [10, 10, 100, 20]}]
    >>> an = solve_segments(segs, principal_point=SCENE_PP, image_size=(900, 600))
    >>> fig = segments_figure(scene_photo(), segs, an, 1, 0.5)
    >>> [t["name"] for t in fig["data"]], len(fig["layout"]["shapes"])
    (['extensions', 'horizon', 'residuals', 'vanishing points'], 1)
    """
    w, h = photo.size
    vps, notes = _vanishing(an.vanishing_points, an.homogeneous, w, h)
    shapes = [
        {
            "type": "line",
            "xref": "x",
            "yref": "y",
            "x0": s["uv"][0],
            "y0": s["uv"][1],
            "x1": s["uv"][2],
            "y1": s["uv"][3],
            "line": {"color": COLOURS[s["direction"]], "width": 3},
            "editable": True,
            "name": f"segment {i + 1}",
        }
        for i, s in enumerate(segments)
    ]
    data = [
        _extensions(segments, w, h),
        _horizon(an.homogeneous, w, h),
        _residual_labels(segments, an.residuals, sigma),
        vps,
    ]
    layout = {
        "images": [photo_image(photo)],
        "xaxis": {"range": [-0.5, w - 0.5], "showgrid": False, "zeroline": False},
        "yaxis": {
            "range": [h - 0.5, -0.5],
            "showgrid": False,
            "zeroline": False,
            "scaleanchor": "x",
        },
        "shapes": shapes,
        "annotations": notes,
        "newshape": {"line": {"color": COLOURS[direction], "width": 3}},
        "dragmode": "drawline",
        "showlegend": False,
        "margin": {"l": 40, "r": 10, "t": 10, "b": 30},
        "height": 600,
        "plot_bgcolor": "#333333",
        "uirevision": photo.key,
    }
    return {"data": data, "layout": layout}
