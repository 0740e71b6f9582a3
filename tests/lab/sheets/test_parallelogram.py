"""Sheet "parallelogram": the read-out against the library and the truth, the vanishing
points against an independent construction, the Monte Carlo against the stated covariance,
and the degenerate views (optical axis perpendicular to the plane, a pair of sides parallel
to the image plane) drawn without a crash or a NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import Label, Points, Polyline, Table
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.parallelogram import (
    MC_SAMPLES,
    scene_from_params,
    solve,
    vanishing_points,
)
from photogeom.parallelogram import (
    distance_ratios_volumetric,
    distances_from_ratios,
    image_vectors,
    orient_parallelogram,
)

SHEET = get_sheet("parallelogram")


def params(**kw: object) -> dict:
    return SHEET.resolve(kw)


def rows_of(drawing) -> dict[str, tuple[str, str]]:
    table = drawing.panel("readout").items[0]
    assert isinstance(table, Table)
    return {r[0]: (r[1], r[2]) for r in table.rows}


def all_text(drawing) -> list[str]:
    out = [drawing.caption]
    for panel in drawing.panels:
        out.append(panel.title)
        for item in panel.items:
            if isinstance(item, Table):
                out.extend(c for row in item.rows for c in row)
            elif isinstance(item, Label):
                out.append(item.text)
    return out


# --- smoke / shape ---------------------------------------------------------------------
def test_registered_and_draws_its_panels() -> None:
    d = SHEET.draw()
    assert [p.key for p in d.panels] == [
        "image",
        "overview",
        "focal_histogram",
        "centre_cloud",
        "readout",
    ]


# --- accuracy: noise-free read-out equals the truth and the library --------------------
@pytest.mark.parametrize("source", ["rectangle", "ratio", "given"])
@pytest.mark.parametrize(
    "geometry",
    [
        {},
        {"cam_tilt": 60.0, "cam_azimuth": -50.0, "cam_roll": 20.0, "pg_width": 2.0},
        {"cam_tilt": 25.0, "cam_azimuth": 130.0, "cam_focal": 3000.0, "cam_distance": 30.0},
    ],
)
def test_noise_free_solution_is_the_truth(source: str, geometry: dict) -> None:
    p = params(sigma=0.0, focal_source=source, **geometry)
    sol = solve(p)
    sc = scene_from_params(p)
    res = sol.result
    true_d = np.linalg.norm(sc.corners - sc.camera.projection_centre, axis=-1)
    true_d /= true_d[0]
    # 1e-9 relative: the direct solution is exact on exact data
    np.testing.assert_allclose(sol.distances_volumetric, true_d, rtol=1e-9)
    np.testing.assert_allclose(sol.distances_vanishing, true_d, rtol=1e-9)
    np.testing.assert_allclose(res.distances, true_d, rtol=1e-9)
    assert float(res.width_height_ratio) == pytest.approx(sc.width / sc.height, rel=1e-9)
    assert float(res.angle_deg) == pytest.approx(90.0, abs=1e-7)  # degrees
    assert float(res.focal_length) == pytest.approx(sc.focal_length, rel=1e-8)
    eo = res.exterior_orientation
    assert eo is not None
    np.testing.assert_allclose(eo["projection_centre"], sc.camera.projection_centre, atol=1e-7)
    np.testing.assert_allclose(
        eo["omega_phi_kappa_deg"], np.degrees(opk_from_matrix(sc.camera.rotation_matrix)), atol=1e-7
    )
    # the read-out shows recovered == true for every quantity of the solution
    rows = rows_of(SHEET.draw(p))
    for key, (recovered, true) in rows.items():
        if key.startswith(("distances", "width", "angle", "focal", "projection", "omega", "(C2")):
            assert recovered == true, key


def test_readout_equals_the_library_on_a_noisy_photo() -> None:
    p = params(sigma=0.8, seed=7, cam_tilt=50.0)
    sol = solve(p)
    sc = sol.scene
    # van den Heuvel's order: c from the right angle alone (eq. 19), then the exterior
    # orientation from the object points with that c (eqs. 21-26)
    step1 = orient_parallelogram(
        sol.observed, frame="photo", shape="rectangle", sigma=0.8, refine=False
    )
    assert step1.focal_length_source == "rectangle"
    ref = orient_parallelogram(
        sol.observed,
        frame="photo",
        shape="rectangle",
        focal_length=float(step1.focal_length),
        object_points=sc.corners,
        sigma=0.8,
        refine=False,
    )
    rows = rows_of(SHEET.draw(p))
    assert rows["width/height ratio (eq. 17)"][0] == f"{float(ref.width_height_ratio):.4f}"
    assert rows["focal length, rectangularity (eq. 19)"][0] == f"{float(ref.focal_length):.2f} px"
    X0 = ref.exterior_orientation["projection_centre"]
    assert rows["projection centre X0 [m]"][0] == ", ".join(f"{v:.3f}" for v in X0)
    # eq. (4) on the measured corners (the library's result gives them after the shape
    # conditions are imposed, so the step-1 functions are the reference here)
    h = image_vectors(sol.observed, float(ref.focal_length))
    dist = distances_from_ratios(distance_ratios_volumetric(h), h)
    d = ", ".join(f"{v:.5f}" for v in dist[1:])
    assert rows["distances d2, d3, d4 / d1, volumetric (eq. 4)"][0] == d
    # the two approaches of step 1 agree to rounding on noisy data too (eqs. 9-15)
    np.testing.assert_allclose(sol.distances_vanishing, sol.distances_volumetric, rtol=1e-12)
    # the observed corners are the true ones plus the seeded noise
    assert not np.allclose(sol.observed, sc.photo)


def test_vanishing_points_match_the_intersection_of_image_lines() -> None:
    sol = solve(params(sigma=0.0, cam_tilt=55.0, cam_azimuth=20.0))
    xy = sol.observed
    r, vp = vanishing_points(xy, sol.scene.focal_length)
    h = np.column_stack([xy, np.ones(4)])  # independent: homogeneous lines in the photo
    for k, ((a, b), (c, d)) in enumerate((((0, 1), (3, 2)), ((0, 3), (1, 2)))):
        v = np.cross(np.cross(h[a], h[b]), np.cross(h[c], h[d]))
        np.testing.assert_allclose(vp[k, :2] / vp[k, 2], v[:2] / v[2], rtol=1e-9)
    # r1, r2 are the object directions of the sides in the camera frame (eq. 6)
    R = sol.scene.camera.rotation_matrix
    P = sol.scene.corners
    for k, (a, b) in enumerate(((0, 1), (0, 3))):
        side = R.T @ (P[b] - P[a])
        assert abs(abs(side @ r[k]) / np.linalg.norm(side) - 1.0) < 1e-9


def test_vanishing_point_at_infinity_is_labelled_not_drawn() -> None:
    # azimuth 0 and no roll: P1P2 is parallel to the image plane and to the x axis
    d = SHEET.draw(params(sigma=0.0, cam_azimuth=0.0, focal_source="given"))
    labels = [it.text for it in d.panel("image").items if isinstance(it, Label)]
    assert labels.count("V1") == 1  # the label of the lines; where it is, in the title
    assert d.panel("image").title.startswith("Photo: V1 at infinity, V2 at (")
    lines = [it for it in d.panel("image").items if isinstance(it, Polyline)]
    xr = d.panel("image").x_range
    for line in lines:  # everything stays inside the panel (clipped)
        pts = line.points[np.isfinite(line.points[:, 0])]
        assert np.all(pts[:, 0] >= xr[0] - 1e-6) and np.all(pts[:, 0] <= xr[1] + 1e-6)


# --- Monte Carlo -------------------------------------------------------------------------
def test_monte_carlo_cloud_size_and_seed() -> None:
    a = solve(params(sigma=0.5, seed=3))
    b = solve(params(sigma=0.5, seed=3))
    c = solve(params(sigma=0.5, seed=4))
    assert len(a.mc_centres) + a.mc_failed == MC_SAMPLES
    assert len(a.mc_focal) == len(a.mc_centres)
    np.testing.assert_array_equal(a.mc_centres, b.mc_centres)
    assert not np.allclose(a.mc_centres, c.mc_centres)
    cloud = d_cloud = SHEET.draw(params(sigma=0.5, seed=3)).panel("centre_cloud")
    pts = [it for it in d_cloud.items if isinstance(it, Points) and it.name.startswith("Monte")]
    # a marker for every sample, NaN for the refused (the same number in every frame)
    assert pts and len(pts[0].points) == MC_SAMPLES
    assert np.count_nonzero(np.isfinite(pts[0].points[:, 0])) == len(a.mc_centres)
    assert cloud.kind == "plot"


def test_refined_monte_carlo_matches_the_stated_covariance() -> None:
    sol = solve(params(sigma=1.0, seed=11, mc_refine=True, cam_tilt=50.0))
    assert sol.mc_failed == 0 and sol.stated_centre_cov is not None
    assert sol.stated_focal_sd is not None
    sd_mc = np.std(sol.mc_centres, axis=0, ddof=1)
    sd_stated = np.sqrt(np.diag(sol.stated_centre_cov))
    # 200 samples: the sample sd is within about 3 x 5 % of the truth; allow 25 %
    np.testing.assert_allclose(sd_mc, sd_stated, rtol=0.25)
    assert np.std(sol.mc_focal, ddof=1) == pytest.approx(sol.stated_focal_sd, rel=0.25)
    # the direct solution scatters at least as much as the optimum, within sampling noise
    direct = solve(params(sigma=1.0, seed=11, cam_tilt=50.0))
    assert np.std(direct.mc_focal, ddof=1) >= 0.8 * sol.stated_focal_sd


def _sd_cells(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.replace("px", "").split(",")])


@pytest.mark.parametrize("mc_refine", [False, True])
def test_default_readout_compares_like_with_like(mc_refine: bool) -> None:
    """The default read-out (and its refined toggle): the Monte Carlo sd of X0 and of c
    beside the sd stated for the same estimator, and the row names which one it is."""
    rows = rows_of(SHEET.draw(params(mc_refine=mc_refine)))
    word = "refinement" if mc_refine else "direct solution"
    (x0,) = [k for k in rows if k.startswith("sd of X0") and word in k]
    (c,) = [k for k in rows if k.startswith("sd of c") and word in k]
    # 200 normal samples: the relative sd of a sample sd is 1 / sqrt(2 * 199) = 5.0 %;
    # 15 % is three of those (the linearisation at sigma 0.5 px adds well under 1 %)
    for key in (x0, c):
        mc, stated = (_sd_cells(v) for v in rows[key])
        np.testing.assert_allclose(mc, stated, rtol=0.15)
    if not mc_refine:  # the optimum is shown too, and the direct scatter is larger in Y
        (best,) = [k for k in rows if k.startswith("sd stated by the least-squares")]
        optimum = _sd_cells(rows[best][0].split(";")[0])
        assert optimum[1] < 0.8 * _sd_cells(rows[x0][1])[1]


def test_direct_covariance_against_a_large_monte_carlo() -> None:
    """The direct solution's propagated covariance against 4000 samples (sd within 5 %:
    2.2 % sampling sd of a sample sd, times about two)."""
    from photogeom.lab.sheets._parallelogram_model import _direct_estimates

    sol = solve(params(sigma=0.5))
    rng = np.random.default_rng(42)
    photos = sol.scene.photo + 0.5 * rng.standard_normal((4000, 4, 2))
    centres, focal, ok, _ = _direct_estimates(sol.scene, "rectangle", photos, 0.5)
    assert ok.all() and sol.stated_centre_cov is not None and sol.stated_focal_sd is not None
    np.testing.assert_allclose(
        np.std(centres, axis=0, ddof=1), np.sqrt(np.diag(sol.stated_centre_cov)), rtol=0.05
    )
    assert np.std(focal, ddof=1) == pytest.approx(sol.stated_focal_sd, rel=0.05)


def test_cloud_grows_linearly_with_sigma() -> None:
    a = solve(params(sigma=0.2, seed=5))
    b = solve(params(sigma=0.4, seed=5))
    X0 = a.scene.camera.projection_centre
    ra = np.sqrt(np.mean(np.sum((a.mc_centres - X0) ** 2, -1)))
    rb = np.sqrt(np.mean(np.sum((b.mc_centres - X0) ** 2, -1)))
    assert rb / ra == pytest.approx(2.0, rel=0.05)  # linear regime: twice the noise


# --- degenerate views ----------------------------------------------------------------------
@pytest.mark.parametrize("tilt", [0.0, 0.5, 2.0])
def test_perpendicular_view_says_why_and_never_shows_nan(tilt: float) -> None:
    d = SHEET.draw(params(cam_tilt=tilt, sigma=0.5))
    text = all_text(d)
    assert not any("nan" in t.lower() for t in text)
    rows = rows_of(d)
    focal = next(v for k, v in rows.items() if k.startswith("focal length"))
    if tilt == 0.0:
        assert "not determinable" in focal[0]
        assert "perpendicular" in focal[0]
    # the denominator of eq. (19): exactly 0 for the true photo at tilt 0, small near it
    den = rows["(C2 - 1)(C4 - 1), the denominator of eq. (19)"]
    if tilt == 0.0:
        assert den[1] == "0.000e+00"
    assert abs(float(den[1])) < 1e-3 and abs(float(den[0])) < 1e-3
    assert "stated sd" in d.panel("focal_histogram").title


def test_histogram_blows_up_towards_the_perpendicular_view() -> None:
    spread = []
    for tilt in (40.0, 10.0, 3.0):
        sol = solve(params(cam_tilt=tilt, sigma=0.5, seed=2))
        spread.append(np.median(np.abs(sol.mc_focal - sol.scene.focal_length)))
    assert spread[0] < spread[1] < spread[2]
    assert spread[2] > 20 * spread[0]


def test_not_a_rectangle_uses_the_known_ratio() -> None:
    d = SHEET.draw(params(pg_angle=75.0, sigma=0.0))
    rows = rows_of(d)
    assert "focal length, known ratio (eq. 17)" in rows
    test = next(v for k, v in rows.items() if k.startswith("rectangularity"))
    assert "rejected" in test[0] and "not a rectangle" in test[1]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    tilt=st.floats(0.0, 80.0),
    azimuth=st.floats(-180.0, 180.0),
    roll=st.floats(-180.0, 180.0),
    angle=st.sampled_from([90.0, 60.0, 120.0]),
    sigma=st.sampled_from([0.0, 0.3, 3.0]),
)
def test_any_view_draws_without_nan_text(
    tilt: float, azimuth: float, roll: float, angle: float, sigma: float
) -> None:
    d = SHEET.draw(
        params(cam_tilt=tilt, cam_azimuth=azimuth, cam_roll=roll, pg_angle=angle, sigma=sigma)
    )
    assert not any("nan" in t.lower() for t in all_text(d))
    for panel in d.panels:
        for item in panel.items:
            if isinstance(item, Polyline | Points):
                assert not np.any(np.isinf(item.points))
    assert math.isfinite(float(d.panel("image").x_range[1]))


@pytest.mark.parametrize(
    "geometry",
    [
        {},
        {"cam_azimuth": 0.0},
        {"cam_azimuth": 60.0, "cam_tilt": 60.0},
        {"cam_roll": 90.0},
        {"cam_tilt": 5.0, "cam_azimuth": -120.0},
        {"pg_angle": 60.0, "cam_distance": 6.0},
    ],
)
def test_image_labels_inside_the_panel_and_clear_of_lines_and_markers(geometry: dict) -> None:
    """Finding of the audit: the vanishing-point labels were cut off at the top and lay on
    the dashed lines, P1 covered the principal-point cross. Every label's estimated box
    (the sheet's own generous size estimate) lies inside the panel; the vanishing-point
    labels cover no line or marker; no corner label covers the principal point."""
    from photogeom.lab.sheets._parallelogram_photo import _label_box, _obstacle_points

    panel = SHEET.draw(params(**geometry)).panel("image")
    box = (*panel.x_range, *panel.y_range)
    labels = [it for it in panel.items if isinstance(it, Label)]
    assert {lab.text[:2] for lab in labels} >= {"P1", "P2", "P3", "P4", "V1", "V2"}
    obstacles = _obstacle_points([it for it in panel.items if not isinstance(it, Label)], box)
    for lab in labels:
        x0, x1, y0, y1 = _label_box(lab.position, lab.text, lab.anchor, box)
        assert box[0] <= x0 and x1 <= box[1] and box[2] <= y0 and y1 <= box[3], lab.text
        if not lab.text.startswith("P"):  # a vanishing-point label (or its second line)
            inside = (obstacles[:, 0] > x0) & (obstacles[:, 0] < x1)
            inside &= (obstacles[:, 1] > y0) & (obstacles[:, 1] < y1)
            assert not inside.any(), lab.text
        else:
            assert not (x0 < 0.0 < x1 and y0 < 0.0 < y1), lab.text


def test_direct_covariance_riding_along_the_monte_carlo_equals_its_own_call() -> None:
    """The 16 Jacobian photos solved in the Monte Carlo's batch give the same covariance
    as a call of their own (to rounding: 1e-12 relative)."""
    from photogeom.lab.sheets import _parallelogram_model as m

    p = params(cam_azimuth=41.0, sigma=0.7)
    key = tuple(float(p[k]) for k in m.GEOMETRY_KEYS)
    m._DIRECT_COV.pop((key, "rectangle"), None)
    m._solve.cache_clear()  # not the kept solution: the Monte Carlo runs again
    sol = solve(p)  # fills the cache from the combined call
    cov, sd, msg = m._DIRECT_COV[(key, "rectangle")]
    own = m._direct_covariance(
        *m._direct_estimates(sol.scene, "rectangle", m._jacobian_photos(sol.scene), 1.0),
        "rectangle",
    )
    assert msg == "" and own[2] == "" and cov is not None and own[0] is not None
    np.testing.assert_allclose(cov, own[0], rtol=1e-9)
    assert sd == pytest.approx(own[1], rel=1e-9)
    np.testing.assert_allclose(sol.stated_centre_cov, cov * 0.7**2, rtol=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_refined_covariance_in_closed_form_equals_the_library_refinement(seed: int) -> None:
    """The refinement's covariance at the truth, (A^T A)^-1 of the resection in closed
    form, against refine_parallelogram started at the true solution (which iterates and
    states its own): the same to 1e-7 relative on random geometries, both sources."""
    from photogeom.lab.sheets import _parallelogram_model as m
    from photogeom.parallelogram import refine_parallelogram

    rng = np.random.default_rng(seed)
    checked = 0
    while checked < 6:
        p = params(
            cam_azimuth=float(rng.uniform(-180, 180)),
            cam_tilt=float(rng.uniform(2, 85)),
            cam_roll=float(rng.uniform(-180, 180)),
            pg_angle=float(rng.choice([90.0, rng.uniform(20, 160)])),
            cam_distance=float(rng.uniform(3, 100)),
            cam_focal=float(rng.uniform(200, 10000)),
        )
        try:
            scene = m.scene_from_params(p)
        except DegenerateConfigurationError:  # a corner behind the camera
            continue
        source = "rectangle" if scene.rectangle else "ratio"
        cam = scene.camera
        model = cam.to_camera_frame(scene.corners)
        lib = refine_parallelogram(
            scene.photo,
            scene.focal_length,
            estimate_focal=True,
            shape=m._problem(scene, source)["shape"],
            initial_model_points=model / np.linalg.norm(model[0]),
            object_points=scene.corners,
            initial_rotation=cam.rotation_matrix,
            initial_centre=cam.projection_centre,
            initial_scale=float(np.linalg.norm(scene.corners[0] - cam.projection_centre)),
            sigma=1.0,
        )
        ours = m._refined_from_truth(scene, source)
        assert ours is not None and ours[0] is not None and ours[1] is not None
        cov = np.asarray(lib.covariance["projection_centre"])
        np.testing.assert_allclose(ours[0], cov, rtol=1e-7, atol=1e-7 * np.abs(cov).max())
        assert ours[1] == pytest.approx(float(np.sqrt(lib.covariance["focal_length"])), rel=1e-7)
        checked += 1


def test_refined_covariance_in_closed_form_refuses_a_vertical_axis() -> None:
    """Looking straight down c is not determined by the resection: A loses rank."""
    from photogeom.lab.sheets import _parallelogram_model as m

    scene = m.scene_from_params(params(cam_tilt=0.0))
    assert m._refined_from_truth(scene, "rectangle") is None
