"""Output-driven resampling with an optional OpenCV fast path.

:func:`photogeom.imaging.transform2d.warp` is the reference: numpy only, float64, exact
bilinear weights. When OpenCV (``cv2``, a development dependency) is importable, this
module's :func:`warp` hands nearest-neighbour and bilinear resampling (and bicubic with
OpenCV's own kernel, ``cubic_a = -0.75``) to ``cv2.warpAffine`` / ``cv2.warpPerspective`` /
``cv2.remap``, which run 10 to 30 times faster (``benchmarks/geodesy_resampling.py``).

What the fast path changes, honestly: OpenCV quantises every input position to 1/32 pixel
(``INTER_BITS = 5``), so a bilinear sample can differ from the reference by up to the local
grey-level gradient / 64; computation is in float32; nearest neighbour may round a position
that lies exactly half-way the other way. Everything else (pixel centres at integers,
pixels outside read ``cval``) is the same. Pass ``fast=False`` to get the reference.
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.errors import InputError
from photogeom.imaging.transform2d import (
    BilinearTransform,
    PlaneTransform,
    _check_options,
    _check_output_shape,
)
from photogeom.imaging.transform2d import warp as reference_warp

__all__ = ["HAVE_OPENCV", "warp"]

FloatArray = NDArray[np.floating]

try:
    _cv2: Any = importlib.import_module("cv2")
except ImportError:  # pragma: no cover - cv2 is installed with the dev extras
    _cv2 = None

#: True when the OpenCV fast path is available.
HAVE_OPENCV = _cv2 is not None


def _fast_flag(method: str, cubic_a: float) -> int | None:
    if _cv2 is None:
        return None
    if method == "nearest":
        return int(_cv2.INTER_NEAREST)
    if method == "bilinear":
        return int(_cv2.INTER_LINEAR)
    if method == "bicubic" and cubic_a == -0.75:
        return int(_cv2.INTER_CUBIC)
    return None


def warp(
    image: ArrayLike,
    transform: PlaneTransform,
    output_shape: tuple[int, int] | None = None,
    *,
    method: str = "bilinear",
    cval: float = 0.0,
    cubic_a: float = -0.5,
    fast: bool = True,
) -> FloatArray:
    """Output-driven resampling of ``image`` into the geometry of ``transform``.

    Parameters
    ----------
    image : array-like, shape (H, W) or (H, W, C)
        C at most 4 on the fast path.
    transform : PlaneTransform
        Maps input (c, r) to output (x, y).
    output_shape : (int, int), optional
        (rows, columns); default the input's.
    method : {"nearest", "bilinear", "bicubic"}
    cval : float
        Value of the pixels outside the input.
    cubic_a : float
        Cubic convolution parameter; only -0.75 (OpenCV's) uses the fast path for bicubic.
    fast : bool
        Use OpenCV when available (default); False always runs the numpy reference.

    Returns
    -------
    ndarray, shape (rows, columns) or (rows, columns, C)
        float32 from the OpenCV path, float64 from the reference.
    """
    _check_options(method, cval, cubic_a)
    flag = _fast_flag(method, cubic_a) if fast else None
    raw = np.asarray(image)
    if flag is None or raw.ndim not in (2, 3) or (raw.ndim == 3 and raw.shape[2] > 4):
        return reference_warp(
            raw, transform, output_shape, method=method, cval=cval, cubic_a=cubic_a
        )
    if not isinstance(transform, PlaneTransform):
        raise InputError(f"transform: expected a PlaneTransform, got {type(transform).__name__}")
    shape = _check_output_shape(output_shape, raw.shape)
    # float32 without a float64 round trip (a 2048^2 image: 16 MB instead of 32 + 16)
    try:
        src = np.ascontiguousarray(raw, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise InputError(f"image: expected numbers, got {raw.dtype} ({exc})") from None
    if src.dtype.kind == "f" and raw.dtype.kind == "f" and not np.isfinite(src).all():
        raise InputError("image: contains NaN or inf")
    size = (shape[1], shape[0])  # OpenCV wants (width, height)
    border = {"borderMode": _cv2.BORDER_CONSTANT, "borderValue": (float(cval),) * 4}
    inverse_flag = flag | int(_cv2.WARP_INVERSE_MAP)
    a = transform.coefficients
    if isinstance(transform, BilinearTransform) and (a[3] != 0.0 or a[7] != 0.0):
        # No matrix: the inverse positions come from Newton's method, OpenCV samples them.
        y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
        cr = transform.inverse(np.stack([x, y], -1)).astype(np.float32)
        out = _cv2.remap(src, cr[..., 0], cr[..., 1], flag, **border)
    else:
        inv = np.linalg.inv(transform._checked_matrix())
        if a[8] == 0.0 and a[9] == 0.0:
            out = _cv2.warpAffine(src, inv[:2], size, flags=inverse_flag, **border)
        else:
            out = _cv2.warpPerspective(src, inv, size, flags=inverse_flag, **border)
    return np.asarray(out).reshape(*shape, *raw.shape[2:])
