"""photogeom: the geometry of photogrammetry and remote sensing.

- :func:`photogeom.orient_parallelogram`: van den Heuvel's (1997) direct exterior
  orientation from the four image corners of a parallelogram, batched.
- :mod:`photogeom.core`: rotations, the frame camera, similarity, intersection, ...
- the lab: ``photogeom lab`` serves the animated teaching sheets in the browser.
"""

from photogeom.core.errors import DegenerateConfigurationError, InputError, PhotogeomError

__version__ = "0.1.0"

__all__ = ["DegenerateConfigurationError", "InputError", "PhotogeomError", "__version__"]

try:  # the solver module is added by the parallelogram work
    from photogeom.orient import OrientationResult, orient_parallelogram

    __all__ += ["OrientationResult", "orient_parallelogram"]
except ModuleNotFoundError as _exc:  # pragma: no cover
    if _exc.name != "photogeom.orient":
        raise
