"""Synthetic parallelogram problems for the tests of photogeom's van den Heuvel solver.

A parallelogram in the plane Z = 0 (width along X, height at ``angle`` from it), seen by a
camera at a random position above it looking at its centre with a random roll.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogeom.core.camera import FrameCamera


@dataclass
class Case:
    object_points: np.ndarray  # (n, 4, 3)
    photo_points: np.ndarray  # (n, 4, 2)
    focal_length: np.ndarray  # (n,)
    rotation_matrix: np.ndarray  # (n, 3, 3)
    projection_centre: np.ndarray  # (n, 3)
    width_height_ratio: np.ndarray  # (n,)
    angle: np.ndarray  # (n,) radians


def parallelogram(width, height, angle):
    w, h, a = (np.asarray(v, float) for v in (width, height, angle))
    z = np.zeros_like(w)
    return np.stack(
        [
            np.stack([z, z, z], -1),
            np.stack([w, z, z], -1),
            np.stack([w + h * np.cos(a), h * np.sin(a), z], -1),
            np.stack([h * np.cos(a), h * np.sin(a), z], -1),
        ],
        -2,
    )


def look_at(centre, target, roll):
    """R (photo frame -> object) of a camera at ``centre`` whose axis points at target."""
    back = centre - target
    back /= np.linalg.norm(back, axis=-1, keepdims=True)  # camera +z (points behind it)
    up = np.broadcast_to([0.0, 0.0, 1.0], back.shape).copy()
    up[np.abs(back[..., 2]) > 0.99] = [0.0, 1.0, 0.0]
    xa = np.cross(up, back)
    xa /= np.linalg.norm(xa, axis=-1, keepdims=True)
    ya = np.cross(back, xa)
    R0 = np.stack([xa, ya, back], -1)
    cr, sr = np.cos(roll), np.sin(roll)
    z, o = np.zeros_like(roll), np.ones_like(roll)
    Rr = np.stack(
        [np.stack([cr, -sr, z], -1), np.stack([sr, cr, z], -1), np.stack([z, z, o], -1)], -2
    )
    return R0 @ Rr


def random_cases(rng, n, *, rectangle=False, min_tilt_deg=20.0, max_tilt_deg=70.0, c=None):
    width = rng.uniform(1.0, 6.0, n)
    height = rng.uniform(1.0, 6.0, n)
    angle = np.full(n, np.pi / 2) if rectangle else rng.uniform(0.6, 2.5, n)
    obj = parallelogram(width, height, angle)
    centre = obj.mean(axis=-2)
    tilt = np.radians(rng.uniform(min_tilt_deg, max_tilt_deg, n))
    azim = rng.uniform(-np.pi, np.pi, n)
    dist = rng.uniform(8.0, 30.0, n)
    direction = np.stack(
        [np.sin(tilt) * np.cos(azim), np.sin(tilt) * np.sin(azim), np.cos(tilt)], -1
    )
    X0 = centre + dist[:, None] * direction + rng.normal(0, 0.5, (n, 3))
    R = look_at(X0, centre + rng.normal(0, 0.3, (n, 3)), rng.uniform(-np.pi, np.pi, n))
    f = rng.uniform(500.0, 3000.0, n) if c is None else np.full(n, float(c))
    cam = FrameCamera(f, X0, R)
    xy = cam.project(obj)
    return Case(obj, xy, f, R, X0, width / height, angle)


def camera_frame(case: Case) -> np.ndarray:
    """True corners in the photo camera frame scaled to |P1| = 1, (n, 4, 3)."""
    p = np.einsum(
        "nji,nkj->nki", case.rotation_matrix, case.object_points - case.projection_centre[:, None]
    )
    return p / np.linalg.norm(p[:, :1], axis=-1, keepdims=True)


def numpy_refined_from(case: Case, xy: np.ndarray, table: np.ndarray, sigma: float):
    """The numpy engine's refinement of ``case`` (rows ``xy``, measured with ``sigma``) from
    the compiled kernel's direct solution ``table`` (n, N_OUT): the reference the compiled
    refinement and its covariances are held to."""
    from photogeom.parallelogram import _kernel_layout, refine_parallelogram

    start = _kernel_layout.columns(table)
    return refine_parallelogram(
        xy,
        case.focal_length,
        estimate_focal=False,
        shape="parallelogram",
        initial_model_points=start["model_points"],
        object_points=case.object_points,
        initial_rotation=start["rotation_matrix"],
        initial_centre=start["projection_centre"],
        initial_scale=start["scale"],
        sigma=np.full(len(xy), sigma),
    )
