"""The sheets grid_transform, resampling and geocentric: what they draw is the geometry."""

import numpy as np
import pymap3d
import pytest

from photogeom.imaging import warp
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.geocentric import local_frame
from photogeom.lab.sheets.grid_transform import transform_from_params
from photogeom.lab.sheets.resampling import crop_transform, image
from photogeom.lab.sheets.viewing import view_camera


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
    if kind == "conformal":  # Grabmaier's coupling: a6 = a1, a5 = -a2
        a[5], a[6] = -a[2], a[1]
    if kind != "bilinear":
        a[3] = a[7] = 0.0
    if kind != "projective":
        a[8] = a[9] = 0.0
    w = 1 + a[8] * c + a[9] * r
    x = (a[0] + a[1] * c + a[2] * r + a[3] * c * r) / w  # Grabmaier, eq. (5) / denominator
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
        ref = warp(image(), t, (n, n), method=method, cval=255.0, cubic_a=-0.5, backend="numpy")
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


# -- geocentric -------------------------------------------------------------------------------
def _ours_layer(drawing, name):
    return next(i for i in drawing.panel("overview").items if i.name == name).points


@pytest.mark.parametrize("ellipsoid", [False, True])
def test_geocentric_local_frame_against_pymap3d(ellipsoid):

    sheet = get_sheet("geocentric")
    params = sheet.resolve(
        {"latitude": -33.0, "longitude": 151.0, "radius": 3000.0, "ellipsoid": ellipsoid}
    )
    origin, axes, ell = local_frame(params)
    pm = pymap3d.Ellipsoid(ell.semi_major_axis, ell.semi_minor_axis)
    ref = pymap3d.geodetic2ecef(-33.0, 151.0, 0.0, ell=pm)
    assert np.allclose(origin, ref, atol=1e-6)  # 1 µm
    for k, enu in enumerate(np.eye(3) * 1000.0):  # 1 km along east, north, up
        tip = pymap3d.enu2ecef(*enu, -33.0, 151.0, 0.0, ell=pm)
        assert np.allclose(origin + 1000.0 * axes[k], tip, atol=1e-6)


def test_geocentric_drawing_geometry():
    sheet = get_sheet("geocentric")
    params = sheet.defaults()
    d = sheet.draw(params)
    radius = 1000.0 * float(params["radius"])
    cam = view_camera(params, centre=(0, 0, 0), size=2.2 * radius)
    # the geocentric axes end 10 % beyond the radius
    outside = _ours_layer(d, "geocentric axes")
    tips = cam.project(1.1 * radius * np.eye(3))
    assert np.allclose(outside[[1, 4, 7]], tips, atol=1e-9)
    # the local axes are as long as the square's sides; the square is horizontal
    origin, axes, _ = local_frame(params)
    side = 1000.0 * float(params["square"])
    east = _ours_layer(d, "east")
    assert np.allclose(east[1], cam.project((origin + side * axes[0])[None])[0], atol=1e-9)
    square = _ours_layer(d, "horizontal square")
    corners = (
        origin + 0.5 * side * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) @ axes[:2]
    )
    assert np.allclose(square, cam.project(corners), atol=1e-9)
    assert np.allclose((corners - origin) @ axes[2], 0.0, atol=1e-6)
    # the read-out: WGS84 ECEF of the origin, as pymap3d computes it (1 mm: 3 decimals)
    x, y, z = pymap3d.geodetic2ecef(float(params["latitude"]), float(params["longitude"]), 0.0)
    rows = dict(d.panel("readout").items[0].rows)
    assert float(rows["ECEF X (WGS84)"].split()[0].replace(",", "")) == pytest.approx(x, abs=1e-3)
    assert float(rows["ECEF Y"].split()[0].replace(",", "")) == pytest.approx(y, abs=1e-3)
    assert float(rows["ECEF Z"].split()[0].replace(",", "")) == pytest.approx(z, abs=1e-3)


def test_frame_times_are_measured_elsewhere_but_defaults_draw():
    # speed lives in benchmarks/geodesy_resampling.py; here every sheet draws its defaults
    # and a few extreme values without error
    for name, extremes in (
        ("geocentric", {"latitude": 90.0, "ellipsoid": True, "exaggeration": 150.0}),
        ("grid_transform", {"transform": "projective", "a8": 0.2, "a9": 0.2}),
        ("grid_transform", {"transform": "projective", "a8": -0.2}),  # horizon in the grid
        ("resampling", {"zoom": 20.0, "crop_c": 0.0, "crop_r": 511.0, "shear": 1.0}),
    ):
        sheet = get_sheet(name)
        assert sheet.draw().panels
        assert sheet.draw(extremes).panels


def test_geocentric_ellipsoid_normal_meets_the_polar_axis_at_n():
    """On the ellipsoid the local up is the normal; drawn down from the origin over the
    prime-vertical radius N it ends on the polar axis at Z = -N e^2 sin(lat) (below the
    centre in the north), which pymap3d's ECEF of the origin confirms."""
    sheet = get_sheet("geocentric")
    params = sheet.resolve({"ellipsoid": True, "latitude": 40.0, "longitude": -75.0})
    origin, axes, ell = local_frame(params)
    lat = np.radians(40.0)
    n = ell.semi_major_axis / np.sqrt(1 - ell.eccentricity_squared * np.sin(lat) ** 2)
    foot = origin - n * axes[2]
    assert np.allclose(foot[:2], 0.0, atol=1e-6)  # 1 µm from the axis
    assert foot[2] == pytest.approx(-n * ell.eccentricity_squared * np.sin(lat), abs=1e-6)
    d = sheet.draw(params)
    cam = view_camera(params, centre=(0, 0, 0), size=2.2 * 1000.0 * float(params["radius"]))
    drawn = _ours_layer(d, "normal (N)")
    assert np.allclose(drawn[[0, 1]], cam.project(np.stack([origin, foot])), atol=1e-9)


def _read_out(sheet, values):
    return {row[0]: row[1] for row in sheet.draw(values).panel("readout").items[0].rows}


def test_grid_transform_read_out_marks_unused_and_coupled_parameters():
    sheet = get_sheet("grid_transform")
    rows = _read_out(sheet, {"transform": "conformal"})
    assert rows["a5"] == "= -a2" and rows["a6"] == "= a1"
    assert all(rows[f"a{i}"] == "unused" for i in (3, 7, 8, 9))
    rows = _read_out(sheet, {"transform": "projective"})
    assert rows["a3"] == rows["a7"] == "unused" and rows["a8"] != "unused"


def test_mapped_refuses_bad_points():
    from photogeom.errors import InputError
    from photogeom.lab.sheets.grid_transform import mapped

    t = transform_from_params(get_sheet("grid_transform").defaults(), "projective")
    with pytest.raises(InputError, match=r"points: expected shape \(N, 2\)"):
        mapped(t, np.zeros((2, 3, 2)))
    with pytest.raises(InputError, match="NaN"):
        mapped(t, [[np.nan, 0.0]])
    # beyond the projective horizon (1 + a8 c + a9 r <= 0): NaN by design, not an error
    t = transform_from_params(get_sheet("grid_transform").resolve({"a8": -0.2}), "projective")
    assert np.isnan(mapped(t, [[10.0, 0.0]])).all() and np.isfinite(mapped(t, [[1.0, 0.0]])).all()
