"""photogeom.parallelogram: the exterior orientation from coplanar parallel lines.

F.A. van den Heuvel (1997), "Exterior orientation using coplanar parallel lines", Proc. 10th
Scandinavian Conference on Image Analysis, pp. 71-78 (docs/references.md). The method end to
end:

- :func:`orient_parallelogram`: the whole solution from the image corners (pixel or photo
  frame), batched over leading dimensions, with its typed result
  :class:`OrientationResult` (``to_json`` / :func:`from_json` for the JSON of
  ``photogeom orient``);
- step 1 (sections 3-5): distance ratios (eqs. 4, 5), shape (eqs. 10-14), focal length
  (eqs. 17-19), the rectangularity test (eq. 20) and adjustment;
- step 2 (section 6): the similarity onto known object points (eqs. 22-26);
- the relative orientation of two images (section 7);
- the least-squares refinement with covariances and the planar ambiguity.
"""

from photogeom.parallelogram._orient import (
    INPUT_FIELDS,
    OrientationResult,
    from_json,
    orient_parallelogram,
)
from photogeom.parallelogram._refinement import RefinedSolution, refine_parallelogram
from photogeom.parallelogram._step1 import (
    MIN_FOCAL_SENSITIVITY,
    SEGMENT_COMBINATIONS,
    RectangularityTest,
    angle_at_p1,
    distance_ratios_vanishing,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_length_from_ratio,
    focal_length_from_rectangle,
    focal_ratio_status,
    focal_rectangle_status,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
    segment_ratios,
    width_height_ratio,
)
from photogeom.parallelogram._step2 import (
    ExteriorOrientation,
    RelativeOrientation,
    cayley_similarity,
    complete_parallelogram,
    exterior_orientation,
    relative_orientation,
    relative_orientation_covariance,
)

__all__ = [
    "INPUT_FIELDS",
    "MIN_FOCAL_SENSITIVITY",
    "SEGMENT_COMBINATIONS",
    "ExteriorOrientation",
    "OrientationResult",
    "RectangularityTest",
    "RefinedSolution",
    "RelativeOrientation",
    "angle_at_p1",
    "cayley_similarity",
    "complete_parallelogram",
    "distance_ratios_vanishing",
    "distance_ratios_volumetric",
    "distances_from_ratios",
    "exterior_orientation",
    "focal_length_from_ratio",
    "focal_length_from_rectangle",
    "focal_ratio_status",
    "focal_rectangle_status",
    "from_json",
    "image_vectors",
    "impose_rectangle",
    "model_points",
    "orient_parallelogram",
    "rectangularity_test",
    "refine_parallelogram",
    "relative_orientation",
    "relative_orientation_covariance",
    "segment_ratios",
    "width_height_ratio",
]
