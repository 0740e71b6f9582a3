"""Sheet polish for the lab: the orbit's time label stays off the tracks, the restitution
overview is framed on the cameras and the object, Parameter.record is the one record of a
parameter used by the CLI and the app."""

from __future__ import annotations

import numpy as np
import pytest

from photogeom.lab.drawing import Label, Polyline
from photogeom.lab.sheets import get_sheet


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
