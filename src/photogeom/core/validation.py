"""One validation helper for the whole package.

Arrays are converted to float64 and checked against an expected trailing shape; the error
names the argument, the expected and the actual shape, as in pytransform3d and kornia.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.errors import InputError

__all__ = ["QUOTE_CHARS", "as_array", "as_positive", "check_choice", "quote"]


def _shape_text(shape: Sequence[int | None]) -> str:
    parts = ["..."] + ["N" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ")"


def as_array(
    value: ArrayLike,
    name: str,
    trailing: Sequence[int | None] = (),
    *,
    finite: bool = True,
    min_ndim: int | None = None,
) -> FloatArray:
    """Return ``value`` as a float64 array whose last dimensions are ``trailing``.

    Parameters
    ----------
    value : array-like
        The input.
    name : str
        The argument's name, used in the error message.
    trailing : sequence of int or None
        Expected trailing shape; ``None`` accepts any length in that position.
    finite : bool
        Refuse NaN and inf (default).
    min_ndim : int, optional
        Minimum number of dimensions (default: ``len(trailing)``).

    Raises
    ------
    InputError
        With the expected and the actual shape, or the position of a non-finite value.

    Examples
    --------
    >>> from photogeom.core.validation import as_array
    >>> as_array([[1, 2]], "point", (2,))
    array([[1., 2.]])
    >>> as_array([1, 2, 3], "point", (2,))
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: point: expected an array of shape (..., 2), got shape (3,)
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numbers, got {type(value).__name__} ({exc})") from None
    k = len(trailing)
    need = k if min_ndim is None else min_ndim
    tail = arr.shape[arr.ndim - k :] if k else ()
    ok = arr.ndim >= need and (
        tail == tuple(trailing)
        or (
            len(tail) == k
            and all(want is None or s == want for s, want in zip(tail, trailing, strict=True))
        )
    )
    if not ok:
        raise InputError(
            f"{name}: expected an array of shape {_shape_text(trailing)}, got shape {arr.shape}"
        )
    if finite and not np.isfinite(arr).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{name}: contains NaN or inf (first at index {bad})")
    return arr


def as_positive(value: ArrayLike, name: str) -> FloatArray:
    """Return ``value`` as a float64 array of finite, strictly positive numbers.

    Examples
    --------
    >>> from photogeom.core.validation import as_positive
    >>> as_positive(2, "focal_length")
    array(2.)
    >>> as_positive([1.0, -3.0], "sigma")
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: sigma: must be positive, got -3
    """
    arr = as_array(value, name)
    if (arr <= 0).any():
        raise InputError(f"{name}: must be positive, got {arr[arr <= 0].ravel()[0]:g}")
    return arr


#: Characters of a bad value that a message quotes (messages never echo big inputs).
QUOTE_CHARS = 40


def quote(value: object, limit: int = QUOTE_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (with "..."), for messages.

    Examples
    --------
    >>> from photogeom.core.validation import quote
    >>> quote("abc"), quote("x" * 100)
    ("'abc'", "'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx...")
    """
    if isinstance(value, str | bytes) and len(value) > 4 * limit:
        value = value[: 4 * limit]  # no repr of a 60 KB value
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_choice(value: str, name: str, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise with the valid choices.

    Examples
    --------
    >>> from photogeom.core.validation import check_choice
    >>> check_choice("strict", "method", ("strict", "simplified"))
    'strict'
    >>> check_choice("fast", "method", ("strict", "simplified"))
    Traceback (most recent call last):
    ...
    photogeom.errors.InputError: method: unknown value 'fast'; valid choices are strict, simplified
    """
    if value not in choices:
        raise InputError(
            f"{name}: unknown value {quote(value)}; valid choices are {', '.join(choices)}"
        )
    return value
