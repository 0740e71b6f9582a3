"""A laser scanner with a rotating regular polygon mirror (Grabmaier (ITC), "Laser Scanning").

The geometry modelled: the beam lies in the mirror's plane of rotation (the across-track
plane, coordinates (y, z) with z up), the mirror is a regular polygon of n facets (3..20)
turning about its centre, and each facet reflects the beam like a plane mirror,
``r = b - 2 (b . n) n``. While the beam stays on one facet, turning the mirror by delta turns
the reflected beam by 2 delta (the deflection is twice the rotation); when the next facet
comes into the beam the reflected beam jumps back, so a polygon scanner draws parallel
scan lines in one direction (unlike the zigzag of an oscillating mirror).

The facet that the beam actually hits is computed from the polygon and the beam line
(Cyrus-Beck clipping of the line against the convex polygon): the entry point of the line
into the polygon is the reflection point, and the facet through it is the active facet. So
the reflection always lies on the facet hit, whatever the number of facets -- Grabmaier's
spreadsheet, which kept the facet index of the previous configuration, showed reflections
outside the facet after the number of facets changed.

Conventions: angles in radians, counter-clockwise positive; at rotation 0 the normal of
facet 0 points straight down (-z) and facet k's normal is turned by ``2 pi k / n`` from it;
``radius`` is the circumradius (centre to vertex), ``radius cos(pi / n)`` the apothem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import BoolArray, FloatArray
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import InputError

__all__ = [
    "BeamHit",
    "PolygonMirror",
    "beam_to_ground",
    "hit_mirror",
    "reflect",
]


MIN_FACETS, MAX_FACETS = 3, 20


@dataclass(frozen=True)
class PolygonMirror:
    """A regular polygon mirror in the (y, z) plane.

    Attributes
    ----------
    facets : int
        Number of facets, 3 to 20.
    radius : float
        Circumradius, metres.
    centre : tuple of float
        Centre (y, z), metres; the axis of rotation is perpendicular to the plane.

    Examples
    --------
    >>> from photogeom.remote_sensing import PolygonMirror
    >>> mirror = PolygonMirror(facets=4, radius=0.1)
    >>> round(mirror.apothem, 6), round(mirror.facet_angle, 6)
    (0.070711, 1.570796)
    >>> mirror.outline(0.0).round(6)
    array([[-0.070711, -0.070711],
           [ 0.070711, -0.070711],
           [ 0.070711,  0.070711],
           [-0.070711,  0.070711],
           [-0.070711, -0.070711]])
    """

    facets: int
    radius: float
    centre: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if int(self.facets) != self.facets or not MIN_FACETS <= self.facets <= MAX_FACETS:
            raise InputError(
                f"facets: expected an integer from {MIN_FACETS} to {MAX_FACETS}, "
                f"got {self.facets!r}"
            )
        as_positive(self.radius, "radius")
        as_array(self.centre, "centre", (2,))

    @property
    def apothem(self) -> float:
        """Distance from the centre to each facet, ``radius cos(pi / n)``, metres."""
        return float(self.radius * np.cos(np.pi / self.facets))

    @property
    def facet_angle(self) -> float:
        """Rotation from one facet to the next, ``2 pi / n`` radians."""
        return 2.0 * np.pi / self.facets

    def normal_angles(self, rotation: ArrayLike) -> FloatArray:
        """Directions (..., n) of the outward facet normals, radians from +y."""
        th = as_array(rotation, "rotation")
        k = np.arange(self.facets)
        return th[..., None] - np.pi / 2 + k * self.facet_angle

    def normals(self, rotation: ArrayLike) -> FloatArray:
        """Outward unit normals (..., n, 2) of the facets."""
        a = self.normal_angles(rotation)
        return np.stack([np.cos(a), np.sin(a)], axis=-1)

    def vertices(self, rotation: ArrayLike) -> FloatArray:
        """Vertices (..., n, 2): vertex k starts facet k (facet k runs from vertex k to
        vertex k + 1, counter-clockwise)."""
        a = self.normal_angles(rotation) - np.pi / self.facets
        c = np.asarray(self.centre, dtype=np.float64)
        return c + self.radius * np.stack([np.cos(a), np.sin(a)], axis=-1)

    def outline(self, rotation: float) -> FloatArray:
        """The closed outline (n + 1, 2) for drawing, metres."""
        v = self.vertices(rotation)
        return np.concatenate([v, v[:1]])


@dataclass(frozen=True)
class BeamHit:
    """Where the beam meets the mirror; arrays have the batch shape (...) of the rotation.

    Attributes
    ----------
    hit : ndarray of bool
        False where the beam line passes beside the mirror (the other fields are NaN / -1).
    facet : ndarray of int
        The active facet (0..n-1), -1 where there is no hit.
    point : ndarray, shape (..., 2)
        The reflection point, metres.
    position : ndarray
        Where the point lies along the facet, 0 at vertex k to 1 at vertex k + 1.
    normal : ndarray, shape (..., 2)
        Outward unit normal of the active facet.
    incidence : ndarray
        Angle between the reversed beam and the normal, radians (= angle of reflection).
    reflected : ndarray, shape (..., 2)
        Unit direction of the reflected beam.

    Examples
    --------
    >>> from photogeom.remote_sensing import PolygonMirror, hit_mirror
    >>> hit = hit_mirror(PolygonMirror(4, 0.1), 0.0, source=[-1.0, 0.0], direction=[1.0, 0.0])
    >>> bool(hit.hit), int(hit.facet), hit.point.round(6), hit.reflected.round(6) + 0.0
    (True, 3, array([-0.070711,  0.      ]), array([-1.,  0.]))
    """

    hit: BoolArray
    facet: NDArray[np.int64]
    point: FloatArray
    position: FloatArray
    normal: FloatArray
    incidence: FloatArray
    reflected: FloatArray


def reflect(direction: ArrayLike, normal: ArrayLike) -> FloatArray:
    """Mirror reflection ``b - 2 (b . n) n`` of directions (..., D) at unit normals (..., D).

    Examples
    --------
    >>> from photogeom.remote_sensing import reflect
    >>> reflect([1.0, -1.0], [0.0, 1.0])  # off a horizontal mirror
    array([1., 1.])
    """
    b = as_array(direction, "direction", (None,))
    n = as_array(normal, "normal", (None,), finite=False)
    return b - 2.0 * np.sum(b * n, axis=-1, keepdims=True) * n


def hit_mirror(
    mirror: PolygonMirror, rotation: ArrayLike, source: ArrayLike, direction: ArrayLike
) -> BeamHit:
    """Trace the beam from ``source`` along ``direction`` to the mirror and reflect it.

    Parameters
    ----------
    mirror : PolygonMirror
    rotation : array-like, shape (...)
        Mirror rotation angles, radians.
    source : array-like, shape (2,)
        Beam origin (y, z), metres, outside the mirror.
    direction : array-like, shape (2,)
        Beam direction (any length).

    Returns
    -------
    BeamHit

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import PolygonMirror, hit_mirror
    >>> mirror = PolygonMirror(6, 0.05)
    >>> hit = hit_mirror(mirror, np.radians([0.0, 10.0]), [0.0, 0.5], [0.0, -1.0])  # beam down
    >>> hit.facet, np.degrees(hit.incidence).round(3)
    (array([3, 3]), array([ 0., 10.]))
    """
    th = as_array(rotation, "rotation")
    S = as_array(source, "source", (2,))
    b = as_array(direction, "direction", (2,))
    if S.shape != (2,) or b.shape != (2,):
        raise InputError("source and direction: expected single 2-D vectors of shape (2,)")
    nb = float(np.hypot(*b))
    if nb == 0:
        raise InputError("direction: the beam direction is a zero vector")
    b = b / nb
    C = np.asarray(mirror.centre, dtype=np.float64)
    N = mirror.normals(th)  # (..., n, 2)
    a = mirror.apothem
    # Line X = S + lam b against the half-planes n_k . (X - C) <= a (Cyrus-Beck).
    den = N @ b  # (..., n)
    num = a - N @ (S - C)
    if np.any(np.all(num >= 0, axis=-1)):
        raise InputError("source: the beam source lies inside the mirror")
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = num / den
    entering = den < 0
    leaving = den > 0
    outside_parallel = (den == 0) & (num < 0)
    lam_in = np.where(entering, lam, -np.inf)
    facet = np.argmax(lam_in, axis=-1)
    lam_entry = np.take_along_axis(lam_in, facet[..., None], axis=-1)[..., 0]
    lam_exit = np.min(np.where(leaving, lam, np.inf), axis=-1)
    hit = (lam_entry <= lam_exit) & (lam_entry > 0) & ~np.any(outside_parallel, axis=-1)
    point = S + np.where(hit, lam_entry, np.nan)[..., None] * b
    normal = np.take_along_axis(N, facet[..., None, None], axis=-2)[..., 0, :]
    normal = np.where(hit[..., None], normal, np.nan)
    V = mirror.vertices(th)
    n = mirror.facets
    v0 = np.take_along_axis(V, facet[..., None, None], axis=-2)[..., 0, :]
    v1 = np.take_along_axis(V, ((facet + 1) % n)[..., None, None], axis=-2)[..., 0, :]
    edge = v1 - v0
    position = np.sum((point - v0) * edge, axis=-1) / np.sum(edge * edge, axis=-1)
    cos_inc = np.clip(-(normal @ b), -1.0, 1.0)
    return BeamHit(
        hit=hit,
        facet=np.where(hit, facet, -1),
        point=point,
        position=position,
        normal=normal,
        incidence=np.arccos(cos_inc),
        reflected=b - 2.0 * (normal @ b)[..., None] * normal,
    )


def beam_to_ground(beam: BeamHit, ground_height: float) -> tuple[FloatArray, BoolArray]:
    """Where the reflected beams meet the ground line ``z = ground_height``.

    Returns
    -------
    points : ndarray, shape (..., 2)
        Ground points (y, z), metres; NaN where the beam misses the mirror or the reflected
        beam does not go down to the ground.
    hit : ndarray of bool, shape (...)
        The per-beam status.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import PolygonMirror, beam_to_ground, hit_mirror
    >>> mirror = PolygonMirror(6, 0.05)
    >>> hit = hit_mirror(mirror, np.radians([0.0, 10.0]), [-1.0, 0.0], [1.0, 0.0])  # beam along +y
    >>> ground, ok = beam_to_ground(hit, ground_height=-500.0)
    >>> ground.round(3), ok  # at 10 degrees the beam is reflected upwards
    (array([[-288.725, -500.   ],
           [     nan,      nan]]), array([ True, False]))
    """
    z = float(as_array(ground_height, "ground_height"))
    P, r = beam.point, beam.reflected
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = (z - P[..., 1]) / r[..., 1]
        ok = beam.hit & (r[..., 1] < 0) & (lam > 0)
    pts = P + np.where(ok, lam, np.nan)[..., None] * r
    return pts, ok
