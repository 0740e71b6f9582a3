"""A class at once: N students holding a key on the cameras sheet, one lab server.

Each simulated student is a thread with one keep-alive connection that asks for the
next frame of the cameras sheet as soon as the last one has arrived (one request in
flight, as the page's ``lab.js`` does while Q is held), with the whole state in the URL.
Student i holds Q on its own parameter (camera 1's or 2's omega, phi, kappa, the view's
kappa) from its own start value, so that no two students ask for the same frames. For
N = 1, 5, 15 and 30 students, for :data:`DURATION` seconds each, the script prints the
frames per second in all, the frames of the least and the most served student (and their
ratio), the p50 and p95 latency, the errors (a status other than 200 or a failed
connection) and the server's resident memory (all its processes) before and after.

Two servers, each ``photogeom lab`` in its own process on a free port of 127.0.0.1, in
the same run: the peer, today's single-process threaded server (``--workers 1``), and
gunicorn with one worker process per core (``--workers`` default). Goals at 30 students
(issue 14): frames/s in all >= 1.7 x the one-student figure, p95 <= 150 ms, no errors,
min/max frames per student >= 0.5.

Usage: python benchmarks/lab_load.py [DURATION_SECONDS [STUDENTS ...]]
"""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from urllib.parse import urlencode

import psutil

from photogeom.lab.sheets import get_sheet

DURATION = 10.0
STUDENTS = (1, 5, 15, 30)
SHEET = "cameras"
HELD = ("cam1_omega", "cam1_phi", "cam1_kappa", "cam2_omega", "cam2_phi", "view_kappa")
SWING = 60  # frames of one swing of a held parameter (30 degrees and back)
GOAL_SCALE, GOAL_P95_MS, GOAL_FAIRNESS = 1.7, 150.0, 0.5
SERVERS = (("threaded, 1 process (--workers 1)", 1), ("gunicorn, --workers {cores}", None))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def start_lab(port: int, workers: int | None) -> subprocess.Popen[str]:
    """``photogeom lab`` on ``port`` once it has printed its address."""
    command = [sys.executable, "-m", "photogeom.cli", "lab", "--port", str(port)]
    if workers is not None:
        command += ["--workers", str(workers)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "serving on" not in line:
        proc.kill()
        raise SystemExit(f"the lab did not start: {line!r}")
    return proc


def memory_mb(pid: int) -> tuple[float, float]:
    """(RSS, PSS) of the process and its children, MB: the resident memory, and the
    proportional share, which counts a page shared by forked workers once in all."""
    main = psutil.Process(pid)
    rss = pss = 0
    for proc in [main, *main.children(recursive=True)]:
        with contextlib.suppress(psutil.NoSuchProcess, psutil.AccessDenied):
            info = proc.memory_full_info()
            rss += info.rss
            pss += getattr(info, "pss", info.rss)
    return rss / 2**20, pss / 2**20


_DEFAULTS = {p.name: p.default for p in get_sheet(SHEET).parameters}


def student_path(index: int, k: int) -> str:
    """The address of the ``k``-th frame that student ``index`` asks for: its parameter
    swings by one degree a frame up to 30 degrees from its start and back, each swing
    0.001 degree off the last, so that no frame repeats (a cache of frames would not
    help)."""
    values = dict(_DEFAULTS)
    held = HELD[index % len(HELD)]
    start = float(values[held]) + 0.37 * index  # type: ignore[arg-type]
    swing, step = divmod(k, SWING)
    offset = step if step <= SWING // 2 else SWING - step
    values[held] = round(start + offset + 0.001 * swing, 6)
    query = {n: str(v).lower() if isinstance(v, bool) else v for n, v in values.items()}
    return f"/api/frame/{SHEET}?{urlencode(query)}"


@dataclass
class Student:
    index: int
    port: int
    latencies: list[float] = field(default_factory=list)
    errors: int = 0

    def run(self, start: threading.Barrier, end_at: list[float]) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        start.wait()
        k = 0
        while time.perf_counter() < end_at[0]:
            t0 = time.perf_counter()
            try:
                conn.request("GET", student_path(self.index, k))
                response = conn.getresponse()
                response.read()
                ok = response.status == 200
            except (OSError, http.client.HTTPException):
                ok = False
                conn.close()
            if ok:
                self.latencies.append((time.perf_counter() - t0) * 1e3)
            else:
                self.errors += 1
            k += 1
        conn.close()


def run_class(port: int, n: int, seconds: float) -> dict[str, float]:
    """N students for ``seconds``: the figures of one line."""
    students = [Student(i, port) for i in range(n)]
    barrier = threading.Barrier(n + 1)
    end_at = [float("inf")]
    threads = [threading.Thread(target=s.run, args=(barrier, end_at)) for s in students]
    for t in threads:
        t.start()
    end_at[0] = time.perf_counter() + seconds
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    elapsed = time.perf_counter() - t0
    counts = [len(s.latencies) for s in students]
    every = [x for s in students for x in s.latencies]
    cuts = statistics.quantiles(every, n=100, method="inclusive") if len(every) > 1 else [0.0] * 99
    return {
        "students": n,
        "rate": sum(counts) / elapsed,
        "min": min(counts) / elapsed,
        "max": max(counts) / elapsed,
        "fair": min(counts) / max(counts) if max(counts) else 0.0,
        "p50": cuts[49],
        "p95": cuts[94],
        "errors": sum(s.errors for s in students),
    }


def warm_up(port: int) -> None:
    """A frame of every sheet (the globes wait for their coastlines, which the threaded
    server contours in the background), then a second of one student: the measured
    lines start from a warm server, whichever it is."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    conn.request("GET", "/api/sheets")
    names = [sheet["name"] for sheet in json.loads(conn.getresponse().read())]
    for name in names:
        conn.request("GET", f"/api/frame/{name}")
        conn.getresponse().read()
    conn.close()
    Student(0, port).run(threading.Barrier(1), [time.perf_counter() + 1.0])


def measure(name: str, workers: int | None, counts: tuple[int, ...], seconds: float) -> list:
    port = free_port()
    proc = start_lab(port, workers)
    rows = []
    try:
        warm_up(port)
        for n in counts:
            before = memory_mb(proc.pid)
            row = run_class(port, n, seconds)
            row.update(name=name, before=before, after=memory_mb(proc.pid))
            rows.append(row)
            print(line(row), flush=True)
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    return rows


HEAD = (
    f"{'server':<34} {'N':>3} {'frames/s':>9} {'each min/max':>13} {'min/max':>7} "
    f"{'p50':>8} {'p95':>8} {'errors':>6}  RSS (PSS) before -> after, MB"
)


def line(r: dict) -> str:
    return (
        f"{r['name']:<34} {r['students']:>3} {r['rate']:>9.1f} "
        f"{r['min']:>6.1f}/{r['max']:<6.1f} {r['fair']:>7.2f} {r['p50']:>6.1f}ms "
        f"{r['p95']:>6.1f}ms {r['errors']:>6}  {r['before'][0]:.0f} ({r['before'][1]:.0f}) -> "
        f"{r['after'][0]:.0f} ({r['after'][1]:.0f})"
    )


def verdicts(rows: list[dict], peer_one: float) -> None:
    one = next(r for r in rows if r["students"] == 1)["rate"]
    top = max(rows, key=lambda r: r["students"])
    if top["students"] == 1:
        return
    checks = [
        (
            f"frames/s at {top['students']} / at 1 (goal >= {GOAL_SCALE})",
            top["rate"] / one,
            top["rate"] / one >= GOAL_SCALE,
        ),
        (
            "frames/s at the peer's 1 student",
            top["rate"] / peer_one,
            top["rate"] / peer_one >= GOAL_SCALE,
        ),
        (f"p95 ms (goal <= {GOAL_P95_MS:g})", top["p95"], top["p95"] <= GOAL_P95_MS),
        (
            f"min/max frames per student (goal >= {GOAL_FAIRNESS})",
            top["fair"],
            top["fair"] >= GOAL_FAIRNESS,
        ),
        ("errors (goal 0)", top["errors"], top["errors"] == 0),
    ]
    for label, value, ok in checks:
        print(
            f"  {top['name']}, {top['students']} students: {label}: {value:.2f}  "
            f"{'PASS' if ok else 'MISS'}"
        )


def main() -> int:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else DURATION
    counts = tuple(int(a) for a in sys.argv[2:]) or STUDENTS
    cores = os.cpu_count() or 1
    print(f"cores: {cores}; load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{seconds:g} s per line; sheet {SHEET!r}, one frame in flight per student")
    print(HEAD)
    results = {}
    for name, workers in SERVERS:
        label = name.format(cores=cores)
        results[label] = measure(label, workers, counts, seconds)
    peer = results[SERVERS[0][0]]
    peer_one = next((r["rate"] for r in peer if r["students"] == 1), float("nan"))
    for rows in results.values():
        if any(r["students"] == 1 for r in rows):
            verdicts(rows, peer_one)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
