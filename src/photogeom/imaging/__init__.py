"""photogeom.imaging: 2-D transformations of the image plane, resampling and rectification.

- plane transformations (conformal, affine, bilinear, projective; Grabmaier's ITC sheet
  "Transformations of square grid patterns"), estimated from point pairs;
- :func:`remap`: interpolation at given positions (nearest, bilinear, bicubic);
- :func:`warp`: output-driven resampling through a transformation, one function with
  OpenCV's fast path inside (``backend="auto"``) and the numpy reference
  (``backend="numpy"``); OpenCV is optional and imported on first use;
- :func:`rectify_parallelogram`: the rectified image of a plane from its four corners.

Examples
--------
>>> import numpy as np
>>> from photogeom.imaging import AffineTransform, warp
>>> t = AffineTransform.estimate([[0, 0], [1, 0], [0, 1]], [[2, 1], [3, 1], [2, 2]])
>>> warp(np.eye(3), t, method="nearest", backend="numpy")
array([[0., 0., 0.],
       [0., 0., 1.],
       [0., 0., 0.]])
"""

from photogeom.imaging._remap import INTERPOLATIONS, remap
from photogeom.imaging._transforms import (
    TRANSFORMS,
    AffineTransform,
    BilinearTransform,
    ConformalTransform,
    PlaneTransform,
    ProjectiveTransform,
    transform_class,
)
from photogeom.imaging._warp import BACKENDS, HAVE_OPENCV, warp
from photogeom.imaging.rectify import (
    MAX_RECTIFIED_PIXELS,
    Rectification,
    rectified_corners,
    rectify_parallelogram,
)

__all__ = [
    "BACKENDS",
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
