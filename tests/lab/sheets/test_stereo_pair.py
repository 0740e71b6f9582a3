"""The real Middlebury pair: depth from the strict intersection against Z = f B / (d + dx),
and the y-parallax of a rotation error against the collinearity equations."""

import numpy as np
import pytest

from photogeom.core.relative import y_parallaxes
from photogeom.core.rotation import matrix_from_opk
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets.stereo_pair import (
    BASELINE,
    DOFFS,
    FOCAL,
    anaglyph,
    load,
    pair_cameras,
    restitute,
)


def test_depth_equals_f_b_over_d_plus_doffs():
    rec = restitute(5, (0.0, 0.0, 0.0))
    assert rec.ok.all() and len(rec.ok) > 8000
    left, _ = pair_cameras()
    depth = left.depth(rec.points[None])[0]  # metres along the camera axis (+Y)
    expected = FOCAL * BASELINE / (rec.disparity + DOFFS)
    assert np.allclose(depth, expected, rtol=1e-9, atol=0)
    assert np.allclose(rec.points[:, 1], expected, rtol=1e-9, atol=0)
    # without error the rays meet: no perpendicular, no y-parallax (1 nm, 1e-9 px)
    assert np.abs(rec.parallax).max() < 1e-9
    assert np.abs(rec.y_parallax).max() < 1e-9
    # and the lateral coordinates follow the pinhole model: X = x Y / f, Z = y Y / f
    assert np.allclose(rec.points[:, 0], rec.photo_left[:, 0] * expected / FOCAL, rtol=1e-9)
    assert np.allclose(rec.points[:, 2], rec.photo_left[:, 1] * expected / FOCAL, rtol=1e-9)


@pytest.mark.parametrize(
    "error_deg", [(0.2, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, -0.25), (0.1, -0.2, 0.15)]
)
def test_rotation_error_gives_collinearity_y_parallax(error_deg):
    err = np.radians(error_deg)
    rec = restitute(9, tuple(err))
    # Collinearity: the right camera, wrongly turned by R_e, reads its image point (x, y)
    # as the ray R_look R_e (x, y, -f); the correct camera images that ray at
    # (x', y') = -f (R_e p)_xy / (R_e p)_z. The pair is rectified (the epipolar lines are
    # the image rows), so the y-parallax is y' - y_left.
    p = np.column_stack([rec.photo_right, np.full(len(rec.ok), -FOCAL)])
    q = p @ matrix_from_opk(err).T
    y_pred = -FOCAL * q[:, 1] / q[:, 2]
    predicted = y_pred - rec.photo_left[:, 1]
    assert np.allclose(rec.y_parallax, predicted, rtol=1e-9, atol=1e-9)  # px
    assert np.abs(predicted).max() > 0.5  # the error shows: more than half a pixel
    # the strict intersection sees the same error as rays that miss each other
    assert np.abs(rec.parallax).max() > 1e-4  # metres
    # and the coplanarity residual (distance from the epipolar line in the turned right
    # image) agrees to first order: within 1 % here
    left, right = pair_cameras(tuple(err))
    epi = y_parallaxes(left, rec.photo_left, right, rec.photo_right)
    assert np.allclose(epi, rec.y_parallax, rtol=0.01, atol=0.01)  # px


def test_sheet_draws_the_pair_and_the_anaglyph():
    sheet = get_sheet("stereo_pair")
    drawing = sheet.draw({"omega_error": 0.4, "color_by": "depth"})
    keys = [p.key for p in drawing.panels]
    assert keys == ["left", "right", "anaglyph", "overview", "readout"]
    data = load()
    raster = drawing.panel("anaglyph").items[0]
    assert raster.image.shape == (250, 371, 3)  # every second pixel
    assert np.array_equal(raster.image[..., 0], data.left[::2, ::2, 0])
    assert np.array_equal(raster.image[..., 1:], data.right[::2, ::2, 1:])
    names = [item.name for item in drawing.panel("overview").items]
    assert "parallax vectors" in names
    assert "y-parallax" in repr(drawing.panel("readout").items[0].rows)
    assert not data.left.flags.writeable  # cached, read-only


def test_anaglyph_channels():
    a = np.full((2, 3, 3), 10, dtype=np.uint8)
    b = np.full((2, 3, 3), 200, dtype=np.uint8)
    out = anaglyph(a, b)
    assert out[..., 0].max() == 10 and out[..., 1:].min() == 200 and b[0, 0, 0] == 200


def test_point_layers_are_painted_far_to_near():
    """Depth slabs far to near, one layer per palette colour inside a slab: every point of
    a later layer's slab is nearer than every point of an earlier slab."""
    from photogeom.lab.sheets.stereo_pair import _marker_layers

    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 1, (500, 3))
    colours = rng.integers(0, 256, (500, 3)).astype(np.uint8)
    depth = rng.uniform(1.0, 9.0, 500)
    layers = _marker_layers(points, colours, depth, 2.0, levels=4, slabs=5)
    assert sum(len(p) for p, _, _ in layers) == 500 and len(layers) <= 5 * 64
    row = {tuple(p): k for k, p in enumerate(points)}
    depths = [depth[[row[tuple(q)] for q in pts]] for pts, _, _ in layers]
    slab_of = np.argsort(np.argsort(-depth)) * 5 // 500  # 0 = the farthest 100 points
    slabs = [int(slab_of[row[tuple(pts[0])]]) for pts, _, _ in layers]
    assert slabs == sorted(slabs) and set(slabs) == set(range(5))
    for k in range(4):  # metres: the farthest of slab k + 1 is nearer than slab k's nearest
        this = np.concatenate([d for d, s in zip(depths, slabs, strict=True) if s == k])
        after = np.concatenate([d for d, s in zip(depths, slabs, strict=True) if s == k + 1])
        assert after.max() <= this.min()
    # each layer's colour is its points' palette bin centre (4 levels: 32, 96, 160, 224)
    for pts, style, _ in layers:
        c = colours[row[tuple(pts[0])]]
        assert style.color == "#{:02x}{:02x}{:02x}".format(*((c // 64) * 64 + 32))
    exact = _marker_layers(points, colours, depth, 2.0, levels=256, slabs=1)
    assert {st.color for _, st, _ in exact} == {"#{:02x}{:02x}{:02x}".format(*c) for c in colours}
    assert _marker_layers(points[:0], colours[:0], depth[:0], 2.0) == []  # no points: no layer


def test_bad_input():
    from photogeom.errors import InputError

    with pytest.raises(InputError, match="step: expected a positive integer"):
        restitute(0, (0.0, 0.0, 0.0))
    with pytest.raises(InputError, match="rotation_error: contains NaN"):
        restitute(8, (0.0, float("nan"), 0.0))
    with pytest.raises(InputError, match=r"one shape \(H, W, 3\)"):
        anaglyph(np.zeros((2, 2, 3), np.uint8), np.zeros((3, 3, 3), np.uint8))
