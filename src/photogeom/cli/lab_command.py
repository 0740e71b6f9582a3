"""``photogeom lab``: serve the lab in the browser.

Localhost only unless ``--host`` says otherwise; Dash's debug mode stays off (no reloader,
no tracebacks in the page). Needs the extra ``[lab]``: the lab is imported inside
:func:`run`.
"""

from __future__ import annotations

import argparse
import socket
from typing import Any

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


def register(subparsers: Any) -> None:
    """Add the ``lab`` subcommand to the subparsers of :func:`photogeom.cli.build_parser`.

    Examples
    --------
    >>> from photogeom.cli import build_parser
    >>> args = build_parser().parse_args(["lab", "--port", "8051"])
    >>> args.host, args.port
    ('127.0.0.1', 8051)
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
    from photogeom.lab.app.serving import make_lab_server

    _check_free(args.host, args.port)
    from photogeom.lab.scenes.globe import prefetch_coastlines

    prefetch_coastlines()  # contour the coastlines in the background: the globes open at once
    app = create_app()
    server = make_lab_server(args.host, args.port, app.server)
    host = "127.0.0.1" if args.host in ("", "0.0.0.0") else args.host
    shown = f"[{host}]" if ":" in host else host
    print(f"photogeom lab: serving on http://{shown}:{server.port}/ (Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    finally:
        server.server_close()
    return 0
