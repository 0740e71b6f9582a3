"""photogeom.export: the camera of an orientation, written for Blender, COLMAP and OpenCV.

:func:`camera_from_result` reads the output JSON of ``photogeom orient`` (van den Heuvel
1997) into a :class:`CameraModel` (pixels, pose, object corners); one writer per program
turns it into that program's conventions (docs/export.md has the table of frames):

- :func:`write_blender`: a Python script that creates the camera in Blender (sensor, focal
  length, lens shift, pose, render size, the photo as background, the corners);
- :func:`write_colmap`: a COLMAP text model (cameras.txt, images.txt, points3D.txt);
- :func:`write_opencv`: an OpenCV FileStorage YAML file (camera_matrix, dist_coeffs, rvec,
  tvec, image size).

:func:`image_size_of` reads a photo's pixel size from its PNG or JPEG header. Only numpy
and :mod:`photogeom.core` are used: no Blender, COLMAP or OpenCV is needed to write.

Examples
--------
>>> import pathlib, tempfile
>>> from photogeom.export import camera_from_result, write_opencv
>>> nadir = {"projection_centre": [0.0, 0.0, 10.0], "omega_phi_kappa_deg": [0.0, 0.0, 0.0]}
>>> result = {"status": "ok", "focal_length": 1000.0, "exterior_orientation": nadir}
>>> model = camera_from_result(result, image_size=(1280, 960), principal_point=(639.5, 479.5))
>>> out = write_opencv(model, pathlib.Path(tempfile.mkdtemp()) / "camera.yml")
>>> out.name, model.project([[0.0, 0.0, 0.0]])
('camera.yml', array([[639.5, 479.5]]))
"""

import os
from pathlib import Path

from photogeom.core.validation import check_choice
from photogeom.export._camera import (
    MAX_IMAGE_SIDE,
    MAX_RESULT_BYTES,
    NO_POSE,
    CameraModel,
    camera_from_result,
)
from photogeom.export._files import check_output_file
from photogeom.export._image_size import image_size_of
from photogeom.export.blender import (
    BLENDER_SUFFIXES,
    MAX_BLENDER_COORDINATE,
    SENSOR_MM,
    blender_origin,
    blender_script,
    blender_values,
    write_blender,
)
from photogeom.export.colmap import (
    COLMAP_FILES,
    COLMAP_PIXEL_OFFSET,
    check_colmap_directory,
    colmap_texts,
    write_colmap,
)
from photogeom.export.opencv import OPENCV_SUFFIXES, opencv_yaml, write_opencv

__all__ = [
    "COLMAP_FILES",
    "COLMAP_PIXEL_OFFSET",
    "FORMATS",
    "MAX_BLENDER_COORDINATE",
    "MAX_IMAGE_SIDE",
    "MAX_RESULT_BYTES",
    "NO_POSE",
    "SENSOR_MM",
    "CameraModel",
    "blender_origin",
    "blender_script",
    "blender_values",
    "camera_from_result",
    "check_output",
    "colmap_texts",
    "image_size_of",
    "opencv_yaml",
    "write_blender",
    "write_colmap",
    "write_opencv",
]

#: The formats of ``photogeom export-camera --format``.
FORMATS = ("blender", "colmap", "opencv")


def check_output(format: str, path: str | os.PathLike[str]) -> Path:
    """Refuse an output path before any work: a file ending in .py (blender), a directory
    whose parent exists (colmap), a file ending in .yml or .yaml (opencv).

    Examples
    --------
    >>> check_output("opencv", "camera.yml").name
    'camera.yml'
    >>> check_output("maya", "camera.ma")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: format: unknown value 'maya'; valid choices are blender, ...
    """
    check_choice(format, "format", FORMATS)
    if format == "colmap":
        return check_colmap_directory(path)
    return check_output_file(path, BLENDER_SUFFIXES if format == "blender" else OPENCV_SUFFIXES)
