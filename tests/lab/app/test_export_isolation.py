"""One user loops the slowest export while another asks for frames (issue 15, "No one
stalls anyone"), through the real server, bounded to about 8 seconds.

Timing is printed, never asserted (shared machines are noisy): the comparison of the
p95 with and without the export loop is ``benchmarks/lab_export_isolation.py``. Asserted:
the exports complete and every frame is 200.
"""

from __future__ import annotations

import http.client
import statistics
import threading
import time

SECONDS = 4.0
EXPORT = "/api/export/stereo_pair.svg?step=2"


def frames(port: int, seconds: float) -> list[tuple[int, float]]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    out = []
    end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        conn.request("GET", f"/api/frame/perspective?view_kappa={k % 360}")
        response = conn.getresponse()
        response.read()
        out.append((response.status, (time.perf_counter() - t0) * 1e3))
        k += 1
    conn.close()
    return out


def p95(times: list[float]) -> float:
    return statistics.quantiles(times, n=20, method="inclusive")[18]


def test_frames_keep_coming_while_an_export_loops(lab_server):
    port = lab_server.server.port
    alone = frames(port, SECONDS)
    stop = threading.Event()
    exports: list[tuple[int, int]] = []

    def loop() -> None:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
        while not stop.is_set() or not exports:
            conn.request("GET", EXPORT)
            response = conn.getresponse()
            exports.append((response.status, len(response.read())))
        conn.close()

    looper = threading.Thread(target=loop)
    looper.start()
    loaded = frames(port, SECONDS)
    stop.set()
    looper.join(timeout=180)
    assert not looper.is_alive()
    assert exports and all(status == 200 and size > 1_000_000 for status, size in exports)
    assert all(status == 200 for status, _ in alone + loaded)
    a, b = p95([t for _, t in alone]), p95([t for _, t in loaded])
    print(
        f"\nframe p95 alone {a:.1f} ms ({len(alone)} frames), with the export loop {b:.1f} ms"
        f" ({len(loaded)} frames): ratio {b / a:.2f}; {len(exports)} exports"
    )
