"""The compiled kernel ``_direct.c`` described once: its inputs, its output columns, and a
typed wrapper that calls it (split across the CPU cores for large batches).

The kernel solves, per problem, the validation of the corners, the rectangularity test of
van den Heuvel (1997), eq. (20), the adjustment that imposes the right angle, step 1
(distance ratios, eq. 4; the model, eq. 5; shape, eqs. 17-18) and step 2 (the Cayley
similarity, eqs. 22-26). It writes one row of :data:`N_OUT` floats per problem; the columns
are named in :data:`OUTPUT_COLUMNS`, from which every slice is computed; what follows from
them alone is not a column (omega, phi, kappa: from the rotation when first read, in
``_result``; the test's acceptance: ``p_value >= alpha``). A problem it does not finish
gets a code (``CODE_*``) naming the stage, and the general numpy functions give the result
or the message.
"""

from __future__ import annotations

import itertools
import math
import operator
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE
from photogeom.parallelogram import _direct

__all__ = [
    "CODE_FLAT_ANGLE",
    "CODE_IMPOSE",
    "CODE_NOT_FINITE",
    "CODE_OK",
    "CODE_QUADRILATERAL",
    "CODE_STEP1",
    "CODE_STEP2",
    "N_OUT",
    "OBJECT_INF",
    "OBJECT_KNOWN",
    "OBJECT_PARTLY",
    "OUTPUT_COLUMNS",
    "ROWS_PER_THREAD_COVARIANCE",
    "ROWS_PER_THREAD_REFINE",
    "Column",
    "KernelOutput",
    "column",
    "column_offsets",
    "columns",
    "cores",
    "pool",
    "row_columns",
    "rows_finite",
    "run_in_parts",
    "run_kernel",
]

#: The output columns of one problem, in order: (name, trailing shape, the C constant of the
#: first column). Names are those of the result (photogeom.parallelogram.OrientationResult).
OUTPUT_COLUMNS: tuple[tuple[str, tuple[int, ...], int], ...] = (
    ("statistic", (), _direct.OUT_STATISTIC),  # eq. (20): |z|
    ("p_value", (), _direct.OUT_P_VALUE),
    ("imposed", (), _direct.OUT_IMPOSED),  # 1.0 where the right angle was imposed
    ("distances", (4,), _direct.OUT_DISTANCES),  # eq. (4), distances[0] == 1
    ("model_points", (4, 3), _direct.OUT_MODEL),  # eq. (5), |P1| == 1
    ("width_height_ratio", (), _direct.OUT_RATIO),  # eq. (17)
    ("angle_deg", (), _direct.OUT_ANGLE_DEG),  # eq. (18)
    ("rotation_matrix", (3, 3), _direct.OUT_ROTATION),  # eq. (24), row-major
    ("projection_centre", (3,), _direct.OUT_CENTRE),  # eq. (26)
    ("scale", (), _direct.OUT_SCALE),  # eq. (22)
)


class Column(NamedTuple):
    """Where a named column is in a row: an index (a number) or a slice, and its shape."""

    where: int | slice
    shape: tuple[int, ...]


def column_offsets(
    columns: tuple[tuple[str, tuple[int, ...], int], ...], width: int, owner: str
) -> dict[str, Column]:
    """The places of ``columns`` ((name, trailing shape, the C constant of the first
    column), in order) in a row of ``width`` numbers, from their widths; checked against
    the kernel's own constants (ImportError of ``owner`` where they disagree)."""
    out, start = {}, 0
    for name, shape, c_start in columns:
        if start != c_start:  # pragma: no cover - the table and _direct.c disagree
            raise ImportError(f"{owner}: column {name} starts at {c_start}, not {start}")
        size = math.prod(shape)
        out[name] = Column(start if not shape else slice(start, start + size), shape)
        start += size
    if start != width:  # pragma: no cover
        raise ImportError(f"{owner}: {start} columns, the kernel writes {width}")
    return out


_COLUMNS = column_offsets(OUTPUT_COLUMNS, _direct.N_OUT, "_kernel_layout")
N_OUT = _direct.N_OUT
CODE_OK = _direct.CODE_OK
CODE_NOT_FINITE = _direct.CODE_NOT_FINITE  # NaN or inf among the corners
CODE_QUADRILATERAL = _direct.CODE_QUADRILATERAL  # collinear, self-intersecting, not convex
CODE_FLAT_ANGLE = _direct.CODE_FLAT_ANGLE  # the angle at P1 does not depend on the corners
CODE_IMPOSE = _direct.CODE_IMPOSE  # the adjustment to a right angle did not converge
CODE_STEP1 = _direct.CODE_STEP1  # a distance ratio not positive, or an output not finite
CODE_STEP2 = _direct.CODE_STEP2  # collinear points, or the scale iteration did not settle
OBJECT_PARTLY = _direct.OBJECT_PARTLY  # a problem's own object points: some unknown (NaN)
OBJECT_KNOWN = _direct.OBJECT_KNOWN  # ... all twelve coordinates finite
OBJECT_INF = _direct.OBJECT_INF  # ... one of them +-inf


def column(table: FloatArray, name: str) -> FloatArray:
    """The column ``name`` of kernel rows ``table`` (..., N_OUT) as a writable view of
    shape (..., *trailing shape); ``()``-shaped columns of one row are 0-d views."""
    where, shape = _COLUMNS[name]
    if not shape:
        return table[..., where]
    return table[..., where].reshape(*table.shape[:-1], *shape)


_VIEWS = tuple((name, *_COLUMNS[name]) for name, _, _ in OUTPUT_COLUMNS)

#: Step 1's outputs (distances, model points, ratio, angle) are one block of each row.
_STEP1_BLOCK = slice(_COLUMNS["distances"].where.start, _COLUMNS["angle_deg"].where + 1)  # type: ignore[union-attr, operator]


def step1_finite(table: FloatArray) -> NDArray[np.bool_]:
    """Rows of ``table`` (n, N_OUT) whose step-1 outputs (distances, model points, ratio,
    angle: one block of each row) are all finite.

    The kernel's ``finite_rows`` sums the block of each row in one pass: the sum is finite
    exactly when its terms are (NaN and inf propagate), unless finite terms overflow, which
    is itself a solution that overflowed.
    """
    table = np.ascontiguousarray(table, dtype=np.float64)
    out = np.empty(len(table), dtype=bool)
    first, stop = _STEP1_BLOCK.start, _STEP1_BLOCK.stop

    def rows(a: int, b: int) -> None:
        _direct.finite_rows(table[a:b], first, stop, out[a:b])

    run_in_parts(rows, len(table), _ROWS_PER_THREAD)  # a pass over memory: split as the kernel
    return out


def rows_finite(a: FloatArray) -> NDArray[np.bool_]:
    """Rows of ``a`` (n, width) float64 whose every entry is finite: the kernel's
    ``finite_rows`` (one pass, the sum of each row), and where that sum is not finite
    numpy's test of the row's entries (finite entries whose sum overflows).

    Examples
    --------
    >>> import numpy as np
    >>> rows_finite(np.array([[1.0, 2.0], [np.nan, 0.0], [1e308, 1e308]])).tolist()
    [True, False, True]
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    out = np.empty(len(a), dtype=bool)
    if len(a):
        _direct.finite_rows(a, 0, a.shape[1], out)
    check = np.flatnonzero(~out)
    if check.size:
        out[check] = np.isfinite(a[check]).all(axis=-1)
    return out


def columns(table: FloatArray) -> dict[str, FloatArray]:
    """Every column of kernel rows ``table`` (n, N_OUT) as a writable view (n, *shape)."""
    n = len(table)
    return {
        name: table[:, where] if len(shape) < 2 else table[:, where].reshape(n, *shape)
        for name, where, shape in _VIEWS
    }


_RowGetter = tuple["operator.itemgetter[Any]", tuple[tuple[int, tuple[int, ...]], ...]]
_ROW_GETTERS: dict[tuple[str, ...], _RowGetter] = {}


def _row_getter(names: tuple[str, ...]) -> _RowGetter:
    """One itemgetter for the columns ``names`` of a row (0-d views by ``[k, ...]``) and
    the positions of the columns that need a reshape, with their shapes."""
    cols = [_COLUMNS[k] for k in names]
    index = [c.where if isinstance(c.where, slice) else (c.where, Ellipsis) for c in cols]
    reshape = tuple((i, c.shape) for i, c in enumerate(cols) if len(c.shape) > 1)
    return operator.itemgetter(*index), reshape


def row_columns(row: FloatArray, names: tuple[str, ...]) -> list[FloatArray]:
    """The columns ``names`` (two or more) of one kernel row (N_OUT,), in that order: 0-d
    views for the scalar columns, (k,) or (k, m) views for the others (the one-problem
    path, where every microsecond counts)."""
    spec = _ROW_GETTERS.get(names)
    if spec is None:
        spec = _ROW_GETTERS[names] = _row_getter(names)
    views = list(spec[0](row))
    for i, shape in spec[1]:
        views[i] = views[i].reshape(shape)
    return views


class KernelOutput(NamedTuple):
    """What the kernel wrote for n problems."""

    table: FloatArray  # (n, N_OUT): the OUTPUT_COLUMNS
    codes: NDArray[np.int8]  # (n,): a CODE_* per problem
    adjusted: FloatArray | None  # (n, 4, 2): the corners step 1 used (with impose)
    known: NDArray[np.int8] | None  # (n,): an OBJECT_* per problem (with known=True)


#: Batches of at least twice this many problems are split across the CPU cores (the
#: kernel releases the GIL).
_ROWS_PER_THREAD = 20_000
#: ... and batches of the refinement (``_kernel_refine``, some microseconds a problem) of
#: at least twice this many.
ROWS_PER_THREAD_REFINE = 1_000
#: ... and the output covariances of the refinement (``_kernel_refine.output_covariances``,
#: tens of nanoseconds a problem) of at least twice this many.
ROWS_PER_THREAD_COVARIANCE = 10_000
_POOL: tuple[int, ThreadPoolExecutor] | None = None  # (the process that made it, the pool)


def cores() -> int:
    """The CPU cores this process may run on (its affinity: ``taskset -c 0`` makes it one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1  # pragma: no cover - not Linux


def pool() -> ThreadPoolExecutor:
    """The threads of the batch kernel; a new pool in a forked child (its threads are gone)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid():
        _POOL = (os.getpid(), ThreadPoolExecutor(cores(), thread_name_prefix="photogeom"))
    return _POOL[1]


def run_in_parts(call: Callable[[int, int], Any], n: int, rows_per_thread: int) -> None:
    """``call(a, b)`` on the rows [a, b) of a batch of n: at once when n is below twice
    ``rows_per_thread`` or the process has one core, else in parts of at least a quarter of
    that, about eight per core, each taken by whichever thread of the pool is free, so that a
    core slowed down by other work takes fewer parts than an idle one (a fixed split waits
    for the slowest half). Each problem is solved alone: the bits do not depend on the parts.
    """
    workers = cores()
    if n < 2 * rows_per_thread or workers <= 1:
        call(0, n)
        return
    size = max(rows_per_thread // 4, -(-n // (8 * workers)))
    size = -(-size // 8) * 8  # whole blocks of the kernel's 8 lanes
    cuts = [*range(0, n, size), n]
    jobs = [pool().submit(call, a, b) for a, b in itertools.pairwise(cuts)]
    for job in jobs:
        job.result()


def run_kernel(
    xy: FloatArray,
    focal_length: FloatArray,
    sigma: FloatArray,
    object_points: FloatArray | None = None,
    *,
    validate_only: bool = False,
    test: bool = False,
    impose: bool = False,
    alpha: float = 0.05,
    known: bool = False,
) -> KernelOutput:
    """The direct solution on n problems: xy (n, 4, 2) photo coordinates (or (4, 2) for one),
    focal_length and sigma (n,) (or () for one), object_points None, (12,) or (4, 3) for
    all problems, or (n, 4, 3).

    The one place that calls ``_direct.solve``, whose positional arguments are, in order:
    xy (n, 8), focal_length (n,), sigma (n,), object_points (None, (12,) with stride 0 or
    (n, 12) with stride 12), the stride, validate_only, test, impose, alpha, the collinear
    tolerance, and the buffers it fills: out (n, N_OUT), codes (n,) int8, adjusted
    (n, 4, 2) or None, and known (n,) int8 or None (with ``known``, for object points per
    problem: an ``OBJECT_*`` each, the kernel's own pass over them); all C-contiguous."""
    xy8 = np.ascontiguousarray(xy, dtype=np.float64)  # (n, 4, 2) read as (n, 8)
    n = xy8.size // 8
    c = np.ascontiguousarray(focal_length, dtype=np.float64)
    sig = np.ascontiguousarray(sigma, dtype=np.float64)
    stride, obj = 0, object_points
    if obj is not None:
        obj = np.ascontiguousarray(obj, dtype=np.float64)
        if obj.size != 12 or known:  # known: points per problem, of one problem too
            stride, obj = 12, obj.reshape(n, 12)
    table, codes = np.empty((n, N_OUT)), np.empty(n, dtype=np.int8)
    adjusted = np.empty((n, 4, 2)) if impose else None
    states = np.empty(n, dtype=np.int8) if known and stride else None
    if n < 2 * _ROWS_PER_THREAD or cores() <= 1:
        _direct.solve(
            xy8,
            c,
            sig,
            obj,
            stride,
            validate_only,
            test,
            impose,
            alpha,
            COLLINEAR_TOLERANCE,
            table,
            codes,
            adjusted,
            states,
        )  # the order of the C function's arguments
        return tuple.__new__(KernelOutput, (table, codes, adjusted, states))  # no Python frame
    res = KernelOutput(table, codes, adjusted, states)
    flags = (validate_only, test, impose, alpha, COLLINEAR_TOLERANCE)
    xy8 = xy8.reshape(n, 8)

    def rows(a: int, b: int) -> None:
        part_obj = obj if obj is None or stride == 0 else obj[a:b]
        parts = (None if part is None else part[a:b] for part in res)
        _direct.solve(xy8[a:b], c[a:b], sig[a:b], part_obj, stride, *flags, *parts)

    run_in_parts(rows, n, _ROWS_PER_THREAD)
    return res
