"""The lab's gunicorn worker: gunicorn's threaded worker with the lab's HTTP rules.

:class:`LabThreadWorker` is gunicorn's ``gthread`` worker (HTTP/1.1 keep-alive, a pool of
threads, the connections waiting for their next request watched by one selector) with
what the lab's own server (:mod:`photogeom.lab.app.serving`) does besides:

- malformed requests are answered with one JSON sentence and the lab's security headers
  (gunicorn writes an HTML page): a request line over the limit 414, too many or too long
  header lines 431, a transfer coding other than chunked 411, anything else unreadable
  400 (an HTTP version we do not speak is the client's error too: 400);
- a request must arrive within :data:`~photogeom.lab.app.serving.IDLE_TIMEOUT` seconds
  once it has begun (gunicorn would wait for the rest of a half-sent request for ever),
  and its answer be sent within :data:`~photogeom.lab.app.serving.SEND_TIMEOUT`;
- a connection is closed after a request once it has been open for
  :data:`CONNECTION_SECONDS` (or has served :data:`REQUESTS_PER_CONNECTION` requests): the
  client opens a new one, which the least busy worker accepts first (its main thread
  waits least for the interpreter), so that held keys spread over the workers every
  second instead of staying where their first connection landed (a worker that got 22
  of 30 students gave each of them a quarter of the frames the other worker's 8 got).

Examples
--------
>>> from photogeom.lab.app._workers_http import LabThreadWorker, error_response
>>> LabThreadWorker.__mro__[1].__name__
'ThreadWorker'
>>> error_response(431).split(b"\\r\\n")[0]
b'HTTP/1.1 431 Request Header Fields Too Large'
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
from typing import Any

from gunicorn.http import errors as http_errors
from gunicorn.util import write_nonblock
from gunicorn.workers.gthread import TConn, ThreadWorker

from photogeom.lab.app._security import SECURITY_HEADERS

__all__ = [
    "CONNECTION_SECONDS",
    "REQUESTS_PER_CONNECTION",
    "LabThreadWorker",
    "error_response",
]

#: Requests served on one connection before it is closed (and reopened by the client).
REQUESTS_PER_CONNECTION = 200
#: Seconds a connection stays open for more requests (a new one costs a TCP handshake).
CONNECTION_SECONDS = 1.0
#: Seconds to receive the rest of a request once it has begun.
READ_TIMEOUT = 5.0
#: Seconds to read a request's body and send its answer.
WRITE_TIMEOUT = 60.0

_REASONS = {
    400: "Bad Request",
    411: "Length Required",
    414: "URI Too Long",
    431: "Request Header Fields Too Large",
    500: "Internal Server Error",
}
_SENTENCES = {
    400: "the request line or its headers could not be read",
    411: "a request body needs a Content-Length (only chunked bodies are read otherwise)",
    414: "the request line is longer than the lab accepts (8,190 bytes)",
    431: "the request has more than 100 header lines or one longer than 8,190 bytes",
    500: "internal error; the details are in the server log",
}
log = logging.getLogger(__name__)


def error_response(status: int) -> bytes:
    """The whole HTTP answer for a request that cannot be read: status, headers, JSON."""
    body = json.dumps({"error": _SENTENCES[status]}).encode()
    head = [
        f"HTTP/1.1 {status} {_REASONS[status]}",
        "Content-Type: application/json",
        f"Content-Length: {len(body)}",
        "Connection: close",
        "Cache-Control: no-store",
        *(f"{key}: {value}" for key, value in SECURITY_HEADERS),
    ]
    return ("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + body


def _status_of(exc: BaseException) -> int:
    """The status of a request gunicorn could not parse (500 for anything else)."""
    if isinstance(exc, http_errors.LimitRequestLine):
        return 414
    if isinstance(exc, http_errors.LimitRequestHeaders):
        return 431
    if isinstance(exc, http_errors.UnsupportedTransferCoding):
        return 411
    if isinstance(exc, http_errors.InvalidResponseHeader | http_errors.InvalidResponseHeaderName):
        return 500  # the application's fault
    if isinstance(exc, http_errors.ParseException | TimeoutError):
        return 400
    return 500


class _LabConn(TConn):
    """A connection that counts its requests and bounds its reads (see the module)."""

    def __init__(self, cfg: Any, sock: Any, client: Any, server: Any) -> None:
        super().__init__(cfg, sock, client, server)
        self.requests = 0
        self.opened = time.monotonic()

    def init(self) -> None:
        super().init()
        # the worker has just made the socket blocking (no timeout): bound the reads
        self.sock.settimeout(READ_TIMEOUT)
        unreader = getattr(self.parser, "unreader", None)
        if unreader is not None and not isinstance(unreader.sock, _TimedReads):
            unreader.sock = _TimedReads(self.sock)


class _TimedReads:
    """The parser's view of a socket: a read that times out ends the connection, as a
    client that went away does (no traceback in the log)."""

    def __init__(self, sock: Any) -> None:
        self._sock = sock

    def recv(self, size: int) -> bytes:
        try:
            return bytes(self._sock.recv(size))
        except TimeoutError:
            return b""


class LabThreadWorker(ThreadWorker):
    """gunicorn's threaded worker with the lab's answers to malformed requests, read
    timeouts and connection recycling (see the module)."""

    def accept(self, listener: Any) -> None:
        """Accept a connection as gunicorn does, as a :class:`_LabConn`."""
        try:
            client_sock, client_addr = listener.accept()
        except (BlockingIOError, InterruptedError, ConnectionAbortedError):
            return
        self.nr_conns += 1
        client_sock.setblocking(True)
        self.enqueue_req(_LabConn(self.cfg, client_sock, client_addr, listener.getsockname()))

    def handle_request(self, req: Any, conn: Any) -> Any:
        """Serve one request (the body and answer within :data:`WRITE_TIMEOUT`); close
        the connection after it when the connection is old (see the module)."""
        conn.sock.settimeout(WRITE_TIMEOUT)
        if isinstance(conn, _LabConn):
            conn.requests += 1
            age = time.monotonic() - conn.opened
            if conn.requests >= REQUESTS_PER_CONNECTION or age >= CONNECTION_SECONDS:
                req.must_close = True
        return super().handle_request(req, conn)

    def handle_error(self, req: Any, client: Any, addr: Any, exc: BaseException) -> None:
        """One JSON sentence (and the security headers) instead of gunicorn's page."""
        status = _status_of(exc)
        if status >= 500:
            log.error("error on a request", exc_info=exc)
        else:
            where = addr[0] if isinstance(addr, tuple) and addr else "?"
            log.info("refused a request from %s: %s", where, " ".join(str(exc).split())[:200])
        with contextlib.suppress(OSError):
            write_nonblock(client, error_response(status))
