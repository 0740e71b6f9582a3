"""photogeom.parallelogram: the exterior orientation from coplanar parallel lines.

F.A. van den Heuvel (1997), "Exterior orientation using coplanar parallel lines", Proc. 10th
Scandinavian Conference on Image Analysis, Lappeenranta, pp. 71-78 (docs/references.md).
The method end to end:

- :func:`orient_parallelogram`: the whole solution from the image corners (pixel or photo
  frame), batched over leading dimensions, with its typed result
  :class:`OrientationResult` (``to_json`` / ``from_json``) and the input JSON of
  ``photogeom orient`` (:func:`problem_from_json`);
- step 1 (sections 3-5): distance ratios (eqs. 4, 5), shape (eqs. 10-18), focal length
  (eqs. 17-19), the rectangularity test (eq. 20) and its adjustment;
- step 2 (section 6): the similarity onto known object points (eqs. 21-26);
- the relative orientation of two images of the parallelogram (section 7, eqs. 27-28);
- the least-squares refinement with covariances and the planar ambiguity;
- measured lines: :func:`fit_vanishing_point` (any number of segments, at infinity too) and
  :func:`corners_from_sides`; several parallelograms sharing one camera,
  :func:`orient_camera` (the principal point from three perpendicular directions; object
  axes: lines along X, Y, Z and parallelograms with a ``plane``, docs/cameras.md);
- tables of problems: :func:`orient_columns`, and :func:`orient_dataframe` for pandas and
  Dask (``photogeom[dask]``).

Where the code is (docs/parallelogram.md has the table): ``_problem`` (input, JSON in),
``_orient`` (the stages), ``_work`` and ``_batch`` (a batch on its way), ``_kernel_layout``
and ``_direct.c`` (the compiled direct solution), ``_step1`` (eqs. 4-19),
``_rectangularity`` (eq. 20), ``_step2`` (eqs. 21-26), ``_relative`` (section 7),
``_refinement``, ``_refinement_engine``, ``_refinement_guard`` and ``_refine_stage`` (least
squares), ``_result`` (the typed result, JSON out); known shapes and every condition on the
focal length: ``_shape_conditions``, ``_focal_conditions``, ``_shape_stage``,
``_shape_outputs``, ``_shape_result``; measured lines ``_shape_lines``,
``_shape_lines_only``; further images ``_images``; a known distance ``_scale``; segments and
vanishing points ``_lines``; several parallelograms ``_camera`` (+ ``_camera_problem``,
``_camera_model``, ``_camera_start``, ``_camera_vanishing``, ``_camera_result``,
``_camera_axes`` (object axes)); tables and
data frames ``_dataframe``; the compiled refinement ``_kernel_refine``; one plain problem
``_single``, ``_fast_path``, ``_single_result``.
"""

from photogeom.parallelogram._camera import (
    camera_problem_from_json,
    camera_problem_of_json,
    orient_camera,
    orient_camera_problem,
)
from photogeom.parallelogram._camera_result import CameraResult
from photogeom.parallelogram._dataframe import INPUT_COLUMNS as BATCH_INPUT_COLUMNS
from photogeom.parallelogram._dataframe import OUTPUT_COLUMNS as BATCH_OUTPUT_COLUMNS
from photogeom.parallelogram._dataframe import cell_numbers, orient_columns, orient_dataframe
from photogeom.parallelogram._lines import VanishingPoint, corners_from_sides, fit_vanishing_point
from photogeom.parallelogram._orient import orient_parallelogram
from photogeom.parallelogram._problem import INPUT_FIELDS, problem_from_json
from photogeom.parallelogram._rectangularity import (
    RectangularityTest,
    impose_rectangle,
    rectangularity_test,
)
from photogeom.parallelogram._refinement import RefinedSolution, refine_parallelogram
from photogeom.parallelogram._relative import (
    ParallelogramRelativeOrientation,
    parallelogram_relative_orientation,
    relative_orientation_covariance,
)
from photogeom.parallelogram._result import (
    ExteriorOrientationResult,
    OrientationResult,
    RectangularityResult,
    RelativeOrientationResult,
    SecondSolution,
    Status,
)
from photogeom.parallelogram._shape_result import ShapeTestResult
from photogeom.parallelogram._step1 import (
    MIN_FOCAL_SENSITIVITY,
    SEGMENT_COMBINATIONS,
    angle_at_p1,
    distance_ratios_vanishing,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_length_from_ratio,
    focal_length_from_rectangle,
    focal_ratio_status,
    focal_rectangle_status,
    image_vectors,
    model_points,
    segment_ratios,
    width_height_ratio,
)
from photogeom.parallelogram._step2 import (
    ExteriorOrientation,
    cayley_similarity,
    complete_parallelogram,
    exterior_orientation,
)

__all__ = [
    "BATCH_INPUT_COLUMNS",
    "BATCH_OUTPUT_COLUMNS",
    "INPUT_FIELDS",
    "MIN_FOCAL_SENSITIVITY",
    "SEGMENT_COMBINATIONS",
    "CameraResult",
    "ExteriorOrientation",
    "ExteriorOrientationResult",
    "OrientationResult",
    "ParallelogramRelativeOrientation",
    "RectangularityResult",
    "RectangularityTest",
    "RefinedSolution",
    "RelativeOrientationResult",
    "SecondSolution",
    "ShapeTestResult",
    "Status",
    "VanishingPoint",
    "angle_at_p1",
    "camera_problem_from_json",
    "camera_problem_of_json",
    "cayley_similarity",
    "cell_numbers",
    "complete_parallelogram",
    "corners_from_sides",
    "distance_ratios_vanishing",
    "distance_ratios_volumetric",
    "distances_from_ratios",
    "exterior_orientation",
    "fit_vanishing_point",
    "focal_length_from_ratio",
    "focal_length_from_rectangle",
    "focal_ratio_status",
    "focal_rectangle_status",
    "image_vectors",
    "impose_rectangle",
    "model_points",
    "orient_camera",
    "orient_camera_problem",
    "orient_columns",
    "orient_dataframe",
    "orient_parallelogram",
    "parallelogram_relative_orientation",
    "problem_from_json",
    "rectangularity_test",
    "refine_parallelogram",
    "relative_orientation_covariance",
    "segment_ratios",
    "width_height_ratio",
]
