"""One user's exports must not stall another user's frames ("No one stalls anyone").

The lab runs as ``photogeom lab`` in its own process (a free port of 127.0.0.1), so that
the clients of this script do not share the server's interpreter. Three phases:

1. **Alone**: one client asks for frames of the perspective sheet (``view_kappa`` moving
   by 1 degree a frame, one request in flight on one keep-alive connection, as the page's
   ``lab.js`` does) for :data:`DURATION` seconds.
2. **With an export loop**: the same frames while a second client loops the slowest
   export, the stereo pair as SVG at step 2 (``/api/export/stereo_pair.svg?step=2``).
3. **Four exports at once**: four clients ask for that export together; the time until
   the last one has its file (exports beyond the pool's queue are refused with 503 and
   counted).

Prints the frame latencies (p50, p95, p99, max) of phases 1 and 2 and the ratio of their
p95 (goal: <= 2), the exports finished in phase 2 and the figures of phase 3.
Usage: python benchmarks/lab_export_isolation.py [DURATION_SECONDS]
"""

from __future__ import annotations

import http.client
import socket
import statistics
import subprocess
import sys
import threading
import time

DURATION = 8.0
GOAL_RATIO = 2.0
FRAME_PATH = "/api/frame/perspective?view_kappa={k}"
EXPORT_PATH = "/api/export/stereo_pair.svg?step=2"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def start_lab(port: int) -> subprocess.Popen[str]:
    """``photogeom lab`` on ``port``, once it has printed its address."""
    command = [sys.executable, "-m", "photogeom.cli", "lab", "--port", str(port), "--workers", "1"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "serving on" not in line:
        proc.kill()
        raise SystemExit(f"the lab did not start: {line!r}")
    return proc


def get(conn: http.client.HTTPConnection, path: str) -> tuple[int, int]:
    """(status, body length) of one GET on ``conn`` (reconnects when the server closed)."""
    conn.request("GET", path)
    response = conn.getresponse()
    body = response.read()
    return response.status, len(body)


def frames_for(port: int, seconds: float) -> list[float]:
    """Frame latencies in ms, one request in flight, for ``seconds``."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    times = []
    end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        status, _ = get(conn, FRAME_PATH.format(k=k % 360))
        times.append((time.perf_counter() - t0) * 1e3)
        if status != 200:
            raise SystemExit(f"a frame answered {status}")
        k += 1
    conn.close()
    return times


def export_loop(port: int, stop: threading.Event, done: list[float]) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    while not stop.is_set():
        t0 = time.perf_counter()
        status, size = get(conn, EXPORT_PATH)
        if status == 200 and size > 0:
            done.append(time.perf_counter() - t0)
    conn.close()


def four_at_once(port: int) -> tuple[float, list[int]]:
    statuses: list[int] = []
    lock = threading.Lock()

    def one() -> None:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=180)
        status, _ = get(conn, EXPORT_PATH)
        conn.close()
        with lock:
            statuses.append(status)

    t0 = time.perf_counter()
    threads = [threading.Thread(target=one) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0, sorted(statuses)


def percentiles(times: list[float]) -> dict[str, float]:
    cuts = statistics.quantiles(times, n=100, method="inclusive")
    return {"p50": cuts[49], "p95": cuts[94], "p99": cuts[98], "max": max(times)}


def line(name: str, times: list[float]) -> str:
    p = percentiles(times)
    cells = "  ".join(f"{k} {v:7.1f} ms" for k, v in p.items())
    return f"{name:<22} {len(times):5d} frames  {cells}"


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else DURATION
    port = free_port()
    proc = start_lab(port)
    try:
        warm = http.client.HTTPConnection("127.0.0.1", port, timeout=180)
        get(warm, FRAME_PATH.format(k=0))
        t0 = time.perf_counter()
        get(warm, EXPORT_PATH)  # the first export starts the renderer
        print(f"first export (renderer start included): {time.perf_counter() - t0:.1f} s")
        warm.close()
        alone = frames_for(port, seconds)
        stop = threading.Event()
        exports: list[float] = []
        looper = threading.Thread(target=export_loop, args=(port, stop, exports))
        looper.start()
        time.sleep(0.5)  # the loop's first export is under way
        loaded = frames_for(port, seconds)
        stop.set()
        looper.join()
        total, statuses = four_at_once(port)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    print(line("frames alone", alone))
    print(line("frames, export looping", loaded))
    ratio = percentiles(loaded)["p95"] / percentiles(alone)["p95"]
    verdict = "PASS" if ratio <= GOAL_RATIO else "MISS"
    print(f"p95 with export / p95 alone: {ratio:.2f}  (goal <= {GOAL_RATIO:g})  {verdict}")
    mean = statistics.mean(exports) if exports else float("nan")
    print(f"exports finished while frames ran: {len(exports)} (mean {mean:.1f} s)")
    print(f"four exports at once: the last after {total:.1f} s; statuses {statuses}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
