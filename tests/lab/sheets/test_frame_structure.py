"""While a key is held, a sheet's frames keep their structure where the picture allows it.

The lab's browser code (assets/lab.js, ``redraw``) moves only the traces that changed,
by Plotly.animate, when a frame's layout and the shape of each of its traces equal the
last frame's (annotation texts and the places of images aside); anything else goes
through a full Plotly.react. These tests build the same key from the server's frames
(:func:`photogeom.lab.app.server.draw_frame`) and check that a held key keeps it: the
same traces (their number, types and attributes) and the same axes.
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from frame_keys import layout_key, trace_shape
from photogeom.lab.app.server import draw_frame
from photogeom.lab.sheets import get_sheet


def held_frames(sheet_name: str, name: str, frames: int, **fixed: str) -> list[Any]:
    """The frames of ``frames`` presses of Q on parameter ``name`` from its default."""
    sheet = get_sheet(sheet_name)
    parameter = sheet.parameter(name)
    value, out = parameter.default, []
    for _ in range(frames):
        value = parameter.step(float(value), 1.0)  # type: ignore[arg-type]
        out.append(json.loads(draw_frame(sheet, {**fixed, name: repr(value)})))
    return out


def structure_changes(frames: list[Any]) -> list[str]:
    """What differs between consecutive frames in what lab.js compares."""
    changes = []
    for i in range(1, len(frames)):
        a, b = frames[i - 1], frames[i]
        if [trace_shape(t) for t in a["data"]] != [trace_shape(t) for t in b["data"]]:
            changes.append(f"frame {i}: the traces ({len(a['data'])} -> {len(b['data'])})")
        ka, kb = layout_key(a["layout"]), layout_key(b["layout"])
        changes += [f"frame {i}: layout {k}" for k in sorted(ka) if ka[k] != kb.get(k)]
    return changes


@pytest.mark.parametrize(
    ("sheet", "name", "frames", "fixed"),
    [
        ("laser", "step", 40, {}),  # every part of a facet's sweep, the beam on and off
        ("laser", "step", 12, {"beam_offset": "0.2"}),  # the beam passes beside the mirror
        ("parallelogram", "cam_tilt", 12, {}),
        ("parallelogram", "seed", 12, {}),  # new noise: the cloud and the bars move
        ("parallelogram", "pg_angle", 12, {}),  # off the rectangle: c from the known ratio
        ("parallelogram", "cam_roll", 12, {}),
        ("parallelogram", "view_kappa", 12, {}),
    ],
)
def test_a_held_key_keeps_the_frame_structure(
    sheet: str, name: str, frames: int, fixed: dict[str, str]
) -> None:
    assert structure_changes(held_frames(sheet, name, frames, **fixed)) == []


def test_the_check_sees_a_change_of_structure() -> None:
    """The key is able to fail: the noise switched on adds the Monte Carlo's cloud."""
    sheet = get_sheet("parallelogram")
    quiet, noisy = (json.loads(draw_frame(sheet, {"sigma": s})) for s in ("0", "0.5"))
    assert structure_changes([quiet, noisy])


def test_the_parallelogram_axes_follow_a_large_change_of_spread() -> None:
    """The ranges are steps of a ladder, not fixed: ten times the noise, ten times the axes."""
    sheet = get_sheet("parallelogram")
    ranges = [
        json.loads(draw_frame(sheet, {"sigma": s}))["layout"]["xaxis4"]["range"]
        for s in ("0.5", "5")
    ]
    assert ranges[1][1] == pytest.approx(10 * ranges[0][1])
