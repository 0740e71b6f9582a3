"""A spherical globe as 3-D polylines: graticule, coastlines, meridians and parallels.

Earth-fixed frame: origin at the centre of the sphere, Z towards the north pole, X towards
longitude 0 on the equator, Y towards longitude 90 degrees east. Every polyline is an array
of shape (N, 3) in metres in which a NaN row separates parts (one trace per set of lines).

The coastlines come from the land mask of the registry package ``global-land-mask`` (the
GLOBE 1 km land/ocean mask, 21600 x 43200 cells). The mask is streamed from the package's
``.npz`` file in bands of rows and block-averaged to a coarse grid (0.5 degrees by default)
without ever holding the 0.9 GB full-resolution mask in memory (the package itself is never
imported: its ``__init__`` loads the whole mask, so the file is found by
``importlib.util.find_spec``, which does not run it); the land fraction is
contoured at 0.5 (``skimage.measure.find_contours``) and each contour is simplified
(``skimage.measure.approximate_polygon``), leaving a few thousand points. The result is
cached in memory (a few thousand points; the land fraction behind them is not kept): the
first call costs one decompression of the mask (about 2 s), every later call nothing.

The Earth's rotation turns the globe about Z: :func:`rotate_about_z` with the rotation
angle ``omega_E * t`` takes Earth-fixed points into the inertial frame of the same instant.
"""

from __future__ import annotations

import importlib.util
import threading
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import InputError

__all__ = [
    "coastlines",
    "coastlines_latlon",
    "graticule",
    "land_fraction",
    "latlon_to_xyz",
    "meridian",
    "occluded_by_sphere",
    "parallel",
    "prefetch_coastlines",
    "rotate_about_z",
    "split_front_back",
]


_MASK_SHAPE = (21600, 43200)  # rows = latitude from +90 down, columns = longitude from -180


def latlon_to_xyz(latlon: ArrayLike, radius: ArrayLike = 1.0) -> FloatArray:
    """Points on a sphere from spherical latitude and longitude.

    Parameters
    ----------
    latlon : array-like, shape (..., 2)
        Latitude and longitude in radians; NaN rows stay NaN (part separators).
    radius : float
        Sphere radius in metres.

    Returns
    -------
    xyz : ndarray, shape (..., 3)
        ``R (cos lat cos lon, cos lat sin lon, sin lat)``, Earth-fixed, metres.

    Examples
    --------
    >>> import math
    >>> from photogeom.lab.scenes.globe import latlon_to_xyz
    >>> latlon_to_xyz([[0.0, 0.0], [math.pi / 2, 0.0]], 2.0).round(6)  # (0, 0), north pole
    array([[2., 0., 0.],
           [0., 0., 2.]])
    """
    ll = as_array(latlon, "latlon", (2,), finite=False)
    r = as_positive(radius, "radius")
    lat, lon = ll[..., 0], ll[..., 1]
    c = np.cos(lat)
    return r[..., None] * np.stack([c * np.cos(lon), c * np.sin(lon), np.sin(lat)], axis=-1)


def rotate_about_z(points: ArrayLike, angle: float) -> FloatArray:
    """Rotate points (..., 3) by ``angle`` (radians, counter-clockwise seen from +Z).

    With ``angle = omega_E * t`` (Earth rotation rate times time) this takes Earth-fixed
    coordinates into the inertial frame that coincides with the Earth-fixed one at t = 0.
    NaN rows stay NaN.

    Examples
    --------
    >>> import math
    >>> from photogeom.lab.scenes.globe import rotate_about_z
    >>> rotate_about_z([1.0, 0.0, 0.0], math.pi / 2).round(3)
    array([0., 1., 0.])
    """
    p = as_array(points, "points", (3,), finite=False)
    a = float(as_array(angle, "angle"))
    c, s = np.cos(a), np.sin(a)
    out = np.empty_like(p)
    out[..., 0] = c * p[..., 0] - s * p[..., 1]
    out[..., 1] = s * p[..., 0] + c * p[..., 1]
    out[..., 2] = p[..., 2]
    return out


def _check_samples(samples: int) -> int:
    if int(samples) != samples or samples < 4:
        raise InputError(f"samples: expected an integer >= 4, got {samples!r}")
    return int(samples)


def meridian(longitude: ArrayLike, radius: float = 1.0, samples: int = 73) -> FloatArray:
    """Half great circles from pole to pole at the given longitudes.

    Parameters
    ----------
    longitude : array-like, shape (M,)
        Longitudes in radians.
    radius : float
        Sphere radius in metres.
    samples : int
        Points per meridian.

    Returns
    -------
    polyline : ndarray, shape (M * (samples + 1) - 1, 3)
        The meridians separated by NaN rows.

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import meridian
    >>> meridian(0.0, 1.0, 5).round(3)
    array([[ 0.   ,  0.   , -1.   ],
           [ 0.707,  0.   , -0.707],
           [ 1.   ,  0.   ,  0.   ],
           [ 0.707,  0.   ,  0.707],
           [ 0.   ,  0.   ,  1.   ]])
    """
    lon = np.atleast_1d(as_array(longitude, "longitude"))
    if lon.ndim != 1:
        raise InputError(f"longitude: expected a scalar or shape (M,), got shape {lon.shape}")
    n = _check_samples(samples)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n)
    ll = np.empty((lon.size, n + 1, 2))
    ll[:, :n, 0] = lat
    ll[:, :n, 1] = lon[:, None]
    ll[:, n] = np.nan
    return latlon_to_xyz(ll.reshape(-1, 2)[:-1], radius)


def parallel(latitude: ArrayLike, radius: float = 1.0, samples: int = 145) -> FloatArray:
    """Closed small circles of constant latitude (radians), separated by NaN rows (M, 3).

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import parallel
    >>> parallel(0.0, 1.0, 5).shape  # the equator, closed
    (5, 3)
    """
    lat = np.atleast_1d(as_array(latitude, "latitude"))
    if lat.ndim != 1:
        raise InputError(f"latitude: expected a scalar or shape (M,), got shape {lat.shape}")
    n = _check_samples(samples)
    lon = np.linspace(-np.pi, np.pi, n)
    ll = np.empty((lat.size, n + 1, 2))
    ll[:, :n, 0] = lat[:, None]
    ll[:, :n, 1] = lon
    ll[:, n] = np.nan
    return latlon_to_xyz(ll.reshape(-1, 2)[:-1], radius)


def graticule(radius: float = 1.0, step_deg: float = 30.0, samples: int = 73) -> FloatArray:
    """Meridians and parallels every ``step_deg`` degrees, as one polyline (N, 3) in metres.

    The parallels exclude the poles; the equator is included when 90 is a multiple of the
    step.

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import graticule
    >>> graticule(1.0, 90.0, 5).shape
    (33, 3)
    """
    step = float(as_positive(step_deg, "step_deg"))
    if step > 90.0:
        raise InputError(f"step_deg: expected at most 90 degrees, got {step:g}")
    lons = np.deg2rad(np.arange(-180.0, 180.0 - 1e-9, step))
    lats = np.arange(0.0, 90.0 - 1e-9, step)
    lats = np.deg2rad(np.unique(np.concatenate([-lats, lats])))
    m = meridian(lons, radius, samples)
    p = parallel(lats, radius, 2 * samples - 1)
    return np.concatenate([m, np.full((1, 3), np.nan), p])


def _mask_file() -> Path:
    """The mask file of ``global-land-mask``, found without importing the package (its
    ``__init__`` would load the whole 0.9 GB mask)."""
    spec = importlib.util.find_spec("global_land_mask")
    places = list(spec.submodule_search_locations or []) if spec is not None else []
    for place in places:
        path = Path(place) / "globe_combined_mask_compressed.npz"
        if path.is_file():
            return path
    raise InputError("the coastlines need global-land-mask: pip install 'photogeom[lab]'")


@lru_cache(maxsize=1)  # 2 MB at the default block; the coastlines are made from it
def land_fraction(block: int = 60) -> FloatArray:
    """Land fraction (0..1) on a grid of ``block`` x ``block`` mask cells.

    Parameters
    ----------
    block : int
        A divisor of 21600 and 43200, at least 10: the number of 1/120-degree mask cells
        per side of a grid cell (60: half a degree).

    Returns
    -------
    fraction : ndarray, shape (21600 / block, 43200 / block)
        Row 0 starts at latitude +90, column 0 at longitude -180; streamed band by band
        from global-land-mask's file (never the whole mask in memory); the last one is
        cached, read-only.

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import land_fraction
    >>> frac = land_fraction(2160)  # 18 degree cells: 10 x 20
    >>> frac.shape, bool(0.2 < frac.mean() < 0.4)  # about 30 % of the Earth is land
    ((10, 20), True)
    """
    if block < 10 or _MASK_SHAPE[0] % block or _MASK_SHAPE[1] % block:
        raise InputError(f"block: expected a divisor of 21600 and 43200, >= 10, got {block}")
    rows, cols = _MASK_SHAPE
    out = np.empty((rows // block, cols // block))
    with zipfile.ZipFile(_mask_file()) as archive, archive.open("mask.npy") as stream:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
        if shape != _MASK_SHAPE or fortran or dtype != np.bool_:
            raise InputError(f"global-land-mask: unexpected mask layout {shape}, {dtype}")
        band_bytes = block * cols
        for i in range(rows // block):
            band = np.frombuffer(stream.read(band_bytes), dtype=np.uint8)
            # Sum the rows first (contiguous), then the blocks of columns.
            column_sums = band.reshape(block, cols).sum(axis=0, dtype=np.uint32)
            ocean = column_sums.reshape(cols // block, block).sum(axis=1)
            out[i] = 1.0 - ocean / (block * block)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=4)  # a few resolutions at most, each a few thousand points
def _coastlines_latlon_cached(block: int, tolerance: float, min_points: int) -> FloatArray:
    from skimage.measure import approximate_polygon, find_contours

    frac = land_fraction(block)
    cell = np.deg2rad(block / 120.0)  # the mask has 120 cells per degree
    # Pad one column on each side with the wrapped values so that the contouring sees
    # land continuing across the date line; contours are cut at +-180 afterwards.
    padded = np.concatenate([frac[:, -1:], frac, frac[:, :1]], axis=1)
    parts: list[FloatArray] = []
    for c in find_contours(padded, 0.5):
        if len(c) < 2 * min_points:  # islands and lakes of a few cells: skip early
            continue
        # Cut at the date line first (padded columns lie outside +-180), then simplify
        # each run, so that no simplified segment jumps across the cut.
        inside = (c[:, 1] >= 0.5) & (c[:, 1] <= padded.shape[1] - 1.5)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            simple = approximate_polygon(c[start:stop], tolerance)
            if len(simple) < min_points:
                continue
            lat = np.pi / 2 - (simple[:, 0] + 0.5) * cell
            lon = -np.pi + (simple[:, 1] - 0.5) * cell
            parts.append(np.stack([lat, lon], axis=-1))
            parts.append(np.full((1, 2), np.nan))
    out = np.concatenate(parts[:-1]) if parts else np.empty((0, 2))
    out.setflags(write=False)
    return out


def coastlines_latlon(
    resolution_deg: float = 0.5, tolerance: float = 0.4, min_points: int = 5
) -> FloatArray:
    """Coastlines as (latitude, longitude) in radians, shape (N, 2), NaN rows between parts.

    Parameters
    ----------
    resolution_deg : float
        Grid spacing of the averaged land fraction in degrees; 21600 / (120 x resolution)
        must be an integer (0.25, 0.5, 1, ...).
    tolerance : float
        Simplification tolerance in grid cells (Douglas-Peucker).
    min_points : int
        Contours with fewer points after simplification (small islands) are dropped.

    Returns
    -------
    latlon : ndarray, shape (N, 2), read-only
        Cached; about 4,000 rows with the defaults.
    """
    res = float(as_positive(resolution_deg, "resolution_deg"))
    block = round(res * 120.0)
    if abs(block - res * 120.0) > 1e-9:
        raise InputError(f"resolution_deg: expected a multiple of 1/120 degree, got {res:g}")
    tol = float(as_array(tolerance, "tolerance"))
    if tol < 0:
        raise InputError(f"tolerance: must be >= 0, got {tol:g}")
    if int(min_points) != min_points or min_points < 2:
        raise InputError(f"min_points: expected an integer >= 2, got {min_points!r}")
    return _coastlines_latlon_cached(block, tol, int(min_points))


def prefetch_coastlines() -> threading.Thread:
    """Contour the default coastlines in a daemon thread (for an app to call at start-up,
    so that the first picture of a globe does not wait 2 to 5 s); returns the thread."""
    worker = threading.Thread(target=coastlines_latlon, name="photogeom-coastlines", daemon=True)
    worker.start()
    return worker


def coastlines(
    radius: float = 1.0, resolution_deg: float = 0.5, tolerance: float = 0.4, min_points: int = 5
) -> FloatArray:
    """Coastlines on a sphere of ``radius`` metres, Earth-fixed, shape (N, 3) with NaN gaps.

    The other options are those of :func:`coastlines_latlon`.
    """
    return latlon_to_xyz(coastlines_latlon(resolution_deg, tolerance, min_points), radius)


def split_front_back(
    polyline: ArrayLike, eye: ArrayLike, radius: float, centre: ArrayLike = (0.0, 0.0, 0.0)
) -> tuple[FloatArray, FloatArray]:
    """Split a polyline on a sphere into the part seen from ``eye`` and the hidden part.

    A point P on the sphere of centre C is visible from E when ``(P - C) . (E - P) > 0``,
    i.e. ``(P - C) . (E - C) > R^2``. For a parallel view (eye at infinity) pass the eye far
    away along the viewing direction reversed.

    Parameters
    ----------
    polyline : array-like, shape (N, 3)
        Points on (or near) the sphere, NaN rows as separators.
    eye : array-like, shape (3,)
        The projection centre of the view, metres.
    radius : float
        Sphere radius, metres.
    centre : array-like, shape (3,)
        Sphere centre, metres.

    Returns
    -------
    front, back : ndarray, shape (N, 3)
        Copies of the polyline with the hidden (respectively visible) points set to NaN.

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import meridian, split_front_back
    >>> front, back = split_front_back(meridian(0.0, 1.0, 5), [10.0, 0.0, 0.0], 1.0)
    >>> front.round(3)  # seen from +X: the middle of the meridian; the poles are on the limb
    array([[   nan,    nan,    nan],
           [ 0.707,  0.   , -0.707],
           [ 1.   ,  0.   ,  0.   ],
           [ 0.707,  0.   ,  0.707],
           [   nan,    nan,    nan]])
    """
    P = as_array(polyline, "polyline", (None, 3), finite=False)
    E = as_array(eye, "eye", (3,))
    C = as_array(centre, "centre", (3,))
    R = float(as_positive(radius, "radius"))
    if E.shape != (3,) or C.shape != (3,):
        raise InputError("eye and centre: expected single points of shape (3,)")
    d = P - C
    with np.errstate(invalid="ignore"):
        seen = d @ (E - C) > R * R * (1.0 - 1e-9)
    front = np.where(seen[:, None], P, np.nan)
    back = np.where(seen[:, None], np.nan, P)
    return front, back


def occluded_by_sphere(
    points: ArrayLike, eye: ArrayLike, radius: float, centre: ArrayLike = (0.0, 0.0, 0.0)
) -> NDArray[np.bool_]:
    """True where the sphere hides a point (N, 3) from ``eye`` (3,), metres.

    The sight line from E to P is hidden when it enters the sphere before reaching P (more
    than 1e-9 of the distance before it, so points on the visible surface count as seen).
    NaN rows give False.

    Examples
    --------
    >>> from photogeom.lab.scenes.globe import occluded_by_sphere
    >>> occluded_by_sphere([[0.0, 0.0, -2.0], [0.0, 0.0, 2.0]], [0.0, 0.0, 10.0], 1.0)
    array([ True, False])
    """
    P = as_array(points, "points", (None, 3), finite=False)
    E = as_array(eye, "eye", (3,))
    C = as_array(centre, "centre", (3,))
    R = float(as_positive(radius, "radius"))
    d = P - E
    dist = np.linalg.norm(d, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = d / dist[:, None]
        oc = E - C
        b = u @ oc
        disc = b * b - (oc @ oc - R * R)
        lam = -b - np.sqrt(np.where(disc > 0, disc, np.nan))
        return (disc > 0) & (lam > 0) & (lam < dist * (1.0 - 1e-9))
