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
from photogeom.lab.app._photo_segments import register_segments
from photogeom.lab.app.photo_model import (
    DEFAULT_CORNERS,
    MODES,
    MOTORCYCLE_FOCAL,
    PHOTO_URL,
    PHOTOS,
    SAMPLE_FOCAL,
    Analysis,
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
from photogeom.lab.sheets.base import as_number, quote

__all__ = ["register"]


#: The bounds of what can be typed: the calibrated focal length and the sigma of the
#: corners (pixels).
FOCAL_RANGE = (1.0, 1e6)
SIGMA_RANGE = (1e-4, 1e3)


def _finite(value: Any) -> float | None:
    """A finite number from Plotly's event data (a number, or its plain text), else None."""
    try:
        x = as_number(value, "value")
    except InputError:
        return None
    return x if math.isfinite(x) else None


def _clicked(click: Any, corners: NDArray[np.float64], errors: list[str]) -> NDArray[np.float64]:
    """Move the corner nearest to a click on the photo (``clickData``) to it."""
    out = corners.copy()
    if not click:
        return out
    points = click.get("points") if isinstance(click, dict) else None
    first = points[0] if isinstance(points, list) and points else None
    if not isinstance(first, dict):
        errors.append("The click could not be read; the corners are kept.")
        return out
    x, y = _finite(first.get("x")), _finite(first.get("y"))
    if x is None or y is None:
        errors.append("The click is not at a finite (u, v) position; the corners are kept.")
        return out
    p = np.array([x, y])
    out[int(np.argmin(np.linalg.norm(out - p, axis=-1)))] = p
    return out


def _dragged(relayout: Any, corners: NDArray[np.float64], errors: list[str]) -> NDArray[np.float64]:
    """Apply shape moves from ``relayoutData`` (``shapes[i].x0`` ...) to the corners."""
    out = corners.copy()
    if not relayout:
        return out
    if not isinstance(relayout, dict):
        errors.append("The corner moved could not be read; the corners are kept.")
        return out
    for i in range(4):
        keys = [f"shapes[{i}].{k}" for k in ("x0", "x1", "y0", "y1")]
        if all(k in relayout for k in keys):
            x0, x1, y0, y1 = (_finite(relayout[k]) for k in keys)
            if x0 is None or x1 is None or y0 is None or y1 is None:
                errors.append(f"P{i + 1} was not moved: its new position is not finite.")
                continue
            out[i] = ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
    return out


def _number(
    text: Any, name: str, bounds: tuple[float, float], *, optional: bool = False
) -> float | None:
    """A typed number within ``bounds`` (None for an empty optional one); InputError
    names the field as the page labels it."""
    s = text.strip() if isinstance(text, str) else "" if text is None else text
    if isinstance(s, str) and not s and optional:
        return None
    low, high = bounds
    why = f"{name}: expected a number of pixels from {low:g} to {high:g}, got {quote(s)}"
    try:
        x = as_number(s, name)
    except InputError:
        raise InputError(why) from None
    if not (math.isfinite(x) and low <= x <= high):
        raise InputError(why)
    return x


def _corners(value: Any) -> NDArray[np.float64] | None:
    """Four finite (u, v) pairs from the page's store, else None."""
    if not isinstance(value, list | tuple) or len(value) != 4:
        return None
    pairs = [v for v in value if isinstance(v, list | tuple) and len(v) == 2]
    numbers = [_finite(x) for pair in pairs for x in pair]
    if len(numbers) != 8 or any(x is None for x in numbers):
        return None
    return np.array(numbers, dtype=np.float64).reshape(4, 2)


def _read_state(state: Any, errors: list[str]) -> tuple[Photo, NDArray[np.float64], dict[str, Any]]:
    """The photo, corners and settings the page's store holds; anything unreadable is
    said in ``errors`` and replaced by the default."""
    if state is not None and not isinstance(state, dict):
        errors.append("The page's state could not be read; the default photo is shown.")
    doc: dict[str, Any] = state if isinstance(state, dict) else {}
    key = doc.get("key")
    photo = PHOTOS.get(key) if isinstance(key, str) else None
    if photo is None:
        if key is not None:
            errors.append("That photo is no longer held by the lab; load it again.")
        photo = default_photo()
    corners = _corners(doc.get("corners", DEFAULT_CORNERS))
    if corners is None:
        errors.append("The corners in the page's state are not four (u, v) pairs; reset.")
        corners = np.asarray(DEFAULT_CORNERS, dtype=np.float64)
    return photo, corners, doc


def _short(name: Any) -> str | None:
    """An upload's file name for messages: text only, at most 40 characters."""
    if not isinstance(name, str) or not name:
        return None
    name = " ".join(name.split())
    return name if len(name) <= 40 else name[:37] + "..."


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


def _apply_trigger(step: _Step, trigger: Any, props: list[str], values: dict[str, Any]) -> None:
    """Change ``step`` as the input that fired (``trigger``; ``props`` the properties that
    fired) asks."""
    if trigger == "pgp-upload":
        name = _short(values["filename"])
        try:
            contents = values["contents"]
            photo = decode_upload(contents if isinstance(contents, str) else None, name)
        except InputError as exc:
            step.errors.append(f"Could not load {exc}. The photo shown is kept.")
        else:
            PHOTOS.put(photo)
            step.switch(photo, upload_corners(photo), "")
    elif trigger == "pgp-reset":
        step.switch(default_photo(), DEFAULT_CORNERS, f"{MOTORCYCLE_FOCAL:g}")
    elif trigger == "pgp-sample":
        step.switch(sample_photo(), sample_corners(), f"{SAMPLE_FOCAL:g}")
    elif trigger == "pgp-graph" and "pgp-graph.clickData" in props:
        step.corners = _clicked(values["click"], step.corners, step.errors)
    elif trigger == "pgp-graph":
        step.corners = _dragged(values["relayout"], step.corners, step.errors)
    elif trigger == "pgp-corners":
        try:
            step.corners = parse_corners(values["corner_text"])
        except InputError as exc:
            step.errors.append(str(exc))


def _settings(
    step: _Step, sigma_text: Any, mode: Any
) -> tuple[float | None, tuple[float, float], float, str]:
    """The focal length (None: unknown), principal point, sigma and mode chosen; a bad
    value is said in ``step.errors`` and replaced by the photo's own (sigma = 1 px, the
    focal length estimated)."""
    try:
        focal = _number(step.focal_text, "calibrated focal length", FOCAL_RANGE, optional=True)
    except InputError as exc:
        step.errors.append(str(exc) + "; the photo's own calibration is used.")
        focal = None
    try:
        pp = parse_principal_point(step.pp_text)
    except InputError as exc:
        step.errors.append(str(exc) + "; the photo's own principal point is used.")
        pp = step.photo.principal_point
    try:
        sigma = _number(sigma_text, "sigma of the corners", SIGMA_RANGE) or 1.0
    except InputError as exc:
        step.errors.append(str(exc) + "; sigma = 1 px is used.")
        sigma = 1.0
    if mode is None:
        mode = "estimate"
    elif mode not in MODES:
        step.errors.append(
            f"focal length used: unknown choice {quote(mode)}; the estimated one is used."
        )
        mode = "estimate"
    return focal, pp, sigma, str(mode)


def _analyse(step: _Step, corners: NDArray[np.float64], settings: tuple[Any, ...]) -> Analysis:
    """The analysis of the photo and corners; a refusal (a principal point far off, say)
    is said and the photo's own calibration used instead."""
    focal, pp, sigma, mode = settings
    try:
        return analyse(
            step.photo, corners, mode=mode, sigma=sigma, focal_length=focal, principal_point=pp
        )
    except InputError as exc:
        step.errors.append(f"{exc}; the photo's own calibration is used.")
        return analyse(step.photo, corners, mode=mode)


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
    """Every input of the page -> the store, figure, read-out, rectified plane, message.

    Any input may be hostile (a crafted request): what cannot be read is said in the
    message bar and replaced by the current or default value; nothing raises.
    """
    trigger, props = ctx.triggered_id, list(ctx.triggered_prop_ids)
    errors: list[str] = []
    photo, corners, _ = _read_state(state, errors)
    shown = photo.key  # the photo in the figure before this update
    step = _Step(photo, corners, focal_text, pp_text, errors=errors)
    values = {
        "contents": contents,
        "filename": filename,
        "click": click,
        "relayout": relayout,
        "corner_text": corner_text,
    }
    _apply_trigger(step, trigger, props, values)
    settings = _settings(step, sigma_text, mode)
    photo = step.photo
    w, h = photo.size
    corners = np.clip(step.corners, -0.5, [w - 0.5, h - 0.5])
    an = _analyse(step, corners, settings)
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
    focal, pp, sigma, mode = settings
    store = {
        "key": photo.key,
        "corners": corners.tolist(),
        "focal": focal,
        "pp": list(pp),
        "sigma": sigma,
        "mode": mode,
    }
    return (
        store,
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


def _saved_settings(photo: Photo, doc: dict[str, Any], errors: list[str]) -> tuple[Any, ...]:
    """(mode, sigma, focal, principal point) from the store, checked like typed values."""
    pp = doc.get("pp")
    if pp is None:
        pp_text: Any = format_principal_point(photo.principal_point)
    else:
        pp_text = " ".join(str(v) for v in pp) if isinstance(pp, list | tuple) else pp
    step = _Step(photo, np.zeros((4, 2)), doc.get("focal"), pp_text, errors=errors)
    sigma = doc.get("sigma", 1.0)
    focal, pp_out, sigma_out, mode = _settings(step, sigma, doc.get("mode", "estimate"))
    return mode, sigma_out, focal, pp_out


def _save(_json: Any, _png: Any, state: Any) -> tuple[Any, ...]:
    """The result as JSON, or the rectified plane as PNG, for the download; a message
    when the page's state cannot be read or there is nothing to save."""
    errors: list[str] = []
    photo, corners, doc = _read_state(state, errors)
    mode, sigma, focal, pp = _saved_settings(photo, doc, errors)
    try:
        an = analyse(photo, corners, mode=mode, sigma=sigma, focal_length=focal, principal_point=pp)
    except InputError as exc:
        errors.append(str(exc))
        an = None
    refused = "Nothing was saved: " + " ".join(errors) if errors else ""
    if an is not None and an.used is not None and not refused:
        if ctx.triggered_id == "pgp-save-json":
            option = orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY
            body = orjson.dumps(an.to_json(), option=option)
            return dcc.send_bytes(body, "photogeom-photo.json"), no_update, no_update, no_update
        if an.rectified is not None:
            png = encode_png(an.rectified.image)
            return dcc.send_bytes(png, "photogeom-rectified.png"), no_update, no_update, no_update
        refused = "Nothing was saved: there is no rectified plane to save."
    refused = refused or "Nothing was saved: there is no orientation to save."
    return no_update, refused[:200], "pg-message pg-visible", message_style("error")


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
    register_segments(app)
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
        Output("pgp-message", "children", allow_duplicate=True),
        Output("pgp-message", "className", allow_duplicate=True),
        Output("pgp-message", "style", allow_duplicate=True),
        Input("pgp-save-json", "n_clicks"),
        Input("pgp-save-png", "n_clicks"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )(_save)
