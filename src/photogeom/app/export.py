"""Figure export for the lab's download buttons, through ``photogeom.render.matplotlib``.

The renderer is imported lazily (matplotlib costs a second to import, and the lab's hot
path never needs it). This adapter accepts the renderer's byte-returning function when it
offers one, else its file-writing function through a temporary file.
"""

from __future__ import annotations

import importlib
import inspect
import tempfile
from pathlib import Path
from typing import Any

from photogeom.core.errors import InputError
from photogeom.drawing import Drawing

__all__ = ["EXPORT_FORMATS", "MIME_TYPES", "export_bytes"]

MIME_TYPES = {"svg": "image/svg+xml", "pdf": "application/pdf", "png": "image/png"}
EXPORT_FORMATS = tuple(MIME_TYPES)
_BYTES_FUNCTIONS = ("to_bytes", "render_bytes", "drawing_to_bytes", "figure_bytes")
_FILE_FUNCTIONS = ("save", "save_drawing", "write", "render_to_file", "render")


def _renderer() -> Any:
    try:
        return importlib.import_module("photogeom.render.matplotlib")
    except ModuleNotFoundError as exc:
        if exc.name != "photogeom.render.matplotlib":
            raise
        raise InputError(
            "figure export needs photogeom.render.matplotlib, which is missing"
        ) from None


def _call_bytes(function: Any, drawing: Drawing, fmt: str) -> bytes:
    names = inspect.signature(function).parameters
    if "fmt" in names:
        out = function(drawing, fmt=fmt)
    elif "format" in names:
        out = function(drawing, format=fmt)
    else:
        out = function(drawing, fmt)
    return bytes(out)


def export_bytes(drawing: Drawing, fmt: str) -> tuple[bytes, str]:
    """The drawing as a file in ``fmt`` ("svg", "pdf" or "png"): (bytes, MIME type)."""
    if fmt not in MIME_TYPES:
        raise InputError(f"unknown export format {fmt!r}; valid formats are svg, pdf, png")
    module = _renderer()
    for name in _BYTES_FUNCTIONS:
        function = getattr(module, name, None)
        if callable(function):
            return _call_bytes(function, drawing, fmt), MIME_TYPES[fmt]
    for name in _FILE_FUNCTIONS:
        function = getattr(module, name, None)
        if callable(function):
            with tempfile.TemporaryDirectory(prefix="photogeom-export-") as tmp:
                path = Path(tmp) / f"figure.{fmt}"
                function(drawing, path)
                return path.read_bytes(), MIME_TYPES[fmt]
    raise InputError("photogeom.render.matplotlib offers no function to write a drawing")
