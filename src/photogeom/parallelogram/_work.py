"""A flattened batch of parallelogram problems on its way through the stages of
:func:`~photogeom.parallelogram.orient_parallelogram` (van den Heuvel 1997, sections 3-7):
the arguments broadcast to n rows, the kernel's columns, and the parts of the result
filled in by each stage.
"""

from __future__ import annotations

import math
from collections.abc import MutableMapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import InputError
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram._batch import Batch, flat
from photogeom.parallelogram._images import FurtherImage, flatten_images
from photogeom.parallelogram._problem import OBJECT_INF_MESSAGE, Problem
from photogeom.parallelogram._shape_lines import Layout

__all__ = ["Work", "fail_infinite_objects", "flatten"]


@dataclass(eq=False, slots=True)
class Work:
    """A flattened batch of n problems on its way through the stages (mutable)."""

    inp: Problem
    n: int
    batch: Batch
    xy: FloatArray  # (n, 4, 2)
    c: FloatArray  # (n,), NaN until estimated
    sigma: FloatArray  # (n,)
    objects: FloatArray | None = None  # (n, 4, 3)
    kernel_objects: FloatArray | None = None
    complete: Any = None  # (n,) bools; None until run_kernel where the parser left it
    xy2: FloatArray | None = None  # (n, 4, 2): the second image
    c2: FloatArray | None = None
    source: str = "given"
    impose_deferred: bool = False  # the right angle only on the rows the kernel's refinement left
    kernel: kl.KernelOutput | None = None
    views: dict[str, FloatArray] = field(default_factory=dict)  # the kernel's columns
    xy_used: FloatArray | None = None  # the corners step 1 used (adjusted with impose)
    general_rows: NDArray[np.intp] | None = None  # the rows step 1 solved in numpy
    rewritten: list[NDArray[np.intp]] = field(default_factory=list)  # step 1's outputs, by numpy
    rectangularity: dict[str, Any] | None = None
    exterior: dict[str, FloatArray] | None = None
    relative: dict[str, FloatArray] | None = None
    covariance: MutableMapping[str, FloatArray] = field(default_factory=dict)
    second: dict[str, FloatArray] | None = None
    xy_direct: FloatArray | None = None  # (n, 4, 2): corners adjusted to the shape conditions
    sigma_focal: FloatArray | None = None  # (n,): of an estimated focal length (conditions)
    shape_test: dict[str, Any] | None = None  # the chi-square test of the shape conditions
    images: list[FurtherImage] = field(default_factory=list)  # the further images
    relatives: list[dict[str, FloatArray]] | None = None  # section 7, one per further image
    image_tests: list[Any] | None = None  # the shape test of each further image
    plane_objects: FloatArray | None = None  # (n, 4, 3): from a known distance
    obs: FloatArray | None = None  # (n, m): sides and lines, photo frame (else the corners)
    layout: Layout | None = None  # where they are in obs
    adjusted_obs: FloatArray | None = None  # (n, m): obs adjusted to the conditions

    def run_kernel(self, *, test: bool, impose: bool) -> kl.KernelOutput:
        """The direct solution of every problem; its columns as ``views``; and which rows'
        object points are all known where the parser left that to the kernel."""
        by_kernel = self.complete is None and self.objects is not None
        self.kernel = kl.run_kernel(
            self.xy if self.xy_direct is None else self.xy_direct,
            self.c,
            self.sigma,
            self.kernel_objects,
            test=test,
            impose=impose,
            alpha=self.inp.alpha,
            known=by_kernel,
        )
        if by_kernel:
            assert self.kernel.known is not None  # points per problem (the parser's case)
            self.complete = self.kernel.known == kl.OBJECT_KNOWN
            fail_infinite_objects(self, np.flatnonzero(self.kernel.known == kl.OBJECT_INF))
        self.views = kl.columns(self.kernel.table)
        return self.kernel

    def column(self, name: str) -> FloatArray:
        """A column of the kernel's table (a writable view, n first)."""
        return self.views[name]


def flatten(inp: Problem) -> Work:
    """The problems flattened to n = prod(lead) rows, every argument broadcast."""
    lead = inp.lead
    n = math.prod(lead)
    w = Work(
        inp=inp,
        n=n,
        batch=Batch(n, inp.errors, lead),
        xy=np.ascontiguousarray(inp.xy, dtype=np.float64).reshape(n, 4, 2),
        c=np.full(n, np.nan) if inp.focal_length is None else flat(inp.focal_length, lead, n, ()),
        sigma=flat(inp.sigma, lead, n, ()),
        kernel_objects=inp.kernel_objects,
    )
    if inp.object_points is not None:
        if inp.object_points.ndim == 2:
            w.objects = np.broadcast_to(inp.object_points, (n, 4, 3))
            w.complete = np.broadcast_to(inp.complete, (n,))
        else:
            # read only: a view of the parsed input where it has the batch's shape
            w.objects = w.kernel_objects = flat(inp.object_points, lead, n, (4, 3), copy=False)
            # every coordinate known: found by the parser or (None) by the kernel
            # (run_kernel); a row with an inf fails alone
            if inp.complete is not None:
                w.complete = np.broadcast_to(inp.complete, lead).reshape(n)
                unknown = np.flatnonzero(~w.complete)
                inf = np.isinf(w.objects[unknown]).any(axis=(-2, -1))
                fail_infinite_objects(w, unknown[inf])
    if inp.measured_lines:
        head = w.xy.reshape(n, 8) if inp.sides is None else flat(inp.sides, lead, n, (4, 4))
        n1 = n2 = 0
        parts = [head.reshape(n, -1)]
        if inp.lines is not None:
            n1, n2 = len(inp.lines[0]), len(inp.lines[1])
            parts += [np.broadcast_to(seg.reshape(1, -1), (n, seg.size)) for seg in inp.lines]
        w.obs = np.ascontiguousarray(np.concatenate(parts, axis=-1))
        w.layout = Layout(sides=inp.sides is not None, n1=n1, n2=n2)
    w.images = flatten_images(inp, n)
    if w.images:
        w.xy2, w.c2 = w.images[0].xy, w.images[0].c
    return w


def fail_infinite_objects(w: Work, rows: NDArray[np.intp]) -> None:
    """The problems ``rows`` whose own object points hold an inf fail (the others are
    solved; with errors="raise" the first raises, naming its problem)."""
    for i in rows.tolist():
        w.batch.fail(i, InputError(OBJECT_INF_MESSAGE))
