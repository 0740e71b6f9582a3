"""The axes of the statistics panels of sheet "parallelogram", steady while a key is held.

The lab only moves the traces of a frame whose axes and structure equal the last frame's
(its fast path, ``Plotly.animate`` of the changed traces); a frame whose axis ranges
moved redraws the axes and the data of every panel. Frames are stateless (any worker
answers any request), so a range must be a function of the parameter values. The ranges
of the focal lengths' histogram and of the projection centres' cloud are therefore not
taken from the spread at the camera's present azimuth, which goes to infinity whenever a
pair of sides turns parallel to the image plane (van den Heuvel (1997), eq. (19) loses
c), but from the **least-squares optimum averaged over the azimuths**: the refinement's
covariance at the truth (``(A^T A)^-1`` of the resection, :func:`resection_covariances`)
at 72 azimuths, 5 degrees apart, for the present tilt, distance, focal length and shape.
The optimum knows the object points, so it hardly depends on the azimuth (14.3 to 16.0 px
for c in the default view) and stays finite where the direct solution does not: the
direct solution's cloud fits the axes at most azimuths and visibly grows out of them
towards 0, 90, 180 and -90 degrees.

None of this depends on the camera's azimuth or roll (the noise is isotropic, so the
optimum does not turn with the roll: it is computed at roll 0) or on the noise seed, and
sigma only scales it: a key held on any of them keeps every range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from photogeom._typing import FloatArray
from photogeom.lab.sheets._parallelogram_model import resection_covariances
from photogeom.lab.sheets._parallelogram_scene import parallelogram_corners
from photogeom.lab.sheets.base import ParamValue

__all__ = [
    "AZIMUTHS_DEG",
    "ROOM",
    "OptimumSpread",
    "nice_ceil",
    "optimum_spread",
    "rotations_at_azimuths",
]

#: The azimuths (degrees) over which the optimum's spread is averaged.
AZIMUTHS_DEG = tuple(float(a) for a in range(-180, 180, 5))
#: The axes hold the optimum's mean spread (3 sd of X0, 4 sd of c) this many times
#: over, on the ladder of :func:`nice_ceil`. In the
#: default view the direct solution's cloud then fills 78 % of the axes (46.5 of 60 cm)
#: and the ranges stay while the tilt goes from 40 to 52 degrees or the angle at P1
#: from 90 to 102 degrees.
ROOM = 1.55

#: The parameters the optimum's mean spread depends on.
_KEYS = ("pg_width", "pg_height", "pg_angle", "cam_focal", "cam_distance", "cam_tilt")


#: The steps a panel's range takes (times a power of ten), at most a third apart: a
#: held key that changes a spread a little keeps the axes, so the lab only moves the
#: traces (its fast path), and the picture fills at least three quarters of the axes.
_LADDER = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def nice_ceil(value: float) -> float:
    """The smallest step of the ladder 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 (times a power
    of ten) not below ``value`` (> 0): the range of a panel whose contents scale.

    Examples
    --------
    >>> from photogeom.lab.sheets.parallelogram import nice_ceil
    >>> nice_ceil(0.0123), nice_ceil(6.0), nice_ceil(61.0)
    (0.015, 6.0, 80.0)
    """
    power = 10.0 ** math.floor(math.log10(value))
    return next(k * power for k in _LADDER if k * power >= value * (1.0 - 1e-12))


class OptimumSpread(NamedTuple):
    """The optimum's spread averaged over the azimuths, for sigma = 1 px."""

    centre_sd: float
    """The largest principal sd of X0 (m)."""
    focal_sd: float
    """The sd of c (px); NaN when c is given."""


def optimum_spread(params: Mapping[str, ParamValue]) -> OptimumSpread | None:
    """The least-squares optimum's spread averaged over the azimuths for sigma = 1 px
    (:data:`AZIMUTHS_DEG`; those where a corner is behind the camera left out), or None
    when the resection is rank deficient at every azimuth (looking straight down: c and
    the distance are not separable).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets._parallelogram_ranges import optimum_spread
    >>> spread = optimum_spread(get_sheet("parallelogram").resolve())
    >>> round(spread.centre_sd, 4), round(spread.focal_sd, 2)
    (0.2458, 30.48)
    """
    key = tuple(float(params[k]) for k in _KEYS)
    return _spread(key, str(params["focal_source"]) != "given")


def rotations_at_azimuths(tilt: float, azimuths: FloatArray) -> FloatArray:
    """:func:`~photogeom.lab.sheets._parallelogram_scene.camera_rotation` (tilt and
    azimuths in radians, roll 0) for every azimuth at once, (K, 3, 3).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets._parallelogram_ranges import rotations_at_azimuths
    >>> from photogeom.lab.sheets._parallelogram_scene import camera_rotation
    >>> R = rotations_at_azimuths(0.7, np.array([0.3, -2.0]))
    >>> bool(np.allclose(R[1], camera_rotation(0.7, -2.0, 0.0), rtol=0, atol=1e-15))
    True
    """
    st, ct = math.sin(tilt), math.cos(tilt)
    sa, ca = np.sin(azimuths), np.cos(azimuths)
    zero = np.zeros_like(sa)
    z = np.stack([st * sa, -st * ca, np.full_like(sa, ct)], axis=-1)
    x = np.stack([ca, sa, zero], axis=-1)
    y = np.stack([-z[:, 2] * sa, z[:, 2] * ca, z[:, 0] * sa - z[:, 1] * ca], axis=-1)  # z x x
    return np.stack([x, y, z], axis=-1)


@lru_cache(maxsize=64)
def _spread(key: tuple[float, ...], focal_unknown: bool) -> OptimumSpread | None:
    """:func:`optimum_spread` of ``key`` (:data:`_KEYS`' order), once."""
    params = dict(zip(_KEYS, key, strict=True))
    corners = parallelogram_corners(params["pg_width"], params["pg_height"], params["pg_angle"])
    R = rotations_at_azimuths(math.radians(params["cam_tilt"]), np.radians(AZIMUTHS_DEG))
    X0 = corners.mean(axis=0) + params["cam_distance"] * R[:, :, 2]
    depth = np.einsum("kpi,ki->kp", corners[None] - X0[:, None], R[:, :, 2])
    in_front = np.all(depth < 0.0, axis=1)  # the camera looks along -z
    if not np.any(in_front):
        return None
    cov = resection_covariances(
        corners, R[in_front], X0[in_front], params["cam_focal"], focal_unknown
    )
    good = np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1)
    if not np.any(good):
        return None
    centre = np.sqrt(np.linalg.eigvalsh(cov[good, :3, :3])[:, -1])
    focal = np.sqrt(cov[good, 6, 6]) if focal_unknown else np.full(1, np.nan)
    return OptimumSpread(float(np.mean(centre)), float(np.mean(focal)))
