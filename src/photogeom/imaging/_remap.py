"""Output-driven resampling in numpy: the reference of :func:`photogeom.imaging.warp`.

For each output sample the input position is given (:func:`remap`) or found with the
inverse transformation (:func:`reference_warp`), and the input image is interpolated there:
nearest neighbour, bilinear, or bicubic convolution (Keys 1981). Pixels outside the input
count as ``cval`` (the "constant" border of scikit-image and OpenCV). Pixel centres are at
integers, c right and r down. Everything is float64 with exact weights.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array, check_choice
from photogeom.errors import InputError
from photogeom.imaging._transforms import PlaneTransform

__all__ = ["INTERPOLATIONS", "remap"]


#: Interpolation methods of :func:`remap` and :func:`photogeom.imaging.warp`.
INTERPOLATIONS = ("nearest", "bilinear", "bicubic")


def _cubic_weights(t: FloatArray, a: float) -> tuple[FloatArray, ...]:
    """Keys' cubic convolution weights of the 4 samples at offsets -1, 0, 1, 2 from floor.

    ``t`` in [0, 1) is the fractional position; ``a`` = -0.5 is Keys (1981), IEEE ASSP 29,
    eq. (15) (Catmull-Rom; scikit-image's order 3); OpenCV's INTER_CUBIC uses a = -0.75.
    """
    t2 = t * t
    t3 = t2 * t
    w0 = a * (t3 - 2.0 * t2 + t)
    w1 = (a + 2.0) * t3 - (a + 3.0) * t2 + 1.0
    w2 = -(a + 2.0) * t3 + (2.0 * a + 3.0) * t2 - a * t
    w3 = a * (t2 - t3)
    return w0, w1, w2, w3


#: Output samples interpolated per block: small enough for the temporaries to stay in cache.
_BLOCK = 16384


class _Padded:
    """The image with a border of ``cval`` wide enough for the interpolation kernel."""

    def __init__(self, img: FloatArray, pad: int, cval: float) -> None:
        h, w = img.shape[:2]
        self.chans = img.shape[2:]
        self.pad = pad
        self.wp = w + 2 * pad
        self.hp = h + 2 * pad
        padded = np.full((self.hp, self.wp, *self.chans), float(cval))
        padded[pad : pad + h, pad : pad + w] = img
        self.flat = padded.reshape(-1, *self.chans)

    def sample(self, col: FloatArray, row: FloatArray, method: str, cubic_a: float) -> FloatArray:
        """Interpolate at 1-D input positions ``col``, ``row`` (unpadded pixel coordinates)."""
        flat, wp, hp, pad = self.flat, self.wp, self.hp, self.pad
        col = col + pad
        row = row + pad
        if method == "nearest":
            # Rounding half up; outside positions clamp onto the cval border.
            ci = np.floor(np.clip(col, 0.0, wp - 1.0) + 0.5).astype(np.intp)
            ri = np.floor(np.clip(row, 0.0, hp - 1.0) + 0.5).astype(np.intp)
            return flat[ri * wp + ci]
        if method == "bilinear":
            # Clamped to the border, whose 1-pixel width of cval makes outside samples cval.
            np.clip(col, 0.0, wp - 1.0, out=col)
            np.clip(row, 0.0, hp - 1.0, out=row)
            ci = np.minimum(col.astype(np.intp), wp - 2)
            ri = np.minimum(row.astype(np.intp), hp - 2)
            tc = col - ci
            tr = row - ri
            if self.chans:
                tc = tc[:, None]
                tr = tr[:, None]
            i00 = ri * wp + ci
            v00 = flat[i00]
            v01 = flat[i00 + 1]
            top = v00 + tc * (v01 - v00)
            i00 += wp
            v10 = flat[i00]
            v11 = flat[i00 + 1]
            bottom = v10 + tc * (v11 - v10)
            return top + tr * (bottom - top)
        # Bicubic: the 4 x 4 neighbours floor-1 .. floor+2; a border of 3 pixels of cval
        # makes every position beyond 2 pixels outside read cval exactly.
        np.clip(col, 1.0, wp - 2.0, out=col)
        np.clip(row, 1.0, hp - 2.0, out=row)
        ci = np.minimum(col.astype(np.intp), wp - 3)
        ri = np.minimum(row.astype(np.intp), hp - 3)
        wc = _cubic_weights(col - ci, cubic_a)
        wr = _cubic_weights(row - ri, cubic_a)
        if self.chans:
            wc = tuple(w[:, None] for w in wc)
            wr = tuple(w[:, None] for w in wr)
        base = ri * wp + ci
        acc: FloatArray | None = None
        for j in range(4):
            start = base + (j - 1) * wp
            line = wc[0] * flat[start - 1]
            for i in range(1, 4):
                line += wc[i] * flat[start + (i - 1)]
            line *= wr[j]
            acc = line if acc is None else acc + line
        assert acc is not None
        return acc


def check_image(image: ArrayLike) -> FloatArray:
    img = as_array(image, "image", (), min_ndim=2)
    if img.ndim not in (2, 3) or img.shape[0] < 1 or img.shape[1] < 1:
        raise InputError(f"image: expected shape (H, W) or (H, W, C), got {img.shape}")
    return img


def check_options(method: str, cval: float, cubic_a: float) -> None:
    """Refuse an unknown method and a cval or cubic_a that is not a finite number."""
    check_choice(method, "method", INTERPOLATIONS)
    for value, name in ((cval, "cval"), (cubic_a, "cubic_a")):
        if not (isinstance(value, int | float | np.number) and np.isfinite(value)):
            raise InputError(f"{name}: expected a finite number, got {value!r}")


def check_output_shape(
    output_shape: tuple[int, int] | None, default: tuple[int, ...]
) -> tuple[int, int]:
    """(rows, columns) of a warp's output: ``default[:2]`` or two positive integers."""
    shape = default[:2] if output_shape is None else output_shape
    try:
        rows, cols = (int(n) for n in shape)
    except (TypeError, ValueError):
        raise InputError(
            f"output_shape: expected two positive integers, got {output_shape!r}"
        ) from None
    if min(rows, cols) < 1:
        if output_shape is None:
            raise InputError(f"image: expected at least one row and column, got shape {default}")
        raise InputError(f"output_shape: expected two positive integers, got {output_shape!r}")
    return rows, cols


_PAD = {"nearest": 1, "bilinear": 1, "bicubic": 3}


def remap(
    image: ArrayLike,
    columns: ArrayLike,
    rows: ArrayLike,
    *,
    method: str = "bilinear",
    cval: float = 0.0,
    cubic_a: float = -0.5,
) -> FloatArray:
    """Interpolate ``image`` at given input positions (like OpenCV's ``remap``).

    Parameters
    ----------
    image : array-like, shape (H, W) or (H, W, C)
        The input image; pixel ``image[r, c]`` has its centre at column c, row r.
    columns, rows : array-like, shape (...)
        Input positions (pixels) of every output sample; the same shape.
    method : {"nearest", "bilinear", "bicubic"}
        Nearest neighbour (rounding half up), bilinear, or cubic convolution.
    cval : float
        Value of every pixel outside the image (constant border).
    cubic_a : float
        The free parameter of cubic convolution (-0.5: Keys / Catmull-Rom).

    Returns
    -------
    ndarray, shape (...) or (..., C)
        float64 samples.

    Raises
    ------
    InputError
        An unknown method (with the valid choices), a non-finite ``cval``, NaN or inf in
        the image or the positions, positions of different shapes.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.imaging import remap
    >>> image = np.array([[0.0, 10.0], [20.0, 30.0]])
    >>> remap(image, [0.5, 1.0], [0.5, 0.0])  # half-way between the four; pixel (1, 0)
    array([15., 10.])
    >>> remap(image, [0.6], [0.0], method="nearest"), remap(image, [5.0], [0.0], cval=-1.0)
    (array([10.]), array([-1.]))
    """
    check_options(method, cval, cubic_a)
    img = check_image(image)
    col = as_array(columns, "columns")
    row = as_array(rows, "rows")
    if col.shape != row.shape:
        raise InputError(f"columns, rows: expected the same shape, got {col.shape} and {row.shape}")
    padded = _Padded(img, _PAD[method], cval)
    c, r = col.ravel(), row.ravel()
    out = np.empty((c.size, *img.shape[2:]))
    for k in range(0, c.size, _BLOCK):
        sl = slice(k, k + _BLOCK)
        out[sl] = padded.sample(c[sl], r[sl], method, cubic_a)
    return out.reshape(*col.shape, *img.shape[2:])


def numpy_warp(
    image: ArrayLike,
    transform: PlaneTransform,
    output_shape: tuple[int, int] | None,
    method: str,
    cval: float,
    cubic_a: float,
) -> FloatArray:
    """The numpy backend of :func:`photogeom.imaging.warp` (its options already checked).

    For every output pixel (x, y) (centres at integers, x right, y down) the input
    position (c, r) = T^-1(x, y) is interpolated as in :func:`remap`; float64 out.
    """
    img = check_image(image)
    n_rows, n_cols = check_output_shape(output_shape, img.shape)
    padded = _Padded(img, _PAD[method], cval)
    out = np.empty((n_rows, n_cols, *img.shape[2:]))
    xs = np.arange(n_cols, dtype=np.float64)
    step = max(1, _BLOCK // n_cols)
    for r0 in range(0, n_rows, step):
        ys = np.arange(r0, min(r0 + step, n_rows), dtype=np.float64)
        x = np.broadcast_to(xs, (ys.size, n_cols)).ravel()
        y = np.repeat(ys, n_cols)
        cr = transform._inverse(x, y)
        out[r0 : r0 + ys.size] = padded.sample(
            np.ascontiguousarray(cr[:, 0]), np.ascontiguousarray(cr[:, 1]), method, cubic_a
        ).reshape(ys.size, n_cols, *img.shape[2:])
    return out
