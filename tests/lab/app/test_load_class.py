"""A class in step on one lab server (the threaded server in this process): every
student gets every frame, each frame is drawn once however many students ask for it at
about the same time, and what they get is the frame the sheet draws."""

from __future__ import annotations

import http.client
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from photogeom.lab.app import create_app
from photogeom.lab.app.server import FRAMES, draw_frame
from photogeom.lab.app.serving import make_lab_server
from photogeom.lab.sheets import get_sheet

STUDENTS, FRAMES_ASKED = 10, 20


def frame_path(k: int) -> str:
    return f"/api/frame/cameras?cam1_kappa={11.5 + k}&glasses=red+lens+left"


@pytest.fixture()
def server() -> Iterator[Any]:
    lab = make_lab_server("127.0.0.1", 0, create_app().server, quiet=True)
    thread = threading.Thread(target=lab.serve_forever, daemon=True)
    thread.start()
    try:
        yield lab
    finally:
        lab.shutdown()
        lab.server_close()


def student(port: int, start: threading.Barrier, got: list[Any]) -> None:
    """Ask for the class's frames in order on one keep-alive connection."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    start.wait()
    try:
        for k in range(FRAMES_ASKED):
            conn.request("GET", frame_path(k))
            r = conn.getresponse()
            got.append((k, r.status, r.getheader("ETag"), r.read()))
    finally:
        conn.close()


def test_a_class_in_step_costs_one_drawing_a_frame(server):
    FRAMES.clear()
    misses, hits = FRAMES.misses, FRAMES.hits
    start = threading.Barrier(STUDENTS)
    answers: list[list[Any]] = [[] for _ in range(STUDENTS)]
    threads = [
        threading.Thread(target=student, args=(server.port, start, answers[i]))
        for i in range(STUDENTS)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert all(len(a) == FRAMES_ASKED for a in answers), [len(a) for a in answers]
    assert FRAMES.misses - misses == FRAMES_ASKED  # one drawing a frame
    assert FRAMES.hits - hits == (STUDENTS - 1) * FRAMES_ASKED
    sheet = get_sheet("cameras")
    for k in range(FRAMES_ASKED):
        query = {"cam1_kappa": str(11.5 + k), "glasses": "red lens left"}
        expected = draw_frame(sheet, query)
        got = {(status, etag, body) for a in answers for j, status, etag, body in a if j == k}
        assert len(got) == 1, f"frame {k}: the students got different answers"
        status, etag, body = got.pop()
        assert status == 200 and body == expected and etag
