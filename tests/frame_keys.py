"""What lab.js compares between two frames to move one instead of drawing it anew
(``traceShape``, ``layoutKey``, ``MOVING`` in assets/lab.js), and the frames of a held key:
shared by the frame-structure tests."""

from __future__ import annotations

import json
from typing import Any

from photogeom.lab.app.server import draw_frame

#: Where lab.js compares images one by one instead of in the layout's key.
IMAGE_PLACE = ("source", "x", "y", "sizex", "sizey")
#: What lab.js's direct path moves of a trace without working the trace out again.
MOVING = ("x", "y", "hovertext")


def walk(sheet: Any, name: str, steps: int, **fixed: str) -> list[tuple[float, dict[str, Any]]]:
    """The server's frames of ``sheet`` for ``steps`` presses of Q on ``name`` from its
    value in ``fixed`` (else its default), as the lab steps it (wrapping or clamped at the
    domain's ends): (value, frame) pairs."""
    parameter = sheet.parameter(name)
    value = float(fixed.pop(name, parameter.default))
    out = []
    for _ in range(steps):
        value = parameter.step(value, 1.0)
        out.append((value, json.loads(draw_frame(sheet, {**fixed, name: repr(value)}))))
    return out


def trace_shape(t: dict[str, Any]) -> tuple[Any, ...]:
    """lab.js's traceShape: what must stay for a trace to be moved, not drawn anew."""
    return (
        t.get("type"),
        t.get("mode"),
        t.get("xaxis"),
        t.get("yaxis"),
        t.get("fill", ""),
        tuple(t),
        tuple(t.get("marker") or {}),
        tuple(t.get("line") or {}),
        tuple(t.get("textfont") or {}),
    )


def layout_key(layout: dict[str, Any]) -> dict[str, Any]:
    """lab.js's layoutKey: the layout without the annotations' texts and the images'
    places."""
    key = dict(layout)
    key["annotations"] = [
        {k: v for k, v in a.items() if k != "text"} for a in layout.get("annotations", [])
    ]
    key["images"] = [
        {k: v for k, v in a.items() if k not in IMAGE_PLACE} for a in layout.get("images", [])
    ]
    return key
