"""The view camera of Grabmaier (ITC), sheet "Perspective View", eq. (1), and the overview
panel.

Every sheet's overview picture is taken by this camera, a :class:`FrameCamera`, through
the same projection routine as the frame cameras
(:func:`photogeom.core.camera.project_polylines`).

Grabmaier's construction: the rotations turn the view about the *view point* M (put it in
the middle of the object), not about the projection centre, so the object stays in view
while the angles change. The projection centre lies on the camera axis at the object
distance D before M, ``O = M - D * v`` with v the viewing direction, and the principal
distance is ``c = s * D`` with s the image scale, so D changes the amount of perspective
but not the size of the object's image at M. Grabmaier (ITC), eq. (1)::

    x = D s (r11 dU + r21 dV + r31 dW) / (r12 dU + r22 dV + r32 dW + D) + x_m
    y = D s (r13 dU + r23 dV + r33 dW) / (r12 dU + r22 dV + r32 dW + D) + y_m

with (dU, dV, dW) = (U - U_M, V - V_M, W - W_M). So Grabmaier's rotation matrix has as
columns the image x axis, the viewing direction and the image y axis: with zero rotations
the view looks along +V with x parallel to U and y parallel to W. Here
``R_g = R_kappa(about W) @ R_omega(about U) @ R_phi(about V)``, each a right-handed
rotation: kappa turns the view about the vertical through M (kappa > 0 turns the viewing
direction from +V towards -U), omega inclines it (omega < 0 looks down), phi turns the
picture about the viewing axis. In the photo-frame convention of the core
(``X - X0 = lambda R (x, y, -c)``) the camera's rotation is ``R = R_g @ P`` with
``P = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]`` (photo x -> image x axis, photo y -> image y
axis, photo -z -> viewing direction).

So that one set of view parameters suits every object of the lab — a 1 km DTM and a 30 km
DEM alike — the sheet parameters give M as an offset from the object's centre in metres,
D as a multiple of the object's size and s through the image size of the object (mm);
:func:`view_readout` shows the resulting D in metres, s as 1 : N and c.

Anaglyph: two view cameras separated by the eye base along the image x axis, with
principal points shifted so that M has no parallax (it appears in the plane of the
screen). For red-cyan glasses (red lens on the LEFT eye) on a white background each eye
sees the lines of the complementary colour, so the left eye's picture is drawn in cyan
and the right eye's in red — exactly what putting the left image into the red channel of
an anaglyph photograph does to dark lines on white.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import NamedTuple, TypeGuard

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera, project_in_front, project_polylines
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import InputError
from photogeom.lab.drawing import Item, Panel, Points, Polyline, Style, Table, join_polylines
from photogeom.lab.scenes import ROLE_COLORS, Scene
from photogeom.lab.sheets._view_parameters import (
    VIEW_GROUP,
    VIEW_NAMES,
    anaglyph_parameters,
    model_key,
    view_parameters,
)
from photogeom.lab.sheets.base import ParamValue

__all__ = [
    "ANAGLYPH_LEFT",
    "ANAGLYPH_RIGHT",
    "GRABMAIER_TO_PHOTO",
    "VIEW_GROUP",
    "VIEW_NAMES",
    "LayerSpec",
    "anaglyph_cameras",
    "anaglyph_parameters",
    "grabmaier_camera",
    "grabmaier_rotation",
    "model_key",
    "overview_panel",
    "role_style",
    "scene_layers",
    "view_camera",
    "view_parameters",
    "view_readout",
]

#: One layer for :func:`overview_panel`: (polyline (N, 3) in metres with NaN breaks,
#: style, name). A style with a marker and zero width draws markers instead of lines.
LayerSpec = tuple[ArrayLike, Style, str]

#: Columns of Grabmaier's matrix (x axis, viewing direction, y axis) -> photo frame.
GRABMAIER_TO_PHOTO = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: Colours of the anaglyph: the left eye (red lens) sees cyan lines, the right eye red.
ANAGLYPH_LEFT = "#00ffff"
ANAGLYPH_RIGHT = "#ff0000"


# --- the geometry (radians, metres) ----------------------------------------------------
def grabmaier_rotation(kappa: float, omega: float, phi: float = 0.0) -> FloatArray:
    """Grabmaier's rotation matrix r_ij of eq. (1), shape (3, 3), angles in radians.

    ``R_g = R_kappa @ R_omega @ R_phi`` about the W, U and V axes; its columns are the
    image x axis, the viewing direction and the image y axis in object space.

    Examples
    --------
    >>> from photogeom.lab.sheets.viewing import grabmaier_rotation
    >>> grabmaier_rotation(0.0, 0.0)  # zero rotations: x along U, looking along +V, y along W
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    for name, value in (("kappa", kappa), ("omega", omega), ("phi", phi)):
        if not math.isfinite(value):
            raise InputError(f"{name}: expected a finite angle in radians, got {value!r}")
    ck, sk = math.cos(kappa), math.sin(kappa)
    co, so = math.cos(omega), math.sin(omega)
    cp, sp = math.cos(phi), math.sin(phi)
    Rk = np.array([[ck, -sk, 0.0], [sk, ck, 0.0], [0.0, 0.0, 1.0]])
    Ro = np.array([[1.0, 0.0, 0.0], [0.0, co, -so], [0.0, so, co]])
    Rp = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return Rk @ Ro @ Rp


def grabmaier_camera(
    view_point: ArrayLike,
    distance: float,
    scale: float,
    principal_point: ArrayLike = (0.0, 0.0),
    kappa: float = 0.0,
    omega: float = 0.0,
    phi: float = 0.0,
) -> FrameCamera:
    """The view camera of eq. (1) as a :class:`FrameCamera`.

    Parameters
    ----------
    view_point : array-like, shape (3,)
        M = (U_M, V_M, W_M), metres.
    distance : float
        Object distance D from the projection centre to M, metres.
    scale : float
        Image scale s = c / D, in photo units per metre (mm/m for pictures in mm).
    principal_point : array-like, shape (2,)
        (x_m, y_m), the image of M, photo units.
    kappa, omega, phi : float
        Radians; see the module docstring.

    Returns
    -------
    FrameCamera
        c = s * D, X0 = M - D * (viewing direction), R = R_g @ GRABMAIER_TO_PHOTO.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets.viewing import grabmaier_camera
    >>> cam = grabmaier_camera([0.0, 0.0, 0.0], 100.0, 0.5)  # M at the origin, D = 100, s = 0.5
    >>> float(cam.principal_distance), cam.projection_centre.tolist()
    (50.0, [0.0, -100.0, 0.0])
    >>> cam.project(np.array([[10.0, 0.0, 5.0]]))  # eq. (1): x = D s dU / D, y = D s dW / D
    array([[5. , 2.5]])
    """
    M = as_array(view_point, "view_point", (3,))
    if M.shape != (3,):
        raise InputError(f"view_point: expected shape (3,), got {M.shape}")
    D = float(as_positive(distance, "distance"))
    s = float(as_positive(scale, "scale"))
    Rs = grabmaier_rotation(kappa, omega, phi)
    return FrameCamera(s * D, M - D * Rs[:, 1], Rs @ GRABMAIER_TO_PHOTO, principal_point)


# --- cameras from parameters -----------------------------------------------------------
def _frame(centre: ArrayLike, size: float) -> tuple[FloatArray, float]:
    c = as_array(centre, "centre", (3,))
    if c.shape != (3,):
        raise InputError(f"centre: expected shape (3,), got {c.shape}")
    return c, float(as_positive(size, "size"))


def view_camera(
    params: Mapping[str, ParamValue],
    *,
    centre: ArrayLike = (0.0, 0.0, 0.0),
    size: float = 1000.0,
) -> FrameCamera:
    """The view camera for a sheet's parameter values (see :func:`view_parameters`).

    Parameters
    ----------
    params : mapping
        Resolved parameter values (degrees at this edge).
    centre : array-like, shape (3,)
        The object's centre (metres); M = centre + (view_u, view_v, view_w).
    size : float
        The object's size (metres); D = view_distance * size, s = view_size / size.

    Returns
    -------
    FrameCamera
        Photo coordinates in mm (c = s * D in mm, object in metres).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.viewing import view_camera
    >>> cam = view_camera(get_sheet("perspective").resolve(), size=100.0)
    >>> float(cam.principal_distance)  # c = s D = (100 mm / 100 m) * 2.5 * 100 m
    250.0
    """
    c, L = _frame(centre, size)
    names = ("view_u", "view_v", "view_w", "view_distance", "view_size", "view_xm", "view_ym")
    angles = ("view_kappa", "view_omega", "view_phi")
    values = tuple(float(params[k]) for k in (*names, *angles))
    return _view_camera((float(c[0]), float(c[1]), float(c[2])), L, values)


@lru_cache(maxsize=32)
def _view_camera(
    centre: tuple[float, float, float], size: float, values: tuple[float, ...]
) -> FrameCamera:
    """:func:`view_camera` of a centre, size and the ten view values (u, v, w, distance,
    size, x_m, y_m, kappa, omega, phi), built once while the view stays (several panels
    and frames ask for it); its arrays are read-only."""
    u, v, w, distance, image_size, xm, ym, kappa, omega, phi = values
    M = np.array(centre) + np.array([u, v, w])
    cam = grabmaier_camera(
        M,
        distance * size,
        image_size / size,
        (xm, ym),
        math.radians(kappa),
        math.radians(omega),
        math.radians(phi),
    )
    for a in (cam.principal_distance, cam.projection_centre, cam.rotation_matrix):
        a.flags.writeable = False
    cam.principal_point.flags.writeable = False
    return cam


def anaglyph_cameras(
    params: Mapping[str, ParamValue],
    *,
    centre: ArrayLike = (0.0, 0.0, 0.0),
    size: float = 1000.0,
) -> tuple[FrameCamera, FrameCamera]:
    """(left, right): the view camera moved by -b/2 and +b/2 along its image x axis,
    b = eye_base / 100 * D, principal points shifted by -/+ c b / (2 D) so that M keeps
    its image (x_m, y_m) in both (zero parallax at M).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.viewing import anaglyph_cameras
    >>> left, right = anaglyph_cameras(get_sheet("perspective").resolve(), size=100.0)
    >>> (right.projection_centre - left.projection_centre).round(2)  # 6 % of D = 250 m
    array([12.99,  7.5 ,  0.  ])
    """
    cam = view_camera(params, centre=centre, size=size)
    _, L = _frame(centre, size)
    D = float(params["view_distance"]) * L
    b = float(params["eye_base"]) / 100.0 * D
    axis = cam.rotation_matrix[:, 0]
    shift = np.array([float(cam.principal_distance) * b / (2 * D), 0.0])
    left = FrameCamera(
        cam.principal_distance,
        cam.projection_centre - 0.5 * b * axis,
        cam.rotation_matrix,
        cam.principal_point - shift,
    )
    right = FrameCamera(
        cam.principal_distance,
        cam.projection_centre + 0.5 * b * axis,
        cam.rotation_matrix,
        cam.principal_point + shift,
    )
    return left, right


# --- the overview panel ----------------------------------------------------------------
def role_style(role: str, width: float = 1.2) -> Style:
    """The line style for a scene layer's role (colour from ROLE_COLORS).

    Examples
    --------
    >>> from photogeom.lab.sheets.viewing import role_style
    >>> role_style("road").color
    '#555555'
    """
    color = ROLE_COLORS.get(role)
    if color is None:
        raise InputError(f"unknown role {role!r}; the roles are {', '.join(ROLE_COLORS)}")
    return Style(color=color, width=width)


def scene_layers(scene: Scene) -> list[LayerSpec]:
    """The scene's layers as (lines, style, name) for :func:`overview_panel`.

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> from photogeom.lab.sheets.viewing import scene_layers
    >>> [(name, style.color) for _, style, name in scene_layers(get_scene("box"))]
    [('box', '#1f4e79')]
    """
    return [(layer.lines, role_style(layer.role), layer.name) for layer in scene.layers]


def _is_marker(style: Style) -> bool:
    return style.marker is not None and style.width == 0.0


def _markers(camera: FrameCamera, points: Sequence[FloatArray], clip: bool) -> list[FloatArray]:
    """Marker layers (M, 3) projected in one call (a point cloud cut into many layers costs
    one projection, not one per layer); points behind the camera become NaN when
    clipping."""
    every = np.concatenate(points) if len(points) > 1 else points[0]
    xy = camera.project(every)
    if clip:
        xy[~(camera.depth(every) > 0)] = np.nan
    return np.split(xy, np.cumsum([len(p) for p in points[:-1]]))


class _ProjectionStore:
    """Images of read-only layers by read-only cameras, kept for the next frames: while a
    parameter other than the view moves (a frame camera, the sun), most layers look the
    same from the view camera and are not projected again.

    An entry is keyed by the identities of the layer's array and of the camera and holds
    both, so neither identity can be reused while it is kept; only arrays and cameras
    that are read-only are kept (nothing can change under the key). Least recently used
    out first; at most ``capacity`` entries and ``max_bytes`` of images (each keeps its
    layer's array alive too, 1.5 times its image: at most 2.5 times ``max_bytes`` in all).
    """

    def __init__(self, capacity: int = 64, max_bytes: int = 8 * 2**20) -> None:
        self.capacity, self.max_bytes = capacity, max_bytes
        self._entries: OrderedDict[tuple[int, int, bool], _Projection] = OrderedDict()
        self.nbytes = 0  # of the images kept
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self.nbytes = 0

    def get(self, camera: FrameCamera, lines: FloatArray, clip: bool) -> FloatArray | None:
        """The image of ``lines`` by ``camera`` if kept, else None."""
        key = (id(lines), id(camera), clip)
        with self._lock:
            hit = self._entries.get(key)
            if hit is None or hit.lines is not lines or hit.camera is not camera:
                return None
            self._entries.move_to_end(key)
            return hit.image

    def put(
        self, camera: FrameCamera, lines: FloatArray, clip: bool, image: FloatArray
    ) -> FloatArray:
        """Keep ``image`` (made read-only) if ``lines`` and ``camera`` are read-only, and
        return it."""
        if not (_read_only(lines) and _read_only_camera(camera)):
            return image
        if image.base is not None:  # a piece of a larger projection: keep its own bytes
            image = image.copy()
        image.setflags(write=False)
        key = (id(lines), id(camera), clip)
        with self._lock:
            old = self._entries.pop(key, None)
            self.nbytes += image.nbytes - (0 if old is None else old.image.nbytes)
            self._entries[key] = _Projection(lines, camera, image)
            while len(self._entries) > self.capacity or self.nbytes > self.max_bytes:
                self.nbytes -= self._entries.popitem(last=False)[1].image.nbytes
        return image


class _Projection(NamedTuple):
    lines: FloatArray
    camera: FrameCamera
    image: FloatArray


def _read_only(a: object) -> TypeGuard[FloatArray]:
    """An array no one can change: read-only, and so is every array it views."""
    if not isinstance(a, np.ndarray):
        return False
    base: object = a
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return False
        base = base.base
    return True


def _read_only_camera(cam: FrameCamera) -> bool:
    parts = (cam.principal_distance, cam.projection_centre, cam.rotation_matrix)
    return all(_read_only(a) for a in (*parts, cam.principal_point))


#: The view camera's images of the layers that stayed (see :class:`_ProjectionStore`).
_PROJECTIONS = _ProjectionStore()


def _items(
    camera: FrameCamera, layers: Sequence[LayerSpec], clip: bool
) -> list[tuple[FloatArray, Style, str]]:
    """Each layer's image: line layers kept by :data:`_PROJECTIONS` from an earlier frame,
    the others projected together in one call; when something lies behind the camera
    (clipping), each line layer is clipped on its own and the markers projected apart."""
    marker = [_is_marker(style) for _, style, _ in layers]
    arrays = [
        as_array(lines, f"layer {name!r}", (None, 3), finite=False).reshape(-1, 3)
        if is_marker
        else as_array(lines, "polylines", (None, 3), finite=False)
        for (lines, _, name), is_marker in zip(layers, marker, strict=True)
    ]
    images = [
        None if is_marker else _PROJECTIONS.get(camera, a, clip)
        for a, is_marker in zip(arrays, marker, strict=True)
    ]
    todo = [i for i, image in enumerate(images) if image is None]
    pending = [arrays[i] for i in todo]
    kinds = [marker[i] for i in todo]
    together = _project_together(camera, pending, kinds, clip)
    if together is None:
        together = _project_apart(camera, pending, kinds, clip)
    for i, image in zip(todo, together, strict=True):
        images[i] = image if marker[i] else _PROJECTIONS.put(camera, arrays[i], clip, image)
    return [
        (image, style, name)
        for image, (_, style, name) in zip(images, layers, strict=True)
        if image is not None
    ]


def _project_apart(
    camera: FrameCamera, arrays: list[FloatArray], marker: list[bool], clip: bool
) -> list[FloatArray]:
    """The images of line layers each clipped on its own, the markers in one projection."""
    dots = [a for a, m in zip(arrays, marker, strict=True) if m]
    dot_images = iter(_markers(camera, dots, clip) if dots else [])
    return [
        next(dot_images) if m else project_polylines(camera, a, clip=clip)
        for a, m in zip(arrays, marker, strict=True)
    ]


def _project_together(
    camera: FrameCamera, arrays: list[FloatArray], marker: list[bool], clip: bool
) -> list[FloatArray] | None:
    """The images of line and marker layers (N_i, 3) in one projection, or None when a
    point lies behind the critical plane (clipping) or a marker is infinite."""
    if not arrays:
        return []
    if any(m and np.isinf(a).any() for a, m in zip(arrays, marker, strict=True)):
        return None  # markers may hold inf (projected as the maths says); lines may not
    for a in arrays:
        if a.ndim != 2:  # the refusal project_polylines gives
            raise InputError(f"polylines: expected an array of shape (N, 3), got shape {a.shape}")
    every = np.concatenate(arrays) if len(arrays) > 1 else arrays[0]
    image = project_in_front(camera, every) if clip else camera.project(every)
    if image is None:
        return None
    return np.split(image, np.cumsum([len(a) for a in arrays[:-1]]))


def _anaglyph_items(
    params: Mapping[str, ParamValue],
    layers: Sequence[LayerSpec],
    centre: ArrayLike,
    size: float,
) -> list[Item]:
    """Each eye's picture in one colour: its lines as one polyline, its markers as points."""
    clip = bool(params["clip"])
    left_cam, right_cam = anaglyph_cameras(params, centre=centre, size=size)
    items: list[Item] = []
    left_color, right_color = ANAGLYPH_LEFT, ANAGLYPH_RIGHT
    if params.get("glasses") == "red lens right":
        left_color, right_color = ANAGLYPH_RIGHT, ANAGLYPH_LEFT
    for cam, color, eye in ((left_cam, left_color, "left"), (right_cam, right_color, "right")):
        projected = _items(cam, layers, clip)
        lines: list[ArrayLike] = [xy for xy, st, _ in projected if not _is_marker(st)]
        marks = [xy for xy, st, _ in projected if _is_marker(st)]
        if lines:
            items.append(
                Polyline(join_polylines(lines), Style(color=color, width=1.3), f"{eye} eye")
            )
        if marks:
            items.append(
                Points(
                    np.concatenate(marks),
                    Style(color=color, marker="circle", width=0.0, size=5),
                    f"{eye} eye points",
                )
            )
    return items


def overview_panel(
    params: Mapping[str, ParamValue],
    layers: Sequence[LayerSpec],
    *,
    centre: ArrayLike = (0.0, 0.0, 0.0),
    size: float = 1000.0,
    key: str = "overview",
    title: str = "Perspective view",
) -> Panel:
    """The 3-D layers as the view camera sees them (photo coordinates, mm).

    Parameters
    ----------
    params : mapping
        Resolved values of :func:`view_parameters` (``clip``, ``anaglyph``, ``eye_base``
        included).
    layers : sequence of (array-like (N, 3), Style, str)
        Object-space polylines in metres with NaN breaks, their style and name.
    centre, size
        The object's centre and size, as for :func:`view_camera`.
    key, title : str
        Of the returned panel.

    Returns
    -------
    Panel
        Kind "overview", no axes, equal aspect, ranges fixed to 1.5 x 0.96 times the image
        size of the object (``view_size``) about the photo origin (so movies do not
        jump). In anaglyph mode every layer is drawn twice, left eye's picture in cyan
        and right eye's in red, on white (see the module docstring).

    Examples
    --------
    >>> from photogeom.lab.scenes import get_scene
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.viewing import overview_panel, scene_layers
    >>> box = get_scene("box")
    >>> params = get_sheet("perspective").resolve()
    >>> panel = overview_panel(params, scene_layers(box), centre=box.centre, size=box.size)
    >>> panel.key, panel.kind, [item.name for item in panel.items]
    ('overview', 'overview', ['box'])
    """
    clip = bool(params["clip"])
    S = float(params["view_size"])
    items: list[Item]
    if bool(params["anaglyph"]):
        items = _anaglyph_items(params, layers, centre, size)
    else:
        cam = view_camera(params, centre=centre, size=size)
        items = [
            Points(xy, st, name) if _is_marker(st) else Polyline(xy, st, name)
            for xy, st, name in _items(cam, layers, clip)
        ]
    return Panel(
        key=key,
        title=title,
        kind="overview",
        items=tuple(items),
        x_range=(-0.75 * S, 0.75 * S),
        y_range=(-0.48 * S, 0.48 * S),
        frame=False,
        equal_aspect=True,
        background="white",
    )


def view_readout(
    params: Mapping[str, ParamValue],
    *,
    centre: ArrayLike = (0.0, 0.0, 0.0),
    size: float = 1000.0,
) -> Table:
    """A read-out of the view camera: M, D (m), s (1 : N), c (mm) and O.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.viewing import view_readout
    >>> table = view_readout(get_sheet("perspective").resolve(), size=100.0)
    >>> table.rows[:2]
    (('view point M', '0.0, 0.0, 0.0 m'), ('object distance D', '250.0 m'))
    """
    cam = view_camera(params, centre=centre, size=size)
    c, L = _frame(centre, size)
    M = c + np.array([float(params["view_u"]), float(params["view_v"]), float(params["view_w"])])
    D = float(params["view_distance"]) * L
    s = float(params["view_size"]) / L  # mm per m
    X0 = cam.projection_centre
    rows = (
        ("view point M", f"{M[0]:.1f}, {M[1]:.1f}, {M[2]:.1f} m"),
        ("object distance D", f"{D:,.1f} m"),
        ("image scale s", f"1 : {1000.0 / s:,.0f}"),
        ("principal distance c = s D", f"{float(cam.principal_distance):,.1f} mm"),
        ("projection centre O", f"{X0[0]:.1f}, {X0[1]:.1f}, {X0[2]:.1f} m"),
    )
    return Table(columns=("quantity", "value"), rows=rows, title="View camera")
