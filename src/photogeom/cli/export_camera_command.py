"""``photogeom export-camera``: the camera of an orientation for Blender, COLMAP or OpenCV.

``photogeom export-camera RESULT.json --format blender|colmap|opencv --out OUT`` reads the
output of ``photogeom orient`` (:func:`photogeom.export.camera_from_result`) and writes a
Blender script (OUT.py), a COLMAP text model (the directory OUT) or an OpenCV FileStorage
YAML file (OUT.yml); docs/export.md. The image size comes from ``--image PHOTO`` (its PNG
or JPEG header) or ``--image-size W H``; the principal point from the result or
``--principal-point U V``. Nothing of the lab is imported: this works in a light install.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from photogeom.cli._bounds import bounded_float, bounded_int, file_name
from photogeom.errors import InputError
from photogeom.export import (
    FORMATS,
    MAX_IMAGE_SIDE,
    camera_from_result,
    check_output,
    image_size_of,
    write_blender,
    write_colmap,
    write_opencv,
)

__all__ = ["register", "run"]

#: The largest principal-point coordinate accepted, pixels.
MAX_PRINCIPAL_COORDINATE = 1e7

_EPILOG = """\
outputs:
  blender  OUT.py: a script; run it with `blender --python OUT.py` (camera, sensor, focal
           length, lens shift, pose, render size, the photo as background, the corners)
  colmap   OUT (a directory): cameras.txt (PINHOLE), images.txt (cam_from_world and the
           corners' pixels), points3D.txt (the corners)
  opencv   OUT.yml: cv2.FileStorage YAML (camera_matrix, dist_coeffs, rvec, tvec,
           image_width, image_height, rotation_matrix, the corners)
pixels: photogeom's frame, the centre of the top-left pixel at (0, 0), u right, v down
(OpenCV's too; COLMAP's is shifted by +0.5, and the COLMAP files are written so)."""


def register(subparsers: Any) -> None:
    """Add the ``export-camera`` subcommand.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> args = build_parser().parse_args(
    ...     ["export-camera", "r.json", "--format", "opencv", "--image-size", "640", "480",
    ...      "--out", "camera.yml"])
    >>> args.format, args.image_size, args.principal_point
    ('opencv', [640, 480], None)
    """
    parser = subparsers.add_parser(
        "export-camera",
        help="write the camera of an orient result for Blender, COLMAP or OpenCV",
        description="Write the camera of RESULT.json (the output of photogeom orient, with an "
        "exterior orientation) as a Blender script, a COLMAP text model or an OpenCV YAML file.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    side = bounded_int(1, MAX_IMAGE_SIDE)
    coordinate = bounded_float(-MAX_PRINCIPAL_COORDINATE, MAX_PRINCIPAL_COORDINATE)
    parser.add_argument("result", help="result JSON of photogeom orient")
    parser.add_argument("--format", required=True, choices=FORMATS, help="the output format")
    parser.add_argument(
        "--out", required=True, help="output: OUT.py (blender), a directory (colmap), OUT.yml"
    )
    parser.add_argument("--image", metavar="PHOTO", help="the photo (PNG or JPEG): its size")
    parser.add_argument(
        "--image-size",
        nargs=2,
        type=side,
        metavar=("W", "H"),
        help=f"image width and height, pixels, 1 to {MAX_IMAGE_SIDE:,} (default: from --image)",
    )
    parser.add_argument(
        "--principal-point",
        nargs=2,
        type=coordinate,
        metavar=("U", "V"),
        help="principal point, pixels (when the result holds none), "
        f"{-MAX_PRINCIPAL_COORDINATE:g} to {MAX_PRINCIPAL_COORDINATE:g}",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the camera file(s); prints what was written, warnings on stderr; returns 0.
    Errors are PhotogeomErrors or OSErrors (one line, exit 2, in the dispatcher)."""
    check_output(args.format, args.out)
    size = _image_size(args)
    model = camera_from_result(args.result, image_size=size, principal_point=args.principal_point)
    for warning in model.warnings:
        print(f"photogeom export-camera: warning: {warning}", file=sys.stderr)
    if args.format == "blender":
        out = write_blender(model, args.out, image=args.image)
        what = "Blender script"
    elif args.format == "colmap":
        name = Path(args.image).name if args.image is not None else "image.jpg"
        out = write_colmap(model, args.out, image_name=name)
        what = "COLMAP text model"
    else:
        out = write_opencv(model, args.out)
        what = "OpenCV FileStorage YAML"
    w, h = model.image_size
    print(
        f"wrote {file_name(str(out))}: {what}, {w} x {h} px, c = {model.focal_length:.6g} px, "
        f"{len(model.points)} corners"
    )
    return 0


def _image_size(args: argparse.Namespace) -> tuple[int, int]:
    """--image-size, else the size of --image; both given: they must agree."""
    if args.image is None and args.image_size is None:
        raise InputError("give the image size: --image PHOTO or --image-size W H")
    if args.image is None:
        return (args.image_size[0], args.image_size[1])
    read = image_size_of(args.image)
    if args.image_size is not None and tuple(args.image_size) != read:
        raise InputError(
            f"--image-size {args.image_size[0]} {args.image_size[1]} differs from the photo's "
            f"{read[0]} x {read[1]} pixels: give one of them"
        )
    return read
