"""The photo tool of the lab (``/photo``): match a camera to a photo.

A page of the lab for matching a camera to a real photo, as fSpy and Fuga do, solved by
:func:`photogeom.orient_camera` (van den Heuvel 1997, with lines along the object axes):
segments drawn along edges parallel to the object frame's X, Y and Z axes (red, green,
blue), any number per axis, and rectangles in the planes xy, xz and yz, placed by their four
corners. A loupe magnifies the photo while an end or a corner is placed or dragged, the
arrow keys nudge it by 0.1 px (Shift: 1 px), and every edit can be undone. Every edit posts
the measurement to ``/api/photo/solve`` and the answer is drawn at once: the vanishing
points and the horizon (an arrow at the photo's edge for a vanishing point outside it), each
segment's residual as a halo from green to red, the focal length, pose and principal point
with their standard deviations (the truth beside them on the rendered scene), the tests,
and a check overlay (the plane's grid and a box drawn through the solved camera). The
measurement saves and loads as the JSON of ``photogeom orient``; the camera exports to
Blender, COLMAP and OpenCV, with the orient JSON and the rectified plane (docs/photo.md).

The page is plain JavaScript (``assets/photo*.js``, in parts; ``assets/photo.css``) over the JSON
endpoints of ``_photo_api`` (the contract is in docs/photo.md); Python builds the page's
frame (``_photo_layout``) and registers the endpoints (``_photo_callbacks``). Hooks into the
app (``server.py``): :func:`page`, :func:`menu_link` and :func:`register`.
"""

from __future__ import annotations

from photogeom.lab.app._photo_callbacks import register
from photogeom.lab.app._photo_layout import PAGE, menu_link, page
from photogeom.lab.app.photo_model import (
    DEFAULT_CORNERS,
    MAX_UPLOAD_BYTES,
    MAX_UPLOAD_PIXELS,
    MOTORCYCLE_FOCAL,
    PHOTOS,
    SAMPLE_FOCAL,
    Analysis,
    Photo,
    analyse,
    decode_upload,
    default_photo,
    parse_corners,
    parse_principal_point,
    sample_corners,
    sample_photo,
)

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "MOTORCYCLE_FOCAL",
    "PAGE",
    "PHOTOS",
    "SAMPLE_FOCAL",
    "Analysis",
    "Photo",
    "analyse",
    "decode_upload",
    "default_photo",
    "menu_link",
    "page",
    "parse_corners",
    "parse_principal_point",
    "register",
    "sample_corners",
    "sample_photo",
]
