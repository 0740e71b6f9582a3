"""The compiled refinement (``_direct.refine``) described once: its output columns and a
typed wrapper that calls it (split across the CPU cores for large batches).

``_direct.refine`` is :func:`~photogeom.parallelogram.refine_parallelogram` for the problems
of the default call of orient_parallelogram: all four object points known, the focal
length given. It is the resection of the numpy engine (``_refinement_engine``: the 6 x 6
normal equations of the rotation increment and the projection centre, the trust region,
the equilibration and the condition test), the parameters' covariance and the second
minimum of the planar ambiguity, one problem at a time in C. It starts from the direct
solution in the kernel's table (``_kernel_layout``) and writes the refined pose and shape
back into that row; the parameters' covariance (with what the outputs' covariances need)
go to a row of :data:`N_REF` floats (:data:`REFINE_COLUMNS`), the second minimum to a row of
a table of its own, written only where one was found (:data:`SECOND_COLUMNS`). The
covariance of each output is computed from those rows by :func:`output_covariances` (the C
function ``_direct.covariances``) when it is first read (``_kernel_covariance``). A
problem it cannot judge (a singular system, an iteration that does not converge, a start
refine_parallelogram would refuse) gets :data:`REFINE_GENERAL`, its row untouched, for the
numpy engine, which gives the message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.parallelogram import _direct
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram._refinement_engine import (
    MAX_ITERATIONS,
    MAX_STEP,
    NEAR_AFFINE_RMS,
    RCOND,
    SECOND_ITERATIONS,
    STEP_TOLERANCE,
)

__all__ = [
    "COVARIANCES",
    "COVARIANCE_NAMES",
    "N_REF",
    "N_SECOND",
    "REFINE_COLUMNS",
    "REFINE_GENERAL",
    "REFINE_OK",
    "REFINE_SKIPPED",
    "SECOND_COLUMNS",
    "SECOND_FOUND",
    "RefineOutput",
    "output_covariances",
    "refine_columns",
    "refine_row",
    "row_covariances",
    "run_refine",
    "second_columns",
]

#: The columns of the refinement's row: (name, trailing shape, the C constant of the first
#: column). The output covariances are J Q J^T of the parameter covariance Q (the rotation
#: increment, the projection centre), computed from Q, the corners in the photo frame and
#: the rotation when first read (:func:`output_covariances`); the second minimum's columns
#: are named as in SecondSolution (with a ``second_`` prefix).
REFINE_COLUMNS: tuple[tuple[str, tuple[int, ...], int], ...] = (
    ("parameter_covariance", (21,), _direct.REF_PARAMETERS),  # lower triangle, by rows
    ("camera_corners", (4, 3), _direct.REF_CORNERS),  # p_i = R^T (X_i - X0)
    ("rotation_matrix", (3, 3), _direct.REF_ROTATION),
    ("second_found", (), _direct.REF_SECOND_FOUND),
    ("iterations", (), _direct.REF_ITERATIONS),
)
#: The columns of the second minimum's row, in a table of its own (:data:`N_SECOND` floats
#: a problem) that the kernel writes only where ``second_found`` is 1: the pages of the
#: other rows are not touched.
SECOND_COLUMNS: tuple[tuple[str, tuple[int, ...], int], ...] = (
    ("second_model_points", (4, 3), _direct.SECOND_MODEL),
    ("second_rotation_matrix", (3, 3), _direct.SECOND_ROTATION),
    ("second_projection_centre", (3,), _direct.SECOND_CENTRE),
    ("second_residual_rms", (), _direct.SECOND_RMS),
)
#: The covariances the refinement gives, in the order of the numpy engine: name -> (the
#: kernel's COV_* constant, the shape of one problem's matrix).
COVARIANCES: dict[str, tuple[int, tuple[int, ...]]] = {
    "model_points": (_direct.COV_MODEL, (12, 12)),
    "distances": (_direct.COV_DISTANCES, (4, 4)),
    "width_height_ratio": (_direct.COV_RATIO, ()),
    "angle_deg": (_direct.COV_ANGLE, ()),
    "projection_centre": (_direct.COV_CENTRE, (3, 3)),
    "omega_phi_kappa_deg": (_direct.COV_OPK, (3, 3)),
}
COVARIANCE_NAMES = tuple(COVARIANCES)


def _row_places() -> tuple[tuple[str, int, slice, tuple[int, ...]], ...]:
    """Where each covariance of one problem goes in one buffer of all (row_covariances)."""
    places, start = [], 0
    for name, (which, shape) in COVARIANCES.items():
        places.append((name, which, slice(start, start + math.prod(shape)), shape))
        start += math.prod(shape)
    return tuple(places)


_ROW_PLACES = _row_places()
_ROW_WIDTH = _ROW_PLACES[-1][2].stop
N_REF = _direct.N_REF
N_SECOND = _direct.N_SECOND
REFINE_OK = _direct.REFINE_OK
REFINE_SKIPPED = _direct.REFINE_SKIPPED  # not asked for
REFINE_GENERAL = _direct.REFINE_GENERAL  # for the numpy engine
SECOND_FOUND = _direct.REF_SECOND_FOUND  # the column: 1.0 where a second minimum was found

#: the engine's constants, in the order of the C function's last arguments (also the
#: one-problem call of ``_fast_path``)
REFINE_SETTINGS: tuple[Any, ...] = (
    MAX_ITERATIONS,
    SECOND_ITERATIONS,
    STEP_TOLERANCE,
    RCOND,
    MAX_STEP,
    NEAR_AFFINE_RMS,
)


_OFFSETS = kl.column_offsets(REFINE_COLUMNS, N_REF, "_kernel_refine")
_SECOND_OFFSETS = kl.column_offsets(SECOND_COLUMNS, N_SECOND, "_kernel_refine")


def _views(rows: FloatArray, offsets: dict[str, kl.Column]) -> dict[str, FloatArray]:
    lead = rows.shape[:-1]
    return {
        name: rows[..., where] if not shape else rows[..., where].reshape(*lead, *shape)
        for name, (where, shape) in offsets.items()
    }


def refine_columns(extra: FloatArray) -> dict[str, FloatArray]:
    """Every column of refinement rows ``extra`` (..., N_REF) as a view (..., *shape)."""
    return _views(extra, _OFFSETS)


def second_columns(second: FloatArray) -> dict[str, FloatArray]:
    """Every column of second-minimum rows ``second`` (..., N_SECOND) as a view."""
    return _views(second, _SECOND_OFFSETS)


_ROW_INDEX: dict[tuple[str, ...], tuple[tuple[Any, tuple[int, ...]], ...]] = {}


def refine_row(row: FloatArray, names: tuple[str, ...]) -> list[FloatArray]:
    """The columns ``names`` of one refinement row (N_REF,) or, for the ``second_*``
    columns, of its second-minimum row (N_SECOND,), in that order: 0-d views for the scalar
    columns, shaped views for the others (the one-problem path)."""
    index = _ROW_INDEX.get(names)
    if index is None:
        offsets = _OFFSETS | _SECOND_OFFSETS
        index = _ROW_INDEX[names] = tuple(
            (where, shape) if shape else ((where, Ellipsis), shape)
            for where, shape in (offsets[k] for k in names)
        )
    return [row[where] if not shape else row[where].reshape(shape) for where, shape in index]


class RefineOutput(NamedTuple):
    """What the refinement wrote for n problems (the table was refined in place)."""

    extra: FloatArray  # (n, N_REF): the REFINE_COLUMNS
    second: FloatArray  # (n, N_SECOND): the SECOND_COLUMNS, written where second_found is 1
    codes: NDArray[np.int8]  # (n,): a REFINE_* per problem


def run_refine(
    table: FloatArray,
    xy: FloatArray,
    focal_length: FloatArray,
    sigma: FloatArray,
    object_points: FloatArray,
    todo: NDArray[np.bool_] | None = None,
) -> RefineOutput:
    """Refine n problems from their direct solution in ``table`` (n, N_OUT), in place.

    xy (n, 4, 2) photo coordinates, focal_length and sigma (n,), object_points (12,) or
    (4, 3) for all problems or (n, 4, 3), every coordinate known; ``todo`` (n,) the rows
    to refine (all when None). The positional arguments of ``_direct.refine`` are, in
    order: xy (n, 8), c, sigma, obj, its stride (0 or 12), todo (n,) int8, table, extra
    (n, N_REF), second (n, N_SECOND), codes (n,) int8 and the engine's constants; all
    C-contiguous.

    Examples
    --------
    A 4 m x 3 m rectangle seen from 10 m, its corners 0.5 px off the exact projection:

    >>> import numpy as np
    >>> from photogeom.core.camera import FrameCamera
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> from photogeom.parallelogram import _kernel_layout as kl
    >>> from photogeom.parallelogram._kernel_refine import run_refine, output_covariances
    >>> P = np.array([[0.0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    >>> camera = FrameCamera(1000.0, [2.0, 1.5, 10.0], matrix_from_opk([0.3, -0.2, 0.5]))
    >>> xy = camera.project(P)[None] + [[0.5, -0.5], [-0.5, 0.5], [0.5, 0.5], [-0.5, -0.5]]
    >>> c, sigma = np.array([1000.0]), np.array([0.5])
    >>> direct = kl.run_kernel(xy, c, sigma, P, test=True)
    >>> out = run_refine(direct.table, xy, c, sigma, P)
    >>> centre = output_covariances(out.extra, ["projection_centre"])["projection_centre"]
    >>> out.codes.tolist(), centre.shape
    ([0], (1, 3, 3))
    >>> error = kl.column(direct.table, "projection_centre")[0] - [2.0, 1.5, 10.0]
    >>> std = np.sqrt(np.diag(centre[0]))
    >>> std.round(3).tolist(), bool(np.all(np.abs(error) < 3 * std))
    ([0.077, 0.078, 0.009], True)
    """
    n = len(table)
    xy8 = np.ascontiguousarray(xy, dtype=np.float64).reshape(n, 8)
    c = np.ascontiguousarray(focal_length, dtype=np.float64).reshape(n)
    sig = np.ascontiguousarray(sigma, dtype=np.float64).reshape(n)
    obj = np.ascontiguousarray(object_points, dtype=np.float64)
    stride = 0 if obj.size == 12 else 12
    obj = obj.reshape(12) if stride == 0 else obj.reshape(n, 12)
    flags = np.ones(n, dtype=np.int8) if todo is None else np.ascontiguousarray(todo, np.int8)
    extra, codes = np.empty((n, N_REF)), np.empty(n, dtype=np.int8)
    second = np.empty((n, N_SECOND))  # only the rows with a second minimum are written

    def rows(a: int, b: int) -> None:
        part_obj = obj if stride == 0 else obj[a:b]
        _direct.refine(
            xy8[a:b],
            c[a:b],
            sig[a:b],
            part_obj,
            stride,
            flags[a:b],
            table[a:b],
            extra[a:b],
            second[a:b],
            codes[a:b],
            *REFINE_SETTINGS,
        )

    kl.run_in_parts(rows, n, kl.ROWS_PER_THREAD_REFINE)
    return RefineOutput(extra, second, codes)


def output_covariances(extra: FloatArray, names: Iterable[str]) -> dict[str, FloatArray]:
    """The covariances ``names`` (of :data:`COVARIANCE_NAMES`) of every refinement row
    ``extra`` (n, N_REF), each (n, *shape): J Q J^T of each row's parameter covariance Q for
    the output's Jacobian J, NaN for the rows the refinement did not finish; one pass over
    the rows for all of them, split across the CPU cores for large batches, each row alone
    (its bits do not depend on the split).

    Examples
    --------
    >>> import numpy as np
    >>> extra = np.full((2, N_REF), np.nan)  # two rows the refinement did not finish
    >>> cov = output_covariances(extra, ["projection_centre", "width_height_ratio"])
    >>> cov["projection_centre"].shape, bool(np.isnan(cov["width_height_ratio"]).all())
    ((2, 3, 3), True)
    """
    extra = np.ascontiguousarray(extra, dtype=np.float64).reshape(-1, N_REF)
    n = len(extra)
    made = {name: np.empty((n, math.prod(COVARIANCES[name][1]))) for name in names}
    outs: list[FloatArray | None] = [None] * len(COVARIANCES)
    for name, out in made.items():
        outs[COVARIANCES[name][0]] = out

    def rows(a: int, b: int) -> None:
        _direct.covariances(extra[a:b], [None if o is None else o[a:b] for o in outs])

    kl.run_in_parts(rows, n, kl.ROWS_PER_THREAD_COVARIANCE)
    return {name: out.reshape(n, *COVARIANCES[name][1]) for name, out in made.items()}


def row_covariances(row: FloatArray) -> dict[str, FloatArray]:
    """Every output covariance of one refinement row (N_REF,), from one call of the kernel:
    views (0-d for the variances) of one buffer (the one-problem path).

    Examples
    --------
    >>> import numpy as np
    >>> cov = row_covariances(np.full(N_REF, np.nan))  # a row the refinement did not finish
    >>> cov["model_points"].shape, cov["angle_deg"].shape
    ((12, 12), ())
    """
    out = np.empty(_ROW_WIDTH)
    parts: list[FloatArray | None] = [None] * len(_ROW_PLACES)
    views = {}
    for name, which, where, shape in _ROW_PLACES:
        parts[which] = out[where]
        views[name] = out[where].reshape(shape)
    _direct.covariances(row, parts)
    return views
