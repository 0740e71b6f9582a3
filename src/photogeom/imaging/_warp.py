"""One output-driven ``warp``: the numpy reference with OpenCV's fast path inside.

The numpy backend (:mod:`photogeom.imaging._remap`) is the reference: float64, exact
bilinear weights, Keys' cubic kernel with any ``cubic_a``. When OpenCV (``cv2``, an optional
dependency imported here only, on the first call that wants it) is installed, the default
``backend="auto"`` hands nearest-neighbour and bilinear resampling (and bicubic with
OpenCV's own kernel, ``cubic_a = -0.75``) to ``cv2.warpAffine`` / ``cv2.warpPerspective`` /
``cv2.remap``, which run 10 to 30 times faster (``benchmarks/geodesy_resampling.py``).

What the fast path changes, honestly: OpenCV quantises every input position to 1/32 pixel
(``INTER_BITS = 5``), so a bilinear sample can differ from the reference by up to the local
grey-level gradient / 64; computation is in float32; nearest neighbour may round a position
that lies exactly half-way the other way. Everything else (pixel centres at integers,
pixels outside read ``cval``) is the same. Pass ``backend="numpy"`` to get the reference.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.core.validation import check_choice
from photogeom.errors import InputError
from photogeom.imaging._remap import check_options, check_output_shape, numpy_warp
from photogeom.imaging._transforms import BilinearTransform, PlaneTransform

__all__ = ["BACKENDS", "HAVE_OPENCV", "warp"]

#: The backends of :func:`warp`: OpenCV where it can, else numpy; always numpy; OpenCV.
BACKENDS = ("auto", "numpy", "opencv")

#: True when OpenCV is installed (found without importing it; a broken installation that
#: fails to import makes ``backend="auto"`` fall back to numpy).
HAVE_OPENCV = importlib.util.find_spec("cv2") is not None


@functools.cache
def _opencv() -> Any:
    """The ``cv2`` module, imported on first use, or None when it cannot be imported."""
    try:
        return importlib.import_module("cv2")
    except ImportError:
        return None


def _opencv_flag(cv2: Any, method: str, cubic_a: float) -> int | None:
    """OpenCV's interpolation flag for ``method``, or None where its kernel differs."""
    if method == "nearest":
        return int(cv2.INTER_NEAREST)
    if method == "bilinear":
        return int(cv2.INTER_LINEAR)
    if method == "bicubic" and cubic_a == -0.75:
        return int(cv2.INTER_CUBIC)
    return None


def _choose_opencv(
    raw: NDArray[Any], method: str, cubic_a: float, backend: str
) -> tuple[Any, int] | None:
    """(cv2, flag) when OpenCV resamples this call, else None; refuses what it cannot do."""
    if backend == "numpy":
        return None
    cv2 = _opencv()
    if cv2 is None:
        if backend == "opencv":
            raise ModuleNotFoundError(
                "backend 'opencv' needs OpenCV (pip install opencv-python-headless); "
                "backend 'auto' falls back to numpy"
            )
        return None
    flag = _opencv_flag(cv2, method, cubic_a)
    fits = raw.ndim == 2 or (raw.ndim == 3 and raw.shape[2] <= 4)
    if flag is not None and fits:
        return cv2, flag
    if backend == "opencv" and flag is None:
        raise InputError(
            f"backend 'opencv': bicubic resampling uses OpenCV's kernel, cubic_a = -0.75, "
            f"got {cubic_a:g}; use backend 'numpy' or 'auto' for other kernels"
        )
    if backend == "opencv" and raw.ndim == 3:
        raise InputError(
            f"backend 'opencv': at most 4 channels, got image of shape {raw.shape}; use "
            "backend 'numpy' or 'auto'"
        )
    return None  # wrong dimensions: the numpy backend says what is wrong


def _opencv_warp(
    cv2: Any,
    flag: int,
    raw: NDArray[Any],
    transform: PlaneTransform,
    output_shape: tuple[int, int] | None,
    cval: float,
) -> NDArray[np.float32]:
    """The OpenCV backend: float32 out, positions quantised to 1/32 pixel."""
    shape = check_output_shape(output_shape, raw.shape)
    # float32 without a float64 round trip (a 2048^2 image: 16 MB instead of 32 + 16)
    try:
        src = np.ascontiguousarray(raw, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise InputError(f"image: expected numbers, got {raw.dtype} ({exc})") from None
    if src.dtype.kind == "f" and raw.dtype.kind == "f" and not np.isfinite(src).all():
        raise InputError("image: contains NaN or inf")
    size = (shape[1], shape[0])  # OpenCV wants (width, height)
    border = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": (float(cval),) * 4}
    inverse_flag = flag | int(cv2.WARP_INVERSE_MAP)
    a = transform.coefficients
    if isinstance(transform, BilinearTransform) and (a[3] != 0.0 or a[7] != 0.0):
        # No matrix: the inverse positions come from Newton's method, OpenCV samples them.
        y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
        cr = transform.inverse(np.stack([x, y], -1)).astype(np.float32)
        out = cv2.remap(src, cr[..., 0], cr[..., 1], flag, **border)
    else:
        inv = np.linalg.inv(transform._checked_matrix())
        if a[8] == 0.0 and a[9] == 0.0:
            out = cv2.warpAffine(src, inv[:2], size, flags=inverse_flag, **border)
        else:
            out = cv2.warpPerspective(src, inv, size, flags=inverse_flag, **border)
    return np.asarray(out, dtype=np.float32).reshape(*shape, *raw.shape[2:])


def warp(
    image: ArrayLike,
    transform: PlaneTransform,
    output_shape: tuple[int, int] | None = None,
    *,
    method: str = "bilinear",
    cval: float = 0.0,
    cubic_a: float = -0.5,
    backend: str = "auto",
) -> NDArray[np.floating[Any]]:
    """Output-driven resampling of ``image`` into the geometry of ``transform``.

    For every output pixel (x, y) (centres at integers, x right, y down) the input
    position (c, r) = T^-1(x, y) is interpolated as in :func:`photogeom.imaging.remap`.

    Parameters
    ----------
    image : array-like, shape (H, W) or (H, W, C)
        Pixel ``image[r, c]`` has its centre at column c, row r; C at most 4 for OpenCV.
    transform : PlaneTransform
        Maps input (c, r) to output (x, y).
    output_shape : (int, int), optional
        (rows, columns) of the output; default the input's.
    method : {"nearest", "bilinear", "bicubic"}
        Nearest neighbour (rounding half up), bilinear, or cubic convolution.
    cval : float
        Value of every pixel outside the input (constant border).
    cubic_a : float
        The free parameter of cubic convolution (-0.5: Keys / Catmull-Rom; -0.75: OpenCV's
        ``INTER_CUBIC``, the only bicubic kernel of the OpenCV backend).
    backend : {"auto", "numpy", "opencv"}
        "auto" (default): OpenCV when it is installed and can do the call, else numpy;
        "numpy": always the float64 reference; "opencv": always OpenCV (refused where it
        cannot: not installed, another cubic kernel, more than 4 channels).

    Returns
    -------
    ndarray, shape (rows, columns) or (rows, columns, C)
        float64 from numpy, float32 from OpenCV.

    Raises
    ------
    InputError
        Unknown ``method`` or ``backend`` (with the valid choices), a ``cval`` or
        ``cubic_a`` that is not a finite number, a bad image or output shape, NaN or inf.
    ModuleNotFoundError
        ``backend="opencv"`` without OpenCV installed.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.imaging import AffineTransform, warp
    >>> image = np.arange(16.0).reshape(4, 4)
    >>> shift = AffineTransform([1.0, 1, 0, 0, 0.0, 0, 1, 0, 0, 0])  # x = c + 1, y = r
    >>> warp(image, shift, (2, 4), backend="numpy")
    array([[0., 0., 1., 2.],
           [0., 4., 5., 6.]])
    >>> warp(image, shift, backend="gpu")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: backend: unknown value 'gpu'; valid choices are auto, ...
    """
    check_choice(backend, "backend", BACKENDS)
    if not isinstance(transform, PlaneTransform):
        raise InputError(f"transform: expected a PlaneTransform, got {type(transform).__name__}")
    check_options(method, cval, cubic_a)
    raw = np.asarray(image)
    chosen = _choose_opencv(raw, method, cubic_a, backend)
    if chosen is None:
        return numpy_warp(raw, transform, output_shape, method, cval, cubic_a)
    cv2, flag = chosen
    return _opencv_warp(cv2, flag, raw, transform, output_shape, cval)
