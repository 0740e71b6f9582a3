"""The photo page's layout: the side bar of inputs, the photo, the read-out and the
rectified plane; the message bar's styles."""

from __future__ import annotations

import base64
from typing import Any

import numpy as np
from dash import dcc, html
from numpy.typing import NDArray

from photogeom.lab.app._photo_figure import figure
from photogeom.lab.app._photo_segments import segments_section
from photogeom.lab.app.photo_model import (
    DEFAULT_CORNERS,
    MAX_UPLOAD_BYTES,
    MOTORCYCLE_FOCAL,
    Analysis,
    Photo,
    analyse,
    default_photo,
    format_corners,
    format_principal_point,
)
from photogeom.lab.render.plotly import encode_png

__all__ = ["GRAPH_CONFIG", "INFO_STYLE", "PAGE", "menu_link", "message_style", "page", "views"]

PAGE = "photo"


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


def message_style(kind: str) -> dict[str, str]:
    return dict(INFO_STYLE) if kind == "info" else {}


def views(photo: Photo, an: Analysis) -> tuple[Any, Any, str, str]:
    """(figure, read-out, rectified image src, message) for the page."""
    src = "" if an.rectified is None else _png_uri(an.rectified.image)
    msg = an.message or an.rectify_message
    return figure(photo, an.corners), _table(an.rows), src, msg


def menu_link(current: bool) -> dcc.Link:
    """The header's link to this page.

    Examples
    --------
    >>> from photogeom.lab.app.photo import menu_link
    >>> link = menu_link(True)
    >>> link.href, link.className
    ('/photo', 'pg-menu-item pg-current')
    """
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


def _side(photo: Photo) -> html.Aside:
    """The side bar: photo choice, corners, focal length, principal point, sigma, files."""
    return html.Aside(
        className="pg-side",
        children=[
            html.H3("Photo"),
            # No accept filter: a file of another type reaches the server, which says why
            # it is refused; one over the size limit is refused by assets/lab.js in the
            # page before it is sent.
            html.Div(
                dcc.Upload(
                    html.Button("Load a photo (PNG or JPEG)", className="pg-button"),
                    id="pgp-upload",
                    multiple=False,
                ),
                className="pg-upload-holder",
                **_holder_attributes(
                    {
                        "data-max-bytes": str(MAX_UPLOAD_BYTES),
                        "data-message-id": "pgp-message",
                        "data-message-class": "pg-message pg-visible",
                        "data-message-tail": " The photo shown is kept.",
                    }
                ),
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
            dcc.Input(id="pgp-sigma", type="text", value="1", debounce=True, className="pg-input"),
            html.Div(
                [
                    html.Button("Save JSON", id="pgp-save-json", className="pg-button"),
                    html.Button("Save rectified PNG", id="pgp-save-png", className="pg-button"),
                ],
                className="pg-files",
            ),
        ],
    )


def _main(msg: str, message_kind: str, fig: Any, table: Any, src: str) -> html.Main:
    """The main column: title, summary, message bar, photo, read-out, rectified plane."""
    return html.Main(
        className="pg-main",
        children=[
            segments_section(),
            html.H2("Orient a photo from the four corners of a rectangle", className="pg-title"),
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
                + (" pgp-info" if message_kind == "info" and msg else ""),
                style=message_style(message_kind if msg else "error"),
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
    )


def page() -> html.Div:
    """The photo page in its starting state (the motorcycle).

    Returns
    -------
    dash.html.Div
        The page (id ``pgp-root``): the side bar of inputs and the main column.

    Examples
    --------
    >>> from photogeom.lab.app.photo import page
    >>> page().id
    'pgp-root'
    """
    photo = default_photo()
    state = {"key": photo.key, "corners": [list(c) for c in DEFAULT_CORNERS]}
    an = analyse(photo, DEFAULT_CORNERS, mode="estimate", sigma=1.0)
    fig, table, src, msg = views(photo, an)
    return html.Div(
        id="pgp-root",
        className="pg-page pgp-page",
        children=[
            dcc.Store(id="pgp-store", data=state),
            dcc.Download(id="pgp-download"),
            _side(photo),
            _main(msg, an.message_kind, fig, table, src),
        ],
    )


def _holder_attributes(attributes: dict[str, str]) -> dict[str, Any]:
    """``data-*`` attributes for an html.Div (typed loosely: Dash takes them as keywords)."""
    return dict(attributes)
