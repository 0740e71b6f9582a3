"""The photo page's segment section: draw segments along edges of a rectangle's two
directions on the rendered scene (or any photo shown), and see the camera solved live.

Drag on the photo to draw a segment (Plotly's line drawing) in the direction chosen;
drag a segment's end to move it; select one and press the eraser of the mode bar to
delete it. Every edit solves the camera again (:func:`._photo_lines.solve_segments`).
"""

from __future__ import annotations

import math
from typing import Any

import orjson
from dash import Dash, Input, Output, State, ctx, dcc, html, no_update

from photogeom.errors import InputError
from photogeom.lab.app._photo_lines import (
    SegmentAnalysis,
    camera_problem,
    check_segment_list,
    solve_segments,
)
from photogeom.lab.app._photo_scene import ground_segments, scene_photo, scene_truth
from photogeom.lab.app._photo_segments_figure import COLOURS, segments_figure
from photogeom.lab.app._photo_sources import PHOTOS, Photo
from photogeom.lab.sheets.base import as_number

__all__ = ["default_segments", "register_segments", "segments_section"]

SIGMA_RANGE = (1e-3, 100.0)
SEGMENT_GRAPH_CONFIG: Any = {
    "displaylogo": False,
    "scrollZoom": True,
    "edits": {"shapePosition": True},
    "modeBarButtonsToAdd": ["drawline", "eraseshape"],
    "modeBarButtonsToRemove": ["select2d", "lasso2d", "autoScale2d"],
}
_DIRECTION_OF_COLOUR = {c: d for d, c in COLOURS.items() if d in (1, 2)}


def default_segments() -> list[dict[str, Any]]:
    """The starting measurement: the paved rectangle's four sides on the rendered scene.

    Examples
    --------
    >>> from photogeom.lab.app._photo_segments import default_segments
    >>> [s["direction"] for s in default_segments()]
    [1, 1, 2, 2]
    """
    return [
        {"direction": int(key[-1]), "uv": list(uv)}
        for key, value in ground_segments().items()
        for uv in value
    ]


def _table(rows: list[tuple[str, str, str]]) -> html.Table:
    return html.Table(
        [
            html.Thead(html.Tr([html.Th("quantity"), html.Th("estimate"), html.Th("truth")])),
            html.Tbody([html.Tr([html.Td(c) for c in row]) for row in rows]),
        ],
        className="pg-table",
        id="pgp-seg-table",
    )


def _analyse(photo: Photo, segments: list[dict[str, Any]], sigma: float) -> SegmentAnalysis:
    truth = scene_truth() if photo.key == "scene" else None
    return solve_segments(
        segments,
        principal_point=photo.principal_point,
        image_size=photo.size,
        sigma=sigma,
        truth=truth,
    )


def segments_section() -> html.Section:
    """The section in its starting state (the rendered scene, the default segments).

    Examples
    --------
    >>> from photogeom.lab.app._photo_segments import segments_section
    >>> segments_section().id
    'pgp-seg-section'
    """
    photo, segs, sigma = scene_photo(), default_segments(), 0.5
    an = _analyse(photo, segs, sigma)
    return html.Section(
        id="pgp-seg-section",
        className="pgp-seg-section",
        children=[
            html.H2("Match the camera from segments along edges", className="pg-title"),
            html.P(
                "Drag along an edge to draw a segment of the direction chosen (red: "
                "direction 1, green: direction 2, perpendicular to it in the same plane); "
                "drag a segment's end to move it; select one and use the eraser to delete "
                "it. Two or more segments per direction give the vanishing points, the "
                "focal length from the right angle and the rotation (van den Heuvel 1997, "
                "coplanar parallel lines); a third tests them. The photo is rendered by a "
                "known camera: its truth stands beside the estimate.",
                className="pg-summary",
            ),
            dcc.Store(id="pgp-seg-store", data={"key": photo.key, "segments": segs}),
            html.Div(
                [
                    dcc.RadioItems(
                        id="pgp-seg-direction",
                        value=1,
                        inline=True,
                        options=[
                            {"label": "direction 1 (red)", "value": 1},
                            {"label": "direction 2 (green)", "value": 2},
                        ],
                    ),
                    html.Button("Clear segments", id="pgp-seg-clear", className="pg-button"),
                    html.Button("Default segments", id="pgp-seg-default", className="pg-button"),
                    html.Button(
                        "Save measurement (orient JSON)", id="pgp-seg-save", className="pg-button"
                    ),
                    dcc.Download(id="pgp-seg-download"),
                    html.Label("sigma of an endpoint (px)", htmlFor="pgp-seg-sigma"),
                    dcc.Input(
                        id="pgp-seg-sigma",
                        type="text",
                        value=f"{sigma:g}",
                        debounce=True,
                        className="pg-input",
                    ),
                ],
                className="pgp-seg-controls",
            ),
            html.Div(an.message, id="pgp-seg-message", role="status", className="pgp-seg-message"),
            dcc.Graph(
                id="pgp-seg-graph",
                figure=segments_figure(photo, segs, an, 1, sigma),
                config=SEGMENT_GRAPH_CONFIG,
            ),
            html.Div(_table(an.rows), id="pgp-seg-readout", className="pg-readouts"),
        ],
    )


def _finite(value: Any) -> float | None:
    try:
        x = as_number(value, "value")
    except InputError:
        return None
    return x if math.isfinite(x) else None


def _from_shapes(shapes: list[Any], direction: int) -> list[dict[str, Any]]:
    """Segments from Plotly's full list of shapes (after a line is drawn or erased):
    the direction from each line's colour (a new line: the direction chosen)."""
    out = []
    for s in shapes:
        if not isinstance(s, dict) or s.get("type") != "line":
            continue
        line = s.get("line")
        colour = line.get("color") if isinstance(line, dict) else None
        d = _DIRECTION_OF_COLOUR.get(colour, direction) if isinstance(colour, str) else direction
        uv = [_finite(s.get(k)) for k in ("x0", "y0", "x1", "y1")]
        if all(x is not None for x in uv):
            out.append({"direction": d, "uv": uv})
    return out


def _edited(relayout: dict[str, Any], segments: list[dict[str, Any]]) -> bool:
    """Apply ``shapes[i].x0``-style moves to the segments; True when one moved."""
    moved = False
    keys = {"x0": 0, "y0": 1, "x1": 2, "y1": 3}
    for i, seg in enumerate(segments):
        for key, k in keys.items():
            x = _finite(relayout.get(f"shapes[{i}].{key}"))
            if x is not None:
                seg["uv"][k] = x
                moved = True
    return moved


def _new_segments(
    trigger: Any, relayout: Any, direction: int, segments: list[dict[str, Any]]
) -> list[dict[str, Any]] | None:
    """The segments after the input that fired, or None when nothing changed."""
    if trigger == "pgp-seg-clear":
        return []
    if trigger == "pgp-seg-default":
        return default_segments()
    if trigger != "pgp-seg-graph" or not isinstance(relayout, dict):
        return segments if trigger in ("pgp-seg-sigma", "pgp-seg-direction") else None
    if isinstance(relayout.get("shapes"), list):
        # Plotly also sends the whole list when nothing changed (a drag starts, a shape is
        # deselected): redrawing then would cut the drag short
        new = _from_shapes(relayout["shapes"], direction)
        return None if new == segments else new
    return segments if _edited(relayout, segments) else None


def _sigma(text: Any, errors: list[str]) -> float:
    x = _finite(text.strip() if isinstance(text, str) else text)
    if x is None or not SIGMA_RANGE[0] <= x <= SIGMA_RANGE[1]:
        errors.append(
            f"sigma of an endpoint: expected a number of pixels from {SIGMA_RANGE[0]:g} to "
            f"{SIGMA_RANGE[1]:g}; 0.5 px is used."
        )
        return 0.5
    return x


def _update(
    relayout: Any, direction: Any, _clear: Any, _default: Any, sigma_text: Any, state: Any
) -> tuple[Any, ...]:
    """An edit -> the store, figure, read-out and message (nothing raises)."""
    errors: list[str] = []
    doc = state if isinstance(state, dict) else {}
    photo = PHOTOS.get(doc.get("key")) or scene_photo()
    try:
        segments = check_segment_list(doc.get("segments", []))
    except InputError as exc:
        errors.append(f"The page's segments could not be read ({exc}); they are cleared.")
        segments = []
    d = direction if direction in (1, 2) and not isinstance(direction, bool) else 1
    new = _new_segments(ctx.triggered_id, relayout, d, segments)
    if new is None and not errors:
        return no_update, no_update, no_update, no_update
    new = segments if new is None else new
    try:
        segments = check_segment_list(new)
    except InputError as exc:
        errors.append(f"That edit was not kept: {exc}.")
    sigma = _sigma(sigma_text, errors)
    an = _analyse(photo, segments, sigma)
    fig = segments_figure(photo, segments, an, d, sigma)
    message = " ".join([*errors, an.message]).strip()
    store = {"key": photo.key, "segments": segments}
    return store, fig, _table(an.rows), message


def _save(_n: Any, sigma_text: Any, state: Any) -> Any:
    """The measurement as the input JSON of ``photogeom orient`` (one camera from the
    lines of a rectangle), for the download; nothing when the state cannot be read."""
    doc = state if isinstance(state, dict) else {}
    photo = PHOTOS.get(doc.get("key")) or scene_photo()
    try:
        segments = check_segment_list(doc.get("segments", []))
    except InputError:
        return no_update
    problem = camera_problem(segments, photo.principal_point, _sigma(sigma_text, []))
    body = orjson.dumps(problem, option=orjson.OPT_INDENT_2)
    return dcc.send_bytes(body, "photogeom-segments.json")


def register_segments(app: Dash) -> None:
    """The section's callbacks: every edit, and the measurement's download.

    Examples
    --------
    >>> from dash import Dash
    >>> from photogeom.lab.app._photo_segments import register_segments
    >>> app = Dash(__name__)
    >>> register_segments(app)
    >>> len(app.callback_map)
    2
    """
    app.callback(
        Output("pgp-seg-store", "data"),
        Output("pgp-seg-graph", "figure"),
        Output("pgp-seg-readout", "children"),
        Output("pgp-seg-message", "children"),
        Input("pgp-seg-graph", "relayoutData"),
        Input("pgp-seg-direction", "value"),
        Input("pgp-seg-clear", "n_clicks"),
        Input("pgp-seg-default", "n_clicks"),
        Input("pgp-seg-sigma", "value"),
        State("pgp-seg-store", "data"),
        prevent_initial_call=True,
    )(_update)
    app.callback(
        Output("pgp-seg-download", "data"),
        Input("pgp-seg-save", "n_clicks"),
        State("pgp-seg-sigma", "value"),
        State("pgp-seg-store", "data"),
        prevent_initial_call=True,
    )(_save)
