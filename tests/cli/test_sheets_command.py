"""``photogeom sheets``: every sheet with its parameters, as tables or JSON."""

import json

import photogeom.lab.sheets as registry
from photogeom.cli import main
from photogeom.lab.sheets import all_sheets


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_sheets_lists_every_sheet_with_parameters(capsys):
    code, out, _ = run(capsys, "sheets")
    assert code == 0
    for sheet in all_sheets():
        assert f"{sheet.name}: {sheet.title}" in out
    assert "view_kappa" in out and "-180 .. 180 (wraps)" in out
    assert "name" in out and "increment" in out


def test_sheets_json(capsys):
    code, out, _ = run(capsys, "sheets", "--json")
    assert code == 0
    data = json.loads(out)
    names = [s["name"] for s in data]
    # the registry as the command sees it (the browser fixtures add a demo sheet meanwhile)
    assert names == [s.name for s in registry.all_sheets()]
    persp = data[names.index("perspective")]
    kappa = next(p for p in persp["parameters"] if p["name"] == "view_kappa")
    assert kappa == {
        **kappa,
        "unit": "deg",
        "default": 30.0,
        "minimum": -180.0,
        "maximum": 180.0,
        "increment": 5.0,
        "wrap": True,
    }
    scene = next(p for p in persp["parameters"] if p["name"] == "scene")
    assert scene["kind"] == "choice" and "dem" in scene["choices"]
