"""Every Dash callback of the lab, called with hostile values (issue 15, defect 9). The
photo tool has no Dash callback (it posts to /api/photo/*: tests/lab/app/test_photo_api*.py
fuzz those).

The callbacks are found through the app's callback map and called directly, inside a
callback context whose triggering input Hypothesis chooses, with JSON-like values: None,
strings, numbers (NaN, infinities, subnormals), lists, dicts, nested. Nothing may raise,
and the result has the shape of the callback's outputs. ``PHOTOGEOM_FUZZ_EXAMPLES`` raises
the number of examples (``make fuzz``).
"""

from __future__ import annotations

import base64
import contextvars
import os
from collections.abc import Callable
from typing import Any

import pytest
from dash._callback_context import context_value  # no public way to set a callback context
from dash._utils import AttributeDict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from photogeom.lab.app import create_app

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
PROP_STRATEGIES = {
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
