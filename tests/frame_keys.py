"""What lab.js compares between two frames to move one instead of drawing it anew
(``traceShape``, ``layoutKey`` in assets/lab.js): shared by the frame-structure tests."""

from __future__ import annotations

from typing import Any

#: Where lab.js compares images one by one instead of in the layout's key.
IMAGE_PLACE = ("source", "x", "y", "sizex", "sizey")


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
