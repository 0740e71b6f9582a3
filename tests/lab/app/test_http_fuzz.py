"""The lab's HTTP surface fuzzed (issue 15, goal "a fuzz suite"): every /api endpoint with
Hypothesis-generated paths and query strings (unicode, huge values, NaN, repeated keys,
bad sheet names and formats) through Flask's test client, and malformed request lines
over raw sockets to the real server.

Asserted for every request: no status >= 500, an answer on every connection, no
traceback in any body, and under /api/ a JSON error of one sentence of at most 200
characters. ``PHOTOGEOM_FUZZ_EXAMPLES`` raises the number of examples (``make fuzz``).
"""

from __future__ import annotations

import os
import socket
from typing import Any
from urllib.parse import quote, urlencode

import orjson
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.lab import sheets as registry

EXAMPLES = int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 50))
SHEETS = [s.name for s in registry.all_sheets()]
PARAMETERS = sorted({p.name for s in registry.all_sheets() for p in s.parameters})
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


HOSTILE_NUMBERS = "nan NaN inf -inf 1e400 -1e400 1e-310 -0 0x10 1_0 ٥ ５ 1e308 -1e308 0 1 -1 45.5"
numbers = st.sampled_from([*HOSTILE_NUMBERS.split(), "TRUE ", "true", "", " ", "9" * 5000])
texts = st.text(max_size=40) | st.text(min_size=2000, max_size=4000, alphabet="x%é\0")
values = numbers | texts | st.floats().map(repr) | st.integers().map(str)
keys = (
    st.sampled_from(PARAMETERS)
    | st.sampled_from(["_sel", "_inc.view_kappa", "_inc.step", "_inc.", "__proto__"])
    | st.text(max_size=20)
)
queries = st.lists(st.tuples(keys, values), max_size=6).map(lambda pairs: urlencode(pairs))
raw_queries = st.text(max_size=60).map(lambda t: quote(t, safe="=&;%+"))
sheet_names = st.sampled_from(SHEETS) | st.text(max_size=30) | st.just("x" * 3000)
formats = st.sampled_from(["svg", "pdf", "png", "gif", "SVG", "", "svg.png"]) | st.text(max_size=8)
segments = st.text(max_size=30).map(lambda t: quote(t, safe=""))


@st.composite
def api_urls(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["frame", "save", "sheets", "raster", "photo", "page", "other"]))
    query = draw(queries | raw_queries)
    name = quote(draw(sheet_names), safe="")
    if kind == "frame":
        return f"/api/frame/{name}?{query}"
    if kind == "save":
        return f"/api/save/{name}?{query}"
    if kind == "sheets":
        return f"/api/sheets?{query}"
    if kind == "raster":
        return f"/api/raster/{draw(segments)}.png"
    if kind == "photo":
        return f"/api/photo/{draw(segments)}"
    if kind == "page":
        return f"/photo?{query}"
    return f"/api/{draw(segments)}/{draw(segments)}?{query}"


def check(url: str, response: Any) -> None:
    body = response.data
    assert response.status_code < 500, (url[:300], body[:300])
    assert b"Traceback" not in body and b'File "' not in body, url[:300]
    if url.startswith("/api/"):
        assert response.mimetype != "text/html" or not body, url[:300]  # never the app's page
    if url.startswith("/api/") and response.status_code >= 400:
        assert response.mimetype == "application/json", url[:300]
        error = orjson.loads(body)["error"]
        assert isinstance(error, str) and "\n" not in error, error
        assert 0 < len(error) <= 200, (url[:300], error[:300])


@FUZZ
@given(url=api_urls())
def test_api_endpoints_never_fail(client, url):
    check(url, client.get(url))


@settings(FUZZ, max_examples=max(EXAMPLES // 5, 8))
@given(name=sheet_names, fmt=formats, query=queries)
def test_export_endpoint_never_fails(client, name, fmt, query):
    url = f"/api/export/{quote(name, safe='')}.{quote(fmt, safe='')}?{query}"
    check(url, client.get(url))


@FUZZ
@given(url=api_urls(), method=st.sampled_from(["POST", "PUT", "DELETE", "PATCH", "OPTIONS"]))
def test_other_methods_never_fail(client, url, method):
    check(url, client.open(url, method=method, data=b"{}"))


# raw request lines: any bytes but CR and LF inside a line
line_bytes = st.binary(max_size=80).map(lambda b: b.replace(b"\r", b"").replace(b"\n", b""))
methods = st.sampled_from([b"GET", b"POST", b"HEAD", b"BREW", b"get", b""]) | line_bytes
targets = (
    st.sampled_from([b"/", b"/api/frame/perspective", b"*", b"http://[::1", b"//x", b"/%ZZ"])
    | line_bytes.map(lambda b: b"/" + b)
    | st.just(b"/" + b"a" * 70_000)
)
versions = st.sampled_from([b"HTTP/1.1", b"HTTP/1.0", b"HTTP/9.9", b"HTTP/0.9", b"HTTP/1"]) | (
    line_bytes
)
headers = st.lists(
    st.sampled_from([b"Host: localhost", b"Host: evil.example", b"Connection: close"])
    | line_bytes.filter(
        lambda b: b"content-length" not in b.lower() and b"expect" not in b.lower()
    ),
    max_size=4,
)


def exchange(port: int, data: bytes) -> bytes:
    """Send ``data``, half-close, read the answer until the server closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=20) as sock:
        sock.sendall(data)
        sock.shutdown(socket.SHUT_WR)
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    return answer


@FUZZ
@given(method=methods, target=targets, version=versions, extra=headers)
def test_malformed_request_lines_get_an_answer(lab_server, method, target, version, extra):
    line = b" ".join(part for part in (method, target, version) if part)
    data = b"\r\n".join([line, *extra]) + b"\r\n\r\n"
    answer = exchange(lab_server.server.port, data)
    assert answer.startswith(b"HTTP/1."), (data[:200], answer[:200])  # no dropped connection
    status = int(answer.split(b" ", 2)[1])
    assert status < 500, (data[:200], answer[:300])
    assert b"Traceback" not in answer
    head, _, body = answer.partition(b"\r\n\r\n")
    if b"application/json" in head:
        error = orjson.loads(body.split(b"\r\n")[1] if b"chunked" in head else body)
        assert len(error["error"]) <= 200
