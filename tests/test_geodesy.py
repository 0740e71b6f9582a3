"""Geodetic <-> ECEF <-> ENU against pymap3d (radians in, metres out), incl. poles and orbits.

pymap3d's forward conversions are closed forms and agree with ours to rounding. Its
``ecef2geodetic`` (You 2000, one correction step) is accurate to 1e-6 m only near the surface
(we measured ~1e-6 m at 100 km height, ~1 cm at 1,000 km and tens of metres at 40,000 km),
so at heights above 30 km our inverse is checked by round trips through pymap3d's forward
conversion instead.
"""

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.geodesy import (
    WGS84,
    Ellipsoid,
    ecef_to_enu,
    ecef_to_geodetic,
    enu_rotation,
    enu_to_ecef,
    enu_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_enu,
)

RNG = np.random.default_rng(20261212)
ATOL_M = 1e-6  # 1 µm
N = 20_000


def random_geodetic(n: int, h_low: float, h_high: float) -> np.ndarray:
    lat = np.arcsin(RNG.uniform(-1, 1, n))
    lon = RNG.uniform(-np.pi, np.pi, n)
    h = RNG.uniform(h_low, h_high, n)
    # poles, the equator, the date line and the Greenwich meridian exactly
    lat[:6] = [np.pi / 2, -np.pi / 2, 0.0, np.pi / 2 - 1e-10, 1e-12, -np.pi / 2]
    lon[:6] = [0.0, 1.0, np.pi, -np.pi / 2, 0.0, -3.0]
    return np.stack([lat, lon, h], -1)


def metres_apart(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in metres between two sets of geodetic points (via ECEF)."""
    return np.linalg.norm(geodetic_to_ecef(a) - geodetic_to_ecef(b), axis=-1)


def test_geodetic_to_ecef_matches_pymap3d():
    g = random_geodetic(N, -11_000.0, 4.0e7)  # ocean floor to beyond geostationary
    ours = geodetic_to_ecef(g)
    ref = np.stack(pymap3d.geodetic2ecef(g[:, 0], g[:, 1], g[:, 2], deg=False), -1)
    assert np.abs(ours - ref).max() < ATOL_M


def test_ecef_to_geodetic_matches_pymap3d_near_the_surface():
    g = random_geodetic(N, -11_000.0, 30_000.0)
    xyz = np.stack(pymap3d.geodetic2ecef(g[:, 0], g[:, 1], g[:, 2], deg=False), -1)
    ours = ecef_to_geodetic(xyz)
    ref = np.stack(pymap3d.ecef2geodetic(xyz[:, 0], xyz[:, 1], xyz[:, 2], deg=False), -1)
    assert np.abs(ours[:, 2] - ref[:, 2]).max() < ATOL_M
    assert metres_apart(ours, ref).max() < ATOL_M


def test_ecef_to_geodetic_round_trip_up_to_orbits():
    g = random_geodetic(N, -11_000.0, 1.0e8)
    xyz = np.stack(pymap3d.geodetic2ecef(g[:, 0], g[:, 1], g[:, 2], deg=False), -1)
    back = ecef_to_geodetic(xyz)
    assert np.abs(back[:, 2] - g[:, 2]).max() < ATOL_M
    # position error of the recovered point, in metres, at its own height
    assert metres_apart(back, g).max() < ATOL_M
    assert np.all(np.abs(back[:, 0]) <= np.pi / 2)
    assert np.all(np.abs(back[:, 1]) <= np.pi)


def test_enu_matches_pymap3d():
    origin = random_geodetic(N, -500.0, 5_000.0)
    enu_ref = RNG.uniform(-50_000, 50_000, (N, 3))
    g = np.stack(
        pymap3d.enu2geodetic(*enu_ref.T, origin[:, 0], origin[:, 1], origin[:, 2], deg=False),
        -1,
    )
    ref = np.stack(
        pymap3d.geodetic2enu(*g.T, origin[:, 0], origin[:, 1], origin[:, 2], deg=False), -1
    )
    ours = geodetic_to_enu(g, origin)
    assert np.abs(ours - ref).max() < ATOL_M
    # enu -> geodetic: compare positions (pymap3d's inverse is exact at these heights)
    back = enu_to_geodetic(enu_ref, origin)
    assert metres_apart(back, g).max() < ATOL_M
    # ECEF <-> ENU against pymap3d's ecef2enu
    xyz = geodetic_to_ecef(g)
    ref2 = np.stack(
        pymap3d.ecef2enu(*xyz.T, origin[:, 0], origin[:, 1], origin[:, 2], deg=False), -1
    )
    assert np.abs(ecef_to_enu(xyz, origin) - ref2).max() < ATOL_M
    assert np.abs(enu_to_ecef(ecef_to_enu(xyz, origin), origin) - xyz).max() < ATOL_M


def test_enu_axes_and_broadcasting():
    origin = np.radians([52.0, 5.0, 0.0])
    m = enu_rotation(origin)
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(m), 1.0)
    # up is the ellipsoid normal: the direction from origin to a point 1 m higher
    up = geodetic_to_ecef(origin + np.array([0.0, 0.0, 1.0])) - geodetic_to_ecef(origin)
    assert np.allclose(m[2], up, atol=1e-8)
    # one origin, a batch of shape (4, 5, 3)
    pts = origin + np.concatenate([RNG.normal(0, 1e-3, (4, 5, 2)), np.zeros((4, 5, 1))], -1)
    assert geodetic_to_enu(pts, origin).shape == (4, 5, 3)
    assert np.allclose(geodetic_to_enu(origin, origin), 0.0, atol=1e-9)


def test_sphere():
    sphere = Ellipsoid.sphere(1000.0)
    xyz = np.array([[0.0, 0.0, 1500.0], [600.0, 800.0, 0.0], [0.0, -300.0, -400.0]])
    g = ecef_to_geodetic(xyz, sphere)
    assert np.allclose(g[:, 2], [500.0, 0.0, -500.0], atol=1e-9)
    assert np.allclose(g[:, 0], [np.pi / 2, 0.0, -np.arctan2(400, 300)], atol=1e-14)
    assert np.allclose(geodetic_to_ecef(g, sphere), xyz, atol=1e-9)
    assert WGS84.semi_minor_axis == pytest.approx(6_356_752.314245, abs=1e-6)  # TR8350.2


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-np.pi / 2, np.pi / 2),
    st.floats(-np.pi, np.pi),
    st.floats(-50_000.0, 1.0e8),
    st.floats(0.0, 0.2),
)
def test_hypothesis_round_trip(lat, lon, h, f):
    ell = Ellipsoid(6_378_137.0, f)
    g = np.array([lat, lon, h])
    back = ecef_to_geodetic(geodetic_to_ecef(g, ell), ell)
    xyz = geodetic_to_ecef(g, ell)
    assert np.linalg.norm(geodetic_to_ecef(back, ell) - xyz) < 1e-6 * (1 + abs(h) / 1e7)
    assert abs(back[2] - h) < 1e-6 * (1 + abs(h) / 1e7)


def test_errors():
    with pytest.raises(DegenerateConfigurationError, match="evolute"):
        ecef_to_geodetic([[1000.0, 0.0, 0.0]])
    with pytest.raises(DegenerateConfigurationError, match="evolute"):
        ecef_to_geodetic([0.0, 0.0, 0.0], Ellipsoid.sphere())
    with pytest.raises(InputError, match="latitude"):
        geodetic_to_ecef([2.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r"shape \(\.\.\., 3\)"):
        geodetic_to_ecef([1.0, 0.0])
    with pytest.raises(InputError, match="NaN"):
        ecef_to_geodetic([np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match="flattening"):
        Ellipsoid(6e6, 1.5)
    with pytest.raises(InputError, match="Ellipsoid"):
        geodetic_to_ecef([0.0, 0.0, 0.0], "WGS84")
    with pytest.raises(InputError, match="must be numbers"):
        Ellipsoid("6378 km", 0.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="latitude"):
        enu_rotation([3.0, 0.0])  # radians, not degrees
    with pytest.raises(InputError, match=r"shape \(\.\.\., 2\) or \(\.\.\., 3\)"):
        enu_rotation([0.5])
    with pytest.raises(InputError, match=r"shapes \(4, 3\) and \(3, 3\) do not broadcast"):
        geodetic_to_enu(np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="do not broadcast"):
        ecef_to_enu(np.full((4, 3), 7e6), np.zeros((3, 3)))
    with pytest.raises(InputError, match="do not broadcast"):
        enu_to_ecef(np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="at least 2 points"):
        WGS84.meridian(1)
