"""Sheet "parallelogram" while a key is held: the frame's structure and axes stay, so the
lab only moves coordinates (assets/lab.js: ``redraw`` keeps to its fast path when the
layout, less the titles' texts and the images' places, and the shape of every trace equal
the last frame's; a moved range redraws every panel).

The camera's azimuth, its roll and the noise seed are walked over their whole domain in
the lab's steps: neighbouring frames must have the same traces, the same layout and the
same ranges, and differ in nothing but the traces' coordinates, the panel titles' texts
and the images. On the sheet of session 6 the azimuth's walk found 56 moved ranges and 8
changes of structure in 72 frames. The other parameters a teacher holds (tilt, distance,
focal length, the angle at P1, the noise) change what the ranges must hold, so there only
the structure must stay.

The ranges come from the least-squares optimum averaged over the azimuths
(:mod:`photogeom.lab.sheets._parallelogram_ranges`): checked here against the sheet's own
closed form and the library's refinement at each azimuth, for its independence of the
roll, and for pictures that the default view fills.
"""

from __future__ import annotations

import itertools
import json
import math
from typing import Any

import numpy as np
import pytest

from frame_keys import MOVING, layout_key, trace_shape, walk
from photogeom.lab.app.server import draw_frame
from photogeom.lab.sheets import _parallelogram_model as model
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets._parallelogram_ranges import (
    AZIMUTHS_DEG,
    optimum_spread,
    rotations_at_azimuths,
)
from photogeom.lab.sheets._parallelogram_scene import camera_rotation

SHEET = get_sheet("parallelogram")


def changes(frames: list[tuple[float, dict[str, Any]]], ranges: bool) -> list[str]:
    """What differs between neighbouring frames in what lab.js compares (with the axis
    ranges when ``ranges``), and every trace attribute besides the coordinates that
    changed."""
    out = []
    for (_, a), (v, b) in itertools.pairwise(frames):
        if [trace_shape(t) for t in a["data"]] != [trace_shape(t) for t in b["data"]]:
            out.append(f"at {v:g}: the traces ({len(a['data'])} -> {len(b['data'])})")
            continue
        ka, kb = layout_key(a["layout"]), layout_key(b["layout"])
        for k in sorted(set(ka) | set(kb)):
            if k.startswith(("xaxis", "yaxis")) and not ranges:
                ka[k] = {n: x for n, x in ka.get(k, {}).items() if n != "range"}
                kb[k] = {n: x for n, x in kb.get(k, {}).items() if n != "range"}
            if ka.get(k) != kb.get(k):
                out.append(f"at {v:g}: layout {k} {ka.get(k)} -> {kb.get(k)}"[:200])
        for i, (s, t) in enumerate(zip(a["data"], b["data"], strict=True)):
            moved = sorted(k for k in t if k not in MOVING and t[k] != s.get(k))
            if moved:
                out.append(f"at {v:g}: trace {i} ({t.get('name')}) {moved}")
    return out


@pytest.mark.parametrize(
    ("name", "steps", "fixed"),
    [
        ("cam_azimuth", 72, {}),  # the default, a rectangle: c lost at 0, 90, 180, -90
        ("cam_azimuth", 72, {"pg_angle": "70"}),  # c from the known ratio
        ("cam_azimuth", 36, {"pg_angle": "120", "cam_tilt": "15", "cam_roll": "40"}),
        ("cam_azimuth", 36, {"focal_source": "given", "sigma": "2"}),
        ("cam_roll", 72, {}),
        ("cam_roll", 36, {"cam_azimuth": "85", "sigma": "3"}),  # the clouds out of the axes
        ("seed", 12, {}),
    ],
)
def test_a_held_key_moves_only_coordinates_over_its_whole_domain(
    name: str, steps: int, fixed: dict[str, str]
) -> None:
    assert changes(walk(SHEET, name, steps, **fixed), ranges=True) == []


@pytest.mark.parametrize(
    ("name", "steps", "fixed"),
    [
        ("cam_tilt", 86, {"cam_tilt": "-1"}),  # 0 to 85: c not determinable at 0
        ("pg_angle", 141, {"pg_angle": "19"}),  # 20 to 160, through the rectangle
        ("cam_distance", 40, {"cam_distance": "3"}),
        ("cam_focal", 40, {"cam_focal": "100"}),
        ("sigma", 50, {"sigma": "0.1"}),
        ("cam_azimuth", 18, {"cam2_show": "1"}),  # the pair's base directions: ladder steps
    ],
)
def test_other_held_keys_keep_the_structure(name: str, steps: int, fixed: dict[str, str]) -> None:
    """The ranges follow these (they change the spread of every view; with the second
    camera shown, its base directions' axes follow the azimuth in the ladder's steps);
    the traces and the layout's shape stay, so a frame whose ranges did not move keeps to
    the fast path."""
    frames = walk(SHEET, name, steps, **fixed)
    assert [c for c in changes(frames, ranges=False) if "range" not in c] == []


def test_the_walk_sees_a_moved_range_and_a_changed_text() -> None:
    """The check is able to fail: sigma from 0.5 to 5 px moves the ranges ten times out,
    and a label's text that changes is a change of more than coordinates."""
    frames = [(s, json.loads(draw_frame(SHEET, {"sigma": repr(s)}))) for s in (0.5, 5.0)]
    assert any("xaxis4" in c for c in changes(frames, ranges=True))
    edited = json.loads(json.dumps(frames[0][1]))
    label = next(t for t in edited["data"] if t.get("mode") == "text")
    label["text"] = [*label["text"][:-1], "V2 at (1, 2)"]
    assert any("['text']" in c for c in changes([frames[0], (0.5, edited)], ranges=True))


# --- the optimum behind the ranges -------------------------------------------------------
def test_the_optimum_over_the_azimuths_is_the_closed_form_at_each_azimuth() -> None:
    """resection_covariances for all 72 azimuths at once equals the sheet's closed form
    per scene (itself tested against the library's refinement), and the mean spread is
    the mean over them."""
    base = SHEET.resolve({"cam_tilt": 35.0, "pg_angle": 80.0, "cam_distance": 14.0})
    centre, focal = [], []
    for a in AZIMUTHS_DEG:
        scene = model.scene_from_params({**base, "cam_azimuth": a, "cam_roll": 0.0})
        quick = model._refined_from_truth(scene, "ratio")
        assert quick is not None and quick[0] is not None and quick[1] is not None
        centre.append(math.sqrt(np.linalg.eigvalsh(quick[0])[-1]))
        focal.append(quick[1])
    spread = optimum_spread(base)
    assert spread is not None
    assert spread.centre_sd == pytest.approx(float(np.mean(centre)), rel=1e-12)
    assert spread.focal_sd == pytest.approx(float(np.mean(focal)), rel=1e-12)


def test_the_rotations_at_the_azimuths_are_the_cameras() -> None:
    for tilt in (0.0, 0.3, 1.2):
        R = rotations_at_azimuths(tilt, np.radians(AZIMUTHS_DEG))
        for k, a in enumerate(AZIMUTHS_DEG):
            np.testing.assert_allclose(
                R[k], camera_rotation(tilt, math.radians(a), 0.0), rtol=0, atol=2e-16
            )


def test_the_optimum_does_not_turn_with_the_roll() -> None:
    """Isotropic noise: rolling the camera about its axis rolls the photo, not the
    precision, so the ranges computed at roll 0 hold at any roll."""
    base = SHEET.resolve()
    for roll in (25.0, -140.0):
        for a in (10.0, 55.0):
            cams = [
                model.scene_from_params({**base, "cam_azimuth": a, "cam_roll": r}).camera
                for r in (0.0, roll)
            ]
            covs = [
                model.resection_covariances(
                    model.scene_from_params(base).corners,
                    c.rotation_matrix[None],
                    c.projection_centre[None],
                    1200.0,
                )[0]
                for c in cams
            ]
            np.testing.assert_allclose(covs[1][:3, :3], covs[0][:3, :3], rtol=1e-9, atol=1e-14)
            assert covs[1][6, 6] == pytest.approx(covs[0][6, 6], rel=1e-9)


def test_looking_straight_down_has_no_optimum_and_still_draws() -> None:
    """At tilt 0 the resection cannot separate c from the distance at any azimuth: no
    spread, and the panels fall back to fixed ranges (c/2 for the histogram)."""
    assert optimum_spread(SHEET.resolve({"cam_tilt": 0.0})) is None
    d = SHEET.draw(SHEET.resolve({"cam_tilt": 0.0}))
    assert d.panel("focal_histogram").x_range == (-600.0, 600.0)


@pytest.mark.parametrize(
    "fixed",
    [
        {},
        {"pg_angle": 70.0, "cam_azimuth": 90.0},  # c from the ratio, a good view of it
        {"cam_tilt": 65.0, "sigma": 2.0},
        {"cam_tilt": 20.0},
        {"pg_width": 10.0},
    ],
)
def test_good_views_fill_their_axes(fixed: dict[str, float]) -> None:
    """Ranges steady over the azimuths must not waste the panels: in a good view (away
    from the azimuths where the estimator loses c) the stated 3-sd of X0 (largest axis)
    and the stated 4-sd of c fill half the axes or more, and fit them (the optimum's
    mean spread ROOM times over, on a ladder of steps at most a third apart). In the
    default view they fill 78 % and 74 %."""
    params = SHEET.resolve(fixed)
    d, sol = SHEET.draw(params), model.solve(params)
    assert sol.stated_centre_cov is not None and sol.stated_focal_sd is not None
    cloud = d.panel("centre_cloud").x_range
    sd_x0 = 100 * math.sqrt(np.linalg.eigvalsh(sol.stated_centre_cov)[-1])
    assert 0.5 <= 3 * sd_x0 / cloud[1] <= 1.0
    hist = d.panel("focal_histogram").x_range
    assert 0.5 <= 4 * sol.stated_focal_sd / hist[1] <= 1.0
