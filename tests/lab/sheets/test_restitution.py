"""The restitution sheet: errors give the parallaxes the collinearity equations predict, the
exercise's hidden errors are removed by hand and by least squares, unsuitable and critical
configurations are said and flagged."""

import numpy as np
import pytest

from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.lab.drawing import Points, Polyline
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.restitution import (
    DEFAULT_ERRORS,
    gruber_points,
    hidden_errors,
    restitution_cameras,
    restitution_state,
)

SHEET = get_sheet("restitution")


def state(**values):
    """The sheet's state with no errors but those given (the sheet opens with an error)."""
    return restitution_state(SHEET.resolve({**dict.fromkeys(DEFAULT_ERRORS, 0.0), **values}))


def test_the_sheet_opens_with_a_telling_error():
    """The default shows the point: the model deforms and every von Gruber point has a
    y-parallax, in the image about c (1 + y^2 / c^2) d_omega (first order, normal case)."""
    assert any(v != 0.0 for v in DEFAULT_ERRORS.values())
    st = restitution_state(SHEET.resolve({}))
    assert np.all(np.abs(st.gruber_image_py) > 0.3)  # mm, image units
    assert np.all(np.abs(st.gruber_result.y_parallax) > 1.0)  # m, model units
    cam1, cam2 = st.originals
    c = float(cam1.principal_distance)
    y = cam2.project(st.gruber)[:, 1]
    first_order = c * (1 + (y / c) ** 2) * np.radians(DEFAULT_ERRORS["err2_omega"])
    assert np.allclose(st.gruber_image_py, first_order, rtol=0.02)  # 2 %: second order
    moved = [np.abs(r.points - lines)[s & r.ok].max() for lines, r, s in st.lines]
    assert max(moved) > 1.0  # metres: the restituted object is not the original
    table = SHEET.draw().panel("gruber").items[0]
    cells = [cell for row in table.rows for cell in row[1:]]
    assert all(cell[0] in "+-" and float(cell) != 0.0 for cell in cells), cells
    assert all(len(col) <= 15 for col in table.columns)  # headers fit the read-out column


def test_zero_values_carry_no_sign():
    table = SHEET.draw({"err2_omega": 0.0}).panel("gruber").items[0]
    assert {cell for row in table.rows for cell in row[1:]} <= {"0.000", "0.0"}


def test_without_errors_the_object_is_restituted_exactly():
    for method in ("simplified", "strict"):
        st = state(method=method)
        for lines, result, seen in st.lines:
            assert seen[~np.isnan(lines).any(axis=1)].all()
            ok = seen & result.ok
            assert ok[seen].all()
            assert np.allclose(result.points[ok], lines[ok], atol=1e-6)  # 1 µm
        assert np.abs(st.gruber_result.y_parallax).max() < 1e-6
        assert np.abs(st.gruber_image_py).max() < 1e-9  # mm


@pytest.mark.parametrize("d_omega", [0.05, -0.2])
def test_omega_error_gives_the_collinearity_y_parallax(d_omega):
    """Default pair = normal case (vertical axes, base along X). Camera 2 restituted with an
    omega error reads (x, y) as the ray R_omega (x, y, -c); the true camera images it at
    (x', y') = -c (R_omega p)_xy / (R_omega p)_z; the simplified intersection then gives
    h = B c / (x1 - x') below the cameras and p_y = h (y' - y1) / c."""
    st = state(method="simplified", err2_omega=d_omega)
    cam1, cam2 = st.originals
    c = float(cam1.principal_distance)
    B = float(cam2.projection_centre[0] - cam1.projection_centre[0])
    X = st.gruber
    xy1, xy2 = cam1.project(X), cam2.project(X)
    q = np.column_stack([xy2, np.full(6, -c)]) @ matrix_from_opk([np.radians(d_omega), 0, 0]).T
    xp, yp = -c * q[:, 0] / q[:, 2], -c * q[:, 1] / q[:, 2]
    h = B * c / (xy1[:, 0] - xp)
    assert np.allclose(st.gruber_result.points[:, 2], cam1.projection_centre[2] - h, atol=1e-6)
    assert np.allclose(st.gruber_result.y_parallax, h * (yp - xy1[:, 1]) / c, atol=1e-6)
    # first order: every von Gruber point gets about h / c * (c + y^2 / c) d_omega
    assert np.all(np.sign(st.gruber_result.y_parallax) == np.sign(d_omega))


def test_every_parameter_has_an_error_that_moves_the_restitution():
    base = state()
    names = [p.name for p in SHEET.parameters if p.name.startswith("err")]
    assert len(names) == 18  # 9 per camera: X0 Y0 Z0 omega phi kappa c x_h y_h
    for name in names:
        value = 0.5 if name.endswith(("omega", "phi", "kappa", "c", "xh", "yh")) else 5.0
        moved = state(**{name: value})
        diff = np.nanmax(np.abs(moved.points_result.points - base.points_result.points))
        assert diff > 0.01, name  # metres


@pytest.mark.parametrize("pair", ["dependent", "independent"])
def test_exercise_hidden_errors_removed_by_hand_and_by_least_squares(pair):
    st = state(mode="exercise", pair=pair, exercise_seed=7)
    assert len(st.hidden) == 5
    assert np.abs(st.gruber_result.y_parallax).max() > 0.5  # the hidden errors show (m)
    assert st.hidden == hidden_errors(7, pair, 540.0)
    # the student turns the knobs to minus the hidden errors: the parallaxes vanish
    fixed = state(
        mode="exercise", pair=pair, exercise_seed=7, **{k: -v for k, v in st.hidden.items()}
    )
    assert np.abs(fixed.gruber_result.y_parallax).max() < 1e-6
    # least squares finds the same corrections
    solved = state(mode="exercise", pair=pair, exercise_seed=7, solve=True)
    ro = solved.solution
    assert ro is not None and ro.pair == pair
    assert np.abs(solved.gruber_result.y_parallax).max() < 1e-6
    expected = [-v for v in st.hidden.values()]
    got = [
        c if n in ("by", "bz") else np.degrees(c)
        for n, c in zip(ro.names, ro.corrections, strict=True)
    ]
    assert np.allclose(got, expected, atol=1e-6)
    # reveal lists them; without reveal they stay hidden
    shown = SHEET.draw({"mode": "exercise", "pair": pair, "reveal": True, "exercise_seed": 7})
    hidden = SHEET.draw({"mode": "exercise", "pair": pair, "exercise_seed": 7})
    text = repr(shown.panel("readout").items[0].rows)
    assert all(name in text for name in st.hidden)
    assert not any(name in repr(hidden.panel("readout").items[0].rows) for name in st.hidden)
    assert "hold Q" in hidden.caption


def test_solve_leaves_the_parallaxes_of_an_interior_error():
    before = np.abs(state(err2_c=3.0).gruber_image_py).max()
    st = state(solve=True, err2_c=3.0)
    assert st.solution is not None
    # a wrong principal distance cannot be absorbed by the five elements: the least squares
    # reduce the y-parallaxes (about y dc / c = 2 mm at the corners) but leave a remainder
    after = np.abs(st.gruber_image_py).max()
    assert before > 1.0 and 1e-3 < after < 0.1 * before  # mm in the image


def test_simplified_method_says_when_it_does_not_suit():
    d = SHEET.draw({"method": "simplified", "cam2_x0": -270.0, "cam2_y0": 540.0})
    assert "base in V direction" in d.caption
    rows = dict(d.panel("readout").items[0].rows)
    assert "does not suit" in rows["suitability"]
    horizontal = SHEET.draw(
        {"method": "simplified", "cam1_omega": 90.0, "cam2_omega": 90.0, "scene": "box"}
    )
    assert "horizontal camera axis" in horizontal.caption
    # the von Gruber points under the horizontal cameras lie on their critical planes: they
    # are said to be not imaged, never given as meaningless numbers
    rows = horizontal.panel("gruber").items[0].rows
    assert [r[1] for r in rows[:2]] == ["not imaged"] * 2
    assert all(len(cell) < 12 for r in rows for cell in r), rows
    assert "suits" in dict(SHEET.draw().panel("readout").items[0].rows)["suitability"]
    # the dependent pair cannot fix the scale with bx = 0: solve says so instead of failing
    d = SHEET.draw({"solve": True, "cam2_x0": -270.0, "cam2_y0": 540.0})
    assert "bx is zero" in dict(d.panel("readout").items[0].rows)["least squares"]


def _finite(panel, name):
    items = [it for it in panel.items if it.name == name]
    pts = np.concatenate([it.points for it in items])
    return pts[~np.isnan(pts).any(axis=1)]


def test_critical_cases_are_flagged_not_drawn_as_wild_lines():
    # restitution camera 1 turned to look up: every intersection lies behind it
    st = state(err1_omega=180.0)
    flags = np.concatenate([r.status[s] for _, r, s in st.lines])
    assert np.all(flags != 0)
    d = SHEET.draw({"err1_omega": 180.0})
    ov = d.panel("overview")
    assert any(isinstance(it, Points) and it.name.startswith("flagged") for it in ov.items)
    assert len(_finite(ov, "restituted object")) == 0
    # a 1 cm base: the rays meet at far less than 0.5 degrees
    st = state(cam2_x0=-269.99)
    assert all((r.status[s] & 1).all() for _, r, s in st.lines)
    d = SHEET.draw({"cam2_x0": -269.99, "err2_omega": 0.3})
    ov = d.panel("overview")
    assert len(_finite(ov, "restituted object")) == 0
    S = float(SHEET.resolve({})["view_size"])
    for it in ov.items:
        if isinstance(it, Polyline | Points):
            xy = it.points[~np.isnan(it.points).any(axis=1)]
            assert np.all(np.abs(xy) < 20 * S), it.name  # nothing runs off to infinity


def test_bad_input():
    with pytest.raises(InputError, match="valid choices are simplified, strict"):
        SHEET.draw({"method": "midpoint"})
    with pytest.raises(InputError, match="no parameter"):
        SHEET.draw({"err3_omega": 1.0})
    with pytest.raises(DegenerateConfigurationError, match="principal distance"):
        SHEET.draw({"cam1_c": 50.0, "err1_c": -60.0})
    # the module's public helpers refuse bad values with one sentence, too
    with pytest.raises(InputError, match="valid choices are dependent, independent"):
        hidden_errors(1, "free", 540.0)
    with pytest.raises(InputError, match="base_length: must be positive"):
        hidden_errors(1, "dependent", -5.0)
    cams = state().originals
    with pytest.raises(InputError, match="height: contains NaN"):
        gruber_points(*cams, float("nan"))
    with pytest.raises(InputError, match="errors of camera 2: expected numbers"):
        restitution_cameras(cams, {"err2_omega": "a lot"})


def test_drawing_layout():
    d = SHEET.draw({"err2_phi": 0.1})
    assert [p.key for p in d.panels] == ["overview", "gruber", "readout"]
    table = d.panel("gruber").items[0]
    assert [r[0] for r in table.rows] == ["1", "2", "3", "4", "5", "6"]
    names = {it.name for it in d.panel("overview").items}
    for expected in (
        "original object",
        "restituted object",
        "original cameras",
        "restitution cameras",
        "von Gruber points",
    ):
        assert expected in names
    assert any(n == "parallaxes (exaggerated)" for n in names)


def test_von_gruber_layout_and_the_kappa_pattern():
    """Layout 3 4 / 1 2 / 5 6 (base along +X, 3 and 4 at +Y): a kappa error of camera 2
    gives y-parallaxes about -x_2 d_kappa, so 2, 4 and 6 (under camera 2, x_2 = 0) stay
    nearly free while 1, 3 and 5 (x_2 = -c B / H) carry about c B / H d_kappa."""
    st = state(err2_kappa=0.3)
    g = st.gruber
    B = 540.0  # m, the default base along X
    assert np.allclose(g[[2, 3], 1] - g[[0, 1], 1], B) and np.allclose(g[[4, 5], 1], -B)
    assert np.allclose(g[[0, 2, 4], 0], -270.0) and np.allclose(g[[1, 3, 5], 0], 270.0)
    py = st.gruber_image_py
    assert np.all(np.abs(py[[1, 3, 5]]) < 0.01 * np.abs(py[[0, 2, 4]]).min())
    c, H = 153.0, 970.0 - float(st.scene.centre[2])  # mm, m
    assert np.allclose(np.abs(py[[0, 2, 4]]), c * B / H * np.radians(0.3), rtol=0.05)


def _drawn(d, name_start):
    for it in d.panel("overview").items:
        if it.name.startswith(name_start):
            return it.points
    raise AssertionError(f"no overview item {name_start!r}")


@pytest.mark.parametrize("method", ["strict", "simplified"])
def test_parallax_exaggeration_scales_the_vectors_and_only_them(method, monkeypatch):
    """Drawn at factors k1 and k2, each parallax vector is P +- k p / 2 about the same
    restituted point P: in object space its length scales by exactly k2 / k1; on the
    drawing (a perspective view, so lengths are not proportional) the four drawn ends of
    a vector have the cross-ratio (1 + r)^2 / (4 r), r = k2 / k1, the projective invariant
    of that scaling; nothing else moves."""
    import photogeom.lab.sheets.restitution as module

    handed: list[list] = []
    real = module.overview_panel

    def recording(params, layers, **kwargs):
        handed.append(list(layers))
        return real(params, layers, **kwargs)

    monkeypatch.setattr(module, "overview_panel", recording)
    k1, k2 = 10.0, 37.0
    r = k2 / k1
    d1 = SHEET.draw({"method": method, "exaggeration": k1})
    d2 = SHEET.draw({"method": method, "exaggeration": k2})

    # Object space: segments (a, b, NaN) from the layers given to the view.
    def segments(layers, k):
        (seg,) = [pts for pts, _, name in layers if name == "parallaxes (exaggerated)"]
        return seg.reshape(-1, 3, 3)

    s1, s2 = segments(handed[0], k1), segments(handed[1], k2)
    assert s1.shape == s2.shape and len(s1) > 100
    assert np.isnan(s1[:, 2]).all() and np.isnan(s2[:, 2]).all()
    v1, v2 = s1[:, 1] - s1[:, 0], s2[:, 1] - s2[:, 0]
    len1, len2 = np.linalg.norm(v1, axis=1), np.linalg.norm(v2, axis=1)
    assert np.all(len1 > 0)  # the default errors leave a parallax everywhere
    np.testing.assert_allclose(len2 / len1, r, rtol=1e-12)  # exact up to rounding
    np.testing.assert_allclose(v2, r * v1, rtol=1e-12, atol=1e-12)  # same direction
    mid1, mid2 = s1[:, :2].mean(axis=1), s2[:, :2].mean(axis=1)
    np.testing.assert_allclose(mid1, mid2, rtol=0, atol=1e-9)  # m: the points stay
    st = state(method=method, **DEFAULT_ERRORS)
    good = st.points_seen & st.points_result.ok
    np.testing.assert_allclose(mid1, st.points_result.points[good], atol=1e-9)  # m
    np.testing.assert_allclose(v1, k1 * st.points_result.parallax[good], atol=1e-9)  # m

    # The drawing: the restituted object and everything but the parallaxes are identical.
    for it1, it2 in zip(d1.panel("overview").items, d2.panel("overview").items, strict=True):
        if it1.name != "parallaxes (exaggerated)":
            assert it1.name == it2.name
            np.testing.assert_array_equal(it1.points, it2.points)
    p1 = _drawn(d1, "parallaxes (exaggerated)").reshape(-1, 3, 2)
    p2 = _drawn(d2, "parallaxes (exaggerated)").reshape(-1, 3, 2)
    assert p1.shape == p2.shape == (len(s1), 3, 2)
    # Ends on one line, in order A = far end at k2, B, C at k1, D: cross-ratio
    # (AC * BD) / (BC * AD) = (1 + r)^2 / (4 r).
    A, B, C, D = p2[:, 0], p1[:, 0], p1[:, 1], p2[:, 1]
    dist = lambda u, w: np.linalg.norm(w - u, axis=1)  # noqa: E731
    cr = dist(A, C) * dist(B, D) / (dist(B, C) * dist(A, D))
    np.testing.assert_allclose(cr, (1 + r) ** 2 / (4 * r), rtol=1e-9)
    cross = (C - B)[:, 0] * (D - A)[:, 1] - (C - B)[:, 1] * (D - A)[:, 0]
    assert np.all(np.abs(cross) <= 1e-9 * dist(B, C) * dist(A, D))  # collinear


@pytest.mark.parametrize("scene", ["dtm", "buildings", "landscape"])
def test_restitution_overview_frames_cameras_and_object(scene):
    sheet = get_sheet("restitution")
    panel = sheet.draw(sheet.resolve({"scene": scene})).panel("overview")
    drawn = [it for it in panel.items if isinstance(it, Polyline) and "parallax" not in it.name]
    assert {it.name for it in drawn} >= {"original object", "original cameras"}
    pts = np.concatenate([it.points for it in drawn])  # the exaggerated parallaxes may leave
    pts = pts[~np.isnan(pts[:, 0])]
    (x0, x1), (y0, y1) = panel.x_range, panel.y_range
    # photo mm of the view: everything drawn lies inside the fixed ranges ...
    assert pts[:, 0].min() >= x0 and pts[:, 0].max() <= x1
    assert pts[:, 1].min() >= y0 and pts[:, 1].max() <= y1
    # ... and fills most of their height (tight framing: no wide empty band)
    assert np.ptp(pts[:, 1]) > 0.75 * (y1 - y0)


def test_the_sheet_opens_on_grabmaiers_simplified_intersection():
    """Grabmaier's sheet opens on the simplified intersection (his eq. (3)) for the
    frame-camera pair: the default state's von Gruber points are eq. (3) solved by hand
    in the (U, W) plane with the restitution cameras' rays, V the mean of V1 and V2 and
    p_y = V2 - V1; the strict one (eq. 4) is one switch away and differs."""
    assert SHEET.parameter("method").default == "simplified"
    st = restitution_state(SHEET.resolve())
    rays = []
    for orig, rest in zip(st.originals, st.restitution, strict=True):
        xy = orig.project(st.gruber)  # measured with the original camera
        rays.append((rest.projection_centre, rest.ray_directions(xy)))
    (X1, d1), (X2, d2) = rays
    det = d1[:, 0] * d2[:, 2] - d1[:, 2] * d2[:, 0]
    bu, bw = X2[0] - X1[0], X2[2] - X1[2]
    t1 = (bu * d2[:, 2] - bw * d2[:, 0]) / det
    t2 = (bu * d1[:, 2] - bw * d1[:, 0]) / det
    V1, V2 = X1[1] + t1 * d1[:, 1], X2[1] + t2 * d2[:, 1]
    expected = np.column_stack([X1[0] + t1 * d1[:, 0], 0.5 * (V1 + V2), X1[2] + t1 * d1[:, 2]])
    assert np.allclose(st.gruber_result.points, expected, atol=1e-6)  # 1 µm
    assert np.allclose(st.gruber_result.y_parallax, V2 - V1, atol=1e-6)
    assert np.all(np.abs(V2 - V1) > 1.0)  # the default error shows (metres)
    drawing = SHEET.draw()
    rows = dict(drawing.panel("readout").items[0].rows)
    assert rows["intersection"] == "simplified, eq. (3)"
    assert rows["suitability"] == "suits this pair"
    assert "strict one is a switch away" in drawing.caption
    strict = restitution_state(SHEET.resolve({"method": "strict"}))
    assert np.abs(strict.gruber_result.points - st.gruber_result.points).max() > 1e-3
    assert "switch away" not in SHEET.draw({"method": "strict"}).caption
