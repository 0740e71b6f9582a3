"""Serving the lab with gunicorn: several worker processes, as Dash apps are deployed.

One Python process answers frames on one core at most (the interpreter's lock), so a
class of students holding keys at once needs several processes. :func:`serve_workers`
runs gunicorn's master with ``workers`` processes of :class:`LabThreadWorker
<photogeom.lab.app._workers_http.LabThreadWorker>` (threads, HTTP/1.1 keep-alive, the lab's
answers to malformed requests):

- the app is built and warmed in the master (every sheet draws its default frame once,
  the coastlines are contoured), then the workers are forked with it (``preload_app``);
- frames are stateless (the URL holds the state) and rasters carry their recipe, so any
  worker answers any request; uploaded photos go to a directory all workers share
  (a temporary directory of this server, removed when it stops, or ``store_dir``);
- every check of :class:`~photogeom.lab.app._security.LabGuard` is WSGI middleware and
  holds as before; gunicorn's limits are set to the lab's: request line 8,190 bytes,
  100 header lines of at most 8,190 bytes, ``keepalive`` 5 s, at most
  :data:`~photogeom.lab.app.serving.MAX_CONNECTIONS` connections a worker, a backlog of 64;
- each worker has its own export pool (:func:`~photogeom.lab.app._export_pool.share_exports`
  shares the two export processes of one server out: at most ``max(2, N)`` in all).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gunicorn.app.base import BaseApplication

from photogeom.lab.app import _export_pool
from photogeom.lab.app._photo_sources import PHOTOS

__all__ = ["DEFAULT_THREADS", "gunicorn_options", "serve_workers", "warm_up"]

#: Threads of each worker: frames need the interpreter (more threads only queue inside
#: it), exports and uploads mostly wait, so a few more than the exports that may wait.
DEFAULT_THREADS = 8
_WORKER_CLASS = "photogeom.lab.app._workers_http.LabThreadWorker"


def gunicorn_options(host: str, port: int, workers: int, threads: int) -> dict[str, Any]:
    """gunicorn's settings for the lab (see the module).

    Examples
    --------
    >>> from photogeom.lab.app._workers import gunicorn_options
    >>> options = gunicorn_options("::1", 8050, workers=2, threads=8)
    >>> options["bind"], options["workers"], options["preload_app"]
    (['[::1]:8050'], 2, True)
    """
    from photogeom.lab.app.serving import IDLE_TIMEOUT, MAX_CONNECTIONS

    shown = f"[{host}]" if ":" in host else host
    return {
        "bind": [f"{shown}:{port}"],
        "workers": int(workers),
        "worker_class": _WORKER_CLASS,
        "threads": int(threads),
        "worker_connections": MAX_CONNECTIONS,
        "backlog": 64,
        "preload_app": True,
        "keepalive": round(IDLE_TIMEOUT),
        "timeout": 120,
        "graceful_timeout": 10,
        "limit_request_line": 8190,
        "limit_request_fields": 100,
        "limit_request_field_size": 8190,
        "accesslog": None,
        "errorlog": "-",
        "loglevel": "warning",
        "proc_name": "photogeom-lab",
        "control_socket_disable": True,
    }


class _LabApplication(BaseApplication):
    """gunicorn's application: the settings given and an app built before the fork."""

    def __init__(self, app: Any, options: dict[str, Any]) -> None:
        self._app = app
        self._options = options
        super().__init__()

    def load_config(self) -> None:
        for key, value in self._options.items():
            self.cfg.set(key, value)

    def load(self) -> Any:
        return self._app


def warm_up(app: Any) -> None:
    """Draw every sheet's default frame once through ``app`` (a WSGI app), so that the
    workers fork with the caches filled (the first frames of a class are not slower)."""
    from photogeom.lab import sheets as registry
    from photogeom.lab.scenes.globe import prefetch_coastlines

    prefetch_coastlines().join()  # no thread may run while the master forks
    client = app.test_client()
    for sheet in registry.all_sheets():
        client.get(f"/api/frame/{sheet.name}", headers={"Host": "localhost"})


def serve_workers(
    app: Any,
    host: str,
    port: int,
    *,
    workers: int,
    threads: int = DEFAULT_THREADS,
    store_dir: str | None = None,
    on_ready: Callable[[str, int], None] | None = None,
) -> None:
    """Serve ``app`` (the lab's Flask app) with gunicorn until SIGINT or SIGTERM.

    Parameters
    ----------
    app : flask.Flask
        ``create_app(...).server``.
    host, port : str, int
        Where to listen (port 0: a free one, said to ``on_ready``).
    workers, threads : int
        Worker processes, and threads in each.
    store_dir : str, optional
        The directory of uploaded photos that the workers (and other lab hosts) share;
        by default a temporary directory, removed at the end.
    on_ready : callable (host, port), optional
        Called in the master once it listens (``photogeom lab`` prints the address).

    Raises
    ------
    SystemExit
        When the master stops (gunicorn's way), with its exit status.
    """
    own = store_dir is None
    directory = Path(tempfile.mkdtemp(prefix="photogeom-lab-")) if own else Path(str(store_dir))
    PHOTOS.share(directory)
    _export_pool.share_exports(workers)
    warm_up(app)
    options = gunicorn_options(host, port, workers, threads)

    def when_ready(server: Any) -> None:
        address = server.LISTENERS[0].sock.getsockname()
        if on_ready is not None:
            on_ready(str(address[0]), int(address[1]))

    def on_exit(_server: Any) -> None:
        if own:
            shutil.rmtree(directory, ignore_errors=True)

    options.update(when_ready=when_ready, on_exit=on_exit)
    master = os.getpid()
    try:
        _LabApplication(app, options).run()
    finally:
        if own and os.getpid() == master:  # a forked worker's exit passes here too
            shutil.rmtree(directory, ignore_errors=True)
