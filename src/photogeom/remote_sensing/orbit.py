"""A satellite over a rotating spherical Earth: circular orbits, the sub-satellite point,
the swath footprint of a push-broom sensor with forward and sideward look angles, and
ground tracks -- also of real satellites from a two-line element set (TLE) with sgp4.

Frames. The *inertial* frame has Z along the Earth's rotation axis; the *Earth-fixed* frame
turns with the Earth about Z at ``omega_E`` and coincides with the inertial one at t = 0
(for TLE orbits: the inertial frame is sgp4's TEME and the angle between them is the
Greenwich mean sidereal time). Units: metres, seconds, radians; latitudes are spherical
(geocentric) latitudes.

Circular orbit (Grabmaier (ITC), "Orbiting Satellite"): radius ``a = R + h``, inclination ``i``,
right ascension of the ascending node ``Omega`` (inertial, at t = 0 equal to the longitude
of the node), argument of latitude ``u(t) = u0 + n t`` (angle from the ascending node,
``u0`` the "position of the satellite at time zero"), angular speed ``n`` (by default the
Keplerian ``sqrt(GM / a^3)``):

    r(t) = a (cos u cos Omega - sin u cos i sin Omega,
              cos u sin Omega + sin u cos i cos Omega,
              sin u sin i)

The sensor frame at the satellite: ``up`` = r / |r|, ``along`` = the unit velocity (inertial),
``right`` = along x up. A look angle ``f`` forward tilts the nadir direction towards
``along``; a sideward angle ``s`` then turns it towards ``right``; the swath is the fan of
directions ``s + theta`` with ``|theta| <= swath / 2``:

    d1 = -cos f up + sin f along,    d(theta) = cos(s + theta) d1 + sin(s + theta) right

A direction hits the sphere at the nearer root of ``|o + lambda d| = R``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import BoolArray, FloatArray
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "EARTH_GM",
    "EARTH_RADIUS",
    "EARTH_ROTATION_RATE",
    "CircularOrbit",
    "TLEOrbit",
    "earth_fixed_from_inertial",
    "gmst82",
    "inertial_from_earth_fixed",
    "latlon_from_xyz",
    "look_directions",
    "ray_sphere_intersection",
    "sgp4_verification_tles",
    "swath_footprint",
]


#: Mean Earth radius (IUGG), metres.
EARTH_RADIUS = 6_371_008.8
#: Earth rotation rate relative to the stars (IERS), rad/s.
EARTH_ROTATION_RATE = 7.292115e-5
#: Geocentric gravitational constant (WGS84), m^3/s^2.
EARTH_GM = 3.986004418e14


def _rot_z(points: FloatArray, angle: FloatArray) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    x, y = points[..., 0], points[..., 1]
    return np.stack([c * x - s * y, s * x + c * y, points[..., 2]], axis=-1)


def inertial_from_earth_fixed(points: ArrayLike, earth_angle: ArrayLike) -> FloatArray:
    """Rotate Earth-fixed points (..., 3) by the Earth rotation angle (...) into inertial.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import inertial_from_earth_fixed
    >>> inertial_from_earth_fixed([1.0, 0.0, 0.0], np.pi / 2).round(12) + 0.0
    array([0., 1., 0.])
    """
    p = as_array(points, "points", (3,), finite=False)
    return _rot_z(p, as_array(earth_angle, "earth_angle"))


def earth_fixed_from_inertial(points: ArrayLike, earth_angle: ArrayLike) -> FloatArray:
    """Inverse of :func:`inertial_from_earth_fixed`: rotate by ``-earth_angle``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import earth_fixed_from_inertial
    >>> earth_fixed_from_inertial([0.0, 1.0, 0.0], np.pi / 2).round(12) + 0.0
    array([1., 0., 0.])
    """
    p = as_array(points, "points", (3,), finite=False)
    return _rot_z(p, -as_array(earth_angle, "earth_angle"))


def latlon_from_xyz(points: ArrayLike) -> FloatArray:
    """Spherical (geocentric) latitude and longitude (..., 2) in radians of points (..., 3).

    Longitudes lie in (-pi, pi]; the centre of the sphere is refused.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import latlon_from_xyz
    >>> np.degrees(latlon_from_xyz([[0.0, 1.0, 1.0], [-1.0, 0.0, 0.0]]))
    array([[ 45.,  90.],
           [  0., 180.]])
    """
    p = as_array(points, "points", (3,))
    r = np.linalg.norm(p, axis=-1)
    if np.any(r == 0):
        raise InputError("points: the centre of the sphere has no latitude or longitude")
    return np.stack([np.arcsin(p[..., 2] / r), np.arctan2(p[..., 1], p[..., 0])], axis=-1)


def ray_sphere_intersection(
    origin: ArrayLike, direction: ArrayLike, radius: float
) -> tuple[FloatArray, BoolArray]:
    """First intersection of rays with the sphere ``|X| = radius`` about the origin.

    Parameters
    ----------
    origin : array-like, shape (..., 3)
        Ray origins, metres (outside the sphere).
    direction : array-like, shape (..., 3)
        Ray directions (any length, not zero).
    radius : float
        Sphere radius, metres.

    Returns
    -------
    points : ndarray, shape (..., 3)
        The nearer intersection ``o + lambda d`` with ``lambda > 0``; NaN where the ray
        misses (see ``hit``).
    hit : ndarray of bool, shape (...)
        The per-ray status: False where the ray passes beside the sphere or points away.

    Examples
    --------
    >>> from photogeom.remote_sensing import ray_sphere_intersection
    >>> origins, directions = [[0, 0, 10.0], [0, 0, 10.0]], [[0, 0, -1], [1, 0, 0]]
    >>> points, hit = ray_sphere_intersection(origins, directions, 1.0)
    >>> points, hit
    (array([[ 0.,  0.,  1.],
           [nan, nan, nan]]), array([ True, False]))
    """
    o = as_array(origin, "origin", (3,))
    d = as_array(direction, "direction", (3,))
    R = float(as_positive(radius, "radius"))
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise InputError("direction: contains a zero vector")
    d = d / norm
    b = np.sum(o * d, axis=-1)
    c = np.sum(o * o, axis=-1) - R * R
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        lam = -b - np.sqrt(disc)
    hit = (disc >= 0) & (lam > 0)
    pts = o + np.where(hit, lam, np.nan)[..., None] * d
    return pts, hit


def look_directions(
    position: ArrayLike,
    velocity: ArrayLike,
    forward: float,
    sideward: float,
    offsets: ArrayLike,
) -> FloatArray:
    """Unit look directions of a sensor line, shape (..., K, 3).

    Parameters
    ----------
    position, velocity : array-like, shape (..., 3)
        Satellite position (metres) and velocity (m/s) in one frame.
    forward, sideward : float
        Look angles in radians: ``forward`` tilts the nadir towards the flight direction,
        ``sideward`` then towards the right of the flight direction.
    offsets : array-like, shape (K,)
        Across-track angles ``theta`` of the pixels in radians (``+-swath / 2`` at the
        ends), added to ``sideward``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import look_directions
    >>> d = look_directions([0, 0, 7e6], [7e3, 0, 0], 0.0, 0.0, np.radians([-10.0, 0.0, 10.0]))
    >>> d.round(6) + 0.0  # nadir and 10 degrees to either side
    array([[ 0.      ,  0.173648, -0.984808],
           [ 0.      ,  0.      , -1.      ],
           [ 0.      , -0.173648, -0.984808]])
    """
    r = as_array(position, "position", (3,))
    v = as_array(velocity, "velocity", (3,))
    th = np.atleast_1d(as_array(offsets, "offsets"))
    f = float(as_array(forward, "forward"))
    s = float(as_array(sideward, "sideward"))
    up = r / np.linalg.norm(r, axis=-1, keepdims=True)
    v_perp = v - np.sum(v * up, axis=-1, keepdims=True) * up
    vn = np.linalg.norm(v_perp, axis=-1, keepdims=True)
    if np.any(vn == 0):
        raise DegenerateConfigurationError("velocity: parallel to the position; no flight line")
    along = v_perp / vn
    right = np.cross(along, up)
    d1 = -np.cos(f) * up + np.sin(f) * along
    ang = s + th
    return np.cos(ang)[:, None] * d1[..., None, :] + np.sin(ang)[:, None] * right[..., None, :]


def _gmst_from_jd(jd_ut1: FloatArray) -> FloatArray:
    # IAU 1982 GMST (Vallado, Fundamentals of Astrodynamics, eq. 3-47), as sgp4's gstime.
    t = (jd_ut1 - 2451545.0) / 36525.0
    sec = -6.2e-6 * t**3 + 0.093104 * t**2 + (876600.0 * 3600.0 + 8640184.812866) * t + 67310.54841
    return np.mod(np.deg2rad(sec / 240.0), 2.0 * np.pi)


def gmst82(jd_ut1: ArrayLike) -> FloatArray:
    """Greenwich mean sidereal time (IAU 1982) in radians for Julian dates (UT1), shape (...).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import gmst82
    >>> round(float(np.degrees(gmst82(2451545.0))), 6)  # J2000.0
    280.460618
    """
    return _gmst_from_jd(as_array(jd_ut1, "jd_ut1"))


@dataclass(frozen=True)
class CircularOrbit:
    """A circular orbit about a rotating spherical Earth (see the module text).

    Attributes
    ----------
    height : float
        Height above the sphere, metres.
    inclination : float
        Radians, 0..pi (above pi/2: retrograde, e.g. sun-synchronous).
    argument_of_latitude0 : float
        u0, the satellite's angle from the ascending node at t = 0, radians.
    node : float
        Right ascension (= longitude at t = 0) of the ascending node, radians.
    angular_speed : float or None
        n in rad/s; None: Keplerian ``sqrt(GM / a^3)``.
    earth_radius : float
        Metres.
    earth_rotation_rate : float
        rad/s (0 for a non-rotating globe; negative is allowed for demonstrations).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import CircularOrbit
    >>> orbit = CircularOrbit(height=700e3, inclination=np.radians(98.2))
    >>> round(orbit.period / 60.0, 2)  # minutes
    98.62
    >>> np.degrees(orbit.subsatellite_point([0.0, 600.0])).round(3)  # latitude, longitude
    array([[ 0.   ,  0.   ],
           [36.07 , -8.532]])
    """

    height: float
    inclination: float
    argument_of_latitude0: float = 0.0
    node: float = 0.0
    angular_speed: float | None = None
    earth_radius: float = EARTH_RADIUS
    earth_rotation_rate: float = EARTH_ROTATION_RATE

    def __post_init__(self) -> None:
        as_positive(self.earth_radius, "earth_radius")
        if not np.isfinite(self.height) or self.height <= 0:
            raise InputError(f"height: must be positive, got {self.height!r}")
        if not 0.0 <= self.inclination <= np.pi:
            raise InputError(f"inclination: expected 0 to pi radians, got {self.inclination!r}")
        for name in ("argument_of_latitude0", "node", "earth_rotation_rate"):
            as_array(getattr(self, name), name)
        if self.angular_speed is not None:
            as_positive(self.angular_speed, "angular_speed")

    @property
    def radius(self) -> float:
        """Orbit radius a = R + h, metres."""
        return self.earth_radius + self.height

    @property
    def mean_motion(self) -> float:
        """n, rad/s (the given angular speed or the Keplerian one)."""
        if self.angular_speed is not None:
            return float(self.angular_speed)
        return float(np.sqrt(EARTH_GM / self.radius**3))

    @property
    def period(self) -> float:
        """Orbital period 2 pi / n, seconds."""
        return 2.0 * np.pi / self.mean_motion

    def earth_angle(self, t: ArrayLike) -> FloatArray:
        """Earth rotation angle ``omega_E t`` (radians) at times t (s), shape (...)."""
        return self.earth_rotation_rate * as_array(t, "t")

    def position_inertial(self, t: ArrayLike) -> FloatArray:
        """Satellite position (..., 3) in metres at times t (...) in seconds."""
        u = self.argument_of_latitude0 + self.mean_motion * as_array(t, "t")
        cu, su = np.cos(u), np.sin(u)
        ci, si = np.cos(self.inclination), np.sin(self.inclination)
        cO, sO = np.cos(self.node), np.sin(self.node)
        return self.radius * np.stack(
            [cu * cO - su * ci * sO, cu * sO + su * ci * cO, su * si], axis=-1
        )

    def velocity_inertial(self, t: ArrayLike) -> FloatArray:
        """Satellite velocity (..., 3) in m/s at times t (...) in seconds."""
        u = self.argument_of_latitude0 + self.mean_motion * as_array(t, "t")
        cu, su = np.cos(u), np.sin(u)
        ci, si = np.cos(self.inclination), np.sin(self.inclination)
        cO, sO = np.cos(self.node), np.sin(self.node)
        k = self.radius * self.mean_motion
        return k * np.stack([-su * cO - cu * ci * sO, -su * sO + cu * ci * cO, cu * si], axis=-1)

    def position_earth_fixed(self, t: ArrayLike) -> FloatArray:
        """Satellite position (..., 3) in the Earth-fixed frame, metres."""
        tt = as_array(t, "t")
        return _rot_z(self.position_inertial(tt), -self.earth_angle(tt))

    def subsatellite_point(self, t: ArrayLike) -> FloatArray:
        """Spherical latitude and longitude (..., 2) in radians of the point below the
        satellite (the ground track) at times t (s)."""
        return latlon_from_xyz(self.position_earth_fixed(t))

    def ground_track(self, t: ArrayLike) -> FloatArray:
        """The sub-satellite points (N, 3) on the sphere, Earth-fixed, metres."""
        p = self.position_earth_fixed(t)
        return p * (self.earth_radius / self.radius)


def swath_footprint(
    orbit: CircularOrbit | TLEOrbit,
    t: ArrayLike,
    forward: float,
    sideward: float,
    swath: float,
    pixels: int = 2,
) -> tuple[FloatArray, BoolArray]:
    """The ground lines imaged at times t by a line sensor on the satellite, Earth-fixed.

    Parameters
    ----------
    orbit : CircularOrbit or TLEOrbit
    t : array-like, shape (T,)
        Times in seconds.
    forward, sideward : float
        Look angles in radians (see :func:`look_directions`).
    swath : float
        Full swath (field of view across track) in radians, 0 < swath < pi.
    pixels : int
        Number of directions across the swath (2: the two extreme pixels).

    Returns
    -------
    points : ndarray, shape (T, pixels, 3)
        Ground points in the Earth-fixed frame, metres; NaN where a ray misses the Earth.
    hit : ndarray of bool, shape (T, pixels)
        Per-ray status.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import CircularOrbit, swath_footprint
    >>> orbit = CircularOrbit(height=700e3, inclination=np.radians(98.2))
    >>> ground, hit = swath_footprint(orbit, [0.0], 0.0, 0.0, np.radians(20.0), pixels=3)
    >>> ground.shape, hit.tolist()
    ((1, 3, 3), [[True, True, True]])
    >>> (np.linalg.norm(ground, axis=-1) - orbit.earth_radius).round(3) + 0.0  # on the sphere
    array([[0., 0., 0.]])
    """
    tt = np.atleast_1d(as_array(t, "t"))
    if tt.ndim != 1:
        raise InputError(f"t: expected shape (T,), got shape {tt.shape}")
    sw = float(as_array(swath, "swath"))
    if not 0.0 < sw < np.pi:
        raise InputError(f"swath: expected 0 to pi radians, got {sw:g}")
    if int(pixels) != pixels or pixels < 2:
        raise InputError(f"pixels: expected an integer >= 2, got {pixels!r}")
    offsets = np.linspace(-sw / 2, sw / 2, int(pixels))
    r = orbit.position_inertial(tt)
    v = orbit.velocity_inertial(tt)
    d = look_directions(r, v, forward, sideward, offsets)
    o = np.broadcast_to(r[:, None, :], d.shape)
    pts, hit = ray_sphere_intersection(o, d, orbit.earth_radius)
    angle = np.broadcast_to(orbit.earth_angle(tt)[:, None], hit.shape)
    return _rot_z(pts, -angle), hit


@cache
def _sgp4() -> Any:
    """The optional sgp4 package, or an ImportError that says how to install it."""
    try:
        import sgp4.api
    except ModuleNotFoundError as exc:
        raise ImportError(
            "TLE orbits need sgp4: pip install sgp4 (it comes with photogeom[lab])"
        ) from exc
    return sgp4


def sgp4_verification_tles() -> dict[str, tuple[str, str]]:
    """The TLEs of sgp4's shipped verification file ``SGP4-VER.TLE``, by catalogue number.

    Returns
    -------
    dict
        ``{"28057": (line1, line2), ...}``, lines cut to the standard 69 characters.

    Examples
    --------
    >>> from photogeom.remote_sensing import sgp4_verification_tles
    >>> tles = sgp4_verification_tles()
    >>> len(tles["00005"][0]), tles["00005"][0][:18]
    (69, '1 00005U 58002B   ')
    """
    sgp4 = _sgp4()
    path = os.path.join(os.path.dirname(sgp4.__file__), "SGP4-VER.TLE")
    out: dict[str, tuple[str, str]] = {}
    line1 = ""
    with open(path, encoding="ascii") as f:
        for raw in f:
            if raw.startswith("1 "):
                line1 = raw[:69]
            elif raw.startswith("2 ") and line1:
                out[raw[2:7].strip()] = (line1, raw[:69])
                line1 = ""
    return out


@dataclass(frozen=True)
class TLEOrbit:
    """An orbit propagated by SGP4 from a two-line element set (sgp4's WGS72 constants).

    Times are seconds after the TLE epoch. The inertial frame is TEME; the Earth angle is
    GMST (IAU 1982) at the epoch plus the elapsed time, with UT1 taken equal to UTC (an
    error below 0.9 s of Earth rotation, 0.004 degrees of longitude).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import TLEOrbit, sgp4_verification_tles
    >>> orbit = TLEOrbit(*sgp4_verification_tles()["00005"])  # Vanguard 1
    >>> round(float(np.degrees(orbit.inclination)), 4), round(orbit.period / 60.0, 2)
    (34.2682, 133.04)
    >>> float(np.linalg.norm(orbit.position_inertial(0.0))) > orbit.earth_radius
    True
    """

    line1: str
    line2: str
    earth_radius: float = 6_378_135.0  # WGS72 equatorial radius of sgp4, metres

    def __post_init__(self) -> None:
        Satrec = _sgp4().api.Satrec
        try:
            sat = Satrec.twoline2rv(self.line1, self.line2)
        except (ValueError, IndexError) as exc:
            raise InputError(f"line1, line2: not a valid two-line element set ({exc})") from None
        if sat.error:
            raise InputError(f"line1, line2: sgp4 refuses the element set (error {sat.error})")
        object.__setattr__(self, "_sat", sat)

    @property
    def epoch_jd(self) -> float:
        """Julian date (UTC) of the epoch."""
        sat = self._sat  # type: ignore[attr-defined]
        return float(sat.jdsatepoch + sat.jdsatepochF)

    @property
    def inclination(self) -> float:
        """Inclination in radians."""
        return float(self._sat.inclo)  # type: ignore[attr-defined]

    @property
    def period(self) -> float:
        """Period from the mean motion, seconds."""
        return 2.0 * np.pi / (float(self._sat.no_kozai) / 60.0)  # type: ignore[attr-defined]

    def _propagate(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        sat = self._sat  # type: ignore[attr-defined]
        flat = t.ravel()
        jd = np.full(flat.shape, float(sat.jdsatepoch))
        fr = float(sat.jdsatepochF) + flat / 86400.0
        err, r, v = sat.sgp4_array(jd, fr)
        if np.any(err):
            k = int(np.flatnonzero(err)[0])
            raise DegenerateConfigurationError(
                f"t: sgp4 cannot propagate to {flat[k]:g} s after the epoch (error {err[k]})"
            )
        shape = (*t.shape, 3)
        return np.asarray(r).reshape(shape) * 1e3, np.asarray(v).reshape(shape) * 1e3

    def position_inertial(self, t: ArrayLike) -> FloatArray:
        """TEME position (..., 3) in metres at t (...) seconds after the epoch."""
        return self._propagate(as_array(t, "t"))[0]

    def velocity_inertial(self, t: ArrayLike) -> FloatArray:
        """TEME velocity (..., 3) in m/s."""
        return self._propagate(as_array(t, "t"))[1]

    def earth_angle(self, t: ArrayLike) -> FloatArray:
        """GMST (radians) at t seconds after the epoch: the TEME -> Earth-fixed angle."""
        return _gmst_from_jd(self.epoch_jd + as_array(t, "t") / 86400.0)

    def position_earth_fixed(self, t: ArrayLike) -> FloatArray:
        """Earth-fixed (pseudo Earth-fixed, no polar motion) position (..., 3), metres."""
        tt = as_array(t, "t")
        return _rot_z(self.position_inertial(tt), -self.earth_angle(tt))

    def subsatellite_point(self, t: ArrayLike) -> FloatArray:
        """Geocentric latitude and longitude (..., 2), radians, below the satellite."""
        return latlon_from_xyz(self.position_earth_fixed(t))

    def ground_track(self, t: ArrayLike) -> FloatArray:
        """Sub-satellite points (..., 3) on the sphere of ``earth_radius``, Earth-fixed."""
        p = self.position_earth_fixed(t)
        return p * (self.earth_radius / np.linalg.norm(p, axis=-1, keepdims=True))
