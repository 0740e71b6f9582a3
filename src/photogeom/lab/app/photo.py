"""The photo mode of the parallelogram sheet: orient a real photo from four corners.

A page of the lab at ``/photo``. It starts from the Middlebury motorcycle image that ships
with scikit-image (left view; its calibration: focal length 994.978 px, principal point
(311.193, 254.877) px) with the corners on the front of the shelf, which is seen nearly
face-on: the focal length is not estimable from it, and the message bar says so as a
teaching point (neutral styling), not an error. A second embedded sample, a chessboard on
a table rendered by a camera with c = 800 px (:func:`photogeom.lab.app.photo_model.sample_photo`),
shows the focal length estimated beside the known one. Any PNG or JPEG photo
can be loaded instead (checked with PIL: type, size in bytes and pixels, integrity — a
clear message for anything else, and the page keeps working). The four corners are
circles on the photo that can be dragged (Plotly editable shapes) or typed. Every change
calls :func:`photogeom.orient_parallelogram` twice — with the focal length estimated from
the rectangle (eq. 19, with its standard deviation from the refinement) and, when one is
known, with the calibrated one (which also gives the rectangularity test of eq. 20) — and
shows the estimated beside the calibrated focal length, the pose, the test, and the plane
rectified to its true width/height ratio (:func:`photogeom.imaging.rectify.rectify_parallelogram`).
The pose is given in a frame on the rectangle: origin P1, X along P1P2, Y along P1P4,
Z = X x Y, in units of the height |P1P4| (a single photo has no scale).
The result downloads as the JSON of :meth:`photogeom.parallelogram.OrientationResult.to_json`
(docs/parallelogram.md), the rectified plane as PNG.

Hooks into the app (``server.py``): :func:`page` for the path, :func:`menu_link` for the
header and :func:`register` for the callbacks and the photo endpoint. The page is built in
private modules: ``_photo_figure`` (the Plotly figure), ``_photo_layout`` (the page) and
``_photo_callbacks`` (what every input does); the analysis is :mod:`photogeom.lab.app.photo_model`.
"""

from __future__ import annotations

from photogeom.lab.app._photo_callbacks import register
from photogeom.lab.app._photo_figure import figure
from photogeom.lab.app._photo_layout import GRAPH_CONFIG, INFO_STYLE, PAGE, menu_link, page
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
    "GRAPH_CONFIG",
    "INFO_STYLE",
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
    "figure",
    "menu_link",
    "page",
    "parse_corners",
    "parse_principal_point",
    "register",
    "sample_corners",
    "sample_photo",
]
