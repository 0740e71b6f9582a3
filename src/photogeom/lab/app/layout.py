"""The lab's page, built from the sheets' declarations with no per-sheet code.

A page has the sheet menu at the top, the controls on the left (one group per
``Parameter.group``, each parameter a row with its label, value, unit, range and
increment; clicking a row selects it) and the sheet on the right: title, summary, a
one-line message bar, the pictures (one ``dcc.Graph`` holding every panel) and the caption.

The keyboard macros, the +/- buttons, play, save and export live in ``assets/lab.js``; it
reads the declaration from the ``data-spec`` attribute of ``#pg-root`` and the state
from ``data-state``.
"""

from __future__ import annotations

import math
from typing import Any

import orjson
from dash import dcc, html

from photogeom.lab.app.state import MAX_STATE_BYTES, LabState, format_query, format_value
from photogeom.lab.sheets import Parameter, ParamValue, Sheet

__all__ = [
    "KEYS",
    "control_row",
    "controls",
    "header",
    "keys_help",
    "menu",
    "page",
    "readout_tables",
    "sheet_spec",
]

GRAPH_CONFIG: Any = {
    "displaylogo": False,
    "responsive": True,
    "scrollZoom": False,
    "modeBarButtonsToRemove": ["select2d", "lasso2d", "autoScale2d"],
}


def _data(attributes: dict[str, str]) -> Any:
    """``data-*`` attributes for a Dash html component (typed loosely on purpose)."""
    return attributes


def sheet_spec(sheet: Sheet) -> dict[str, Any]:
    """The declaration the page script needs: :meth:`Parameter.record` of each parameter
    (infinite limits as null).

    Examples
    --------
    >>> from photogeom.lab.app.layout import sheet_spec
    >>> from photogeom.lab.sheets import get_sheet
    >>> spec = sheet_spec(get_sheet("perspective"))
    >>> sorted(spec), spec["parameters"][0]["name"]
    (['name', 'parameters', 'title'], 'scene')
    """
    return {
        "name": sheet.name,
        "title": sheet.title,
        "parameters": [p.record() for p in sheet.parameters],
    }


def _range_text(p: Parameter) -> str:
    if p.kind == "choice":
        return f"{len(p.choices)} choices"
    if p.kind == "bool":
        return "on / off"
    low = "−∞" if not math.isfinite(p.minimum) else format_value(p.minimum)
    high = "∞" if not math.isfinite(p.maximum) else format_value(p.maximum)
    return f"{low} … {high}" + (" (cyclic)" if p.wrap else "")


def _value_control(p: Parameter, value: ParamValue) -> Any:
    ident = f"pg-v-{p.name}"
    if p.kind == "choice":
        return dcc.RadioItems(
            id=ident,
            options=[{"label": c, "value": c} for c in p.choices],
            value=value,
            inline=True,
            className="pg-choice",
            inputClassName="pg-choice-input",
        )
    if p.kind == "bool":
        return dcc.Checklist(
            id=ident,
            options=[{"label": "on", "value": "on"}],
            value=["on"] if value else [],
            inline=True,
            className="pg-bool",
            inputClassName="pg-bool-input",
        )
    return dcc.Input(
        id=ident,
        type="text",
        value=format_value(value),
        debounce=True,
        className="pg-input",
        autoComplete="off",
        spellCheck=False,
    )


def control_row(p: Parameter, state: LabState) -> html.Div:
    """One parameter: label, value control, unit, range and increment; click to select.

    Examples
    --------
    >>> from photogeom.lab.app.layout import control_row
    >>> from photogeom.lab.app.state import parse_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> sheet = get_sheet("perspective")
    >>> state, _ = parse_query(sheet, "")
    >>> row = control_row(sheet.parameter("view_kappa"), state)
    >>> row.id, row.className
    ('pg-param-view_kappa', 'pg-param pg-selected')
    """
    selected = p.name == state.selected
    inc = state.increment(p.name)
    return html.Div(
        className="pg-param" + (" pg-selected" if selected else ""),
        id=f"pg-param-{p.name}",
        title=p.help or p.label,
        tabIndex="-1",
        children=[
            html.Span(p.label, className="pg-label"),
            _value_control(p, state.values[p.name]),
            html.Span(p.unit, className="pg-unit"),
            html.Span(_range_text(p), className="pg-range"),
            html.Span(
                "step " + format_value(inc) if p.numeric else "Q: next",
                className="pg-inc",
                id=f"pg-inc-{p.name}",
            ),
        ],
        **_data({"data-name": p.name}),
    )


def controls(state: LabState) -> list[Any]:
    """The parameter groups, in declaration order of their first parameter.

    Examples
    --------
    >>> from photogeom.lab.app.layout import controls
    >>> from photogeom.lab.app.state import parse_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> state, _ = parse_query(get_sheet("perspective"), "")
    >>> [type(group).__name__ for group in controls(state)]
    ['Fieldset', 'Fieldset']
    """
    groups: dict[str, list[Parameter]] = {}
    for p in state.sheet.parameters:
        groups.setdefault(p.group or "Parameters", []).append(p)
    return [
        html.Fieldset(
            className="pg-group",
            children=[html.Legend(name), *(control_row(p, state) for p in params)],
        )
        for name, params in groups.items()
    ]


def _toolbar() -> html.Div:
    button = "pg-button"
    return html.Div(
        className="pg-toolbar",
        children=[
            html.Div(
                className="pg-motion",
                children=[
                    html.Button("−", id="pg-minus", className=button, title="hold: Shift+Q"),
                    html.Button("+", id="pg-plus", className=button, title="hold: Q"),
                    html.Button("▶ play", id="pg-play", className=button, title="sweep"),
                    html.Button("÷10", id="pg-inc-down", className=button, title="Shift+W"),
                    html.Button("×10", id="pg-inc-up", className=button, title="W"),
                ],
            ),
            html.Div(
                className="pg-selection",
                children=[
                    html.Span("selected: "),
                    html.B("", id="pg-sel-name"),
                    html.Span("  step "),
                    html.B("", id="pg-sel-inc"),
                ],
            ),
            html.P(keys_help(), className="pg-keys", id="pg-keys"),
        ],
    )


#: The keys of the page (assets/lab.js), as (keys, what they do), for the help line.
KEYS = (
    (("Q", "Shift+Q"), "hold to add / subtract the step"),
    (("W", "Shift+W"), "step ×10 / ÷10"),
    (("A", "Shift+A"), "next / previous parameter (also ↓ / ↑)"),
    (("S", "Shift+S"), "next / previous group"),
    (("R",), "reset the parameter to its default"),
    (("P",), "play / stop"),
    (("V",), "presenter view on / off"),
    (("Esc",), "stop"),
)


def keys_help() -> list[Any]:
    """The help line: every key of :data:`KEYS` with what it does.

    Examples
    --------
    >>> from photogeom.lab.app.layout import keys_help
    >>> [getattr(part, "children", part) for part in keys_help()[:4]]
    ['Q', ' / ', 'Shift+Q', ' hold to add / subtract the step; ']
    """
    parts: list[Any] = []
    for keys, text in KEYS:
        for k, key in enumerate(keys):
            parts += [" / "] if k else []
            parts.append(html.Kbd(key))
        parts.append(f" {text}; " if keys != KEYS[-1][0] else f" {text}.")
    parts.append(" Click a parameter to select it.")
    return parts


def _presenter_bar() -> html.Div:
    """What the presenter view shows instead of the controls: the selected parameter,
    its value and step, large (filled by assets/lab.js)."""
    return html.Div(
        className="pg-present-bar",
        id="pg-present-bar",
        children=[
            html.Span("", id="pg-present-name", className="pg-present-name"),
            html.Span("", id="pg-present-value", className="pg-present-value"),
            html.Span("", id="pg-present-step", className="pg-present-step"),
        ],
    )


def _files() -> html.Div:
    return html.Div(
        className="pg-files",
        children=[
            html.Button("Save JSON", id="pg-save", className="pg-button"),
            # No accept filter: a file of another type reaches the server, which says
            # why it is refused (a filter drops it without a word). Files over the size
            # limit are refused in the page (assets/lab.js) before they are sent.
            html.Div(
                dcc.Upload(
                    html.Button("Load JSON", className="pg-button"),
                    id="pg-upload",
                    multiple=False,
                    className="pg-upload",
                ),
                className="pg-upload-holder",
                **_holder_attributes(
                    {
                        "data-max-bytes": str(MAX_STATE_BYTES),
                        "data-message-id": "pg-load-message",
                        "data-message-class": "pg-message pg-visible",
                    }
                ),
            ),
            html.Span("Export:", className="pg-export-label"),
            *(
                html.Button(fmt.upper(), id=f"pg-export-{fmt}", className="pg-button")
                for fmt in ("svg", "pdf", "png")
            ),
        ],
    )


def page(
    state: LabState,
    figure: dict[str, Any] | None,
    messages: list[str],
    title: str,
    caption: str = "",
    tables: list[dict[str, Any]] | None = None,
) -> html.Div:
    """The page of one sheet in one state; ``messages`` go to the message bar.

    Examples
    --------
    >>> from photogeom.lab.app.layout import page
    >>> from photogeom.lab.app.state import parse_query
    >>> from photogeom.lab.sheets import get_sheet
    >>> state, _ = parse_query(get_sheet("perspective"), "")
    >>> type(page(state, None, [], "Perspective view")).__name__
    'Div'
    """
    sheet = state.sheet
    doc_state = {
        "values": state.values,
        "increments": state.increments,
        "selected": state.selected,
        "view": state.view,
        "query": format_query(state),
    }
    return html.Div(
        id="pg-root",
        className="pg-page" + (" pg-present" if state.view == "present" else ""),
        children=[
            html.Aside(
                className="pg-side",
                children=[_toolbar(), html.Div(controls(state), className="pg-groups"), _files()],
            ),
            html.Main(
                className="pg-main",
                children=[
                    _presenter_bar(),
                    html.H2(title, className="pg-title", id="pg-title"),
                    html.P(sheet.summary, className="pg-summary"),
                    html.Div(
                        " ".join(messages),
                        id="pg-message",
                        className="pg-message" + (" pg-visible" if messages else ""),
                        role="status",
                    ),
                    dcc.Graph(
                        id="pg-graph",
                        figure=figure or {"data": [], "layout": {"height": 300}},
                        config=GRAPH_CONFIG,
                        className="pg-graph",
                    ),
                    html.Div(
                        readout_tables(tables or []), id="pg-readouts", className="pg-readouts"
                    ),
                    html.P(caption, id="pg-caption", className="pg-caption"),
                ],
            ),
        ],
        **_data(
            {
                "data-sheet": sheet.name,
                "data-spec": orjson.dumps(sheet_spec(sheet)).decode(),
                "data-state": orjson.dumps(doc_state).decode(),
            }
        ),
    )


def readout_tables(panels: list[dict[str, Any]]) -> list[Any]:
    """Read-out panels as HTML tables (``assets/lab.js`` renders the same structure).

    Examples
    --------
    >>> from photogeom.lab.app.layout import readout_tables
    >>> from photogeom.lab.render.plotly import readouts
    >>> from photogeom.lab.sheets import get_sheet
    >>> tables = readout_tables(readouts(get_sheet("perspective").draw({"scene": "box"})))
    >>> len(tables), type(tables[0]).__name__
    (1, 'Div')
    """
    out = []
    for panel in panels:
        tables = []
        for t in panel["tables"]:
            shown = t["title"] and t["title"] != panel["title"]
            parts: list[Any] = [html.Caption(t["title"])] if shown else []
            parts.append(html.Thead(html.Tr([html.Th(c) for c in t["columns"]])))
            parts.append(html.Tbody([html.Tr([html.Td(c) for c in row]) for row in t["rows"]]))
            tables.append(html.Table(parts, className="pg-table"))
        out.append(html.Div([html.H4(panel["title"]), *tables], className="pg-readout"))
    return out


def menu(sheets: tuple[Sheet, ...], current: str) -> list[Any]:
    """The sheet menu: one link per sheet, the current one marked.

    Examples
    --------
    >>> from photogeom.lab.app.layout import menu
    >>> from photogeom.lab.sheets import all_sheets
    >>> links = menu(all_sheets(), "perspective")
    >>> links[0].children, links[0].className
    ('Perspective view', 'pg-menu-item pg-current')
    """
    return [
        dcc.Link(
            s.title,
            href=f"/{s.name}",
            className="pg-menu-item" + (" pg-current" if s.name == current else ""),
            id=f"pg-menu-{s.name}",
        )
        for s in sheets
    ]


def header() -> html.Header:
    """The fixed top of the app: name, sheet menu, the load message.

    Examples
    --------
    >>> from photogeom.lab.app.layout import header
    >>> header().className
    'pg-header'
    """
    return html.Header(
        className="pg-header",
        children=[
            html.A("photogeom lab", href="/", className="pg-brand"),
            html.Nav(id="pg-menu", className="pg-menu"),
            html.Div("", id="pg-load-message", className="pg-message", role="alert"),
        ],
    )


def _holder_attributes(attributes: dict[str, str]) -> dict[str, Any]:
    """``data-*`` attributes for an html.Div (typed loosely: Dash takes them as keywords)."""
    return dict(attributes)
