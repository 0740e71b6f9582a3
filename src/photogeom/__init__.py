"""photogeom: the geometry of photogrammetry and remote sensing.

- :func:`photogeom.orient_parallelogram`: van den Heuvel's (1997) direct exterior
  orientation from the image corners of a parallelogram, batched
  (:mod:`photogeom.parallelogram`);
- :mod:`photogeom.core`: rotations, the frame camera, similarity, intersection, relative
  orientation; :mod:`photogeom.imaging`, :mod:`photogeom.remote_sensing`,
  :mod:`photogeom.geodesy`;
- the lab (``pip install "photogeom[lab]"``): ``photogeom lab`` serves Grabmaier's animated
  teaching sheets in the browser.
"""

from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.parallelogram import OrientationResult, orient_parallelogram

__version__ = "0.1.0"

__all__ = [
    "DegenerateConfigurationError",
    "InputError",
    "OrientationResult",
    "PhotogeomError",
    "__version__",
    "orient_parallelogram",
]
