"""Every sheet draws with its defaults and with random in-range parameters; the geometry of
the perspective and cameras sheets against the core camera."""

from collections.abc import Mapping

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.lab.drawing import Drawing, Points, Polyline
from photogeom.lab.scenes import get_scene
from photogeom.lab.sheets import Parameter, Sheet, all_sheets, get_sheet
from photogeom.lab.sheets.cameras import camera_from_params
from photogeom.lab.sheets.viewing import view_camera

SHEETS = all_sheets()
#: Moving the view point M metres off a small object can rightly leave the object behind
#: the view camera (an empty overview); M is swept scale-aware in its own test below.
VIEW_POINT = ("view_u", "view_v", "view_w")


def random_value(p: Parameter, rng: np.random.Generator) -> object:
    """A value the Q key reaches: within 20 increments of the default, inside the range."""
    if p.kind == "bool":
        return bool(rng.integers(2))
    if p.kind == "choice":
        return str(rng.choice(p.choices))
    d = float(p.default)  # type: ignore[arg-type]
    lo, hi = max(p.minimum, d - 20 * p.increment), min(p.maximum, d + 20 * p.increment)
    v = float(rng.uniform(lo, hi))
    return float(round(v)) if p.kind == "int" else v


def check_drawing(sheet: Sheet, drawing: Drawing, params: Mapping[str, object]) -> None:
    assert isinstance(drawing, Drawing) and drawing.panels
    keys = [p.key for p in drawing.panels]
    assert len(keys) == len(set(keys)), f"{sheet.name}: duplicate panel keys {keys}"
    for panel in drawing.panels:
        drawn = [it for it in panel.items if isinstance(it, Polyline | Points)]
        if not drawn:
            continue
        finite = any(np.isfinite(it.points).all(axis=1).any() for it in drawn)
        assert finite, f"{sheet.name}: panel {panel.key!r} is NaN only for {dict(params)}"


def test_there_are_sheets_in_order():
    names = [s.name for s in SHEETS]
    assert {"perspective", "cameras"} <= set(names)
    assert names.index("perspective") < names.index("cameras")
    assert get_sheet("perspective").order == 10 and get_sheet("cameras").order == 20


@pytest.mark.parametrize("sheet", SHEETS, ids=lambda s: s.name)
def test_every_sheet_draws_defaults_and_random_parameters(sheet):
    check_drawing(sheet, sheet.draw(), sheet.defaults())
    rng = np.random.default_rng(sum(map(ord, sheet.name)))
    drawn = 0
    for _ in range(6):
        values = {p.name: random_value(p, rng) for p in sheet.parameters}
        values = {k: v for k, v in values.items() if k not in VIEW_POINT}
        try:
            drawing = sheet.draw(values)
        except DegenerateConfigurationError as exc:  # a geometry without a picture: one sentence
            assert "\n" not in str(exc) and len(str(exc)) <= 200
            continue
        check_drawing(sheet, drawing, values)
        drawn += 1
    assert drawn >= 4


@pytest.mark.parametrize("scene_name", ["box", "dem"])
def test_perspective_with_m_anywhere_in_the_object(scene_name):
    sheet = get_sheet("perspective")
    scene = get_scene(scene_name)
    rng = np.random.default_rng(5)
    lo, hi = scene.bounds()
    for _ in range(5):
        M = rng.uniform(lo, hi) - scene.centre
        view = [p for p in sheet.parameters if p.group == "view" and p.name not in VIEW_POINT]
        values = {"scene": scene_name, **{p.name: random_value(p, rng) for p in view}}
        values.update(dict(zip(VIEW_POINT, M.tolist(), strict=True)))
        check_drawing(sheet, sheet.draw(values), values)


def test_perspective_overview_is_the_view_camera_projection():
    sheet = get_sheet("perspective")
    for scene_name in ("box", "landscape", "dem"):
        params = sheet.resolve({"scene": scene_name, "view_kappa": 70.0})
        scene = get_scene(scene_name)
        cam = view_camera(params, centre=scene.centre, size=scene.size)
        overview = sheet.draw(params).panel("overview")
        for item, layer in zip(overview.items, scene.layers, strict=True):
            ok = ~np.isnan(layer.lines[:, 0])
            assert np.allclose(item.points[ok], cam.project(layer.lines[ok]), atol=1e-9)  # mm


def test_cameras_image_panels_are_frame_camera_projections():
    sheet = get_sheet("cameras")
    params = sheet.resolve({"cam1_omega": 3.0, "cam2_phi": -4.0, "cam2_kappa": 10.0})
    scene = get_scene("dtm")
    lines = scene.layer("grid").lines
    drawing = sheet.draw(params)
    for i in (1, 2):
        p = f"cam{i}_"
        opk = np.radians([params[p + "omega"], params[p + "phi"], params[p + "kappa"]])
        X0 = np.array([params[p + "x0"], params[p + "y0"], params[p + "z0"]])
        # the collinearity equations written out: x = -c r1.(X - X0) / r3.(X - X0)
        R = matrix_from_opk(opk)
        d = (lines - X0) @ R
        c = params[p + "c"]
        expect = np.c_[-c * d[:, 0] / d[:, 2], -c * d[:, 1] / d[:, 2]]
        obj = next(it for it in drawing.panel(f"image_{i}").items if it.name == "object")
        ok = ~np.isnan(lines[:, 0])
        assert np.allclose(obj.points[ok], expect[ok], atol=1e-9)  # mm
        assert np.allclose(obj.points[ok], camera_from_params(params, i).project(lines[ok]))
        frame = next(it for it in drawing.panel(f"image_{i}").items if it.name == "frame")
        assert np.ptp(frame.points, axis=0) == pytest.approx([230.0, 230.0])  # mm
    read = sheet.draw().panel("readout").items[0]
    assert ("overlap at mean height", "60 %") in read.rows  # the default stereo pair
    one = sheet.draw({"n_cameras": 1})
    assert [p.key for p in one.panels] == ["overview", "image_1", "readout"]


def test_cameras_points_outside_the_frame_stay_visible():
    sheet = get_sheet("cameras")
    drawing = sheet.draw({"cam1_phi": 25.0})  # tilted far: the DTM runs out of the frame
    obj = next(it for it in drawing.panel("image_1").items if it.name == "object")
    xy = obj.points[~np.isnan(obj.points[:, 0])]
    assert np.abs(xy).max() > 115.0  # mm, beyond the 230 mm frame's half side


def test_cameras_image_in_the_enlarged_image_plane_lies_on_the_rays():
    """The image drawn in the overview's image plane lies on the ray from the object point
    to the projection centre, at k * c in front of it."""
    from photogeom.lab.sheets import cameras

    sheet = get_sheet("cameras")
    params = sheet.resolve({"cam1_omega": 5.0})
    cam = camera_from_params(params, 1)
    scene = get_scene("dtm")
    X = scene.points[::97]
    xy = cam.project(X)
    placed = cameras._in_plane(cam, xy, 1200.0)
    u = placed - cam.projection_centre
    v = X - cam.projection_centre
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    assert np.allclose(cos, 1.0, atol=1e-12)
    depth = -(u @ cam.rotation_matrix[:, 2])
    assert np.allclose(depth, 1200.0 * 0.153)  # m: k * c


def test_cameras_vertical_projection_and_anaglyph():
    sheet = get_sheet("cameras")
    params = sheet.resolve({"plane_height": -200.0})
    scene = get_scene("dtm")
    from photogeom.lab.sheets import cameras

    flat = cameras._vertical_projection(scene.name, float(scene.centre[2]) - 200.0)
    lines = scene.layer("grid").lines
    ok = ~np.isnan(lines[:, 0])
    assert np.allclose(flat[ok, :2], lines[ok, :2])  # straight down
    assert np.allclose(flat[ok, 2], scene.centre[2] - 200.0)  # m, on the horizontal plane
    ana = sheet.draw({**params, "anaglyph": True}).panel("overview")
    assert {it.style.color for it in ana.items} == {"#00ffff", "#ff0000"}


@settings(max_examples=40, deadline=None)
@given(
    dx=st.floats(-400.0, 400.0),
    dy=st.floats(-400.0, 400.0),
    kappa=st.floats(-90.0, 90.0),
    phi=st.floats(-15.0, 15.0),
)
def test_cameras_overlap_against_a_sampled_area(dx, dy, kappa, phi):
    """Overlap of two footprints against point sampling with matplotlib's Path (an
    independent point-in-polygon test), on a 400 x 400 grid over the first footprint."""
    from matplotlib.path import Path

    from photogeom.core.camera import FrameCamera
    from photogeom.lab.sheets.cameras import _footprint, overlap

    a = FrameCamera.from_opk(153.0, [0.0, 0.0, 970.0], np.radians([0.0, 0.0, 0.0]))
    b = FrameCamera.from_opk(153.0, [dx, dy, 970.0], np.radians([0.0, phi, kappa]))
    got = overlap((a, b), (230.0, 230.0), 0.0)
    fa, fb = _footprint(a, 230.0, 0.0), _footprint(b, 230.0, 0.0)
    assert got is not None and fa is not None and fb is not None
    lo, hi = fa.min(axis=0), fa.max(axis=0)
    u = (np.arange(400) + 0.5) / 400
    grid = np.stack(np.meshgrid(lo[0] + u * (hi - lo)[0], lo[1] + u * (hi - lo)[1]), -1)
    grid = grid.reshape(-1, 2)
    in_b = Path(fb).contains_points(grid)  # fa is the sampled square itself
    # sampling error of a 400 x 400 grid: about (perimeter / side) / 400 < 1 %
    assert got == pytest.approx(in_b.mean(), abs=0.01)


def test_cameras_overlap_and_frame_refuse_bad_input():
    from photogeom.core.camera import FrameCamera
    from photogeom.lab.sheets.cameras import frame_corners, overlap

    cam = FrameCamera.from_opk(153.0, [0.0, 0.0, 970.0], np.zeros(3))
    with pytest.raises(InputError, match="frame"):
        frame_corners(cam, 0.0)
    with pytest.raises(InputError, match="height"):
        overlap((cam, cam), (230.0, 230.0), float("nan"))
    assert overlap((cam, cam), (230.0, 230.0), 0.0) == pytest.approx(1.0)
    up = FrameCamera.from_opk(153.0, [0.0, 0.0, 970.0], np.radians([180.0, 0.0, 0.0]))
    assert overlap((cam, up), (230.0, 230.0), 0.0) is None  # looks up: no footprint
