"""Serving the lab: a threaded werkzeug server with real keep-alive, timeouts and bounds.

The page asks for a new frame every few tens of milliseconds while a key is held;
HTTP/1.1 keep-alive saves a TCP connection per frame. werkzeug's own handler sends
``Connection: close`` on every response (its ``run_wsgi`` cannot drain a request body
before the next request line), so :class:`LabRequestHandler` writes the responses
itself: the body is read through a stream bounded by ``Content-Length`` and the unread
rest (at most :data:`DRAIN_BYTES`) is discarded before the next request; a request whose
body is not read (a refused upload) closes the connection after its answer.

Limits (docs/app.md, "Security and limits"):

- a connection with no complete request for :data:`IDLE_TIMEOUT` seconds is closed
  (idle keep-alive and half-open connections alike); a response must be sent within
  :data:`SEND_TIMEOUT` seconds;
- at most :data:`MAX_CONNECTIONS` connections are served at once, one thread each; the
  next one waits for a free thread for up to :data:`ACCEPT_WAIT` seconds and is then
  answered 503;
- malformed requests get an answer, never a dropped connection: a request line over
  65,536 bytes 414, a garbage line 400, an HTTP version other than 1.x 400, more than 100
  header lines or one over 65,536 bytes 431, a chunked request body 411, each with
  ``{"error": "one sentence"}``.

The log leaves out the frame and raster requests (30 lines a second would bury
everything else).
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import select
import socket
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from werkzeug.serving import ThreadedWSGIServer, WSGIRequestHandler

from photogeom.lab.app._security import SECURITY_HEADERS

__all__ = [
    "ACCEPT_WAIT",
    "DRAIN_BYTES",
    "IDLE_TIMEOUT",
    "MAX_CONNECTIONS",
    "SEND_TIMEOUT",
    "LabRequestHandler",
    "LabServer",
    "make_lab_server",
    "serve_workers",
    "share_photos",
]

#: Seconds a connection may wait for (the rest of) a request: idle keep-alive and
#: half-open connections are closed after this.
IDLE_TIMEOUT = 5.0
#: Seconds to send one response.
SEND_TIMEOUT = 60.0
#: Connections served at once (one thread each).
MAX_CONNECTIONS = 64
#: Seconds a new connection waits for a free thread before it is answered 503.
ACCEPT_WAIT = 0.5
#: An unread request body up to this many bytes is discarded to keep the connection.
DRAIN_BYTES = 64 * 1024
#: Seconds spent discarding an unread body after the answer, before the socket closes
#: (so that the client reads the answer rather than a reset).
LINGER = 2.0

_QUIET_PREFIXES = ("/api/frame/", "/api/raster/")
_HOP_BY_HOP = frozenset({"connection", "keep-alive", "transfer-encoding"})
_SERVER_ERRORS = {
    400: "the request line or its headers could not be read",
    411: "a request body needs a Content-Length (chunked bodies are not accepted)",
    414: "the request line is longer than 65,536 bytes",
    431: "the request has more than 100 header lines or one longer than 65,536 bytes",
    501: "the request method is not supported",
    503: "the lab is serving too many connections; try again in a few seconds",
    505: "only HTTP/1.0 and HTTP/1.1 are supported",
}
_CONTROL = str.maketrans({c: f"\\x{c:02x}" for c in [*range(0x20), *range(0x7F, 0xA0)]})
log = logging.getLogger(__name__)


def _error_body(code: int) -> bytes:
    sentence = _SERVER_ERRORS.get(code, "the request could not be served")
    return json.dumps({"error": sentence}).encode()


class _Body(io.RawIOBase):
    """The request body: at most ``length`` bytes of ``rfile``, counted.

    ``on_first_read`` runs before the first read (the interim ``100 Continue``).
    """

    def __init__(self, rfile: Any, length: int, on_first_read: Callable[[], None] | None) -> None:
        super().__init__()
        self._rfile = rfile
        self.remaining = length
        self._on_first_read = on_first_read

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        if self._on_first_read is not None:
            self._on_first_read()
            self._on_first_read = None
        if self.remaining <= 0:
            return 0
        view = memoryview(buffer)[: self.remaining]
        data = self._rfile.read1(len(view))
        if not data:
            self.remaining = 0
            return 0
        view[: len(data)] = data
        self.remaining -= len(data)
        return len(data)

    def discard(self) -> bool:
        """Read and drop the rest; True when it is gone."""
        while self.remaining > 0:
            if not self.read(min(self.remaining, 65536)):
                return False
        return True


def _content_length(headers: Any) -> int | None:
    """The body's length; None for a chunked body; ValueError for a bad header."""
    if "chunked" in headers.get("Transfer-Encoding", "").lower():
        return None
    values = headers.get_all("Content-Length") or []
    if not values:
        return 0
    if len(set(values)) > 1 or not values[0].strip().isdigit() or len(values[0]) > 18:
        raise ValueError("bad Content-Length")
    return int(values[0])


class LabRequestHandler(WSGIRequestHandler):
    """HTTP/1.1 with keep-alive; hot-path requests are not logged unless they fail.

    The request handler of :class:`LabServer`: bodies read through a bounded stream,
    responses framed by Content-Length or chunked, malformed requests answered with one
    JSON sentence (the module's list).

    Examples
    --------
    >>> from photogeom.lab.app.serving import LabRequestHandler
    >>> LabRequestHandler.protocol_version, LabRequestHandler.disable_nagle_algorithm
    ('HTTP/1.1', True)
    """

    protocol_version = "HTTP/1.1"
    #: Headers and body go out at once: with Nagle's algorithm a kept-alive connection
    #: waits for the client's delayed ACK (40 ms) between them.
    disable_nagle_algorithm = True
    quiet = False
    server: LabServer

    def setup(self) -> None:
        super().setup()
        self._linger = False
        self.connection.settimeout(self.server.idle_timeout)

    def handle_one_request(self) -> None:
        self.connection.settimeout(self.server.idle_timeout)  # idle until the next request
        super().handle_one_request()

    def parse_request(self) -> bool:
        if not super().parse_request():
            return False
        if self.request_version == "HTTP/0.9":  # "GET /" alone: no status line would go out
            self.send_error(505)
            return False
        if self.request_version != "HTTP/1.1":
            self.close_connection = True  # keep-alive is HTTP/1.1 only
        return True

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """One JSON sentence for a request that cannot be served (no echo of the request)."""
        if getattr(self, "request_version", "") == "HTTP/0.9":
            self.request_version = ""  # so that the status line and headers are written
        body = _error_body(int(code))
        # an HTTP version we do not speak is the client's error: 400 (nothing >= 500 for it)
        self.send_response(400 if int(code) == 505 else int(code))
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Connection", "close")
        for key, value in SECURITY_HEADERS:
            self.send_header(key, value)
        self.end_headers()
        if getattr(self, "command", "") != "HEAD":
            self.wfile.write(body)
        self.close_connection = True

    def run_wsgi(self) -> None:
        try:
            length = _content_length(self.headers)
            environ = self.make_environ()
        except ValueError:  # a bad Content-Length, or a request target urlsplit refuses
            self.send_error(400)
            return
        if length is None:
            self.send_error(411)
            return
        expects = self.headers.get("Expect", "").lower().strip() == "100-continue"
        body = _Body(self.rfile, length, self._send_continue if expects else None)
        environ["wsgi.input"] = body
        environ["wsgi.input_terminated"] = True
        self.connection.settimeout(self.server.send_timeout)
        _Exchange(self, environ, body).run(self.server.app)
        keep = not self.close_connection
        if keep and body.remaining and (body.remaining > DRAIN_BYTES or not body.discard()):
            self.close_connection = True
        if body.remaining:
            self._linger = True

    def handle_expect_100(self) -> bool:
        return True  # "100 Continue" only when the application reads the body (_Body)

    def _send_continue(self) -> None:
        self.wfile.write(b"HTTP/1.1 100 Continue\r\n\r\n")

    def finish(self) -> None:
        super().finish()
        if self._linger:
            _linger(self.connection)

    def log_error(self, format: str, *args: Any) -> None:
        if format.startswith("Request timed out"):
            return  # an idle keep-alive connection closed: normal, not an error
        super().log_error(format, *args)

    def log_request(self, code: int | str = "-", size: int | str = "-") -> None:
        failed = str(code)[:1] in ("4", "5")
        if self.quiet and not failed:
            return
        path = getattr(self, "path", "")  # not set when the request line was unreadable
        if path.startswith(_QUIET_PREFIXES) and not failed:
            return
        line = str(getattr(self, "requestline", ""))
        shown = line if len(line) <= 200 else line[:200] + "..."
        self.log("info", '"%s" %s %s', shown.translate(_CONTROL), code, size)


def _linger(connection: socket.socket) -> None:
    """Half-close, then drop what the client still sends for up to :data:`LINGER` s."""
    try:
        connection.shutdown(socket.SHUT_WR)
        end = time.monotonic() + LINGER
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([connection], [], [], min(left, 0.2))
            if ready and not connection.recv(65536):
                break
    except OSError:
        pass


class _Exchange:
    """One WSGI call: status and headers from the app, the body framed for keep-alive."""

    def __init__(self, handler: LabRequestHandler, environ: dict[str, Any], body: _Body) -> None:
        self.handler = handler
        self.environ = environ
        self.body = body
        self.status: str | None = None
        self.headers: list[tuple[str, str]] = []
        self.sent = False
        self.chunked = False

    def start_response(
        self, status: str, headers: list[tuple[str, str]], exc_info: Any = None
    ) -> Any:
        if exc_info and self.sent:
            raise exc_info[1].with_traceback(exc_info[2])
        self.status, self.headers = status, headers
        return self.write

    def _send_headers(self) -> None:
        h = self.handler
        assert self.status is not None, "write() before start_response"
        code_text, _, reason = self.status.partition(" ")
        code = int(code_text)
        h.send_response(code, reason or None)
        keys = set()
        for key, value in self.headers:
            if key.lower() not in _HOP_BY_HOP:
                h.send_header(key, value)
                keys.add(key.lower())
        bodiless = self.environ["REQUEST_METHOD"] == "HEAD" or code < 200 or code in (204, 304)
        if "content-length" not in keys and not bodiless:
            if h.request_version == "HTTP/1.1":
                self.chunked = True
                h.send_header("Transfer-Encoding", "chunked")
            else:
                h.close_connection = True  # the end of the body is the end of the connection
        if self.body.remaining > DRAIN_BYTES:
            h.close_connection = True  # the body was not read (a refused upload)
        if h.close_connection:
            h.send_header("Connection", "close")
        else:
            h.send_header("Keep-Alive", f"timeout={h.server.idle_timeout:g}")
        h.end_headers()
        self.sent = True

    def write(self, data: bytes) -> None:
        if not self.sent:
            self._send_headers()
        if not data:
            return
        if self.chunked:
            self.handler.wfile.write(b"%x\r\n%s\r\n" % (len(data), data))
        else:
            self.handler.wfile.write(data)

    def run(self, app: Any) -> None:
        h = self.handler
        try:
            chunks: Iterable[bytes] = app(self.environ, self.start_response)
            try:
                for data in chunks:
                    self.write(data)
                if not self.sent:
                    self.write(b"")
                if self.chunked:
                    h.wfile.write(b"0\r\n\r\n")
            finally:
                close = getattr(chunks, "close", None)
                if close is not None:
                    close()
        except (ConnectionError, TimeoutError):
            h.close_connection = True
        except Exception:
            log.exception("error on request %s", h.path)
            h.close_connection = True
            if not self.sent:
                self.status, self.headers = "500 INTERNAL SERVER ERROR", []
                body = b'{"error": "internal error; the details are in the server log"}'
                self.headers = [("Content-Type", "application/json")]
                self.headers.append(("Content-Length", str(len(body))))
                with contextlib.suppress(OSError):
                    self.write(body)


class LabServer(ThreadedWSGIServer):
    """A threaded WSGI server with bounded connections and timeouts (see the module).

    ``open_connections`` counts the connections served now (at most
    ``max_connections``). Make one with :func:`make_lab_server`.

    Examples
    --------
    >>> import http.client, threading
    >>> from photogeom.lab.app.serving import make_lab_server
    >>> def hello(environ, start_response):
    ...     start_response("200 OK", [("Content-Length", "5")])
    ...     return [b"hello"]
    >>> server = make_lab_server("127.0.0.1", 0, hello, quiet=True)
    >>> thread = threading.Thread(target=server.serve_forever, daemon=True)
    >>> thread.start()
    >>> conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    >>> for _ in range(2):  # two requests, one connection
    ...     conn.request("GET", "/")
    ...     response = conn.getresponse()
    ...     print(response.status, response.read(), response.getheader("Connection"))
    200 b'hello' None
    200 b'hello' None
    >>> conn.close()
    >>> server.shutdown()
    >>> server.server_close()
    """

    block_on_close = False  # closing the server does not wait for idle keep-alive threads

    def __init__(
        self,
        host: str,
        port: int,
        app: Any,
        handler: type[LabRequestHandler],
        *,
        max_connections: int = MAX_CONNECTIONS,
        idle_timeout: float = IDLE_TIMEOUT,
        send_timeout: float = SEND_TIMEOUT,
    ) -> None:
        super().__init__(host, port, app, handler)
        self.idle_timeout = idle_timeout
        self.send_timeout = send_timeout
        self.max_connections = max_connections
        self._slots = threading.BoundedSemaphore(max_connections)
        self._count_lock = threading.Lock()
        self.open_connections = 0

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self._slots.acquire(timeout=ACCEPT_WAIT):
            self._refuse(request)
            return
        with self._count_lock:
            self.open_connections += 1
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._release()

    def _release(self) -> None:
        with self._count_lock:
            self.open_connections -= 1
        self._slots.release()

    def _refuse(self, request: socket.socket) -> None:
        """503 to a connection beyond :attr:`max_connections`, without a thread."""
        body = _error_body(503)
        head = [
            "HTTP/1.1 503 Service Unavailable",
            "Content-Type: application/json",
            f"Content-Length: {len(body)}",
            "Retry-After: 5",
            "Connection: close",
            *(f"{key}: {value}" for key, value in SECURITY_HEADERS),
        ]
        try:
            request.settimeout(0.5)
            request.sendall(("\r\n".join(head) + "\r\n\r\n").encode() + body)
        except OSError:
            pass
        self.shutdown_request(request)


class _QuietHandler(LabRequestHandler):
    quiet = True


def make_lab_server(
    host: str,
    port: int,
    app: Any,
    *,
    quiet: bool = False,
    max_connections: int = MAX_CONNECTIONS,
    idle_timeout: float = IDLE_TIMEOUT,
) -> LabServer:
    """A threaded server for ``app`` (a WSGI app such as ``create_app().server``).

    Parameters
    ----------
    host : str
        The interface, e.g. ``"127.0.0.1"``.
    port : int
        0 picks a free port (read it from ``server.port``).
    app : WSGI application
    quiet : bool
        Log only failed requests (tests and benchmarks).
    max_connections : int
        Connections served at once (:data:`MAX_CONNECTIONS`).
    idle_timeout : float
        Seconds before an idle or half-open connection is closed (:data:`IDLE_TIMEOUT`).

    Returns
    -------
    LabServer
        Not yet serving: call ``serve_forever()``.

    Examples
    --------
    >>> from photogeom.lab.app.serving import make_lab_server
    >>> def hello(environ, start_response):
    ...     start_response("200 OK", [("Content-Type", "text/plain")])
    ...     return [b"hello"]
    >>> server = make_lab_server("127.0.0.1", 0, hello, quiet=True)
    >>> server.port > 0, server.max_connections, server.idle_timeout
    (True, 64, 5.0)
    >>> server.server_close()
    """
    handler = _QuietHandler if quiet else LabRequestHandler
    return LabServer(
        host, port, app, handler, max_connections=max_connections, idle_timeout=idle_timeout
    )


def serve_workers(app: Any, host: str, port: int, **options: Any) -> None:
    """Serve ``app`` with gunicorn worker processes (``photogeom lab --workers N``).

    The options and what holds under gunicorn are those of
    :func:`photogeom.lab.app._workers.serve_workers` (docs/app.md, "A class at once");
    gunicorn is imported here (it runs on POSIX systems only).
    """
    from photogeom.lab.app._workers import serve_workers as serve

    serve(app, host, port, **options)


def share_photos(directory: str | None) -> None:
    """Keep uploaded photos in ``directory`` too, so that other processes or lab hosts
    that see it find them (None: in this process only).

    Examples
    --------
    >>> import tempfile
    >>> from photogeom.lab.app.serving import share_photos
    >>> with tempfile.TemporaryDirectory() as where:
    ...     share_photos(where)
    ...     share_photos(None)
    """
    from photogeom.lab.app._photo_sources import PHOTOS

    PHOTOS.share(directory)
