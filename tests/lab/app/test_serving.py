"""The lab's HTTP server over raw sockets on 127.0.0.1 (issue 15, defect 4): keep-alive,
answers to malformed requests, timeouts for idle and half-open connections, a bound on
connection threads, and request bodies refused before they are read."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from photogeom.lab.app import serving
from photogeom.lab.app.serving import make_lab_server


def hello(environ: dict[str, Any], start_response: Any) -> list[bytes]:
    """A tiny WSGI app: echoes the length of the body it read."""
    body = environ["wsgi.input"].read() if environ["PATH_INFO"] == "/read" else b""
    start_response("200 OK", [("Content-Type", "text/plain")])
    return [b"read %d" % len(body)]


def streamed(environ: dict[str, Any], start_response: Any) -> Iterator[bytes]:
    """No Content-Length: the server frames the body (chunked)."""
    start_response("200 OK", [("Content-Type", "text/plain")])
    yield b"one "
    yield b"two"


class Served:
    def __init__(self, app: Any, **options: Any) -> None:
        self.server = make_lab_server("127.0.0.1", 0, app, quiet=True, **options)
        self.port = self.server.port
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def connect(self, timeout: float = 10.0) -> socket.socket:
        return socket.create_connection(("127.0.0.1", self.port), timeout=timeout)

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(timeout=10)


@pytest.fixture
def served() -> Iterator[Served]:
    s = Served(hello, idle_timeout=1.0)
    try:
        yield s
    finally:
        s.close()


_READERS: dict[int, Any] = {}


def read_response(sock: socket.socket) -> tuple[int, dict[str, str], bytes]:
    """One response from ``sock`` (Content-Length or chunked), leaving the rest."""
    reader = _READERS.get(id(sock))
    if reader is None or reader.raw._sock is not sock:
        reader = _READERS[id(sock)] = sock.makefile("rb")
    status = reader.readline()
    assert status.startswith(b"HTTP/1.1 "), status
    headers: dict[str, str] = {}
    while (line := reader.readline()) not in (b"\r\n", b""):
        key, _, value = line.decode("latin-1").partition(":")
        headers[key.strip().lower()] = value.strip()
    if "content-length" in headers:
        body = reader.read(int(headers["content-length"]))
    elif headers.get("transfer-encoding") == "chunked":
        body = b""
        while (size := int(reader.readline().strip(), 16)) > 0:
            body += reader.read(size)
            reader.readline()
        reader.readline()
    else:
        body = reader.read()
    return int(status.split()[1]), headers, body


def closed_within(sock: socket.socket, seconds: float) -> bool:
    """True when the server closes ``sock`` (EOF or reset) within ``seconds``."""
    sock.settimeout(seconds)
    try:
        while sock.recv(65536):
            pass
    except TimeoutError:
        return False
    except ConnectionError:
        return True
    return True


def test_two_requests_on_one_socket_get_two_responses(served):
    with served.connect() as sock:
        request = b"GET /x HTTP/1.1\r\nHost: localhost\r\n\r\n"
        sock.sendall(request + request)  # pipelined
        for _ in range(2):
            status, headers, body = read_response(sock)
            assert (status, body) == (200, b"read 0")
            assert headers.get("connection") != "close"
            assert headers["keep-alive"] == "timeout=1"
        sock.sendall(b"POST /read HTTP/1.1\r\nHost: localhost\r\nContent-Length: 5\r\n\r\nhello")
        assert read_response(sock)[2] == b"read 5"
        # a body the app did not read is discarded before the next request line
        sock.sendall(b"POST /x HTTP/1.1\r\nHost: localhost\r\nContent-Length: 3\r\n\r\nabc")
        assert read_response(sock)[0] == 200
        sock.sendall(request)
        assert read_response(sock)[2] == b"read 0"


def test_a_response_without_length_is_chunked_and_the_connection_kept():
    s = Served(streamed, idle_timeout=1.0)
    try:
        with s.connect() as sock:
            for _ in range(2):
                sock.sendall(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
                status, headers, body = read_response(sock)
                assert (status, body, headers["transfer-encoding"]) == (200, b"one two", "chunked")
    finally:
        s.close()


def test_http_1_0_and_connection_close_close_after_the_answer(served):
    for request in (
        b"GET /x HTTP/1.0\r\n\r\n",
        b"GET /x HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n",
    ):
        with served.connect() as sock:
            sock.sendall(request)
            status, headers, _ = read_response(sock)
            assert status == 200 and headers["connection"] == "close"
            assert closed_within(sock, 2.0)


MALFORMED = [
    (b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\n\r\n", 414, "longer than 65,536 bytes"),
    (b"garbage\r\n\r\n", 400, "could not be read"),
    (b"GET / HTTP/9.9\r\n\r\n", 400, "only HTTP/1.0 and HTTP/1.1"),
    (b"GET / HTTP/1.1.1\r\n\r\n", 400, "could not be read"),
    (b"GET /\r\n\r\n", 400, "only HTTP/1.0 and HTTP/1.1"),  # HTTP/0.9
    (b"GET / HTTP/1.1\r\n" + b"X-A: b\r\n" * 101 + b"\r\n", 431, "more than 100 header lines"),
    (b"GET http://[::1 HTTP/1.1\r\n\r\n", 400, "could not be read"),
    (b"POST /x HTTP/1.1\r\nContent-Length: ten\r\n\r\n", 400, "could not be read"),
    (b"POST /x HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n", 400, "could not"),
    (b"POST /x HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n", 411, "Content-Length"),
]


@pytest.mark.parametrize(("request_bytes", "status", "match"), MALFORMED)
def test_malformed_requests_get_an_answer(served, request_bytes, status, match):
    with served.connect() as sock:
        sock.sendall(request_bytes)
        got, headers, body = read_response(sock)
    assert got == status
    assert headers["content-type"] == "application/json"
    assert headers["connection"] == "close" and headers["x-frame-options"] == "DENY"
    error = json.loads(body)["error"]
    assert match in error and len(error) <= 200


def test_an_idle_or_half_open_connection_is_closed_after_the_idle_timeout(served):
    with served.connect() as idle, served.connect() as half:
        half.sendall(b"GET / HTTP/1.1\r\nHost: local")  # never finished
        t0 = time.monotonic()
        assert closed_within(idle, 5.0) and closed_within(half, 5.0)
        assert time.monotonic() - t0 < 4.0  # the idle timeout is 1 s
    assert serving.IDLE_TIMEOUT == 5.0  # the lab's (stated in docs/app.md)


def test_connection_threads_are_bounded_and_the_rest_answered_503(monkeypatch):
    monkeypatch.setattr(serving, "ACCEPT_WAIT", 0.1)
    s = Served(hello, idle_timeout=1.0, max_connections=4)
    socks = []
    try:
        threads_before = threading.active_count()
        for _ in range(12):
            sock = s.connect()
            sock.sendall(b"GET / HTTP/1.1\r\n")  # half-open: the request never ends
            socks.append(sock)
        time.sleep(0.3)
        assert s.server.open_connections <= 4
        assert threading.active_count() <= threads_before + 4
        answers = []
        for sock in socks:
            sock.settimeout(10.0)
            data = b""
            try:
                while chunk := sock.recv(65536):
                    data += chunk
            except ConnectionError:
                pass
            answers.append(data)  # every connection ends: 503, or closed by the timeout
        refused = [a for a in answers if a.startswith(b"HTTP/1.1 503")]
        assert len(refused) >= 12 - 4  # every connection beyond the four threads
        assert all(a == b"" or a in refused for a in answers)
        assert all(b"too many connections" in a for a in refused)
        deadline = time.monotonic() + 5
        while s.server.open_connections and time.monotonic() < deadline:
            time.sleep(0.05)
        assert s.server.open_connections == 0
        with s.connect() as sock:  # and the server still serves
            sock.sendall(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
            assert read_response(sock)[0] == 200
    finally:
        for sock in socks:
            sock.close()
        s.close()


def test_lab_keeps_alive_and_refuses_a_large_body_before_reading_it(lab_server):
    with socket.create_connection(("127.0.0.1", lab_server.server.port), timeout=30) as sock:
        for _ in range(2):
            sock.sendall(b"GET /api/sheets HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            status, headers, body = read_response(sock)
            assert status == 200 and headers.get("connection") != "close"
            assert json.loads(body)[0]["name"]
        head = (
            b"POST /_dash-update-component HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\nExpect: 100-continue\r\n"
            b"Content-Length: 200000000\r\n\r\n"
        )
        sock.sendall(head)  # 200 MB announced, none sent: the answer comes at once
        status, headers, body = read_response(sock)
        assert status == 413 and headers["connection"] == "close"
        assert json.loads(body) == {
            "error": "the request body is larger than the limit of 12,233,388 bytes"
        }
        assert closed_within(sock, 5.0)


def test_a_body_cut_off_before_its_length_is_named_as_such(lab_server):
    """The threaded server (``--workers 1``): werkzeug notices the short body itself."""
    announced = 5000
    with socket.create_connection(("127.0.0.1", lab_server.server.port), timeout=30) as sock:
        sock.sendall(
            b"POST /api/photo/upload?name=cut.png HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: image/png\r\nContent-Length: %d\r\n\r\n"
            % announced
            + b"\x89PNG\r\n\x1a\n" * 40
        )
        sock.shutdown(socket.SHUT_WR)
        status, headers, body = read_response(sock)
    assert status == 400 and headers["content-type"] == "application/json"
    assert json.loads(body)["error"] == (
        f"the request's body ended after 320 of its {announced:,} bytes "
        "(the upload was cut off): send it again"
    )
