"""The outputs of :func:`~photogeom.parallelogram.orient_parallelogram` beyond the paper's
single image of four corners, and their JSON (``OrientationResult.to_json`` and
``from_json`` call :func:`extra_to_json` and :func:`extra_from_json`):

- ``shape_test``: the chi-square test of the shape conditions (van den Heuvel 1997,
  eq. 20 generalised to any number of conditions, ``_focal_conditions``);
- ``camera``: the camera whenever a pose exists (focal length, principal point in pixels
  when the input was in pixels, projection centre, rotation matrix, omega-phi-kappa), the
  block the camera export reads: a read-only mapping whose pose is the exterior
  orientation's (``_result_parts.PoseCamera``), a dict when read back from JSON;
- ``vanishing_points`` and ``line_residuals`` when lines were measured;
- ``relative_orientations``: one relative orientation per further image (the first is also
  ``relative_orientation``), and ``image_tests``: the shape test of each further image;
- ``object_points``: the corners in the plane frame, from a known distance (``_scale``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import quote
from photogeom.errors import InputError

__all__ = ["EXTRA_FIELDS", "ShapeTestResult", "extra_from_json", "extra_to_json"]

#: The optional output fields, written only when present.
EXTRA_FIELDS = (
    "shape_test",
    "camera",
    "vanishing_points",
    "line_residuals",
    "relative_orientations",
    "image_tests",
    "object_points",
)


@dataclass(frozen=True, eq=False)
class ShapeTestResult:
    """The test of the known shape conditions of each problem: ``statistic`` =
    ``v^T v / sigma^2`` of the adjustment, chi-square with ``dof`` degrees of freedom (the
    number of conditions, less one where the focal length was estimated from them).

    Attributes
    ----------
    statistic, p_value : ndarray, shape (...)
    accepted : ndarray of bool, shape (...)
        ``p_value >= alpha`` (where dof is 0: True, nothing to test).
    dof : int
    alpha : float
    conditions : tuple of str
        The conditions tested, e.g. ``("angle_deg = 80", "P1P2/P2P3 = 1.5")`` or
        ``("object points",)``.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> xy = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> res = orient_parallelogram(xy, frame="photo", focal_length=200.0,
    ...                            shape={"angle_deg": 80}, refine=False)
    >>> t = res.shape_test
    >>> t.dof, t.conditions, bool(t.accepted)
    (1, ('angle_deg = 80',), False)
    """

    statistic: FloatArray
    p_value: FloatArray
    accepted: NDArray[np.bool_]
    dof: int
    alpha: float
    conditions: tuple[str, ...]

    def to_json(self, pick: Callable[[Any], Any]) -> dict[str, Any]:
        """The JSON object of one problem (``pick`` selects it from the arrays)."""
        return {
            "statistic": pick(self.statistic),
            "p_value": pick(self.p_value),
            "accepted": pick(self.accepted),
            "dof": self.dof,
            "alpha": self.alpha,
            "conditions": list(self.conditions),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ShapeTestResult:
        """One problem's test back from its JSON object."""
        try:
            return cls(
                statistic=_array(data["statistic"]),
                p_value=_array(data["p_value"]),
                accepted=np.array(bool(data["accepted"])),
                dof=int(data["dof"]),
                alpha=float(data["alpha"]),
                conditions=tuple(str(c) for c in data["conditions"]),
            )
        except (KeyError, TypeError) as exc:
            raise InputError(f"result: shape_test: missing or bad field {exc}") from None


def _array(value: Any) -> FloatArray:
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"result: expected numbers or null, got {quote(value)}") from None


def _pick_tree(value: Any, pick: Callable[[Any], Any]) -> Any:
    if isinstance(value, Mapping):
        return {k: _pick_tree(v, pick) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_pick_tree(v, pick) for v in value]
    if hasattr(value, "to_json"):
        return value.to_json(pick)
    if isinstance(value, (str, int, float, bool)):
        return value
    return pick(value)


def extra_to_json(result: Any, pick: Callable[[Any], Any]) -> dict[str, Any]:
    """The optional output fields of one problem that are present."""
    out: dict[str, Any] = {}
    for key in EXTRA_FIELDS:
        value = getattr(result, key, None)
        if value is not None:
            out[key] = _pick_tree(value, pick)
    return out


def _tree_from_json(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _tree_from_json(v) for k, v in value.items()}
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        return [_tree_from_json(v) for v in value]
    if isinstance(value, str):
        return value
    return _array(value)


def extra_from_json(data: Mapping[str, Any]) -> dict[str, Any]:
    """The optional output fields read back (arrays as float64, leading shape ())."""
    out: dict[str, Any] = {}
    for key in EXTRA_FIELDS:
        value = data.get(key)
        if value is None:
            continue
        if key == "shape_test":
            out[key] = ShapeTestResult.from_json(value)
        elif key == "image_tests":
            out[key] = [None if t is None else ShapeTestResult.from_json(t) for t in value]
        else:
            out[key] = _tree_from_json(value)
    return out
