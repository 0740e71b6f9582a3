"""The photo tool's vanishing points, before and after a solve, and the horizon's pair.

Before a solve (too few lines yet) each direction with two or more segments has its
vanishing point fitted alone (:func:`photogeom.parallelogram.fit_vanishing_point`). After
it they come from the adjusted camera with their covariances propagated by
``orient_camera``: the three object axes' (``axis_vanishing_points``) when the axes are
measured (axis lines or a rectangle's ``plane``), else each rectangle's two directions.
A rectangle's directions are named by its ``plane`` ("xz": P1 -> P2 along X, P1 -> P4
along Z); without axes the first rectangle's plane frame is the object frame, so its
directions are X and Y; others are unnamed (``axis`` None).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from photogeom.errors import PhotogeomError
from photogeom.lab.app._photo_overlay import vanishing_point_entry
from photogeom.parallelogram import CameraResult, fit_vanishing_point

__all__ = [
    "AXES",
    "DIRECTIONS",
    "axes_of",
    "fitted_vanishing_points",
    "horizon_pair",
    "solved_vanishing_points",
]

#: The object frame's axes as ``axis_lines`` names them.
AXES = ("x", "y", "z")
#: The two directions of a parallelogram's lines (P1 -> P2 and P1 -> P4).
DIRECTIONS = ("direction_1", "direction_2")
_PLANE_AXES = {"xy": ("x", "y"), "xz": ("x", "z"), "yz": ("y", "z")}


def axes_of(item: Any, index: int, *, with_axes: bool) -> tuple[str | None, str | None]:
    """The object axes of a parallelogram's two directions: its ``plane``, else x and y
    for the first one when no axes are measured (the object frame is its plane frame),
    else unknown.

    Examples
    --------
    >>> axes_of({}, 0, with_axes=False), axes_of({"plane": "yz"}, 3, with_axes=True)
    (('x', 'y'), ('y', 'z'))
    >>> axes_of({}, 0, with_axes=True), axes_of({}, 1, with_axes=False)
    ((None, None), (None, None))
    """
    plane = item.get("plane") if isinstance(item, Mapping) else None
    if isinstance(plane, str) and plane in _PLANE_AXES:
        return _PLANE_AXES[plane]
    return ("x", "y") if index == 0 and not with_axes else (None, None)


def _uses_axes(source: Mapping[str, Any]) -> bool:
    lines = source.get("axis_lines")
    items = source.get("parallelograms") or []
    planes = any(isinstance(p, Mapping) and p.get("plane") for p in items)
    return planes or (isinstance(lines, Mapping) and any(lines.get(a) for a in AXES))


def _fit(segments: Any, sigma: float, name: str) -> Any:
    try:
        return fit_vanishing_point(segments, sigma, name=name)
    except PhotogeomError:
        return None


def fitted_vanishing_points(
    source: Mapping[str, Any], sigma: float, size: tuple[int, int]
) -> list[dict[str, Any]]:
    """The vanishing points of every axis and direction with two or more segments, each
    fitted alone (what the page can show before the camera is solved)."""
    out: list[dict[str, Any]] = []
    with_axes = _uses_axes(source)
    given = source.get("axis_lines")
    lines: Mapping[str, Any] = given if isinstance(given, Mapping) else {}
    for axis in AXES:
        segs = lines.get(axis)
        ok = isinstance(segs, list) and len(segs) >= 2
        vp = _fit(segs, sigma, f"axis_lines.{axis}") if ok else None
        if vp is not None:
            out.append(vanishing_point_entry(vp.point, vp.covariance, size, axis, None, None))
    items = source.get("parallelograms")
    for k, item in enumerate(items if isinstance(items, list) else []):
        if not isinstance(item, Mapping) or not isinstance(item.get("lines"), Mapping):
            continue
        axes = axes_of(item, k, with_axes=with_axes)
        for j, key in enumerate(DIRECTIONS):
            segs = item["lines"].get(key)
            vp = _fit(segs, sigma, key) if isinstance(segs, list) and len(segs) >= 2 else None
            if vp is not None:
                out.append(vanishing_point_entry(vp.point, vp.covariance, size, axes[j], k, j + 1))
    return out


def solved_vanishing_points(
    source: Mapping[str, Any], kept: tuple[int, ...], result: CameraResult, size: tuple[int, int]
) -> list[dict[str, Any]]:
    """The vanishing points of the solved camera, with their sigma in pixels."""
    out: list[dict[str, Any]] = []
    axis_vps = getattr(result, "axis_vanishing_points", None) or {}
    axis_cov = getattr(result, "axis_vanishing_point_covariance", None) or {}
    for axis in AXES:
        if axis in axis_vps:
            cov = axis_cov.get(axis)
            out.append(vanishing_point_entry(axis_vps[axis], cov, size, axis, None, None))
    items = source.get("parallelograms") or []
    for pos, k in enumerate(kept):
        item = result.parallelograms[pos]
        axes = axes_of(items[k], k, with_axes=bool(axis_vps))
        cov = item.covariance.get("vanishing_points")
        for j in range(2):
            if axes[j] is not None and axis_vps:
                continue  # the axis's own entry above
            C = None if cov is None else np.asarray(cov)[j]
            V = np.asarray(item.vanishing_points)[j]
            out.append(vanishing_point_entry(V, C, size, axes[j], k, j + 1))
    return out


def horizon_pair(
    vps: list[dict[str, Any]], source: Mapping[str, Any], kept: tuple[int, ...]
) -> list[dict[str, Any]]:
    """The two vanishing points whose line is the horizon: of the first rectangle's
    plane (by its axes, or its own two directions), else of the XY plane."""
    by_axis = {e["axis"]: e for e in vps if e["axis"] is not None}
    items = source.get("parallelograms") or []
    if kept:
        k = kept[0]
        own = [e for e in vps if e.get("parallelogram") == k]
        if len(own) == 2:
            return own
        axes = axes_of(items[k], k, with_axes=True)
        if axes[0] in by_axis and axes[1] in by_axis:
            return [by_axis[axes[0]], by_axis[axes[1]]]
    if "x" in by_axis and "y" in by_axis:
        return [by_axis["x"], by_axis["y"]]
    return []
