"""``photogeom lab --workers 2`` (gunicorn, issue 14): every endpoint answers, any worker
finds what another one made (rasters by their recipe, uploaded photos in the shared
directory), the guards of the lab's own server hold, and a short class of students
holding keys gets every frame with none starved. Two lab hosts behind the round-robin
proxy of docs/app.md serve one session whichever host answers."""

from __future__ import annotations

import http.client
import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pytest
from PIL import Image

from lab_support import SHOTS
from photogeom.lab.app import create_app
from photogeom.lab.app._photo_scene import default_measurement
from photogeom.lab.drawing import Raster
from photogeom.lab.render.plotly import frame_payload
from photogeom.lab.sheets import all_sheets

pytestmark = pytest.mark.slow


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class Lab:
    """``photogeom lab`` in its own process on a free port of 127.0.0.1."""

    def __init__(self, *options: str, env: dict[str, str] | None = None) -> None:
        self.port = free_port()
        command = [sys.executable, "-m", "photogeom.cli", "lab", "--port", str(self.port)]
        self.proc = subprocess.Popen(
            [*command, *options],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env={**os.environ, **(env or {})},
        )
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if "serving on" not in line:
            self.proc.kill()
            pytest.fail(f"the lab did not start: {line!r}")

    def get(self, path: str, **headers: str) -> tuple[int, dict[str, str], bytes]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=120)
        try:
            conn.request("GET", path, headers=headers)
            r = conn.getresponse()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
        finally:
            conn.close()

    def workers(self) -> list[psutil.Process]:
        return psutil.Process(self.proc.pid).children()

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        finally:
            if self.proc.stdout is not None:
                self.proc.stdout.close()


@pytest.fixture(scope="module")
def lab() -> Iterator[Lab]:
    server = Lab("--workers", "2", "--threads", "4")
    try:
        yield server
    finally:
        server.stop()


def png_bytes(size: tuple[int, int] = (64, 48)) -> bytes:
    buf = io.BytesIO()
    pixels = np.add.outer(np.arange(size[1]), np.arange(size[0])).astype(np.uint8)
    Image.fromarray(np.dstack([pixels, 255 - pixels, pixels // 2])).save(buf, "PNG")
    return buf.getvalue()


def post_json(port: int, path: str, body: bytes, content_type: str) -> tuple[int, Any]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    try:
        conn.request("POST", path, body, {"Content-Type": content_type})
        r = conn.getresponse()
        return r.status, json.loads(r.read())
    finally:
        conn.close()


def upload(port: int, photo: bytes) -> str:
    """The key of ``photo`` uploaded through the photo tool's API, as the page does."""
    status, answer = post_json(port, "/api/photo/upload?name=test.png", photo, "image/png")
    assert status == 200, answer
    assert answer["name"] == "test.png"
    return str(answer["key"])


def solve(port: int, key: str) -> tuple[int, Any]:
    """The photo tool's solve of the default measurement, on the photo ``key``."""
    doc = default_measurement()
    doc["_photo"] = {"key": key}
    return post_json(port, "/api/photo/solve", json.dumps(doc).encode(), "application/json")


def test_frames_sheets_saves_and_exports(lab):
    status, headers, body = lab.get("/api/frame/cameras?cam1_omega=3")
    assert status == 200 and headers["content-type"] == "application/json"
    assert json.loads(body)["title"]
    assert headers["x-frame-options"] == "DENY"
    status, _, body = lab.get("/api/sheets")
    assert status == 200 and {s["name"] for s in json.loads(body)} >= {"cameras", "perspective"}
    status, _, body = lab.get("/api/save/perspective?view_kappa=40")
    assert status == 200 and json.loads(body)["values"]["view_kappa"] == 40
    status, headers, body = lab.get("/api/export/perspective.svg?scene=box")
    assert status == 200 and body.startswith(b"<?xml"), body[:200]
    assert headers["content-disposition"] == 'attachment; filename="photogeom-perspective.svg"'
    status, _, body = lab.get("/api/frame/perspective?view_kappa=abc")
    assert status == 400 and "view_kappa" in json.loads(body)["error"]
    status, _, body = lab.get("/")
    assert status == 200 and b"photogeom lab" in body


def rasters_at_defaults() -> list[tuple[str, str, np.ndarray]]:
    """(sheet, raster key, pixels) of every raster the sheets draw at their defaults,
    made in this test's process (which the server never saw)."""
    found = []
    for sheet in all_sheets():
        drawing = sheet.draw(sheet.defaults())
        frame = json.loads(frame_payload(drawing, raster_url="/api/raster/"))
        urls = [im["source"] for im in frame["layout"].get("images", [])]
        images = [i.image for p in drawing.panels for i in p.items if isinstance(i, Raster)]
        for url, image in zip(urls, images, strict=False):
            key = url.removeprefix("/api/raster/").removesuffix(".png")
            found.append((sheet.name, key, np.asarray(image)))
    return found


def test_rasters_drawn_in_another_process_are_redrawn_from_their_key(lab):
    rasters = rasters_at_defaults()
    assert len({name for name, _, _ in rasters}) >= 2  # resampling and more draw rasters
    for name, key, image in rasters:
        status, headers, body = lab.get(f"/api/raster/{key}.png")
        assert status == 200, (name, body[:200])
        assert headers["content-type"] == "image/png"
        served = np.asarray(Image.open(io.BytesIO(body)))
        np.testing.assert_array_equal(served, image, err_msg=name)  # the same pixels
    status, _, body = lab.get("/api/raster/" + "0" * 32 + ".png")
    assert status == 404 and "redraw" in json.loads(body)["error"]


def wait_for_new_workers(lab: Lab, old: set[int], count: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        pids = {p.pid for p in lab.workers()}
        if len(pids) == count and not pids & old:
            status, _, _ = lab.get("/api/sheets")
            if status == 200:
                return
        time.sleep(0.2)
    pytest.fail("gunicorn did not replace its workers")


def test_an_uploaded_photo_outlives_the_worker_that_received_it(lab):
    photo = png_bytes()
    key = upload(lab.port, photo)
    status, headers, body = lab.get(f"/api/photo/{key}")
    assert status == 200 and body == photo and headers["content-type"] == "image/png"
    # every worker that could hold the photo in memory goes; gunicorn forks new ones
    # from its master, which never saw the upload
    old = {p.pid for p in lab.workers()}
    for pid in old:
        os.kill(pid, signal.SIGKILL)
    wait_for_new_workers(lab, old, 2)
    for _ in range(6):  # new connections: both new workers answer some
        status, _, body = lab.get(f"/api/photo/{key}")
        assert status == 200 and body == photo
        status, answer = solve(lab.port, key)
        assert status == 200 and answer["ok"], answer


def exchange(port: int, data: bytes, timeout: float = 10.0) -> bytes:
    """Send ``data`` on a new connection; everything the server answers until it closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        sock.sendall(data)
        answer = b""
        try:
            while chunk := sock.recv(65536):
                answer += chunk
        except (TimeoutError, ConnectionError):
            pass
    return answer


def split(answer: bytes) -> tuple[int, dict[str, str], bytes]:
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = {}
    for line in lines[1:]:
        key, _, value = line.partition(":")
        headers[key.strip().lower()] = value.strip()
    return int(lines[0].split()[1]), headers, body


MALFORMED = [
    (b"GET /" + b"a" * 9000 + b" HTTP/1.1\r\nHost: localhost\r\n\r\n", 414, "request line"),
    (b"garbage\r\n\r\n", 400, "could not be read"),
    (b"GET / HTTP/9.9\r\nHost: localhost\r\n\r\n", 400, "could not be read"),
    (b"GET / HTTP/1.1.1\r\n\r\n", 400, "could not be read"),
    (b"GET / HTTP/1.1\r\n" + b"X-A: b\r\n" * 101 + b"\r\n", 431, "more than 100 header lines"),
    (b"GET / HTTP/1.1\r\nX-A: " + b"b" * 9000 + b"\r\n\r\n", 431, "longer than 8,190"),
    (b"POST /x HTTP/1.1\r\nHost: localhost\r\nContent-Length: ten\r\n\r\n", 400, "could not"),
    (
        b"POST /api/sheets HTTP/1.1\r\nHost: localhost\r\nTransfer-Encoding: gzip\r\n\r\n",
        400,
        "could not",
    ),
    (
        b"POST /api/sheets HTTP/1.1\r\nHost: localhost\r\nTransfer-Encoding: chunked\r\n\r\n"
        b"5\r\nhello\r\n0\r\n\r\n",
        411,
        "chunked bodies are not accepted",
    ),
]


@pytest.mark.parametrize(("request_bytes", "status", "match"), MALFORMED)
def test_malformed_requests_get_one_json_sentence(lab, request_bytes, status, match):
    got, headers, body = split(exchange(lab.port, request_bytes))
    assert got == status, body[:200]
    assert headers["content-type"] == "application/json"
    assert headers["x-frame-options"] == "DENY"
    error = json.loads(body)["error"]
    assert match in error and len(error) <= 200 and "\n" not in error


def cut_off(port: int, path: str, body: bytes, announced: int) -> bytes:
    """POST ``body`` announced as ``announced`` bytes, then stop sending (half-close)."""
    head = (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/octet-stream\r\n"
        f"Content-Length: {announced}\r\n\r\n"
    ).encode()
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        sock.sendall(head + body)
        sock.shutdown(socket.SHUT_WR)
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    return answer


@pytest.mark.parametrize("path", ["/api/photo/upload?name=cut.png", "/api/photo/solve"])
def test_a_body_cut_off_before_its_length_is_named_as_such(lab, path):
    photo = png_bytes((640, 480))
    status, headers, body = split(cut_off(lab.port, path, photo[:700], len(photo)))
    assert status == 400 and headers["content-type"] == "application/json"
    assert json.loads(body)["error"] == (
        f"the request's body ended after 700 of its {len(photo):,} bytes "
        "(the upload was cut off): send it again"
    )
    assert upload(lab.port, photo)  # and the worker goes on serving


def test_host_size_and_cross_site_guards_hold(lab):
    status, headers, body = lab.get("/api/frame/cameras", Host="evil.example")
    assert status == 403 and "--allow-host" in json.loads(body)["error"]
    assert headers["content-security-policy"] == "frame-ancestors 'none'"
    status, _, body = lab.get("/api/frame/cameras", **{"Sec-Fetch-Site": "cross-site"})
    assert status == 403 and "cross-site" in json.loads(body)["error"]
    request = (
        b"POST /api/frame/cameras HTTP/1.1\r\nHost: localhost\r\n"
        b"Content-Length: %d\r\n\r\n" % (1024 * 1024 + 1)
    )  # announced, never sent: refused before the body is read
    status, _, body = split(exchange(lab.port, request))
    assert status == 413 and "larger than the limit of 1,048,576 bytes" in json.loads(body)["error"]
    status, _, body = lab.get("/api/frme")
    assert status == 404 and "no such address" in json.loads(body)["error"]


def read_answer(reader: Any) -> tuple[bytes, dict[str, str]]:
    status = reader.readline()
    headers = {}
    while (line := reader.readline()) != b"\r\n":
        key, _, value = line.decode("latin-1").partition(":")
        headers[key.strip().lower()] = value.strip()
    reader.read(int(headers.get("content-length", 0)))
    return status, headers


def test_keep_alive_and_timeouts_of_idle_and_half_open_connections(lab):
    from photogeom.lab.app._workers_http import CONNECTION_SECONDS

    request = b"GET /api/sheets HTTP/1.1\r\nHost: localhost\r\n\r\n"
    with socket.create_connection(("127.0.0.1", lab.port), timeout=20) as sock:
        reader = sock.makefile("rb")
        sock.sendall(request)
        status, headers = read_answer(reader)
        assert status.startswith(b"HTTP/1.1 200") and headers["connection"] == "keep-alive"
        sock.sendall(request)  # the same connection serves the next request
        assert read_answer(reader)[0].startswith(b"HTTP/1.1 200")
        time.sleep(CONNECTION_SECONDS + 0.2)
        sock.sendall(request)  # an old connection: answered, then closed (the client
        status, headers = read_answer(reader)  # reconnects to the least busy worker)
        assert status.startswith(b"HTTP/1.1 200") and headers["connection"] == "close"
        reader.close()
    t0 = time.monotonic()
    answer = exchange(lab.port, b"GET /api/sheets HTTP/1.1\r\nHost: loc", timeout=30)
    assert answer == b""  # the half-sent request is dropped ...
    assert time.monotonic() - t0 < 20  # ... after the read timeout (5 s), not never
    t0 = time.monotonic()
    assert exchange(lab.port, b"", timeout=30) == b""  # an idle connection too
    assert time.monotonic() - t0 < 20


def test_a_busy_class_queues_for_the_first_free_worker(lab):
    """More students asking at once than there are workers: answers close their
    connections when others wait, so that each student's next request joins the queue
    for the first free worker instead of staying with the one that answered; a student
    asking alone keeps its connection."""
    request = "GET /api/frame/cameras?cam2_kappa={:.2f} HTTP/1.1\r\nHost: localhost\r\n\r\n"
    socks = [socket.create_connection(("127.0.0.1", lab.port), timeout=60) for _ in range(8)]
    try:
        for i, sock in enumerate(socks):  # values no other test asks for: each is drawn
            sock.sendall(request.format(41.5 + i).encode())
        readers = [sock.makefile("rb") for sock in socks]
        answers = [read_answer(reader) for reader in readers]
        for reader in readers:
            reader.close()
    finally:
        for sock in socks:
            sock.close()
    assert [status.split(b" ")[1] for status, _ in answers] == [b"200"] * 8
    assert "close" in [headers["connection"] for _, headers in answers]
    time.sleep(0.5)  # the workers see the closed connections go (not requests that wait)
    with socket.create_connection(("127.0.0.1", lab.port), timeout=60) as sock:
        reader = sock.makefile("rb")
        for value in (51.5, 52.5):
            sock.sendall(request.format(value).encode())
            status, headers = read_answer(reader)
            assert status.split(b" ")[1] == b"200" and headers["connection"] == "keep-alive"
        reader.close()


def test_clients_that_send_their_headers_slowly_do_not_stop_the_workers(lab):
    """Half-sent requests on as many connections as there are threads in both workers
    hold threads, not the workers: a whole request meanwhile is answered while they
    are still open (they are dropped only after the read timeout)."""
    slow = [socket.create_connection(("127.0.0.1", lab.port), timeout=30) for _ in range(4)]
    try:
        for sock in slow:
            sock.sendall(b"GET /api/sheets HTTP/1.1\r\nHost: loc")
        time.sleep(0.3)  # each is accepted, its thread waiting for the rest
        with socket.create_connection(("127.0.0.1", lab.port), timeout=30) as sock:
            reader = sock.makefile("rb")
            sock.sendall(b"GET /api/sheets HTTP/1.1\r\nHost: localhost\r\n\r\n")
            assert read_answer(reader)[0].split(b" ")[1] == b"200"
            reader.close()
        for sock in slow:  # still open, nothing answered yet
            sock.setblocking(False)
            with pytest.raises(BlockingIOError):
                sock.recv(1)
    finally:
        for sock in slow:
            sock.close()


def student(port: int, index: int, until: float, counts: list[int], errors: list[str]) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    k = 0
    while time.monotonic() < until:
        try:
            conn.request("GET", f"/api/frame/cameras?cam1_omega={index + 0.01 * k:.3f}")
            r = conn.getresponse()
            r.read()
            if r.status == 200:
                counts[index] += 1
            else:
                errors.append(f"status {r.status}")
        except (OSError, http.client.HTTPException) as exc:
            errors.append(repr(exc))
            conn.close()
        k += 1
    conn.close()


def test_a_class_holding_keys_gets_every_frame_and_no_one_starves(lab):
    n, seconds = 12, 4.0
    counts, errors = [0] * n, []
    until = time.monotonic() + seconds
    threads = [
        threading.Thread(target=student, args=(lab.port, i, until, counts, errors))
        for i in range(n)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert errors == []
    assert min(counts) >= 1, counts
    assert min(counts) / max(counts) >= 0.2, counts  # a sanity bound: the goal is 0.5


def test_frames_are_cached_and_revalidated_whichever_worker_answers(lab):
    """The same frame over new connections (any worker answers): the bytes the sheet
    draws here, one strong ETag, and a 304 for it from every worker."""
    from photogeom.lab.app._frame_cache import etag_of
    from photogeom.lab.app.server import draw_frame
    from photogeom.lab.sheets import get_sheet

    query = {"cam1_kappa": "7.25", "glasses": "red lens left"}
    path = "/api/frame/cameras?cam1_kappa=7.25&glasses=red+lens+left"
    expected = draw_frame(get_sheet("cameras"), query)  # the cameras sheet has no rasters
    answers = [lab.get(path) for _ in range(12)]
    assert {status for status, _, _ in answers} == {200}
    assert {body for _, _, body in answers} == {expected}
    assert {h["etag"] for _, h, _ in answers} == {etag_of(expected)}
    assert {h["cache-control"] for _, h, _ in answers} == {"public, max-age=600"}
    revalidated = [lab.get(path, **{"If-None-Match": etag_of(expected)}) for _ in range(12)]
    assert {status for status, _, _ in revalidated} == {304}
    assert {body for _, _, body in revalidated} == {b""}


def test_the_temporary_photo_directory_goes_with_the_server(tmp_path):
    server = Lab("--workers", "2", "--threads", "2", env={"TMPDIR": str(tmp_path)})
    try:
        assert len(list(tmp_path.glob("photogeom-lab-*"))) == 1  # while it serves
    finally:
        server.stop()
    assert list(tmp_path.glob("photogeom-lab-*")) == []


def test_create_app_is_what_the_workers_serve():
    # the photo routes the tests drive over HTTP are the page's own
    rules = {r.rule for r in create_app().server.url_map.iter_rules()}
    assert {"/api/photo/upload", "/api/photo/solve", "/api/photo/<key>"} <= rules


DOCS = Path(__file__).resolve().parents[3] / "docs" / "app.md"


def proxy_script() -> str:
    """The plain Python proxy of docs/app.md, "Several lab hosts" (tested as printed)."""
    text = DOCS.read_text(encoding="utf-8")
    start = text.index("```python\n# lab_proxy.py")
    end = text.index("```\n", start + 10)
    return text[start + len("```python\n") : end]


@pytest.fixture(scope="module")
def two_hosts(tmp_path_factory) -> Iterator[tuple[Lab, Lab, int]]:
    """Two lab processes sharing a photo directory, behind the docs' proxy on a free port."""
    where = tmp_path_factory.mktemp("hosts")
    store = where / "photos"
    script = where / "lab_proxy.py"
    script.write_text(proxy_script(), encoding="utf-8")
    hosts = [Lab("--workers", "1", "--store-dir", str(store)) for _ in range(2)]
    urls = [f"http://127.0.0.1:{h.port}" for h in hosts]
    proxy = subprocess.Popen(
        [sys.executable, str(script), "0", *urls], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proxy.stdout is not None
        line = proxy.stdout.readline()
        assert line.startswith("proxy on http://127.0.0.1:"), line
        yield hosts[0], hosts[1], int(line.rsplit(":", 1)[1].strip(" /\n"))
    finally:
        proxy.terminate()
        proxy.wait(timeout=30)
        if proxy.stdout is not None:
            proxy.stdout.close()
        for host in hosts:
            host.stop()


def via(port: int, path: str) -> tuple[int, dict[str, str], bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    try:
        conn.request("GET", path)
        r = conn.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        conn.close()


def test_a_session_works_whichever_host_answers(two_hosts):
    first, second, proxy = two_hosts
    for k in range(6):  # the proxy takes turns: three frames from each host
        status, headers, body = via(proxy, f"/api/frame/cameras?cam1_omega={k}")
        assert status == 200 and json.loads(body)["title"], body[:200]
        assert headers["x-frame-options"] == "DENY"
    assert via(proxy, "/")[0] == 200
    for k in range(2):  # a frame from one host, its raster from the other (and back)
        status, _, body = via(proxy, f"/api/frame/resampling?angle={20 + k}")
        source = json.loads(body)["layout"]["images"][0]["source"]
        status, headers, png = via(proxy, source)
        assert status == 200 and headers["content-type"] == "image/png"
        assert png == first.get(source)[2] == second.get(source)[2]
    photo = png_bytes((80, 60))
    key = upload(proxy, photo)
    for _ in range(2):
        assert via(proxy, f"/api/photo/{key}")[2] == photo
        status, answer = solve(proxy, key)
        assert status == 200 and answer["ok"], answer
    assert first.get(f"/api/photo/{key}")[2] == photo == second.get(f"/api/photo/{key}")[2]
    for host in (first, second):
        assert solve(host.port, key)[0] == 200


def test_a_host_that_does_not_share_the_photos_says_to_load_again(two_hosts):
    first, _, _ = two_hosts
    lone = Lab("--workers", "1")
    try:
        photo = png_bytes((70, 50))
        key = upload(first.port, photo)
        status, _, body = lone.get(f"/api/photo/{key}")
        assert status == 404 and "load it again" in json.loads(body)["error"]
        status, answer = solve(lone.port, key)
        assert status == 400 and "is not held by the lab" in answer["error"]
        assert answer["error"].endswith("load it again")
    finally:
        lone.stop()


@pytest.mark.browser
def test_the_page_holds_a_key_served_by_the_workers(lab, page):
    """The whole page under gunicorn: Dash's files, the first picture, a held key whose
    frames come from both workers over connections closed every second."""
    base = f"http://127.0.0.1:{lab.port}"
    page.goto(f"{base}/cameras?_sel=cam1_omega")
    page.wait_for_selector("#pg-graph .js-plotly-plot .main-svg", timeout=60_000)
    page.wait_for_function("window.pgLab && window.pgLab.sheet === 'cameras'", timeout=60_000)
    frames0 = page.evaluate("window.pgLab.frames")
    page.keyboard.down("q")
    page.wait_for_timeout(1500)
    page.wait_for_function(f"window.pgLab.frames >= {frames0 + 5}", timeout=30_000)
    page.keyboard.up("q")
    page.wait_for_function("!window.pgLab.inflight && !window.pgLab.hold", timeout=30_000)
    assert page.console_errors == []
    assert page.inner_text("#pg-message").strip() == ""
    page.screenshot(path=str(SHOTS / "workers-cameras.png"))
