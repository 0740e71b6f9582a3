"""The fast path of :func:`~photogeom.parallelogram.orient_parallelogram`: one problem
solved by one call of the compiled kernel (and, with ``refine=True``, one call of the
compiled refinement), the result built from their output rows on first access.

:func:`solve_single` takes the :class:`~photogeom.parallelogram._single.Single` that
``_single`` read (or None) and returns None for a problem a compiled stage did not finish,
which then goes the general way of ``_orient`` (the stages); both give the same numbers
(tests/parallelogram/test_single.py, test_kernel.py, test_refine_kernel.py). The kernel's
scratch (its codes) is one buffer per thread; the rows it fills are the result's own.
"""

from __future__ import annotations

import math
import threading
from array import array

import numpy as np

from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE
from photogeom.parallelogram import _direct
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._result import OrientationResult
from photogeom.parallelogram._single import Single
from photogeom.parallelogram._single_result import single_result

__all__ = ["EXTERIOR", "solve_single"]

EXTERIOR = ("projection_centre", "rotation_matrix", "scale")  # the angles: _result
_SCALE = _direct.OUT_SCALE  # the column of the scale (NaN: no pose)
_REFINE_ONE = array("b", [1])  # the refinement's "todo" of one problem (read only)
_SCRATCH = threading.local()


def _codes() -> array[int]:
    """This thread's code buffer of one problem (int8, as the kernel writes it)."""
    try:
        return _SCRATCH.codes
    except AttributeError:
        _SCRATCH.codes = array("b", [0])
        return _SCRATCH.codes


def solve_single(one: Single | None) -> OrientationResult | None:
    """One problem with a given focal length, whole (or no) object points and no further
    image; refined only with whole object points: one call of the kernel (and one of the
    refinement), the result from views of their rows. None for None, for object points
    that are not all finite, and when a compiled stage did not finish the problem, so that
    the general path gives the result or the message.

    Examples
    --------
    >>> from photogeom.parallelogram._single import single_problem
    >>> xy = [[-80.0, -60.0], [90.0, -50.0], [70.0, 70.0], [-60.0, 50.0]]
    >>> one = single_problem(xy, "photo", None, 200.0, "parallelogram", None, 1.0, 0.05,
    ...                      None, False, "raise")
    >>> round(float(solve_single(one).width_height_ratio), 4)
    1.1762
    >>> line = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]  # the kernel refuses it
    >>> solve_single(single_problem(line, "photo", None, 200.0, "parallelogram", None, 1.0,
    ...                             0.05, None, False, "raise")) is None
    True
    """
    if one is None:
        return None
    table, codes, obj = np.empty(kl.N_OUT), _codes(), one.object_points
    # the positional arguments of _direct.solve, as _kernel_layout.run_kernel passes them:
    # xy, c, sigma, obj, its stride, validate_only, test, impose, alpha, the collinear
    # tolerance, out, codes, adjusted (None: the corners step 1 used are not an output);
    # the right angle is not imposed on the start of the refinement, as in a batch
    # (_orient._direct): the refinement replaces the direct solution
    _direct.solve(
        one.xy,
        one.focal_length,
        one.sigma,
        obj,
        0,
        False,
        True,
        one.impose and not one.refine,
        one.alpha,
        COLLINEAR_TOLERANCE,
        table,
        codes,
        None,
    )
    if codes[0] != kl.CODE_OK or (obj is not None and math.isnan(table[_SCALE])):
        return None  # refused, or object points not all finite: the general path says why
    extra = second = None
    if one.refine:
        assert obj is not None  # single_problem and single_from_problem see to it
        extra, second = np.empty(kr.N_REF), np.empty(kr.N_SECOND)
        _direct.refine(
            one.xy,
            one.focal_length,
            one.sigma,
            obj,
            0,
            _REFINE_ONE,
            table,
            extra,
            second,
            codes,
            *kr.REFINE_SETTINGS,
        )
        if codes[0] != kr.REFINE_OK:
            return None  # for the numpy engine, which gives the result or the message
    return single_result(one, table, extra, second)
