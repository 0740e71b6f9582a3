"""Sheet "parallelogram", issue 16 item 3: the focal length from any known shape parameter
(a known angle other than 90 degrees, a known ratio of the diagonals), against the library
on the same noisy corners and against the truth without noise."""

from __future__ import annotations

import numpy as np
import pytest

from photogeom.lab.drawing import Table
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.parallelogram import solve
from photogeom.parallelogram import orient_parallelogram

SHEET = get_sheet("parallelogram")


def rows_of(drawing) -> dict[str, tuple[str, ...]]:
    table = drawing.panel("readout").items[0]
    assert isinstance(table, Table)
    return {r[0]: r[1:] for r in table.rows}


def known_shape(source: str, corners: np.ndarray, angle: float) -> dict:
    """The library's shape field for the source, from the true corners (by hand)."""
    if source == "angle":
        return {"angle_deg": angle}
    d13 = np.linalg.norm(corners[2] - corners[0])
    d24 = np.linalg.norm(corners[3] - corners[1])
    return {"segment_ratio": {"numerator": "P1P3", "denominator": "P2P4", "value": d13 / d24}}


@pytest.mark.parametrize("source", ["angle", "diagonal"])
@pytest.mark.parametrize("angle", [65.0, 110.0])
def test_focal_length_from_a_known_shape_parameter(source: str, angle: float) -> None:
    truth = SHEET.resolve({"focal_source": source, "pg_angle": angle, "sigma": 0.0})
    sol = solve(truth)
    assert sol.source == source
    assert float(sol.result.focal_length) == pytest.approx(1200.0, rel=1e-9)
    assert float(sol.result.angle_deg) == pytest.approx(angle, abs=1e-7)
    noisy = SHEET.resolve({"focal_source": source, "pg_angle": angle, "sigma": 0.7, "seed": 9})
    sol = solve(noisy)
    ref = orient_parallelogram(
        sol.observed,
        frame="photo",
        shape=known_shape(source, sol.scene.corners, angle),
        sigma=0.7,
        refine=False,
    )
    c = float(ref.focal_length)
    assert float(sol.result.focal_length) == pytest.approx(c, rel=1e-12)
    assert abs(c - 1200.0) > 0.01  # the noise moved it
    rows = rows_of(SHEET.draw(noisy))
    eq = {"angle": "known angle (eq. 18)", "diagonal": "known diagonal ratio (eq. 17)"}[source]
    assert rows[f"focal length, {eq}"][0] == f"{c:.2f} px"
    used = rows["known shape parameter used"][0]
    if source == "angle":
        assert used == f"angle at P1 = {angle:g}°"
    else:
        value = known_shape(source, sol.scene.corners, angle)["segment_ratio"]["value"]
        assert used == f"|P1P3| / |P2P4| = {value:.4f}"
    # the Monte Carlo runs the same estimator: its spread beside the stated one
    assert len(sol.mc_focal) == 200 and sol.stated_focal_sd is not None
    assert np.std(sol.mc_focal, ddof=1) == pytest.approx(sol.stated_focal_sd, rel=0.25)
