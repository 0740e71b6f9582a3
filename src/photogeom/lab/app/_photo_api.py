"""The photo tool's JSON endpoints (docs/photo.md), on the lab's Flask server.

- ``POST /api/photo/solve``: the measurement (the input JSON of ``photogeom orient`` with
  ``_photo`` naming the photo) -> everything the page draws
  (:func:`~photogeom.lab.app._photo_solve.solve_measurement`);
- ``POST /api/photo/export/<fmt>``: the measurement -> a file (blender, colmap, opencv,
  orient, rectified; :mod:`._photo_exports`);
- ``GET /api/photo/examples``: the rendered scene with its truth and the Middlebury photo;
- ``POST /api/photo/upload?name=<file name>``: the image bytes -> its key, name and size.

A refused request is status 400 with ``{"error": "<one sentence>"}``. The lab's guard
(:class:`~photogeom.lab.app._security.LabGuard`) has already checked the Host, the
origin and the body's length before these run.
"""

from __future__ import annotations

import contextlib
import logging
from functools import cache
from typing import Any

import orjson
from flask import Flask, Response, request
from werkzeug.exceptions import ClientDisconnected

from photogeom.errors import InputError, PhotogeomError
from photogeom.lab.app._photo_exports import export_measurement
from photogeom.lab.app._photo_scene import default_measurement, scene_photo
from photogeom.lab.app._photo_solve import solve_measurement, truth_of
from photogeom.lab.app._photo_sources import (
    DEFAULT_CORNERS,
    MOTORCYCLE_FOCAL,
    MOTORCYCLE_PP,
    PHOTOS,
    decode_image_bytes,
    default_photo,
    sample_measurement,
    sample_photo,
)

__all__ = ["PHOTO_API", "examples", "register_photo_api"]

#: The addresses of the photo tool's API.
PHOTO_API = "/api/photo/"
log = logging.getLogger(__name__)
_JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def _json(value: Any, status: int = 200) -> Response:
    response = Response(orjson.dumps(value, option=_JSON_OPTIONS), status=status)
    response.mimetype = "application/json"
    response.headers["Cache-Control"] = "no-store"
    return response


def _refusal(sentence: str) -> Response:
    return _json({"error": " ".join(sentence.split())[:400]}, 400)


def _request_body() -> bytes:
    """The request's whole body; InputError when it ended before its Content-Length.

    A client that stops sending (a closed tab, a dropped connection) leaves a short body:
    werkzeug's stream raises ``ClientDisconnected``, gunicorn's length reader simply
    stops, so the bytes are counted here, and the answer names the cut instead of
    calling the photo or the JSON unreadable.
    """
    expected = request.content_length
    chunks = []
    with contextlib.suppress(ClientDisconnected):
        while chunk := request.stream.read(1 << 16):
            chunks.append(chunk)
    raw = b"".join(chunks)
    if expected is not None and len(raw) < expected:
        raise InputError(
            f"the request's body ended after {len(raw):,} of its {expected:,} bytes "
            "(the upload was cut off): send it again"
        )
    return raw


def _body_json() -> Any:
    """The request's body as JSON; PhotogeomError (InputError) when it is not."""
    raw = _request_body()
    if not raw:
        raise InputError("the request has no body: send the measurement as JSON")
    try:
        return orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        raise InputError(f"the body is not JSON ({str(exc)[:80]})") from None


def _motorcycle_measurement() -> dict[str, Any]:
    """The Middlebury photo's shelf front (seen nearly face-on: the focal length is not
    estimable from it, so its calibrated one is given)."""
    photo = default_photo()
    return {
        "frame": "pixel",
        "principal_point": list(MOTORCYCLE_PP),
        "focal_length": MOTORCYCLE_FOCAL,
        "sigma": 1.0,
        "parallelograms": [
            {"image_points": [list(p) for p in DEFAULT_CORNERS], "shape": "rectangle"}
        ],
        "_photo": {"key": photo.key, "name": photo.name, "size": list(photo.size)},
    }


@cache
def examples() -> bytes:
    """The body of ``GET /api/photo/examples``: the rendered scene (its truth known),
    the Middlebury motorcycle (its calibration known), and the rendered chessboard (one
    rectangle gives the focal length; its camera known).

    Examples
    --------
    >>> import orjson
    >>> [e["key"] for e in orjson.loads(examples())]
    ['scene', 'motorcycle', 'chessboard']
    """
    out = []
    # the photos are built in and paired with their measurements here: no store lookup
    for photo, doc in (
        (scene_photo(), default_measurement()),
        (default_photo(), _motorcycle_measurement()),
        (sample_photo(), sample_measurement()),
    ):
        out.append(
            {
                "key": photo.key,
                "name": photo.name,
                "size": list(photo.size),
                "measurement": doc,
                "truth": truth_of(photo),
            }
        )
    return orjson.dumps(out, option=_JSON_OPTIONS)


def register_photo_api(server: Flask) -> None:
    """Add the photo tool's endpoints to the lab's Flask server.

    Examples
    --------
    >>> from flask import Flask
    >>> server = Flask(__name__)
    >>> register_photo_api(server)
    >>> client = server.test_client()
    >>> client.post("/api/photo/solve", data=b"[1,").get_json()["error"][:22]
    'the body is not JSON ('
    """

    @server.post(PHOTO_API + "solve")
    def photo_solve() -> Response:
        try:
            return _json(solve_measurement(_body_json()))
        except PhotogeomError as exc:
            return _refusal(str(exc))

    @server.post(PHOTO_API + "export/<fmt>")
    def photo_export(fmt: str) -> Response:
        try:
            body, name, mimetype = export_measurement(_body_json(), fmt)
        except PhotogeomError as exc:
            return _refusal(str(exc))
        response = Response(body, mimetype=mimetype)
        response.headers["Content-Disposition"] = f'attachment; filename="{name}"'
        response.headers["Cache-Control"] = "no-store"
        return response

    @server.post(PHOTO_API + "upload")
    def photo_upload() -> Response:
        try:
            photo = decode_image_bytes(_request_body(), request.args.get("name"))
        except PhotogeomError as exc:
            return _refusal(str(exc))
        PHOTOS.put(photo)
        return _json({"key": photo.key, "name": photo.name, "size": list(photo.size)})

    @server.get(PHOTO_API + "examples")
    def photo_examples() -> Response:
        response = Response(examples(), mimetype="application/json")
        response.headers["Cache-Control"] = "no-store"
        return response
