"""Every Dash callback of the lab, called with hostile values (issue 15, defect 9: photo
mode "foo", corners "abc", NaN relayout data, a non-numeric click and a bad store on save
answered 500).

The callbacks are found through the app's callback map and called directly, inside a
callback context whose triggering input Hypothesis chooses, with JSON-like values: None,
strings, numbers (NaN, infinities, subnormals), lists, dicts, nested. Nothing may raise,
and the result has the shape of the callback's outputs. ``PHOTOGEOM_FUZZ_EXAMPLES`` raises
the number of examples (``make fuzz``).
"""

from __future__ import annotations

import base64
import contextvars
import io
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from dash._callback_context import context_value  # no public way to set a callback context
from dash._utils import AttributeDict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from photogeom.lab.app import create_app
from photogeom.lab.app import photo as ph

EXAMPLES = int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 25))
APP = create_app()


def _callbacks() -> dict[str, dict[str, Any]]:
    out = {}
    for key, spec in APP.callback_map.items():
        fn = spec["callback"]
        out[key] = {
            "function": getattr(fn, "__wrapped__", fn),
            "inputs": [f"{i['id']}.{i['property']}" for i in spec["inputs"]],
            "states": [f"{s['id']}.{s['property']}" for s in spec.get("state", [])],
            "outputs": len(key.strip(".").split("...")) if key.startswith("..") else 1,
        }
    return out


CALLBACKS = _callbacks()


def call(fn: Callable[..., Any], trigger: str, args: list[Any]) -> Any:
    def run() -> Any:
        context_value.set(AttributeDict(triggered_inputs=[{"prop_id": trigger, "value": None}]))
        return fn(*args)

    return contextvars.copy_context().run(run)


def image_url(fmt: str, mime: str, size: tuple[int, int] = (40, 30)) -> str:
    buf = io.BytesIO()
    Image.new("RGB", size, (10, 200, 30)).save(buf, format=fmt)
    return f"data:{mime};base64," + base64.b64encode(buf.getvalue()).decode()


HOSTILE_TEXT = [
    "foo",
    "abc",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e-310",
    "1e400",
    "٥",
    "５",
    "1_0",
    "TRUE ",
    "",
    " ",
    "x" * 5000,
    "1 2; 3 4; 5 6",
    "1 2; 3 4; 5 6; nan 8",
    "/photo",
    "/nonsense/../x",
    "?view_kappa=1e999&_sel=zzz",
    "data:image/png;base64,@@@@",
    "data:text/plain;base64," + base64.b64encode(b"hello").decode(),
    "data:image/svg+xml;base64," + base64.b64encode(b"<svg xmlns='x'></svg>").decode(),
    "data:application/json;base64," + base64.b64encode(b'{"sheet": 1, "values": []}').decode(),
]
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.text(max_size=20),
    st.sampled_from(HOSTILE_TEXT),
)
json_like = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=12,
)
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(), scalars)
# shapes the page itself sends, with hostile values inside
relayout = st.dictionaries(
    st.sampled_from([f"shapes[{i}].{k}" for i in range(4) for k in ("x0", "x1", "y0", "y1")]),
    numbers,
    max_size=8,
)
click = st.fixed_dictionaries(
    {"points": st.lists(st.dictionaries(st.sampled_from(["x", "y"]), numbers), max_size=2)}
)
store = st.fixed_dictionaries(
    {},
    optional={
        "key": st.one_of(st.sampled_from(["motorcycle", "chessboard", "0" * 16]), json_like),
        "corners": st.one_of(
            st.lists(st.lists(numbers, min_size=2, max_size=2), min_size=4, max_size=4), json_like
        ),
        "focal": numbers,
        "pp": st.one_of(st.lists(numbers, min_size=2, max_size=2), json_like),
        "sigma": numbers,
        "mode": st.one_of(st.sampled_from(["estimate", "calibrated", "foo"]), json_like),
    },
)
uploads = st.sampled_from(
    [
        image_url("PNG", "image/png"),
        image_url("JPEG", "image/jpeg"),
        image_url("WEBP", "image/webp"),
        image_url("GIF", "image/gif"),
        image_url("PNG", "image/png", (8, 8)),
    ]
)
PROP_STRATEGIES = {
    "pgp-graph.relayoutData": st.one_of(relayout, json_like),
    "pgp-graph.clickData": st.one_of(click, json_like),
    "pgp-upload.contents": st.one_of(uploads, json_like),
    "pgp-store.data": st.one_of(store, json_like),
    "pg-upload.contents": json_like,
}


def value_for(prop: str) -> st.SearchStrategy[Any]:
    return PROP_STRATEGIES.get(prop, json_like)


def check_result(result: Any, n_outputs: int) -> None:
    if n_outputs > 1:
        assert isinstance(result, tuple | list) and len(result) == n_outputs, result
    for part in result if n_outputs > 1 else [result]:
        if isinstance(part, str) and not part.startswith("data:"):
            assert "Traceback" not in part and len(part) <= 2000, part[:300]


@pytest.mark.parametrize("key", list(CALLBACKS), ids=lambda k: k.strip(".").split(".")[0])
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    derandomize=True,
)
@given(data=st.data())
def test_callback_survives_hostile_values(key: str, data: st.DataObject) -> None:
    spec = CALLBACKS[key]
    trigger = data.draw(st.sampled_from(spec["inputs"]), label="trigger")
    args = [data.draw(value_for(p), label=p) for p in spec["inputs"] + spec["states"]]
    check_result(call(spec["function"], trigger, args), spec["outputs"])


def test_the_hostile_payloads_of_the_issue() -> None:
    (key,) = [k for k in CALLBACKS if "pgp-store.data" in k]
    update = CALLBACKS[key]["function"]
    good = {"key": "motorcycle", "corners": [list(c) for c in ph.DEFAULT_CORNERS]}
    base = [
        None,
        None,
        None,
        None,
        None,
        None,
        "estimate",
        "994.978",
        "311.193 254.877",
        "1",
        None,
        good,
    ]

    def run(trigger: str, **changes: Any) -> tuple[Any, ...]:
        args = list(base)
        names = [
            "relayout",
            "click",
            "contents",
            "reset",
            "sample",
            "corners",
            "mode",
            "focal",
            "pp",
            "sigma",
            "filename",
            "store",
        ]
        for name, value in changes.items():
            args[names.index(name)] = value
        out = call(update, trigger, args)
        assert len(out) == 11
        return out

    out = run("pgp-mode.value", mode="foo")
    assert "focal length used: unknown choice 'foo'" in out[4] and "pg-visible" in out[5]
    out = run("pgp-corners.value", corners="abc")
    assert out[4].startswith("corners: expected four pairs")
    nan = float("nan")
    out = run(
        "pgp-graph.relayoutData", relayout={f"shapes[0].{k}": nan for k in ("x0", "x1", "y0", "y1")}
    )
    assert "P1 was not moved" in out[4]
    out = run("pgp-graph.clickData", click={"points": [{"x": "left", "y": 3}]})
    assert "click" in out[4] and out[0]["corners"] == good["corners"]
    out = run("pgp-sigma.value", sigma="1e-310")
    assert "sigma of the corners: expected a number of pixels from" in out[4]
    out = run("pgp-focal.value", focal="٥")
    assert "calibrated focal length" in out[4]
    out = run("pgp-pp.value", store={"key": ["x"], "corners": "abc"})
    assert "could not be read" in out[4] or "are not four" in out[4]
    for name, url in (
        ("notes.txt", HOSTILE_TEXT[-3]),
        ("logo.svg", HOSTILE_TEXT[-2]),
        ("p.webp", image_url("WEBP", "image/webp")),
    ):
        out = run("pgp-upload.contents", contents=url, filename=name)
        assert out[4].startswith(f"Could not load {name}:") and len(out[4].split(".")[0]) <= 200
    # save with a bad store: a message, no download
    (save_key,) = [k for k in CALLBACKS if k.startswith("..pgp-download.data")]
    save = CALLBACKS[save_key]["function"]
    for bad in ({"sigma": "abc", "key": "motorcycle"}, "garbage", {"corners": [[nan, 1]] * 4}):
        result = call(save, "pgp-save-json.n_clicks", [1, None, bad])
        assert len(result) == 4 and "Nothing was saved" in result[1], result
    ok = call(save, "pgp-save-json.n_clicks", [1, None, good])
    assert isinstance(ok[0], dict) and ok[0]["filename"] == "photogeom-photo.json"
    assert np.isfinite(good["corners"]).all()
