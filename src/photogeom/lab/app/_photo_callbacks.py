"""The photo page's server hooks: the photo's bytes (``GET /api/photo/<key>``) and the photo
tool's JSON endpoints (:func:`~photogeom.lab.app._photo_api.register_photo_api`). The page
has no Dash callback: ``assets/photo.js`` talks to these endpoints directly."""

from __future__ import annotations

import orjson
from dash import Dash
from flask import Response

from photogeom.lab.app._photo_api import register_photo_api
from photogeom.lab.app.photo_model import PHOTO_URL, PHOTOS

__all__ = ["register"]


def _photo_bytes(key: str) -> Response:
    """The bytes of a loaded photo, or 404 with a JSON message."""
    photo = PHOTOS.get(key)
    if photo is None:
        body = orjson.dumps({"error": f"no photo {key!r}; load it again"})
        return Response(body, status=404, mimetype="application/json")
    response = Response(photo.data, mimetype=photo.mimetype)
    response.headers["Cache-Control"] = "public, max-age=86400, immutable"
    return response


def register(app: Dash) -> None:
    """The endpoint ``/api/photo/<key>`` (the photo's bytes) and the photo tool's API.

    Examples
    --------
    >>> from dash import Dash
    >>> from photogeom.lab.app.photo import register
    >>> app = Dash(__name__)
    >>> register(app)
    >>> rules = {rule.rule for rule in app.server.url_map.iter_rules()}
    >>> {"/api/photo/<key>", "/api/photo/solve", "/api/photo/examples"} <= rules
    True
    """
    app.server.get(f"{PHOTO_URL}<key>")(_photo_bytes)
    register_photo_api(app.server)
