"""The typed result of :func:`~photogeom.parallelogram._camera.orient_camera` and its JSON.

``to_json`` gives the output JSON of a camera problem: ``camera`` {focal_length,
principal_point, projection_centre, rotation_matrix, omega_phi_kappa_deg, covariance}
(the block that ``photogeom export-camera`` reads), ``parallelograms`` (one result per
item), ``line_residuals``, ``redundancy``, ``global_test`` and ``warnings``;
``from_json`` reads it back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from photogeom.errors import InputError

__all__ = ["CameraBlock", "CameraResult", "GlobalTest", "ParallelogramResult", "plain"]


def plain(value: Any) -> Any:
    """numpy values as JSON values (NaN and inf as null), recursively.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._camera_result import plain
    >>> plain({"a": np.array([1.0, np.nan]), "b": np.float64(2.5), "c": np.bool_(True)})
    {'a': [1.0, None], 'b': 2.5, 'c': True}
    """
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def _arrays(value: Any) -> Any:
    """JSON lists of numbers back to float arrays (other values unchanged)."""
    if isinstance(value, Mapping):
        return {k: _arrays(v) for k, v in value.items()}
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, int | float | list) and not isinstance(v, bool) for v in value)
    ):
        try:
            return np.asarray(value, dtype=np.float64)
        except ValueError:
            return [_arrays(v) for v in value]
    return value


@dataclass(frozen=True)
class CameraBlock:
    """The one camera: pixels (or the photo units) and metres; angles in degrees.

    ``projection_centre`` is None when no object points fix the datum (the rotation is
    then relative to the first parallelogram's plane frame). ``covariance`` holds
    ``focal_length`` (variance), ``principal_point`` (2, 2), ``rotation`` (3, 3; the
    small rotation vector in the photo camera frame, rad^2), ``omega_phi_kappa_deg``
    (3, 3; deg^2) and ``projection_centre`` (3, 3) where determined.
    """

    focal_length: float
    principal_point: Any
    projection_centre: Any
    rotation_matrix: Any
    omega_phi_kappa_deg: Any
    covariance: dict[str, Any]


@dataclass(frozen=True)
class ParallelogramResult:
    """One parallelogram of the camera problem.

    ``vanishing_points`` (2, 3): unit homogeneous [u, v, w] of P1 -> P2 and P1 -> P4 in
    the input frame, from the adjusted camera and sides, with ``covariance``
    {"vanishing_points": (2, 3, 3)}; ``object_points`` (4, 3) in the object frame (None
    when nothing fixes its size); ``model_points`` (4, 3) in the photo camera frame with
    ``|P1| = 1``; ``exterior_orientation`` {projection_centre, rotation_matrix,
    omega_phi_kappa_deg, scale} (X = X0 + scale R m) or None; the adjusted shape;
    ``residuals`` per measurement kind (pixels).
    """

    vanishing_points: Any
    covariance: dict[str, Any]
    object_points: Any
    model_points: Any
    exterior_orientation: dict[str, Any] | None
    width_height_ratio: float
    angle_deg: float
    residuals: dict[str, Any]


@dataclass(frozen=True)
class GlobalTest:
    """``chi2 = sum (v / sigma)^2`` with ``dof`` = the redundancy; None fields when dof = 0."""

    sigma0: float | None
    chi2: float
    dof: int
    p_value: float | None
    alpha: float
    accepted: bool | None


#: Fields of the result that older outputs do not have.
_OPTIONAL = ("axis_vanishing_points", "axis_vanishing_point_covariance", "axis_line_residuals")


@dataclass(frozen=True)
class CameraResult:
    """The result of orient_camera (``to_json`` / ``from_json``).

    Examples
    --------
    >>> from photogeom.parallelogram._camera_result import CameraResult
    >>> CameraResult.from_json({"camera": 1})
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: camera result: missing field 'status'
    """

    status: str
    message: str | None
    frame: str
    datum: str
    camera: CameraBlock
    parallelograms: tuple[ParallelogramResult, ...]
    redundancy: int
    global_test: GlobalTest
    iterations: int
    warnings: tuple[str, ...]
    #: The vanishing points of the object frame's X, Y, Z (unit homogeneous, input frame).
    axis_vanishing_points: dict[str, Any] = field(default_factory=dict)
    #: Their 3 x 3 covariances (None without an adjustment).
    axis_vanishing_point_covariance: dict[str, Any] = field(default_factory=dict)
    #: Per axis with axis_lines: the endpoint distances (n, 2) from the adjusted lines.
    axis_line_residuals: dict[str, Any] = field(default_factory=dict)

    @property
    def line_residuals(self) -> list[dict[str, Any]]:
        """Per parallelogram, the endpoint distances (pixels) of its sides and lines."""
        return [
            {k: v for k, v in p.residuals.items() if k != "image_points"}
            for p in self.parallelograms
        ]

    def to_json(self) -> dict[str, Any]:
        """The output JSON (plain lists, NaN as null)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["camera"] = asdict(self.camera)
        out["parallelograms"] = [asdict(p) for p in self.parallelograms]
        out["global_test"] = asdict(self.global_test)
        out["line_residuals"] = self.line_residuals
        return dict(plain(out))

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> CameraResult:
        """Read the output JSON back."""
        names = [f.name for f in fields(cls) if f.name not in _OPTIONAL]
        for name in names:
            if name not in data:
                raise InputError(f"camera result: missing field {name!r}")
        try:
            camera = CameraBlock(**_arrays(dict(data["camera"])))
            items = tuple(ParallelogramResult(**_arrays(dict(p))) for p in data["parallelograms"])
            test = GlobalTest(**data["global_test"])
        except (TypeError, ValueError) as exc:
            raise InputError(f"camera result: {exc}") from None
        values = {n: data[n] for n in names}
        values.update({n: _arrays(dict(data[n])) for n in _OPTIONAL if data.get(n) is not None})
        values.update(
            camera=camera,
            parallelograms=items,
            global_test=test,
            warnings=tuple(data["warnings"]),
        )
        return cls(**values)
