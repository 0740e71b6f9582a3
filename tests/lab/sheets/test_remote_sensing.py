"""The remote-sensing sheets (part A): push-broom pair, push-broom events, orbit, laser.

Smoke tests of every sheet with defaults and with parameters pushed around, and checks that
what is drawn is the geometry of the core (not only that something is drawn).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import Drawing, Label, Points, Polyline, Table
from photogeom.lab.sheets import get_sheet
from photogeom.remote_sensing import PolygonMirror, hit_mirror


def _item(drawing: Drawing, panel: str, name: str) -> Polyline | Points:
    for item in drawing.panel(panel).items:
        if getattr(item, "name", None) == name:
            assert isinstance(item, Polyline | Points)
            return item
    raise AssertionError(f"no item {name!r} in panel {panel!r}")


def _table(drawing: Drawing) -> dict[str, str]:
    table = drawing.panel("readout").items[0]
    assert isinstance(table, Table)
    return dict(table.rows)


@pytest.mark.parametrize("name", ["pushbroom", "pushbroom_events", "orbit", "laser"])
def test_defaults_draw(name: str) -> None:
    sheet = get_sheet(name)
    drawing = sheet.draw({"coastlines": False} if name == "orbit" else None)
    assert drawing.caption and drawing.panels
    for p in sheet.parameters:
        assert p.label
        if p.numeric:
            assert p.minimum <= float(p.default) <= p.maximum, p.name
            assert p.increment > 0


def test_pushbroom_restitution_without_errors_is_exact() -> None:
    sheet = get_sheet("pushbroom")
    rows = _table(sheet.draw({"scene": "dtm"}))
    assert rows["RMS parallax (common perpendicular)"] == "0.000 m"
    assert rows["RMS error X / Y / Z"] == "0.00 / 0.00 / 0.00 m"
    # A common height error of both sensors shifts the model, without parallax.
    rows = _table(sheet.draw({"scene": "dtm", "f_dz": 10.0, "b_dz": 10.0}))
    assert rows["RMS parallax (common perpendicular)"] == "0.000 m"
    assert rows["RMS error X / Y / Z"] == "0.00 / 0.00 / 10.00 m"
    # A roll error of one sensor leaves y-parallax.
    rows = _table(sheet.draw({"scene": "dtm", "b_domega": 0.05}))
    assert float(rows["RMS y-parallax"].split()[0]) > 0.5


def test_pushbroom_images_show_the_object_inside_the_strip() -> None:
    d = get_sheet("pushbroom").draw({"scene": "landscape"})
    for key in ("image_forward", "image_backward"):
        terrain = _item(d, key, "terrain").points
        pix = terrain[~np.isnan(terrain[:, 0]), 0]
        assert pix.min() >= 0 and pix.max() <= 3999  # 1 km scene, 1.33 km swath


def test_pushbroom_events_iterations_are_reported() -> None:
    sheet = get_sheet("pushbroom_events")
    rows = _table(sheet.draw({"omega1": 0.3, "phi2": 0.01, "y2": 1.0, "kappa1": -0.2}))
    used = int(rows["iterations used (max / mean)"].split("/")[0])
    assert 2 <= used <= 8
    assert rows["points not converged"].startswith("0 of")
    # Steep attitude: rays that miss the ground are dropped, not failing the sheet.
    sheet.draw({"omega0": 45.0, "omega1": 5.0, "omega2": 0.5})


def test_orbit_sheet_map_track_reaches_the_inclination() -> None:
    sheet = get_sheet("orbit")
    d = sheet.draw({"coastlines": False, "inclination": 55.0, "trail": 200.0})
    track = _item(d, "map", "ground track (past)").points
    lat = track[~np.isnan(track[:, 1]), 1]
    assert lat.max() == pytest.approx(55.0, abs=0.2)  # deg; sampled track
    assert lat.min() == pytest.approx(-55.0, abs=0.2)
    rows = _table(d)
    # 700 km: Kepler period 98.6 min (a = 7071 km).
    assert rows["period"] == "98.62 min"


def test_orbit_sheet_with_a_tle() -> None:
    d = get_sheet("orbit").draw({"coastlines": False, "source": "TLE (sgp4)", "time": 30.0})
    rows = _table(d)
    assert rows["inclination"] == "98.43 deg"  # TLE 28057
    assert "28057" in rows["satellite"]


@pytest.mark.parametrize("facets", [3, 5, 8, 13, 20])
def test_laser_sheet_reflection_on_the_drawn_active_facet(facets: int) -> None:
    sheet = get_sheet("laser")
    for step in (0.0, 7.0, 33.0):
        d = sheet.draw({"facets": facets, "step": step})
        p = sheet.resolve({"facets": facets, "step": step})
        mirror = PolygonMirror(facets, float(p["radius"]))
        theta = step * mirror.facet_angle / float(p["steps_per_facet"])
        rows = _table(d)
        if rows["active facet"].startswith("none"):
            continue
        facet = _item(d, "side", "active facet").points
        beam = _item(d, "side", "incoming beam").points
        hit = beam[1]
        # The hit point lies on the drawn facet segment.
        a, b = facet
        t = float(np.dot(hit - a, b - a) / np.dot(b - a, b - a))
        assert -1e-9 <= t <= 1 + 1e-9
        assert abs(np.cross(np.append(b - a, 0), np.append(hit - a, 0))[2]) < 1e-9
        ref = hit_mirror(mirror, theta, beam[0], beam[1] - beam[0])
        assert rows["active facet"] == f"{int(ref.facet) + 1} of {facets}"
        assert math.isclose(
            float(rows["position on the facet"].split()[0]), float(ref.position), abs_tol=1e-3
        )


def test_orbit_sheet_far_from_the_tle_epoch_says_why() -> None:
    # SGP4 gives up on 29238 about 70 days after its epoch: the sheet still draws the globe.
    d = get_sheet("orbit").draw(
        {"coastlines": False, "source": "TLE (sgp4)", "satellite": "29238", "time": 100_000.0}
    )
    rows = _table(d)
    assert rows["satellite"] == "29238: not propagated"
    assert "sgp4 cannot propagate" in rows["why"]


# --- push-broom pair: interior orientation errors --------------------------------------


def _rms_xyz(rows: dict[str, str]) -> tuple[float, float, float]:
    x, y, z = rows["RMS error X / Y / Z"].removesuffix(" m").split(" / ")
    return float(x), float(y), float(z)


def _metres(text: str) -> float:
    return float(text.removesuffix(" m"))


def _dtm_points() -> np.ndarray:
    from photogeom.lab.scenes import get_scene, polyline3d

    pts = polyline3d([layer.lines for layer in get_scene("dtm").layers])
    return pts[~np.isnan(pts[:, 0])]


# Defaults of the sheet: H = 2000 m, c = 60 mm / 10 um = 6000 px, looks +-20 deg.
PB_H, PB_C, PB_TAU = 2000.0, 6000.0, math.radians(20.0)


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2)))


def test_pushbroom_interior_error_parameters_reach_the_sensors() -> None:
    from photogeom.lab.sheets.pushbroom import restitution_scanners

    sheet = get_sheet("pushbroom")
    names = {p.name: p for p in sheet.parameters}
    for prefix in ("f", "b"):
        for key, unit in (("dc", "mm"), ("dxh", "px"), ("dyh", "px")):
            p = names[f"{prefix}_{key}"]
            assert p.unit == unit and p.default == 0.0 and p.increment > 0
    params = sheet.resolve({"f_dc": 0.06, "f_dxh": 3.0, "b_dyh": -2.0, "pixel_size": 12.0})
    fwd, bwd = restitution_scanners(params)
    assert fwd.sensor.principal_distance == pytest.approx(5000.0 + 5.0)  # px: 0.06 mm / 12 um
    assert fwd.sensor.principal_point == (3.0, 0.0)
    assert bwd.sensor.principal_distance == pytest.approx(5000.0)
    assert bwd.sensor.principal_point == (0.0, -2.0)
    # One increment moves the model visibly: about a ground pixel (0.33 m) at the edges.
    gsd, half_swath = PB_H / PB_C, 2000.0 * PB_H / PB_C
    assert 0.1 * gsd < half_swath * names["f_dc"].increment / 60.0 < 3 * gsd
    assert 0.1 * gsd < PB_H * names["f_dyh"].increment / PB_C < 3 * gsd
    with pytest.raises(DegenerateConfigurationError, match="forward restitution sensor"):
        restitution_scanners(
            sheet.resolve(
                {"focal_length": 10.0, "pixel_size": 50.0, "tilt_forward": 45.0, "f_dxh": -200.0}
            )
        )


def test_pushbroom_common_focal_error_scales_across_track_without_parallax() -> None:
    # Sensor line on x = 0: c does not enter the along-track look, so X and Z stay and the
    # distance from the flight line (Y = 0) scales by c / (c + dc).
    dc_mm = 0.5
    rows = _table(get_sheet("pushbroom").draw({"scene": "dtm", "f_dc": dc_mm, "b_dc": dc_mm}))
    assert _metres(rows["RMS parallax (common perpendicular)"]) == 0.0
    x, y, z = _rms_xyz(rows)
    dc = dc_mm * 100.0  # px
    assert x == 0.0 and z == 0.0
    assert y == pytest.approx(_rms(_dtm_points()[:, 1] * dc / (PB_C + dc)), abs=0.006)  # m


def test_pushbroom_focal_error_of_one_sensor_leaves_y_parallax() -> None:
    rows = _table(get_sheet("pushbroom").draw({"scene": "dtm", "f_dc": 0.5}))
    pred = _rms(_dtm_points()[:, 1] * 50.0 / PB_C)  # ~ Y dc / c, first order
    assert _metres(rows["RMS y-parallax"]) == pytest.approx(pred, rel=0.06)  # |Y|/H <= 0.25
    assert _rms_xyz(rows)[2] < 0.05  # m: heights stay to first order


def test_pushbroom_principal_point_along_the_line_shears_the_model() -> None:
    # dy_h on both: every ray turns across the flight; at height Z the model moves by
    # -(H - Z) dy_h / (c cos tau) in Y (a shear: vertical lines tilt), without parallax.
    sheet = get_sheet("pushbroom")
    rows = _table(sheet.draw({"scene": "dtm", "f_dyh": 2.0, "b_dyh": 2.0}))
    assert _metres(rows["RMS parallax (common perpendicular)"]) == 0.0
    x, y, z = _rms_xyz(rows)
    pred = _rms((PB_H - _dtm_points()[:, 2]) * 2.0 / (PB_C * math.cos(PB_TAU)))
    assert x == 0.0 and z == 0.0
    assert y == pytest.approx(pred, abs=0.006)  # m
    # One sensor: y-parallax like a roll of dy_h / c.
    rows = _table(sheet.draw({"scene": "dtm", "f_dyh": 2.0}))
    assert _metres(rows["RMS y-parallax"]) == pytest.approx(pred, rel=0.05)


def test_pushbroom_principal_point_across_the_line_changes_heights() -> None:
    # dx_h turns one look by -atan(dx_h / c): the base/height ratio changes and heights
    # scale: H - Z' = (H - Z) 2 tan tau / (tan(tau - a) + tan tau), exact on the flight
    # line's plane, to ~1 % over the 1 km DTM.
    sheet = get_sheet("pushbroom")
    pts = _dtm_points()
    a = math.atan(5.0 / PB_C)
    depth = (PB_H - pts[:, 2]) * 2 * math.tan(PB_TAU) / (math.tan(PB_TAU - a) + math.tan(PB_TAU))
    pred = _rms(PB_H - depth - pts[:, 2])  # ~2.5 m
    for params in ({"f_dxh": 5.0}, {"b_dxh": -5.0}):
        z = _rms_xyz(_table(sheet.draw({"scene": "dtm", **params})))[2]
        assert z == pytest.approx(pred, rel=0.02)
    # Both sensors alike: a shift along the flight, heights only to second order.
    x, _, z = _rms_xyz(_table(sheet.draw({"scene": "dtm", "f_dxh": 5.0, "b_dxh": 5.0})))
    assert z < 0.05
    pred_x = _rms((PB_H - pts[:, 2]) * a / math.cos(PB_TAU) ** 2)
    assert x == pytest.approx(pred_x, abs=0.01)  # m


@pytest.mark.parametrize("minutes", [0.0, 13.0, 37.0, 71.0])
def test_orbit_time_label_is_off_the_tracks(minutes):
    sheet = get_sheet("orbit")
    panel = sheet.draw(sheet.resolve({"time": minutes})).panel("map")
    (label,) = [it for it in panel.items if isinstance(it, Label)]
    tracks = np.concatenate(
        [it.points for it in panel.items if isinstance(it, Polyline) and "track" in it.name]
    )
    tracks = tracks[~np.isnan(tracks[:, 0])]
    # the label's anchor point, deg of the map: clear of every track vertex by 5 deg
    gap = np.min(np.hypot(*(tracks - np.array(label.position)).T))
    assert gap > 5.0, gap
    x, y = label.position
    assert -180.0 <= x <= 180.0 and -90.0 <= y <= 90.0


# --- push-broom version 2: restitution of the polynomial scanner (issue 16) -------------
def _v2_expected(values: dict) -> dict[str, str]:
    """The read-out of the version-2 restitution computed with the core alone: the ground
    grid imaged by both looks (iteration), the error scanners built by hand from the core's
    trajectory and sensor classes, the strict intersection of the core."""
    from photogeom.lab.sheets.pushbroom_events import _events, _ground_grid, scanner
    from photogeom.remote_sensing import (
        LineSensor,
        PolynomialTrajectory,
        PushbroomScanner,
        restitute_pair,
    )

    sheet = get_sheet("pushbroom_events")
    p = sheet.resolve(values)
    sc = scanner(p)
    times = float(p["t_first"]) + float(p["interval"]) * np.arange(int(p["events"]))
    _, G, _ = _events(sc, times, float(p["ground"]))
    g = G.reshape(-1, 3)
    grid = _ground_grid(g[~np.isnan(g[:, 0])], float(p["grid"]), float(p["ground"]))
    pts = grid[~np.isnan(grid[:, 0])]
    s = sc.sensor
    look2 = PushbroomScanner(
        LineSensor(s.principal_distance, s.pixels, math.radians(p["tilt_2"]), s.line_period),
        sc.trajectory,
    )
    scanners = []
    for prefix, look in (("r1", sc), ("r2", look2)):
        pos, att = look.trajectory.position.copy(), look.trajectory.attitude.copy()
        pos[:, 0] += [p[f"{prefix}_d{a}"] for a in ("x", "y", "z")]
        att[:, 0] += np.radians([p[f"{prefix}_d{a}"] for a in ("omega", "phi", "kappa")])
        dc = p[f"{prefix}_dc"] * 1e3 / p["pixel_size"]  # mm -> px
        sensor = LineSensor(
            look.sensor.principal_distance + dc,
            look.sensor.pixels,
            look.sensor.tilt,
            look.sensor.line_period,
            (p[f"{prefix}_dxh"], p[f"{prefix}_dyh"]),
        )
        scanners.append(PushbroomScanner(sensor, PolynomialTrajectory(pos, att)))
    im1 = sc.ground_to_image(pts, tolerance=1e-6, max_iterations=30)
    im2 = look2.ground_to_image(pts, tolerance=1e-6, max_iterations=30)
    ok = im1.converged & im2.converged & im1.in_front & im2.in_front
    res = restitute_pair(
        scanners[0], (im1.line[ok], im1.pixel[ok]), scanners[1], (im2.line[ok], im2.pixel[ok])
    )
    d = res.points - pts[ok]
    return {
        "RMS parallax (common perpendicular)": f"{_rms(res.distance):.3f} m",
        "RMS y-parallax": f"{_rms(res.y_parallax):.3f} m",
        "RMS error X / Y / Z": " / ".join(f"{_rms(d[:, k]):.2f}" for k in range(3)) + " m",
        "points restituted": f"{int(res.ok.sum())} of {len(pts)}",
    }


def test_pushbroom_events_restitution_is_off_by_default() -> None:
    sheet = get_sheet("pushbroom_events")
    assert [p.key for p in sheet.draw().panels] == ["overview", "image", "readout"]
    d = sheet.draw({"restitution": True})
    assert [p.key for p in d.panels] == ["overview", "image", "restitution", "readout"]


@pytest.mark.parametrize(
    "errors",
    [
        {},
        {"r2_domega": 0.05, "r1_dx": 5.0, "r2_dc": 0.1, "r1_dyh": 2.0, "tilt_2": -25.0},
        {"r1_dphi": -0.03, "r2_dkappa": 0.2, "r1_dxh": -3.0, "phi2": 0.002, "omega1": 0.1},
    ],
)
def test_pushbroom_events_restitution_equals_the_core(errors: dict) -> None:
    values = {"restitution": True, **errors}
    rows = _table(get_sheet("pushbroom_events").draw(values))
    for name, text in _v2_expected(values).items():
        assert rows[name] == text, (name, rows[name], text)
    if not errors:  # no error: the grid comes back exactly
        assert rows["RMS error X / Y / Z"] == "0.00 / 0.00 / 0.00 m"
        assert _metres(rows["RMS parallax (common perpendicular)"]) == 0.0
    else:
        assert _metres(rows["RMS y-parallax"]) > 0.1


def test_pushbroom_events_common_height_error_shifts_the_model_without_parallax() -> None:
    rows = _table(
        get_sheet("pushbroom_events").draw({"restitution": True, "r1_dz": 10.0, "r2_dz": 10.0})
    )
    assert _metres(rows["RMS parallax (common perpendicular)"]) == 0.0
    assert _rms_xyz(rows) == (0.0, 0.0, 10.0)
    rows = _table(get_sheet("pushbroom_events").draw({"restitution": True, "tilt_2": 0.0}))
    assert rows["base / height ratio of the two looks"] == "0.000"
    assert rows["restitution"] == "none: the two rays of every point are parallel"
