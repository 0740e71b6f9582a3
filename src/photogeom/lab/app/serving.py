"""Serving the lab: a threaded werkzeug server with keep-alive and a quiet frame log.

The page asks for a new frame every few tens of milliseconds while a key is held;
HTTP/1.1 keep-alive saves a TCP connection per frame, and the log leaves out the frame
and raster requests (30 lines a second would bury everything else).
"""

from __future__ import annotations

from typing import Any

from werkzeug.serving import BaseWSGIServer, WSGIRequestHandler, make_server

__all__ = ["LabRequestHandler", "make_lab_server"]

_QUIET_PREFIXES = ("/api/frame/", "/api/raster/")


class LabRequestHandler(WSGIRequestHandler):
    """HTTP/1.1 (keep-alive); hot-path requests are not logged unless they fail."""

    protocol_version = "HTTP/1.1"
    quiet = False

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        failed = str(code)[:1] in ("4", "5")
        if self.quiet and not failed:
            return
        if self.path.startswith(_QUIET_PREFIXES) and not failed:
            return
        super().log_request(code, size)


class _QuietHandler(LabRequestHandler):
    quiet = True


def make_lab_server(host: str, port: int, app: Any, *, quiet: bool = False) -> BaseWSGIServer:
    """A threaded server for ``app`` (a WSGI app such as ``create_app().server``).

    ``port`` 0 picks a free port (read it from ``server.port``); ``quiet`` logs only
    failed requests (tests and benchmarks).
    """
    handler = _QuietHandler if quiet else LabRequestHandler
    return make_server(host, port, app, threaded=True, request_handler=handler)
