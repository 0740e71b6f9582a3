"""The inputs of the one-problem path of
:func:`~photogeom.parallelogram.orient_parallelogram`, read in one pass.

A plain problem (four corners, a given focal length, whole or no object points, shape
"parallelogram" or "rectangle", a single sigma, nothing more) is the common call, and its
whole budget is a few microseconds. :func:`single_problem` reads the arguments as they came
in and answers a :class:`Single` only where the general validation (``_problem``) would
accept them, and turn them into the same arrays; for anything else it answers None, and
``parse_problem`` checks the arguments and gives the message of a bad one. It needs no
finiteness test: a corner or principal point that is NaN or inf makes a photo coordinate
that the kernel refuses (``CODE_NOT_FINITE``), and object points that are not all finite
leave the kernel's pose NaN (``_fast_path``); both problems then go the general way, which
says why. :func:`single_from_problem` takes an already parsed problem (a list of lists, an
integer focal length) the same way.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from photogeom._typing import FloatArray
from photogeom.parallelogram._problem import Problem

__all__ = ["Single", "single_from_problem", "single_problem"]

#: pixel (u right, v down) to photo (x right, y up): (x, y) = ((u, v) - (u0, v0)) * this,
#: that is x = u - u0, y = -(v - v0), exactly as ``_problem.to_photo`` computes them
_PIXEL_TO_PHOTO = np.array([1.0, -1.0])
_ERRORS = ("raise", "status")
_SHAPES = ("parallelogram", "rectangle")
_ARRAY_TYPES = (np.ndarray, list, tuple)
_FLOAT64 = np.dtype(np.float64)


class Single(NamedTuple):
    """One plain problem, checked: what the kernel and the result need."""

    xy: FloatArray  # (4, 2) photo frame, float64, C-contiguous
    focal_length: FloatArray  # () float64
    sigma: FloatArray  # () float64
    object_points: FloatArray | None  # (4, 3) float64, C-contiguous (finite: the kernel says)
    impose: bool  # a rectangle: the right angle imposed where the test of eq. (20) passes
    alpha: float
    refine: bool
    principal_point: FloatArray | None  # (2,), frame "pixel" only (the camera block's)


def _floats(value: object, shape: tuple[int, ...]) -> FloatArray | None:
    """``value`` as the float64 array ``as_array`` makes of it, if it is an array, list or
    tuple of that exact shape; else None (then ``as_array`` itself gives the message)."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == shape:
        return value if value.flags.c_contiguous else np.ascontiguousarray(value)
    if not isinstance(value, _ARRAY_TYPES):
        return None
    try:
        arr = np.asarray(value, dtype=np.float64)
    except Exception:  # the general validation repeats the conversion and says what failed
        return None
    if arr.shape != shape:
        return None
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


def _positive(value: object) -> FloatArray | None:
    """A positive finite float (or numpy float) as the 0-d array ``positive`` makes."""
    if type(value) is float:
        return np.array(value) if 0.0 < value < math.inf else None
    if isinstance(value, float) and 0.0 < value < math.inf:  # numpy's float64
        return np.array(float(value))
    return None


def single_problem(
    image_points: Any,
    frame: Any,
    principal_point: Any,
    focal_length: Any,
    shape: Any,
    object_points: Any,
    sigma: Any,
    alpha: Any,
    second_image: Any,
    refine: Any,
    errors: Any,
    images: Any = None,
    known_distance: Any = None,
    sides: Any = None,
    lines: Any = None,
) -> Single | None:
    """The arguments of orient_parallelogram, in the order of ``parse_problem``, as a
    :class:`Single`, or None where they are not a plain problem that ``parse_problem``
    would accept as it is.

    Examples
    --------
    >>> xy = [[-80.0, -60.0], [90.0, -50.0], [70.0, 70.0], [-60.0, 50.0]]
    >>> one = single_problem(xy, "photo", None, 200.0, "rectangle", None, 1.0, 0.05, None,
    ...                      False, "raise")
    >>> one.xy.shape, float(one.focal_length), one.impose
    ((4, 2), 200.0, True)
    >>> single_problem(xy[:1], "photo", None, 200.0, "rectangle", None, 1.0, 0.05, None,
    ...                False, "raise") is None  # not four corners: parse_problem says so
    True
    """
    if not (
        second_image is None
        and images is None
        and known_distance is None
        and sides is None
        and lines is None
        and type(errors) is str
        and errors in _ERRORS
        and type(alpha) is float
        and 0.0 < alpha < 1.0
        and (refine is True or refine is False)
        and type(shape) is str
        and shape in _SHAPES
        and type(frame) is str
    ):
        return None
    xy = _floats(image_points, (4, 2))
    if xy is None:
        return None
    pp = None
    if principal_point is not None:
        pp = _floats(principal_point, (2,))
        if pp is None:
            return None
    if frame == "pixel":
        if pp is None:
            return None
        xy = (xy - pp) * _PIXEL_TO_PHOTO
    elif frame != "photo":
        return None
    elif pp is not None:
        xy, pp = xy - pp, None
    c, sig = _positive(focal_length), _positive(sigma)
    if c is None or sig is None:
        return None
    obj = None
    if object_points is not None:
        obj = _floats(object_points, (4, 3))
        if obj is None:
            return None
    elif refine:  # the refinement of the single path needs the object points
        return None
    fields = (xy, c, sig, obj, shape == "rectangle", alpha, refine, pp)
    return tuple.__new__(Single, fields)  # Single(*fields) without its Python frame


def single_from_problem(inp: Problem) -> Single | None:
    """A parsed problem the single path takes (one, a given focal length, whole or no
    object points, no further image; refined only with whole object points), or None."""
    obj = inp.object_points
    if not (
        inp.kernel_ready
        and inp.second_image is None
        and inp.xy.ndim == 2
        and not inp.sigma.ndim
        and inp.focal_length is not None
        and not inp.focal_length.ndim
        and (obj is None or (obj.ndim == 2 and bool(inp.complete)))
        and (obj is not None or not inp.refine)
    ):
        return None
    pp = None
    if inp.frame == "pixel" and inp.principal_point is not None:
        pp = np.asarray(inp.principal_point, dtype=np.float64)
    return Single(
        np.ascontiguousarray(inp.xy),
        inp.focal_length,
        inp.sigma,
        None if obj is None else np.ascontiguousarray(obj),
        inp.kind == "rectangle",
        inp.alpha,
        inp.refine,
        pp,
    )
