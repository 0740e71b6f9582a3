"""photogeom.export.blender: the script run by Blender (``bpy`` as a module, in a subprocess),
its camera projecting the corners to the measured pixels (world_to_camera_view)."""

from __future__ import annotations

import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

from blender_support import blender_report, needs_bpy
from export.export_cases import SHOTS, Shot, camera_block_result, make_shot, orient_result
from photogeom.core.camera import FrameCamera
from photogeom.errors import InputError
from photogeom.export import blender_values, camera_from_result, write_blender


def _pixels(report):
    """Blender's normalised view (x right, y up, (0, 0) at the image's bottom-left corner)
    -> photogeom's pixel frame (the centre of the top-left pixel at (0, 0), v down)."""
    w, h, _ = report["size"]
    ndc = np.array(report["ndc"])
    return np.stack([ndc[:, 0] * w - 0.5, (1.0 - ndc[:, 1]) * h - 0.5], axis=-1), ndc[:, 2]


@needs_bpy
def test_blender_runs_the_script_and_its_camera_projects_the_corners_to_the_measured_pixels(
    shot, tmp_path
):
    # bpy 4.4 prints "numpy.core.multiarray failed to import" at import with numpy 2: its
    # own numpy bridge is lost, the camera API (mathutils, bpy_extras) is not.
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    script = write_blender(model, tmp_path / "camera.py")
    report = blender_report(script, shot.object_points)
    assert report["size"] == [*shot.image_size, 100]
    assert report["fit"] == (
        "HORIZONTAL" if shot.image_size[0] >= shot.image_size[1] else "VERTICAL"
    )
    uv, depth = _pixels(report)
    tol = 1e-6 * max(shot.image_size)  # pixels: 1e-6 of the image size (Blender works in float32)
    np.testing.assert_allclose(uv, shot.pixels, atol=tol)
    d = np.linalg.norm(shot.camera.to_camera_frame(shot.object_points), axis=-1)
    assert (depth > 0).all() and (depth < d + 1e-4).all()  # in front, at most the distance
    assert sorted(report["empties"]) == ["P1", "P2", "P3", "P4"]
    np.testing.assert_allclose(
        [report["empties"][f"P{i + 1}"] for i in range(4)], shot.object_points, atol=1e-5
    )  # m, float32
    assert report["faces"] == [1]
    assert report["backgrounds"] == [] and report["camera"] == "photogeom camera"


def _png(path, width, height):
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    rows = b"".join(b"\x00" + bytes(width) for _ in range(height))

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )
    return path


@needs_bpy
def test_the_photo_is_the_background_and_two_parallelograms_give_two_faces(tmp_path):
    shot = SHOTS["landscape"]
    photo = _png(tmp_path / "facade.png", *shot.image_size)
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    script = write_blender(model, tmp_path / "camera.py", image=photo)
    report = blender_report(script, model.points)
    assert report["backgrounds"] == [str(photo)] and report["show_background"]
    assert report["faces"] == [2] and len(report["empties"]) == 8
    uv, _ = _pixels(report)
    np.testing.assert_allclose(uv, shot.pixels_of(model.points), atol=1e-6 * 1280)  # pixels


@needs_bpy
def test_a_missing_photo_leaves_the_camera_without_background(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    script = write_blender(model, tmp_path / "camera.py", image=tmp_path / "gone.png")
    report = blender_report(script, shot.object_points)
    assert report["backgrounds"] == []


def test_the_lens_shift_is_a_fraction_of_the_larger_side():
    shot = SHOTS["portrait"]  # 960 x 1280: the height is the larger side
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    v = blender_values(model)
    assert v["sensor_fit"] == "VERTICAL" and v["sensor_height_mm"] == 36.0
    assert v["lens_mm"] == pytest.approx(1400.0 * 36.0 / 1280, rel=1e-9)
    assert v["shift_x"] == pytest.approx((479.5 - 470.2) / 1280, abs=1e-12)
    assert v["shift_y"] == pytest.approx((655.9 - 639.5) / 1280, abs=1e-12)


def test_the_script_is_python_with_the_numbers_exact(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    text = write_blender(model, tmp_path / "camera.py").read_text()
    compile(text, "camera.py", "exec")
    assert repr(float(model.rotation_matrix[0, 1])) in text  # repr: the float round-trips


def test_a_script_name_not_ending_in_py_is_refused(tmp_path):
    shot = SHOTS["landscape"]
    model = camera_from_result(camera_block_result(shot), image_size=shot.image_size)
    with pytest.raises(InputError, match=r"ending in \.py"):
        write_blender(model, tmp_path / "camera.txt")


#: Renders the script's scene with Cycles (the face of the corners white, the rest
#: transparent) to a PNG, at the photo's size.
RENDER_IN_BLENDER = r"""
import sys
import bpy

bpy.ops.wm.read_factory_settings(use_empty=True)
script, out = sys.argv[1], sys.argv[2]
with open(script) as f:
    exec(compile(f.read(), script, "exec"), {"__name__": "__main__"})
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 64
scene.cycles.use_denoising = False
scene.render.film_transparent = True
scene.render.filepath = out
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGBA"
material = bpy.data.materials.new("white")
material.use_nodes = True
nodes = material.node_tree.nodes
nodes.clear()
emission = nodes.new("ShaderNodeEmission")
output = nodes.new("ShaderNodeOutputMaterial")
material.node_tree.links.new(emission.outputs[0], output.inputs[0])
bpy.data.objects["parallelograms"].data.materials.append(material)
bpy.ops.render.render(write_still=True)
"""


def _polygon_area_centroid(p):
    """Shoelace area and centroid of a polygon (N, 2)."""
    x, y = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    return abs(area), np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area)


@needs_bpy
def test_blenders_renderer_draws_the_face_on_the_measured_corners(tmp_path):
    cv2 = pytest.importorskip("cv2")
    # a small photo, so that the render takes a few seconds; principal point off-centre
    shot = make_shot(
        "small", 290.0, [2.0, -14.0, 1.8], [95.0, -15.0, 4.0], [163.3, 116.6], (320, 240)
    )
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    script = write_blender(model, tmp_path / "camera.py")
    png = tmp_path / "render.png"
    proc = subprocess.run(
        [sys.executable, "-c", RENDER_IN_BLENDER, str(script), str(png)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0 and png.exists(), proc.stderr[-2000:]
    alpha = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)[:, :, 3] / 255.0
    assert alpha.shape == (240, 320)
    # pixel (i, j) of the render covers [j - 0.5, j + 0.5] x [i - 0.5, i + 0.5] of
    # photogeom's pixel frame: the coverage's area and centroid are the polygon's
    area, centroid = _polygon_area_centroid(shot.pixels)
    rows, cols = np.mgrid[: alpha.shape[0], : alpha.shape[1]]
    rendered = np.array([(alpha * cols).sum(), (alpha * rows).sum()]) / alpha.sum()
    assert alpha.sum() == pytest.approx(area, rel=5e-4)  # px^2 (Monte Carlo edges: 64 samples)
    np.testing.assert_allclose(rendered, centroid, atol=0.01)  # px; half a pixel off would fail


@needs_bpy
def test_map_coordinates_are_moved_to_an_origin_near_the_scene_for_single_precision(tmp_path):
    base = SHOTS["landscape"]
    shift = np.array([512_345.678, 5_234_567.891, 412.5])  # UTM-like metres
    cam = base.camera
    moved = FrameCamera(cam.principal_distance, cam.projection_centre + shift, cam.rotation_matrix)
    shot = Shot(
        "utm", moved, base.principal_point, base.image_size, base.object_points + shift, base.pixels
    )
    model = camera_from_result(orient_result(shot), image_size=shot.image_size)
    values = blender_values(model)
    mean = np.vstack([shot.camera.projection_centre, shot.object_points]).mean(axis=0)
    np.testing.assert_array_equal(values["origin"], np.round(mean))  # whole metres
    report = blender_report(
        write_blender(model, tmp_path / "camera.py"), shot.object_points - values["origin"]
    )
    uv, _ = _pixels(report)
    # 1e-6 of the image size, as near the origin: the map coordinates cost no precision
    np.testing.assert_allclose(uv, shot.pixels, atol=1e-6 * 1280)
    np.testing.assert_allclose(
        [report["empties"][f"P{i + 1}"] for i in range(4)],
        shot.object_points - values["origin"],
        atol=1e-5,  # m: float32 of a few metres
    )
