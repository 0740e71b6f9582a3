"""The scenes: shapes, the documented object sizes, caching and the real DEM's metres."""

import numpy as np
import pytest
from matplotlib.cbook import get_sample_data

from photogeom.errors import InputError
from photogeom.lab.scenes import ROLE_COLORS, SCENES, get_scene, grid_lines
from photogeom.lab.scenes.dtm import relief


@pytest.mark.parametrize("name", list(SCENES))
def test_every_scene_is_well_formed_and_cached(name):
    scene = get_scene(name)
    assert scene is get_scene(name)  # built once
    assert scene.name == name and scene.title
    assert scene.centre.shape == (3,) and scene.size > 0
    for layer in scene.layers:
        assert layer.lines.ndim == 2 and layer.lines.shape[1] == 3
        assert layer.role in ROLE_COLORS
        assert not np.isinf(layer.lines).any()
        assert np.isfinite(layer.lines).any()
        assert not layer.lines.flags.writeable
        gap = np.isnan(layer.lines).any(axis=1)
        assert np.array_equal(gap, np.isnan(layer.lines).all(axis=1))  # whole-row breaks
        assert not gap[0] and not gap[-1] and not np.any(gap[1:] & gap[:-1])
    lo, hi = scene.bounds()
    assert np.all(lo <= scene.centre) and np.all(scene.centre <= hi)


def test_box_is_3_by_3_by_2_points_joined_to_neighbours():
    box = get_scene("box")
    assert box.points.shape == (18, 3)
    lines = box.layer("box").lines
    seg = ~np.isnan(lines[:-1, 0]) & ~np.isnan(lines[1:, 0])
    lengths = np.linalg.norm(lines[1:][seg] - lines[:-1][seg], axis=1)
    # 6 + 6 lines of 2 segments of 400 m along X and Y, 9 verticals of 300 m
    assert np.sum(np.isclose(lengths, 400.0)) == 24
    assert np.sum(np.isclose(lengths, 300.0)) == 9
    assert len(lengths) == 33


def test_dtm_is_41_by_41_and_follows_the_relief():
    dtm = get_scene("dtm")
    assert dtm.points.shape == (41 * 41, 3)
    assert np.allclose(dtm.points[:, 2], relief(dtm.points[:, 0], dtm.points[:, 1]))
    assert np.ptp(dtm.points[:, 0]) == pytest.approx(1000.0)  # m


def test_nine_flat_roof_buildings():
    b = get_scene("buildings")
    roofs = b.points[b.points[:, 2] > 0]
    assert len(roofs) == 36  # nine roofs of four corners
    assert len(np.unique(roofs[:, 2])) == 9  # one flat roof height per building
    assert {layer.name for layer in b.layers} >= {"buildings", "road"}


def test_landscape_layers_and_house_on_the_ground():
    s = get_scene("landscape")
    assert [layer.name for layer in s.layers] == ["terrain", "road", "lake", "house"]
    lake = s.layer("lake").lines
    assert np.ptp(lake[:, 2]) == 0.0  # a water surface is level


def test_dem_metres_from_matplotlib_sample():
    data = get_sample_data("jacksboro_fault_dem.npz")
    z = data["elevation"]
    # matplotlib's hill-shading example: dy = 111200 * dy, dx = 111200 * dx * cos(ymin)
    dx = 111200.0 * float(data["dx"]) * np.cos(np.radians(float(data["ymin"])))
    dy = 111200.0 * float(data["dy"])
    s = get_scene("dem")
    xs = np.unique(s.points[:, 0])
    ys = np.unique(s.points[:, 1])
    assert np.allclose(np.diff(xs), 9 * dx, rtol=1e-9)
    assert np.allclose(np.diff(ys), 9 * dy, rtol=1e-9)
    assert len(xs) == len(range(0, z.shape[1], 9)) and len(ys) == len(range(0, z.shape[0], 9))
    # north-west node (row 0, column 0) is the first point, with its true height
    assert s.points[0, 2] == z[0, 0]
    assert s.points[0, 0] < 0 < s.points[0, 1]


def test_grid_lines_layout_and_errors():
    X, Y = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0])
    lines = grid_lines(X, Y, np.zeros_like(X))
    assert lines.shape == (2 * 4 + 3 * 3 - 1, 3)
    with pytest.raises(InputError):
        grid_lines([0.0], [0.0], [0.0])
    with pytest.raises(InputError, match="the scenes are box"):
        get_scene("moon")


def test_dem_is_read_once():
    from photogeom.lab.scenes.dem import load_dem

    assert load_dem() is load_dem()
    z, dx, dy = load_dem()
    assert z.shape == (344, 403) and not z.flags.writeable
    assert 70.0 < dx < 80.0 and 90.0 < dy < 95.0  # m: 3 arc-seconds at 36.7° N


@pytest.mark.parametrize("name", sorted(SCENES))
def test_joined_lines_hold_every_layer_once(name):
    scene = get_scene(name)
    joined = scene.joined_lines
    assert joined is scene.joined_lines and not joined.flags.writeable  # built once
    finite = joined[~np.isnan(joined[:, 0])]
    parts = np.concatenate([layer.lines for layer in scene.layers])
    assert np.array_equal(finite, parts[~np.isnan(parts[:, 0])])
    assert len(joined) == sum(len(layer.lines) for layer in scene.layers) + len(scene.layers) - 1


def test_scene_helpers_refuse_bad_input():
    from photogeom.lab.scenes.base import polyline3d
    from photogeom.lab.scenes.buildings import prism_edges
    from photogeom.lab.scenes.landscape import terrain_height

    with pytest.raises(InputError, match="part 1"):
        polyline3d([np.zeros((2, 3)), np.zeros((3, 2))])  # (3, 2) would reshape to (2, 3)
    assert polyline3d([np.zeros(3), np.ones((2, 3))]).shape == (4, 3)  # a point, a break
    with pytest.raises(InputError, match="do not broadcast"):
        relief(np.zeros(3), np.zeros(4))
    with pytest.raises(InputError, match="NaN"):
        terrain_height([0.0, np.nan], 0.0)
    with pytest.raises(InputError, match="corners"):
        prism_edges(np.zeros((3, 2)), 0.0, 10.0)
    with pytest.raises(InputError, match="below the floor"):
        prism_edges(np.zeros((4, 2)), 10.0, 0.0)
    assert relief(0.0, [0.0, 10.0]).shape == (2,)
