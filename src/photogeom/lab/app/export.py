"""Figure export for the lab's download buttons, through ``photogeom.lab.render.matplotlib``.

The renderer is imported lazily (matplotlib costs a second to import, and the lab's hot
path never needs it). Its ``save`` writes by file extension; exports are serialised with a
lock because matplotlib's ``rc_context`` changes process-wide settings while a figure is
written, and the lab's server is threaded.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing

__all__ = ["EXPORT_FORMATS", "MIME_TYPES", "export_bytes"]

MIME_TYPES = {"svg": "image/svg+xml", "pdf": "application/pdf", "png": "image/png"}
EXPORT_FORMATS = tuple(MIME_TYPES)
_LOCK = threading.Lock()


def export_bytes(drawing: Drawing, fmt: str) -> tuple[bytes, str]:
    """The drawing as a file in ``fmt`` ("svg", "pdf" or "png"): (bytes, MIME type).

    The picture is the slide-quality figure of ``photogeom render`` (16:9, vector for SVG
    and PDF).

    Examples
    --------
    >>> from photogeom.lab.app.export import export_bytes
    >>> from photogeom.lab.sheets import get_sheet
    >>> body, mimetype = export_bytes(get_sheet("perspective").draw({"scene": "box"}), "svg")
    >>> mimetype, b"<svg" in body
    ('image/svg+xml', True)
    """
    if fmt not in MIME_TYPES:
        raise InputError(f"unknown export format {fmt!r}; valid formats are svg, pdf, png")
    from photogeom.lab.render import matplotlib as renderer  # lazy, see the module docstring

    with tempfile.TemporaryDirectory(prefix="photogeom-export-") as tmp, _LOCK:
        path = renderer.save(drawing, Path(tmp) / f"figure.{fmt}")
        return Path(path).read_bytes(), MIME_TYPES[fmt]
