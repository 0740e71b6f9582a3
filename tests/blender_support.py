"""Blender (``bpy``, Blender as a Python module) in a fresh process: run a camera script
that ``photogeom.export.write_blender`` wrote, and report what Blender made of it.

Shared by tests/export/test_blender.py and the photo tool's export tests (the API's and the
browser's), so that every one of them reads the script the same way.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

HAVE_BPY = importlib.util.find_spec("bpy") is not None
needs_bpy = pytest.mark.skipif(
    not HAVE_BPY, reason="bpy (Blender as a Python module) is not installed"
)

#: Runs the script in a fresh Blender scene, then reports what Blender made of it: the
#: render size, the normalised camera view of the given points, the empties, the faces of
#: the meshes, the background photos, the lens and sensor and the camera's position.
RUN_IN_BLENDER = r"""
import json, sys
import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

bpy.ops.wm.read_factory_settings(use_empty=True)
script, points = sys.argv[1], json.loads(sys.argv[2])
with open(script) as f:
    exec(compile(f.read(), script, "exec"), {"__name__": "__main__"})
scene = bpy.context.scene
cam = scene.camera
render = scene.render
w, h = render.resolution_x, render.resolution_y
ndc = [list(world_to_camera_view(scene, cam, Vector(p))) for p in points]
empties = {o.name: list(o.location) for o in bpy.data.objects if o.type == "EMPTY"}
meshes = [len(o.data.polygons) for o in bpy.data.objects if o.type == "MESH"]
backgrounds = [b.image.filepath for b in cam.data.background_images if b.image]
report = {"size": [w, h, render.resolution_percentage], "ndc": ndc, "empties": empties,
          "faces": meshes, "backgrounds": backgrounds, "fit": cam.data.sensor_fit,
          "show_background": cam.data.show_background_images, "camera": cam.name,
          "lens": cam.data.lens, "sensor": cam.data.sensor_width,
          "location": list(cam.matrix_world.translation)}
print("REPORT " + json.dumps(report))
"""


def blender_report(
    script: str | Path, points: Sequence[Sequence[float]] = (), cwd: str | Path | None = None
) -> dict[str, Any]:
    """What Blender made of ``script`` (see :data:`RUN_IN_BLENDER`), run in ``cwd``."""
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            RUN_IN_BLENDER,
            str(script),
            json.dumps([list(map(float, p)) for p in points]),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=cwd,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("REPORT ")]
    assert proc.returncode == 0 and lines, proc.stderr[-2000:]
    report: dict[str, Any] = json.loads(lines[-1][len("REPORT ") :])
    return report
