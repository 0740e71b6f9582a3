"""A small sheet for the lab's tests, with every kind of parameter and panel.

It lives in the tests (not in ``photogeom.lab.sheets``), so the tests of the app do not depend
on the geometry of the real sheets; :func:`registry_with_demo` adds it to the registry.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import photogeom.lab.sheets as registry
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError
from photogeom.lab.drawing import (
    Drawing,
    Label,
    Panel,
    Points,
    Polyline,
    Raster,
    Style,
    Table,
    join_polylines,
)
from photogeom.lab.sheets import Parameter, ParamValue, Sheet

#: Where the browser tests put their screenshots.
SHOTS = Path("/tmp/photogeom-shots")

#: The drawn plot of a lab page, there once the figure is on screen.
GRAPH = "#pg-graph .js-plotly-plot .main-svg"


def open_sheet(page: Any, base: str, path: str, sheet: str) -> None:
    """Go to ``path`` and wait until lab.js has taken over the page of ``sheet``."""
    page.goto(base + path)
    page.wait_for_selector(GRAPH, timeout=30_000)
    page.wait_for_function(
        "name => window.pgLab && window.pgLab.sheet === name && window.Plotly", arg=sheet
    )


def settle(page: Any, timeout_ms: int = 20_000) -> None:
    """Wait until no frame is asked for or in flight and no key is held."""
    page.wait_for_function(
        "!window.pgLab.inflight && !window.pgLab.dirty && !window.pgLab.hold", timeout=timeout_ms
    )


def open_photo_tool(page: Any, base: str) -> None:
    """Open the photo tool (/photo) and wait until its default measurement is solved and
    drawn."""
    page.goto(base + "/photo")
    page.wait_for_function(
        "window.pgPhoto && window.pgPhoto.photo && window.pgPhoto.drawnVersion > 0",
        timeout=30_000,
    )
    settle_photo(page)


def settle_photo(page: Any) -> None:
    """Wait until the photo tool's newest edit is solved and drawn (nothing in flight, no
    drag going on)."""
    page.wait_for_function(
        "(() => { const P = window.pgPhoto;"
        " return !P.inflight && P.drawnVersion === P.version && !P.drag; })()",
        timeout=20_000,
    )


def lab(page: Any, expr: str) -> Any:
    """Evaluate ``expr`` in the page with ``S`` bound to lab.js's state (window.pgLab)."""
    return page.evaluate(f"(() => {{ const S = window.pgLab; return {expr}; }})()")


_BOX = np.array(
    [[x, y, z] for x in (-15.0, 0.0, 15.0) for y in (-15.0, 0.0, 15.0) for z in (0.0, 20.0)]
)


def _edges() -> list[tuple[int, int]]:
    edges = []
    for i in range(len(_BOX)):
        for j in range(i + 1, len(_BOX)):
            if np.isclose(np.abs(_BOX[i] - _BOX[j]).sum(), 15.0) or (
                np.isclose(np.abs(_BOX[i] - _BOX[j]).sum(), 20.0)
                and np.isclose(_BOX[i, 2] + _BOX[j, 2], 20.0)
            ):
                edges.append((i, j))
    return edges


EDGES = _edges()
RASTER = (np.add.outer(np.arange(32), np.arange(48)) * 2).astype(np.uint8)


def draw_demo(p: Mapping[str, ParamValue]) -> Drawing:
    distance = float(p["distance"])  # type: ignore[arg-type]
    if distance < 20.0:
        raise DegenerateConfigurationError(
            f"the view point is inside the object at a distance of {distance:g} m"
        )
    kappa, omega = math.radians(float(p["kappa"])), math.radians(float(p["omega"]))  # type: ignore[arg-type]
    rot = matrix_from_opk(np.array([omega, 0.0, kappa]))
    pts = _BOX if p["scene"] == "box" else _BOX * np.array([1.0, 0.5, 1.5])
    cam = pts @ rot  # object -> view frame
    depth = distance - cam[:, 1]
    xy = np.stack([cam[:, 0], cam[:, 2]], axis=1) * (distance / depth)[:, None]
    lines = join_polylines([xy[[i, j]] for i, j in EDGES])
    items: list = [
        Polyline(lines, Style(color="#1f4e79", width=2.0), name="box"),
        Points(xy, Style(color="#d62728", marker="circle", size=6.0, width=0.0), name="corners"),
    ]
    if p["labels"]:
        items.append(Label((float(xy[0, 0]), float(xy[0, 1])), "P1"))
    plan = join_polylines([_BOX[[i, j], :2] for i, j in EDGES if _BOX[i, 2] == _BOX[j, 2] == 0])
    return Drawing(
        title=f"Lab demo, κ = {float(p['kappa']):g}°",
        caption=f"A box seen from {distance:g} m; κ turns it, ω inclines it.",
        panels=(
            Panel("overview", "Overview", "overview", tuple(items), frame=False),
            Panel(
                "plan",
                "Plan",
                "map",
                (Raster(RASTER, (-24.0, 24.0, -16.0, 16.0), opacity=0.5), Polyline(plan)),
                x_label="X [m]",
                y_label="Y [m]",
            ),
            Panel(
                "readout",
                "Read-out",
                "readout",
                (
                    Table(
                        ("quantity", "value"),
                        (("kappa", f"{float(p['kappa']):.3f}°"), ("D", f"{distance:.1f} m")),
                        title="Parameters",
                    ),
                ),
            ),
        ),
    )


DEMO = Sheet(
    name="labdemo",
    title="Lab demo",
    summary="A box of 3 x 3 x 2 points turned by kappa and inclined by omega.",
    parameters=(
        Parameter("kappa", "κ (kappa)", 30.0, "deg", 0.0, 360.0, 1.0, group="View", wrap=True),
        Parameter("omega", "ω (omega)", -20.0, "deg", -90.0, 90.0, 1.0, group="View"),
        Parameter("distance", "D", 80.0, "m", 1.0, math.inf, 5.0, group="View"),
        Parameter("count", "points", 9.0, "", 1.0, 99.0, 1.0, kind="int", group="Scene"),
        Parameter("scene", "object", "box", kind="choice", choices=("box", "tower"), group="Scene"),
        Parameter("labels", "labels", True, kind="bool", group="Scene"),
    ),
    draw_function=draw_demo,
    order=999,
)


def sheets_with_demo() -> tuple[Sheet, ...]:
    real = registry.all_sheets()
    return (*real, DEMO) if all(s.name != DEMO.name for s in real) else real


@contextmanager
def registry_with_demo() -> Iterator[None]:
    """Within this block the registry lists the real sheets and the demo sheet."""
    sheets = sheets_with_demo()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(registry, "all_sheets", lambda: sheets)
        yield
