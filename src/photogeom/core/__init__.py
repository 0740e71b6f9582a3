"""photogeom.core: the geometry, in numpy and scipy only; metres and radians.

No plotting, web or I/O library is imported here (an import-linter contract checks it).
"""

from photogeom.core.camera import FrameCamera
from photogeom.core.errors import DegenerateConfigurationError, InputError, PhotogeomError

__all__ = ["DegenerateConfigurationError", "FrameCamera", "InputError", "PhotogeomError"]
