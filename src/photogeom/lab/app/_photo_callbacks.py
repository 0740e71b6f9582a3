"""The photo page's callbacks: corners dragged, clicked or typed, a photo loaded or chosen,
the focal length, principal point and sigma read; downloads; the photo endpoint."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import orjson
from dash import Dash, Input, Output, Patch, State, ctx, dcc, no_update
from flask import Response
from numpy.typing import NDArray

from photogeom.errors import InputError
from photogeom.lab.app._photo_layout import message_style, views
from photogeom.lab.app.photo_model import (
    DEFAULT_CORNERS,
    MOTORCYCLE_FOCAL,
    PHOTO_URL,
    PHOTOS,
    SAMPLE_FOCAL,
    Photo,
    analyse,
    decode_upload,
    default_photo,
    format_corners,
    format_principal_point,
    parse_corners,
    parse_principal_point,
    sample_corners,
    sample_photo,
    upload_corners,
)
from photogeom.lab.render.plotly import encode_png

__all__ = ["register"]


def _clicked(click: dict[str, Any] | None, corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Move the corner nearest to a click on the photo (``clickData``) to it."""
    out = corners.copy()
    points = (click or {}).get("points") or []
    if not points or "x" not in points[0] or "y" not in points[0]:
        return out
    p = np.array([float(points[0]["x"]), float(points[0]["y"])])
    out[int(np.argmin(np.linalg.norm(out - p, axis=-1)))] = p
    return out


def _dragged(relayout: dict[str, Any] | None, corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Apply shape moves from ``relayoutData`` (``shapes[i].x0`` ...) to the corners."""
    out = corners.copy()
    if not relayout:
        return out
    for i in range(4):
        keys = [f"shapes[{i}].{k}" for k in ("x0", "x1", "y0", "y1")]
        if all(k in relayout for k in keys):
            x0, x1, y0, y1 = (float(relayout[k]) for k in keys)
            out[i] = ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
    return out


def _number(text: Any, name: str, *, optional: bool = False) -> float | None:
    s = "" if text is None else str(text).strip()
    if not s and optional:
        return None
    try:
        x = float(s)
    except ValueError:
        raise InputError(f"{name}: expected a positive number, got {s!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{name}: expected a positive number, got {s!r}")
    return x


def _photo_bytes(key: str) -> Response:
    """The bytes of a loaded photo, or 404 with a JSON message."""
    photo = PHOTOS.get(key)
    if photo is None:
        body = orjson.dumps({"error": f"no photo {key!r}; load it again"})
        return Response(body, status=404, mimetype="application/json")
    response = Response(photo.data, mimetype=photo.mimetype)
    response.headers["Cache-Control"] = "public, max-age=86400, immutable"
    return response


@dataclass
class _Step:
    """What one update changes: the photo, the corners, the texts of the focal length and
    the principal point, the inputs to rewrite (``no_update`` when unchanged), errors."""

    photo: Photo
    corners: NDArray[np.float64]
    focal_text: Any
    pp_text: Any
    focal_out: Any = no_update
    pp_out: Any = no_update
    name_out: Any = no_update
    errors: list[str] = field(default_factory=list)

    def switch(self, photo: Photo, corners: Any, focal: str) -> None:
        """Show ``photo`` with these corners, its calibrated focal length ``focal``."""
        self.photo = photo
        self.corners = np.asarray(corners)
        self.focal_out, self.name_out = focal, photo.name
        self.focal_text = focal
        self.pp_out = self.pp_text = format_principal_point(photo.principal_point)


def _apply_trigger(step: _Step, trigger: Any, values: dict[str, Any]) -> None:
    """Change ``step`` as the input that fired (``trigger``) asks."""
    if trigger == "pgp-upload":
        try:
            photo = decode_upload(values["contents"], values["filename"])
        except InputError as exc:
            step.errors.append(f"Could not load {exc}. The photo shown is kept.")
        else:
            PHOTOS.put(photo)
            step.switch(photo, upload_corners(photo), "")
    elif trigger == "pgp-reset":
        step.switch(default_photo(), DEFAULT_CORNERS, f"{MOTORCYCLE_FOCAL:g}")
    elif trigger == "pgp-sample":
        step.switch(sample_photo(), sample_corners(), f"{SAMPLE_FOCAL:g}")
    elif trigger == "pgp-graph" and "pgp-graph.clickData" in ctx.triggered_prop_ids:
        step.corners = _clicked(values["click"], step.corners)
    elif trigger == "pgp-graph":
        step.corners = _dragged(values["relayout"], step.corners)
    elif trigger == "pgp-corners":
        try:
            step.corners = parse_corners(values["corner_text"])
        except InputError as exc:
            step.errors.append(str(exc))


def _settings(step: _Step, sigma_text: Any) -> tuple[float | None, tuple[float, float], float]:
    """The focal length (None: unknown), principal point and sigma typed; a bad value is
    said in ``step.errors`` and replaced by the photo's own (or sigma = 1 px)."""
    try:
        focal = _number(step.focal_text, "focal length", optional=True)
    except InputError as exc:
        step.errors.append(str(exc) + "; the photo's own calibration is used")
        focal = None
    try:
        pp = parse_principal_point(step.pp_text)
    except InputError as exc:
        step.errors.append(str(exc) + "; the photo's own principal point is used")
        pp = step.photo.principal_point
    try:
        sigma = _number(sigma_text, "sigma") or 1.0
    except InputError as exc:
        step.errors.append(str(exc) + "; sigma = 1 px is used")
        sigma = 1.0
    return focal, pp, sigma


def _update(
    relayout: Any,
    click: Any,
    contents: Any,
    _reset: Any,
    _sample: Any,
    corner_text: Any,
    mode: Any,
    focal_text: Any,
    pp_text: Any,
    sigma_text: Any,
    filename: Any,
    state: Any,
) -> tuple[Any, ...]:
    """Every input of the page -> the store, figure, read-out, rectified plane, message."""
    trigger = ctx.triggered_id
    state = dict(state or {})
    photo = PHOTOS.get(str(state.get("key", ""))) or default_photo()
    shown = photo.key  # the photo in the figure before this update
    corners = np.asarray(state.get("corners", DEFAULT_CORNERS), dtype=float)
    step = _Step(photo, corners, focal_text, pp_text)
    values = {
        "contents": contents,
        "filename": filename,
        "click": click,
        "relayout": relayout,
        "corner_text": corner_text,
    }
    _apply_trigger(step, trigger, values)
    focal, pp, sigma = _settings(step, sigma_text)
    photo = step.photo
    w, h = photo.size
    corners = np.clip(step.corners, -0.5, [w - 0.5, h - 0.5])
    mode = str(mode or "estimate")
    an = analyse(photo, corners, mode=mode, sigma=sigma, focal_length=focal, principal_point=pp)
    full, table, src, msg = views(photo, an)
    fig: Any = full
    if photo.key == shown and trigger != "pgp-reset":
        # same photo: send only what moved (not the photo's click grid)
        fig = Patch()
        for i in (1, 2):
            fig["data"][i]["x"] = full["data"][i]["x"]
            fig["data"][i]["y"] = full["data"][i]["y"]
        fig["layout"]["shapes"] = full["layout"]["shapes"]
    text = " ".join([*step.errors, msg]).strip()
    info = bool(text) and not step.errors and an.message_kind == "info" and not an.rectify_message
    state = {
        "key": photo.key,
        "corners": corners.tolist(),
        "focal": focal,
        "pp": list(pp),
        "sigma": sigma,
        "mode": mode,
    }
    return (
        state,
        fig,
        table,
        src,
        text,
        "pg-message" + (" pg-visible" if text else "") + (" pgp-info" if info else ""),
        message_style("info" if info else "error"),
        format_corners(corners),
        step.focal_out,
        step.pp_out,
        step.name_out,
    )


def _save(_json: Any, _png: Any, state: Any) -> Any:
    """The result as JSON, or the rectified plane as PNG, for the download."""
    state = dict(state or {})
    photo = PHOTOS.get(str(state.get("key", ""))) or default_photo()
    an = analyse(
        photo,
        state.get("corners", DEFAULT_CORNERS),
        mode=str(state.get("mode", "estimate")),
        sigma=float(state.get("sigma", 1.0)),
        focal_length=state.get("focal"),
        principal_point=tuple(state["pp"]) if state.get("pp") else None,
    )
    if an.used is None:
        return no_update
    if ctx.triggered_id == "pgp-save-json":
        body = orjson.dumps(an.to_json(), option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY)
        return dcc.send_bytes(body, "photogeom-photo.json")
    if an.rectified is None:
        return no_update
    return dcc.send_bytes(encode_png(an.rectified.image), "photogeom-rectified.png")


def register(app: Dash) -> None:
    """The page's callbacks and the endpoint ``/api/photo/<key>`` (the photo's bytes).

    Examples
    --------
    >>> from dash import Dash
    >>> from photogeom.lab.app.photo import register
    >>> app = Dash(__name__)
    >>> register(app)
    >>> any(rule.rule == "/api/photo/<key>" for rule in app.server.url_map.iter_rules())
    True
    """
    app.server.get(f"{PHOTO_URL}<key>")(_photo_bytes)
    app.callback(
        Output("pgp-store", "data"),
        Output("pgp-graph", "figure"),
        Output("pgp-readout", "children"),
        Output("pgp-rectified", "src"),
        Output("pgp-message", "children"),
        Output("pgp-message", "className"),
        Output("pgp-message", "style"),
        Output("pgp-corners", "value"),
        Output("pgp-focal", "value"),
        Output("pgp-pp", "value"),
        Output("pgp-photo-name", "children"),
        Input("pgp-graph", "relayoutData"),
        Input("pgp-graph", "clickData"),
        Input("pgp-upload", "contents"),
        Input("pgp-reset", "n_clicks"),
        Input("pgp-sample", "n_clicks"),
        Input("pgp-corners", "value"),
        Input("pgp-mode", "value"),
        Input("pgp-focal", "value"),
        Input("pgp-pp", "value"),
        Input("pgp-sigma", "value"),
        State("pgp-upload", "filename"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )(_update)
    app.callback(
        Output("pgp-download", "data"),
        Input("pgp-save-json", "n_clicks"),
        Input("pgp-save-png", "n_clicks"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )(_save)
