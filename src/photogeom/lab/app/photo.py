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
The result downloads as the JSON of DESIGN.md, the rectified plane as PNG.

Hooks into the app (``server.py``): :func:`page` for the path, :func:`menu_link` for the
header and :func:`register` for the callbacks and the photo endpoint.
"""

from __future__ import annotations

import base64
import math
from typing import Any

import numpy as np
import orjson
from dash import Dash, Input, Output, Patch, State, ctx, dcc, html, no_update
from flask import Response
from numpy.typing import NDArray

from photogeom.errors import InputError
from photogeom.lab.app.photo_model import (
    DEFAULT_CORNERS,
    MAX_UPLOAD_BYTES,
    MAX_UPLOAD_PIXELS,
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

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "MOTORCYCLE_FOCAL",
    "PAGE",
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
]

PAGE = "photo"


def figure(photo: Photo, corners: Any) -> dict[str, Any]:
    """The photo with the quadrilateral and four draggable corner circles (pixels)."""
    uv = np.asarray(corners, dtype=float)
    w, h = photo.size
    r = max(5.0, 0.012 * max(w, h))
    ring = np.vstack([uv, uv[:1]])
    # labels pushed outwards along the diagonal from the centroid, anchored away from it
    out = uv - uv.mean(axis=0)
    norm = np.linalg.norm(out, axis=-1, keepdims=True)
    out = np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0]))
    label_uv = uv + 1.3 * r * out
    positions = [
        ("top" if dv < -0.3 else "bottom" if dv > 0.3 else "middle")  # v grows downwards
        + " "
        + ("right" if du > 0.3 else "left" if du < -0.3 else "center")
        for du, dv in out
    ]
    step = max(2.0, max(w, h) / 200.0)  # the click grid: at most 200 cells a side
    xs = np.arange(step / 2 - 0.5, w - 0.5, step)
    ys = np.arange(step / 2 - 0.5, h - 0.5, step)
    shapes = [
        {
            "type": "circle",
            "xref": "x",
            "yref": "y",
            "x0": u - r,
            "x1": u + r,
            "y0": v - r,
            "y1": v + r,
            "line": {"color": "#ff2020", "width": 2},
            "fillcolor": "rgba(255, 32, 32, 0.25)",
            "name": f"P{i + 1}",
        }
        for i, (u, v) in enumerate(uv)
    ]
    return {
        "data": [
            {  # invisible, only to turn a click on the photo into its (u, v)
                "type": "heatmap",
                "x": np.round(xs, 2).tolist(),
                "y": np.round(ys, 2).tolist(),
                "z": np.zeros((len(ys), len(xs)), dtype=np.int8).tolist(),
                "opacity": 0.0,
                "showscale": False,
                "hoverinfo": "none",
                "name": "click",
            },
            {
                "type": "scatter",
                "x": ring[:, 0].tolist(),
                "y": ring[:, 1].tolist(),
                "mode": "lines",
                "line": {"color": "#ffd400", "width": 2},
                "hoverinfo": "skip",
                "name": "rectangle",
            },
            {  # outside the circle, away from the quadrilateral (not over its lines)
                "type": "scatter",
                "x": label_uv[:, 0].tolist(),
                "y": label_uv[:, 1].tolist(),
                "mode": "text",
                "text": [f"P{i + 1}" for i in range(4)],
                "textposition": positions,
                "textfont": {"color": "#ffd400", "size": 14},
                "hoverinfo": "skip",
                "name": "labels",
            },
        ],
        "layout": {
            "images": [
                {
                    "source": f"{PHOTO_URL}{photo.key}",
                    "xref": "x",
                    "yref": "y",
                    "x": -0.5,
                    "y": -0.5,
                    "sizex": w,
                    "sizey": h,
                    "sizing": "stretch",
                    "xanchor": "left",
                    "yanchor": "top",
                    "layer": "below",
                }
            ],
            "xaxis": {
                "range": [-0.5, w - 0.5],
                "showgrid": False,
                "zeroline": False,
                "title": {"text": "u [px]"},
                "constrain": "domain",
            },
            "yaxis": {
                "range": [h - 0.5, -0.5],
                "showgrid": False,
                "zeroline": False,
                "scaleanchor": "x",
                "title": {"text": "v [px]"},
                "constrain": "domain",
            },
            "shapes": shapes,
            "showlegend": False,
            "margin": {"l": 50, "r": 10, "t": 10, "b": 40},
            "height": 560,
            "plot_bgcolor": "white",
            "dragmode": "pan",
            "uirevision": photo.key,
        },
    }


def _png_uri(image: NDArray[np.uint8]) -> str:
    return "data:image/png;base64," + base64.b64encode(encode_png(image)).decode()


def _table(rows: list[tuple[str, str, str]]) -> html.Table:
    return html.Table(
        [
            html.Thead(html.Tr([html.Th("quantity"), html.Th("value"), html.Th("reference")])),
            html.Tbody([html.Tr([html.Td(c) for c in row]) for row in rows]),
        ],
        className="pg-table",
        id="pgp-table",
    )


#: Inline style of the message bar for a teaching point (neutral blue, not the red of an
#: error; the stylesheet's .pg-message.pg-visible gives the error look).
INFO_STYLE = {"background": "#e8f1fb", "color": "#1f4e79", "border": "1px solid #b6d0ee"}


def _message_style(kind: str) -> dict[str, str]:
    return dict(INFO_STYLE) if kind == "info" else {}


def _views(photo: Photo, an: Analysis) -> tuple[Any, Any, str, str]:
    """(figure, read-out, rectified image src, message) for the page."""
    src = "" if an.rectified is None else _png_uri(an.rectified.image)
    msg = an.message or an.rectify_message
    return figure(photo, an.corners), _table(an.rows), src, msg


def menu_link(current: bool) -> dcc.Link:
    """The header's link to this page."""
    return dcc.Link(
        "Photo: orient from 4 corners",
        href=f"/{PAGE}",
        className="pg-menu-item" + (" pg-current" if current else ""),
        id="pg-menu-photo",
    )


GRAPH_CONFIG: Any = {
    "displaylogo": False,
    "scrollZoom": True,
    "edits": {"shapePosition": True},
    "modeBarButtonsToRemove": ["select2d", "lasso2d", "autoScale2d"],
}


def page() -> html.Div:
    """The photo page in its starting state (the motorcycle)."""
    photo = default_photo()
    state = {"key": photo.key, "corners": [list(c) for c in DEFAULT_CORNERS]}
    an = analyse(photo, DEFAULT_CORNERS, mode="estimate", sigma=1.0)
    fig, table, src, msg = _views(photo, an)
    return html.Div(
        id="pgp-root",
        className="pg-page pgp-page",
        children=[
            dcc.Store(id="pgp-store", data=state),
            dcc.Download(id="pgp-download"),
            html.Aside(
                className="pg-side",
                children=[
                    html.H3("Photo"),
                    dcc.Upload(
                        html.Button("Load a photo (PNG or JPEG)", className="pg-button"),
                        id="pgp-upload",
                        accept="image/png,image/jpeg",
                        multiple=False,
                    ),
                    html.Button("Motorcycle (default)", id="pgp-reset", className="pg-button"),
                    html.Button(
                        "Chessboard (rendered, c = 800 px)", id="pgp-sample", className="pg-button"
                    ),
                    html.P(photo.name, id="pgp-photo-name", className="pg-summary"),
                    html.Label("corners u v (pixels), P1; P2; P3; P4", htmlFor="pgp-corners"),
                    dcc.Input(
                        id="pgp-corners",
                        type="text",
                        value=format_corners(DEFAULT_CORNERS),
                        debounce=True,
                        className="pg-input pgp-wide",
                    ),
                    html.Label("focal length used", htmlFor="pgp-mode"),
                    dcc.RadioItems(
                        id="pgp-mode",
                        value="estimate",
                        options=[
                            {"label": "estimated from the rectangle", "value": "estimate"},
                            {"label": "calibrated / given", "value": "calibrated"},
                        ],
                    ),
                    html.Label("calibrated focal length (px, empty: unknown)", htmlFor="pgp-focal"),
                    dcc.Input(
                        id="pgp-focal",
                        type="text",
                        value=f"{MOTORCYCLE_FOCAL:g}",
                        debounce=True,
                        className="pg-input",
                    ),
                    html.Label("principal point u0 v0 (px)", htmlFor="pgp-pp"),
                    dcc.Input(
                        id="pgp-pp",
                        type="text",
                        value=format_principal_point(photo.principal_point),
                        debounce=True,
                        className="pg-input",
                    ),
                    html.Label("sigma of the corners (px)", htmlFor="pgp-sigma"),
                    dcc.Input(
                        id="pgp-sigma", type="text", value="1", debounce=True, className="pg-input"
                    ),
                    html.Div(
                        [
                            html.Button("Save JSON", id="pgp-save-json", className="pg-button"),
                            html.Button(
                                "Save rectified PNG", id="pgp-save-png", className="pg-button"
                            ),
                        ],
                        className="pg-files",
                    ),
                ],
            ),
            html.Main(
                className="pg-main",
                children=[
                    html.H2(
                        "Orient a photo from the four corners of a rectangle", className="pg-title"
                    ),
                    html.P(
                        "Drag the red circles onto the corners of a rectangle in the photo "
                        "(in cyclic order), click next to a corner to move it there, or type "
                        "them. van den Heuvel (1997): the focal "
                        "length from rectangularity (eq. 19), the pose, the rectangularity "
                        "test (eq. 20) and the plane rectified to its true shape.",
                        className="pg-summary",
                    ),
                    html.Div(
                        msg,
                        id="pgp-message",
                        role="alert",
                        className="pg-message"
                        + (" pg-visible" if msg else "")
                        + (" pgp-info" if an.message_kind == "info" and msg else ""),
                        style=_message_style(an.message_kind if msg else "error"),
                    ),
                    dcc.Graph(id="pgp-graph", figure=fig, config=GRAPH_CONFIG),
                    html.Div(table, id="pgp-readout", className="pg-readouts"),
                    html.H4("Rectified (fronto-parallel) plane"),
                    html.Img(
                        id="pgp-rectified",
                        src=src,
                        className="pgp-rectified",
                        style={
                            "width": "min(100%, 720px)",
                            "maxHeight": "600px",
                            "objectFit": "contain",
                            "objectPosition": "left top",
                            "border": "1px solid #999",
                        },
                    ),
                ],
            ),
        ],
    )


# --------------------------------------------------------------------------------------
# callbacks
# --------------------------------------------------------------------------------------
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


def register(app: Dash) -> None:
    """The page's callbacks and the endpoint ``/api/photo/<key>`` (the photo's bytes)."""

    @app.server.get(f"{PHOTO_URL}<key>")
    def _photo_bytes(key: str) -> Response:
        photo = PHOTOS.get(key)
        if photo is None:
            body = orjson.dumps({"error": f"no photo {key!r}; load it again"})
            return Response(body, status=404, mimetype="application/json")
        response = Response(photo.data, mimetype=photo.mimetype)
        response.headers["Cache-Control"] = "public, max-age=86400, immutable"
        return response

    @app.callback(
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
    )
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
        trigger = ctx.triggered_id
        state = dict(state or {})
        photo = PHOTOS.get(str(state.get("key", ""))) or default_photo()
        shown = photo.key  # the photo in the figure before this update
        corners = np.asarray(state.get("corners", DEFAULT_CORNERS), dtype=float)
        focal_out: Any = no_update
        pp_out: Any = no_update
        name_out: Any = no_update
        errors: list[str] = []
        if trigger == "pgp-upload":
            try:
                photo = decode_upload(contents, filename)
            except InputError as exc:
                errors.append(f"Could not load {exc}. The photo shown is kept.")
            else:
                PHOTOS.put(photo)
                corners = np.asarray(upload_corners(photo))
                focal_out, name_out = "", photo.name
                focal_text = ""
                pp_out = pp_text = format_principal_point(photo.principal_point)
        elif trigger == "pgp-reset":
            photo = default_photo()
            corners = np.asarray(DEFAULT_CORNERS)
            focal_out, name_out = f"{MOTORCYCLE_FOCAL:g}", photo.name
            focal_text = focal_out
            pp_out = pp_text = format_principal_point(photo.principal_point)
        elif trigger == "pgp-sample":
            photo = sample_photo()
            corners = np.asarray(sample_corners())
            focal_out, name_out = f"{SAMPLE_FOCAL:g}", photo.name
            focal_text = focal_out
            pp_out = pp_text = format_principal_point(photo.principal_point)
        elif trigger == "pgp-graph" and "pgp-graph.clickData" in ctx.triggered_prop_ids:
            corners = _clicked(click, corners)
        elif trigger == "pgp-graph":
            corners = _dragged(relayout, corners)
        elif trigger == "pgp-corners":
            try:
                corners = parse_corners(corner_text)
            except InputError as exc:
                errors.append(str(exc))
        try:
            focal = _number(focal_text, "focal length", optional=True)
        except InputError as exc:
            errors.append(str(exc) + "; the photo's own calibration is used")
            focal = None
        try:
            pp = parse_principal_point(pp_text)
        except InputError as exc:
            errors.append(str(exc) + "; the photo's own principal point is used")
            pp = photo.principal_point
        try:
            sigma = _number(sigma_text, "sigma") or 1.0
        except InputError as exc:
            errors.append(str(exc) + "; sigma = 1 px is used")
            sigma = 1.0
        w, h = photo.size
        corners = np.clip(corners, -0.5, [w - 0.5, h - 0.5])
        an = analyse(
            photo,
            corners,
            mode=str(mode or "estimate"),
            sigma=sigma,
            focal_length=focal,
            principal_point=pp,
        )
        full, table, src, msg = _views(photo, an)
        fig: Any = full
        if photo.key == shown and trigger != "pgp-reset":
            # same photo: send only what moved (not the photo's click grid)
            fig = Patch()
            for i in (1, 2):
                fig["data"][i]["x"] = full["data"][i]["x"]
                fig["data"][i]["y"] = full["data"][i]["y"]
            fig["layout"]["shapes"] = full["layout"]["shapes"]
        text = " ".join([*errors, msg]).strip()
        info = bool(text) and not errors and an.message_kind == "info" and not an.rectify_message
        state = {
            "key": photo.key,
            "corners": corners.tolist(),
            "focal": focal,
            "pp": list(pp),
            "sigma": sigma,
            "mode": str(mode or "estimate"),
        }
        return (
            state,
            fig,
            table,
            src,
            text,
            "pg-message" + (" pg-visible" if text else "") + (" pgp-info" if info else ""),
            _message_style("info" if info else "error"),
            format_corners(corners),
            focal_out,
            pp_out,
            name_out,
        )

    @app.callback(
        Output("pgp-download", "data"),
        Input("pgp-save-json", "n_clicks"),
        Input("pgp-save-png", "n_clicks"),
        State("pgp-store", "data"),
        prevent_initial_call=True,
    )
    def _save(_json: Any, _png: Any, state: Any) -> Any:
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
            body = orjson.dumps(
                an.to_json(), option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY
            )
            return dcc.send_bytes(body, "photogeom-photo.json")
        if an.rectified is None:
            return no_update
        return dcc.send_bytes(encode_png(an.rectified.image), "photogeom-rectified.png")
