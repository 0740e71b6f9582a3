"""Geodetic, geocentric (ECEF) and local east-north-up coordinates on an ellipsoid.

Units: radians and metres, always. Geodetic coordinates are arrays of shape (..., 3) holding
(latitude, longitude, ellipsoidal height); geocentric (earth-centred, earth-fixed) and local
coordinates are (..., 3) arrays (X, Y, Z) and (east, north, up). Every function is batched
over the leading dimensions, and the local origin broadcasts against the points.

Grabmaier's ITC sheet "Local and global coordinates" draws a spherical globe with the
geocentric axes, the local meridian and the axes of a local Cartesian system on the surface;
here the same relations hold on an ellipsoid of revolution (WGS84 by default;
:meth:`Ellipsoid.sphere` for his globe).

ECEF -> geodetic uses the closed form of Vermeille (2004), "Computing geodetic coordinates
from geocentric coordinates", J. Geodesy 78:94-95 (no iteration, exact to rounding for every
point outside the evolute of the meridian ellipse, i.e. farther than about 43 km from the
earth's centre for WGS84).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "SPHERE_RADIUS",
    "WGS84",
    "Ellipsoid",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "enu_rotation",
    "enu_to_ecef",
    "enu_to_geodetic",
    "geodetic_to_ecef",
    "geodetic_to_enu",
]


#: Radius of the sphere of equal volume to WGS84 (metres), the default globe.
SPHERE_RADIUS = 6_371_000.8


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid of revolution about the Z axis.

    Attributes
    ----------
    semi_major_axis : float
        a, metres.
    flattening : float
        f = (a - b) / a, dimensionless, 0 <= f < 1 (0: a sphere of radius a).
    name : str

    Examples
    --------
    >>> from photogeom.geodesy import WGS84, Ellipsoid
    >>> round(WGS84.semi_minor_axis, 4), round(WGS84.eccentricity_squared, 12)
    (6356752.3142, 0.00669437999)
    >>> Ellipsoid.sphere(1000.0).meridian(3).round(6) + 0.0
    array([[    0., -1000.],
           [ 1000.,     0.],
           [    0.,  1000.]])
    """

    semi_major_axis: float
    flattening: float
    name: str = ""

    def __post_init__(self) -> None:
        try:
            a = float(self.semi_major_axis)
            f = float(self.flattening)
        except (TypeError, ValueError):
            raise InputError(
                "Ellipsoid: semi_major_axis and flattening must be numbers, got "
                f"{self.semi_major_axis!r} and {self.flattening!r}"
            ) from None
        if not (np.isfinite(a) and a > 0):
            raise InputError(f"semi_major_axis: must be a positive length in metres, got {a!r}")
        if not (np.isfinite(f) and 0.0 <= f < 1.0):
            raise InputError(f"flattening: must lie in [0, 1), got {f!r}")
        object.__setattr__(self, "semi_major_axis", a)
        object.__setattr__(self, "flattening", f)

    @classmethod
    def sphere(cls, radius: float = SPHERE_RADIUS) -> Ellipsoid:
        """A sphere of ``radius`` metres (flattening 0)."""
        return cls(radius, 0.0, f"sphere R={radius:g} m")

    @property
    def semi_minor_axis(self) -> float:
        """b = a (1 - f), metres."""
        return self.semi_major_axis * (1.0 - self.flattening)

    @property
    def eccentricity_squared(self) -> float:
        """e^2 = f (2 - f), dimensionless."""
        return self.flattening * (2.0 - self.flattening)

    def meridian(self, n: int = 181) -> FloatArray:
        """The meridian ellipse in its plane, shape (n, 2): (distance from axis, Z) in metres.

        Runs from the south pole to the north pole through the equator on the positive side.
        """
        if not (isinstance(n, int | np.integer) and n >= 2):
            raise InputError(f"n: expected an integer of at least 2 points, got {n!r}")
        beta = np.linspace(-np.pi / 2, np.pi / 2, int(n))
        return np.stack(
            [self.semi_major_axis * np.cos(beta), self.semi_minor_axis * np.sin(beta)], -1
        )


#: The World Geodetic System 1984 ellipsoid (NIMA TR8350.2).
WGS84 = Ellipsoid(6_378_137.0, 1.0 / 298.257223563, "WGS84")


def _check_ellipsoid(ellipsoid: object) -> Ellipsoid:
    if not isinstance(ellipsoid, Ellipsoid):
        raise InputError(f"ellipsoid: expected an Ellipsoid, got {type(ellipsoid).__name__}")
    return ellipsoid


def _geodetic(value: ArrayLike, name: str, trailing: tuple[int | None, ...] = (3,)) -> FloatArray:
    """Geodetic coordinates (..., 3) (or ``trailing``), latitude within +-pi/2 radians."""
    arr = as_array(value, name, trailing)
    if np.any(np.abs(arr[..., 0]) > np.pi / 2 + 1e-12):
        bad = np.abs(arr[..., 0]).max()
        raise InputError(f"{name}: latitude must lie in [-pi/2, pi/2] rad, got {bad:.6g}")
    return arr


def _broadcast(points: FloatArray, name: str, origin: FloatArray) -> tuple[int, ...]:
    """The common shape of points and origin, or an InputError naming both shapes."""
    try:
        return np.broadcast_shapes(points.shape, origin.shape)
    except ValueError:
        raise InputError(
            f"{name} and origin: shapes {points.shape} and {origin.shape} do not broadcast"
        ) from None


def geodetic_to_ecef(geodetic: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Geodetic (latitude, longitude, height) to geocentric X, Y, Z.

    Parameters
    ----------
    geodetic : array-like, shape (..., 3)
        Latitude and longitude in radians, ellipsoidal height in metres.
    ellipsoid : Ellipsoid

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF coordinates in metres.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.geodesy import geodetic_to_ecef
    >>> geodetic_to_ecef([0.0, 0.0, 0.0])  # on the equator at Greenwich: X = a
    array([6378137.,       0.,       0.])
    >>> geodetic_to_ecef([np.pi / 2, 0.0, 100.0]).round(4) + 0.0  # the north pole, 100 m up
    array([      0.    ,       0.    , 6356852.3142])
    """
    ell = _check_ellipsoid(ellipsoid)
    g = _geodetic(geodetic, "geodetic")
    lat, lon, h = g[..., 0], g[..., 1], g[..., 2]
    e2 = ell.eccentricity_squared
    sin_lat = np.sin(lat)
    cos_lat = np.cos(lat)
    # Prime-vertical radius of curvature N = a / sqrt(1 - e^2 sin^2(lat)).
    n = ell.semi_major_axis / np.sqrt(1.0 - e2 * sin_lat * sin_lat)
    rho = (n + h) * cos_lat
    out = np.empty(g.shape)
    out[..., 0] = rho * np.cos(lon)
    out[..., 1] = rho * np.sin(lon)
    out[..., 2] = (n * (1.0 - e2) + h) * sin_lat
    return out


def ecef_to_geodetic(ecef: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Geocentric X, Y, Z to geodetic (latitude, longitude, height), closed form.

    Parameters
    ----------
    ecef : array-like, shape (..., 3)
        Metres.
    ellipsoid : Ellipsoid

    Returns
    -------
    ndarray, shape (..., 3)
        Latitude and longitude in radians (longitude in (-pi, pi]), height in metres.

    Raises
    ------
    DegenerateConfigurationError
        For a point inside the evolute of the meridian ellipse (within about 43 km of the
        centre for WGS84; only the centre itself for a sphere), where the geodetic
        coordinates are not unique.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.geodesy import ecef_to_geodetic, geodetic_to_ecef
    >>> enschede = np.array([np.radians(52.22), np.radians(6.89), 40.0])
    >>> back = ecef_to_geodetic(geodetic_to_ecef(enschede))
    >>> np.degrees(back[:2]).round(9), round(float(back[2]), 6)
    (array([52.22,  6.89]), 40.0)
    """
    ell = _check_ellipsoid(ellipsoid)
    xyz = as_array(ecef, "ecef", (3,))
    a = ell.semi_major_axis
    e2 = ell.eccentricity_squared
    e4 = e2 * e2
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    rho2 = x * x + y * y
    rho = np.sqrt(rho2)
    # Vermeille (2004), eqs. for p, q, r, s, t, u, v, w, k, D.
    p = rho2 / (a * a)
    q = (1.0 - e2) / (a * a) * z * z
    r = (p + q - e4) / 6.0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = e4 * p * q / (4.0 * r * r * r)
        inside = ~(r > 0) | ~(s * (2.0 + s) >= 0) | ((p + q) == 0)
        if np.any(inside):
            count = int(np.count_nonzero(inside))
            raise DegenerateConfigurationError(
                f"ecef: {count} point(s) lie inside the evolute of the meridian ellipse "
                f"(within about {a * e2 / 1000:.0f} km of the centre), where geodetic "
                "coordinates are not unique"
            )
    t = np.cbrt(1.0 + s + np.sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = np.sqrt(u * u + e4 * q)
    w = e2 * (u + v - q) / (2.0 * v)
    k = np.sqrt(u + v + w * w) - w
    d = k * rho / (k + e2)
    dz = np.sqrt(d * d + z * z)
    out = np.empty(xyz.shape)
    out[..., 0] = 2.0 * np.arctan2(z, d + dz)
    out[..., 1] = np.arctan2(y, x)
    out[..., 2] = (k + e2 - 1.0) / k * dz
    return out


def enu_rotation(origin: ArrayLike) -> FloatArray:
    """The rotation from ECEF to local east-north-up axes at ``origin``.

    Parameters
    ----------
    origin : array-like, shape (..., 2) or (..., 3)
        Latitude and longitude of the local origin in radians (a third column, the height,
        is ignored: the axes depend on the direction of the normal only).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        M whose rows are the unit vectors east, north and up in ECEF, so that
        ``enu = M @ (X - X_origin)``.

    Examples
    --------
    >>> from photogeom.geodesy import enu_rotation
    >>> enu_rotation([0.0, 0.0]).round(12) + 0.0  # rows: east, north, up at (0, 0)
    array([[0., 1., 0.],
           [0., 0., 1.],
           [1., 0., 0.]])
    """
    o = as_array(origin, "origin", (None,))
    if o.shape[-1] not in (2, 3):
        raise InputError(f"origin: expected an array of shape (..., 2) or (..., 3), got {o.shape}")
    o = _geodetic(o, "origin", (None,))
    lat, lon = o[..., 0], o[..., 1]
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    zero = np.zeros_like(lat)
    return np.stack(
        [
            np.stack([-so, co, zero], -1),
            np.stack([-sl * co, -sl * so, cl], -1),
            np.stack([cl * co, cl * so, sl], -1),
        ],
        -2,
    )


def ecef_to_enu(ecef: ArrayLike, origin: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """ECEF points to east, north, up about a geodetic origin.

    Parameters
    ----------
    ecef : array-like, shape (..., 3)
        Metres.
    origin : array-like, shape (..., 3)
        Latitude, longitude (radians) and height (metres) of the local origin; broadcasts
        against ``ecef``.
    ellipsoid : Ellipsoid

    Returns
    -------
    ndarray, shape (..., 3)
        East, north, up in metres.

    Examples
    --------
    >>> from photogeom.geodesy import WGS84, ecef_to_enu
    >>> a = WGS84.semi_major_axis
    >>> ecef_to_enu([a + 10.0, 5.0, 2.0], [0.0, 0.0, 0.0]).round(9) + 0.0  # east 5, north 2, up 10
    array([ 5.,  2., 10.])
    """
    xyz = as_array(ecef, "ecef", (3,))
    o = _geodetic(origin, "origin")
    _broadcast(xyz, "ecef", o)
    m = enu_rotation(o)
    d = xyz - geodetic_to_ecef(o, ellipsoid)
    return np.einsum("...ij,...j->...i", m, d)


def enu_to_ecef(enu: ArrayLike, origin: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Local east, north, up (metres, shape (..., 3)) about ``origin`` to ECEF metres.

    Examples
    --------
    >>> from photogeom.geodesy import enu_to_ecef
    >>> enu_to_ecef([5.0, 2.0, 10.0], [0.0, 0.0, 0.0]).round(6)
    array([6.378147e+06, 5.000000e+00, 2.000000e+00])
    """
    local = as_array(enu, "enu", (3,))
    o = _geodetic(origin, "origin")
    _broadcast(local, "enu", o)
    m = enu_rotation(o)
    return geodetic_to_ecef(o, ellipsoid) + np.einsum("...ji,...j->...i", m, local)


def geodetic_to_enu(
    geodetic: ArrayLike, origin: ArrayLike, ellipsoid: Ellipsoid = WGS84
) -> FloatArray:
    """Geodetic points to local east, north, up about ``origin``.

    Parameters
    ----------
    geodetic : array-like, shape (..., 3)
        Latitude, longitude (radians), height (metres) of the points.
    origin : array-like, shape (..., 3)
        The local origin, same units; broadcasts against ``geodetic``.
    ellipsoid : Ellipsoid

    Returns
    -------
    ndarray, shape (..., 3)
        East, north, up in metres.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.geodesy import geodetic_to_enu
    >>> origin = [np.radians(52.0), np.radians(6.0), 0.0]
    >>> geodetic_to_enu([np.radians(52.0), np.radians(6.0), 25.0], origin).round(9) + 0.0
    array([ 0.,  0., 25.])
    """
    ell = _check_ellipsoid(ellipsoid)
    g = _geodetic(geodetic, "geodetic")
    o = _geodetic(origin, "origin")
    shape = _broadcast(g, "geodetic", o)
    if o.ndim == 1:
        # One origin (the usual case): blocks of points small enough for the temporaries
        # to stay in cache, about twice as fast for a million points.
        flat = g.reshape(-1, 3)
        out = np.empty(flat.shape)
        for k in range(0, len(flat), _BLOCK):
            out[k : k + _BLOCK] = _enu_block(flat[k : k + _BLOCK], o, ell)
        return out.reshape(shape)
    g, o = np.broadcast_to(g, shape), np.broadcast_to(o, shape)
    return _enu_block(g, o, ell)


#: Points per block in :func:`geodetic_to_enu`.
_BLOCK = 16384


def _enu_block(g: FloatArray, o: FloatArray, ell: Ellipsoid) -> FloatArray:
    """geodetic_to_enu without checks; ``o`` broadcasts against ``g`` (both (..., 3))."""
    a, e2 = ell.semi_major_axis, ell.eccentricity_squared
    lat0, lon0, h0 = o[..., 0], o[..., 1], o[..., 2]
    sl0, cl0 = np.sin(lat0), np.cos(lat0)
    n0 = a / np.sqrt(1.0 - e2 * sl0 * sl0)
    rho0 = (n0 + h0) * cl0
    z0 = (n0 * (1.0 - e2) + h0) * sl0
    # The ECEF difference rotated into east-north-up without forming ECEF: with
    # dlon = lon - lon0, a point's ECEF coordinates seen in the meridian plane of the origin
    # are (rho cos dlon, rho sin dlon, z), so east = rho sin dlon; then north and up rotate
    # (rho cos dlon - rho0, z - z0) by the origin's latitude. Four trigonometric calls a
    # point and no (..., 3, 3) temporaries.
    lat, dlon, h = g[..., 0], g[..., 1] - lon0, g[..., 2]
    sl, cl = np.sin(lat), np.cos(lat)
    n = a / np.sqrt(1.0 - e2 * sl * sl)
    rho = (n + h) * cl
    dz = (n * (1.0 - e2) + h) * sl - z0
    t = rho * np.cos(dlon) - rho0
    out = np.empty(g.shape)
    out[..., 0] = rho * np.sin(dlon)
    out[..., 1] = cl0 * dz - sl0 * t
    out[..., 2] = cl0 * t + sl0 * dz
    return out


def enu_to_geodetic(enu: ArrayLike, origin: ArrayLike, ellipsoid: Ellipsoid = WGS84) -> FloatArray:
    """Local east, north, up (metres, (..., 3)) about ``origin`` to geodetic (rad, rad, m).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.geodesy import enu_to_geodetic
    >>> origin = [np.radians(52.0), np.radians(6.0), 0.0]
    >>> lat, lon, h = enu_to_geodetic([0.0, 0.0, 25.0], origin)
    >>> round(float(np.degrees(lat)), 9), round(float(np.degrees(lon)), 9), round(float(h), 6)
    (52.0, 6.0, 25.0)
    """
    return ecef_to_geodetic(enu_to_ecef(enu, origin, ellipsoid), ellipsoid)
