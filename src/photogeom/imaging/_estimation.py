"""Least-squares helpers of the plane transformations' estimation from point pairs.

Shared by every class of :mod:`photogeom.imaging._transforms`: the check of the point
pairs, a rank-checked linear least squares with column scaling, and Hartley's
normalisation (Hartley & Zisserman, "Multiple View Geometry", 2nd ed., section 4.4.4).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError, InputError


def pairs(src: ArrayLike, dst: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Control points ``src``, ``dst`` as float64 arrays of one shape (N, 2), or raise."""
    s = as_array(src, "src", (None, 2))
    d = as_array(dst, "dst", (None, 2))
    if s.ndim != 2 or d.ndim != 2:
        raise InputError(f"src, dst: expected shape (N, 2) each, got {s.shape} and {d.shape}")
    if s.shape != d.shape:
        raise InputError(f"src, dst: expected the same shape, got {s.shape} and {d.shape}")
    return s, d


def solve(design: FloatArray, rhs: FloatArray, what: str, rcond: float = 1e-10) -> FloatArray:
    """Least squares with a rank check (columns of ``design`` are scaled first)."""
    scale = np.linalg.norm(design, axis=0)
    scale[scale == 0] = 1.0
    sol, _, rank, sv = np.linalg.lstsq(design / scale, rhs, rcond=None)
    if rank < design.shape[1] or sv[-1] < rcond * sv[0]:
        raise DegenerateConfigurationError(
            f"the control points do not determine a {what} transformation "
            f"(rank {rank} of {design.shape[1]}; e.g. too few points, or points on one line)"
        )
    sol = sol / (scale[:, None] if sol.ndim == 2 else scale)
    return np.asarray(sol, dtype=np.float64)


def normalisation(points: FloatArray) -> FloatArray:
    """Hartley's similarity: centroid to the origin, mean distance sqrt(2). Shape (3, 3)."""
    centre = points.mean(axis=0)
    mean_dist = np.mean(np.linalg.norm(points - centre, axis=1))
    if not mean_dist > 0:
        raise DegenerateConfigurationError("the control points all coincide")
    s = np.sqrt(2.0) / mean_dist
    return np.array([[s, 0.0, -s * centre[0]], [0.0, s, -s * centre[1]], [0.0, 0.0, 1.0]])
