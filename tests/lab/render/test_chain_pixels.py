"""The chained lines of the lab's frames (``simplify.chain_parts``) look the same in
Chromium as the same frames with every part drawn on its own.

Each sheet's frame is drawn twice by ``Plotly.react`` in the lab's page, chained and not,
and the two screenshots are compared: every inked pixel of one must lie within one pixel
of an inked pixel of the other (the simplification of a chained line may keep other
vertices, within a quarter pixel, so antialiased edges may move by a pixel; a join drawn
where no line was would leave ink far from any). The chained frame must really have
fewer parts, or the test would compare a frame with itself.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import orjson
import pytest
from PIL import Image

from lab_support import SHOTS, open_sheet
from photogeom.lab.render import _plotly_memo
from photogeom.lab.render.plotly import frame_payload
from photogeom.lab.sheets import get_sheet

pytestmark = pytest.mark.browser

CASES = [
    ("cameras", {"view_kappa": 40.0, "cam1_omega": 3.0}),
    ("pushbroom", {"view_kappa": -40.0, "f_domega": 0.3}),
    ("restitution", {}),
]


def frame(sheet: str, values: dict[str, float], chained: bool) -> dict[str, Any]:
    """The frame, with its lines chained or every part on its own (no chaining, and a
    memo of its own: the lab's keeps the chained lines of frozen arrays)."""
    drawing = get_sheet(sheet).draw(get_sheet(sheet).resolve(values))
    with pytest.MonkeyPatch.context() as patch:
        # chaining is off in the lab's frames (CHAIN_MIN_BREAKS None), on here at 16 breaks
        patch.setattr(_plotly_memo, "CHAIN_MIN_BREAKS", 16 if chained else None)
        patch.setattr(_plotly_memo, "LEAN", _plotly_memo.FrozenMemo())
        return orjson.loads(frame_payload(drawing))


def parts(data: list[dict[str, Any]]) -> int:
    """The line parts of a frame's traces (a part: a run of vertices between gaps)."""
    count = 0
    for trace in data:
        if trace.get("mode") == "lines":
            x = [v is not None for v in trace["x"]]
            count += sum(1 for k, ink in enumerate(x) if ink and (k == 0 or not x[k - 1]))
    return count


def shot(page: Any, fig: dict[str, Any]) -> np.ndarray:
    page.evaluate(
        """async (fig) => {
          const gd = document.querySelector('#pg-graph .js-plotly-plot');
          await Plotly.react(gd, fig.data, fig.layout);
        }""",
        {"data": fig["data"], "layout": fig["layout"]},
    )
    png = page.locator("#pg-graph .js-plotly-plot").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def stray(a: np.ndarray, b: np.ndarray) -> int:
    """Inked pixels of ``a`` with no inked pixel of ``b`` in their 3 x 3 neighbourhood."""
    near = np.zeros_like(b)
    padded = np.pad(b, 1)
    for dy in range(3):
        for dx in range(3):
            near |= padded[dy : dy + b.shape[0], dx : dx + b.shape[1]]
    return int((a & ~near).sum())


@pytest.mark.parametrize(("sheet", "values"), CASES, ids=[c[0] for c in CASES])
def test_chained_lines_look_the_same(lab_server, page, sheet, values):
    chained, apart = frame(sheet, values, True), frame(sheet, values, False)
    assert parts(chained["data"]) <= parts(apart["data"]) - 50  # grids chained
    open_sheet(page, lab_server.url, f"/{sheet}", sheet)
    a, b = shot(page, chained), shot(page, apart)
    assert a.shape == b.shape
    ink_a, ink_b = a.min(axis=2) < 200, b.min(axis=2) < 200
    Image.fromarray(np.hstack([a, b])).save(SHOTS / f"chain_{sheet}.png")
    ink = max(int(ink_a.sum()), 1)
    assert ink > 2000  # the pictures were drawn
    assert stray(ink_a, ink_b) <= 0.002 * ink, (sheet, stray(ink_a, ink_b), ink)
    assert stray(ink_b, ink_a) <= 0.002 * ink, (sheet, stray(ink_b, ink_a), ink)
    assert not page.console_errors
