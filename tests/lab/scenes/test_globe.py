"""The globe scene: points on the sphere, coastlines from global-land-mask, visibility."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from photogeom.errors import InputError
from photogeom.lab.scenes import globe

R = 6_371_000.0  # metres


def test_graticule_and_coastlines_lie_on_the_sphere() -> None:
    for poly in (globe.graticule(R, 30.0), globe.coastlines(R)):
        r = np.linalg.norm(poly[~np.isnan(poly[:, 0])], axis=1)
        np.testing.assert_allclose(r, R, rtol=1e-12)  # on the sphere to ~1e-5 m


def test_coastlines_separate_land_from_sea() -> None:
    ll = np.rad2deg(globe.coastlines_latlon())
    ll = ll[~np.isnan(ll[:, 0])]
    assert 1000 < len(ll) < 6000  # "a few thousand points"
    frac = globe.land_fraction(60)  # 0.5-degree cells
    assert frac.shape == (360, 720)

    def land(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        i = np.clip(((90.0 - lat) / 0.5).astype(int), 0, 359)
        j = np.clip(((lon + 180.0) / 0.5).astype(int), 0, 719)
        return frac[i, j] > 0.5

    # A coastline point has land and sea within 1.5 cells of it, for nearly all points
    # (simplification moves vertices by up to 0.4 cells).
    rng = np.random.default_rng(1)
    pick = ll[rng.choice(len(ll), 300, replace=False)]
    offsets = np.array([[a, b] for a in (-0.75, 0, 0.75) for b in (-0.75, 0, 0.75)])
    is_land = land(pick[:, None, 0] + offsets[:, 0], pick[:, None, 1] + offsets[:, 1])
    mixed = is_land.any(axis=1) & ~is_land.all(axis=1)
    assert mixed.mean() > 0.9
    # The Netherlands (52.1 N, 5.3 E) and central Africa are land, the North Sea (54.5 N,
    # 3 E) and the mid-Pacific are not.
    assert land(np.array([52.1, 5.0]), np.array([5.3, 20.0])).all()
    assert not land(np.array([54.5, 0.0]), np.array([3.0, -150.0])).any()


def test_prefetch_fills_the_cache() -> None:
    globe.prefetch_coastlines().join(timeout=120)
    assert globe.coastlines_latlon() is globe.coastlines_latlon()  # cached, same array


def test_land_fraction_against_global_land_mask_itself() -> None:
    # Independent check of the streamed block average: global-land-mask's own is_land at
    # every 1 km cell of 40 random 0.5-degree blocks. Run in a child process, because
    # importing global_land_mask holds its whole 0.9 GB mask in memory.
    rng = np.random.default_rng(4)
    blocks = np.c_[rng.integers(0, 360, 40), rng.integers(0, 720, 40)]
    blocks[0] = (75, 370)  # 52.25 N, 5.25 E: The Netherlands, a mixed coastal block
    code = f"""
import json, numpy as np
from global_land_mask import globe
out = []
for i, j in {blocks.tolist()}:
    r = np.arange(60 * i, 60 * i + 60) + 0.5
    c = np.arange(60 * j, 60 * j + 60) + 0.5
    lat, lon = np.meshgrid(90.0 - r / 120.0, -180.0 + c / 120.0, indexing="ij")
    out.append(float(globe.is_land(lat, lon).mean()))
print(json.dumps(out))
"""
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    theirs = np.array(json.loads(done.stdout))
    ours = globe.land_fraction(60)[blocks[:, 0], blocks[:, 1]]
    np.testing.assert_allclose(ours, theirs, atol=1e-12)  # the same cells counted
    assert 0.0 < ours[0] < 1.0


def test_rotate_about_z_is_the_earth_rotation() -> None:
    p = globe.latlon_to_xyz(np.deg2rad([[10.0, 20.0]]), R)
    q = globe.rotate_about_z(p, np.deg2rad(30.0))
    np.testing.assert_allclose(q, globe.latlon_to_xyz(np.deg2rad([[10.0, 50.0]]), R), atol=1e-6)


def test_split_front_back() -> None:
    eq = globe.parallel(0.0, R)
    front, back = globe.split_front_back(eq, (10 * R, 0.0, 0.0), R)
    seen = ~np.isnan(front[:, 0])
    assert np.all(eq[seen, 0] > 0) and np.all(np.isnan(back[seen, 0]))
    assert np.all(eq[~np.isnan(back[:, 0]), 0] <= R / 10 + 1e-6)


def test_occluded_by_sphere() -> None:
    eye = (10 * R, 0.0, 0.0)
    pts = np.array([[2 * R, 0, 0], [-2 * R, 0, 0], [0, 2 * R, 0], [R, 0, 0], [-R, 0, 0]])
    hidden = globe.occluded_by_sphere(pts, eye, R)
    assert hidden.tolist() == [False, True, False, False, True]


def test_bad_input() -> None:
    with pytest.raises(InputError, match="step_deg"):
        globe.graticule(R, 120.0)
    with pytest.raises(InputError, match="resolution_deg"):
        globe.coastlines_latlon(0.3333)
    with pytest.raises(InputError, match="radius"):
        globe.latlon_to_xyz([[0.0, 0.0]], -1.0)
