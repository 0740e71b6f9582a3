"""Scale from one known distance: ``known_distance: {"between": ["P1", "P2"], "value": d}``.

The model of step 1 (van den Heuvel 1997, eq. 5) is at arbitrary scale (``|P1| = 1``); a
known object distance between two corners fixes the scale ``lambda = d / |X_i - X_j|``
of eq. (21). Without object points the pose is then given in a frame of the plane:

- origin P1, X axis along P1 -> P2, Z axis the plane normal on the camera's side (so the
  projection centre has Z > 0), Y = Z x X (in the plane, towards P4's side);
- ``object_points`` are the corners in that frame (P1 = 0, P2 on the X axis, Z = 0), and
  ``exterior_orientation`` the pose in it: ``X - X0 = lambda R X_m`` (eq. 21).

With all object points given, the known distance must agree with them (to 1e-3 of it);
otherwise the problem is refused with a sentence naming both values.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.validation import quote
from photogeom.errors import InputError

if TYPE_CHECKING:
    from photogeom.parallelogram._work import Work

__all__ = ["CORNERS", "KnownDistance", "parse_known_distance", "plane_frame_pose", "scale_stage"]

CORNERS = ("P1", "P2", "P3", "P4")
#: Relative disagreement between a known distance and the object points that is refused.
CONSISTENCY = 1e-3

KnownDistance = tuple[int, int, float]


def parse_known_distance(value: object) -> KnownDistance:
    """``{"between": ["Pi", "Pj"], "value": d}`` -> (i, j, d), 0-based corners.

    Examples
    --------
    >>> from photogeom.parallelogram._scale import parse_known_distance
    >>> parse_known_distance({"between": ["P1", "P3"], "value": 5})
    (0, 2, 5.0)
    """
    if not isinstance(value, Mapping) or set(value) != {"between", "value"}:
        raise InputError(
            f'known_distance: expected {{"between": ["P1", "P2"], "value": d}}, got {quote(value)}'
        )
    pair = value["between"]
    if (
        not isinstance(pair, (list, tuple))
        or len(pair) != 2
        or any(p not in CORNERS for p in pair)
        or pair[0] == pair[1]
    ):
        raise InputError(
            f"known_distance.between: expected two different corners of P1..P4, got {quote(pair)}"
        )
    d = value["value"]
    ok = isinstance(d, (int, float, np.integer, np.floating)) and not isinstance(d, bool)
    if not ok or not 0.0 < float(d) < np.inf:
        raise InputError(f"known_distance.value: expected a positive number, got {quote(d)}")
    return CORNERS.index(pair[0]), CORNERS.index(pair[1]), float(d)


def plane_frame_pose(
    model: FloatArray, known: KnownDistance
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Object points (n, 4, 3), projection centre (n, 3), R (n, 3, 3) and lambda (n,) in
    the plane frame (origin P1, X along P1P2, Z the normal towards the camera) of models
    (n, 4, 3) in the photo camera frame."""
    i, j, d = known
    lam = d / np.linalg.norm(model[:, i] - model[:, j], axis=-1)
    ex = model[:, 1] - model[:, 0]
    ex /= np.linalg.norm(ex, axis=-1, keepdims=True)
    ez = np.cross(ex, model[:, 3] - model[:, 0])
    ez /= np.linalg.norm(ez, axis=-1, keepdims=True)
    away = np.einsum("ij,ij->i", ez, -model[:, 0]) < 0  # the camera is at the origin
    ez[away] *= -1.0
    ey = np.cross(ez, ex)
    R = np.stack([ex, ey, ez], axis=-2)  # rows: photo-frame vector -> plane coordinates
    X0 = -lam[:, None] * np.einsum("nij,nj->ni", R, model[:, 0])
    objects = X0[:, None, :] + lam[:, None, None] * np.einsum("nij,nkj->nki", R, model)
    return objects, X0, R, lam


def scale_stage(w: Work) -> None:
    """The known distance: the pose in the plane frame (no object points), or the check of
    the given object points."""
    known = w.inp.known_distance
    if known is None:
        return
    good = w.batch.good
    i, j, d = known
    if w.objects is not None:
        dist = np.linalg.norm(w.objects[:, i] - w.objects[:, j], axis=-1)
        off = np.abs(dist - d) > CONSISTENCY * d
        for row in good[off[good]].tolist():
            w.batch.fail(
                row,
                InputError(
                    f"known_distance: {d:g} between {CORNERS[i]} and {CORNERS[j]}, but the "
                    f"object points give {dist[row]:g}; remove one or correct it"
                ),
            )
        return
    model = w.column("model_points")
    shapes = ((w.n, 4, 3), (w.n, 3), (w.n, 3, 3), (w.n,))
    objects, X0, R, lam = (np.full(shape, np.nan) for shape in shapes)
    if good.size:
        objects[good], X0[good], R[good], lam[good] = plane_frame_pose(model[good], known)
    w.plane_objects = objects
    w.exterior = {"projection_centre": X0, "rotation_matrix": R, "scale": lam}  # angles: _result
