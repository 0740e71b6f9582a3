"""The sheets grid_transform, resampling and geocentric: what they draw is the geometry."""

import numpy as np
import pytest

from photogeom.core.transform2d import warp
from photogeom.sheets import get_sheet
from photogeom.sheets.grid_transform import transform_from_params
from photogeom.sheets.resampling import crop_transform, image


# -- grid_transform ---------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["bilinear", "affine", "conformal", "projective"])
def test_grid_transform_draws_the_transformed_centres(kind):
    sheet = get_sheet("grid_transform")
    params = sheet.resolve({"transform": kind, "a8": 0.004, "a9": -0.003})
    d = sheet.draw(params)
    grid = d.panel("grid")
    centres = next(i for i in grid.items if i.name == "input pixel centres").points
    n = int(params["grid"])
    c, r = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    a = [float(params[f"a{i}"]) for i in range(10)]
    if kind == "conformal":  # the seed's coupling: a6 = a1, a5 = -a2
        a[5], a[6] = -a[2], a[1]
    if kind != "bilinear":
        a[3] = a[7] = 0.0
    if kind != "projective":
        a[8] = a[9] = 0.0
    w = 1 + a[8] * c + a[9] * r
    x = (a[0] + a[1] * c + a[2] * r + a[3] * c * r) / w  # seed eq. (5) / denominator
    y = (a[4] + a[5] * c + a[6] * r + a[7] * c * r) / w
    assert np.allclose(centres, np.stack([x.ravel(), y.ravel()], -1), atol=1e-12)
    # the output grid covers every transformed centre
    assert grid.x_range[0] < x.min() and grid.x_range[1] > x.max()
    assert grid.y_range[1] < y.min() and grid.y_range[0] > y.max()  # reversed: y down
    table = d.panel("readout").items[0]
    assert table.rows[-2][0] == "fit" and "RMS" in table.rows[-2][2]


def test_grid_transform_estimation_recovers_parameters_without_noise():
    sheet = get_sheet("grid_transform")
    d = sheet.draw({"sigma": 0.0, "points": 12})
    table = d.panel("readout").items[0]
    for row in table.rows[:8]:
        assert float(row[1].split()[0]) == pytest.approx(float(row[2]), abs=1e-4)
    assert "RMS 0.000" in table.rows[10][2]


def test_grid_transform_misfit_and_too_few_points():
    sheet = get_sheet("grid_transform")
    # bilinear truth, affine fit, no noise: the c r terms remain as residuals
    d = sheet.draw({"fit": "affine", "sigma": 0.0})
    rms = float(d.panel("readout").items[0].rows[10][2].split()[1])
    assert rms > 0.05  # px
    # two points cannot determine a bilinear fit: the sheet says so instead of failing
    d = sheet.draw({"points": 2})
    assert "at least 4" in d.panel("readout").items[0].rows[10][2]
    t = transform_from_params(sheet.defaults(), "conformal")
    assert t.coefficients[6] == t.coefficients[1]


# -- resampling -------------------------------------------------------------------------------
def test_resampling_crops_are_the_three_interpolations():
    sheet = get_sheet("resampling")
    params = sheet.defaults()
    d = sheet.draw(params)
    assert [p.key for p in d.panels] == ["overview", "nearest", "bilinear", "bicubic", "readout"]
    n = int(params["crop"])
    t = crop_transform(params)
    for method in ("nearest", "bilinear", "bicubic"):
        raster = d.panel(method).items[0]
        ref = warp(image(), t, (n, n), method=method, cval=255.0, cubic_a=-0.5)
        # uint8 display; OpenCV's 1/32-px positions on the fast path: within 3 grey levels
        # for 99 % of the pixels
        diff = np.abs(raster.image.astype(float) - np.clip(np.rint(ref), 0, 255))
        assert raster.image.shape == (n, n)
        assert np.quantile(diff, 0.99) <= 3.0
    near = d.panel("nearest").items[0].image.astype(float)
    bil = d.panel("bilinear").items[0].image.astype(float)
    assert np.sqrt(np.mean((near - bil) ** 2)) > 2.0  # the difference is visible


def test_crop_transform_maps_the_crop_centre_to_the_middle():
    sheet = get_sheet("resampling")
    params = sheet.resolve({"angle": 33.0, "shear": 0.2, "zoom": 5.0})
    t = crop_transform(params)
    half = (int(params["crop"]) - 1) / 2
    assert np.allclose(t([params["crop_c"], params["crop_r"]]), [half, half])
