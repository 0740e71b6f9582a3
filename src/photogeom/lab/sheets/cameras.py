"""Sheet "cameras": one or two frame cameras above the object (Grabmaier (ITC), sheet
"Camera(s) above the object").

parameters -> scene (3-D polylines) -> frame cameras (projection with clipping) and the
view camera -> Drawing. The overview shows the object, its vertical projection onto a
horizontal plane, each camera's projection centre and square image frame joined to it, and
the image of the object drawn in each (enlarged) image plane; one image panel per camera
shows the photo in photo coordinates (mm) with its frame. Nothing is cut at the frame:
points outside it stay visible, as in Grabmaier's sheet, to show coverage errors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera, project_polylines
from photogeom.core.rotation import matrix_from_opk
from photogeom.core.validation import as_positive
from photogeom.errors import InputError
from photogeom.lab.drawing import (
    Drawing,
    Item,
    Panel,
    Points,
    Polyline,
    Style,
    Table,
    steady_range,
)
from photogeom.lab.scenes import Scene, get_scene
from photogeom.lab.scenes.base import coarse_grid, drop_collinear
from photogeom.lab.sheets._relief import (
    RELIEF_PARAMETERS,
    RELIEF_STYLE,
    TILT_STYLE,
    displacement_items,
    displacements,
    ground_points,
)
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import LayerSpec, overview_panel, scene_layers, view_parameters

__all__ = ["CAMERA_COLORS", "SHEET", "camera_from_params", "draw", "frame_corners", "overlap"]

SCENES = ("dtm", "box", "buildings", "landscape")
CAMERA_COLORS = ("#d62728", "#2ca02c")
#: Aerial defaults: a wide-angle camera (c = 153 mm, 230 mm frame) 900 m above the DTM's
#: mean height, base 540 m: a vertical stereo pair with 60 % forward overlap.
HEIGHT = 970.0
BASE = 540.0


def _camera_parameters(i: int, x0: float) -> tuple[Parameter, ...]:
    g = f"camera {i}"
    p = f"cam{i}_"
    return (
        Parameter(
            p + "c", f"camera {i}: principal distance c", 153.0, "mm", 10.0, 2000.0, 1.0, group=g
        ),
        Parameter(
            p + "xh", f"camera {i}: principal point x_h", 0.0, "mm", -200.0, 200.0, 1.0, group=g
        ),
        Parameter(
            p + "yh", f"camera {i}: principal point y_h", 0.0, "mm", -200.0, 200.0, 1.0, group=g
        ),
        Parameter(
            p + "frame",
            f"camera {i}: frame size",
            230.0,
            "mm",
            1.0,
            1000.0,
            5.0,
            group=g,
            help="Side of the square image frame.",
        ),
        Parameter(p + "x0", f"camera {i}: X0", x0, "m", -1e5, 1e5, 10.0, group=g),
        Parameter(p + "y0", f"camera {i}: Y0", 0.0, "m", -1e5, 1e5, 10.0, group=g),
        Parameter(p + "z0", f"camera {i}: Z0", HEIGHT, "m", -1e5, 1e5, 10.0, group=g),
        Parameter(
            p + "omega", f"camera {i}: omega", 0.0, "deg", -180.0, 180.0, 1.0, group=g, wrap=True
        ),
        Parameter(
            p + "phi", f"camera {i}: phi", 0.0, "deg", -180.0, 180.0, 1.0, group=g, wrap=True
        ),
        Parameter(
            p + "kappa", f"camera {i}: kappa", 0.0, "deg", -180.0, 180.0, 1.0, group=g, wrap=True
        ),
    )


def camera_from_params(params: Mapping[str, ParamValue], i: int) -> FrameCamera:
    """Camera ``i`` (1 or 2) from the sheet's parameters: photo coordinates in mm, object
    in metres (R = R_omega R_phi R_kappa, angles given in degrees).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.cameras import camera_from_params
    >>> cam = camera_from_params(get_sheet("cameras").resolve(), 1)
    >>> float(cam.principal_distance), cam.projection_centre.tolist()
    (153.0, [-270.0, 0.0, 970.0])
    """
    return _camera(_camera_key(params, i))


@lru_cache(maxsize=16)
def _camera(key: tuple[float, ...]) -> FrameCamera:
    """The camera of the values ``key`` (:func:`_camera_key`), built once while they stay
    (the other camera, and every camera while the view moves); read-only arrays."""
    v = dict(zip(_CAMERA_KEYS, key, strict=True))
    opk = np.radians([v["omega"], v["phi"], v["kappa"]])
    cam = FrameCamera(v["c"], [v["x0"], v["y0"], v["z0"]], matrix_from_opk(opk), (v["xh"], v["yh"]))
    for a in (cam.principal_distance, cam.projection_centre, cam.rotation_matrix):
        a.flags.writeable = False
    cam.principal_point.flags.writeable = False
    return cam


def frame_corners(camera: FrameCamera, frame: float) -> FloatArray:
    """The square frame's corners (4, 2) in photo coordinates (mm), centred on the
    fiducial centre (0, 0); ``frame`` is the side in mm (InputError unless positive).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.cameras import camera_from_params, frame_corners
    >>> frame_corners(camera_from_params(get_sheet("cameras").resolve(), 1), 230.0)
    array([[-115., -115.],
           [ 115., -115.],
           [ 115.,  115.],
           [-115.,  115.]])
    """
    h = float(as_positive(frame, "frame")) / 2
    return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])


def _in_plane(camera: FrameCamera, xy: FloatArray, scale: float) -> FloatArray:
    """Photo points (N, 2) in mm placed on the positive image plane drawn ``scale`` times
    enlarged: X0 + scale/1000 * R (x - x_h, y - y_h, -c), metres; NaN rows stay NaN."""
    k = scale / 1000.0
    R = camera.rotation_matrix
    # X0 + k R (x - x_h, y - y_h, -c): one (N, 2) x (2, 3) product and one shift
    shift = camera.projection_centre - k * float(camera.principal_distance) * R[:, 2]
    shift = shift - (k * R[:, :2]) @ camera.principal_point
    return xy @ (k * R[:, :2]).T + shift


#: A polygon's vertices (x, y) in order, as plain floats: the footprints have four
#: vertices and their intersection at most eight, too few for array operations to pay.
Polygon = list[tuple[float, float]]


def _footprint(camera: FrameCamera, frame: float, height: float) -> FloatArray | None:
    """The frame's corners on the plane Z = height (4, 2), or None if a corner ray does not
    reach it downwards in front of the camera."""
    corners = _footprint_corners(camera, frame, height)
    return None if corners is None else np.array(corners)


def _footprint_corners(camera: FrameCamera, frame: float, height: float) -> Polygon | None:
    """:func:`_footprint` as plain floats: X0 + t R (x - x_h, y - y_h, -c) with t such that
    the point lies on Z = height, for the corners of :func:`frame_corners`."""
    R = camera.rotation_matrix.tolist()
    X, Y, Z = camera.projection_centre.tolist()
    xh, yh = camera.principal_point.tolist()
    c = float(camera.principal_distance)
    h = float(as_positive(frame, "frame")) / 2
    out = []
    for x, y in ((-h, -h), (h, -h), (h, h), (-h, h)):  # frame_corners
        v = (x - xh, y - yh, -c)
        d = [r[0] * v[0] + r[1] * v[1] + r[2] * v[2] for r in R]
        t = (height - Z) / d[2] if d[2] != 0.0 else math.nan
        if not (math.isfinite(t) and t > 0.0):
            return None
        out.append((X + t * d[0], Y + t * d[1]))
    return out


def _clip_polygon(subject: Polygon, clipper: Polygon) -> Polygon:
    """Sutherland-Hodgman: the part of polygon ``subject`` inside the convex polygon
    ``clipper``, both counter-clockwise."""
    out = subject
    for (ax, ay), (bx, by) in zip(clipper, clipper[1:] + clipper[:1], strict=True):
        if not out:
            break
        ex, ey = bx - ax, by - ay
        side = [ex * (y - ay) - ey * (x - ax) for x, y in out]  # >= 0: inside
        kept: Polygon = []
        for k, (x, y) in enumerate(out):
            j = (k + 1) % len(out)
            if side[k] >= 0:
                kept.append((x, y))
            if (side[k] >= 0) != (side[j] >= 0):  # the edge to the next vertex crosses
                t = side[k] / (side[k] - side[j])
                nx, ny = out[j]
                kept.append((x + t * (nx - x), y + t * (ny - y)))
        out = kept
    return out


def _area(poly: Polygon) -> float:
    """Signed area (shoelace), positive for counter-clockwise vertices."""
    if len(poly) < 3:
        return 0.0
    following = poly[1:] + poly[:1]
    return 0.5 * sum(x * yn - y * xn for (x, y), (xn, yn) in zip(poly, following, strict=True))


def _ccw(poly: Polygon) -> Polygon:
    return poly if _area(poly) >= 0 else poly[::-1]


def overlap(
    cams: tuple[FrameCamera, FrameCamera], frames: tuple[float, float], height: float
) -> float | None:
    """Stereo overlap: the area common to both footprints on Z = height divided by the
    first footprint's area (0..1), or None if a footprint is unbounded.

    Parameters
    ----------
    cams : (FrameCamera, FrameCamera)
        Single cameras, photo coordinates in mm, object in metres.
    frames : (float, float)
        Sides of the square frames, mm.
    height : float
        Height Z of the horizontal plane, metres.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.cameras import camera_from_params, overlap
    >>> params = get_sheet("cameras").resolve()
    >>> pair = (camera_from_params(params, 1), camera_from_params(params, 2))
    >>> round(overlap(pair, (230.0, 230.0), 0.0), 3)  # at the height of the object's centre
    0.63
    """
    if not math.isfinite(height):
        raise InputError(f"height: expected a finite height in metres, got {height!r}")
    fa = _footprint_corners(cams[0], frames[0], height)
    fb = _footprint_corners(cams[1], frames[1], height)
    if fa is None or fb is None:
        return None
    a, b = _ccw(fa), _ccw(fb)
    return _area(_clip_polygon(a, b)) / _area(a)


@lru_cache(maxsize=16)
def _overlap(
    key1: tuple[float, ...], key2: tuple[float, ...], frame1: float, frame2: float, height: float
) -> float | None:
    """:func:`overlap` of the cameras of the values ``key1`` and ``key2`` (see
    :func:`_camera_key`), kept while both stay (the view moves)."""
    return overlap((_camera(key1), _camera(key2)), (frame1, frame2), height)


@lru_cache(maxsize=8)
def _coarse_object(scene_name: str) -> FloatArray:
    """The scene's lines for the small image-plane copies: grid layers at every second
    line (:func:`coarse_grid`), the others whole; NaN-joined, read-only."""
    scene = get_scene(scene_name)
    gap = np.full((1, 3), np.nan)
    pieces = [q for layer in scene.layers for q in (coarse_grid(layer.lines), gap)][:-1]
    out = np.concatenate(pieces)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _vertical_projection(scene_name: str, height: float) -> FloatArray:
    """The scene's non-base layers projected vertically onto Z = height, (N, 3), read-only."""
    scene = get_scene(scene_name)
    lines = np.concatenate([layer.lines for layer in scene.layers if layer.role != "base"])
    out = lines.copy()
    out[:, 2] = np.where(np.isnan(lines[:, 2]), np.nan, height)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _vertical_projection_lines(scene_name: str, height: float) -> FloatArray:
    """:func:`_vertical_projection` with straight runs reduced to their end points
    (:func:`drop_collinear`), as drawn: a DTM grid becomes its 82 straight lines."""
    out = drop_collinear(_vertical_projection(scene_name, height))
    out.setflags(write=False)
    return out


_CAMERA_KEYS = ("c", "xh", "yh", "x0", "y0", "z0", "omega", "phi", "kappa")


def _camera_key(params: Mapping[str, ParamValue], i: int) -> tuple[float, ...]:
    """Camera ``i``'s parameter values, in the order of :data:`_CAMERA_KEYS`."""
    return tuple(float(params[f"cam{i}_{name}"]) for name in _CAMERA_KEYS)


class _CameraLines(NamedTuple):
    """What one camera contributes, read-only: its frame ring (5, 2) in photo mm; the
    frame in the enlarged image plane joined to the centre and the image-plane copy of
    the object, both (N, 3) in metres; the photo of the object (N, 2) in mm."""

    ring: FloatArray
    frustum: FloatArray
    copy: FloatArray
    photo: FloatArray


@lru_cache(maxsize=8)
def _camera_lines(
    scene_name: str, key: tuple[float, ...], frame: float, k: float, clip: bool
) -> _CameraLines:
    """:class:`_CameraLines` of the camera with parameter values ``key`` (see
    :func:`_camera_key`), kept for the next frames: while one camera or the view moves,
    the other camera draws the same lines."""
    cam = camera_from_params({f"cam1_{n}": v for n, v in zip(_CAMERA_KEYS, key, strict=True)}, 1)
    corners = frame_corners(cam, frame)
    ring = np.vstack([corners, corners[:1]])
    frame3d = _in_plane(cam, ring, k)
    X0 = cam.projection_centre
    rays = np.concatenate([np.vstack([X0, c, np.full(3, np.nan)]) for c in frame3d[:4]])
    out = _CameraLines(
        ring,
        np.vstack([frame3d, np.full((1, 3), np.nan), rays[:-1]]),
        _in_plane(cam, project_polylines(cam, _coarse_object(scene_name), clip=clip), k),
        project_polylines(cam, get_scene(scene_name).joined_lines, clip=clip),
    )
    for a in out:
        a.setflags(write=False)
    return out


def _image_panel(
    i: int,
    cam: FrameCamera,
    frame: float,
    color: str,
    lines: _CameraLines,
    extra: tuple[Item, ...] = (),
) -> Panel:
    """Camera ``i``'s photo in photo coordinates (mm): frame, object, principal point,
    and the ``extra`` items (displacement vectors)."""
    h = 0.8 * frame
    x_range = steady_range(-h, h)
    cam_c = float(cam.principal_distance)
    return Panel(
        key=f"image_{i}",
        title=f"Camera {i}, c = {cam_c:.1f} mm",
        kind="image",
        items=(
            Polyline(lines.ring, Style(color=color, width=1.6), "frame"),
            Polyline(lines.photo, Style(color="#1f4e79", width=0.6), "object"),
            Points(
                cam.principal_point[None],
                Style(color=color, marker="cross", width=0.0, size=9),
                "principal point",
            ),
            *extra,
        ),
        x_label="x [mm]",
        y_label="y [mm]",
        x_range=x_range,
        y_range=x_range,
    )


def _readout(
    keys: list[tuple[float, ...]],
    frames: list[float],
    scene: Scene,
    k: float,
    more: tuple[tuple[str, str], ...] = (),
) -> Panel:
    """The enlargement, each camera's scale, (two cameras) their overlap, and ``more``
    rows (the largest displacements)."""
    rows = [("image planes drawn", f"{k:,.0f} x enlarged")]
    for i, cam in enumerate(map(_camera, keys), 1):
        H = float(cam.projection_centre[2] - scene.centre[2])
        rows.append(
            (
                f"camera {i} scale at mean height",
                f"1 : {1000 * H / float(cam.principal_distance):,.0f}",
            )
        )
    if len(keys) == 2:
        ov = _overlap(*keys, frames[0], frames[1], float(scene.centre[2]))
        rows.append(("overlap at mean height", "n/a" if ov is None else f"{100 * ov:.0f} %"))
    rows.extend(more)
    return Panel(
        key="readout",
        title="Cameras",
        kind="readout",
        frame=False,
        items=(Table(("quantity", "value"), tuple(rows), "Cameras"),),
    )


def _caption(n: int, k: float) -> str:
    return (
        f"{'Two frame cameras' if n == 2 else 'A frame camera'} above the object, as in "
        "Grabmaier's ITC sheet 'Camera(s) above the object'. Each image frame is drawn as a "
        f"square in the image plane, {k:,.0f} times enlarged (1 mm of the photo = "
        f"{k / 1000:g} m in the overview), with its corners joined to the projection centre; "
        "the image of the object is drawn in that plane, where the rays cross it (a grid "
        "there shows every second line, enough at that size; the photo panels show every "
        "line). The grey grid is the vertical projection of the object onto a horizontal "
        "plane. The image panels show each photo in photo coordinates (mm); nothing is cut "
        "at the frame, so tilts that move the object out of the frame show as lines outside "
        "it (coverage errors)."
    )


_DISPLACEMENT_CAPTION = (
    " Displacements (Grabmaier draws the DTM under the cameras to show them): relief "
    "displacement (orange) runs from the image of each point's vertical projection on the "
    "grey reference plane to the image of the point, radially from the nadir in a vertical "
    "photo; tilt displacement (purple) from the point's image in a vertical photo of the "
    "same centre, c and kappa to its image in this photo."
)


def _displacement_parts(
    params: Mapping[str, ParamValue],
    scene_name: str,
    cams: list[FrameCamera],
    plane_height: float,
    shown: tuple[bool, bool],
) -> tuple[list[tuple[Item, ...]], tuple[tuple[str, str], ...]]:
    """Per camera, the displacement vectors to draw in its photo, and the read-out rows of
    the largest ones (mm, true length); nothing when both switches are off."""
    extras: list[tuple[Item, ...]] = [() for _ in cams]
    rows: list[tuple[str, str]] = []
    if not any(shown):
        return extras, ()
    factor = float(params["displacement_factor"])
    points = ground_points(scene_name)
    for i, cam in enumerate(cams):
        relief, tilt = displacements(cam, points, plane_height)
        kinds = ((relief, RELIEF_STYLE, "relief"), (tilt, TILT_STYLE, "tilt"))
        for on, (vectors, style, what) in zip(shown, kinds, strict=True):
            if on:
                # both kinds end at the image of the point: one set of tips at factor 1
                tips = what == "relief" or not shown[0] or factor != 1
                name = f"{what} displacement"
                extras[i] += displacement_items(vectors, factor, style, name, tips)
                big = vectors.largest
                text = f"{big:.2f} mm" if math.isfinite(big) else "no point in front"
                rows.append((f"camera {i + 1}: largest {what} displacement", text))
    return extras, tuple(rows)


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """Overview, one image panel per camera and a read-out.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.cameras import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'image_1', 'image_2', 'readout']
    """
    scene = get_scene(str(params["scene"]))
    n = int(params["n_cameras"])
    clip = bool(params["clip"])
    k = float(params["plane_scale"])
    keys = [_camera_key(params, i) for i in range(1, n + 1)]
    cams = [_camera(key) for key in keys]
    frames = [float(params[f"cam{i}_frame"]) for i in range(1, n + 1)]
    base_z = scene.centre[2] + float(params["plane_height"])
    layers: list[LayerSpec] = [
        (
            _vertical_projection_lines(scene.name, base_z),
            Style(color="#b0b0b0", width=0.8),
            "vertical projection",
        ),
        *scene_layers(scene),
    ]
    image_panels = []
    shown = (bool(params["relief_show"]), bool(params["tilt_show"]))
    extras, more = _displacement_parts(params, scene.name, cams, base_z, shown)
    for i, (cam, frame, color) in enumerate(zip(cams, frames, CAMERA_COLORS, strict=False), 1):
        lines = _camera_lines(scene.name, keys[i - 1], frame, k, clip)
        layers += [
            (lines.frustum, Style(color=color, width=1.4), f"camera {i}"),
            (lines.copy, Style(color=color, width=0.8), f"image {i}"),
            (
                cam.projection_centre[None],
                Style(color=color, marker="circle", width=0.0, size=7),
                f"projection centre {i}",
            ),
        ]
        image_panels.append(_image_panel(i, cam, frame, color, lines, extras[i - 1]))
    centre = scene.centre + np.array([0.0, 0.0, 0.4 * scene.size])
    title = f"{scene.title} and {n} camera{'s' if n > 1 else ''}"
    overview = overview_panel(params, layers, centre=centre, size=1.5 * scene.size, title=title)
    return Drawing(
        title="Cameras above the object",
        panels=(overview, *image_panels, _readout(keys, frames, scene, k, more)),
        caption=_caption(n, k) + (_DISPLACEMENT_CAPTION if any(shown) else ""),
    )


SHEET = Sheet(
    name="cameras",
    title="Cameras above the object",
    summary="One or two frame cameras imaging the object; the images in object space and "
    "in photo coordinates (Grabmaier (ITC), sheet 'Camera(s) above the object').",
    parameters=(
        Parameter("scene", "object", "dtm", kind="choice", choices=SCENES, group="object"),
        Parameter(
            "n_cameras", "number of cameras", 2.0, "", 1.0, 2.0, 1.0, kind="int", group="object"
        ),
        Parameter(
            "plane_scale",
            "image planes drawn enlarged",
            1200.0,
            "x",
            1.0,
            1e5,
            100.0,
            group="object",
            help="The image plane in the overview, enlarged k times.",
        ),
        Parameter(
            "plane_height",
            "projection plane below the centre",
            -150.0,
            "m",
            -1e5,
            1e5,
            10.0,
            group="object",
            help="Height of the horizontal plane, relative to the object's centre: the "
            "reference plane of the relief displacement.",
        ),
        *RELIEF_PARAMETERS,
        *_camera_parameters(1, -BASE / 2),
        *_camera_parameters(2, BASE / 2),
        *view_parameters(view_kappa=25.0, view_omega=-20.0, view_distance=2.2, view_size=120.0),
    ),
    draw_function=draw,
    order=20,
)
