"""The parts of an :class:`~photogeom.parallelogram.OrientationResult` (``_result``): the
rectangularity test (van den Heuvel 1997, eq. 20), the exterior orientation (eqs. 21-26),
the relative orientation (section 7) and the second solution of the planar ambiguity, frozen
dataclasses that also read as mappings, as the JSON does; and the camera block of a result
with a pose.

What follows from a part's other fields is made when first read where the solver left it
out (:class:`_Derived`): omega, phi, kappa of the exterior orientation's rotation (the
compiled kernel writes no angles) and the test's ``accepted`` (``p_value >= alpha``), so that
a batch pays for them only if it reads them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix

__all__ = [
    "DictCopies",
    "ExteriorOrientationResult",
    "Part",
    "PoseCamera",
    "RectangularityResult",
    "RelativeOrientationResult",
    "SecondSolution",
    "field_names",
]


@functools.cache
def field_names(kind: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(kind))


class Part(Mapping[str, Any]):
    """A frozen dataclass that also reads as a mapping of its (non-None) fields."""

    __slots__ = ()

    def _keys(self) -> tuple[str, ...]:
        return tuple(k for k in field_names(type(self)) if getattr(self, k) is not None)

    def __getitem__(self, key: str) -> Any:
        # the fields (a _Derived one made on first access), nothing else of the dataclass
        value = getattr(self, key) if key in field_names(type(self)) else None
        if value is None:
            raise KeyError(key)
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys())

    def __len__(self) -> int:
        return len(self._keys())


@dataclass(frozen=True, eq=False)
class RectangularityResult(Part):
    """The rectangularity test (van den Heuvel 1997, eq. 20) of each problem.

    Attributes
    ----------
    statistic : ndarray, shape (...)
        ``|z|``, the standardised misclosure of the right angle.
    p_value : ndarray, shape (...)
    accepted : ndarray of bool, shape (...)
        ``p_value >= alpha`` (made from them when first read where the solver left it out).
    alpha : float
        The significance level.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> res = orient_parallelogram(
    ...     [[-80, -60], [90, -50], [70, 70], [-60, 50]], frame="photo", focal_length=200.0,
    ...     shape="rectangle", object_points=[[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    >>> r = res.rectangularity
    >>> bool(r.accepted), r.alpha, r["alpha"]
    (False, 0.05, 0.05)
    """

    statistic: FloatArray
    p_value: FloatArray
    accepted: NDArray[np.bool_]
    alpha: float


@dataclass(frozen=True, eq=False)
class ExteriorOrientationResult(Part):
    """The exterior orientation ``X - X0 = scale * R @ X_m`` (eq. 21) of each problem.

    Attributes
    ----------
    projection_centre : ndarray, shape (..., 3)
        X0, object units.
    rotation_matrix : ndarray, shape (..., 3, 3)
        R, photo frame to object space.
    omega_phi_kappa_deg : ndarray, shape (..., 3)
        The angles of R = R_omega R_phi R_kappa, degrees. A result that
        ``orient_parallelogram`` built without them (the compiled kernel writes none)
        computes them from R when first read: a batch pays for them only if it reads them.
    scale : ndarray, shape (...)
        lambda, object units per model unit.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> res = orient_parallelogram(
    ...     [[-80, -60], [90, -50], [70, 70], [-60, 50]], frame="photo", focal_length=200.0,
    ...     shape="rectangle", object_points=[[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    >>> eo = res.exterior_orientation
    >>> eo.rotation_matrix.shape, eo["projection_centre"].shape
    ((3, 3), (3,))
    >>> eo.omega_phi_kappa_deg.round(3).tolist() == eo["omega_phi_kappa_deg"].round(3).tolist()
    True
    """

    projection_centre: FloatArray
    rotation_matrix: FloatArray
    omega_phi_kappa_deg: FloatArray
    scale: FloatArray


@dataclass(frozen=True, eq=False)
class RelativeOrientationResult(Part):
    """The relative orientation of a second image (section 7) of each problem.

    Attributes
    ----------
    rotation_matrix : ndarray, shape (..., 3, 3)
        Camera 2 to camera 1.
    base_direction : ndarray, shape (..., 3)
        ``base / |base|``.
    base : ndarray, shape (..., 3)
        Projection centre 2 in the camera-1 frame, model-1 units (``|P1| = 1``).
    scale_ratio : ndarray, shape (...)
        lambda of eq. (28).
    omega_phi_kappa_deg : ndarray, shape (..., 3)
        The angles of rotation_matrix, degrees.
    focal_length : ndarray, shape (...), or None
        Of that image (in ``relative_orientations``: given, or estimated from it).

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> xy = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> xy2 = [[-70, -65], [95, -45], [80, 75], [-55, 48]]
    >>> res = orient_parallelogram(xy, frame="photo", focal_length=200.0, refine=False,
    ...                            second_image={"image_points": xy2, "focal_length": 200.0})
    >>> ro = res.relative_orientation
    >>> float(np.linalg.norm(ro.base_direction)), ro["rotation_matrix"].shape
    (1.0, (3, 3))
    """

    rotation_matrix: FloatArray
    base_direction: FloatArray
    base: FloatArray
    scale_ratio: FloatArray
    omega_phi_kappa_deg: FloatArray
    focal_length: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class SecondSolution(Part):
    """The other solution of the two-fold planar ambiguity found by the refinement.

    Attributes
    ----------
    model_points : ndarray, shape (..., 4, 3)
        The corners of the other solution, photo camera frame, ``|P1| = 1``.
    residual_rms : ndarray, shape (...)
        Its RMS reprojection residual, image units.
    found : ndarray of bool, shape (...)
        Where a distinct second minimum was found (NaN outputs elsewhere).
    rotation_matrix, projection_centre, omega_phi_kappa_deg : ndarray or None
        Its pose, with object points.

    Examples
    --------
    >>> import numpy as np
    >>> s = SecondSolution(np.zeros((4, 3)), np.array(0.1), np.array(True))
    >>> sorted(s)
    ['found', 'model_points', 'residual_rms']
    """

    model_points: FloatArray
    residual_rms: FloatArray
    found: NDArray[np.bool_]
    rotation_matrix: FloatArray | None = None
    projection_centre: FloatArray | None = None
    omega_phi_kappa_deg: FloatArray | None = None


class DictCopies:
    """``copy()``, ``|`` and ``a | b`` of a read-only or lazily filled mapping, as plain
    dicts of its items (``items()``, which such a mapping may make in one pass)."""

    __slots__ = ()

    def copy(self) -> dict[str, Any]:
        """A plain dict of the same entries (the arrays shared), as ``dict.copy``."""
        return dict(self.items())  # type: ignore[attr-defined]

    def __or__(self, other: Mapping[str, Any]) -> dict[str, Any]:
        return self.copy() | dict(other)

    def __ror__(self, other: Mapping[str, Any]) -> dict[str, Any]:
        return dict(other) | self.copy()


class _Derived:
    """A field of a part that follows from its other fields, where the solver left it out
    (a batch pays for it only if it reads it): ``make(part)``, made on first access and
    kept in the instance's ``__dict__``, which a given value fills."""

    __slots__ = ("make", "name")

    def __init__(self, name: str, make: Callable[[Any], Any]) -> None:
        self.name, self.make = name, make

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            raise AttributeError(self.name)
        value = obj.__dict__[self.name] = self.make(obj)
        return value


def _angles(part: ExteriorOrientationResult | SecondSolution) -> FloatArray | None:
    """omega, phi, kappa of the part's rotation in degrees (NaN where it is; None without
    one): the compiled kernel and the numpy engine write no angles."""
    R = part.rotation_matrix
    return None if R is None else np.degrees(opk_from_matrix(R, check=False))


def _accepted(test: RectangularityResult) -> NDArray[np.bool_]:
    """``p_value >= alpha`` (False where the p-value is NaN: not tested, or failed)."""
    return np.asarray(test.p_value >= test.alpha)


ExteriorOrientationResult.omega_phi_kappa_deg = _Derived("omega_phi_kappa_deg", _angles)  # type: ignore[assignment]
SecondSolution.omega_phi_kappa_deg = _Derived("omega_phi_kappa_deg", _angles)  # type: ignore[assignment]
RectangularityResult.accepted = _Derived("accepted", _accepted)  # type: ignore[assignment]


class PoseCamera(DictCopies, Mapping[str, Any]):
    """The ``camera`` block of a result with a pose: its own entries (``focal_length``, the
    ``principal_point`` of pixel input) and the exterior orientation's
    ``projection_centre``, ``rotation_matrix`` and ``omega_phi_kappa_deg``, read from it (so
    that the angles are made only when read).

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram
    >>> xy = [[-80, -60], [90, -50], [70, 70], [-60, 50]]
    >>> res = orient_parallelogram([xy, xy], frame="photo", focal_length=200.0, refine=False,
    ...     object_points=[[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    >>> cam = res.camera
    >>> list(cam)
    ['focal_length', 'projection_centre', 'rotation_matrix', 'omega_phi_kappa_deg']
    >>> cam["omega_phi_kappa_deg"] is res.exterior_orientation.omega_phi_kappa_deg
    True
    """

    __slots__ = ("_exterior", "_own")
    _POSE = ("projection_centre", "rotation_matrix", "omega_phi_kappa_deg")

    def __init__(self, own: Mapping[str, Any], exterior: Mapping[str, Any]) -> None:
        self._own, self._exterior = dict(own), exterior

    def __getitem__(self, key: str) -> Any:
        if key in self._POSE:
            return self._exterior[key]
        return self._own[key]

    def __iter__(self) -> Iterator[str]:
        yield "focal_length"
        yield from self._POSE
        yield from (k for k in self._own if k != "focal_length")

    def __len__(self) -> int:
        return len(self._own) + len(self._POSE)

    def __repr__(self) -> str:
        return f"PoseCamera({dict(self)!r})"
