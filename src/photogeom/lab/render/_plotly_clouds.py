"""Dense marker clouds drawn as one image (:func:`cloud_image`): a Monte Carlo cloud, a
restituted point cloud.

plotly.js draws and styles every SVG marker as its own element (about 0.1 ms each on a
quiet machine); an image costs the same for any number. The markers are splatted with
anti-aliased edges (:func:`splat`) and written as a palette PNG (one byte a pixel: the
marker's colour and its coverage), which compresses four times less data than RGBA.
"""

from __future__ import annotations

import base64
import hashlib
import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.lab.render._plotly_png import palette_png, png

__all__ = ["CLOUD_OVERSAMPLE", "DENSE_MARKERS", "cloud_image", "cloud_png", "splat"]

#: A run of Points with at least this many markers is drawn as one image in the lab.
DENSE_MARKERS = 150
#: Raster pixels per screen pixel of a marker cloud (1: the frame compute stays small).
CLOUD_OVERSAMPLE = 1.0
#: The fewest alpha levels a palette keeps per colour (fewer: the cloud is written as RGBA).
MIN_ALPHA_LEVELS = 15
_CLOUD_MAX_PX = 1600  # the longest side of a cloud image, raster pixels
_CLOUD_SYMBOLS = {"circle": "disc", "square": "square"}
_CLOUDS: OrderedDict[bytes, str] = OrderedDict()  # recipe digest -> data URI
_CLOUDS_LOCK = threading.Lock()
_CLOUDS_CAPACITY = 32
_HEX = frozenset("0123456789abcdef")


def _hex_rgb(color: str) -> tuple[int, int, int] | None:
    """(r, g, b) of "#rgb" or "#rrggbb", None for any other CSS colour."""
    text = color.strip().lower()
    if len(text) == 4 and text[0] == "#":
        text = "#" + "".join(c * 2 for c in text[1:])
    if len(text) != 7 or text[0] != "#" or not set(text[1:]) <= _HEX:
        return None
    return (int(text[1:3], 16), int(text[3:5], 16), int(text[5:7], 16))


def splat(
    centres: NDArray[np.float64], radius: float, shape: tuple[int, int], symbol: str
) -> tuple[NDArray[np.intp], NDArray[np.float32]]:
    """Discs or squares of ``radius`` raster pixels at ``centres`` (N, 2: column, row).

    Returns
    -------
    owner : ndarray of intp, shape (H * W,)
        The marker that colours each pixel: the last in drawing order that covers it more
        than half, else the last that covers it at all; -1 where none does.
    cover : ndarray of float32, shape (H * W,)
        The largest coverage (0..1) of each pixel by a marker: its anti-aliased alpha.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.render._plotly_clouds import splat
    >>> owner, cover = splat(np.array([[2.5, 2.5], [2.5, 2.5]]), 1.0, (5, 5), "disc")
    >>> owner.reshape(5, 5)[2].tolist(), cover.reshape(5, 5)[2].tolist()
    ([-1, 1, 1, 1, -1], [0.0, 0.5, 1.0, 0.5, 0.0])
    """
    height, width = shape
    n = len(centres)
    reach = math.ceil(radius + 0.5)
    offsets = np.arange(-reach, reach + 1)
    base = np.floor(centres).astype(np.intp)
    # Distances from each marker's centre to the pixel centres around it: separable in
    # x (N, 1, K) and y (N, K, 1); float32 is ample for fractions of a pixel.
    frac = (centres - base).astype(np.float32)
    centre_offsets = (offsets + 0.5).astype(np.float32)
    dx = centre_offsets[None, None, :] - frac[:, 0, None, None]
    dy = centre_offsets[None, :, None] - frac[:, 1, None, None]
    if symbol == "disc":
        distance = np.sqrt(dx * dx + dy * dy)
    else:
        distance = np.maximum(np.abs(dx), np.abs(dy))
    cover = np.clip(np.float32(radius + 0.5) - distance, 0.0, 1.0).ravel()
    cols = base[:, 0, None, None] + offsets[None, None, :]
    rows = base[:, 1, None, None] + offsets[None, :, None]
    col_out, row_out = (cols < 0) | (cols >= width), (rows < 0) | (rows >= height)
    if col_out.any() or row_out.any():  # never for a cloud_image's own frame
        cover[(col_out | row_out).ravel()] = 0.0
        cols, rows = np.clip(cols, 0, width - 1), np.clip(rows, 0, height - 1)
    flat = (rows * width + cols).ravel()
    alpha = np.zeros(height * width, dtype=np.float32)
    np.maximum.at(alpha, flat, cover)
    # The owner by one maximum: cores (cover > 0.5) over fringes, later over earlier.
    key = np.repeat(np.arange(n), len(offsets) ** 2)
    key[cover > 0.5] += n
    key[cover <= 0.0] = -1
    owner = np.full(height * width, -1, dtype=np.intp)
    np.maximum.at(owner, flat, key)
    owner[owner >= n] -= n
    return owner, alpha


def cloud_png(
    owner: NDArray[np.intp],
    alpha: NDArray[np.float32],
    rgb: NDArray[np.uint8],
    opacity: float,
    shape: tuple[int, int],
) -> bytes:
    """The PNG of a splatted cloud (see :func:`splat`; ``rgb`` (N, 3) the markers'
    colours): a palette image of every colour at ``255 // colours`` alpha levels (one
    colour: all 255, exact; sixteen: 15 levels, a step of 17/255 on the anti-aliased
    fringes), or RGBA when that leaves fewer than :data:`MIN_ALPHA_LEVELS`.

    Examples
    --------
    >>> import io
    >>> import numpy as np
    >>> from PIL import Image
    >>> from photogeom.lab.render._plotly_clouds import cloud_png, splat
    >>> rgb = np.array([[214, 39, 40]], dtype=np.uint8)
    >>> owner, alpha = splat(np.array([[2.5, 2.5]]), 1.0, (5, 5), "disc")
    >>> image = Image.open(io.BytesIO(cloud_png(owner, alpha, rgb, 1.0, (5, 5))))
    >>> image.mode, np.asarray(image.convert("RGBA"))[2, 2].tolist()
    ('P', [214, 39, 40, 255])
    """
    alpha8 = np.round(alpha * np.float32(255.0 * opacity)).astype(np.uint8)
    packed = (rgb[:, 0].astype(np.intp) << 16) | (rgb[:, 1].astype(np.intp) << 8) | rgb[:, 2]
    codes, colour_of = np.unique(packed, return_inverse=True)
    colours = np.column_stack([codes >> 16, (codes >> 8) & 255, codes & 255]).astype(np.uint8)
    levels = 255 // len(colours)
    if levels < MIN_ALPHA_LEVELS:
        rgba = np.zeros((owner.size, 4), dtype=np.uint8)
        painted = (owner >= 0) & (alpha8 > 0)
        rgba[painted, :3] = rgb[owner[painted]]
        rgba[painted, 3] = alpha8[painted]
        return png(rgba.reshape(*shape, 4))
    # Palette entry 0 is transparent; colour k at level l (1..levels) is 1 + k * levels +
    # l - 1. An owner of -1 (no marker) takes the appended last entry: colour 0.
    to_level = np.round(np.arange(256) * (levels / 255.0)).astype(np.uint8)
    colour_base = np.append(colour_of.ravel() * levels, 0).astype(np.uint8)
    level = to_level[alpha8]
    indices = colour_base[owner] + level
    indices[level == 0] = 0
    palette = np.zeros((1 + len(colours) * levels, 4), dtype=np.uint8)
    palette[1:, :3] = np.repeat(colours, levels, axis=0)
    palette[1:, 3] = np.tile(np.round(np.arange(1, levels + 1) * (255.0 / levels)), len(colours))
    return palette_png(indices.reshape(shape), palette[: int(indices.max()) + 1])


def _cloud_uri(
    points: NDArray[np.float64],
    rgb: NDArray[np.uint8],
    style: tuple[str, float, float],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    px: NDArray[np.float64],
    shape: tuple[int, int],
    y_down: bool = False,
) -> str:
    """The PNG data URI of a cloud (``style``: symbol, radius in raster pixels, opacity)
    over ``low``..``high`` in raster pixels of ``px``, its first row at ``high[1]`` (at
    ``low[1]`` when ``y_down``: a reversed y axis); encoded once while it stays the
    same (a panel whose cloud does not move keeps its image)."""
    digest = hashlib.blake2b(np.ascontiguousarray(points).data, digest_size=16)
    digest.update(rgb.tobytes())
    digest.update(repr((style, low.tolist(), px.tolist(), shape, y_down)).encode())
    key = digest.digest()
    with _CLOUDS_LOCK:
        uri = _CLOUDS.get(key)
        if uri is not None:
            _CLOUDS.move_to_end(key)
            return uri
    rows = points[:, 1] - low[1] if y_down else high[1] - points[:, 1]
    centres = np.column_stack([(points[:, 0] - low[0]) / px[0], rows / px[1]])
    owner, alpha = splat(centres, style[1], shape, style[0])
    data = cloud_png(owner, alpha, rgb, style[2], shape)
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    with _CLOUDS_LOCK:
        _CLOUDS[key] = uri
        while len(_CLOUDS) > _CLOUDS_CAPACITY:
            _CLOUDS.popitem(last=False)
    return uri


def _run_colours(run: list[Any]) -> list[tuple[int, int, int] | None]:
    """The (r, g, b) of every item of the run, parsed once per distinct colour."""
    parsed: dict[str, tuple[int, int, int] | None] = {}
    out = []
    for item in run:
        color = item.style.color
        if color not in parsed:
            parsed[color] = _hex_rgb(color)
        out.append(parsed[color])
    return out


def cloud_image(
    run: list[Any],
    axes: tuple[str, str],
    pixel: tuple[float, float],
    min_markers: int = DENSE_MARKERS,
    y_down: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """A run of Points (see ``merge_runs``) as one layout image and the invisible corner
    trace that keeps it in the autorange, or None when the run must stay SVG markers
    (fewer than ``min_markers``, a symbol other than circle or square, a colour
    that is not ``#rrggbb``, no finite point).

    ``pixel`` is the size of a screen pixel of the panel in its units (x, y): markers
    keep their size in pixels at that scale, drawn :data:`CLOUD_OVERSAMPLE` times finer.
    ``y_down``: the panel's y axis is reversed (rows running downwards, its range given
    high to low), so the image's top edge is its lowest y.
    The image lies below the panel's lines (a cloud must not hide the lines and symbols
    drawn with it); it is a PNG data URI, so that it is drawn with its frame.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.drawing import Points, Style
    >>> from photogeom.lab.render._plotly_clouds import cloud_image
    >>> cloud = Points(np.random.default_rng(1).normal(size=(400, 2)), Style(marker="circle"))
    >>> image, corners = cloud_image([cloud], ("x", "y"), (0.01, 0.01))
    >>> image["source"][:22], image["layer"], corners["marker"]["opacity"]
    ('data:image/png;base64,', 'below', 0)
    """
    first = run[0].style
    symbol = _CLOUD_SYMBOLS.get(first.marker or "circle")
    count = sum(len(item.points) for item in run)
    if symbol is None or count < min_markers:
        return None
    colours = _run_colours(run)
    if None in colours:
        return None
    points = np.concatenate([item.points for item in run])
    rgb = np.repeat(np.array(colours, dtype=np.uint8), [len(item.points) for item in run], axis=0)
    finite = np.isfinite(points[:, 0]) & np.isfinite(points[:, 1])
    if not finite.all():
        points, rgb = points[finite], rgb[finite]
    px = np.array(pixel, dtype=np.float64) / CLOUD_OVERSAMPLE
    if not len(points) or not np.all(np.isfinite(px) & (px > 0)):
        return None
    radius = CLOUD_OVERSAMPLE * (first.size + first.width) / 2.0  # raster pixels
    low = points.min(axis=0) - (radius + 1) * px
    high = points.max(axis=0) + (radius + 1) * px
    size = np.ceil((high - low) / px)
    scale = max(1.0, float(size.max()) / _CLOUD_MAX_PX)  # a huge cloud: coarser pixels
    px, radius = px * scale, radius / scale
    shape = (int(np.ceil((high[1] - low[1]) / px[1])), int(np.ceil((high[0] - low[0]) / px[0])))
    high = low + np.array([shape[1], shape[0]]) * px
    style = (symbol, radius, first.opacity)
    uri = _cloud_uri(points, rgb, style, low, high, px, shape, y_down)
    image = {
        "source": uri,
        "xref": axes[0],
        "yref": axes[1],
        "x": float(low[0]),
        "y": float(low[1] if y_down else high[1]),
        "sizex": float(high[0] - low[0]),
        "sizey": float(high[1] - low[1]),
        "sizing": "stretch",
        "layer": "below",
        "opacity": 1.0,
    }
    corners = {
        "type": "scatter",
        "mode": "markers",
        "x": [float(low[0]), float(high[0])],
        "y": [float(low[1]), float(high[1])],
        "marker": {"opacity": 0, "size": 1},
        "xaxis": axes[0],
        "yaxis": axes[1],
        "name": run[0].name,
        "showlegend": False,
        "hoverinfo": "skip",
    }
    return image, corners
