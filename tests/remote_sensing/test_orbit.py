"""Orbits: circular-orbit properties, swath footprint geometry, and the sgp4 ground track
against skyfield's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import InputError
from photogeom.remote_sensing.orbit import (
    EARTH_GM,
    CircularOrbit,
    TLEOrbit,
    gmst82,
    latlon_from_xyz,
    ray_sphere_intersection,
    sgp4_verification_tles,
    swath_footprint,
)

R = 6_371_000.0  # metres


def test_period_is_keplers_third_law() -> None:
    # 700 km: a = 7071 km, T = 2 pi sqrt(a^3 / GM) = 5918.6 s (98.6 min).
    orbit = CircularOrbit(height=700e3, inclination=np.deg2rad(98.0), earth_radius=R)
    assert orbit.period == pytest.approx(2 * np.pi * np.sqrt((R + 700e3) ** 3 / EARTH_GM))
    assert orbit.period / 60 == pytest.approx(98.65, abs=0.05)  # minutes
    t = np.linspace(0, orbit.period, 7)
    p = orbit.position_inertial(t)
    np.testing.assert_allclose(p[0], p[-1], atol=1e-6)  # closes after one period, 1 um
    np.testing.assert_allclose(np.linalg.norm(p, axis=-1), R + 700e3, rtol=1e-14)


def test_velocity_is_the_derivative_of_position() -> None:
    orbit = CircularOrbit(700e3, np.deg2rad(55.0), 0.3, 1.1, earth_radius=R)
    t = np.array([0.0, 100.0, 3000.0])
    h = 1e-2  # s
    num = (orbit.position_inertial(t + h) - orbit.position_inertial(t - h)) / (2 * h)
    np.testing.assert_allclose(orbit.velocity_inertial(t), num, atol=1e-5)  # 10 um/s


@settings(max_examples=40, deadline=None)
@given(
    inc=st.floats(1.0, 179.0),
    u0=st.floats(-180.0, 180.0),
    node=st.floats(-180.0, 180.0),
    rate=st.floats(0.0, 1e-4),
)
def test_inclination_is_the_maximum_latitude_of_the_track(
    inc: float, u0: float, node: float, rate: float
) -> None:
    orbit = CircularOrbit(
        800e3, np.deg2rad(inc), np.deg2rad(u0), np.deg2rad(node), earth_rotation_rate=rate
    )
    t = np.linspace(0, orbit.period, 2001)
    lat = orbit.subsatellite_point(t)[:, 0]
    top = np.deg2rad(min(inc, 180 - inc))
    # The Earth's rotation does not change latitudes. Between samples the track is below
    # its extremes: by at most tan(top) (pi/2000)^2 / 2 (the slope of asin at the top).
    bound = np.tan(top) * (np.pi / 2000) ** 2 / 2 + 1e-12
    assert np.all(np.abs(lat) <= top + 1e-12)
    assert np.max(lat) >= top - bound and np.min(lat) <= -top + bound
    # At u = 90 deg exactly the latitude is the inclination (to rounding).
    t_top = (np.pi / 2 - orbit.argument_of_latitude0) / orbit.mean_motion
    assert orbit.subsatellite_point(t_top)[0] == pytest.approx(top, abs=1e-7)


def test_ground_track_shifts_west_by_the_earth_rotation() -> None:
    orbit = CircularOrbit(700e3, np.deg2rad(98.0), earth_radius=R)
    a, b = orbit.subsatellite_point(np.array([0.0, orbit.period]))
    assert a[0] == pytest.approx(b[0], abs=1e-12)
    shift = np.angle(np.exp(1j * (b[1] - a[1])))
    assert shift == pytest.approx(-orbit.earth_rotation_rate * orbit.period, abs=1e-12)


def test_nadir_footprint_is_the_subsatellite_point_and_swath_width() -> None:
    orbit = CircularOrbit(700e3, np.deg2rad(60.0), 0.4, earth_radius=R)
    t = np.array([0.0, 600.0])
    pts, hit = swath_footprint(orbit, t, 0.0, 0.0, np.deg2rad(20.0), pixels=3)
    assert hit.all()
    np.testing.assert_allclose(pts[:, 1], orbit.ground_track(t), atol=1e-6)  # 1 um
    # Half swath 10 deg from 700 km: the ray meets the sphere at Earth-centred angle
    # gamma = asin((a/R) sin 10 deg) - 10 deg (law of sines).
    gamma = np.arcsin((R + 700e3) / R * np.sin(np.deg2rad(10))) - np.deg2rad(10)
    for k in (0, 2):
        cosang = np.sum(pts[:, k] * pts[:, 1], axis=-1) / R**2
        np.testing.assert_allclose(np.arccos(cosang), gamma, atol=1e-9)
    # Forward look: the footprint moves ahead along the track.
    fwd, _ = swath_footprint(orbit, t, np.deg2rad(20.0), 0.0, np.deg2rad(1.0), pixels=2)
    ahead = orbit.ground_track(t + 1.0) - orbit.ground_track(t)
    assert np.all(np.sum((fwd.mean(axis=1) - pts[:, 1]) * ahead, axis=-1) > 0)


def test_rays_that_miss_the_earth_are_flagged() -> None:
    pts, hit = ray_sphere_intersection([[0, 0, 2 * R], [0, 0, 2 * R]], [[0, 0, -1], [1, 0, 0]], R)
    assert hit.tolist() == [True, False]
    np.testing.assert_allclose(pts[0], [0, 0, R])
    assert np.isnan(pts[1]).all()


def test_gmst_matches_vallado_example() -> None:
    # Vallado, Fundamentals of Astrodynamics, example 3-5: 1992-08-20 12:14 UT1,
    # GMST = 152.578788 deg (the JD printed there, 2448855.009722, is rounded; 12:14 is
    # 2448854.5 + 12.2333.../24 exactly). And against sgp4's own gstime.
    from sgp4.propagation import gstime

    jd = 2448854.5 + (12 + 14 / 60) / 24
    assert np.rad2deg(gmst82(jd)) == pytest.approx(152.578788, abs=1e-5)  # 0.04 arcsec
    jds = np.linspace(2451000.0, 2461000.0, 7)
    np.testing.assert_allclose(gmst82(jds), [gstime(j) for j in jds], atol=1e-12)


@pytest.mark.parametrize("catalogue", ["28057", "06251", "29238"])
def test_tle_ground_track_matches_skyfield(catalogue: str) -> None:
    from skyfield.api import EarthSatellite, load, wgs84
    from skyfield.framelib import itrs

    line1, line2 = sgp4_verification_tles()[catalogue]
    orbit = TLEOrbit(line1, line2)
    minutes = np.linspace(0.0, 300.0, 61)
    ours = np.rad2deg(orbit.subsatellite_point(minutes * 60.0))

    ts = load.timescale(builtin=True)
    sat = EarthSatellite(line1, line2, ts=ts)
    when = ts.tt_jd(sat.epoch.tt + minutes / 1440.0)
    pos = sat.at(when)
    # Geocentric latitude and longitude from skyfield's ITRS position: the difference is
    # skyfield's UT1 (IERS table) against our UT1 = UTC, |UT1 - UTC| < 0.9 s, which turns
    # the Earth by < 0.004 deg; and the few metres between sgp4 epochs as each rounds
    # them. 0.005 deg of longitude is 560 m on the equator.
    xyz = pos.frame_xyz(itrs).m.T
    ref = np.rad2deg(latlon_from_xyz(xyz))
    dlon = (ours[:, 1] - ref[:, 1] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(ours[:, 0] - ref[:, 0])) < 0.005  # deg
    assert np.max(np.abs(dlon)) < 0.005  # deg
    # Against skyfield's geodetic (WGS84) sub-point: longitudes agree as above, latitudes
    # differ by the geodetic - geocentric difference, at most f sin(2 lat) ~ 0.193 deg.
    sub = wgs84.subpoint_of(pos)
    dlat = sub.latitude.degrees - ours[:, 0]
    assert np.max(np.abs(dlat)) < 0.2
    assert np.max(np.abs(dlat)) > 0.05  # the difference is real: the test can fail
    assert np.all(dlat * np.sign(ours[:, 0]) >= -1e-3)  # geodetic is poleward
    dlon2 = (sub.longitude.degrees - ours[:, 1] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dlon2)) < 0.005


def test_bad_input() -> None:
    with pytest.raises(InputError, match="inclination"):
        CircularOrbit(700e3, 4.0)
    with pytest.raises(InputError, match="height"):
        CircularOrbit(-1.0, 1.0)
    with pytest.raises(InputError, match="element set"):
        TLEOrbit("1 garbage", "2 garbage")
    orbit = CircularOrbit(700e3, 1.0)
    with pytest.raises(InputError, match="swath"):
        swath_footprint(orbit, [0.0], 0.0, 0.0, 4.0)


def test_tle_orbits_without_sgp4_say_how_to_install_it() -> None:
    """In a light install (no sgp4) a TLE orbit is one ImportError naming the package."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'sgp4' or name.startswith('sgp4.'):\n"
        "            raise ModuleNotFoundError(name=name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from photogeom.remote_sensing import sgp4_verification_tles\n"
        "try:\n"
        "    sgp4_verification_tles()\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert (
        out.stdout.strip()
        == "TLE orbits need sgp4: pip install sgp4 (it comes with photogeom[lab])"
    )
