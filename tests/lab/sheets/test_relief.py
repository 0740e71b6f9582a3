"""Sheet "cameras", issue 16: relief and tilt displacement vectors in the photos against
the collinearity equations worked by hand here (not through FrameCamera.project)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from photogeom.lab.drawing import Points, Polyline
from photogeom.lab.scenes import get_scene
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets._relief import ground_points

SHEET = get_sheet("cameras")
TILTED = {"cam2_omega": -3.0, "cam2_phi": 5.0, "cam2_kappa": 10.0, "cam2_xh": 2.0, "cam2_yh": -1.0}


def rotation(omega: float, phi: float, kappa: float) -> np.ndarray:
    """R = R_omega R_phi R_kappa (degrees), written out (docs/conventions.md)."""
    o, p, k = np.radians([omega, phi, kappa])
    Ro = np.array([[1, 0, 0], [0, math.cos(o), -math.sin(o)], [0, math.sin(o), math.cos(o)]])
    Rp = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rk = np.array([[math.cos(k), -math.sin(k), 0], [math.sin(k), math.cos(k), 0], [0, 0, 1]])
    return Ro @ Rp @ Rk


def collinearity(R, X0, c, pp, X) -> np.ndarray:
    """x = x_h - c (r1 . (X - X0)) / (r3 . (X - X0)), y likewise with r2 (mm)."""
    d = X - np.asarray(X0)
    r1, r2, r3 = R[:, 0], R[:, 1], R[:, 2]
    den = d @ r3
    return np.column_stack([pp[0] - c * (d @ r1) / den, pp[1] - c * (d @ r2) / den])


def vectors(drawing, panel: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    (line,) = [it for it in drawing.panel(panel).items if getattr(it, "name", "") == name]
    assert isinstance(line, Polyline)
    pts = np.asarray(line.points)
    assert np.isnan(pts[2::3]).all()
    return pts[0::3], pts[1::3]


def test_off_by_default() -> None:
    d = SHEET.draw()
    names = [getattr(it, "name", "") for key in ("image_1", "image_2") for it in d.panel(key).items]
    assert not any("displacement" in n for n in names)
    assert not any("displacement" in row[0] for row in d.panel("readout").items[0].rows)


@pytest.mark.parametrize("scene", ["dtm", "buildings"])
def test_vectors_against_collinearity_by_hand(scene: str) -> None:
    values = {"scene": scene, "relief_show": True, "tilt_show": True, **TILTED}
    d = SHEET.draw(values)
    p = SHEET.resolve(values)
    plane = float(get_scene(scene).centre[2]) + float(p["plane_height"])
    X = np.asarray(ground_points(scene))
    foot = X.copy()
    foot[:, 2] = plane
    rows = dict(d.panel("readout").items[0].rows)
    for i in (1, 2):
        angles = [float(p[f"cam{i}_{a}"]) for a in ("omega", "phi", "kappa")]
        X0 = [float(p[f"cam{i}_{a}"]) for a in ("x0", "y0", "z0")]
        c, pp = float(p[f"cam{i}_c"]), (float(p[f"cam{i}_xh"]), float(p[f"cam{i}_yh"]))
        image = collinearity(rotation(*angles), X0, c, pp, X)
        # relief: the image of the vertical projection on the reference plane -> the point
        start, end = vectors(d, f"image_{i}", "relief displacement")
        np.testing.assert_allclose(
            start, collinearity(rotation(*angles), X0, c, pp, foot), atol=1e-9
        )
        np.testing.assert_allclose(end, image, atol=1e-9)
        # tilt: the vertical photo of the same centre, c, principal point and kappa -> this one
        start, end = vectors(d, f"image_{i}", "tilt displacement")
        vertical = collinearity(rotation(0.0, 0.0, angles[2]), X0, c, pp, X)
        np.testing.assert_allclose(start, vertical, atol=1e-9)
        np.testing.assert_allclose(end, image, atol=1e-9)
        for what, s in (
            ("relief", collinearity(rotation(*angles), X0, c, pp, foot)),
            ("tilt", vertical),
        ):
            largest = np.linalg.norm(image - s, axis=1).max()
            assert rows[f"camera {i}: largest {what} displacement"] == f"{largest:.2f} mm"
    assert rows["camera 1: largest tilt displacement"] == "0.00 mm"  # camera 1 is vertical
    assert float(rows["camera 2: largest tilt displacement"].split()[0]) > 5.0


def test_relief_in_a_vertical_photo_is_radial_of_length_r_h_over_H() -> None:
    """Vertical camera 1 (principal point at the nadir): d = r h / H, along the radius."""
    d = SHEET.draw({"relief_show": True})
    p = SHEET.resolve({})
    plane = float(get_scene("dtm").centre[2]) + float(p["plane_height"])
    X = np.asarray(ground_points("dtm"))
    start, end = vectors(d, "image_1", "relief displacement")
    H = float(p["cam1_z0"]) - plane
    r = np.linalg.norm(end, axis=1)
    np.testing.assert_allclose(np.linalg.norm(end - start, axis=1), r * (X[:, 2] - plane) / H)
    cross = start[:, 0] * end[:, 1] - start[:, 1] * end[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)  # collinear with the nadir


def test_factor_scales_the_drawing_not_the_readout() -> None:
    base = {"relief_show": True, "tilt_show": True, **TILTED}
    d1, d5 = SHEET.draw(base), SHEET.draw({**base, "displacement_factor": 5.0})
    assert d1.panel("readout").items[0].rows == d5.panel("readout").items[0].rows
    s1, e1 = vectors(d1, "image_2", "tilt displacement")
    s5, e5 = vectors(d5, "image_2", "tilt displacement x 5")
    np.testing.assert_allclose(s5, s1)
    np.testing.assert_allclose(e5 - s5, 5.0 * (e1 - s1))
    tips = [it for it in d5.panel("image_2").items if isinstance(it, Points) and "tips" in it.name]
    assert len(tips) == 2  # magnified: the two kinds no longer end at the same points
    assert (
        len(
            [it for it in d1.panel("image_2").items if isinstance(it, Points) and "tips" in it.name]
        )
        == 1
    )
