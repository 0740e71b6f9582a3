"""The photo tool's solve: a measurement (the input JSON of ``photogeom orient``, a camera
problem, docs/cameras.md) in, everything the page draws out.

:func:`solve_measurement` checks the measurement, drops the parallelograms that are not
complete yet (fewer than two segments of a direction and no corners or sides), solves
the rest with :func:`photogeom.parallelogram.orient_camera` (van den Heuvel 1997:
coplanar parallel lines, several parallelograms sharing one camera) and answers the
read-out rows, the vanishing points with their standard deviations, the horizon, every
segment's residual and the check overlay (:mod:`._photo_overlay`). A measurement that
cannot be solved yet is no error: ``{"ok": false, "message": ...}`` with the vanishing
points that can already be fitted, so the page shows progress while the user measures.
A malformed one raises InputError (the endpoint's 400).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from photogeom.errors import InputError, PhotogeomError
from photogeom.lab.app._photo_overlay import check_overlay, horizon_segment
from photogeom.lab.app._photo_readout import line_residuals, readout_rows
from photogeom.lab.app._photo_scene import truth_json
from photogeom.lab.app._photo_sources import (
    MOTORCYCLE_FOCAL,
    MOTORCYCLE_PP,
    PHOTOS,
    Photo,
    sample_truth,
)
from photogeom.lab.app._photo_vanishing import (
    AXES,
    DIRECTIONS,
    fitted_vanishing_points,
    horizon_pair,
    solved_vanishing_points,
)
from photogeom.parallelogram import CameraResult, camera_problem_of_json, orient_camera_problem

__all__ = [
    "Measurement",
    "read_measurement",
    "solve_measurement",
    "truth_of",
]

_ITEM = re.compile(r"parallelograms\[(\d+)\]")


@dataclass(frozen=True)
class Measurement:
    """A checked measurement: the photo it names, the camera problem for orient_camera
    (``doc``: the comments dropped, incomplete parallelograms and axes with one segment
    left out), which of the input's parallelograms ``doc`` holds (``kept``), and the
    axes left out (``short_axes``)."""

    photo: Photo
    source: dict[str, Any]
    doc: dict[str, Any]
    kept: tuple[int, ...]
    incomplete: tuple[int, ...]
    short_axes: tuple[str, ...] = ()

    @property
    def solvable(self) -> bool:
        """Something is left to solve: a parallelogram or an axis."""
        return bool(self.doc.get("parallelograms") or self.doc.get("axis_lines"))

    @property
    def sigma(self) -> float:
        """The standard deviation of a measured coordinate, pixels (orient_camera's
        default, 1, when it is not a positive number: null, or refused by the solve)."""
        value = self.doc.get("sigma")
        if not isinstance(value, int | float) or isinstance(value, bool):
            return 1.0
        return float(value) if math.isfinite(value) and 0 < value <= 1e6 else 1.0


def _photo_of(doc: Mapping[str, Any], store: Any) -> Photo:
    meta = doc.get("_photo")
    if not isinstance(meta, Mapping) or not isinstance(meta.get("key"), str):
        raise InputError('_photo: expected {"key": "<photo key>", ...} naming the photo measured')
    photo = store.get(meta["key"])
    if photo is None:
        raise InputError(
            f"_photo.key: the photo {meta['key'][:40]!r} is not held by the lab (it may have "
            "expired): load it again"
        )
    return photo


def _segment_count(item: Mapping[str, Any], key: str) -> int:
    lines = item.get("lines")
    segs = lines.get(key) if isinstance(lines, Mapping) else None
    return len(segs) if isinstance(segs, list) else 0


def _is_incomplete(item: Any) -> bool:
    """Lines alone with fewer than two segments of a direction: not solvable yet."""
    if not isinstance(item, Mapping):
        return False  # orient_camera names what is wrong with it
    if item.get("image_points") is not None or item.get("sides") is not None:
        return False
    return min(_segment_count(item, key) for key in DIRECTIONS) < 2


def _check_segments(segs: Any, name: str) -> None:
    """Segments that are left out of the solve (too few yet), checked as orient_camera
    would check them."""
    if segs is None:
        return
    if not isinstance(segs, list):
        raise InputError(f"{name}: expected a list of segments [u1, v1, u2, v2]")
    for j, seg in enumerate(segs):
        ok = isinstance(seg, list) and len(seg) == 4
        ok = ok and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in seg
        )
        if not ok or max(abs(float(v)) for v in seg) > 1e9:
            raise InputError(f"{name}[{j}]: expected four finite numbers [u1, v1, u2, v2] (pixels)")


def _check_loose_segments(item: Mapping[str, Any], index: int) -> None:
    lines = item.get("lines")
    if lines is None:
        return
    if not isinstance(lines, Mapping):
        raise InputError(f"parallelograms[{index}].lines: expected {{direction_1, direction_2}}")
    for key in DIRECTIONS:
        _check_segments(lines.get(key), f"parallelograms[{index}].lines.{key}")


def _complete_axes(value: Any) -> tuple[Any, tuple[str, ...]]:
    """``axis_lines`` without the axes of one segment (checked), and those axes."""
    if not isinstance(value, Mapping):
        return value, ()  # orient_camera names what is wrong with it
    short = tuple(a for a in AXES if isinstance(value.get(a), list) and len(value[a]) == 1)
    for axis in short:
        _check_segments(value[axis], f"axis_lines.{axis}")
    kept = {k: v for k, v in value.items() if k not in short}
    return (kept if any(kept.get(a) for a in AXES) or set(kept) - set(AXES) else None), short


def read_measurement(data: Any, *, store: Any = PHOTOS) -> Measurement:
    """Check a measurement and find its photo; InputError names the first bad field.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> m = read_measurement(default_measurement())
    >>> m.photo.key, m.kept, m.incomplete
    ('scene', (0,), ())
    >>> read_measurement({"parallelograms": []})
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: _photo: expected {"key": "<photo key>", ...} naming the photo measured
    """  # noqa: E501
    if not isinstance(data, Mapping):
        raise InputError(f"measurement: expected a JSON object, got {type(data).__name__}")
    photo = _photo_of(data, store)
    items = data.get("parallelograms")
    if items is not None and not isinstance(items, list):
        raise InputError("parallelograms: expected a list of parallelograms")
    items = items or []
    for k, item in enumerate(items):
        plane = item.get("plane") if isinstance(item, Mapping) else None
        if plane is not None and not isinstance(plane, str):  # (a list would raise TypeError)
            raise InputError(
                f'parallelograms[{k}].plane: expected "xy", "xz" or "yz", got '
                f"{type(plane).__name__}"
            )
    incomplete = tuple(k for k, item in enumerate(items) if _is_incomplete(item))
    for k in incomplete:
        _check_loose_segments(items[k], k)
    kept = tuple(k for k in range(len(items)) if k not in incomplete)
    doc = {k: v for k, v in data.items() if not str(k).startswith("_")}
    doc["parallelograms"] = [items[k] for k in kept]
    axes, short = _complete_axes(data.get("axis_lines"))
    doc.pop("axis_lines", None)
    if axes is not None:
        doc["axis_lines"] = axes
    if not doc["parallelograms"] and axes is not None:
        del doc["parallelograms"]  # axis lines alone
    return Measurement(photo, dict(data), doc, kept, incomplete, short)


def _original_names(message: str, kept: tuple[int, ...]) -> str:
    """``parallelograms[k]`` of the solved list renamed to the input's index."""

    def rename(match: re.Match[str]) -> str:
        k = int(match.group(1))
        return f"parallelograms[{kept[k]}]" if k < len(kept) else match.group(0)

    return _ITEM.sub(rename, message)


def _unsolved(m: Measurement, message: str, started: float) -> dict[str, Any]:
    return {
        "ok": False,
        "message": message,
        "vanishing_points": fitted_vanishing_points(m.source, m.sigma, m.photo.size),
        "solve_ms": 1e3 * (time.perf_counter() - started),
    }


def _need_more(m: Measurement) -> str:
    """What to add: the first incomplete rectangle's or axis's missing segments."""
    items = m.source.get("parallelograms") or []
    if m.incomplete:
        k = m.incomplete[0]
        counts = [_segment_count(items[k], key) for key in DIRECTIONS]
        return (
            f"Draw at least two segments of each direction of rectangle {k + 1} (now "
            f"{counts[0]} of direction 1, {counts[1]} of direction 2)."
        )
    if m.short_axes:
        return f"Draw a second line along the {m.short_axes[0].upper()} axis."
    return (
        "Measure a rectangle (two segments along each of its two directions, or its four "
        "corners) or lines along two axes."
    )


def truth_of(photo: Photo) -> dict[str, Any] | None:
    """The known camera of a photo: all of it for the rendered scene and the chessboard,
    the calibration (focal length, principal point) of the Middlebury motorcycle, None for
    an upload.

    Examples
    --------
    >>> from photogeom.lab.app._photo_sources import default_photo
    >>> truth_of(default_photo())["focal_length"]
    994.978
    """
    if photo.key == "scene":
        return truth_json()
    if photo.key == "chessboard":
        return sample_truth()
    if photo.key == "motorcycle":
        return {
            "focal_length": MOTORCYCLE_FOCAL,
            "principal_point": list(MOTORCYCLE_PP),
            "frame": "the Middlebury calibration (Scharstein et al. 2014); no pose is known",
        }
    return None


def solve_measurement(data: Any, *, store: Any = PHOTOS) -> dict[str, Any]:
    """The answer of ``POST /api/photo/solve`` (docs/photo.md) for a measurement.

    Parameters
    ----------
    data : dict
        The measurement: the input JSON of ``photogeom orient`` with ``_photo`` naming
        the photo (its key in the photo store).
    store : photo store
        Where the photo is found by its key.

    Returns
    -------
    dict
        ``{"ok": true, "readout", "camera", "vanishing_points", "horizon", "residuals",
        "overlay", "warnings", "truth", "solve_ms"}`` or ``{"ok": false, "message",
        "vanishing_points", "solve_ms"}``.

    Raises
    ------
    InputError
        A malformed measurement (a bad field, named).

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> out = solve_measurement(default_measurement())
    >>> out["ok"], round(out["camera"]["focal_length"], 1)
    (True, 1000.0)
    >>> empty = {**default_measurement(), "parallelograms": [], "axis_lines": None}
    >>> solve_measurement(empty)["message"]
    'Measure a rectangle (two segments along each of its two directions, or its four corners) or lines along two axes.'
    """  # noqa: E501
    started = time.perf_counter()
    with np.errstate(all="ignore"):  # hostile numbers: the results are checked instead
        return _solve(read_measurement(data, store=store), started)


def _solve(m: Measurement, started: float) -> dict[str, Any]:
    if not m.solvable:
        return _unsolved(m, _need_more(m), started)
    try:
        problem = camera_problem_of_json(m.doc)  # parsed once, for the solve too
    except InputError as exc:
        raise InputError(_original_names(str(exc), m.kept)) from None
    try:
        result = orient_camera_problem(problem)
    except PhotogeomError as exc:
        text = f"No camera from this measurement yet: {_original_names(str(exc), m.kept)}"
        if m.incomplete or m.short_axes:
            text += f". {_need_more(m)}"
        return _unsolved(m, text, started)
    return _answer(m, result, truth_of(m.photo), started)


def _answer(m: Measurement, result: CameraResult, truth: Any, started: float) -> dict[str, Any]:
    vps = solved_vanishing_points(m.source, m.kept, result, m.photo.size)
    warnings = list(result.warnings)
    if m.incomplete or m.short_axes:
        warnings.append(_need_more(m) + " It is left out until then.")
    residuals = line_residuals(m, result)
    out: dict[str, Any] = {
        "ok": True,
        "warnings": warnings,
        "readout": readout_rows(result, m.photo.size, residuals, truth),
        "camera": asdict(result.camera),  # to_json()'s block; orjson writes the arrays
        "truth": truth,
        "vanishing_points": vps,
        "horizon": horizon_segment(horizon_pair(vps, m.source, m.kept), m.photo.size),
        "residuals": residuals,
        "overlay": check_overlay(result, m.photo.size),
    }
    out["solve_ms"] = 1e3 * (time.perf_counter() - started)
    return out
