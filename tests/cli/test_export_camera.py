"""``photogeom export-camera``: each format through the command line, and every refusal as
one line with exit code 2."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from export.export_cases import SHOTS, camera_block_result, orient_result
from light_install import run_light
from photogeom.cli import EXTRA_MODULES, main

cv2 = pytest.importorskip("cv2")
ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "facade_exterior_orientation.json"


def _write(tmp_path, result, name="result.json"):
    path = tmp_path / name
    path.write_text(json.dumps(result))
    return str(path)


def _ok(capsys, *args):
    code = main(["export-camera", *map(str, args)])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out, err


def _refused(capsys, *args, match):
    try:
        code = main(["export-camera", *map(str, args)])
    except SystemExit as exc:  # argparse: a bad option, before any work
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert match in lines[0], lines[0]
    return lines[0]


def _png(path, width, height):
    assert cv2.imwrite(str(path), np.zeros((height, width), np.uint8))
    return path


def test_orient_then_export_to_opencv_gives_the_example_pixels_back(tmp_path, capsys):
    assert main(["orient", str(EXAMPLE)]) == 0
    result = _write(tmp_path, json.loads(capsys.readouterr().out))
    out, err = _ok(
        capsys,
        result,
        "--format",
        "opencv",
        "--image-size",
        1280,
        960,
        "--principal-point",
        640,
        480,
        "--out",
        tmp_path / "camera.yml",
    )
    assert out.startswith("wrote ") and "OpenCV FileStorage YAML, 1280 x 960 px" in out
    assert err == ""
    fs = cv2.FileStorage(str(tmp_path / "camera.yml"), cv2.FILE_STORAGE_READ)
    K, rvec, tvec = (fs.getNode(n).mat() for n in ("camera_matrix", "rvec", "tvec"))
    fs.release()
    example = json.loads(EXAMPLE.read_text())
    corners = np.array([[0, 0, 0], [8, 0, 0], [8, 0, 6], [0, 0, 6]], float)  # m, "_comment"
    uv, _ = cv2.projectPoints(corners, rvec, tvec, K, np.zeros(5))
    # the example's corners are noise-free: 1e-6 of the image size
    np.testing.assert_allclose(uv.reshape(-1, 2), example["image_points"], atol=1e-6 * 1280)


def test_colmap_takes_the_photo_name_and_size(tmp_path, capsys):
    pycolmap = pytest.importorskip("pycolmap")
    shot = SHOTS["portrait"]
    photo = _png(tmp_path / "facade.png", *shot.image_size)
    result = _write(tmp_path, orient_result(shot))
    out, _ = _ok(capsys, result, "--format", "colmap", "--image", photo, "--out", tmp_path / "m")
    assert "COLMAP text model, 960 x 1280 px" in out and "4 corners" in out
    rec = pycolmap.Reconstruction(str(tmp_path / "m"))
    assert rec.image(1).name == "facade.png"
    assert (rec.camera(1).width, rec.camera(1).height) == (960, 1280)


def test_blender_gets_the_photo_as_background(tmp_path, capsys):
    shot = SHOTS["landscape"]
    photo = _png(tmp_path / "facade.png", *shot.image_size)
    result = _write(tmp_path, camera_block_result(shot))
    out, _ = _ok(
        capsys,
        result,
        "--format",
        "blender",
        "--image",
        photo,
        "--image-size",
        1280,
        960,
        "--out",
        tmp_path / "camera.py",
    )
    assert "Blender script" in out and "8 corners" in out
    text = (tmp_path / "camera.py").read_text()
    start = text.index("CAMERA = ") + len("CAMERA = ")
    values = ast.literal_eval(text[start : text.index("\n\n\n", start)])
    assert values["photo"] == str(photo.resolve())
    assert values["image_size"] == [1280, 960]
    assert values["lens_mm"] == pytest.approx(1150.0 * 36 / 1280, rel=1e-12)


def test_a_suspicious_image_size_is_written_with_a_warning(tmp_path, capsys):
    result = _write(tmp_path, camera_block_result(SHOTS["landscape"]))
    _, err = _ok(
        capsys,
        result,
        "--format",
        "opencv",
        "--image-size",
        640,
        480,
        "--out",
        tmp_path / "camera.yml",
    )
    assert err.startswith("photogeom export-camera: warning: the principal point (652.25, 471.5)")


@pytest.mark.parametrize(
    ("change", "extra", "match"),
    [
        ("no_pose", [], "this result has no exterior orientation: give object_points"),
        ("failed", [], "status is 'degenerate'"),
        ("no_pp", [], "holds no principal point"),
        (None, ["--principal-point", "1", "2"], "holds the principal point (652.25, 471.5) px"),
        (None, ["--out-is-dir"], "is a directory"),
    ],
)
def test_a_bad_result_is_one_line(tmp_path, capsys, change, extra, match):
    result = orient_result(SHOTS["landscape"])
    if change == "no_pose":
        result["exterior_orientation"] = None
        result.pop("camera", None)
    elif change == "failed":
        result.update(status="degenerate", message="three corners on one line")
    elif change == "no_pp":
        result.pop("camera", None)
    out = tmp_path / "camera.yml"
    if extra == ["--out-is-dir"]:
        out.mkdir()
        extra = []
    _refused(
        capsys,
        _write(tmp_path, result),
        "--format",
        "opencv",
        "--image-size",
        1280,
        960,
        "--out",
        out,
        *extra,
        match=match,
    )


def test_bad_options_are_one_line(tmp_path, capsys):
    result = _write(tmp_path, camera_block_result(SHOTS["landscape"]))
    out = tmp_path / "camera.yml"
    _refused(
        capsys,
        result,
        "--format",
        "opencv",
        "--out",
        out,
        match="give the image size: --image PHOTO or --image-size W H",
    )
    _refused(
        capsys,
        result,
        "--format",
        "maya",
        "--image-size",
        1,
        1,
        "--out",
        out,
        match="invalid choice: 'maya'",
    )
    _refused(
        capsys,
        result,
        "--format",
        "opencv",
        "--image-size",
        0,
        960,
        "--out",
        out,
        match="expected an integer from 1 to 1000000",
    )
    _refused(
        capsys,
        result,
        "--format",
        "opencv",
        "--image-size",
        640,
        480,
        "--out",
        tmp_path / "camera.json",
        match="ending in .yml or .yaml",
    )
    _refused(
        capsys,
        tmp_path / "none.json",
        "--format",
        "opencv",
        "--image-size",
        640,
        480,
        "--out",
        out,
        match="No such file or directory",
    )
    photo = _png(tmp_path / "p.png", 640, 480)
    _refused(
        capsys,
        result,
        "--format",
        "opencv",
        "--image",
        photo,
        "--image-size",
        640,
        481,
        "--out",
        out,
        match="--image-size 640 481 differs from the photo's 640 x 480 pixels",
    )
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    _refused(
        capsys,
        result,
        "--format",
        "blender",
        "--image",
        text,
        "--out",
        tmp_path / "c.py",
        match="not a PNG or JPEG file",
    )
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    _refused(
        capsys,
        bad,
        "--format",
        "colmap",
        "--image-size",
        9,
        9,
        "--out",
        tmp_path / "m",
        match="not a JSON file",
    )
    assert not out.exists() and not (tmp_path / "m").exists()


def test_export_camera_works_in_a_light_install(tmp_path):
    blocked = (*EXTRA_MODULES["lab"], *EXTRA_MODULES["parquet"], "werkzeug", "cv2")
    result = _write(tmp_path, camera_block_result(SHOTS["landscape"]))
    for fmt, out in (("opencv", "c.yml"), ("colmap", "m"), ("blender", "c.py")):
        proc = run_light(
            [
                "export-camera",
                result,
                "--format",
                fmt,
                "--image-size",
                "1280",
                "960",
                "--out",
                str(tmp_path / out),
            ],
            blocked,
        )
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.startswith("wrote ")
