"""The photo tool's page as the server builds it (no browser): one element for the script,
the upload limit on it, the endpoints registered, no Dash callback of the page left, and the
script and style sheet scoped to the tool so that the sheets' pages are not touched."""

from __future__ import annotations

import re
from pathlib import Path

from dash import Dash

from photogeom.lab.app import create_app
from photogeom.lab.app.photo import MAX_UPLOAD_BYTES, menu_link, page, register

ASSETS = Path(__file__).parents[3] / "src" / "photogeom" / "lab" / "app" / "assets"


def test_the_page_is_one_element_for_the_script_with_the_upload_limit() -> None:
    root = page()
    assert root.id == "pgp-root"
    (app,) = [c for c in root.children if getattr(c, "id", None) == "pgm-app"]
    assert app.to_plotly_json()["props"]["data-pgm-max-bytes"] == str(MAX_UPLOAD_BYTES)
    assert getattr(app, "children", None) is None  # the script owns its contents
    assert menu_link(False).href == "/photo"


def test_the_endpoints_are_registered_and_the_page_has_no_dash_callback() -> None:
    dash_app = Dash(__name__)
    register(dash_app)
    rules = {(r.rule, m) for r in dash_app.server.url_map.iter_rules() for m in r.methods}
    for rule, method in [
        ("/api/photo/<key>", "GET"),
        ("/api/photo/solve", "POST"),
        ("/api/photo/examples", "GET"),
        ("/api/photo/upload", "POST"),
        ("/api/photo/export/<fmt>", "POST"),
    ]:
        assert (rule, method) in rules, rule
    assert not dash_app.callback_map
    lab = create_app()
    assert not [k for k in lab.callback_map if "pgp-" in k or "pgm-" in k]


def test_the_photo_page_is_served_and_its_photo_is_there() -> None:
    client = create_app().server.test_client()
    assert client.get("/photo").status_code == 200
    examples = client.get("/api/photo/examples").get_json()
    assert [e["key"] for e in examples][:2] == ["scene", "motorcycle"]
    for e in examples:
        r = client.get(f"/api/photo/{e['key']}")
        assert r.status_code == 200 and r.mimetype.startswith("image/")
    r = client.get("/api/photo/nothing-here")
    assert r.status_code == 404 and "load it again" in r.get_json()["error"]


def test_the_scripts_parts_are_served_the_core_first_and_each_registers() -> None:
    html = create_app().server.test_client().get("/photo").get_data(as_text=True)
    served = re.findall(r'src="/assets/(photo[\w]*\.js)', html)
    parts = sorted(p.name for p in ASSETS.glob("photo_*.js"))
    assert served == ["photo.js", *parts], served
    core = (ASSETS / "photo.js").read_text(encoding="utf-8")
    (listed,) = re.findall(r"var PARTS = \[([^\]]*)\]", core)
    names = [n.strip().strip('"') for n in listed.split(",")]
    assert names == [p.removeprefix("photo_").removesuffix(".js") for p in parts]
    for name in names:
        js = (ASSETS / f"photo_{name}.js").read_text(encoding="utf-8")
        assert f'T.add("{name}", {{' in js, name
        assert js.rstrip().endswith("})(window.pgPhoto, window.pgPhotoTool);"), name


def test_the_script_and_the_style_sheet_act_only_on_the_tool() -> None:
    core = (ASSETS / "photo.js").read_text(encoding="utf-8")
    keys = (ASSETS / "photo_pointer.js").read_text(encoding="utf-8")
    # the script starts only on #pgm-app, and its document-wide key handler checks it
    assert 'el("pgm-app")' in core and "if (!live()) { return; }" in keys
    css = (ASSETS / "photo.css").read_text(encoding="utf-8")
    selectors = [
        s.strip()
        for block in re.findall(r"([^{}@]+)\{[^{}]*\}", re.sub(r"/\*.*?\*/", "", css, flags=re.S))
        for s in block.split(",")
    ]
    assert selectors and all(
        s.startswith((".pgm-", "body:has(.pgm-app)", ".pgp-page:has(.pgm-app)")) for s in selectors
    ), [s for s in selectors if not s.startswith(".pgm-")]
    assert "prefers-color-scheme: dark" in css
