"""Exports in worker processes (issue 15, defect 5): results, errors as values of the
right kind, a bounded queue answered "busy", a timeout that kills and replaces the
worker, and the export endpoint served from a worker process."""

from __future__ import annotations

import multiprocessing
import operator
import threading
import time
from collections.abc import Iterator

import orjson
import pytest

from photogeom.errors import PhotogeomError
from photogeom.lab.app import create_app
from photogeom.lab.app._export_pool import ExportBusy, ExportFailed, ExportPool
from photogeom.lab.sheets import get_sheet


@pytest.fixture(scope="module")
def pool() -> Iterator[ExportPool]:
    p = ExportPool(workers=1, queue=0, timeout=20.0, tasks_per_worker=3)
    try:
        yield p
    finally:
        p.close()


def test_results_and_errors_come_back(pool):
    assert pool.call(divmod, 7, 2) == (3, 1)
    with pytest.raises(PhotogeomError, match="unknown sheet 'nosuch'"):
        pool.call(get_sheet, "nosuch")
    with pytest.raises(ExportFailed, match="division by zero"):
        pool.call(operator.truediv, 1, 0)
    assert pool.call(divmod, 9, 4) == (2, 1)  # a worker replaced after 3 tasks


def test_a_full_queue_is_busy_at_once(pool):
    started = threading.Event()
    results: list[object] = []

    def slow() -> None:
        started.set()
        results.append(pool.call(time.sleep, 1.5))

    t = threading.Thread(target=slow)
    t.start()
    started.wait()
    time.sleep(0.2)
    t0 = time.monotonic()
    with pytest.raises(ExportBusy, match="busy with other exports; try again"):
        pool.call(divmod, 1, 1)
    assert time.monotonic() - t0 < 1.0  # refused without waiting
    t.join()
    assert results == [None]


def test_an_export_over_the_timeout_is_stopped_and_the_worker_replaced():
    short = ExportPool(workers=1, queue=0, timeout=1.0)
    try:
        assert short.call(divmod, 1, 1) == (1, 0)  # started
        with pytest.raises(ExportBusy, match="took longer than 1 s and was stopped"):
            short.call(time.sleep, 30)
        assert short.call(divmod, 5, 5) == (1, 0)  # a fresh worker
    finally:
        short.close()


def test_the_export_endpoint_draws_in_a_worker_process():
    client = create_app().server.test_client()
    r = client.get("/api/export/perspective.svg?view_kappa=30")
    assert r.status_code == 200 and r.mimetype == "image/svg+xml"
    assert b"<svg" in r.data
    names = [p.name for p in multiprocessing.active_children()]
    assert "photogeom-export" in names


def test_a_busy_export_is_503_json(monkeypatch):
    import photogeom.lab.app.server as server

    def busy(*_args: object) -> bytes:
        raise ExportBusy("the lab is busy with other exports; try again in a minute")

    monkeypatch.setattr(server, "export_file", busy)
    r = create_app().server.test_client().get("/api/export/perspective.svg")
    assert r.status_code == 503 and r.headers["Retry-After"] == "30"
    assert orjson.loads(r.data) == {
        "error": "the lab is busy with other exports; try again in a minute"
    }
