"""Measured lines in the single-parallelogram solution: ``sides`` (four segments on P1P2,
P2P3, P3P4, P4P1 whose intersections are the corners, van den Heuvel 1997, section 2) and
``lines`` (further segments parallel in object space to P1->P2, ``direction_1``, and to
P1->P4, ``direction_2``, which share the vanishing points of eq. 6).

All observations enter one least-squares adjustment (``_focal_conditions``): the
observation vector is the corners (8) or the side endpoints (16), then the endpoints of
the further lines (4 each). The conditions are those of the known shape (or of the object
points) on the corners, and one per further line: its two endpoints and the vanishing
point of its direction, computed from the (adjusted) corners, are collinear::

    l = e_1 x e_2,   g = l . V / (|l_xy| |V|) = 0,   V_1 = (x_1 x x_2) x (x_4 x x_3),
                                                      V_2 = (x_1 x x_4) x (x_2 x x_3)

so that the lines refine the vanishing points, and with them the distance ratios, the
focal length and the rotation (eqs. 4-19). The corrections of a segment's endpoints are
perpendicular to its adjusted line (moving an endpoint along it changes nothing), so their
signed lengths are the ``line_residuals``. Noise-free, corners, sides and lines give the
same solution.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import quote
from photogeom.errors import InputError
from photogeom.parallelogram._lines import (
    check_segments,
    segments_to_photo,
    vanishing_point_to_pixel,
)

__all__ = [
    "LINE_FIELDS",
    "Layout",
    "corners_of",
    "line_conditions",
    "parse_lines",
    "residuals_of",
    "vanishing_points_of",
]

#: The fields of ``lines``.
LINE_FIELDS = ("direction_1", "direction_2")


@dataclass(frozen=True)
class Layout:
    """Where the observations are in the vector: corners (8) or sides (16) first, then
    ``n1`` lines of direction 1 and ``n2`` of direction 2 (4 numbers each)."""

    sides: bool
    n1: int = 0
    n2: int = 0

    @property
    def head(self) -> int:
        return 16 if self.sides else 8


def parse_lines(
    lines: object, frame: str, principal_point: object
) -> tuple[FloatArray, FloatArray]:
    """``lines`` -> the segments of each direction (N_k, 4) in the photo frame."""
    if not isinstance(lines, Mapping):
        raise InputError(
            'lines: expected {"direction_1": [[u1, v1, u2, v2], ...], "direction_2": [...]}, '
            f"got {quote(lines)}"
        )
    for key in lines:
        if key not in LINE_FIELDS and not str(key).startswith("_"):
            raise InputError(
                f"lines: unknown field {quote(key)}; valid fields are {', '.join(LINE_FIELDS)}"
            )
    out = []
    for key in LINE_FIELDS:
        value = lines.get(key, [])
        if not isinstance(value, (list, tuple, np.ndarray)):
            raise InputError(f"lines.{key}: expected a list of segments [u1, v1, u2, v2]")
        if len(value) == 0:
            out.append(np.zeros((0, 4)))
            continue
        check_segments(value, f"lines.{key}")
        seg = segments_to_photo(value, frame, principal_point, f"lines.{key}")  # type: ignore[arg-type]
        if seg.ndim != 2:
            raise InputError(
                f"lines.{key}: lines are for one problem (a list of segments), not a batch"
            )
        out.append(seg)
    return out[0], out[1]


def _h(p: NDArray) -> NDArray:
    """Points (..., 2) -> homogeneous (..., 3)."""
    return np.concatenate([p, np.ones_like(p[..., :1])], axis=-1)


def corners_of(obs: NDArray, layout: Layout) -> NDArray:
    """The corners (..., 4, 2) of observations (..., m); complex-safe."""
    if not layout.sides:
        return obs[..., :8].reshape(*obs.shape[:-1], 4, 2)
    s = obs[..., :16].reshape(*obs.shape[:-1], 4, 4)
    lines = np.cross(_h(s[..., :2]), _h(s[..., 2:]))  # (..., 4, 3): P1P2, P2P3, P3P4, P4P1
    P = np.stack([np.cross(lines[..., (k - 1) % 4, :], lines[..., k, :]) for k in range(4)], -2)
    return P[..., :2] / P[..., 2:]


def vanishing_points_of(xy: NDArray) -> NDArray:
    """The two vanishing points (..., 2, 3) of corners (..., 4, 2) (eq. 6), homogeneous,
    photo frame; complex-safe (not normalised)."""
    x = _h(xy)
    v1 = np.cross(np.cross(x[..., 0, :], x[..., 1, :]), np.cross(x[..., 3, :], x[..., 2, :]))
    v2 = np.cross(np.cross(x[..., 0, :], x[..., 3, :]), np.cross(x[..., 1, :], x[..., 2, :]))
    return np.stack([v1, v2], axis=-2)


def line_conditions(obs: NDArray, layout: Layout) -> NDArray:
    """One condition per further line (..., n1 + n2): collinear with its vanishing point."""
    V = vanishing_points_of(corners_of(obs, layout))
    seg = obs[..., layout.head :].reshape(*obs.shape[:-1], layout.n1 + layout.n2, 4)
    lines = np.cross(_h(seg[..., :2]), _h(seg[..., 2:]))
    which = np.r_[np.zeros(layout.n1, dtype=int), np.ones(layout.n2, dtype=int)]
    Vk = V[..., which, :]
    dot = np.sum(lines * Vk, axis=-1)
    return dot / (np.sqrt(lines[..., 0] ** 2 + lines[..., 1] ** 2) * np.sqrt(np.sum(Vk * Vk, -1)))


def residuals_of(obs: FloatArray, adjusted: FloatArray, layout: Layout) -> dict[str, FloatArray]:
    """Signed endpoint distances (pixels) from the adjusted lines: {"direction_1": (n1, 2),
    "direction_2": (n2, 2)} and, with sides, {"sides": (4, 2)}; obs and adjusted (m,)."""
    out: dict[str, FloatArray] = {}
    parts = [("sides", 0, 4)] if layout.sides else []
    start = layout.head
    parts += [("direction_1", start, layout.n1), ("direction_2", start + 4 * layout.n1, layout.n2)]
    for name, first, count in parts:
        a = adjusted[first : first + 4 * count].reshape(count, 2, 2)
        o = obs[first : first + 4 * count].reshape(count, 2, 2)
        d = a[:, 1] - a[:, 0]
        normal = np.stack([-d[:, 1], d[:, 0]], -1) / np.linalg.norm(d, axis=-1, keepdims=True)
        out[name] = np.einsum("kij,kj->ki", o - a, normal)
    return out


def vanishing_points_pixel(xy: FloatArray, principal_point: FloatArray | None) -> FloatArray:
    """Unit-norm homogeneous vanishing points (2, 3) of corners (4, 2), in pixels when a
    principal point is given (pixel input), else in the photo frame; w >= 0."""
    V = vanishing_points_of(xy)
    out = []
    for v in V:
        v = v / np.linalg.norm(v)
        if principal_point is not None:
            v = vanishing_point_to_pixel(v, np.zeros((3, 3)), principal_point)[0]
        elif v[2] < 0 or (v[2] == 0 and v[np.argmax(np.abs(v))] < 0):
            v = -v
        out.append(v)
    return np.stack(out)
