"""The camera as an OpenCV FileStorage YAML file (``cv2.FileStorage(path, READ)``).

OpenCV's camera frame is x right, y down, z forward (along the viewing direction), and
``x_cam = R_cv X + t_cv`` with ``R_cv = D R^T``, ``t_cv = -D R^T X0``, D = diag(1, -1, -1)
(docs/conventions.md). OpenCV's pixel centres are at integer coordinates, the top-left
pixel at (0, 0), as in photogeom's pixel frame: the principal point is written unchanged.
The file is plain text written here (no OpenCV needed to write it); the nodes are
``image_width``, ``image_height``, ``camera_matrix`` (K), ``dist_coeffs`` (five zeros:
k1, k2, p1, p2, k3), ``rvec``, ``tvec`` (``cv2.projectPoints`` takes them as they are),
``rotation_matrix`` (R_cv = Rodrigues(rvec)), ``projection_centre`` (X0, object frame),
``object_points`` and ``image_points`` (the corners and their pixels, when there are any)
and ``point_names``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from photogeom.core.rotation import rotvec_from_matrix
from photogeom.export._camera import CameraModel
from photogeom.export._files import check_output_file, write_text_atomically

__all__ = ["OPENCV_SUFFIXES", "opencv_yaml", "write_opencv"]

#: The file names accepted for the YAML file.
OPENCV_SUFFIXES = (".yml", ".yaml")


def _matrix(name: str, values: ArrayLike) -> list[str]:
    """One ``!!opencv-matrix`` node of doubles (a vector as a column)."""
    a = np.asarray(values, dtype=np.float64)
    a = a.reshape(-1, 1) if a.ndim == 1 else a
    rows, cols = a.shape
    data = ", ".join(repr(float(v)) for v in a.ravel())
    return [
        f"{name}: !!opencv-matrix",
        f"   rows: {rows}",
        f"   cols: {cols}",
        "   dt: d",
        f"   data: [ {data} ]",
    ]


def _strings(name: str, values: Sequence[str]) -> list[str]:
    quoted = ", ".join('"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"' for v in values)
    return [f"{name}: [ {quoted} ]"]


def opencv_yaml(model: CameraModel) -> str:
    """The text of the FileStorage YAML file of ``model``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.export import CameraModel
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> for line in opencv_yaml(model).splitlines()[:5]:
    ...     print(line)
    %YAML:1.0
    ---
    # photogeom camera: pinhole K, no distortion, pose cam_from_world (x_cam = R X + t)
    image_width: 1280
    image_height: 960
    """
    R_cv, t_cv = model.cam_from_world()
    w, h = model.image_size
    lines = [
        "%YAML:1.0",
        "---",
        "# photogeom camera: pinhole K, no distortion, pose cam_from_world (x_cam = R X + t)",
        f"image_width: {w}",
        f"image_height: {h}",
        *_matrix("camera_matrix", model.camera_matrix()),
        *_matrix("dist_coeffs", np.zeros((1, 5))),
        *_matrix("rvec", rotvec_from_matrix(R_cv)),
        *_matrix("tvec", t_cv),
        *_matrix("rotation_matrix", R_cv),
        *_matrix("projection_centre", model.projection_centre),
    ]
    if len(model.points):
        lines += _matrix("object_points", model.points)
        lines += _matrix("image_points", model.project())
        lines += _strings("point_names", model.point_names)
    return "\n".join(lines) + "\n"


def write_opencv(model: CameraModel, path: str | os.PathLike[str]) -> Path:
    """Write the camera as an OpenCV FileStorage YAML file (.yml or .yaml), atomically.

    Parameters
    ----------
    model : CameraModel
        From :func:`~photogeom.export.camera_from_result`.
    path : str or path-like
        The file to write (its directory must exist).

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from photogeom.export import CameraModel, write_opencv
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> out = write_opencv(model, pathlib.Path(tempfile.mkdtemp()) / "camera.yml")
    >>> out.read_text().splitlines()[3]
    'image_width: 1280'
    """
    out = check_output_file(path, OPENCV_SUFFIXES)
    return write_text_atomically(out, opencv_yaml(model))
