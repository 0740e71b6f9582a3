"""Guards of the refinement's iteration (van den Heuvel 1997, refined by least squares):
linear systems solved only where they are finite, and the test that stops a problem whose
iteration diverges (the focal length went to 0, a state or the normal equations became
infinite or NaN), with the sentence that says why.
"""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray

if TYPE_CHECKING:
    from photogeom.parallelogram._refinement_engine import State, Structure

__all__ = ["DIVERGED", "divergence", "single_failure", "solve_finite"]

#: why a problem's iteration was stopped as diverged (GroupResult.diverged, 0: it was not)
DIVERGED = {
    1: "the refinement diverged: the focal length went to 0",
    2: "the refinement diverged: a parameter became infinite or NaN",
    3: "the refinement diverged: the normal equations became infinite or NaN",
}


def solve_finite(A: FloatArray, b: FloatArray) -> FloatArray:
    """``A x = b`` for each of n systems (n, k, k), (n, k); NaN for a system with a
    non-finite entry or one that LAPACK cannot solve (minimum-norm where singular)."""
    x = np.full(b.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(A).all(axis=(-2, -1)) & np.isfinite(b).all(axis=-1))
    if ok.size == 0:
        return x
    try:
        x[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
        return x
    except np.linalg.LinAlgError:  # a singular system somewhere: one at a time
        pass
    for i in ok:
        try:
            x[i] = np.linalg.solve(A[i], b[i])
        except np.linalg.LinAlgError:
            with contextlib.suppress(np.linalg.LinAlgError):  # no SVD: x stays NaN
                x[i] = np.linalg.pinv(A[i]) @ b[i]
    return x


def divergence(
    st: Structure, s: State, c_start: FloatArray, broken: NDArray[np.bool_]
) -> NDArray[np.int8]:
    """Which problems of ``s`` (m,) diverged, as a key of :data:`DIVERGED` (0: none): an
    estimated focal length at or below 1e-9 of its start, a state that is not finite, or
    a step that was not (``broken``, from normal equations with infinite or NaN entries)."""
    finite = (
        np.isfinite(s.R).all(axis=(-2, -1))
        & np.isfinite(s.X0).all(axis=-1)
        & np.isfinite(s.z).all(axis=-1)
        & np.isfinite(s.c)
    )
    code = np.zeros(s.c.shape[0], dtype=np.int8)
    code[broken] = 3
    code[~finite] = 2
    if st.estimate_focal:
        code[finite & ~(s.c > 1e-9 * np.abs(c_start))] = 1
    return code


def single_failure(
    diverged: int, singular: bool, object_frame: bool, estimate_focal: bool, iterations: int
) -> str:
    """The sentence for a single problem whose refinement did not converge."""
    if diverged:
        return DIVERGED[diverged]
    if singular:
        what = (
            "the object coordinates do not fix the datum"
            if object_frame and not estimate_focal
            else "the focal length is not estimable (optical axis perpendicular to the "
            "parallelogram) or the object coordinates do not fix the datum"
            if estimate_focal
            else "the corners do not determine the model"
        )
        return f"refine_parallelogram: singular normal equations: {what}"
    return (
        f"refine_parallelogram: the adjustment did not converge in {iterations} "
        "iterations or put corners behind the camera"
    )
