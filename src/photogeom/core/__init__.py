"""photogeom.core: frame-camera geometry in numpy alone; metres and radians.

Rotations, the frame camera and its projection with clipping, the similarity transform,
the least-squares adjustment of condition equations, ray intersection, the relative
orientation of a stereo pair, polylines and image quadrilaterals, input validation. No
plotting, web or I/O library is imported here (an import-linter contract checks it).

The main names of the modules are re-exported here; the modules stay public
(:mod:`photogeom.core.camera`, :mod:`photogeom.core.rotation`, ...) for the rest.

Examples
--------
>>> import numpy as np
>>> from photogeom.core import FrameCamera, intersect_cameras, matrix_from_opk
>>> cam1 = FrameCamera(0.15, [0.0, 0.0, 1500.0], matrix_from_opk([0.0, 0.0, 0.0]))
>>> cam2 = FrameCamera(0.15, [900.0, 0.0, 1500.0], matrix_from_opk([0.01, -0.02, 0.0]))
>>> ground = [[300.0, 200.0, 35.0]]
>>> res = intersect_cameras(cam1, cam1.project(ground), cam2, cam2.project(ground))
>>> res.points.round(6)
array([[300., 200.,  35.]])
"""

from photogeom.core.adjustment import (
    AdjustmentResult,
    ConditionTest,
    adjust_conditions,
    complex_step_jacobian,
    conditions_test,
)
from photogeom.core.camera import (
    FrameCamera,
    clip_segments_to_front,
    exterior_from_opencv,
    opencv_from_exterior,
    photo_to_pixel,
    pixel_to_photo,
    project_polylines,
)
from photogeom.core.intersection import (
    Intersection,
    intersect_cameras,
    intersect_simplified,
    intersect_strict,
)
from photogeom.core.polyline import join_parts
from photogeom.core.quadrilateral import check_quadrilateral, quadrilateral_status
from photogeom.core.relative import RelativeOrientation, relative_orientation, y_parallaxes
from photogeom.core.rotation import (
    matrix_from_cayley,
    matrix_from_opk,
    matrix_from_quaternion,
    matrix_from_rotvec,
    opk_from_matrix,
    quaternion_from_matrix,
    rotvec_from_matrix,
)
from photogeom.core.similarity import Similarity, similarity_transform

__all__ = [
    "AdjustmentResult",
    "ConditionTest",
    "FrameCamera",
    "Intersection",
    "RelativeOrientation",
    "Similarity",
    "adjust_conditions",
    "check_quadrilateral",
    "clip_segments_to_front",
    "complex_step_jacobian",
    "conditions_test",
    "exterior_from_opencv",
    "intersect_cameras",
    "intersect_simplified",
    "intersect_strict",
    "join_parts",
    "matrix_from_cayley",
    "matrix_from_opk",
    "matrix_from_quaternion",
    "matrix_from_rotvec",
    "opencv_from_exterior",
    "opk_from_matrix",
    "photo_to_pixel",
    "pixel_to_photo",
    "project_polylines",
    "quadrilateral_status",
    "quaternion_from_matrix",
    "relative_orientation",
    "rotvec_from_matrix",
    "similarity_transform",
    "y_parallaxes",
]
