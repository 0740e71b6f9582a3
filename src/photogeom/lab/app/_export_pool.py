"""Figure exports in worker processes, so that one user's export stalls no one else.

matplotlib holds the GIL while it lays out and writes a figure (the stereo pair as SVG
at step 2 takes about 4 s), and it is not thread-safe; in the server's process every
other user's frame would wait for it. :class:`ExportPool` runs the work in at most
``workers`` processes (started with ``spawn`` at the first export, so that nothing of
the threaded server is forked; their start is not counted in the timeout), lets at most
``queue`` more requests wait for one, and refuses the rest at once with
:class:`ExportBusy` (503, "try again"). An export that takes longer than ``timeout``
seconds is stopped (its process is killed and replaced); a worker is replaced after
``tasks_per_worker`` exports, which bounds what matplotlib's caches can hold.

The sheet itself travels to the worker and draws there (with its values already
checked); a sheet that cannot travel (a function defined inside another) is drawn here
and its drawing sent.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import os
import pickle
import signal
import threading
from collections.abc import Callable, Mapping
from typing import Any

from photogeom.errors import PhotogeomError
from photogeom.lab.app.export import export_bytes
from photogeom.lab.drawing import Drawing
from photogeom.lab.sheets import Sheet

__all__ = ["EXPORTS", "ExportBusy", "ExportFailed", "ExportPool", "export_file"]

_MESSAGE = 200  # characters of a worker's error message passed on
#: Seconds a new worker may take to start (not counted in an export's timeout).
STARTUP_TIMEOUT = 120.0


class ExportBusy(Exception):
    """The export cannot run now (the queue is full, a timeout, a worker that stopped):
    answered 503 with the sentence."""


class ExportFailed(Exception):
    """An unexpected error in the export (a bug: answered 500 with one line)."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= _MESSAGE else text[: _MESSAGE - 3] + "..."


def _serve(conn: Any) -> None:
    """A worker's loop: (function, args) in, ("ok" | "input" | "error", result) out."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's to handle
    conn.send(("ready", None))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        function, args = job
        try:
            reply: tuple[str, Any] = ("ok", function(*args))
        except PhotogeomError as exc:
            reply = ("input", _one_line(exc))
        except Exception as exc:
            reply = ("error", _one_line(exc))
        conn.send(reply)


class _Worker:
    def __init__(self, context: Any) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(
            target=_serve, args=(child,), daemon=True, name="photogeom-export"
        )
        self.process.start()
        child.close()
        self.tasks = 0
        self.ready = False

    def call(self, job: tuple[Callable[..., Any], tuple[Any, ...]], timeout: float) -> Any:
        if not self.ready:  # the start (a new interpreter's imports) is not the job's time
            if not self.conn.poll(STARTUP_TIMEOUT):
                raise TimeoutError
            self.conn.recv()
            self.ready = True
        self.conn.send(job)
        if not self.conn.poll(timeout):
            raise TimeoutError
        return self.conn.recv()

    def stop(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.conn.close()
        self.process.join(timeout=2)
        if self.process.is_alive():
            self.kill()

    def kill(self) -> None:
        self.process.kill()
        self.process.join(timeout=5)
        self.conn.close()


class ExportPool:
    """At most ``workers`` exports run at once, each in its own process.

    Parameters
    ----------
    workers : int
        Worker processes (started when needed).
    queue : int
        Requests that may wait for a worker; more are refused with :class:`ExportBusy`.
    timeout : float
        Seconds an export may take (and a request may wait in the queue).
    tasks_per_worker : int
        Exports after which a worker is replaced.

    Examples
    --------
    >>> from photogeom.lab.app._export_pool import ExportPool
    >>> pool = ExportPool(workers=1, queue=0, timeout=60)
    >>> pool.call(divmod, 7, 2)  # any picklable function, in the worker
    (3, 1)
    >>> pool.close()
    """

    def __init__(
        self, workers: int = 2, queue: int = 4, timeout: float = 60.0, tasks_per_worker: int = 32
    ) -> None:
        self.workers, self.queue, self.timeout = workers, queue, timeout
        self.tasks_per_worker = tasks_per_worker
        self._context = multiprocessing.get_context("spawn")
        self._admitted = threading.BoundedSemaphore(workers + queue)
        self._running = threading.BoundedSemaphore(workers)
        self._idle: list[_Worker] = []
        self._lock = threading.Lock()
        self._closed = False

    def call(self, function: Callable[..., Any], *args: Any) -> Any:
        """``function(*args)`` in a worker: its result, or its PhotogeomError re-raised
        (one line), :class:`ExportFailed` for another error, :class:`ExportBusy`."""
        if not self._admitted.acquire(blocking=False):
            raise ExportBusy("the lab is busy with other exports; try again in a minute")
        try:
            if not self._running.acquire(timeout=self.timeout):
                raise ExportBusy("the lab is busy with other exports; try again in a minute")
            try:
                return self._run((function, args))
            finally:
                self._running.release()
        finally:
            self._admitted.release()

    def _run(self, job: tuple[Callable[..., Any], tuple[Any, ...]]) -> Any:
        worker = self._take()
        try:
            kind, result = worker.call(job, self.timeout)
        except TimeoutError:
            worker.kill()
            raise ExportBusy(
                f"the export took longer than {self.timeout:g} s and was stopped"
            ) from None
        except (EOFError, OSError):
            worker.kill()
            raise ExportBusy("the export stopped unexpectedly; try again") from None
        self._give(worker)
        if kind == "input":
            raise PhotogeomError(result)
        if kind == "error":
            raise ExportFailed(result)
        return result

    def _take(self) -> _Worker:
        with self._lock:
            if self._idle:
                return self._idle.pop()
        return _Worker(self._context)

    def _give(self, worker: _Worker) -> None:
        worker.tasks += 1
        with self._lock:
            if not self._closed and worker.tasks < self.tasks_per_worker:
                self._idle.append(worker)
                return
        worker.stop()

    def close(self) -> None:
        """Stop the idle workers (running exports finish; their workers then stop)."""
        with self._lock:
            self._closed = True
            idle, self._idle = self._idle, []
        for worker in idle:
            worker.stop()


def _draw_and_export(sheet: Sheet, values: Mapping[str, Any], fmt: str) -> bytes:
    return export_bytes(sheet.draw(dict(values)), fmt)[0]


def _export_drawing(drawing: Drawing, fmt: str) -> bytes:
    return export_bytes(drawing, fmt)[0]


def export_file(
    sheet: Sheet, values: Mapping[str, Any], fmt: str, pool: ExportPool | None = None
) -> bytes:
    """The sheet drawn with ``values`` as a file in ``fmt``, made in ``pool``'s worker.

    Parameters
    ----------
    sheet : Sheet
    values : mapping of str to value
        Checked values (:func:`photogeom.lab.app.state.values_from_query`).
    fmt : {"svg", "pdf", "png"}
    pool : ExportPool, optional
        :data:`EXPORTS` by default.

    Returns
    -------
    bytes
        The file.

    Examples
    --------
    >>> from photogeom.lab.app._export_pool import ExportPool, export_file
    >>> from photogeom.lab.sheets import get_sheet
    >>> pool = ExportPool(workers=1, queue=0)
    >>> export_file(get_sheet("perspective"), {"scene": "box"}, "svg", pool)[:5]
    b'<?xml'
    >>> pool.close()
    """
    pool = EXPORTS if pool is None else pool
    try:
        pickle.dumps(sheet)
    except (pickle.PicklingError, AttributeError, TypeError):
        return pool.call(_export_drawing, sheet.draw(dict(values)), fmt)
    return pool.call(_draw_and_export, sheet, dict(values), fmt)


#: The lab's pool: two workers at most (one on a single core), four requests waiting.
EXPORTS = ExportPool(workers=min(2, os.cpu_count() or 1))
atexit.register(lambda: EXPORTS.close())


def share_exports(server_processes: int) -> ExportPool:
    """Size :data:`EXPORTS` for a lab served by ``server_processes`` processes, each with
    its own pool (``photogeom lab --workers N`` calls it before the workers start): the
    two export processes and four waiting requests of one server are shared out, at least
    one process and one waiting request each, so at most ``max(2, N)`` export processes
    (about 180 MB each after the largest export) run for the whole lab.

    Examples
    --------
    >>> from photogeom.lab.app import _export_pool
    >>> pool = _export_pool.share_exports(4)
    >>> pool.workers, pool.queue, pool is _export_pool.EXPORTS
    (1, 1, True)
    >>> _ = _export_pool.share_exports(1)  # back to one server process
    """
    global EXPORTS
    n = max(1, int(server_processes))
    total = min(2, os.cpu_count() or 1)
    old = EXPORTS
    EXPORTS = ExportPool(workers=max(1, total // n), queue=max(1, 4 // n))
    old.close()
    return EXPORTS
