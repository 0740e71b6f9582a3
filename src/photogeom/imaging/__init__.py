"""photogeom.imaging: 2-D transformations of the image plane, resampling and rectification.

- plane transformations (conformal, affine, bilinear, projective), estimated from point
  pairs;
- :func:`warp`: resampling of an image through a transformation (nearest, bilinear,
  bicubic), numpy reference with OpenCV's ``remap`` as the fast path;
- :func:`rectify_parallelogram`: the rectified image of a plane from its four corners.
"""

from photogeom.imaging.rectify import (
    MAX_RECTIFIED_PIXELS,
    Rectification,
    rectified_corners,
    rectify_parallelogram,
)
from photogeom.imaging.resample import HAVE_OPENCV, warp
from photogeom.imaging.transform2d import (
    INTERPOLATIONS,
    TRANSFORMS,
    AffineTransform,
    BilinearTransform,
    ConformalTransform,
    PlaneTransform,
    ProjectiveTransform,
    remap,
    transform_class,
)

__all__ = [
    "HAVE_OPENCV",
    "INTERPOLATIONS",
    "MAX_RECTIFIED_PIXELS",
    "TRANSFORMS",
    "AffineTransform",
    "BilinearTransform",
    "ConformalTransform",
    "PlaneTransform",
    "ProjectiveTransform",
    "Rectification",
    "rectified_corners",
    "rectify_parallelogram",
    "remap",
    "transform_class",
    "warp",
]
