"""Localhost stays local (issue 15, defects 2 and 10): the Host check against DNS
rebinding, no framing, no cross-site work, request bodies bounded, JSON errors under
/api/, and what ``photogeom lab`` prints when it serves the network."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from typing import Any

import orjson
import pytest

from lab_support import registry_with_demo
from photogeom.cli import build_parser
from photogeom.lab.app import create_app
from photogeom.lab.app import server as server_module
from photogeom.lab.app._security import BODY_LIMIT, CALLBACK_BODY_LIMIT
from photogeom.lab.app.photo import MAX_UPLOAD_BYTES


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with registry_with_demo():
        yield create_app().server.test_client()


def error_of(response: Any) -> str:
    assert response.mimetype == "application/json"
    error = orjson.loads(response.data)["error"]
    assert isinstance(error, str) and "\n" not in error and len(error) <= 200
    return error


@pytest.mark.parametrize(
    "host", ["localhost", "localhost:8050", "127.0.0.1:8050", "[::1]:8050", "LOCALHOST."]
)
def test_loopback_hosts_are_served(client, host):
    assert client.get("/api/sheets", headers={"Host": host}).status_code == 200


@pytest.mark.parametrize(
    "host", ["evil.example", "evil.example:8050", "localhost.evil.example", "192.168.1.5"]
)
def test_other_hosts_are_refused(client, host):
    for path in ("/", "/api/frame/labdemo", "/_dash-layout"):
        r = client.get(path, headers={"Host": host})
        assert r.status_code == 403
        assert "is not allowed; start the lab with --allow-host" in error_of(r)


def test_allowed_hosts_and_every_address_on_a_wildcard_bind():
    server = create_app(allow_hosts=["lab.example"]).server.test_client()
    assert server.get("/api/sheets", headers={"Host": "lab.example:80"}).status_code == 200
    assert server.get("/api/sheets", headers={"Host": "10.0.0.7"}).status_code == 403
    wide = create_app(any_address=True).server.test_client()
    assert wide.get("/api/sheets", headers={"Host": "10.0.0.7:8050"}).status_code == 200
    assert wide.get("/api/sheets", headers={"Host": "[fe80::1]:8050"}).status_code == 200
    assert wide.get("/api/sheets", headers={"Host": "evil.example"}).status_code == 403


@pytest.mark.parametrize(
    "path", ["/", "/labdemo", "/api/sheets", "/api/nosuch", "/api/frame/nosuch", "/_dash-layout"]
)
def test_nothing_may_frame_the_lab(client, path):
    r = client.get(path)
    assert r.headers["X-Frame-Options"] == "DENY"
    assert r.headers["Content-Security-Policy"] == "frame-ancestors 'none'"
    refused = client.get(path, headers={"Host": "evil.example"})
    assert refused.headers["X-Frame-Options"] == "DENY"


CROSS_SITE = [
    {"Sec-Fetch-Site": "cross-site"},
    {"Sec-Fetch-Site": "same-site"},
    {"Origin": "http://evil.example"},
    {"Origin": "http://localhost:3000"},  # another port of the same machine
    {"Origin": "null"},
]


@pytest.mark.parametrize("headers", CROSS_SITE)
def test_cross_site_requests_cannot_trigger_work(client, headers, monkeypatch):
    drawn = []
    monkeypatch.setattr(server_module, "draw_frame", lambda *a: drawn.append(a) or b"{}")
    for path in ("/api/frame/labdemo?kappa=3", "/api/export/labdemo.svg", "/api/save/labdemo"):
        r = client.get(path, headers=headers)
        assert r.status_code == 403
        assert error_of(r) == "cross-site requests to the lab are refused; use the lab's own page"
    r = client.post("/_dash-update-component", json={}, headers=headers)
    assert r.status_code == 403
    assert drawn == []  # the computation never ran
    # a link from another site to a page of the lab still opens it
    if "Sec-Fetch-Site" in headers:
        assert client.get("/labdemo", headers=headers).status_code == 200


@pytest.mark.parametrize(
    "headers",
    [
        {"Sec-Fetch-Site": "same-origin"},
        {"Sec-Fetch-Site": "none"},  # typed in the address bar
        {"Origin": "http://localhost"},
        {"Origin": "http://localhost", "Sec-Fetch-Site": "same-origin"},
        {},
    ],
)
def test_same_origin_requests_work(client, headers):
    assert client.get("/api/frame/labdemo?kappa=3", headers=headers).status_code == 200


def test_request_bodies_over_the_limit_are_refused_before_reading():
    client = create_app().server.test_client()
    assert BODY_LIMIT == 1024 * 1024
    assert CALLBACK_BODY_LIMIT == (MAX_UPLOAD_BYTES + 2) // 3 * 4 + BODY_LIMIT
    cases = [
        ("/_dash-update-component", CALLBACK_BODY_LIMIT + 1, 413),
        ("/api/frame/perspective", BODY_LIMIT + 1, 413),
        ("/api/frame/perspective", BODY_LIMIT, 200),
    ]
    for path, length, status in cases:
        environ = {"CONTENT_LENGTH": str(length)}  # announced, not sent
        if path.startswith("/_dash"):
            r = client.post(path, data=b"", environ_overrides=environ)
        else:
            r = client.get(path, environ_overrides=environ)
        assert r.status_code == status, (path, length)
        if status == 413:
            limit = CALLBACK_BODY_LIMIT if path.startswith("/_dash") else BODY_LIMIT
            assert error_of(r) == f"the request body is larger than the limit of {limit:,} bytes"
    r = client.get("/api/sheets", environ_overrides={"CONTENT_LENGTH": "-5"})
    assert r.status_code == 400


def test_api_typos_and_methods_are_json_errors(client):
    for path in ("/api", "/api/", "/api/frme/labdemo", "/api/frame/", "/api/frame/a/b"):
        r = client.get(path)
        assert r.status_code == 404, path
        assert "no such address in the lab's API" in error_of(r)
    r = client.post("/api/frame/labdemo")
    assert r.status_code == 405 and "GET" in r.headers["Allow"]
    assert error_of(r) == "this address of the lab's API does not take that method"
    r = client.get("/api/raster/0123.png")
    assert r.status_code == 404 and "no raster" in error_of(r)


@pytest.mark.parametrize(
    "path",
    ["/_dash-component-suites/nosuch/x.js", "/_dash-component-suites/dash/nosuch.js"],
)
def test_unknown_component_files_are_404(client, path):
    r = client.get(path)
    assert r.status_code == 404 and error_of(r) == "no such file of the lab's components"


def test_allow_host_option():
    args = build_parser().parse_args(
        ["lab", "--allow-host", "lab.example", "--allow-host", "[::1]"]
    )
    assert args.allow_host == ["lab.example", "::1"]
    from photogeom.cli.lab_command import _allowed_host

    for bad in ("http://x", "lab.example:8050", "", "a b", "x" * 300):
        with pytest.raises(argparse.ArgumentTypeError, match="expected a host name"):
            _allowed_host(bad)


class FakeServer:
    def __init__(self, host: str, port: int) -> None:
        self.server_address = (host, port)
        self.port = port

    def serve_forever(self) -> None:
        pass

    def server_close(self) -> None:
        pass


@pytest.mark.parametrize(
    ("host", "shown", "warning"),
    [
        ("0.0.0.0", "http://0.0.0.0:8123/", "listening on every interface"),
        ("127.0.0.1", "http://127.0.0.1:8123/", None),
        ("::", "http://[::]:8123/", "listening on every interface"),
    ],
)
def test_lab_prints_the_bound_address_and_warns_when_it_serves_the_network(
    host, shown, warning, monkeypatch, capsys
):
    import photogeom.cli.lab_command as lab_command
    import photogeom.lab.app.serving as serving

    made: dict[str, Any] = {}

    def fake_server(h: str, port: int, app: Any, **_: Any) -> FakeServer:
        made["app"] = app
        return FakeServer(h, port)

    monkeypatch.setattr(lab_command, "_check_free", lambda h, p: None)
    monkeypatch.setattr(serving, "make_lab_server", fake_server)
    args = build_parser().parse_args(["lab", "--host", host, "--port", "8123", "--workers", "1"])
    assert lab_command.run(args) == 0
    out, err = capsys.readouterr()
    assert out == f"photogeom lab: serving on {shown} (Ctrl-C stops)\n"
    if warning is None:
        assert err == ""
    else:
        assert err.count("\n") == 1 and warning in err and "reachable from the network" in err
    guard = made["app"].wsgi_app
    assert guard.host_allowed("localhost:8123")
    assert guard.host_allowed("10.1.2.3") is (warning is not None)
    assert not guard.host_allowed("evil.example")


@pytest.mark.parametrize(
    ("host", "shown", "warning"),
    [("0.0.0.0", "http://0.0.0.0:8124/", True), ("127.0.0.1", "http://127.0.0.1:8124/", False)],
)
def test_lab_with_workers_serves_the_guarded_app_with_gunicorn(
    host, shown, warning, monkeypatch, capsys
):
    """``--workers N`` hands the same guarded app to gunicorn (tests/lab/app/test_workers.py
    runs it for real), which says where it listens once it does."""
    import photogeom.cli.lab_command as lab_command
    import photogeom.lab.app.serving as serving

    made: dict[str, Any] = {}

    def fake_workers(app: Any, h: str, port: int, **options: Any) -> None:
        made.update(app=app, host=h, port=port, **options)
        options["on_ready"](h, port)

    monkeypatch.setattr(lab_command, "_check_free", lambda h, p: None)
    monkeypatch.setattr(serving, "serve_workers", fake_workers)
    argv = ["lab", "--host", host, "--port", "8124", "--workers", "3", "--threads", "5"]
    assert lab_command.run(build_parser().parse_args(argv)) == 0
    out, err = capsys.readouterr()
    assert out == f"photogeom lab: serving on {shown} (Ctrl-C stops)\n"
    assert ("reachable from the network" in err) is warning
    assert (made["workers"], made["threads"], made["store_dir"]) == (3, 5, None)
    guard = made["app"].wsgi_app
    assert guard.host_allowed("localhost:8124") and not guard.host_allowed("evil.example")


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--workers", "0", "expected an integer from 1 to 64"),
        ("--workers", "65", "expected an integer from 1 to 64"),
        ("--workers", "two", "expected an integer from 1 to 64"),
        ("--workers", "1_0", "expected an integer from 1 to 64"),
        ("--threads", "0", "expected an integer from 1 to 64"),
    ],
)
def test_workers_and_threads_are_bounded(option, value, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["lab", option, value])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_a_chunked_body_is_refused_by_the_guard_under_any_server(client):
    r = client.post("/api/frame/labdemo", data=b"x", headers={"Transfer-Encoding": "chunked"})
    assert r.status_code == 411
    assert error_of(r) == "a request body needs a Content-Length (chunked bodies are not accepted)"
