"""The frame cache (``_frame_cache.FrameCache``) and the frames' HTTP caching: a cached
frame is the frame the sheet draws, byte for byte; the cache is bounded; a frame asked for
by many requests at once is drawn once; ETags give 304s."""

from __future__ import annotations

import threading
import time
import tracemalloc
from typing import Any

import orjson
import pytest

from lab_support import registry_with_demo
from photogeom.errors import InputError
from photogeom.lab import sheets as registry
from photogeom.lab.app import create_app
from photogeom.lab.app import server as server_module
from photogeom.lab.app._frame_cache import FrameCache, etag_of
from photogeom.lab.app.server import FRAMES, draw_frame, frame_key, frame_response
from photogeom.lab.sheets import Parameter, Sheet


@pytest.fixture(scope="module")
def client() -> Any:
    with registry_with_demo():
        yield create_app().server.test_client()


def moved_values(sheet: Sheet) -> dict[str, str]:
    """One number of ``sheet`` moved off its default by a small step (still valid)."""
    for p in sheet.parameters:
        if isinstance(p.default, float) and p.increment:
            moved = p.default + p.increment
            if p.minimum is None or p.maximum is None or p.minimum <= moved <= p.maximum:
                return {p.name: repr(moved)}
    return {}


@pytest.mark.parametrize("sheet", registry.all_sheets(), ids=lambda s: s.name)
def test_a_cached_frame_is_the_frame_the_sheet_draws(sheet):
    moved = moved_values(sheet)
    assert moved, "no parameter to move"
    for query in ({}, moved):
        first = frame_response(sheet.name, query)
        hits = FRAMES.hits
        again = frame_response(sheet.name, query)
        assert FRAMES.hits == hits + 1, "the second request was not answered from the cache"
        assert first[0] == again[0] == 200
        assert again[2] == first[2]
        fresh = draw_frame(sheet, query)  # drawn anew from the request's own text
        assert again[2] == fresh
        assert dict(again[1])["ETag"] == etag_of(fresh)


def test_the_key_keeps_apart_what_equality_would_merge():
    assert frame_key({"a": 0.0}) != frame_key({"a": -0.0})
    assert frame_key({"a": 1.0}) != frame_key({"a": "1.0"}) != frame_key({"a": True})
    assert frame_key({"a": 1.0, "b": 2.0}) != frame_key({"a": 2.0, "b": 1.0})


def test_the_cache_is_bounded_by_bytes_oldest_out_first():
    cache = FrameCache(max_bytes=1000)
    sheet = object()
    for k in range(50):
        cache.get_or_draw(sheet, (k,), lambda k=k: bytes([k % 256]) * 100)
        assert cache.nbytes <= 1000
    assert len(cache) == 10 and cache.nbytes == 1000 and cache.misses == 50
    drawn = []
    cache.get_or_draw(sheet, (49,), lambda: drawn.append(1) or b"x")  # the newest: held
    cache.get_or_draw(sheet, (0,), lambda: drawn.append(1) or b"y")  # the oldest: gone
    assert drawn == [1]
    assert cache.get_or_draw(sheet, (99,), lambda: b"z" * 2000).body == b"z" * 2000
    assert cache.nbytes <= 1000  # a payload over the bound is served, not kept
    nothing = FrameCache(max_bytes=0)
    nothing.get_or_draw(sheet, (1,), lambda: b"a")
    assert len(nothing) == 0 and nothing.nbytes == 0


def test_a_kept_frame_holds_its_bytes_and_no_more():
    """orjson's bytes keep the capacity its writer grew to (2 MB for a 49 kB payload):
    kept as they are, 64 MB of frames held 225 MB (tests/lab/test_memory.py). The frame
    handed back is the drawn one (the request sends it and lets it go); what the cache
    keeps is measured once it is gone."""
    payload = orjson.dumps({"x": list(range(10_000))})
    cache = FrameCache(max_bytes=10 * len(payload))
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        frame = cache.get_or_draw("sheet", (1.0,), lambda: orjson.dumps({"x": list(range(10_000))}))
        assert frame.body == payload
        del frame
        held = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert held < 1.5 * len(payload), held
    assert cache.get_or_draw("sheet", (1.0,), lambda: b"drawn again").body == payload


def test_a_frame_the_cache_cannot_keep_is_not_copied():
    body = b"x" * 1000
    for cache in (FrameCache(max_bytes=0), FrameCache(max_bytes=999)):
        assert cache.get_or_draw("sheet", (1.0,), lambda: body).body is body
        assert len(cache) == 0
    kept = FrameCache(max_bytes=1000)
    assert kept.get_or_draw("sheet", (1.0,), lambda: body).body is body  # the drawn one
    assert kept.get_or_draw("sheet", (1.0,), lambda: b"?").body == body  # a copy, kept


def test_two_sheets_of_one_name_never_share_frames():
    one = Sheet("twin", "Twin", "", (Parameter("a", "a", 1.0),), lambda p: None)
    two = Sheet("twin", "Twin", "", (Parameter("a", "a", 1.0),), lambda p: None)
    cache = FrameCache()
    key = frame_key(one.defaults())
    assert cache.get_or_draw(one, key, lambda: b"one").body == b"one"
    assert cache.get_or_draw(two, key, lambda: b"two").body == b"two"
    assert cache.get_or_draw(one, key, lambda: b"again").body in (b"one", b"again")


def test_a_frame_asked_for_at_once_is_drawn_once():
    cache = FrameCache()
    sheet = object()
    gate, calls, bodies = threading.Event(), [], []

    def draw() -> bytes:
        calls.append(1)
        gate.wait(30)
        return b"frame"

    threads = [
        threading.Thread(target=lambda: bodies.append(cache.get_or_draw(sheet, "k", draw).body))
        for _ in range(8)
    ]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 30
    while cache.waiting < 7 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert cache.waiting == 7, "the other requests should wait for the one drawing"
    gate.set()
    for t in threads:
        t.join(30)
    assert calls == [1] and bodies == [b"frame"] * 8
    assert cache.misses == 1 and cache.hits == 7 and cache.waiting == 0


def test_a_failed_drawing_is_not_kept_and_the_waiters_draw_themselves():
    cache = FrameCache()
    sheet = object()
    gate, calls = threading.Event(), []

    def failing() -> bytes:
        calls.append("failing")
        gate.wait(30)
        raise InputError("cannot draw these values")

    errors: list[str] = []

    def ask() -> None:
        try:
            cache.get_or_draw(sheet, "k", failing)
        except InputError as exc:
            errors.append(str(exc))

    first = threading.Thread(target=ask)
    first.start()
    while not calls:
        time.sleep(0.01)
    second = threading.Thread(target=ask)
    second.start()
    while cache.waiting < 1:
        time.sleep(0.01)
    gate.set()
    first.join(30)
    second.join(30)
    assert calls == ["failing", "failing"] and errors == ["cannot draw these values"] * 2
    assert len(cache) == 0 and cache.misses == 0


def test_frames_carry_an_etag_and_answer_304(client):
    url = "/api/frame/labdemo?kappa=12"
    r = client.get(url)
    etag = r.headers["ETag"]
    assert r.status_code == 200 and etag == etag_of(r.data)
    assert r.headers["Cache-Control"] == "public, max-age=600"
    for header in (etag, f"W/{etag}", f'"nope", {etag}', "*"):
        again = client.get(url, headers={"If-None-Match": header})
        assert again.status_code == 304, header
        assert again.data == b"" and again.headers["ETag"] == etag
        assert again.headers["X-Frame-Options"] == "DENY"
    other = client.get("/api/frame/labdemo?kappa=13", headers={"If-None-Match": etag})
    assert other.status_code == 200 and other.headers["ETag"] != etag
    refused = client.get("/api/frame/labdemo?kappa=x", headers={"If-None-Match": "*"})
    assert refused.status_code == 400 and refused.headers["Cache-Control"] == "no-store"
    assert "expected a number" in orjson.loads(refused.data)["error"]


def test_the_cache_answers_under_the_guard(client, monkeypatch):
    """A cached frame is still refused to another Host and to another site."""
    url = "/api/frame/labdemo?kappa=21"
    assert client.get(url).status_code == 200
    drawn: list[Any] = []
    monkeypatch.setattr(server_module, "draw_frame", lambda *a: drawn.append(a) or b"{}")
    assert client.get(url, headers={"Host": "evil.example"}).status_code == 403
    assert client.get(url, headers={"Sec-Fetch-Site": "cross-site"}).status_code == 403
    assert client.get(url).status_code == 200 and drawn == []  # from the cache


def test_resize_evicts_down_and_refuses_a_negative_bound():
    cache = FrameCache(max_bytes=1000)
    sheet = object()
    for k in range(10):
        cache.get_or_draw(sheet, (k,), lambda: b"x" * 100)
    cache.resize(350)
    assert len(cache) == 3 and cache.nbytes == 300 and cache.max_bytes == 350
    cache.resize(0)
    assert len(cache) == 0 and cache.nbytes == 0
    with pytest.raises(ValueError, match="negative"):
        cache.resize(-1)


def test_the_frame_cache_option_of_photogeom_lab(capsys):
    from photogeom.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["lab", "--frame-cache", "0"]).frame_cache == 0
    assert parser.parse_args(["lab", "--frame-cache", "128"]).frame_cache == 128
    for bad in ("-1", "4097", "1e3", "big"):
        with pytest.raises(SystemExit):
            parser.parse_args(["lab", "--frame-cache", bad])
        assert "expected an integer from 0 to 4096" in capsys.readouterr().err
