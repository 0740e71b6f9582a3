"""photogeom: the geometry of photogrammetry and remote sensing.

The packages, by problem (each re-exports its public names in its ``__init__``):

- :mod:`photogeom.parallelogram`: van den Heuvel's (1997) exterior orientation from the
  image corners of a parallelogram, batched; :func:`orient_parallelogram` and its typed
  result :class:`OrientationResult` are re-exported here;
- :mod:`photogeom.core`: rotations, the frame camera, similarity, intersection, relative
  orientation, least-squares adjustment (numpy alone; metres and radians);
- :mod:`photogeom.imaging`: 2-D transformations, resampling and rectification;
- :mod:`photogeom.remote_sensing`: push-broom scanners, orbits, the laser scanner;
- :mod:`photogeom.geodesy`: geodetic, geocentric and local coordinates;
- :mod:`photogeom.errors`: the exceptions (:class:`InputError`,
  :class:`DegenerateConfigurationError`);
- :mod:`photogeom.lab` (``pip install "photogeom[lab]"``): Grabmaier's animated ITC teaching
  sheets rebuilt for the browser, served by ``photogeom lab``.

``pip install photogeom`` brings numpy and tqdm only; the lab and Parquet tables are
the extras ``[lab]`` and ``[parquet]``.

Examples
--------
The camera pose and the shape of a photographed facade, 8 m x 6 m, whose focal length is
known (the corners are ``examples/facade_known_focal.json`` rounded to 0.1 px):

>>> import photogeom
>>> corners = [[315.9, 705.0], [910.8, 706.3], [911.5, 290.7], [345.6, 231.6]]  # u, v px
>>> result = photogeom.orient_parallelogram(
...     corners, principal_point=(640, 480), focal_length=994.978
... )
>>> print(f"{float(result.width_height_ratio):.3f} {float(result.angle_deg):.1f}")
1.333 90.0
>>> photogeom.orient_parallelogram([[0, 0], [1, 0], [2, 0], [0, 1]], frame="photo",
...                                focal_length=100.0)
Traceback (most recent call last):
...
photogeom.errors.DegenerateConfigurationError: ...
"""

from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.parallelogram import OrientationResult, orient_parallelogram

#: The package version: the one place it is written (pyproject.toml reads it from here).
__version__ = "0.1.0"

__all__ = [
    "DegenerateConfigurationError",
    "InputError",
    "OrientationResult",
    "PhotogeomError",
    "__version__",
    "orient_parallelogram",
]
