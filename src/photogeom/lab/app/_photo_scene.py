"""The default photo of the photo page: a rendered scene of a known camera.

A wall (the plane Y = 0, standing on the ground) and the ground (Z = 0, in front of the
wall, Y < 0), seen obliquely by a camera with c = 1000 px and the principal point at the
image centre. The wall carries a dark panel (a rectangle 3.0 m x 1.8 m) and the ground a
paved rectangle of 0.5 m tiles (4.0 m x 2.5 m); the two rectangles lie in perpendicular
planes and share the direction X. Every pixel's ray (2 x 2 samples, averaged) is
intersected with both planes, the nearer hit kept. Nothing is downloaded: the scene is
drawn here, so its truth (the camera) is known exactly and shown beside the estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.core.rotation import opk_from_matrix
from photogeom.lab.app._photo_sources import Photo
from photogeom.lab.render.plotly import encode_png

__all__ = [
    "SCENE_FOCAL",
    "SCENE_PP",
    "SCENE_SIZE",
    "SceneTruth",
    "default_measurement",
    "ground_segments",
    "panel_segments",
    "render_scene",
    "scene_photo",
    "scene_truth",
    "truth_json",
]

#: The scene camera: focal length (pixels), image (columns, rows), principal point.
SCENE_FOCAL = 1000.0
SCENE_SIZE = (900, 600)
SCENE_PP = ((SCENE_SIZE[0] - 1) / 2.0, (SCENE_SIZE[1] - 1) / 2.0)
#: Projection centre and the point looked at (metres).
_EYE = np.array([-4.5, -6.0, 1.6])
_TARGET = np.array([2.4, 0.0, 0.8])
#: The panel on the wall: X from .. to, Z from .. to (metres, Y = 0).
PANEL = (0.8, 3.8, 0.6, 2.4)
#: The paved rectangle on the ground: X from .. to, Y from .. to (metres, Z = 0).
PAVING = (0.5, 4.0, -3.0, -0.5)
_TILE = 0.5


@dataclass(frozen=True)
class SceneTruth:
    """The camera that rendered the scene: R (photo frame -> object), X0, c, principal
    point, and the angles omega, phi, kappa (degrees) of R."""

    rotation: NDArray[np.float64]
    projection_centre: NDArray[np.float64]
    focal_length: float
    principal_point: tuple[float, float]
    omega_phi_kappa_deg: NDArray[np.float64]

    def project(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Object points (n, 3) -> pixels (n, 2): X - X0 = lambda R (x, y, -c)."""
        q = (np.asarray(points, float) - self.projection_centre) @ self.rotation
        x = -self.focal_length * q[:, 0] / q[:, 2]
        y = -self.focal_length * q[:, 1] / q[:, 2]
        u0, v0 = self.principal_point
        return np.column_stack([x + u0, v0 - y])


@cache
def scene_truth() -> SceneTruth:
    """The scene's camera: x horizontal, the optical axis through the target point.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import scene_truth
    >>> t = scene_truth()
    >>> t.focal_length, t.principal_point
    (1000.0, (449.5, 299.5))
    """
    z = _EYE - _TARGET
    z = z / np.linalg.norm(z)  # the photo frame's z points back, towards the viewer
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=-1)
    opk = np.degrees(opk_from_matrix(R))
    return SceneTruth(R, _EYE.copy(), SCENE_FOCAL, SCENE_PP, opk)


def _segment(a: NDArray[np.float64], b: NDArray[np.float64]) -> list[float]:
    """The inner 10 % .. 90 % stretch of the image of the object segment a -> b."""
    uv = scene_truth().project(np.array([a + 0.1 * (b - a), a + 0.9 * (b - a)]))
    return [float(v) for v in uv.ravel()]


def ground_segments() -> dict[str, list[list[float]]]:
    """The paved rectangle's four sides as segments: direction 1 along X (its near and
    far side), direction 2 along Y (its left and right side), noise-free pixels.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import ground_segments
    >>> [len(v) for v in ground_segments().values()]
    [2, 2]
    """
    x0, x1, y0, y1 = PAVING
    p = [np.array(v, float) for v in ([x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0])]
    return {
        "direction_1": [_segment(p[0], p[1]), _segment(p[3], p[2])],
        "direction_2": [_segment(p[0], p[3]), _segment(p[1], p[2])],
    }


def panel_segments() -> dict[str, list[list[float]]]:
    """The wall panel's four sides: direction 1 along X (bottom, top), direction 3
    vertical (Z: left, right), noise-free pixels.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import panel_segments
    >>> sorted(panel_segments())
    ['direction_1', 'direction_3']
    """
    x0, x1, z0, z1 = PANEL
    p = [np.array(v, float) for v in ([x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1])]
    return {
        "direction_1": [_segment(p[0], p[1]), _segment(p[3], p[2])],
        "direction_3": [_segment(p[0], p[3]), _segment(p[1], p[2])],
    }


def _hits(
    t: SceneTruth, d: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(wall hit?, X, Y or Z on the hit plane, valid) for ray directions ``d``."""
    X0 = t.projection_centre
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_g = np.where(d[..., 2] < -1e-12, -X0[2] / d[..., 2], np.inf)
        lam_w = np.where(d[..., 1] > 1e-12, -X0[1] / d[..., 1], np.inf)
    zw = X0[2] + lam_w * d[..., 2]
    lam_w = np.where(np.isfinite(lam_w) & (zw >= 0), lam_w, np.inf)
    wall = lam_w < lam_g
    lam = np.minimum(lam_w, lam_g)
    finite = np.isfinite(lam)
    lam = np.where(finite, lam, 0.0)
    X = X0[0] + lam * d[..., 0]
    second = np.where(wall, X0[2] + lam * d[..., 2], X0[1] + lam * d[..., 1])
    return wall, X, second, finite


def _between(a: NDArray[np.float64], low: float, high: float) -> NDArray[np.bool_]:
    return (a >= low) & (a <= high)


@cache
def render_scene() -> NDArray[np.uint8]:
    """The scene as an RGB image (rows, columns, 3).

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import render_scene
    >>> render_scene().shape
    (600, 900, 3)
    """
    t = scene_truth()
    cols, rows = SCENE_SIZE
    off = np.array([-0.25, 0.25])
    u = np.arange(cols)[None, :, None, None] + off[None, None, :, None]
    v = np.arange(rows)[:, None, None, None] + off[None, None, None, :]
    x = np.broadcast_to(u - t.principal_point[0], (rows, cols, 2, 2))
    y = np.broadcast_to(t.principal_point[1] - v, (rows, cols, 2, 2))
    R = t.rotation
    d = R[:, 0] * x[..., None] + R[:, 1] * y[..., None] - t.focal_length * R[:, 2]
    wall, X, S, finite = _hits(t, d)
    rgb = np.empty((*wall.shape, 3))
    rgb[:] = (0.72, 0.82, 0.95)  # sky
    brick = 0.82 - 0.06 * ((np.floor(S / 0.25) % 2) == 0)
    wall_rgb = np.stack([brick, 0.93 * brick, 0.82 * brick], axis=-1)
    px0, px1, pz0, pz1 = PANEL
    panel = wall & _between(X, px0, px1) & _between(S, pz0, pz1)
    wall_rgb[panel] = (0.12, 0.2, 0.36)
    ground_rgb = np.stack([0.5 + 0 * X, 0.5 + 0 * X, 0.47 + 0 * X], axis=-1)
    gx0, gx1, gy0, gy1 = PAVING
    paving = ~wall & _between(X, gx0, gx1) & _between(S, gy0, gy1)
    light = ((np.floor((X - gx0) / _TILE) + np.floor((S - gy0) / _TILE)) % 2) == 0
    ground_rgb[paving & light] = (0.92, 0.88, 0.78)
    ground_rgb[paving & ~light] = (0.7, 0.35, 0.25)
    hit = np.where(wall[..., None], wall_rgb, ground_rgb)
    rgb = np.where(finite[..., None], hit, rgb).mean(axis=(2, 3))
    return np.ascontiguousarray(np.clip(255.0 * rgb + 0.5, 0, 255).astype(np.uint8))


@cache
def scene_photo() -> Photo:
    """The rendered scene as the page's photo (key ``"scene"``), with its calibration.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import scene_photo
    >>> photo = scene_photo()
    >>> photo.key, photo.size, photo.focal_length
    ('scene', (900, 600), 1000.0)
    """
    image = render_scene()
    return Photo(
        "scene",
        "A wall and the ground (rendered, c = 1000 px)",
        image,
        encode_png(image),
        "image/png",
        SCENE_FOCAL,
        SCENE_PP,
    )


def _tile_edges() -> dict[str, list[list[float]]]:
    """Two edges between the paving's tiles: one along X (at Y = -1.5 m), one along Y (at
    X = 2.5 m), as further segments of the two directions."""
    x0, x1, y0, y1 = PAVING
    along_x = _segment(np.array([x0, -1.5, 0.0]), np.array([x1, -1.5, 0.0]))
    along_y = _segment(np.array([2.5, y0, 0.0]), np.array([2.5, y1, 0.0]))
    return {"direction_1": [along_x], "direction_2": [along_y]}


def default_measurement() -> dict[str, Any]:
    """The photo tool's starting measurement of the scene, in fSpy's three-point manner:
    the paving as a rectangle in the ground plane (``"plane": "xy"``: its four sides and
    two tile edges as lines, |P1P2| = 3.5 m known) and lines along the other axes on the
    wall (the panel's top and bottom along X, its sides along Z), so that the principal
    point is estimated. The input JSON of ``photogeom orient``, with ``_photo`` naming the
    photo.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> doc = default_measurement()
    >>> [len(v) for v in doc["parallelograms"][0]["lines"].values()], doc["principal_point"]
    ([3, 3], 'estimate')
    >>> {axis: len(v) for axis, v in doc["axis_lines"].items()}
    {'x': 2, 'z': 2}
    """
    sides, tiles = ground_segments(), _tile_edges()
    lines = {key: sides[key] + tiles[key] for key in ("direction_1", "direction_2")}
    panel = panel_segments()
    x0, x1, _, _ = PAVING
    return {
        "frame": "pixel",
        "principal_point": "estimate",
        "focal_length": None,
        "sigma": 0.5,
        "axis_lines": {"x": panel["direction_1"], "z": panel["direction_3"]},
        "parallelograms": [
            {
                "lines": lines,
                "shape": "rectangle",
                "plane": "xy",
                "known_distance": {"between": ["P1", "P2"], "value": x1 - x0},
            }
        ],
        "_photo": {"key": "scene", "name": "scene.png", "size": list(SCENE_SIZE)},
    }


def truth_json() -> dict[str, Any]:
    """The scene's camera as the photo tool shows it beside the estimate: c, the
    principal point, omega/phi/kappa (degrees) and X0 in the frame of the default
    measurement's rectangle (the paving: origin at its corner P1, X along P1P2, Z up;
    the scene's axes, shifted).

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import truth_json
    >>> truth_json()["projection_centre"]
    [-5.0, -3.0, 1.6]
    """
    t = scene_truth()
    x0, _, y0, _ = PAVING
    origin = np.array([x0, y0, 0.0])
    return {
        "focal_length": t.focal_length,
        "principal_point": list(t.principal_point),
        "omega_phi_kappa_deg": [float(v) for v in t.omega_phi_kappa_deg],
        "projection_centre": [round(float(v), 12) for v in t.projection_centre - origin],
        "frame": "the paving's plane frame: origin at its corner (0.5, -3.0, 0) m, X along "
        "the wall, Z up",
    }
