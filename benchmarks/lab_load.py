"""A class at once: N students holding a key on the cameras sheet, one lab server.

Each simulated student holds one keep-alive connection and asks for the next frame of the
cameras sheet as soon as the last one has arrived (one request in flight, as the page's
``lab.js`` does while Q is held), with the whole state in the URL; a connection the server
closes is opened again (a request lost on a connection closed while idle is sent again
once, as browsers do). Two ways of holding keys, each line with values no earlier line
asked for (the servers' frame caches start cold):

- **different values** (the goals are judged on these): student i holds Q on its own
  parameter (camera 1's or 2's omega, phi, kappa, the view's kappa) from its own random
  start, so that no two students ask for the same frame: a cache of frames cannot help;
- **in step**: every student follows the same swing of one parameter (a class copying the
  teacher's screen), so that most frames were drawn for another student moments before:
  the cache of frames answers them.

For N = 1, 5, 15 and 30 students, :data:`DURATION` seconds a line, the script prints the
frames per second in all, the frames of the least and the most served student (and their
ratio), the p50 and p95 latency, the errors (a status other than 200, a failed
connection), the CPU the server used (in cores: 2.00 is both cores of this machine), the
server's CPU milliseconds per frame (what a frame costs, whatever share of the machine
the server got), the load client's own CPU (cores) and the server's memory (all its
processes) before and after. The students share one thread of this process (raw
HTTP/1.1 on non-blocking sockets and one selector, no client library), so that the client
takes little of the cores it shares with the server; ``conn/f`` is the connections the
client opened per frame (the server closes a connection to move its student to a free
worker).

The servers, each ``photogeom lab`` in its own process on a free port of 127.0.0.1, in the
same run: the peer, the single-process threaded server (``--workers 1``), and gunicorn
with one worker process per core (``--workers`` default; ``--threads T`` adds a line for
each thread count given). Goals at 30 students with different values (issue 14): frames/s
in all >= 1.7 x the one-student figure, p95 <= 150 ms, no errors, min/max frames per
student >= 0.5.

Usage: python benchmarks/lab_load.py [SECONDS [STUDENTS ...]] [--threads T ...]
[--modes different in-step] [--repeat R] [--no-peer]
"""

from __future__ import annotations

import argparse
import contextlib
import http.client
import json
import os
import random
import resource
import selectors
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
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
MODES = ("different", "in-step")
REQUEST_TIMEOUT = 30.0


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def start_lab(port: int, workers: int | None, threads: int | None) -> subprocess.Popen[str]:
    """``photogeom lab`` on ``port`` once it has printed its address."""
    command = [sys.executable, "-m", "photogeom.cli", "lab", "--port", str(port)]
    if workers is not None:
        command += ["--workers", str(workers)]
    if threads is not None:
        command += ["--threads", str(threads)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "serving on" not in line:
        proc.kill()
        raise SystemExit(f"the lab did not start: {line!r}")
    return proc


def processes(pid: int) -> list[psutil.Process]:
    main = psutil.Process(pid)
    return [main, *main.children(recursive=True)]


def memory_mb(pid: int) -> tuple[float, float]:
    """(RSS, PSS) of the process and its children, MB: the resident memory, and the
    proportional share, which counts a page shared by forked workers once in all."""
    rss = pss = 0
    for proc in processes(pid):
        with contextlib.suppress(psutil.NoSuchProcess, psutil.AccessDenied):
            info = proc.memory_full_info()
            rss += info.rss
            pss += getattr(info, "pss", info.rss)
    return rss / 2**20, pss / 2**20


def cpu_seconds(pid: int) -> float:
    """User and system CPU seconds of the server's processes so far."""
    total = 0.0
    for proc in processes(pid):
        with contextlib.suppress(psutil.NoSuchProcess, psutil.AccessDenied):
            times = proc.cpu_times()
            total += times.user + times.system
    return total


def own_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


_DEFAULTS = {p.name: p.default for p in get_sheet(SHEET).parameters}


def frame_path(held: str, start: float, k: int) -> str:
    """The address of the ``k``-th frame of a swing of ``held`` from ``start``: one degree
    a frame up to 30 degrees and back, the way back 0.0005 degree off the way there and
    each swing 0.001 degree off the last, so that no frame repeats."""
    values = dict(_DEFAULTS)
    swing, step = divmod(k, SWING)
    offset = step if step <= SWING // 2 else SWING - step
    back = 0.0005 if step > SWING // 2 else 0.0  # the way back is not the way there
    values[held] = round(start + offset + 0.001 * swing + back, 6)
    query = {n: str(v).lower() if isinstance(v, bool) else v for n, v in values.items()}
    return f"/api/frame/{SHEET}?{urlencode(query)}"


def student_paths(mode: str, line: int, index: int) -> Callable[[int], str]:
    """The frames student ``index`` asks for in line ``line`` of the run (no two lines
    share a frame): its own parameter and random start (``different``), or the class's
    one swing (``in-step``)."""
    rng = random.Random(f"{mode}-{line}-{index if mode == 'different' else 0}")
    held = HELD[index % len(HELD)] if mode == "different" else HELD[-1]
    start = float(_DEFAULTS[held]) + rng.uniform(-20.0, 20.0)  # type: ignore[arg-type]
    return lambda k: frame_path(held, start, k)


@dataclass
class Student:
    """One student: the frames it asks for, one at a time, on one keep-alive connection
    (opened again when the server closes it), and what it got."""

    paths: Callable[[int], str]
    port: int
    latencies: list[float] = field(default_factory=list)
    errors: int = 0
    connections: int = 0
    sock: socket.socket | None = None
    frames: int = 0  # frames asked for so far
    sent_at: float = 0.0
    buffer: bytearray = field(default_factory=bytearray)
    head: tuple[int, bool, int] | None = None  # status, close, whole length
    fresh: bool = True  # the request went out on a connection opened for it
    retried: bool = False

    def request(self) -> bytes:
        path = self.paths(self.frames)
        return f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{self.port}\r\n\r\n".encode()


class Classroom:
    """Every student of a line in one thread: non-blocking sockets and one selector, raw
    HTTP/1.1 (Content-Length framing), no client library and no asyncio (the client
    shares the cores with the server: what it spends, the server does not get). A
    request lost on a kept-alive connection that the server closed while it was idle is
    sent again once, as browsers do; anything else that fails counts as an error."""

    def __init__(self, students: list[Student]) -> None:
        self.students = students
        self.selector = selectors.DefaultSelector()
        self.scratch = bytearray(1 << 16)

    def run(self, seconds: float) -> float:
        t0 = time.perf_counter()
        self.end_at = t0 + seconds
        for student in self.students:
            self.ask(student)
        while self.selector.get_map():
            for key, _ in self.selector.select(0.1):
                self.readable(key.data)
            self.expire()
        self.selector.close()
        return time.perf_counter() - t0

    def ask(self, student: Student) -> None:
        """Send the student's next request (opening a connection when it has none)."""
        if time.perf_counter() >= self.end_at:
            self.close(student)
            return
        if student.sock is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            try:
                sock.connect(("127.0.0.1", student.port))  # loopback: at once
            except OSError:
                sock.close()
                self.failed(student)
                return
            sock.setblocking(False)
            student.sock, student.fresh = sock, True
            student.connections += 1
            self.selector.register(sock, selectors.EVENT_READ, student)
        else:
            student.fresh = False
        student.buffer.clear()
        student.head = None
        student.sent_at = time.perf_counter()
        try:
            student.sock.sendall(student.request())  # about 700 bytes: the socket takes them
        except OSError:
            self.lost(student)

    def readable(self, student: Student) -> None:
        assert student.sock is not None
        try:
            size = student.sock.recv_into(self.scratch)
        except BlockingIOError:
            return
        except OSError:
            size = 0
        if size == 0:
            self.lost(student)
            return
        student.buffer += memoryview(self.scratch)[:size]
        if student.head is None:
            end = student.buffer.find(b"\r\n\r\n")
            if end < 0:
                return
            lines = bytes(student.buffer[:end]).decode("latin-1").split("\r\n")
            headers = dict(line.lower().partition(":")[::2] for line in lines[1:])
            length = int(headers.get("content-length", "0"))
            close = headers.get("connection", "").strip() == "close"
            student.head = (int(lines[0].split(" ", 2)[1]), close, end + 4 + length)
        status, close, total = student.head
        if len(student.buffer) < total:
            return
        if status == 200:
            student.latencies.append((time.perf_counter() - student.sent_at) * 1e3)
        else:
            student.errors += 1
        student.frames += 1
        student.retried = False
        if close:
            self.close(student)
        self.ask(student)

    def lost(self, student: Student) -> None:
        """The connection closed before the whole answer."""
        again = not student.fresh and not student.buffer and not student.retried
        self.close(student)
        if again:
            student.retried = True
            self.ask(student)  # closed while idle, before any answer: send it again
        else:
            self.failed(student)

    def failed(self, student: Student) -> None:
        student.errors += 1
        student.frames += 1
        student.retried = False
        self.close(student)
        self.ask(student)

    def expire(self) -> None:
        now = time.perf_counter()
        for student in self.students:
            if student.sock is not None and now - student.sent_at > REQUEST_TIMEOUT:
                self.failed(student)

    def close(self, student: Student) -> None:
        if student.sock is not None:
            self.selector.unregister(student.sock)
            student.sock.close()
            student.sock = None


def run_students(students: list[Student], seconds: float) -> float:
    """Run ``students`` for ``seconds``: the seconds it took."""
    return Classroom(students).run(seconds)


def run_class(pid: int, port: int, n: int, seconds: float, mode: str, line: int) -> dict:
    """N students for ``seconds``: the figures of one line."""
    students = [Student(student_paths(mode, line, i), port) for i in range(n)]
    server0, client0 = cpu_seconds(pid), own_cpu_seconds()
    elapsed = run_students(students, seconds)
    server_cpu, client_cpu = cpu_seconds(pid) - server0, own_cpu_seconds() - client0
    counts = [len(s.latencies) for s in students]
    every = [x for s in students for x in s.latencies]
    cuts = statistics.quantiles(every, n=100, method="inclusive") if len(every) > 1 else [0.0] * 99
    return {
        "students": n,
        "mode": mode,
        "rate": sum(counts) / elapsed,
        "min": min(counts) / elapsed,
        "max": max(counts) / elapsed,
        "fair": min(counts) / max(counts) if max(counts) else 0.0,
        "p50": cuts[49],
        "p95": cuts[94],
        "errors": sum(s.errors for s in students),
        "server_cores": server_cpu / elapsed,
        "client_cores": client_cpu / elapsed,
        "connections": sum(s.connections for s in students) / max(sum(counts), 1),
    }


def warm_up(port: int) -> None:
    """A frame of every sheet (the globes wait for their coastlines, which the threaded
    server contours in the background), then a second of one student on values no line
    asks for: the measured lines start from a warm server, whichever it is."""
    client = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    client.request("GET", "/api/sheets")
    names = [sheet["name"] for sheet in json.loads(client.getresponse().read())]
    for name in names:
        client.request("GET", f"/api/frame/{name}")
        client.getresponse().read()
    client.close()
    run_students([Student(student_paths("warm", 0, 0), port)], 1.0)


@dataclass(frozen=True)
class Server:
    label: str
    workers: int | None
    threads: int | None


def measure(server: Server, counts: tuple[int, ...], seconds: float, modes: tuple) -> list:
    port = free_port()
    proc = start_lab(port, server.workers, server.threads)
    rows = []
    try:
        warm_up(port)
        for mode in modes:
            for n in counts:
                before = memory_mb(proc.pid)
                row = run_class(proc.pid, port, n, seconds, mode, line=len(rows))
                row.update(name=server.label, before=before, after=memory_mb(proc.pid))
                rows.append(row)
                print(line(row), flush=True)
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    return rows


HEAD = (
    f"{'server':<34} {'values':<9} {'N':>3} {'frames/s':>9} {'each min/max':>13} "
    f"{'min/max':>7} {'p50':>8} {'p95':>8} {'errors':>6} {'server':>6} {'ms/frame':>8} "
    f"{'client':>6} {'conn/f':>6}  "
    "RSS (PSS) before -> after, MB"
)


def line(r: dict) -> str:
    return (
        f"{r['name']:<34} {r['mode']:<9} {r['students']:>3} {r['rate']:>9.1f} "
        f"{r['min']:>6.1f}/{r['max']:<6.1f} {r['fair']:>7.2f} {r['p50']:>6.1f}ms "
        f"{r['p95']:>6.1f}ms {r['errors']:>6} {r['server_cores']:>6.2f} "
        f"{1e3 * r['server_cores'] / max(r['rate'], 1e-9):>8.2f} "
        f"{r['client_cores']:>6.2f} {r['connections']:>6.2f}  "
        f"{r['before'][0]:.0f} ({r['before'][1]:.0f}) -> {r['after'][0]:.0f} ({r['after'][1]:.0f})"
    )


def verdicts(rows: list[dict], peer_one: float | None) -> None:
    """The goals at the largest N, for each way of holding keys (the goals are judged on
    the different values; in step the frame cache helps)."""
    for mode in dict.fromkeys(r["mode"] for r in rows):
        lines = [r for r in rows if r["mode"] == mode]
        one = next((r["rate"] for r in lines if r["students"] == 1), None)
        top = max(lines, key=lambda r: r["students"])
        if top["students"] == 1 or one is None:
            continue
        checks = [
            (f"frames/s at {top['students']} / at 1 (goal >= {GOAL_SCALE})", top["rate"] / one),
            (f"p95 ms (goal <= {GOAL_P95_MS:g})", top["p95"]),
            (f"min/max frames per student (goal >= {GOAL_FAIRNESS})", top["fair"]),
            ("errors (goal 0)", top["errors"]),
        ]
        passed = [
            top["rate"] / one >= GOAL_SCALE,
            top["p95"] <= GOAL_P95_MS,
            top["fair"] >= GOAL_FAIRNESS,
            top["errors"] == 0,
        ]
        if peer_one and not top["name"].startswith("threaded"):
            label = "frames/s at the peer's 1 student (different values)"
            checks.append((label, top["rate"] / peer_one))
            passed.append(top["rate"] / peer_one >= GOAL_SCALE)
        judged = "judged" if mode == "different" else "not judged: the cache helps"
        for (label, value), ok in zip(checks, passed, strict=True):
            print(
                f"  {top['name']}, {mode} values ({judged}), {top['students']}: "
                f"{label}: {value:.2f}  {'PASS' if ok else 'MISS'}"
            )


def arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seconds", nargs="?", type=float, default=DURATION)
    parser.add_argument("students", nargs="*", type=int, default=list(STUDENTS))
    parser.add_argument("--threads", nargs="*", type=int, default=[], help="gunicorn threads")
    parser.add_argument("--workers", type=int, default=None, help="gunicorn workers")
    parser.add_argument("--modes", nargs="*", default=list(MODES), choices=MODES)
    parser.add_argument("--repeat", type=int, default=1, help="runs of every server")
    parser.add_argument("--no-peer", action="store_true", help="leave out --workers 1")
    return parser.parse_args()


def main() -> int:
    args = arguments()
    cores = os.cpu_count() or 1
    workers = args.workers or cores
    servers = [] if args.no_peer else [Server("threaded, 1 process (--workers 1)", 1, None)]
    servers.append(Server(f"gunicorn, --workers {workers}", args.workers, None))
    servers += [Server(f"gunicorn, {workers} x {t} threads", args.workers, t) for t in args.threads]
    print(f"cores: {cores}; load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(
        f"{args.seconds:g} s per line; sheet {SHEET!r}, one frame in flight per student; "
        "server and client CPU in cores"
    )
    print(HEAD)
    results: dict[str, list] = {}
    for run in range(args.repeat):
        for server in servers:
            rows = measure(server, tuple(args.students), args.seconds, tuple(args.modes))
            results[f"{server.label}#{run}"] = rows
    peer_rows = [r for key, rows in results.items() if key.startswith("threaded") for r in rows]
    peer_one = next(
        (r["rate"] for r in peer_rows if r["students"] == 1 and r["mode"] == "different"), None
    )
    for rows in results.values():
        verdicts(rows, peer_one)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
