"""Localhost stays local: the checks every request of the lab passes (a WSGI middleware).

:class:`LabGuard` wraps the Flask application (``create_app`` installs it, so Flask's
test client sees it too) and refuses, before the application runs or reads a body:

1. a ``Host`` that is not an allowed name (DNS rebinding: a hostile page whose name
   resolves to 127.0.0.1 would otherwise talk to the lab as its own origin): 403. Allowed
   are ``localhost``, ``127.0.0.1``, ``::1``, the address the lab is bound to and the
   names given with ``photogeom lab --allow-host NAME``; a lab bound to every interface
   (``--host 0.0.0.0``) also allows every IP address (a rebinding attack needs a name);
2. a body larger than :data:`BODY_LIMIT` (1 MiB), :data:`CALLBACK_BODY_LIMIT` for the
   Dash callbacks (a sheet's saved state loaded as base64), or the photo size limit
   (8 MiB) for ``POST /api/photo/upload``: 413;
   a body without a length (``Transfer-Encoding``, under any server): 411;
3. cross-site requests for work, ``/api/*`` and the Dash callbacks: a
   ``Sec-Fetch-Site`` of ``cross-site`` or ``same-site`` (another port or sub-domain), or
   an ``Origin`` other than the lab's own: 403 (a page elsewhere cannot make the lab
   compute, even with a simple ``<img src=...>`` GET).

Every response carries :data:`SECURITY_HEADERS`: nothing may frame the lab
(``X-Frame-Options: DENY``, ``Content-Security-Policy: frame-ancestors 'none'``).
Refusals are ``{"error": "one sentence"}``.
"""

from __future__ import annotations

import ipaddress
import json
from collections.abc import Callable, Iterable
from typing import Any
from urllib.parse import urlsplit

from photogeom.lab.app.photo_model import MAX_UPLOAD_BYTES

__all__ = [
    "BODY_LIMIT",
    "CALLBACK_BODY_LIMIT",
    "LOOPBACK_NAMES",
    "SECURITY_HEADERS",
    "LabGuard",
    "normalise_host",
]

#: Every response carries these.
SECURITY_HEADERS = (
    ("X-Frame-Options", "DENY"),
    ("Content-Security-Policy", "frame-ancestors 'none'"),
    ("X-Content-Type-Options", "nosniff"),
    ("Cross-Origin-Resource-Policy", "same-origin"),
)
#: The largest request body, in bytes, except for the Dash callbacks.
BODY_LIMIT = 1024 * 1024
#: The largest body of a Dash callback (``/_dash-update-component``): a photo upload of
#: :data:`~photogeom.lab.app.photo.MAX_UPLOAD_BYTES` as base64 plus 1 MiB for the rest.
CALLBACK_BODY_LIMIT = (MAX_UPLOAD_BYTES + 2) // 3 * 4 + BODY_LIMIT
#: Host names a lab always answers to.
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
_CALLBACKS = "/_dash-update-component"
_UPLOAD = "/api/photo/upload"  # a photo's raw bytes: the photo tool's upload limit
_GUARDED = ("/api/", _CALLBACKS)
_SHOWN = 60  # characters of a refused host shown in the message

StartResponse = Callable[..., Any]


def normalise_host(text: str) -> str:
    """A host as compared: lower case, no port, no brackets, no trailing dot.

    Examples
    --------
    >>> from photogeom.lab.app._security import normalise_host
    >>> normalise_host("LocalHost:8050"), normalise_host("[::1]:80"), normalise_host("a.b.")
    ('localhost', '::1', 'a.b')
    """
    host = text.strip().lower()
    if host.startswith("["):
        host = host[1:].partition("]")[0]
    elif host.count(":") == 1:
        host = host.partition(":")[0]
    return host.rstrip(".")


def _is_address(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _refusal(status: str, sentence: str, start_response: StartResponse) -> list[bytes]:
    body = json.dumps({"error": sentence}).encode()
    headers = [
        ("Content-Type", "application/json"),
        ("Content-Length", str(len(body))),
        ("Cache-Control", "no-store"),
        *SECURITY_HEADERS,
    ]
    start_response(status, headers)
    return [body]


class LabGuard:
    """The WSGI middleware of the module docstring around ``app``.

    Parameters
    ----------
    app : WSGI application
    allow_hosts : iterable of str
        Host names (or addresses) allowed besides :data:`LOOPBACK_NAMES`.
    any_address : bool
        Allow every IP address as Host (a lab bound to every interface).

    Examples
    --------
    >>> from photogeom.lab.app._security import LabGuard
    >>> def hello(environ, start_response):
    ...     start_response("200 OK", [("Content-Type", "text/plain")])
    ...     return [b"hello"]
    >>> guard = LabGuard(hello, allow_hosts=["lab.example"])
    >>> def show(status, headers, exc_info=None):
    ...     print(status)
    >>> _ = guard({"HTTP_HOST": "lab.example:8050", "PATH_INFO": "/"}, show)
    200 OK
    >>> guard({"HTTP_HOST": "evil.example", "PATH_INFO": "/"}, show)[0][:42]
    403 FORBIDDEN
    b'{"error": "the host name \\'evil.example\\' is'
    """

    def __init__(
        self, app: Any, *, allow_hosts: Iterable[str] = (), any_address: bool = False
    ) -> None:
        self.app = app
        self.hosts = LOOPBACK_NAMES | {normalise_host(h) for h in allow_hosts if h}
        self.any_address = any_address

    def allow(self, hosts: Iterable[str], *, any_address: bool = False) -> None:
        """Allow more host names (``photogeom lab`` adds the bound address and
        ``--allow-host``)."""
        self.hosts = self.hosts | {normalise_host(h) for h in hosts if h}
        self.any_address = self.any_address or any_address

    def host_allowed(self, host: str) -> bool:
        """True for an allowed Host header (a missing one is not a browser's)."""
        if not host:
            return True
        name = normalise_host(host)
        return name in self.hosts or (self.any_address and _is_address(name))

    def __call__(self, environ: dict[str, Any], start_response: StartResponse) -> Any:
        refused = self.refusal(environ)
        if refused is not None:
            return _refusal(*refused, start_response)

        def start(status: str, headers: list[tuple[str, str]], exc_info: Any = None) -> Any:
            return start_response(status, [*headers, *SECURITY_HEADERS], exc_info)

        return self.app(environ, start)

    def refusal(self, environ: dict[str, Any]) -> tuple[str, str] | None:
        """(status, sentence) for a request to refuse, else None."""
        host = str(environ.get("HTTP_HOST", ""))
        if not self.host_allowed(host):
            shown = host if len(host) <= _SHOWN else host[:_SHOWN] + "..."
            return "403 FORBIDDEN", (
                f"the host name {shown!r} is not allowed; "
                "start the lab with --allow-host NAME to serve it under another name"
            )
        path = str(environ.get("PATH_INFO", ""))
        too_big = _body_refusal(environ, path)
        if too_big is not None:
            return too_big
        if path.startswith(_GUARDED) and not _same_origin(environ, host):
            return "403 FORBIDDEN", (
                "cross-site requests to the lab are refused; use the lab's own page"
            )
        return None


def _body_refusal(environ: dict[str, Any], path: str) -> tuple[str, str] | None:
    if str(environ.get("HTTP_TRANSFER_ENCODING", "")).strip():
        # a chunked body has no length to check before it is read (a server that
        # decodes it, as gunicorn does, would hand the app a body of any size)
        return "411 LENGTH REQUIRED", (
            "a request body needs a Content-Length (chunked bodies are not accepted)"
        )
    text = str(environ.get("CONTENT_LENGTH") or "0").strip()
    if not text.isdigit() or len(text) > 18:
        return "400 BAD REQUEST", "the Content-Length header is not a number of bytes"
    limit = {_CALLBACKS: CALLBACK_BODY_LIMIT, _UPLOAD: MAX_UPLOAD_BYTES}.get(path, BODY_LIMIT)
    if int(text) > limit:
        return "413 REQUEST ENTITY TOO LARGE", (
            f"the request body is larger than the limit of {limit:,} bytes"
        )
    return None


def _same_origin(environ: dict[str, Any], host: str) -> bool:
    """False for a request a browser marks as coming from another site."""
    site = str(environ.get("HTTP_SEC_FETCH_SITE", "")).lower()
    if site in ("cross-site", "same-site"):
        return False
    origin = environ.get("HTTP_ORIGIN")
    if origin is None:
        return True
    try:
        parts = urlsplit(str(origin))
    except ValueError:  # "http://[::1" and the like
        return False
    if parts.scheme not in ("http", "https"):  # "null" too
        return False
    return bool(host) and parts.netloc.lower() == host.strip().lower()
