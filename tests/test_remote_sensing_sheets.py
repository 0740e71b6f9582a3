"""The remote-sensing sheets (part A): push-broom pair, push-broom events, orbit, laser.

Smoke tests of every sheet with defaults and with parameters pushed around, and checks that
what is drawn is the geometry of the core (not only that something is drawn).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from photogeom.core.laser import PolygonMirror, hit_mirror
from photogeom.drawing import Drawing, Points, Polyline, Table
from photogeom.sheets import get_sheet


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
        assert math.isclose(float(rows["position on the facet"].split()[0]),
                            float(ref.position), abs_tol=1e-3)  # fmt: skip


def test_orbit_sheet_far_from_the_tle_epoch_says_why() -> None:
    # SGP4 gives up on 29238 about 70 days after its epoch: the sheet still draws the globe.
    d = get_sheet("orbit").draw(
        {"coastlines": False, "source": "TLE (sgp4)", "satellite": "29238", "time": 100_000.0}
    )
    rows = _table(d)
    assert rows["satellite"] == "29238: not propagated"
    assert "sgp4 cannot propagate" in rows["why"]
