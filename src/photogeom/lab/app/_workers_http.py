"""The lab's gunicorn worker: gunicorn's threaded worker with the lab's HTTP rules.

:class:`LabThreadWorker` is gunicorn's ``gthread`` worker (HTTP/1.1 keep-alive, a pool of
threads, the connections waiting for their next request watched by one selector) with
what the lab's own server (:mod:`photogeom.lab.app.serving`) does besides:

- malformed requests are answered with one JSON sentence and the lab's security headers
  (gunicorn writes an HTML page): a request line over the limit 414, too many or too long
  header lines 431, a transfer coding other than chunked 411, anything else unreadable
  400 (an HTTP version we do not speak is the client's error too: 400);
- once a request has begun, each of its reads must arrive within :data:`READ_TIMEOUT`
  seconds (gunicorn would wait for the rest of a half-sent request for ever), and its
  answer be sent within :data:`WRITE_TIMEOUT`;
- **a class is served first come, first served by whichever worker is free**. A worker
  answers one drawing at a time and accepts a new connection only when it has nothing to
  do (a request waiting for an export process or for an upload's bytes does not count),
  so the connections that wait in the listening socket's queue go to the first worker
  that is free. When another request is waiting (in that queue, or on one of this
  worker's connections), the answer says ``Connection: close``: the student's next
  request joins the queue behind the others instead of staying with this worker. One
  student alone keeps its connection. Without this, a worker holds the connections it
  once accepted: one with 18 of 30 students gives each of them two thirds of what the
  other's 12 get, and 8 threads drawing at once in one process take turns at the
  interpreter, so that a frame waits for the others' (p95 225 ms at 30 students against
  a median of 104 ms, benchmarks/lab_load.py);
- a connection is also closed after a request once it has been open for
  :data:`CONNECTION_SECONDS` (or has served :data:`REQUESTS_PER_CONNECTION` requests);
- a connection closed with nothing left to read is closed at once (gunicorn lingers in
  its main thread until the client closes too, which delays every other connection).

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
import select
import socket
import threading
import time
from typing import Any

from gunicorn.http import errors as http_errors
from gunicorn.util import write_nonblock
from gunicorn.workers.gthread import TConn, ThreadWorker

from photogeom.lab.app._security import SECURITY_HEADERS

__all__ = [
    "CONNECTION_SECONDS",
    "FIRST_REQUEST_WAIT",
    "REQUESTS_PER_CONNECTION",
    "WAITING_PATHS",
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
#: Seconds a thread waits for the first request of a new connection; after that the
#: connection waits in the worker's selector (a browser's spare connection takes no
#: thread and does not keep the worker from accepting).
FIRST_REQUEST_WAIT = 0.05
#: Requests that wait for another process or the network rather than draw.
WAITING_PATHS = ("/api/export/", "/api/photo/upload")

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
        self.data_ready: bool = False

    def wait_for_data(self, timeout: float) -> bool:
        """Whether the first request has come within :data:`FIRST_REQUEST_WAIT` (else the
        connection waits in the main thread's selector, not in a thread of the pool); one
        poll, not a selector made for each connection."""
        if not self.data_ready:
            poll = select.poll()
            poll.register(self.sock, select.POLLIN)
            try:
                self.data_ready = bool(poll.poll(1e3 * min(timeout, FIRST_REQUEST_WAIT)))
            except OSError:
                return False
        return bool(self.data_ready)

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


def _nothing_to_read(sock: socket.socket) -> bool:
    """True when nothing has arrived on ``sock`` that was not read (closing it then
    sends no reset that could cut off the answer at the client)."""
    try:
        sock.setblocking(False)  # with a timeout, recv would first wait for a byte
        sock.recv(1, socket.MSG_PEEK)
    except BlockingIOError:
        return True
    except OSError:
        return False
    return False  # a byte, or the client's end of the connection


class LabThreadWorker(ThreadWorker):
    """gunicorn's threaded worker with the lab's answers to malformed requests, read
    timeouts, and a class served first come, first served (see the module).

    ``in_flight`` (the connections in the thread pool), ``waiting`` (the requests among
    them that wait for another process or the network) and ``unread`` (connections handed
    to the pool whose request line and headers have not been read yet) are kept by the
    main thread and the pool's threads; the main thread alone accepts and registers
    sockets. A connection whose headers are not read within :data:`FIRST_REQUEST_WAIT`
    no longer keeps the worker from accepting (a client sending its headers byte by byte
    holds one thread, not the worker).
    """

    wsgi: Any  # the application, set by gunicorn's load_wsgi

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.in_flight = 0
        self.waiting = 0
        self.unread: dict[int, float] = {}  # id of the connection: when it was handed over
        self._waiting_lock = threading.Lock()

    def load_wsgi(self) -> None:
        """The app, its answers closing their connection when others wait (see the
        module; decided when the answer is ready, not when its request came)."""
        super().load_wsgi()
        app = self.wsgi

        def answer(environ: dict[str, Any], start_response: Any) -> Any:
            def start(status: str, headers: list[Any], exc_info: Any = None) -> Any:
                if self.others_wait():
                    start_response.__self__.force_close()  # gunicorn's Response
                return start_response(status, headers, exc_info)

            return app(environ, start)

        self.wsgi = answer

    def busy(self) -> bool:
        """True while a request of this worker draws (or waits for its turn to), unless
        it is only a connection whose headers are late."""
        return self.in_flight - self.waiting - self._late_count() >= 1

    def _late_count(self) -> int:
        """Connections handed over whose headers are late (they hold no drawing)."""
        return sum(1 for t in list(self.unread.values()) if self._late(t))

    @staticmethod
    def _late(handed_over: float) -> bool:
        return time.monotonic() - handed_over > FIRST_REQUEST_WAIT

    def wait_for_and_dispatch_events(self, timeout: float) -> None:
        """gunicorn's wait, shortened to the moment a connection's headers are late
        (then accepting is allowed again)."""
        pending = [t for t in list(self.unread.values()) if not self._late(t)]
        if pending:
            late_at = min(pending) + FIRST_REQUEST_WAIT + 0.001
            timeout = min(timeout, max(0.0, late_at - time.monotonic()))
        super().wait_for_and_dispatch_events(timeout)
        if pending:
            self.update_accepting()

    def others_wait(self) -> bool:
        """True when a request besides the one being answered waits: in this worker, on
        one of its idle connections, or in the listening socket's queue."""
        if self.in_flight - self.waiting - self._late_count() > 1:
            return True
        poll = select.poll()
        for sock in [*self.sockets, *(c.sock for c in list(self.keepalived_conns))]:
            try:
                poll.register(sock, select.POLLIN)
            except (OSError, ValueError):  # this connection closed meanwhile: the others count
                continue
        return bool(poll.poll(0))

    def set_accept_enabled(self, enabled: bool) -> None:
        """Accept new connections only when asked to and not :meth:`busy`."""
        super().set_accept_enabled(enabled and not self.busy())

    def update_accepting(self) -> None:
        self.set_accept_enabled(self.alive and self.nr_conns < self.worker_connections)

    def enqueue_req(self, conn: Any) -> None:
        """Hand a connection with a request to the pool (and accept no more meanwhile)."""
        self.in_flight += 1
        self.unread[id(conn)] = time.monotonic()
        super().enqueue_req(conn)
        self.update_accepting()

    def finish_request(self, conn: Any, fs: Any) -> None:
        """After a request: keep or close its connection (at once when nothing is left
        to read), then accept again when free."""
        self.in_flight -= 1
        self.unread.pop(id(conn), None)
        try:
            closing = not fs.cancelled() and fs.exception() is None and fs.result() is False
            if closing and isinstance(conn, _LabConn) and _nothing_to_read(conn.sock):
                self.nr_conns -= 1
                conn.close()
            else:
                super().finish_request(conn, fs)
        finally:
            self.update_accepting()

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
        self.unread.pop(id(conn), None)  # its headers are read
        conn.sock.settimeout(WRITE_TIMEOUT)
        if isinstance(conn, _LabConn):
            conn.requests += 1
            age = time.monotonic() - conn.opened
            if conn.requests >= REQUESTS_PER_CONNECTION or age >= CONNECTION_SECONDS:
                req.must_close = True
        waits = str(getattr(req, "path", "")).startswith(WAITING_PATHS)
        if waits:
            with self._waiting_lock:
                self.waiting += 1
            self.method_queue.defer(self.update_accepting)
        try:
            return super().handle_request(req, conn)
        finally:
            if waits:
                with self._waiting_lock:
                    self.waiting -= 1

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
