"""photogeom.core: frame-camera geometry in numpy and scipy only; metres and radians.

Rotations, the frame camera and its projection with clipping, the similarity transform,
the least-squares adjustment of condition equations, ray intersection, the relative
orientation of a stereo pair, polylines and image quadrilaterals, input validation. No
plotting, web or I/O library is imported here (an import-linter contract checks it).
"""

from photogeom.core.camera import FrameCamera

__all__ = ["FrameCamera"]
