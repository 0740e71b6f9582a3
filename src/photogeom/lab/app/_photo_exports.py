"""The photo tool's downloads: the solved camera for Blender, COLMAP and OpenCV (the files
of ``photogeom export-camera``, written by :mod:`photogeom.export` into a temporary
directory and read back), the orient JSON and the rectified plane as PNG.

The orient JSON is the measurement itself with the result under the comment key
``_result`` (keys starting with ``_`` are comments): ``photogeom orient`` solves the file
as it is, and the result is there to read (its ``camera`` block is what
``photogeom export-camera`` takes).

The camera must be placed in an object frame. With a known distance (or object points)
it is the one of the solution: the first rectangle's plane frame (origin P1, X along
P1 -> P2, Z its normal) in the distance's unit. Without one a single photo has no scale,
so the export puts the camera in that plane frame with |P1P2| = 1 (fSpy's choice of an
arbitrary unit), and says so in a warning of the orient JSON. The Blender script names the
photo by its file name as its background image (the photo is on the user's machine, not the
lab's): run Blender where the photo is, or set it under the camera's Background Images.

The rectified PNG is the first rectangle's plane resampled to its true shape
(:func:`photogeom.imaging.rectify_parallelogram`, as the corner page does) from its
adjusted corners; with a scale its ``pHYs`` chunk holds the pixels per metre and its text
chunk ``photogeom:pixels_per_unit`` the pixels per object unit, and a scale bar is drawn.
"""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from PIL import Image, ImageDraw, PngImagePlugin

from photogeom.errors import InputError
from photogeom.export import camera_from_result, write_blender, write_colmap, write_opencv
from photogeom.imaging import rectify_parallelogram
from photogeom.lab.app._photo_solve import Measurement, read_measurement
from photogeom.lab.app._photo_sources import PHOTOS
from photogeom.parallelogram import CameraResult, camera_problem_of_json, orient_camera_problem

__all__ = ["EXPORTS", "RECTIFIED_MAX_SIDE", "export_measurement", "placed_result"]

#: The formats of ``POST /api/photo/export/<fmt>``: (file name, media type).
EXPORTS = {
    "blender": ("photogeom-camera.py", "text/x-python"),
    "colmap": ("photogeom-colmap.zip", "application/zip"),
    "opencv": ("photogeom-camera.yml", "application/x-yaml"),
    "orient": ("photogeom-orient.json", "application/json"),
    "rectified": ("photogeom-rectified.png", "image/png"),
}
#: The longer side of the rectified PNG, pixels.
RECTIFIED_MAX_SIDE = 1600
NO_SCALE = (
    "no known distance: the exported camera is in the first rectangle's plane frame with "
    "|P1P2| = 1 (a single photo has no scale; give a known_distance for metres)"
)

NO_SCALE_AXES = (
    "lines alone: the exported camera is at the origin of the axes' frame (a single photo "
    "has no scale; measure a rectangle with a known_distance for metres)"
)


def _solve(m: Measurement) -> CameraResult:
    if not m.solvable:
        raise InputError("nothing to export yet: measure a rectangle or lines along two axes")
    with np.errstate(all="ignore"):
        try:
            return orient_camera_problem(camera_problem_of_json(m.doc))
        except InputError:
            raise
        except ArithmeticError as exc:  # DegenerateConfigurationError
            raise InputError(
                f"nothing to export: no camera from this measurement ({exc})"
            ) from None


def placed_result(result: CameraResult) -> dict[str, Any]:
    """The result JSON with the camera placed (see the module docstring); its
    ``warnings`` say when the unit is |P1P2|.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> from photogeom.parallelogram import camera_problem_from_json, orient_camera
    >>> doc = default_measurement()
    >>> del doc["parallelograms"][0]["known_distance"], doc["_photo"]
    >>> out = placed_result(orient_camera(**camera_problem_from_json(doc)))
    >>> P2 = out["parallelograms"][0]["object_points"][1]
    >>> [round(v, 6) + 0.0 for v in P2], out["warnings"][-1][:22]
    ([1.0, 0.0, 0.0], 'no known distance: the')
    """
    out = result.to_json()
    if out["camera"]["projection_centre"] is not None:
        return out
    if not result.parallelograms:  # axis lines alone: the camera at the origin
        out["camera"]["projection_centre"] = [0.0, 0.0, 0.0]
        out["warnings"] = [*result.warnings, NO_SCALE_AXES]
        return out
    item = result.parallelograms[0]
    R = np.asarray(result.camera.rotation_matrix, float)
    m = np.asarray(item.model_points, float)  # photo camera frame, |P1| = 1
    scale = 1.0 / float(np.linalg.norm(m[1] - m[0]))  # |P1P2| = 1
    X0 = -scale * R @ m[0]  # P1 = X0 + scale R m1 = 0
    out["camera"]["projection_centre"] = X0.tolist()
    out["parallelograms"][0]["object_points"] = (X0 + scale * m @ R.T).tolist()
    out["warnings"] = [*result.warnings, NO_SCALE]
    return out


def _adjusted_corners(result: CameraResult) -> np.ndarray:
    """The first rectangle's corners (4, 2) in pixels, projected from its model points."""
    m = np.asarray(result.parallelograms[0].model_points, float)
    c = result.camera.focal_length
    u0, v0 = (float(v) for v in result.camera.principal_point)
    x, y = -c * m[:, 0] / m[:, 2], -c * m[:, 1] / m[:, 2]
    return np.column_stack([u0 + x, v0 - y])


def _rectified_png(m: Measurement, result: CameraResult) -> bytes:
    if not result.parallelograms:
        raise InputError("the rectified plane needs a rectangle: measure one")
    item = result.parallelograms[0]
    rect = rectify_parallelogram(
        m.photo.image,
        _adjusted_corners(result),
        float(item.width_height_ratio),
        float(item.angle_deg),
        max_side=RECTIFIED_MAX_SIDE,
    )
    image = Image.fromarray(rect.image)
    info = PngImagePlugin.PngInfo()
    dpi = None
    if item.object_points is not None:
        P = np.asarray(item.object_points, float)
        height = float(np.linalg.norm(P[3] - P[0]))  # |P1P4| in object units
        per_unit = rect.pixels_per_unit / height
        info.add_text("photogeom:pixels_per_unit", f"{per_unit:.9g}")
        dpi = (per_unit * 0.0254, per_unit * 0.0254)  # pHYs holds pixels per metre
        _scale_bar(image, per_unit)
    out = io.BytesIO()
    image.save(out, "PNG", pnginfo=info, **({"dpi": dpi} if dpi else {}))
    return out.getvalue()


def _scale_bar(image: Image.Image, per_unit: float) -> None:
    """A bar of 1, 2, 5 x 10^k units (about a fifth of the width), bottom left."""
    w, h = image.size
    length = 10.0 ** np.floor(np.log10(max(w / 5 / per_unit, 1e-12)))
    for f in (5.0, 2.0):
        if f * length * per_unit <= w / 3:
            length *= f
            break
    px = length * per_unit
    draw = ImageDraw.Draw(image)
    x0, y0 = 10, h - 14
    draw.rectangle([x0 - 4, y0 - 16, x0 + px + 4, y0 + 8], fill=(255, 255, 255))
    draw.rectangle([x0, y0, x0 + px, y0 + 4], fill=(0, 0, 0))
    draw.text((x0, y0 - 14), f"{length:g} units", fill=(0, 0, 0))


def _photo_name(m: Measurement) -> str:
    """The photo's file name as the measurement gives it, reduced to safe characters."""
    name = str((m.source.get("_photo") or {}).get("name") or m.photo.name)
    return "".join(ch for ch in name if ch.isalnum() or ch in "._-")[:80] or "photo.png"


def _with_photo_name(script: str, name: str) -> str:
    """The Blender script with the photo's file name as its background image: found
    beside Blender's working directory (the script says so when it is not there). The
    writer itself would put the lab's own absolute path there, which is not the user's."""
    unset = "'photo': None,"
    if script.count(unset) != 1:
        raise InputError("the Blender script could not be given the photo's name")
    return script.replace(unset, f"'photo': {name!r},")


def _camera_file(fmt: str, m: Measurement, placed: dict[str, Any]) -> bytes:
    model = camera_from_result(placed, image_size=m.photo.size)
    with tempfile.TemporaryDirectory(prefix="photogeom-photo-") as tmp:
        directory = Path(tmp)
        if fmt == "blender":
            script = write_blender(model, directory / "camera.py").read_text(encoding="utf-8")
            return _with_photo_name(script, _photo_name(m)).encode()
        if fmt == "opencv":
            return write_opencv(model, directory / "camera.yml").read_bytes()
        sparse = write_colmap(model, directory / "sparse", image_name=_photo_name(m))
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(sparse.iterdir()):
                archive.write(path, f"sparse/0/{path.name}")
        return out.getvalue()


def export_measurement(data: Any, fmt: str, *, store: Any = PHOTOS) -> tuple[bytes, str, str]:
    """(the file's bytes, its name, its media type) of one export of a measurement.

    Raises
    ------
    InputError
        An unknown format, a malformed measurement, or one that gives no camera yet.

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> body, name, mimetype = export_measurement(default_measurement(), "opencv")
    >>> name, body.splitlines()[0]
    ('photogeom-camera.yml', b'%YAML:1.0')
    """
    if fmt not in EXPORTS:
        raise InputError(
            f"export format {str(fmt)[:20]!r} is unknown; valid formats are {', '.join(EXPORTS)}"
        )
    m = read_measurement(data, store=store)
    result = _solve(m)
    name, mimetype = EXPORTS[fmt]
    if fmt == "rectified":
        with np.errstate(all="ignore"):
            return _rectified_png(m, result), name, mimetype
    placed = placed_result(result)
    if fmt == "orient":
        doc = {**m.source, "_result": placed}  # a comment: photogeom orient solves it
        body = orjson.dumps(doc, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY)
        return body, name, mimetype
    return _camera_file(fmt, m, placed), name, mimetype
