"""The photo of the photo page as a Plotly figure: the quadrilateral, the labels P1..P4 and
four draggable corner circles, over an invisible grid that turns a click into (u, v)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.lab.app.photo_model import PHOTO_URL, Photo

__all__ = ["figure"]


def _labels(uv: NDArray[np.float64], r: float) -> dict[str, Any]:
    """P1..P4 outside their circles, away from the quadrilateral (not over its lines):
    pushed outwards along the diagonal from the centroid, anchored away from it."""
    out = uv - uv.mean(axis=0)
    norm = np.linalg.norm(out, axis=-1, keepdims=True)
    out = np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0]))
    label_uv = uv + 1.3 * r * out
    positions = [
        ("top" if dv < -0.3 else "bottom" if dv > 0.3 else "middle")  # v grows downwards
        + " "
        + ("right" if du > 0.3 else "left" if du < -0.3 else "center")
        for du, dv in out
    ]
    return {
        "type": "scatter",
        "x": label_uv[:, 0].tolist(),
        "y": label_uv[:, 1].tolist(),
        "mode": "text",
        "text": [f"P{i + 1}" for i in range(4)],
        "textposition": positions,
        "textfont": {"color": "#ffd400", "size": 14},
        "hoverinfo": "skip",
        "name": "labels",
    }


def _click_grid(w: int, h: int) -> dict[str, Any]:
    """An invisible heatmap over the photo, only to turn a click on it into its (u, v)."""
    step = max(2.0, max(w, h) / 200.0)  # the click grid: at most 200 cells a side
    xs = np.arange(step / 2 - 0.5, w - 0.5, step)
    ys = np.arange(step / 2 - 0.5, h - 0.5, step)
    return {
        "type": "heatmap",
        "x": np.round(xs, 2).tolist(),
        "y": np.round(ys, 2).tolist(),
        "z": np.zeros((len(ys), len(xs)), dtype=np.int8).tolist(),
        "opacity": 0.0,
        "showscale": False,
        "hoverinfo": "none",
        "name": "click",
    }


def _corner_shapes(uv: NDArray[np.float64], r: float) -> list[dict[str, Any]]:
    """The four corners as circles of radius ``r`` (px), editable shapes P1..P4."""
    return [
        {
            "type": "circle",
            "xref": "x",
            "yref": "y",
            "x0": u - r,
            "x1": u + r,
            "y0": v - r,
            "y1": v + r,
            "line": {"color": "#ff2020", "width": 2},
            "fillcolor": "rgba(255, 32, 32, 0.25)",
            "name": f"P{i + 1}",
        }
        for i, (u, v) in enumerate(uv)
    ]


def photo_image(photo: Photo) -> dict[str, Any]:
    """The photo as a Plotly layout image on pixel axes: pixel (u, v) centred on (u, v)."""
    w, h = photo.size
    return {
        "source": f"{PHOTO_URL}{photo.key}",
        "xref": "x",
        "yref": "y",
        "x": -0.5,
        "y": -0.5,
        "sizex": w,
        "sizey": h,
        "sizing": "stretch",
        "xanchor": "left",
        "yanchor": "top",
        "layer": "below",
    }


def _layout(photo: Photo, shapes: list[dict[str, Any]]) -> dict[str, Any]:
    """The photo as the layout image, axes in pixels (v down), equal aspect."""
    w, h = photo.size
    return {
        "images": [photo_image(photo)],
        "xaxis": {
            "range": [-0.5, w - 0.5],
            "showgrid": False,
            "zeroline": False,
            "title": {"text": "u [px]"},
            "constrain": "domain",
        },
        "yaxis": {
            "range": [h - 0.5, -0.5],
            "showgrid": False,
            "zeroline": False,
            "scaleanchor": "x",
            "title": {"text": "v [px]"},
            "constrain": "domain",
        },
        "shapes": shapes,
        "showlegend": False,
        "margin": {"l": 50, "r": 10, "t": 10, "b": 40},
        "height": 560,
        "plot_bgcolor": "white",
        "dragmode": "pan",
        "uirevision": photo.key,
    }


def figure(photo: Photo, corners: Any) -> dict[str, Any]:
    """The photo with the quadrilateral and four draggable corner circles (pixels).

    Parameters
    ----------
    photo : Photo
        The photo shown (served at ``/api/photo/<key>``).
    corners : array-like, shape (4, 2)
        P1..P4 in pixels (u right, v down), in cyclic order.

    Returns
    -------
    dict
        A Plotly figure ``{"data": [click grid, outline, labels], "layout": {...}}``
        whose ``layout.shapes`` are the four corner circles.

    Examples
    --------
    >>> from photogeom.lab.app.photo import DEFAULT_CORNERS, default_photo, figure
    >>> fig = figure(default_photo(), DEFAULT_CORNERS)
    >>> [trace["name"] for trace in fig["data"]]
    ['click', 'rectangle', 'labels']
    >>> [shape["name"] for shape in fig["layout"]["shapes"]]
    ['P1', 'P2', 'P3', 'P4']
    """
    uv = np.asarray(corners, dtype=float)
    w, h = photo.size
    r = max(5.0, 0.012 * max(w, h))
    ring = np.vstack([uv, uv[:1]])
    outline = {
        "type": "scatter",
        "x": ring[:, 0].tolist(),
        "y": ring[:, 1].tolist(),
        "mode": "lines",
        "line": {"color": "#ffd400", "width": 2},
        "hoverinfo": "skip",
        "name": "rectangle",
    }
    return {
        "data": [_click_grid(w, h), outline, _labels(uv, r)],
        "layout": _layout(photo, _corner_shapes(uv, r)),
    }
