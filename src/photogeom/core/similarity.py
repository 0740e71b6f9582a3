"""The 3-D similarity transformation (absolute orientation) from point pairs.

``target ~ scale * R @ source + translation`` in the least-squares sense, by the SVD method
of Umeyama (1991), "Least-squares estimation of transformation parameters between two point
patterns", IEEE PAMI 13(4), eqs. (34)-(42), with optional weights; batched over leading
dimensions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = ["Similarity", "similarity_transform"]


@dataclass(frozen=True)
class Similarity:
    """``X_target = scale * rotation @ X_source + translation``.

    Attributes
    ----------
    scale : ndarray, shape (...)
    rotation_matrix : ndarray, shape (..., 3, 3)
    translation : ndarray, shape (..., 3)
    residuals : ndarray, shape (..., N, 3)
        ``target - transformed source``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.similarity import similarity_transform
    >>> src = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> fit = similarity_transform(src, 2.0 * src + [10.0, 0.0, 0.0])
    >>> round(float(fit.scale), 12), fit.translation.round(12) + 0.0
    (2.0, array([10.,  0.,  0.]))
    """

    scale: FloatArray
    rotation_matrix: FloatArray
    translation: FloatArray
    residuals: FloatArray

    def __call__(self, points: ArrayLike) -> FloatArray:
        """Transform source points (..., M, 3) into the target system."""
        X = as_array(points, "points", (None, 3))
        return (
            self.scale[..., None, None] * np.einsum("...ij,...nj->...ni", self.rotation_matrix, X)
            + self.translation[..., None, :]
        )


def _normalised_weights(weights: ArrayLike | None, shape: tuple[int, ...], n: int) -> FloatArray:
    """Weights (..., n) of the point pairs divided by their sum; refuses negative ones."""
    if weights is None:
        w = np.ones((*shape, n))
    else:
        w = as_array(weights, "weights", (n,))
        if np.any(w < 0):
            raise InputError("weights: must be non-negative")
        w = np.broadcast_to(w, (*np.broadcast_shapes(shape, w.shape[:-1]), n))
    wsum = np.sum(w, axis=-1)
    if np.any(np.sum(w > 0, axis=-1) < 3):
        raise InputError("weights: at least three point pairs need a positive weight")
    return np.asarray(w / wsum[..., None], dtype=np.float64)


def similarity_transform(
    source: ArrayLike,
    target: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    with_scale: bool = True,
) -> Similarity:
    """Least-squares similarity (7 parameters; 6 with ``with_scale=False``).

    Parameters
    ----------
    source, target : array-like, shape (..., N, 3)
        Corresponding points, N >= 3, not all on one line.
    weights : array-like, shape (..., N), optional
        Non-negative weights of the pairs (at least three positive).
    with_scale : bool
        Estimate the scale (default) or fix it to 1 (rigid motion).

    Returns
    -------
    Similarity

    Raises
    ------
    InputError
        Mismatched shapes, fewer than 3 points, negative weights.
    DegenerateConfigurationError
        The (weighted) source or target points lie on one line.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> from photogeom.core.similarity import similarity_transform
    >>> src = np.array([[0.0, 0, 0], [4, 0, 0], [0, 3, 0], [1, 1, 2]])
    >>> R = matrix_from_opk([0.1, 0.2, 0.3])
    >>> fit = similarity_transform(src, 1.5 * src @ R.T + [5.0, 6.0, 7.0])
    >>> round(float(fit.scale), 12), bool(np.allclose(fit.rotation_matrix, R))
    (1.5, True)
    >>> float(np.abs(fit.residuals).max()) < 1e-12
    True
    """
    A = as_array(source, "source", (None, 3))
    B = as_array(target, "target", (None, 3))
    if A.shape[-2] != B.shape[-2]:
        raise InputError(
            f"target: expected {A.shape[-2]} points like source, got {B.shape[-2]} points"
        )
    n = A.shape[-2]
    if n < 3:
        raise InputError(f"source: need at least 3 point pairs, got {n}")
    wn = _normalised_weights(weights, np.broadcast_shapes(A.shape[:-2], B.shape[:-2]), n)
    ma = np.einsum("...n,...ni->...i", wn, A)
    mb = np.einsum("...n,...ni->...i", wn, B)
    a = A - ma[..., None, :]
    b = B - mb[..., None, :]
    var_a = np.einsum("...n,...ni,...ni->...", wn, a, a)
    cov = np.einsum("...n,...ni,...nj->...ij", wn, b, a)  # eq. (38)
    U, d, Vt = np.linalg.svd(cov)
    sa = np.linalg.svd(np.sqrt(wn)[..., None] * a, compute_uv=False)
    sb = np.linalg.svd(np.sqrt(wn)[..., None] * b, compute_uv=False)
    if np.any(sa[..., 1] <= 1e-12 * sa[..., 0]) or np.any(sb[..., 1] <= 1e-12 * sb[..., 0]):
        raise DegenerateConfigurationError(
            "source: the points lie on one line, so the rotation about it is not fixed"
        )
    S = np.ones((*d.shape[:-1], 3))
    S[..., 2] = np.where(np.linalg.det(U) * np.linalg.det(Vt) < 0, -1.0, 1.0)  # eq. (39)
    R = np.einsum("...ij,...j,...jk->...ik", U, S, Vt)  # eq. (40)
    scale = np.sum(d * S, axis=-1) / var_a if with_scale else np.ones(d.shape[:-1])  # eq. (42)
    t = mb - scale[..., None] * np.einsum("...ij,...j->...i", R, ma)  # eq. (41)
    fitted = scale[..., None, None] * np.einsum("...ij,...nj->...ni", R, A) + t[..., None, :]
    return Similarity(scale=scale, rotation_matrix=R, translation=t, residuals=B - fitted)
