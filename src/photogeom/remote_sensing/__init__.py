"""photogeom.remote_sensing: the sensors of Grabmaier's remote-sensing sheets.

- :mod:`~photogeom.remote_sensing.pushbroom`: line (push-broom) scanners on linear or
  polynomial trajectories (:mod:`~photogeom.remote_sensing.trajectory`), ground-to-image
  and the restitution of a pair;
- :mod:`~photogeom.remote_sensing.orbit`: circular and SGP4 (TLE) orbits, Earth rotation,
  look directions and swath footprints;
- :mod:`~photogeom.remote_sensing.laser`: the airborne laser scanner with a polygon mirror.

Metres, seconds and radians throughout.
"""

from photogeom.remote_sensing.laser import (
    BeamHit,
    PolygonMirror,
    beam_to_ground,
    hit_mirror,
    reflect,
)
from photogeom.remote_sensing.orbit import (
    EARTH_GM,
    EARTH_RADIUS,
    EARTH_ROTATION_RATE,
    CircularOrbit,
    TLEOrbit,
    earth_fixed_from_inertial,
    gmst82,
    inertial_from_earth_fixed,
    latlon_from_xyz,
    look_directions,
    ray_sphere_intersection,
    sgp4_verification_tles,
    swath_footprint,
)
from photogeom.remote_sensing.pushbroom import (
    GroundToImage,
    LineSensor,
    PushbroomScanner,
    ground_to_image_parallel,
    restitute_pair,
)
from photogeom.remote_sensing.trajectory import PolynomialTrajectory

__all__ = [
    "EARTH_GM",
    "EARTH_RADIUS",
    "EARTH_ROTATION_RATE",
    "BeamHit",
    "CircularOrbit",
    "GroundToImage",
    "LineSensor",
    "PolygonMirror",
    "PolynomialTrajectory",
    "PushbroomScanner",
    "TLEOrbit",
    "beam_to_ground",
    "earth_fixed_from_inertial",
    "gmst82",
    "ground_to_image_parallel",
    "hit_mirror",
    "inertial_from_earth_fixed",
    "latlon_from_xyz",
    "look_directions",
    "ray_sphere_intersection",
    "reflect",
    "restitute_pair",
    "sgp4_verification_tles",
    "swath_footprint",
]
