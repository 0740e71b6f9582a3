"""Sheet "parallelogram", issue 16: the second camera (van den Heuvel (1997), section 7)
against the library on the same noisy corners and against the true cameras, its Monte
Carlo against the stated first-order covariance; the rectangle adjustment (eq. 20
imposed) against :func:`photogeom.parallelogram.impose_rectangle`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import Polyline, Table
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets._parallelogram_pair import solve_pair
from photogeom.lab.sheets.parallelogram import solve
from photogeom.parallelogram import (
    angle_at_p1,
    distance_ratios_volumetric,
    image_vectors,
    impose_rectangle,
    model_points,
    orient_parallelogram,
)

SHEET = get_sheet("parallelogram")


def params(**kw: object) -> dict:
    return SHEET.resolve(kw)


def item(panel, name: str):
    found = [it for it in panel.items if getattr(it, "name", None) == name]
    assert len(found) == 1, [getattr(it, "name", None) for it in panel.items]
    return found[0]


def rows(drawing, key: str) -> dict[str, tuple[str, ...]]:
    table = drawing.panel(key).items[0]
    assert isinstance(table, Table)
    return {r[0]: r[1:] for r in table.rows}


def collinearity(R: np.ndarray, X0: np.ndarray, c: float, X: np.ndarray) -> np.ndarray:
    """Photo coordinates (y up) by hand: x = -c (R^T (X - X0))_xy / (R^T (X - X0))_z."""
    q = (X - X0) @ R
    return -c * q[:, :2] / q[:, 2:]


# --- section 7: the second camera ----------------------------------------------------
def test_off_by_default_and_the_panels_with_it_on() -> None:
    keys = [p.key for p in SHEET.draw().panels]
    assert "image_2" not in keys and "relative" not in keys and "adjustment" not in keys
    d = SHEET.draw({"cam2_show": True})
    assert [p.key for p in d.panels] == [
        "image",
        "image_2",
        "overview",
        "focal_histogram",
        "centre_cloud",
        "base_cloud",
        "readout",
        "relative",
    ]
    names = [getattr(it, "name", "") for it in d.panel("overview").items]
    assert "rays of the second camera" in names and "second projection centre" in names


@pytest.mark.parametrize("source", ["rectangle", "ratio", "given"])
def test_relative_orientation_equals_the_library_on_the_same_noisy_corners(source: str) -> None:
    p = params(cam2_show=True, sigma=0.8, seed=3, focal_source=source, cam2_focal=1400.0)
    sol = solve(p)
    pair = solve_pair(p, sol)
    # the second photo is the second camera's collinearity image plus its own noise
    cam2 = pair.camera
    photo2 = collinearity(cam2.rotation_matrix, cam2.projection_centre, 1400.0, sol.scene.corners)
    np.testing.assert_allclose(pair.photo, photo2, atol=1e-9)
    assert 0.1 < np.abs(pair.observed - photo2).max() < 5.0  # sigma 0.8 px
    shape = {"rectangle": "rectangle", "given": "rectangle"}.get(
        source, {"width_height_ratio": 4.0 / 3.0}
    )
    ref = orient_parallelogram(
        sol.observed,
        frame="photo",
        shape=shape,
        focal_length=1200.0 if source == "given" else None,
        sigma=0.8,
        refine=False,
        second_image={"image_points": pair.observed, "focal_length": 1400.0},
    )
    ro, mine = ref.relative_orientation, pair.result.relative_orientation
    np.testing.assert_allclose(mine.base_direction, ro.base_direction, atol=1e-12)
    np.testing.assert_allclose(mine["rotation_matrix"], ro["rotation_matrix"], atol=1e-12)
    np.testing.assert_allclose(mine.scale_ratio, ro.scale_ratio, rtol=1e-12)
    table = rows(SHEET.draw(p), "relative")
    assert table["base direction, frame 1 (eq. 27)"][0] == ", ".join(
        f"{v:.4f}" for v in ro.base_direction
    )
    assert table["scale ratio lambda (eq. 28)"][0] == f"{float(ro.scale_ratio):.5f}"
    opk = ", ".join(f"{v:.3f}" for v in np.asarray(ro["omega_phi_kappa_deg"]))
    assert table["R 2 -> 1: omega, phi, kappa [deg]"][0] == opk


@pytest.mark.parametrize(
    "geometry",
    [{}, {"cam2_tilt": 0.0, "cam2_azimuth": 100.0}, {"cam2_roll": 170.0, "pg_angle": 70.0}],
)
def test_noise_free_pair_is_the_truth(geometry: dict) -> None:
    """sigma = 0: R = R1^T R2, base = R1^T (X02 - X01) / |P1 - X01|, lambda = d2 / d1."""
    p = params(cam2_show=True, sigma=0.0, **geometry)
    sol = solve(p)
    pair = solve_pair(p, sol)
    cam1, cam2 = sol.scene.camera, pair.camera
    R1, R2 = cam1.rotation_matrix, cam2.rotation_matrix
    b = R1.T @ (cam2.projection_centre - cam1.projection_centre)
    d1 = np.linalg.norm(sol.scene.corners[0] - cam1.projection_centre)
    d2 = np.linalg.norm(sol.scene.corners[0] - cam2.projection_centre)
    ro = pair.result.relative_orientation
    np.testing.assert_allclose(ro["rotation_matrix"], R1.T @ R2, atol=1e-8)
    np.testing.assert_allclose(ro.base_direction, b / np.linalg.norm(b), atol=1e-8)
    np.testing.assert_allclose(ro.scale_ratio, d2 / d1, rtol=1e-8)
    table = rows(SHEET.draw(p), "relative")
    for name in ("base direction, frame 1 (eq. 27)", "scale ratio lambda (eq. 28)"):
        assert table[name][0] == table[name][1], (name, table[name])


def test_monte_carlo_of_the_pair_matches_its_stated_covariance() -> None:
    """200 noisy pairs: the spread of lambda, of the angles of R and of the base direction
    within 25 % of the first-order covariance (the standard error of a standard deviation
    from 200 samples is 5 %); linear in sigma."""
    p = params(cam2_show=True, sigma=0.05, focal_source="rectangle")
    pair = solve_pair(p, solve(p))
    assert pair.mc_failed == 0 and len(pair.mc_scale_ratio) == 200
    st = pair.stated
    assert st is not None
    sd_lam = float(np.std(pair.mc_scale_ratio, ddof=1))
    assert sd_lam == pytest.approx(math.sqrt(float(st["scale_ratio"])), rel=0.25)
    opk = np.degrees(opk_from_matrix(pair.mc_rotation))
    sd_opk = np.std(opk, axis=0, ddof=1)
    np.testing.assert_allclose(sd_opk, np.sqrt(np.diag(st["omega_phi_kappa_deg"])), rtol=0.25)
    var_b = np.var(pair.mc_base_direction, axis=0, ddof=1)
    np.testing.assert_allclose(var_b.sum(), np.trace(st["base_direction"]), rtol=0.5)
    p5 = params(cam2_show=True, sigma=0.5, focal_source="rectangle")
    wider = solve_pair(p5, solve(p5))
    assert wider.stated is not None
    np.testing.assert_allclose(wider.stated["scale_ratio"], 100 * st["scale_ratio"], rtol=1e-9)


def test_second_camera_behind_the_plane_is_one_sentence() -> None:
    with pytest.raises(DegenerateConfigurationError, match="second camera is too close"):
        SHEET.draw({"cam2_show": True, "cam2_distance": 1.0, "cam2_tilt": 80.0})
    SHEET.draw({"cam2_show": False, "cam2_distance": 1.0, "cam2_tilt": 80.0})  # off: not used


def test_every_pair_drawing_is_finite_text() -> None:
    for extra in ({"sigma": 0.0}, {"cam2_tilt": 0.0}, {"cam_tilt": 0.0}, {"sigma": 20.0}):
        d = SHEET.draw({"cam2_show": True, "adjust_show": True, **extra})
        for panel in d.panels:
            for it in panel.items:
                if isinstance(it, Table):
                    assert not any("nan" in c.lower() for row in it.rows for c in row)


# --- eq. (20) imposed: the rectangle adjustment ----------------------------------------
def test_adjustment_equals_impose_rectangle_and_is_drawn_magnified() -> None:
    p = params(adjust_show=True, sigma=0.8, seed=4, adjust_magnify=500.0)
    sol = solve(p)
    adjusted, v = impose_rectangle(sol.observed, 1200.0)  # the camera's c, as eq. (20)
    d = SHEET.draw(p)
    table = rows(d, "adjustment")
    for i in range(4):
        assert table[f"P{i + 1}"][:2] == tuple(f"{x:+.4f}" for x in v[i]), table
    h = image_vectors(adjusted, 1200.0)
    after = math.degrees(float(angle_at_p1(model_points(distance_ratios_volumetric(h), h))))
    assert after == pytest.approx(90.0, abs=1e-9)
    assert table["angle at P1 (eq. 18)"][2] == "90.0000°"
    vectors = item(d.panel("image"), "corrections x 500").points
    tips = sol.observed + 500.0 * v
    np.testing.assert_allclose(vectors[0::3], sol.observed, atol=1e-9)
    np.testing.assert_allclose(vectors[1::3], tips, atol=1e-9)
    assert np.isnan(vectors[2::3]).all()
    quad = item(d.panel("image"), "adjusted rectangle (corrections magnified)")
    assert isinstance(quad, Polyline)
    np.testing.assert_allclose(quad.points[:4], tips, atol=1e-9)
    # the magnification scales the drawing only
    d2 = SHEET.draw({**p, "adjust_magnify": 1000.0})
    assert rows(d2, "adjustment") == table
    longer = item(d2.panel("image"), "corrections x 1000").points
    np.testing.assert_allclose(longer[1::3] - longer[0::3], 2 * (tips - sol.observed), atol=1e-9)


def test_adjustment_of_a_true_rectangle_without_noise_is_zero_and_of_a_rhombus_large() -> None:
    table = rows(SHEET.draw({"adjust_show": True, "sigma": 0.0}), "adjustment")
    assert all(abs(float(table[f"P{i}"][2])) < 1e-4 for i in range(1, 5))
    p = params(adjust_show=True, pg_angle=75.0, sigma=0.0)
    v = impose_rectangle(solve(p).observed, 1200.0)[1]
    table = rows(SHEET.draw(p), "adjustment")
    assert table["angle at P1 (eq. 18)"][0] == "75.0000°"
    assert np.abs(v).max() > 5.0  # px: imposing 90 degrees on 75 moves the corners
    assert table["P1"][:2] == tuple(f"{x:+.4f}" for x in v[0])
