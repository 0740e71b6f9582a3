"""The camera as a COLMAP text model: ``cameras.txt``, ``images.txt``, ``points3D.txt``.

COLMAP reads this directory as a reconstruction (``colmap gui --import_path``,
``pycolmap.Reconstruction(path)``), with one camera, one registered image and the object
corners as 3-D points. Its conventions:

- the camera model ``PINHOLE fx fy cx cy``, here ``fx = fy = c``;
- pixel coordinates with the *corner* of the top-left pixel at (0, 0), so the centre of
  that pixel is (0.5, 0.5): COLMAP's ``cx = u0 + 0.5``, ``cy = v0 + 0.5`` (photogeom's
  pixel frame has that centre at (0, 0)), and every 2-D point is shifted likewise;
- the pose ``cam_from_world``: ``x_cam = R_cv X + t_cv`` in OpenCV's camera frame (x right,
  y down, z forward), R_cv = D R^T, t_cv = -D R^T X0, D = diag(1, -1, -1), written as the
  unit quaternion ``QW QX QY QZ`` (Hamilton, w >= 0) and ``TX TY TZ``.

The 2-D points of the image are the corners projected by the exported camera (the adjusted
observations, which match the measured ones up to the residuals of the refinement); each
3-D point has a track of one element, (image 1, its 2-D point), and reprojection error 0.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from photogeom.core.rotation import quaternion_from_matrix
from photogeom.core.validation import quote
from photogeom.errors import InputError
from photogeom.export._camera import CameraModel
from photogeom.export._files import write_text_atomically

__all__ = [
    "COLMAP_FILES",
    "COLMAP_PIXEL_OFFSET",
    "check_colmap_directory",
    "colmap_texts",
    "write_colmap",
]

#: The files of a COLMAP text model written here.
COLMAP_FILES = ("cameras.txt", "images.txt", "points3D.txt")
#: COLMAP pixel coordinate minus photogeom pixel coordinate (top-left pixel centre).
COLMAP_PIXEL_OFFSET = 0.5
# Files of COLMAP >= 3.12 models that would contradict the three written here.
_NEWER_FILES = ("rigs.txt", "frames.txt")


def _numbers(values: Iterable[float]) -> str:
    return " ".join(repr(float(v)) for v in values)


def colmap_texts(model: CameraModel, image_name: str = "image.jpg") -> dict[str, str]:
    """The three files of the COLMAP text model of ``model``, by name.

    Parameters
    ----------
    model : CameraModel
    image_name : str
        The photo's file name as COLMAP will look for it in its image directory.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.export import CameraModel
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> colmap_texts(model)["cameras.txt"].splitlines()[-1]  # cx, cy shifted by 0.5
    '1 PINHOLE 1280 960 1000.0 1000.0 640.5 480.5'
    """
    if not image_name or any(ch.isspace() for ch in image_name) or "/" in image_name:
        raise InputError(
            f"image_name: a file name without spaces or slashes, got {quote(image_name)}"
        )
    w, h = model.image_size
    c = model.focal_length
    cx, cy = (float(v) + COLMAP_PIXEL_OFFSET for v in model.principal_point)
    R_cv, t_cv = model.cam_from_world()
    q = quaternion_from_matrix(R_cv)
    uv = model.project() + COLMAP_PIXEL_OFFSET
    n = len(model.points)
    cameras = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
        "# Number of cameras: 1 (written by photogeom export-camera)",
        f"1 PINHOLE {w} {h} {c!r} {c!r} {cx!r} {cy!r}",
    ]
    observations = " ".join(f"{_numbers(p)} {k + 1}" for k, p in enumerate(uv))
    images = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
        f"# Number of images: 1, mean observations per image: {n}",
        f"1 {_numbers(q)} {_numbers(t_cv)} 1 {image_name}",
        observations,
    ]
    points = [
        "# 3D point list with one line of data per point:",
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)",
        f"# Number of points: {n}, mean track length: {1 if n else 0}",
        *(f"{k + 1} {_numbers(X)} 255 64 0 0.0 1 {k}" for k, X in enumerate(model.points)),
    ]
    return {
        "cameras.txt": "\n".join(cameras) + "\n",
        "images.txt": "\n".join(images) + "\n",
        "points3D.txt": "\n".join(points) + "\n",
    }


def check_colmap_directory(directory: str | os.PathLike[str]) -> Path:
    """The model directory, refused when it is a file, its parent is missing, or it holds
    a newer COLMAP model's rigs.txt or frames.txt (which would contradict the files written
    here).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> check_colmap_directory(pathlib.Path(tempfile.mkdtemp()) / "sparse").name
    'sparse'
    """
    out = Path(directory)
    if out.exists() and not out.is_dir():
        raise InputError(f"out: {quote(str(out))} is a file; COLMAP needs a directory")
    if not out.resolve().parent.is_dir():
        raise InputError(f"out: no directory {quote(str(out.resolve().parent))}")
    old = [name for name in _NEWER_FILES if (out / name).exists()]
    if old:
        raise InputError(
            f"out: {quote(str(out))} holds {old[0]} of another COLMAP model; "
            "choose an empty directory"
        )
    return out


def write_colmap(
    model: CameraModel, directory: str | os.PathLike[str], *, image_name: str = "image.jpg"
) -> Path:
    """Write the COLMAP text model into ``directory`` (created if missing; its parent must
    exist), each file atomically.

    Parameters
    ----------
    model : CameraModel
        From :func:`~photogeom.export.camera_from_result`.
    directory : str or path-like
        The model directory.
    image_name : str
        The photo's file name in COLMAP's image directory.

    Returns
    -------
    Path
        The directory.

    Raises
    ------
    InputError
        If ``directory`` is a file, its parent is missing, or it holds a newer COLMAP
        model's rigs.txt or frames.txt (which would contradict the files written here).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from photogeom.export import CameraModel, write_colmap
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> out = write_colmap(model, pathlib.Path(tempfile.mkdtemp()) / "sparse")
    >>> sorted(p.name for p in out.iterdir())
    ['cameras.txt', 'images.txt', 'points3D.txt']
    """
    texts = colmap_texts(model, image_name)
    out = check_colmap_directory(directory)
    out.mkdir(exist_ok=True)
    for name, text in texts.items():
        write_text_atomically(out / name, text)
    return out
