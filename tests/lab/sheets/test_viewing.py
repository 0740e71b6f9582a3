"""The view camera of Grabmaier (ITC), eq. (1), against OpenCV and against eq. (1) written out."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import InputError
from photogeom.lab.drawing import Style
from photogeom.lab.scenes import get_scene
from photogeom.lab.sheets.viewing import (
    ANAGLYPH_LEFT,
    ANAGLYPH_RIGHT,
    anaglyph_cameras,
    grabmaier_camera,
    grabmaier_rotation,
    overview_panel,
    role_style,
    scene_layers,
    view_camera,
    view_parameters,
)

RNG = np.random.default_rng(11)
DEFAULTS = {p.name: p.default for p in view_parameters()}


def eq1(points, M, D, s, xm, ym, r):
    """Grabmaier (ITC), eq. (1), exactly as printed (r = its r_ij, indices from 1)."""
    dU, dV, dW = (points - M).T
    den = r[0, 1] * dU + r[1, 1] * dV + r[2, 1] * dW + D
    x = D * s * (r[0, 0] * dU + r[1, 0] * dV + r[2, 0] * dW) / den + xm
    y = D * s * (r[0, 2] * dU + r[1, 2] * dV + r[2, 2] * dW) / den + ym
    return np.c_[x, y]


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-180, 180),
    st.floats(-85, 85),
    st.floats(-180, 180),
    st.floats(200.0, 5000.0),
    st.floats(0.01, 1.0),
    st.floats(-50, 50),
    st.floats(-50, 50),
)
def test_eq1_against_formula_and_opencv(kappa, omega, phi, D, s, xm, ym):
    M = np.array([120.0, -40.0, 60.0])
    k, o, p = np.radians([kappa, omega, phi])
    cam = grabmaier_camera(M, D, s, (xm, ym), k, o, p)
    X = M + RNG.uniform(-100.0, 100.0, (30, 3))  # within the object, well in front (D >= 200 m)
    xy = cam.project(X)
    r = grabmaier_rotation(k, o, p)
    assert np.allclose(xy, eq1(X, M, D, s, xm, ym, r), atol=1e-9, rtol=1e-12)  # mm
    rvec, tvec = cam.opencv_pose()
    uv, _ = cv2.projectPoints(X, rvec, tvec, cam.opencv_camera_matrix(), None)
    uv = uv[:, 0]
    assert np.allclose(np.c_[uv[:, 0], -uv[:, 1]], xy, atol=1e-7, rtol=1e-10)  # mm


def test_zero_rotations_look_along_plus_v_with_x_along_u_and_y_along_w():
    cam = grabmaier_camera([0.0, 0.0, 0.0], 100.0, 0.5)
    R = cam.rotation_matrix
    assert np.allclose(R @ [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])  # viewing direction +V
    assert np.allclose(R[:, 0], [1.0, 0.0, 0.0])  # x || U
    assert np.allclose(R[:, 1], [0.0, 0.0, 1.0])  # y || W
    assert np.allclose(cam.projection_centre, [0.0, -100.0, 0.0])  # O = M - D v
    assert float(cam.principal_distance) == pytest.approx(50.0)  # c = s D
    # a point 10 m east and 5 m up of M: image 5 mm right and 2.5 mm up
    assert np.allclose(cam.project([[10.0, 0.0, 5.0]]), [[5.0, 2.5]])


def test_kappa_turns_about_the_vertical_through_m_and_m_stays_put():
    M = np.array([10.0, 20.0, 30.0])
    for kappa in np.radians([0.0, 30.0, 90.0, 200.0]):
        for omega in np.radians([-60.0, 0.0, 20.0]):
            cam = grabmaier_camera(M, 500.0, 0.2, (3.0, -4.0), kappa, omega)
            assert np.allclose(cam.project(M[None]), [[3.0, -4.0]], atol=1e-12)  # mm
            X0 = cam.projection_centre
            assert np.linalg.norm(X0 - M) == pytest.approx(500.0)
            # horizontal distance fixed by omega alone: a circle about the vertical through M
            assert np.hypot(*(X0 - M)[:2]) == pytest.approx(500.0 * math.cos(omega))
    cam = grabmaier_camera(M, 500.0, 0.2, kappa=math.radians(90.0))
    assert np.allclose(cam.rotation_matrix @ [0, 0, -1.0], [-1.0, 0.0, 0.0], atol=1e-15)  # +V -> -U
    down = grabmaier_camera(M, 500.0, 0.2, omega=math.radians(-30.0))
    assert (down.rotation_matrix @ [0, 0, -1.0])[2] < 0  # omega < 0 looks down


def test_changing_d_keeps_the_image_size_at_m():
    M = np.array([0.0, 0.0, 0.0])
    probe = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    sizes = []
    for D in (50.0, 200.0, 1000.0, 20000.0):
        cam = grabmaier_camera(M, D, 0.4, kappa=0.3, omega=-0.4)
        xy = cam.project(M + 0.01 * probe)  # 1 cm about M
        sizes.append(np.linalg.norm(xy[1] - xy[0]) + np.linalg.norm(xy[3] - xy[2]))
    assert np.allclose(sizes, sizes[0], rtol=1e-3)
    # the whole DTM's picture changes little between D = 3 and D = 30 object sizes
    dtm = get_scene("dtm")
    spans = []
    for d in (3.0, 30.0):
        cam = view_camera({**DEFAULTS, "view_distance": d}, centre=dtm.centre, size=dtm.size)
        xy = cam.project(dtm.points)
        spans.append(np.ptp(xy, axis=0))
    assert np.allclose(spans[0], spans[1], rtol=0.2)


def test_view_camera_from_parameters_is_scene_relative():
    params = {**DEFAULTS, "view_u": 5.0, "view_distance": 2.0, "view_size": 100.0}
    cam = view_camera(params, centre=(100.0, 0.0, 0.0), size=500.0)
    M = np.array([105.0, 0.0, 0.0])
    assert np.linalg.norm(cam.projection_centre - M) == pytest.approx(1000.0)  # D = 2 x 500 m
    assert float(cam.principal_distance) == pytest.approx(200.0)  # c = (100 / 500) x 1000
    assert np.allclose(cam.project(M[None]), [[0.0, 0.0]], atol=1e-12)


def test_anaglyph_cameras_share_m_and_separate_along_image_x():
    params = {**DEFAULTS, "anaglyph": True, "eye_base": 10.0}
    left, right = anaglyph_cameras(params, centre=(0.0, 0.0, 0.0), size=100.0)
    base = right.projection_centre - left.projection_centre
    assert np.linalg.norm(base) == pytest.approx(25.0)  # 10 % of D = 250 m
    assert np.allclose(base / 25.0, left.rotation_matrix[:, 0])  # along the image x axis
    M = np.zeros((1, 3))
    assert np.allclose(left.project(M), right.project(M), atol=1e-12)  # no parallax at M
    near = np.array([[0.0, -60.0, 0.0]])  # nearer than M: crossed parallax
    assert left.project(near)[0, 0] > right.project(near)[0, 0]
    scene = get_scene("box")
    panel = overview_panel(params, scene_layers(scene), centre=scene.centre, size=scene.size)
    colours = [item.style.color for item in panel.items]
    assert colours == [ANAGLYPH_LEFT, ANAGLYPH_RIGHT]  # red lens left: left picture cyan
    assert panel.background == "white"
    swapped = overview_panel(
        {**params, "glasses": "red lens right"},
        scene_layers(scene),
        centre=scene.centre,
        size=scene.size,
    )
    assert [item.style.color for item in swapped.items] == [ANAGLYPH_RIGHT, ANAGLYPH_LEFT]
    assert np.allclose(swapped.items[0].points, panel.items[0].points, equal_nan=True)


def test_overview_clip_toggle_shows_false_long_lines():
    scene = get_scene("dtm")
    params = {**DEFAULTS, "view_distance": 0.2, "view_omega": -10.0}  # O inside the DTM
    cam = view_camera(params, centre=scene.centre, size=scene.size)
    d = cam.depth(scene.points)
    assert d.min() < 0 < d.max()
    layers = scene_layers(scene)
    clipped = overview_panel(params, layers, centre=scene.centre, size=scene.size)
    raw = overview_panel({**params, "clip": False}, layers, centre=scene.centre, size=scene.size)

    def crossing_jumps(xy):
        ok = ~np.isnan(xy[:-1, 0]) & ~np.isnan(xy[1:, 0])
        return np.linalg.norm(xy[1:][ok] - xy[:-1][ok], axis=1)

    S = params["view_size"]
    raw_xy = raw.items[0].points
    assert raw_xy.shape == scene.layer("grid").lines[:, :2].shape
    # unclipped: segments crossing the critical plane join points far apart on both sides
    lines = scene.layer("grid").lines
    dl = cam.depth(lines)
    crosses = (np.sign(dl[:-1]) != np.sign(dl[1:])) & ~np.isnan(dl[:-1]) & ~np.isnan(dl[1:])
    jumps = np.linalg.norm(raw_xy[1:][crosses] - raw_xy[:-1][crosses], axis=1)
    assert np.median(jumps) > 2 * S
    # clipped: no row is the image of a point behind the camera
    behind = cam.project(lines[dl < 0])
    got = clipped.items[0].points
    assert not (np.abs(got[None] - behind[:, None]).max(axis=2) < 1e-9).any()
    assert len(crossing_jumps(got)) > 0


def test_view_parameters_overrides_and_errors():
    params = {p.name: p for p in view_parameters(view_kappa=45.0, eye_base=3.0)}
    assert params["view_kappa"].default == 45.0 and params["eye_base"].default == 3.0
    assert params["view_kappa"].wrap and params["view_omega"].wrap
    assert params["view_kappa"].unit == "deg"
    assert {"clip", "anaglyph", "eye_base"} <= set(params)
    with pytest.raises(InputError, match="unknown name"):
        view_parameters(view_zoom=2.0)
    with pytest.raises(InputError, match="distance"):
        grabmaier_camera([0, 0, 0], -1.0, 0.5)
    with pytest.raises(InputError, match="view_point"):
        grabmaier_camera([0, 0], 10.0, 0.5)
    with pytest.raises(InputError, match="kappa"):
        grabmaier_rotation(float("nan"), 0.0)
    with pytest.raises(InputError, match="size"):
        overview_panel(DEFAULTS, [(np.zeros((2, 3)), Style(), "x")], size=-1.0)
    with pytest.raises(InputError, match="the roles are"):
        role_style("sky")
