"""Movies of a parameter sweep: GIF (imageio, Pillow) or MP4 (H.264, imageio-ffmpeg).

Each frame is the sheet drawn for one value of the swept parameter and rendered by
:func:`photogeom.lab.render.matplotlib.rgb_frame` at exactly the asked frame size, every
frame in the layout of the first (the pictures do not jump while tick labels change). MP4 needs an
even width and height (yuv420p); the frames are never rescaled (``macro_block_size=1``).
A tqdm progress bar reports on stderr.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from photogeom.errors import InputError
from photogeom.lab.render.matplotlib import Box, output_path, rgb_frame, whole_number
from photogeom.lab.sheets import Sheet

__all__ = [
    "MAX_FRAMES",
    "MAX_GIF_BYTES",
    "MOVIE_FORMATS",
    "sweep_frames",
    "sweep_values",
    "write_movie",
]

MOVIE_FORMATS = (".gif", ".mp4")
#: The most frames of a sweep (14 minutes at 12 frames a second).
MAX_FRAMES = 10_000
#: A GIF is assembled in memory: frames x width x height x 3 bytes may not exceed this.
MAX_GIF_BYTES = 2 * 2**30


def sweep_values(sheet: Sheet, name: str, start: float, stop: float, frames: int) -> list[float]:
    """``frames`` values of parameter ``name`` from ``start`` to ``stop`` (both included),
    each checked by the parameter (wrapping angles are wrapped, others must be in range).

    Parameters
    ----------
    sheet : Sheet
    name : str
        A numeric parameter of the sheet.
    start, stop : float
        In the parameter's unit.
    frames : int
        1 to :data:`MAX_FRAMES`.

    Returns
    -------
    list of float

    Examples
    --------
    >>> from photogeom.lab.render.movie import sweep_values
    >>> from photogeom.lab.sheets import get_sheet
    >>> sweep_values(get_sheet("perspective"), "view_kappa", 170.0, 190.0, 3)
    [170.0, -180.0, -170.0]
    """
    param = sheet.parameter(name)
    if not param.numeric:
        raise InputError(f"parameter {name!r} is a {param.kind}; only numbers can be swept")
    if not whole_number(frames) or not 1 <= float(frames) <= MAX_FRAMES:
        raise InputError(f"frames: expected a whole number from 1 to {MAX_FRAMES}, got {frames!r}")
    for label, v in (("from", start), ("to", stop)):
        if not math.isfinite(float(v)):
            raise InputError(f"{label}: expected a finite number, got {v!r}")
    values = np.linspace(float(start), float(stop), int(frames))
    return [float(param.coerce(float(v))) for v in values]


def _distinct(stack: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Pillow's GIF writer merges a frame identical to the one before it (the movie would
    lose frames); mark such a frame by turning its bottom-right pixel light grey."""
    for k in range(1, len(stack)):  # one comparison per frame, against the marked one
        if np.array_equal(stack[k], stack[k - 1]):
            corner = stack[k, -1, -1]
            stack[k, -1, -1] = 160 if int(corner.mean()) > 200 else 255
    return stack


def sweep_frames(
    sheet: Sheet,
    name: str,
    values: list[float],
    *,
    width: int,
    height: int,
    fixed: Mapping[str, object] | None = None,
    progress: bool = True,
) -> Iterator[NDArray[np.uint8]]:
    """RGB frames of the sheet for each value of parameter ``name``.

    Every frame keeps the layout of the first while the panels stay the same, so the
    pictures do not jump.

    Parameters
    ----------
    sheet : Sheet
    name : str
        The parameter swept.
    values : list of float
        Its values, as :func:`sweep_values` gives them.
    width, height : int
        Pixels of each frame.
    fixed : mapping, optional
        The other parameters' values (defaults for the rest).
    progress : bool
        Show a progress bar (tqdm) on stderr.

    Yields
    ------
    ndarray of uint8, shape (height, width, 3)

    Examples
    --------
    >>> from photogeom.lab.render.movie import sweep_frames
    >>> from photogeom.lab.sheets import get_sheet
    >>> frames = sweep_frames(
    ...     get_sheet("perspective"), "view_kappa", [0.0, 30.0], width=64, height=36,
    ...     fixed={"scene": "box"}, progress=False,
    ... )
    >>> [frame.shape for frame in frames]
    [(36, 64, 3), (36, 64, 3)]
    """
    base = dict(fixed or {})
    sheet.resolve(base)  # refuse bad fixed values before the first frame
    bar = tqdm(
        values, desc=f"{sheet.name}: {name}", unit="frame", disable=not progress, leave=False
    )
    boxes: list[Box] | None = None  # the first frame's layout, kept while the panels are
    for v in bar:
        drawing = sheet.draw({**base, name: v})
        if boxes is not None and len(boxes) != len(drawing.panels):
            boxes = None
        img, boxes = rgb_frame(drawing, width, height, boxes)
        yield img


def write_movie(
    sheet: Sheet,
    name: str,
    start: float,
    stop: float,
    frames: int,
    path: str | Path,
    *,
    fps: float = 12.0,
    width: int = 1280,
    height: int = 720,
    fixed: Mapping[str, object] | None = None,
    progress: bool = True,
) -> Path:
    """Sweep parameter ``name`` from ``start`` to ``stop`` over ``frames`` frames and write
    a GIF or an MP4 (by the extension of ``path``) of ``width x height`` pixels.

    Parameters
    ----------
    sheet : Sheet
    name : str
        A numeric parameter of the sheet.
    start, stop : float
        The sweep, in the parameter's unit (both included).
    frames : int
    path : str or Path
        Ends in .gif or .mp4 (H.264, yuv420p).
    fps : float
        Frames per second, 0.1 to 120.
    width, height : int
        Pixels, 16 to 7680 (even for MP4).
    fixed : mapping, optional
        The other parameters' values.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        Unknown extension, non-numeric parameter, bad range, fps or frame size (MP4 needs
        an even width and height), more than :data:`MAX_FRAMES` frames, or a GIF whose
        frames would take more than :data:`MAX_GIF_BYTES` of memory.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from photogeom.lab.render.movie import write_movie
    >>> from photogeom.lab.sheets import get_sheet
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = write_movie(
    ...         get_sheet("perspective"), "view_kappa", 0.0, 20.0, 2, Path(tmp) / "turn.gif",
    ...         width=64, height=36, fixed={"scene": "box"}, progress=False,
    ...     )
    ...     print(out.name, out.stat().st_size > 0)
    turn.gif True
    """
    out, ext = output_path(path, MOVIE_FORMATS)
    _check_movie(ext, fps, width, height)
    values = sweep_values(sheet, name, start, stop, frames)
    if ext == ".gif" and len(values) * int(width) * int(height) * 3 > MAX_GIF_BYTES:
        raise InputError(
            f"a GIF of {len(values)} frames of {int(width)} x {int(height)} pixels needs more "
            f"than {MAX_GIF_BYTES // 2**30} GB of memory; write an MP4 or fewer, smaller frames"
        )
    images = sweep_frames(
        sheet, name, values, width=int(width), height=int(height), fixed=fixed, progress=progress
    )
    if ext == ".gif":
        stack = _distinct(np.stack(list(images)))
        iio.imwrite(out, stack, extension=".gif", duration=1000.0 / fps, loop=0)
    else:
        _write_mp4(out, images, fps, (int(width), int(height)))
    return out


def _check_movie(ext: str, fps: float, width: int, height: int) -> None:
    """Refuse a frame rate outside 0.1..120 and a frame size outside 16..7680 pixels (odd
    sizes too for MP4)."""
    if not (math.isfinite(fps) and 0.1 <= fps <= 120.0):
        raise InputError(f"fps: expected a frame rate from 0.1 to 120, got {fps!r}")
    for label, v in (("width", width), ("height", height)):
        if not whole_number(v) or not 16 <= float(v) <= 7680:
            raise InputError(f"{label}: expected a whole number of pixels 16..7680, got {v!r}")
        if ext == ".mp4" and int(v) % 2:
            raise InputError(f"{label}: H.264 (yuv420p) needs an even number of pixels, got {v}")


def _write_mp4(
    out: Path, images: Iterator[NDArray[np.uint8]], fps: float, size: tuple[int, int]
) -> None:
    """Stream the frames to ffmpeg: H.264, yuv420p, CRF 20."""
    writer = imageio_ffmpeg.write_frames(
        str(out),
        size,
        fps=fps,
        codec="libx264",
        pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p",
        macro_block_size=1,
        quality=None,
        output_params=["-crf", "20", "-preset", "veryfast"],
    )
    writer.send(None)  # start ffmpeg
    try:
        for img in images:
            writer.send(np.ascontiguousarray(img))
    finally:
        writer.close()
