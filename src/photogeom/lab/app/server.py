"""The lab's Dash app and its lean JSON endpoints on the same Flask server.

Dash builds the page (sheet menu, controls from the declarations, the first picture)
from the URL and handles loading a JSON file. Continuous motion does not go through Dash
callbacks: ``assets/lab.js`` asks ``/api/frame/<sheet>?name=value...`` for the next frame
when the last one is drawn (one request in flight) and applies it with ``Plotly.react``
(docs/app.md, "How it works"). The endpoints:

- ``GET /api/frame/<sheet>?...``: the frame as compact JSON (``data``, ``layout``,
  ``title``, ``caption``), or status 400 and ``{"error": "one sentence"}``; a frame
  drawn lately is answered from :data:`FRAMES` (a frame depends on its URL only), with
  a strong ``ETag`` (``If-None-Match``: 304) and ``Cache-Control: public``;
- ``GET /api/export/<sheet>.<svg|pdf|png>?...``: the figure file (attachment), drawn
  in a worker process (``_export_pool``: matplotlib would hold the GIL and stall every
  other user's frames), 503 ``{"error": ...}`` when the exports are busy;
- ``GET /api/save/<sheet>?...``: the state as a JSON file (attachment);
- ``GET /api/raster/<key>.png``: a raster of a recent frame (cached by the browser);
- ``GET /api/sheets``: every sheet's declaration.

Any other address under ``/api/`` is a JSON 404, a wrong method a JSON 405. Every request
first passes ``_security.LabGuard`` (Host check, body size, no cross-site work, no
framing; docs/app.md, "Security and limits").
"""

from __future__ import annotations

import base64
import binascii
import logging
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

import orjson
from dash import Dash, Input, Output, State, dcc, html, no_update
from dash.exceptions import DependencyException
from flask import Response, request
from werkzeug.exceptions import HTTPException

from photogeom.errors import InputError, PhotogeomError
from photogeom.lab import sheets as registry
from photogeom.lab.app import photo
from photogeom.lab.app._export_pool import ExportBusy, export_file
from photogeom.lab.app._frame_cache import FrameCache
from photogeom.lab.app._security import LabGuard
from photogeom.lab.app.export import EXPORT_FORMATS, MIME_TYPES
from photogeom.lab.app.layout import header, menu, page, sheet_spec
from photogeom.lab.app.state import (
    LabState,
    default_selection,
    format_query,
    parse_query,
    state_from_json,
    state_to_json,
    values_from_query,
)
from photogeom.lab.render.plotly import (
    INLINE_RASTER_BYTES,
    RASTERS,
    figure_dict,
    frame_payload,
    readouts,
)
from photogeom.lab.sheets import Sheet

__all__ = [
    "DEFAULT_SHEET",
    "FRAMES",
    "FRAME_MAX_AGE",
    "FramePath",
    "create_app",
    "default_sheet",
    "draw_frame",
    "frame_key",
    "frame_query",
    "frame_response",
]

#: The sheet a newcomer sees first, when it exists (else the first in the menu).
DEFAULT_SHEET = "perspective"
RASTER_URL = "/api/raster/"
ASSETS = Path(__file__).resolve().parent / "assets"
log = logging.getLogger(__name__)


def default_sheet() -> Sheet:
    """The sheet shown at ``/``: :data:`DEFAULT_SHEET` when it exists, else the first in
    the menu.

    Examples
    --------
    >>> from photogeom.lab.app import default_sheet
    >>> default_sheet().name
    'perspective'
    """
    sheets = registry.all_sheets()
    if not sheets:
        raise InputError("photogeom has no sheets installed")
    for s in sheets:
        if s.name == DEFAULT_SHEET:
            return s
    return sheets[0]


def _json_error(message: str, status: int) -> Response:
    body = orjson.dumps({"error": message})
    return Response(body, status=status, mimetype="application/json")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def draw_frame(sheet: Sheet, query: Any) -> bytes:
    """Parse a frame request strictly, draw the sheet and return the JSON payload.

    Parameters
    ----------
    sheet : Sheet
    query : mapping of str to str
        The request's parameters (``name=value``), checked against the declaration.

    Returns
    -------
    bytes
        :func:`photogeom.lab.render.plotly.frame_payload` of the drawing.

    Examples
    --------
    >>> import json
    >>> from photogeom.lab.app.server import draw_frame
    >>> from photogeom.lab.sheets import get_sheet
    >>> frame = json.loads(draw_frame(get_sheet("perspective"), {"view_kappa": "40"}))
    >>> frame["title"]
    'Perspective view'
    """
    return _payload(sheet, values_from_query(sheet, query))


def _payload(sheet: Sheet, values: Mapping[str, Any]) -> bytes:
    """The JSON payload of ``sheet`` drawn at ``values`` (resolved already)."""
    return frame_payload(
        sheet.draw(values), raster_url=RASTER_URL, inline_rasters=INLINE_RASTER_BYTES
    )


def frame_key(values: Mapping[str, object]) -> tuple[str, ...]:
    """The cache key of a frame's resolved values: each value's ``repr`` in the sheet's
    order (so that ``-0.0`` and ``0.0``, ``1.0`` and ``"1.0"`` stay apart).

    Examples
    --------
    >>> from photogeom.lab.app.server import frame_key
    >>> frame_key({"kappa": -0.0, "labels": True, "scene": "tower"})
    ('-0.0', 'True', "'tower'")
    """
    return tuple(map(repr, values.values()))


def _etag_matches(if_none_match: str, etag: str) -> bool:
    """True when an ``If-None-Match`` header names ``etag`` (weakly) or is ``*``."""
    if not if_none_match:
        return False
    tags = [t.strip() for t in if_none_match.split(",")]
    return "*" in tags or etag in (t.removeprefix("W/") for t in tags)


#: Seconds a browser or a proxy may keep a frame without asking again (a frame depends on
#: its URL only; after that the ETag revalidates it).
FRAME_MAX_AGE = 600
FRAMES = FrameCache()
_JSON = ("Content-Type", "application/json")
_NO_STORE = ("Cache-Control", "no-store")


def frame_response(
    name: str, query: Mapping[str, str], if_none_match: str = ""
) -> tuple[int, list[tuple[str, str]], bytes]:
    """(status, headers, body) of ``GET /api/frame/<name>?<query>``.

    The frame (from :data:`FRAMES` when it was drawn lately) with its ``ETag`` and
    ``Cache-Control: public``, or 304 and no body when ``if_none_match`` names it; 400
    and ``{"error": ...}`` for a request the sheet refuses; 500 for a bug in the sheet
    (one line to the page, the traceback to the log).

    Examples
    --------
    >>> from photogeom.lab.app.server import frame_response
    >>> status, headers, body = frame_response("perspective", {"view_kappa": "40"})
    >>> status, dict(headers)["Cache-Control"], body[:8]
    (200, 'public, max-age=600', b'{"data":')
    >>> frame_response("perspective", {}, if_none_match=dict(headers)["ETag"])[0]
    200
    >>> frame_response("perspective", {"view_kappa": "40"}, dict(headers)["ETag"])[::2]
    (304, b'')
    >>> frame_response("perspective", {"view_kappa": "x"})[0]
    400
    """
    try:
        sheet = registry.get_sheet(name)
        values = values_from_query(sheet, query)
        frame = FRAMES.get_or_draw(sheet, frame_key(values), lambda: _payload(sheet, values))
    except PhotogeomError as exc:
        body = orjson.dumps({"error": _one_line(exc)})
        return 400, [_JSON, ("Content-Length", str(len(body))), _NO_STORE], body
    except Exception as exc:
        log.exception("sheet %s failed to draw", name)
        body = orjson.dumps({"error": f"internal error in sheet {name!r}: {_one_line(exc)}"})
        return 500, [_JSON, ("Content-Length", str(len(body))), _NO_STORE], body
    cache = [("ETag", frame.etag), ("Cache-Control", f"public, max-age={FRAME_MAX_AGE}")]
    if _etag_matches(if_none_match, frame.etag):
        return 304, cache, b""
    return 200, [_JSON, ("Content-Length", str(len(frame.body))), *cache], frame.body


def frame_query(text: str) -> dict[str, str] | None:
    """A query string as ``request.args.to_dict()`` reads it (the first value of a
    repeated name, escapes decoded as werkzeug decodes them), for an ASCII query (what
    browsers send); None for any other, which Flask then parses.

    Examples
    --------
    >>> from photogeom.lab.app.server import frame_query
    >>> frame_query("a=1&b=&c&a=2&&d=x=y&glasses=red+lens%20left")
    {'a': '1', 'b': '', 'c': '', 'd': 'x=y', 'glasses': 'red lens left'}
    >>> frame_query("a=\u00e9") is None
    True
    """
    if not text.isascii():
        return None
    args: dict[str, str] = {}
    for name, value in parse_qsl(text, keep_blank_values=True, errors="werkzeug.url_quote"):
        args.setdefault(name, value)
    return args


_FRAME_STATUS = {
    200: "200 OK",
    304: "304 NOT MODIFIED",
    400: "400 BAD REQUEST",
    500: "500 INTERNAL SERVER ERROR",
}


class FramePath:
    """WSGI middleware: ``GET /api/frame/<sheet>?<query>`` answered at once, without
    Flask's request context, routing and response objects (about 1.3 ms of the 4 to 6 ms
    of a cameras frame); every other request (HEAD too), and a query that is not ASCII,
    goes to ``app``. The answer is :func:`frame_response`'s, as the Flask route gives it.

    Examples
    --------
    >>> from photogeom.lab.app.server import FramePath
    >>> def flask(environ, start_response):
    ...     start_response("404 NOT FOUND", [])
    ...     return [b"flask"]
    >>> path = FramePath(flask)
    >>> def show(status, headers):
    ...     print(status)
    >>> body = path({"REQUEST_METHOD": "GET", "PATH_INFO": "/api/frame/perspective",
    ...              "QUERY_STRING": "view_kappa=40"}, show)
    200 OK
    >>> path({"REQUEST_METHOD": "GET", "PATH_INFO": "/", "QUERY_STRING": ""}, show)
    404 NOT FOUND
    [b'flask']
    """

    _PREFIX = "/api/frame/"

    def __init__(self, app: Any) -> None:
        self.app = app

    def __call__(self, environ: dict[str, Any], start_response: Any) -> Any:
        path = str(environ.get("PATH_INFO", ""))
        if environ.get("REQUEST_METHOD") == "GET" and path.startswith(self._PREFIX):
            name = path[len(self._PREFIX) :]
            query = frame_query(str(environ.get("QUERY_STRING", "")))
            if query is not None and name.isascii() and name and "/" not in name:
                tag = str(environ.get("HTTP_IF_NONE_MATCH", ""))
                status, headers, body = frame_response(name, query, tag)
                start_response(_FRAME_STATUS[status], headers)
                return [body]
        return self.app(environ, start_response)


def _attachment(body: bytes, filename: str, mimetype: str) -> Response:
    response = Response(body, mimetype=mimetype)
    response.headers["Content-Disposition"] = f'attachment; filename="{filename}"'
    response.headers["Cache-Control"] = "no-store"
    return response


def _register_api(app: Dash) -> None:
    server = app.server

    def sheet_or_error(name: str) -> Sheet:
        return registry.get_sheet(name)

    @server.get("/api/frame/<name>")
    def api_frame(name: str) -> Response:
        tag = request.headers.get("If-None-Match", "")
        status, headers, body = frame_response(name, request.args.to_dict(flat=True), tag)
        return Response(body, status=status, headers=headers)

    @server.get("/api/export/<name>.<fmt>")
    def api_export(name: str, fmt: str) -> Response:
        try:
            sheet = sheet_or_error(name)
            if fmt not in EXPORT_FORMATS:
                raise InputError(
                    f"unknown export format {fmt!r}; valid formats are {', '.join(EXPORT_FORMATS)}"
                )
            values = values_from_query(sheet, request.args.to_dict(flat=True))
            body = export_file(sheet, values, fmt)  # in a worker process: no one is stalled
        except PhotogeomError as exc:
            return _json_error(_one_line(exc), 400)
        except ExportBusy as exc:
            response = _json_error(_one_line(exc), 503)
            response.headers["Retry-After"] = "30"
            return response
        except Exception as exc:
            log.exception("export of sheet %s failed", name)
            return _json_error(f"export of {name!r} failed: {_one_line(exc)}", 500)
        return _attachment(body, f"photogeom-{sheet.name}.{fmt}", MIME_TYPES[fmt])

    @server.get("/api/save/<name>")
    def api_save(name: str) -> Response:
        try:
            sheet = sheet_or_error(name)
            state, messages = parse_query(sheet, request.args.to_dict(flat=True))
            if messages:
                raise InputError(messages[0])
        except PhotogeomError as exc:
            return _json_error(_one_line(exc), 400)
        return _attachment(state_to_json(state), f"photogeom-{sheet.name}.json", "application/json")

    @server.get("/api/raster/<key>.png")
    def api_raster(key: str) -> Response:
        png = RASTERS.get(key)
        if png is None:
            return _json_error("no raster of that name (it may have expired): redraw", 404)
        response = Response(png, mimetype="image/png")
        response.headers["Cache-Control"] = "public, max-age=86400, immutable"
        return response

    @server.get("/api/sheets")
    def api_sheets() -> Response:
        body = orjson.dumps([sheet_spec(s) for s in registry.all_sheets()])
        return Response(body, mimetype="application/json")


#: The sentence of each HTTP error under /api/ (and the Dash endpoints).
_HTTP_ERRORS = {
    400: "the request could not be read",
    404: "there is no such address in the lab's API (GET /api/sheets lists the sheets)",
    405: "this address of the lab's API does not take that method",
    413: "the request body is too large",
    500: "internal error; the details are in the server log",
}


def _http_error(exc: HTTPException) -> Any:
    """JSON ``{"error": "one sentence"}`` for an HTTP error under /api/ and /_dash-*,
    the usual page elsewhere."""
    code = exc.code or 500
    if code < 400 or not request.path.startswith(("/api", "/_dash-")):
        return exc
    sentence = _HTTP_ERRORS.get(code, "the request cannot be served")
    response = _json_error(sentence, code)
    for key, value in exc.get_headers():
        if key.lower() == "allow":
            response.headers[key] = value
    return response


def _register_errors(app: Dash) -> None:
    """No Dash page under /api/ (a typo is a JSON 404), JSON errors there, and a 404 for
    an unknown file of a Dash component (Dash raises instead)."""
    server = app.server
    pages = ("/", "/<path:path>")  # Dash's page rules, which match any address

    @server.before_request
    def api_unknown() -> Response | None:
        path, rule = request.path, request.url_rule
        if not (path == "/api" or path.startswith("/api/")):
            return None
        if rule is None and getattr(request.routing_exception, "code", 404) != 404:
            return None  # a wrong method: its 405 follows
        if rule is None or rule.rule in pages:
            return _json_error(_HTTP_ERRORS[404], 404)
        return None

    server.register_error_handler(HTTPException, _http_error)
    server.register_error_handler(
        DependencyException, lambda _exc: _json_error("no such file of the lab's components", 404)
    )


def render_page(pathname: str | None, search: str | None) -> tuple[Any, list[Any], str]:
    """The page for a URL: (content, menu, document title). Bad URLs give a message.

    ``pathname`` and ``search`` come from the browser (a Dash callback): anything but a
    string counts as missing.
    """
    pathname = pathname if isinstance(pathname, str) else None
    search = search if isinstance(search, str) else None
    messages: list[str] = []
    name = (pathname or "/").strip("/").split("/")[0]
    if name == photo.PAGE:
        items = [*menu(registry.all_sheets(), ""), photo.menu_link(True)]
        return photo.page(), items, "Photo · photogeom lab"
    try:
        sheet = registry.get_sheet(name) if name else default_sheet()
    except InputError as exc:
        messages.append(_one_line(exc) + ".")
        sheet = default_sheet()
        search = ""
    state, bad = parse_query(sheet, search or "")
    if bad:
        messages.append(
            "Some values in the link were not valid and were reset to their defaults: "
            + "; ".join(bad)
            + "."
        )
    figure, caption, title, tables = None, "", sheet.title, []
    try:
        drawing = sheet.draw(state.values)
    except PhotogeomError as exc:
        messages.append(f"These values cannot be drawn ({_one_line(exc)}); showing the defaults.")
        state = LabState(sheet, sheet.defaults(), state.increments, state.selected, state.view)
        try:
            drawing = sheet.draw(state.values)
        except PhotogeomError as exc2:
            drawing = None
            messages.append(f"The sheet cannot draw its defaults: {_one_line(exc2)}")
    if drawing is not None:
        figure = figure_dict(drawing, with_readouts=False, raster_url=RASTER_URL)
        tables = readouts(drawing)
        caption = drawing.caption
        title = drawing.title or sheet.title
    content = page(state, figure, messages, title, caption, tables)
    items = [*menu(registry.all_sheets(), sheet.name), photo.menu_link(False)]
    return content, items, f"{sheet.title} · photogeom lab"


def load_file(contents: str | None, filename: str | None) -> tuple[Any, str]:
    """Decode an uploaded lab file: (URL to go to, message); one of them is no_update.

    ``contents`` is the upload's data URL and ``filename`` its name, from the browser:
    anything else is refused with a message.
    """
    filename = filename if isinstance(filename, str) else None
    if not contents:
        return no_update, ""
    if not isinstance(contents, str):
        return no_update, "Could not load the file: the upload could not be decoded"
    try:
        _, _, encoded = contents.partition(",")
        try:
            raw = base64.b64decode(encoded, validate=True)
        except (binascii.Error, ValueError):
            raise InputError("the upload could not be decoded") from None
        state = state_from_json(raw)
    except PhotogeomError as exc:
        shown = filename if filename is None or len(filename) <= 40 else filename[:40] + "..."
        where = f"{shown}: " if shown else ""
        return no_update, f"Could not load {where}{_one_line(exc)}"
    if not state.selected:
        state.selected = default_selection(state.sheet)
    return f"/{state.sheet.name}?{format_query(state)}", ""


def create_app(*, allow_hosts: Iterable[str] = (), any_address: bool = False) -> Dash:
    """The lab as a Dash app; ``app.server`` is the Flask (WSGI) application.

    Parameters
    ----------
    allow_hosts : iterable of str
        Host names the lab answers to besides localhost, 127.0.0.1 and ::1
        (``photogeom lab --allow-host``); requests for another Host are refused (403).
    any_address : bool
        Also answer to every IP address as Host (a lab bound to every interface).

    Returns
    -------
    dash.Dash
        The pages of every sheet and the photo page, the JSON endpoints
        (``/api/frame/<sheet>``, ``/api/export/<sheet>.<fmt>``, ``/api/raster/<key>.png``,
        ``/api/photo/<key>``); ``photogeom lab`` serves it. Every request passes the
        checks of docs/app.md, "Security and limits" (Host, body size, cross-site).

    Examples
    --------
    >>> from photogeom.lab.app import create_app
    >>> app = create_app()
    >>> client = app.server.test_client()  # no server: Flask's test client
    >>> client.get("/api/frame/perspective?view_kappa=40").status_code
    200
    >>> client.get("/api/frame/nonsense").status_code
    400
    >>> client.get("/api/frame/perspective", headers={"Host": "evil.example"}).status_code
    403
    """
    app = Dash(
        __name__,
        title="photogeom lab",
        update_title="",
        assets_folder=str(ASSETS),
        serve_locally=True,
        suppress_callback_exceptions=True,
    )
    app.layout = html.Div(
        className="pg-app",
        children=[
            dcc.Location(id="pg-url", refresh=False),
            dcc.Location(id="pg-goto", refresh=True),
            header(),
            html.Div(id="pg-page", className="pg-page-holder"),
        ],
    )

    @app.callback(
        Output("pg-page", "children"),
        Output("pg-menu", "children"),
        Input("pg-url", "pathname"),
        Input("pg-url", "search"),
    )
    def _page(pathname: str | None, search: str | None) -> tuple[Any, list[Any]]:
        content, items, _ = render_page(pathname, search)
        return content, items

    @app.callback(
        Output("pg-goto", "href"),
        Output("pg-load-message", "children"),
        Input("pg-upload", "contents"),
        State("pg-upload", "filename"),
        prevent_initial_call=True,
    )
    def _load(contents: str | None, filename: str | None) -> tuple[Any, str]:
        return load_file(contents, filename)

    _register_api(app)
    _register_errors(app)
    photo.register(app)
    app.server.wsgi_app = LabGuard(
        FramePath(app.server.wsgi_app), allow_hosts=allow_hosts, any_address=any_address
    )
    return app
