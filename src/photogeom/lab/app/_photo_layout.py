"""The photo page's layout: one element, ``#pgm-app``, that ``assets/photo.js`` fills with
the measuring tool (the photo and its SVG overlay, the tools, the read-out, the settings and
the files); the page's title and the header's link."""

from __future__ import annotations

from dash import dcc, html

from photogeom.lab.app.photo_model import MAX_UPLOAD_BYTES

__all__ = ["PAGE", "menu_link", "page"]

PAGE = "photo"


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
        "Photo: match a camera",
        href=f"/{PAGE}",
        className="pg-menu-item" + (" pg-current" if current else ""),
        id="pg-menu-photo",
    )


def page() -> html.Div:
    """The photo page: a title and the element the photo tool's script builds on.

    The tool itself (drawing, loupe, nudge, undo, the live results) is plain JavaScript
    (``assets/photo.js``) talking to the JSON endpoints of ``_photo_api`` (solve, examples,
    exports, upload): no Dash callback is on the path of an edit. The element carries the
    upload limit, so the page refuses a photo that is too large before sending it.

    Returns
    -------
    dash.html.Div
        The page (id ``pgp-root``) holding ``#pgm-app``.

    Examples
    --------
    >>> from photogeom.lab.app.photo import page
    >>> root = page()
    >>> root.id, root.children[1].id, root.children[1].className
    ('pgp-root', 'pgm-app', 'pgm-app')
    """
    return html.Div(
        id="pgp-root",
        className="pg-page pgp-page",
        children=[
            html.H2(
                "Match a camera to a photo: lines along the object axes and rectangles",
                className="pg-title pgm-title",
            ),
            html.Div(
                id="pgm-app",
                className="pgm-app",
                **{"data-pgm-max-bytes": str(MAX_UPLOAD_BYTES)},  # type: ignore[arg-type]
            ),
        ],
    )
