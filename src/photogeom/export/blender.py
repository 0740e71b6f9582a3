"""The camera as a Blender Python script: run it in Blender and the photo's camera is there.

Run the script with ``blender --python camera.py`` (or open it in Blender's Text Editor
and press Run Script, or ``exec`` it where ``bpy`` is importable). It creates, in a new
collection "photogeom":

- a camera object with the focal length and the sensor from the pixel values: the larger
  image side is a sensor of :data:`SENSOR_MM` (36 mm), fitted to that side
  (``sensor_fit`` HORIZONTAL for a landscape image, VERTICAL for a portrait one), the lens
  ``c * 36 / max(W, H)`` mm;
- the principal point as lens shift, in Blender's unit (a fraction of the larger image
  side): ``shift_x = ((W - 1) / 2 - u0) / max(W, H)``, ``shift_y = (v0 - (H - 1) / 2) /
  max(W, H)`` (photogeom's pixel frame: the centre of the top-left pixel at (0, 0), v
  down; Blender's frame centre is the image centre, its y up);
- the pose: Blender's camera looks along its local -Z with +Y up and +X right, which is
  the photo frame; Blender's world is Z up like photogeom's object frame, so the camera's
  world matrix is [R | X0] (location X0, rotation quaternion of R);
- the render resolution W x H at 100 %, square pixels, and the scene's active camera;
- the photo as the camera's background image, when one is given;
- an empty at each object corner and a mesh with one face per parallelogram.

Blender keeps locations in single precision, so map coordinates (beyond
:data:`MAX_BLENDER_COORDINATE`) are written relative to an origin of whole metres
(:func:`blender_origin`), kept in the collection's custom property ``photogeom_origin``:
object point = Blender location + origin.
"""

from __future__ import annotations

import os
import pprint
from pathlib import Path
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.export._camera import CameraModel
from photogeom.export._files import check_output_file, write_text_atomically

__all__ = [
    "BLENDER_SUFFIXES",
    "MAX_BLENDER_COORDINATE",
    "SENSOR_MM",
    "blender_origin",
    "blender_script",
    "blender_values",
    "write_blender",
]

#: The sensor size of the larger image side, millimetres (a full-frame width).
SENSOR_MM = 36.0
#: The largest object coordinate written as it is, metres (single precision: 0.06 mm at 1 km).
MAX_BLENDER_COORDINATE = 1_000.0
#: The file names accepted for the script.
BLENDER_SUFFIXES = (".py",)

_SCRIPT = '''"""Blender camera written by photogeom export-camera.

Run: blender --python THIS_FILE.py (or Blender's Text Editor > Run Script).
Conventions: Blender's camera looks along its local -Z with +Y up (the photo frame);
the world is Z up (photogeom's object frame). Pixel values: the centre of the top-left
pixel at (0, 0), u right, v down.
"""

import os

import bpy
from mathutils import Matrix

CAMERA = {values}


def make_camera(scene, collection, values):
    width, height = values["image_size"]
    data = bpy.data.cameras.new(values["name"])
    data.type = "PERSP"
    data.sensor_fit = values["sensor_fit"]
    data.sensor_width = values["sensor_width_mm"]
    data.sensor_height = values["sensor_height_mm"]
    data.lens = values["lens_mm"]
    data.shift_x = values["shift_x"]
    data.shift_y = values["shift_y"]
    data.clip_start = values["clip_start"]
    data.clip_end = values["clip_end"]
    camera = bpy.data.objects.new(values["name"], data)
    collection.objects.link(camera)
    camera.location = values["projection_centre"]
    camera.rotation_mode = "QUATERNION"
    camera.rotation_quaternion = Matrix(values["rotation_matrix"]).to_quaternion()
    render = scene.render
    render.resolution_x, render.resolution_y = width, height
    render.resolution_percentage = 100
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    scene.camera = camera
    return camera


def add_background(camera, photo):
    if not os.path.isfile(photo):
        print(f"photogeom camera: the photo {{photo!r}} is not there; no background image")
        return
    image = bpy.data.images.load(photo, check_existing=True)
    background = camera.data.background_images.new()
    background.image = image
    background.frame_method = "STRETCH"
    background.display_depth = "BACK"
    camera.data.show_background_images = True


def add_corners(collection, values):
    for name, point in values["points"]:
        empty = bpy.data.objects.new(name, None)
        empty.empty_display_type = "PLAIN_AXES"
        empty.empty_display_size = values["marker_size"]
        empty.location = point
        collection.objects.link(empty)
    if values["faces"]:
        mesh = bpy.data.meshes.new("parallelograms")
        vertices = [point for _, point in values["points"]]
        mesh.from_pydata(vertices, [], values["faces"])
        mesh.update()
        collection.objects.link(bpy.data.objects.new("parallelograms", mesh))


def main(values):
    scene = bpy.context.scene
    collection = bpy.data.collections.new("photogeom")
    scene.collection.children.link(collection)
    # object frame = Blender's world + origin (non-zero for map coordinates)
    collection["photogeom_origin"] = values["origin"]
    if any(values["origin"]):
        print(f"photogeom camera: Blender's world origin is the object point {{values['origin']}}")
    camera = make_camera(scene, collection, values)
    if values["photo"] is not None:
        add_background(camera, values["photo"])
    add_corners(collection, values)
    bpy.context.view_layer.update()
    return camera


main(CAMERA)
'''


def blender_origin(model: CameraModel) -> FloatArray:
    """The object-frame point placed at Blender's world origin: zero, or, when a coordinate
    exceeds :data:`MAX_BLENDER_COORDINATE` (map coordinates), the mean of the projection
    centre and the corners rounded to whole metres. Blender stores locations in single
    precision (24 bits: 0.06 m at 1,000 km), so large coordinates are made small.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.export import CameraModel
    >>> utm = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                   np.array([512_345.6, 5_234_567.8, 150.0]), np.eye(3))
    >>> blender_origin(utm).tolist()  # whole metres
    [512346.0, 5234568.0, 150.0]
    """
    every = np.vstack([model.projection_centre[None, :], model.points])
    if np.abs(every).max() <= MAX_BLENDER_COORDINATE:
        return np.zeros(3)
    return np.round(every.mean(axis=0))


def blender_values(
    model: CameraModel, *, image: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """The numbers the Blender script sets (its ``CAMERA`` dictionary).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.export import CameraModel
    >>> model = CameraModel(1000.0, np.array([600.0, 500.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> v = blender_values(model)
    >>> v["sensor_fit"], v["lens_mm"], v["shift_x"], v["shift_y"]
    ('HORIZONTAL', 28.125, 0.030859375, 0.016015625)
    """
    w, h = model.image_size
    side = max(w, h)
    u0, v0 = (float(v) for v in model.principal_point)
    origin = blender_origin(model)
    points = [
        (n, [float(v) for v in p - origin])
        for n, p in zip(model.point_names, model.points, strict=True)
    ]
    reach = (
        np.linalg.norm(model.points - model.projection_centre, axis=-1) if points else np.ones(1)
    )
    span = float(np.ptp(model.points, axis=0).max()) if points else 1.0
    return {
        "name": "photogeom camera",
        "image_size": [w, h],
        "sensor_fit": "HORIZONTAL" if w >= h else "VERTICAL",
        "sensor_width_mm": SENSOR_MM * w / side,
        "sensor_height_mm": SENSOR_MM * h / side,
        "lens_mm": model.focal_length * SENSOR_MM / side,
        "shift_x": ((w - 1) / 2 - u0) / side,  # Blender's shift: a fraction of the larger side
        "shift_y": (v0 - (h - 1) / 2) / side,
        "clip_start": min(0.1, 0.01 * float(reach.min())),
        "clip_end": max(1000.0, 10.0 * float(reach.max())),
        "origin": [float(v) for v in origin],  # object frame = Blender's world + origin
        "projection_centre": [float(v) for v in model.projection_centre - origin],
        "rotation_matrix": [[float(v) for v in row] for row in model.rotation_matrix],
        "photo": None if image is None else str(Path(image).resolve()),
        "points": points,
        "faces": [list(f) for f in model.faces],
        "marker_size": 0.02 * span if span > 0 else 0.1,
    }


def blender_script(model: CameraModel, *, image: str | os.PathLike[str] | None = None) -> str:
    """The text of the Blender script of ``model``; ``image`` becomes the background photo.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.export import CameraModel
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> script = blender_script(model)
    >>> compile(script, "camera.py", "exec") is not None and "'lens_mm': 28.125" in script
    True
    """
    values = pprint.pformat(blender_values(model, image=image), sort_dicts=False, width=92)
    return _SCRIPT.format(values=values)


def write_blender(
    model: CameraModel,
    path: str | os.PathLike[str],
    *,
    image: str | os.PathLike[str] | None = None,
) -> Path:
    """Write the Blender script (.py) that creates the camera, atomically.

    Parameters
    ----------
    model : CameraModel
        From :func:`~photogeom.export.camera_from_result`.
    path : str or path-like
        The script to write (its directory must exist).
    image : str or path-like, optional
        The photo, set as the camera's background image (its absolute path is written).

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from photogeom.export import CameraModel, write_blender
    >>> model = CameraModel(1000.0, np.array([640.0, 480.0]), (1280, 960),
    ...                     np.array([0.0, 0.0, 10.0]), np.eye(3))
    >>> out = write_blender(model, pathlib.Path(tempfile.mkdtemp()) / "camera.py")
    >>> out.read_text().splitlines()[0][3:]
    'Blender camera written by photogeom export-camera.'
    """
    out = check_output_file(path, BLENDER_SUFFIXES)
    return write_text_atomically(out, blender_script(model, image=image))
