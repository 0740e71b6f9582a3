"""The orbit sheet keeps its frames' structure while a key is held (lab.js's direct path).

Over a whole revolution of the satellite (position at time zero, 72 steps of 5 deg) the
satellite and the sub-satellite point go behind the globe and come back: their traces stay
(a hidden point is a gap), and the time label changes side only (its textposition's
horizontal part, which lab.js draws as the text's text-anchor).
"""

from __future__ import annotations

import itertools
import re
from typing import Any

from frame_keys import MOVING, layout_key, trace_shape, walk
from photogeom.lab.sheets import get_sheet

SIDE = re.compile(r"^(top|middle|bottom) (left|center|right)$")


def revolution(name: str = "position0", steps: int = 72) -> list[dict[str, Any]]:
    """The server's frames of ``steps`` presses of Q on ``name`` from its default."""
    return [frame for _, frame in walk(get_sheet("orbit"), name, steps)]


def heights(positions: Any) -> list[str]:
    """The vertical parts ("top", "middle", "bottom") of labels' textpositions."""
    return [SIDE.match(p)[1] for p in positions]  # type: ignore[index]


def test_a_revolution_keeps_the_traces_and_the_layout() -> None:
    frames = revolution()
    shapes = {tuple(trace_shape(t) for t in f["data"]) for f in frames}
    assert len(shapes) == 1
    assert all(layout_key(f["layout"]) == layout_key(frames[0]["layout"]) for f in frames)


def test_the_points_behind_the_globe_are_gaps_and_the_label_only_changes_side() -> None:
    frames = revolution()
    names = [t.get("name") for t in frames[0]["data"]]
    behind = names.index("satellite (behind)")
    shown = [f["data"][behind]["x"] != [None] for f in frames]
    assert any(shown) and not all(shown)  # the satellite goes behind the globe and back
    sides = set()
    for a, b in itertools.pairwise(frames):
        for ta, tb in zip(a["data"], b["data"], strict=True):
            changed = {k for k in tb if k not in MOVING and ta.get(k) != tb.get(k)}
            assert changed <= {"textposition"}, (tb.get("name"), changed)
            if changed:
                assert tb["mode"] == "text"
                assert heights(ta["textposition"]) == heights(tb["textposition"])
                sides.add(tb["textposition"][0])
    assert len(sides) >= 2  # the label did change side
