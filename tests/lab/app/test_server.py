"""The lab app without a browser: pages built from the declarations, the JSON endpoints,
file loading and the ``photogeom lab`` command line."""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import orjson
import pytest

from lab_support import DEMO, registry_with_demo, sheets_with_demo
from photogeom.cli import build_parser, main
from photogeom.errors import InputError
from photogeom.lab.app import create_app
from photogeom.lab.app.server import default_sheet, load_file, render_page
from photogeom.lab.sheets import Parameter, Sheet


def walk(component: Any) -> Iterator[Any]:
    """Every Dash component below (and including) ``component``."""
    yield component
    children = getattr(component, "children", None)
    if isinstance(children, list | tuple):
        for child in children:
            yield from walk(child)
    elif children is not None and hasattr(children, "children"):
        yield from walk(children)


def by_id(component: Any) -> dict[str, Any]:
    return {c.id: c for c in walk(component) if getattr(c, "id", None)}


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with registry_with_demo():
        yield create_app().server.test_client()


@pytest.mark.parametrize("sheet", sheets_with_demo(), ids=lambda s: s.name)
def test_page_is_built_from_the_declaration(sheet):
    with registry_with_demo():
        content, menu, title = render_page(f"/{sheet.name}", "")
    ids = by_id(content)
    rows = [c for c in walk(content) if "pg-param" in (getattr(c, "className", "") or "")]
    groups_in_order: dict[str, list[str]] = {}
    for p in sheet.parameters:  # grouped, groups in the order they first appear
        groups_in_order.setdefault(p.group or "Parameters", []).append(f"pg-param-{p.name}")
    assert [r.id for r in rows] == [n for names in groups_in_order.values() for n in names]
    for p in sheet.parameters:
        assert f"pg-v-{p.name}" in ids
    groups = [c for c in walk(content) if getattr(c, "className", "") == "pg-group"]
    assert len(groups) == len({p.group or "Parameters" for p in sheet.parameters})
    spec = json.loads(getattr(content, "data-spec"))
    assert [p["name"] for p in spec["parameters"]] == [p.name for p in sheet.parameters]
    assert ids["pg-graph"].figure["data"], "the first page shows a picture"
    assert sheet.summary in [getattr(c, "children", None) for c in walk(content)]
    assert [m.id for m in menu if "pg-current" in m.className] == [f"pg-menu-{sheet.name}"]
    assert title.startswith(sheet.title)


def test_row_shows_unit_range_increment_and_selection():
    with registry_with_demo():
        content, _, _ = render_page("/labdemo", "?_sel=omega&_inc.omega=10&omega=-5")
    ids = by_id(content)
    row = ids["pg-param-omega"]
    texts = [c.children for c in walk(row) if isinstance(getattr(c, "children", None), str)]
    assert texts == ["ω (omega)", "deg", "-90 … 90", "step 10"]
    assert "pg-selected" in row.className and "pg-selected" not in ids["pg-param-kappa"].className
    assert ids["pg-v-omega"].value == "-5"
    assert ids["pg-param-kappa"].children[3].children == "0 … 360 (cyclic)"
    assert ids["pg-param-distance"].children[3].children == "1 … ∞"
    state = json.loads(getattr(content, "data-state"))
    assert state["selected"] == "omega" and state["increments"] == {"omega": 10.0}


def test_default_page_and_bad_urls():
    with registry_with_demo():
        assert default_sheet().name == "perspective"
        content, _, _ = render_page("/", "")
        assert getattr(content, "data-sheet") == "perspective"
        content, _, _ = render_page("/nosuch", "?kappa=1")
        assert getattr(content, "data-sheet") == "perspective"
        assert "unknown sheet 'nosuch'" in by_id(content)["pg-message"].children
        content, _, _ = render_page("/labdemo", "?omega=abc&distance=5")
    message = by_id(content)["pg-message"]
    assert "pg-visible" in message.className
    assert "reset to their defaults: parameter 'omega': expected a number" in message.children
    assert "cannot be drawn (the view point is inside the object" in message.children
    assert json.loads(getattr(content, "data-state"))["values"] == DEMO.defaults()


def test_frame_endpoint(client):
    r = client.get("/api/frame/labdemo?kappa=45&omega=-10&scene=tower&labels=false")
    assert r.status_code == 200 and r.mimetype == "application/json"
    assert r.headers["Cache-Control"] == "public, max-age=600"  # a frame depends on its URL
    body = orjson.loads(r.data)
    assert body["title"] == "Lab demo, κ = 45°" and body["caption"].startswith("A box")
    assert {"data", "layout"} <= body.keys()
    assert [t["type"] for t in body["data"]].count("scatter") == 4  # no label trace
    assert None in body["data"][0]["x"]  # NaN gaps as null
    assert b"NaN" not in r.data
    assert body["readouts"][0]["tables"][0]["rows"][0] == ["kappa", "45.000°"]
    (image,) = body["layout"]["images"]  # small (<= INLINE_RASTER_BYTES): sent inline
    head, _, data = image["source"].partition(",")
    assert head == "data:image/png;base64,"[:-1] and base64.b64decode(data).startswith(b"\x89PNG")
    assert client.get("/api/raster/0123.png").status_code == 404


def test_large_rasters_are_served_by_their_key(client):
    body = orjson.loads(client.get("/api/frame/resampling").data)
    sources = [im["source"] for im in body["layout"]["images"]]
    urls = [u for u in sources if u.startswith("/api/raster/")]
    assert urls and len(urls) < len(sources)  # the overview by URL, the small crops inline
    png = client.get(urls[0])
    assert png.status_code == 200 and png.mimetype == "image/png"
    assert png.data.startswith(b"\x89PNG") and "immutable" in png.headers["Cache-Control"]


@pytest.mark.parametrize(
    ("url", "status", "match"),
    [
        ("/api/frame/labdemo?omega=91", 400, "91 is outside the range -90 to 90"),
        ("/api/frame/labdemo?zz=1", 400, "no parameter 'zz'"),
        ("/api/frame/nosuch", 400, "unknown sheet 'nosuch'"),
        ("/api/frame/labdemo?distance=10", 400, "inside the object"),
        ("/api/export/labdemo.gif", 400, "valid formats are svg, pdf, png"),
        ("/api/export/labdemo.svg?kappa=x", 400, "expected a number"),
        ("/api/save/labdemo?_inc.kappa=0", 400, "outside 0.001 to 1000"),
    ],
)
def test_endpoint_errors_are_one_sentence(client, url, status, match):
    r = client.get(url)
    assert r.status_code == status
    error = orjson.loads(r.data)["error"]
    assert match in error and "\n" not in error and "Traceback" not in error


def test_a_broken_sheet_gives_one_line_not_a_traceback():
    def broken(_params):
        raise ZeroDivisionError("division by zero")

    sheet = Sheet("broken", "Broken", "draws nothing", (Parameter("a", "a", 1.0),), broken)
    with registry_with_demo(), pytest.MonkeyPatch.context() as mp:
        import photogeom.lab.sheets as registry

        mp.setattr(registry, "all_sheets", lambda: (DEMO, sheet))
        client = create_app().server.test_client()
        import logging

        logging.disable(logging.CRITICAL)  # the traceback goes to the server log
        try:
            r = client.get("/api/frame/broken?a=2")
        finally:
            logging.disable(logging.NOTSET)
    assert r.status_code == 500
    assert orjson.loads(r.data) == {"error": "internal error in sheet 'broken': division by zero"}


def test_save_endpoint_and_load(client):
    r = client.get("/api/save/labdemo?kappa=12&_sel=omega&_inc.omega=0.1")
    assert r.status_code == 200
    assert r.headers["Content-Disposition"] == 'attachment; filename="photogeom-labdemo.json"'
    doc = orjson.loads(r.data)
    assert doc["values"]["kappa"] == 12.0 and doc["increments"] == {"omega": 0.1}
    upload = "data:application/json;base64," + base64.b64encode(r.data).decode()
    with registry_with_demo():
        url, message = load_file(upload, "state.json")
        assert message == ""
        assert url.startswith("/labdemo?kappa=12&omega=-20&")
        assert url.endswith("&_sel=omega&_inc.omega=0.1")
        bad = "data:application/json;base64," + base64.b64encode(b'{"sheet": 1}').decode()
        _, message = load_file(bad, "bad.json")
        assert message == (
            "Could not load bad.json: the file is not a photogeom lab state: "
            "it needs 'sheet' and 'values'"
        )
        _, message = load_file("data:application/json;base64,@@@", "x.json")
        assert message == "Could not load x.json: the upload could not be decoded"


def test_sheets_endpoint(client):
    specs = orjson.loads(client.get("/api/sheets").data)
    assert [s["name"] for s in specs] == [s.name for s in sheets_with_demo()]
    demo = specs[-1]["parameters"]
    assert demo[2] == {
        "name": "distance",
        "label": "D",
        "unit": "m",
        "kind": "float",
        "minimum": 1.0,
        "maximum": None,
        "increment": 5.0,
        "wrap": False,
        "choices": [],
        "default": 80.0,
        "group": demo[2]["group"],
        "help": demo[2]["help"],
    }
    # the one record of a parameter: the same as `photogeom sheets --json` gives
    from photogeom.cli.sheet_options import parameter_record

    sheet = sheets_with_demo()[-1]
    assert demo == [orjson.loads(orjson.dumps(parameter_record(p))) for p in sheet.parameters]


def test_lab_command_line(capsys):
    args = build_parser().parse_args(["lab"])
    assert (args.host, args.port) == ("127.0.0.1", 8050)
    args = build_parser().parse_args(["lab", "--port", "9001", "--host", "0.0.0.0"])
    assert (args.host, args.port) == ("0.0.0.0", 9001)
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["lab", "--port", "99999"])
    assert info.value.code == 2
    assert "port must be between 1 and 65535" in capsys.readouterr().err


def test_lab_refuses_a_busy_port(capsys):
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        assert main(["lab", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"photogeom lab: error: cannot listen on 127.0.0.1:{port}")
    assert err.count("\n") == 1


def test_input_error_is_a_value_error():
    assert issubclass(InputError, ValueError)


def test_export_endpoint_gives_files_that_open(client):
    from xml.etree import ElementTree

    from PIL import Image

    r = client.get("/api/export/labdemo.svg?kappa=60")
    assert r.status_code == 200 and r.mimetype == "image/svg+xml"
    assert r.headers["Content-Disposition"] == 'attachment; filename="photogeom-labdemo.svg"'
    root = ElementTree.fromstring(r.data)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    r = client.get("/api/export/labdemo.png")
    assert r.mimetype == "image/png"
    with Image.open(__import__("io").BytesIO(r.data)) as image:
        assert image.size[0] > image.size[1] > 100  # a landscape slide
    r = client.get("/api/export/labdemo.pdf")
    assert r.mimetype == "application/pdf" and r.data.startswith(b"%PDF-")


def test_photogeom_lab_serves_and_prints_its_url():
    import socket
    import subprocess
    import sys
    import urllib.request

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    script = Path(sys.executable).with_name("photogeom")  # the console script
    assert script.exists(), f"the photogeom console script is missing at {script}"
    command = [str(script), "lab", "--port", str(port)]
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    ) as proc:
        assert proc.stdout is not None
        try:
            line = proc.stdout.readline()
            assert line.startswith(f"photogeom lab: serving on http://127.0.0.1:{port}/")
            url = f"http://127.0.0.1:{port}/api/frame/perspective"
            with urllib.request.urlopen(url, timeout=30) as response:
                assert orjson.loads(response.read())["data"]
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as response:
                assert response.status == 200 and b"_dash-config" in response.read()
        finally:
            proc.terminate()
            proc.wait(timeout=20)


@pytest.mark.parametrize(
    "query",
    [
        "kappa=40&omega=-10",
        "kappa=4%30&omega=-10",
        "kappa=40&kappa=5%30",  # the first value counts
        "kappa=ab%63",  # refused: the same sentence
        "nosu%63h=1",
        "%20",
        "kappa=%ff%fe",  # not UTF-8: shown as werkzeug shows it
        "labels=false&scene=tow%65r&&count=",
        "scene=tower+&labels=false",  # '+' is a space
        "scene=tower;labels=false",  # ';' separates nothing
    ],
)
def test_the_frame_fast_path_answers_as_the_flask_route(client, query):
    """A frame request is answered before Flask (``FramePath``), escapes decoded as
    Flask decodes them; the same request through Flask's own route answers alike."""
    from werkzeug.test import Client

    from photogeom.lab.app._security import LabGuard
    from photogeom.lab.app.server import FRAMES, FramePath, frame_query

    assert frame_query(query) is not None
    fast_path = client.application.wsgi_app.app
    assert isinstance(fast_path, FramePath)
    flask_only = Client(LabGuard(fast_path.app))  # the same app without the fast path
    for cached in (False, True):
        FRAMES.clear()
        fast = client.get(f"/api/frame/labdemo?{query}")
        if not cached:
            FRAMES.clear()
        slow = flask_only.get(f"/api/frame/labdemo?{query}")
        assert fast.status_code == slow.status_code
        assert fast.data == slow.data
        for header in ("Content-Type", "Content-Length", "Cache-Control", "ETag"):
            assert fast.headers.get(header) == slow.headers.get(header), header
        assert fast.headers.get("X-Frame-Options") == slow.headers.get("X-Frame-Options")
    assert client.head(f"/api/frame/labdemo?{query}").status_code == fast.status_code


def test_the_frame_fast_path_keeps_the_guard_and_unknown_sheets(client):
    r = client.get("/api/frame/nosuch?a=1")
    assert r.status_code == 400 and "nosuch" in orjson.loads(r.data)["error"]
    assert client.get("/api/frame/labdemo?a=1", headers={"Host": "evil.example"}).status_code == 403
    assert client.post("/api/frame/labdemo?a=1").status_code == 405
    assert client.get("/api/frame/labdemo/x?a=1").status_code == 404
