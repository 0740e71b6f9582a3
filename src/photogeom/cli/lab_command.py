"""``photogeom lab``: serve the lab in the browser.

Localhost only unless ``--host`` says otherwise (then it prints the address it is bound
to and a one-line warning that the lab is reachable from the network); requests whose
Host is not localhost, 127.0.0.1, ::1, the bound address or a name given with
``--allow-host`` are refused (docs/app.md, "Security and limits"). Dash's debug mode
stays off (no reloader, no tracebacks in the page). Needs the extra ``[lab]``: the lab is
imported inside :func:`run`.

``--workers N`` (default: the number of cores) serves with gunicorn, N worker processes
that fork from a warmed app, so that a class holding keys at once keeps every core busy;
``--workers 1`` is the lab's own threaded server in one process (the lightest, for one
user). Uploaded photos go to a directory the workers share (``--store-dir``: one that
several lab hosts share). Each process keeps the frames it drew lately (``--frame-cache``
MB, default 64): a class following the teacher asks for the same frames.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import re
import socket
import sys
from typing import Any

from photogeom.cli._bounds import bounded_int
from photogeom.errors import InputError

__all__ = ["register", "run"]


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be between 1 and 65535, got {port}")
    return port


#: Bounds of ``--workers``, ``--threads`` and ``--frame-cache`` (MB).
MAX_WORKERS = 64
MAX_THREADS = 64
MAX_FRAME_CACHE_MB = 4096


_HOST_NAME = re.compile(r"[A-Za-z0-9]([A-Za-z0-9.-]{0,251}[A-Za-z0-9])?\.?")


def _allowed_host(text: str) -> str:
    """A host name or IP address for ``--allow-host`` (no port, no scheme)."""
    name = text.strip()
    bare = name[1:-1] if name.startswith("[") and name.endswith("]") else name
    try:
        ipaddress.ip_address(bare)
    except ValueError:
        if not _HOST_NAME.fullmatch(name):
            shown = name if len(name) <= 60 else name[:60] + "..."
            raise argparse.ArgumentTypeError(
                f"expected a host name or an IP address (no port), got {shown!r}"
            ) from None
    return bare


def register(subparsers: Any) -> None:
    """Add the ``lab`` subcommand to the subparsers of :func:`photogeom.cli.build_parser`.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> args = build_parser().parse_args(["lab", "--port", "8051", "--allow-host", "lab.local"])
    >>> args.host, args.port, args.allow_host
    ('127.0.0.1', 8051, ['lab.local'])
    >>> args.workers == (os.cpu_count() or 1), args.threads, args.store_dir, args.frame_cache
    (True, 8, None, 64)
    """
    parser = subparsers.add_parser(
        "lab",
        needs_extra="lab",
        help="serve the lab of animated sheets in the browser",
        description="Serve the lab on http://HOST:PORT (default http://127.0.0.1:8050).",
    )
    parser.add_argument("--port", type=_port, default=8050, help="TCP port (default 8050)")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to listen on (default 127.0.0.1; 0.0.0.0 serves the network)",
    )
    parser.add_argument(
        "--allow-host",
        metavar="NAME",
        action="append",
        type=_allowed_host,
        default=[],
        help="also answer requests for this host name (repeatable; localhost, 127.0.0.1, "
        "::1 and the bound address are always allowed, other names are refused)",
    )
    parser.add_argument(
        "--workers",
        type=bounded_int(1, MAX_WORKERS),
        default=min(MAX_WORKERS, os.cpu_count() or 1),
        help="worker processes (default: the number of cores, here %(default)s; 1 serves "
        f"with the lab's threaded server in one process; 1 to {MAX_WORKERS})",
    )
    parser.add_argument(
        "--threads",
        type=bounded_int(1, MAX_THREADS),
        default=8,
        help=f"threads of each worker process (default 8; 1 to {MAX_THREADS})",
    )
    parser.add_argument(
        "--frame-cache",
        metavar="MB",
        type=bounded_int(0, MAX_FRAME_CACHE_MB),
        default=64,
        help="megabytes of recent frames each process keeps, so that a frame asked for "
        f"again is not drawn again (default 64, 0 to {MAX_FRAME_CACHE_MB}; 0 keeps none)",
    )
    parser.add_argument(
        "--store-dir",
        metavar="DIR",
        default=None,
        help="directory of the uploaded photos, shared by the workers and by other lab "
        "hosts that can see it (default: a temporary directory, removed at the end)",
    )
    parser.set_defaults(func=run)


def _check_free(host: str, port: int) -> None:
    """Refuse a busy port with one sentence (werkzeug would print and exit)."""
    try:
        infos = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InputError(f"cannot listen on {host}:{port} ({exc.strerror})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port} ({exc.strerror})") from None


def run(args: argparse.Namespace) -> int:
    """Serve the lab until interrupted (Ctrl-C); a busy port is an InputError.

    Examples
    --------
    >>> import socket
    >>> from photogeom.cli import build_parser
    >>> with socket.socket() as busy:
    ...     busy.bind(("127.0.0.1", 0))
    ...     busy.listen()
    ...     port = busy.getsockname()[1]
    ...     run(build_parser().parse_args(["lab", "--port", str(port)]))
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: cannot listen on 127.0.0.1:... (Address already in use)
    """
    from photogeom.lab.app import create_app
    from photogeom.lab.app.server import FRAMES
    from photogeom.lab.app.serving import make_lab_server, serve_workers, share_photos

    _check_free(args.host, args.port)
    bound = _bound_address(args.host)
    wildcard = bound.is_unspecified
    app = create_app(allow_hosts=[*args.allow_host, args.host, str(bound)], any_address=wildcard)
    FRAMES.resize(getattr(args, "frame_cache", 64) * 2**20)  # before the workers fork
    workers = getattr(args, "workers", 1)
    store_dir = getattr(args, "store_dir", None)
    if store_dir is not None:
        _check_store_dir(store_dir)
    if workers > 1:
        threads = getattr(args, "threads", 8)
        serve_workers(
            app.server,
            args.host,
            args.port,
            workers=workers,
            threads=threads,
            store_dir=store_dir,
            on_ready=lambda address, port: _announce(address, port, bound, wildcard),
        )
        return 0
    from photogeom.lab.scenes.globe import prefetch_coastlines

    prefetch_coastlines()  # contour the coastlines in the background: the globes open at once
    if store_dir is not None:
        share_photos(store_dir)
    server = make_lab_server(args.host, args.port, app.server)
    _announce(str(server.server_address[0]), server.port, bound, wildcard)
    try:
        server.serve_forever()
    finally:
        server.server_close()
    return 0


def _check_store_dir(directory: str) -> None:
    """Refuse a ``--store-dir`` that cannot hold files, with one sentence.

    Examples
    --------
    >>> _check_store_dir("/proc/version/photos")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: cannot keep photos in --store-dir /proc/version/photos (...)
    """
    import tempfile

    try:
        os.makedirs(directory, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        raise InputError(
            f"cannot keep photos in --store-dir {directory} ({exc.strerror or exc})"
        ) from None


def _announce(
    address: str, port: int, bound: ipaddress.IPv4Address | ipaddress.IPv6Address, wildcard: bool
) -> None:
    """The line saying where the lab serves, and a warning when the network can reach it."""
    shown = f"[{address}]" if ":" in address else address
    print(f"photogeom lab: serving on http://{shown}:{port}/ (Ctrl-C stops)", flush=True)
    if not bound.is_loopback:
        where = "every interface" if wildcard else address
        print(
            f"photogeom lab: warning: listening on {where}, the lab is reachable from the "
            "network (anyone who can reach this machine can use it)",
            file=sys.stderr,
            flush=True,
        )


def _bound_address(host: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """The address ``host`` binds to (the first that getaddrinfo gives)."""
    infos = socket.getaddrinfo(host or None, 0, type=socket.SOCK_STREAM)
    return ipaddress.ip_address(str(infos[0][4][0]).partition("%")[0])
