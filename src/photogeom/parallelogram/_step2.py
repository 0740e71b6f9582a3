"""Step 2 of van den Heuvel (1997): the exterior orientation from the model of step 1 and
at least 7 object coordinates (section 6, eqs. 21-26).

The model points ``X_m`` (camera frame, :func:`photogeom.parallelogram._step1.model_points`)
are related to the object points by the similarity ``X - X0 = lambda R X_m`` (eq. 21).
With ``R = (I - S)^-1 (I + S)`` (Cayley, eq. 24, ``S = skew(q)``) this becomes
``(I - S)(X - X0) = (I + S) lambda X_m`` (eq. 23), i.e. per point

    X - lambda X_m = -skew(X + lambda X_m) q + w,    w = (I - S) X0          (eqs. 25, 26)

which is linear in q and w. All coordinates of the corners that are not given are first
completed from the parallelogram (``X_1 + X_3 = X_2 + X_4`` per axis); when some remain
unknown the similarity is solved by Gauss-Newton on the known coordinates from several
starting rotations (the linear Cayley form needs whole points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.rotation import (
    matrix_from_cayley,
    matrix_from_quaternion,
    matrix_from_rotvec,
)
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "ExteriorOrientation",
    "cayley_similarity",
    "complete_parallelogram",
    "exterior_orientation",
]


_AXES = "XYZ"
_PARAMETER_NAMES = (
    "translation along X",
    "translation along Y",
    "translation along Z",
    "scale",
    "rotation about the X axis",
    "rotation about the Y axis",
    "rotation about the Z axis",
)
# Pre-rotations by 180 degrees for the Cayley singularity: identity and about x, y, z.
_PRE_ROTATIONS = np.array(
    [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
)


def _apply(R: FloatArray, X: FloatArray) -> FloatArray:
    return np.einsum("...ij,...nj->...ni", R, X)


def complete_parallelogram(object_points: ArrayLike) -> FloatArray:
    """Fill unknown coordinates (NaN) that the parallelogram fixes: per axis,
    ``X_1 + X_3 = X_2 + X_4``, so one unknown among the four values is determined.

    Parameters
    ----------
    object_points : array-like, shape (..., 4, 3)
        NaN marks an unknown coordinate; inf is refused.

    Examples
    --------
    >>> from photogeom.parallelogram import complete_parallelogram
    >>> nan = float('nan')
    >>> complete_parallelogram([[0, 0, 0], [4, 0, 0], [4, 3, nan], [nan, 3, 0]])
    array([[ 0.,  0.,  0.],
           [ 4.,  0.,  0.],
           [ 4.,  3., -0.],
           [ 0.,  3.,  0.]])
    """
    X = as_array(object_points, "object_points", (4, 3), finite=False)
    if np.any(np.isinf(X)):
        raise InputError("object_points: contains inf (use NaN/null for unknown coordinates)")
    X = X.copy()
    sign = np.array([1.0, -1.0, 1.0, -1.0])[:, None]
    known = ~np.isnan(X)
    one_missing = np.sum(~known, axis=-2) == 1  # (..., 3)
    total = np.nansum(X * sign, axis=-2)  # X1 - X2 + X3 - X4 over the known ones
    fill = -total[..., None, :] / sign  # value making the alternating sum zero
    X = np.where(~known & one_missing[..., None, :], fill, X)
    return X


@dataclass(frozen=True)
class ExteriorOrientation:
    """``X - X0 = scale * R @ X_m`` (eq. 21).

    Attributes
    ----------
    rotation_matrix : ndarray, shape (..., 3, 3)
        R, photo frame to object space.
    projection_centre : ndarray, shape (..., 3)
        X0, object units.
    scale : ndarray, shape (...)
        lambda: object units per model unit (the distance X0-P1 in object units).
    residuals : ndarray, shape (..., 4, 3)
        Given minus fitted object coordinates (NaN where not given).
    redundancy : int
        Number of given coordinates minus 7 (the smallest in a batch).
    ambiguous : ndarray of bool, shape (...)
        True where another orientation fits the given coordinates equally well.
    warnings : tuple of str
        The distinct warnings of the batch.

    Examples
    --------
    >>> from photogeom.parallelogram import exterior_orientation
    >>> from photogeom.core.camera import FrameCamera
    >>> rect = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]], dtype=float)
    >>> cam = FrameCamera(1000.0, [2.0, -8.0, 6.0], np.eye(3))
    >>> model = cam.to_camera_frame(rect) / 10.0  # any scale
    >>> eo = exterior_orientation(model, rect)
    >>> type(eo).__name__, np.round(eo.projection_centre, 6), eo.redundancy
    ('ExteriorOrientation', array([ 2., -8.,  6.]), 5)
    """

    rotation_matrix: FloatArray
    projection_centre: FloatArray
    scale: FloatArray
    residuals: FloatArray
    redundancy: int
    ambiguous: NDArray[np.bool_]
    warnings: tuple[str, ...] = ()


def _cayley_once(Y: FloatArray, X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Eqs. (25)-(26) by least squares for whole points; Y, X (..., N, 3) -> q, w.

    Rows whose normal matrix is singular get q = inf (the caller tries another
    pre-rotation)."""
    s = X + Y
    n = s.shape[-2]
    A = np.zeros((*s.shape[:-2], n, 3, 6))
    A[..., 0, 1], A[..., 0, 2] = s[..., 2], -s[..., 1]  # -skew(s)
    A[..., 1, 0], A[..., 1, 2] = -s[..., 2], s[..., 0]
    A[..., 2, 0], A[..., 2, 1] = s[..., 1], -s[..., 0]
    A[..., :, 3:] = np.eye(3)
    A = A.reshape(*s.shape[:-2], 3 * n, 6)
    b = (X - Y).reshape(*s.shape[:-2], 3 * n)
    N = np.swapaxes(A, -1, -2) @ A
    rhs = np.einsum("...mi,...m->...i", A, b)[..., None]
    try:
        sol = np.linalg.solve(N, rhs)[..., 0]
    except np.linalg.LinAlgError:
        tr = np.trace(N, axis1=-2, axis2=-1)[..., None, None]
        sol = np.linalg.solve(N + 1e-13 * tr * np.eye(6), rhs)[..., 0]
    bad = ~np.all(np.isfinite(sol), axis=-1) | (np.abs(np.linalg.det(N)) == 0)
    sol[bad] = np.inf
    return sol[..., :3], sol[..., 3:]


def _x0_from_w(q: FloatArray, w: FloatArray) -> FloatArray:
    """Eq. (26): ``w = (I - S) X0``, so ``X0 = (I - S)^-1 w`` with S = skew(q)."""
    S = np.zeros((*q.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -q[..., 2], q[..., 1], -q[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = q[..., 2], -q[..., 1], q[..., 0]
    return np.asarray(np.linalg.solve(np.eye(3) - S, w[..., None])[..., 0], dtype=np.float64)


def _collinear(P: FloatArray) -> NDArray[np.bool_]:
    """Points (..., N, 3) on (or within 1e-10 relative of) one line, or coincident: the
    largest ``|(P_j - P_0) x (P_k - P_0)|`` is tiny against the largest ``|P_j - P_0|^2``."""
    d = P[..., 1:, :] - P[..., :1, :]
    i, j = np.triu_indices(d.shape[-2], 1)
    area = np.cross(d[..., i, :], d[..., j, :])
    a2 = np.max(np.sum(area * area, axis=-1), axis=-1)
    l2 = np.max(np.sum(d * d, axis=-1), axis=-1)
    return (a2 <= 1e-20 * l2 * l2) | (l2 <= 0)


def _edge_frame(P: FloatArray) -> FloatArray:
    """Orthonormal frames (..., 3, 3) from the first three points: columns along P1 - P0,
    in the plane, and along the normal (NaN where those three are collinear)."""
    e1 = P[..., 1, :] - P[..., 0, :]
    e3 = np.cross(e1, P[..., 2, :] - P[..., 0, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
        e3 = e3 / np.linalg.norm(e3, axis=-1, keepdims=True)
    return np.stack([e1, np.cross(e3, e1), e3], axis=-1)


def cayley_similarity(
    model: ArrayLike,
    target: ArrayLike,
    *,
    scale: ArrayLike | None = None,
    max_iterations: int = 30,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The linear Cayley solution of eqs. (22)-(26) with the scale iterated.

    Parameters
    ----------
    model : array-like, shape (..., N, 3)
        Model points X_m.
    target : array-like, shape (..., N, 3)
        Object points X, all coordinates known, N >= 3 not on one line.
    scale : array-like, shape (...), optional
        A fixed lambda; by default it starts from eq. (22) (distances in both systems,
        combined over all pairs as the ratio of the RMS spreads about the centroids) and
        is re-estimated by least squares given R and X0 until it no longer changes.

    Returns
    -------
    rotation_matrix : ndarray, shape (..., 3, 3)
    projection_centre : ndarray, shape (..., 3)
    scale : ndarray, shape (...)

    Notes
    -----
    The Cayley form cannot represent a rotation by 180 degrees (q -> inf). The model is
    therefore pre-rotated by P, the identity or 180 degrees about x, y or z, whichever
    leaves the remaining rotation ``R P`` smallest (at most 120 degrees, as the traces of
    the four ``R P`` sum to zero), judged from a rough R0 (the rotation between the frames
    of the first three points); the Cayley system is then solved for ``R P``.

    Raises
    ------
    DegenerateConfigurationError
        When the model or the target points lie on one line or coincide.

    Examples
    --------
    >>> from photogeom.parallelogram import cayley_similarity
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> X = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]], dtype=float)
    >>> R = matrix_from_opk(np.radians([170.0, 20.0, -30.0]))  # near the Cayley singularity
    >>> model = (X - [1.0, 2.0, 3.0]) @ R / 2.0  # X = X0 + 2 R model
    >>> R_out, X0, scale = cayley_similarity(model, X)
    >>> bool(np.allclose(R_out, R)), np.round(X0, 9), round(float(scale), 9)
    (True, array([1., 2., 3.]), 2.0)
    """
    Xm = as_array(model, "model", (None, 3))
    X = as_array(target, "target", (None, 3))
    shape = np.broadcast_shapes(Xm.shape[:-2], X.shape[:-2])
    Xm = np.broadcast_to(Xm, (*shape, *Xm.shape[-2:]))
    X = np.broadcast_to(X, (*shape, *X.shape[-2:]))
    if np.any(_collinear(X)) or np.any(_collinear(Xm)):
        raise DegenerateConfigurationError(
            "target: the points lie on one line (or coincide), so the rotation about it "
            "and the scale are not fixed"
        )
    a = Xm - Xm.mean(axis=-2, keepdims=True)
    b = X - X.mean(axis=-2, keepdims=True)
    # eq. (22) unless the scale is given
    lam = np.array(
        np.sqrt(np.sum(b * b, axis=(-2, -1)) / np.sum(a * a, axis=(-2, -1)))
        if scale is None
        else as_positive(scale, "scale") * np.ones(shape),
        dtype=np.float64,
    )
    k = _pre_rotation(Xm, X, a, b)
    return _iterate_scale(Xm, X, a, b, lam, k, fixed=scale is not None, steps=max_iterations)


def _pre_rotation(Xm: FloatArray, X: FloatArray, a: FloatArray, b: FloatArray) -> NDArray[np.intp]:
    """Which of the four pre-rotations leaves the Cayley rotation R P_k farthest from 180
    degrees (max trace(R0 P_k)), judged from a rough R0: the rotation between the frames of
    the first three points (exact without noise), or from the SVD of the cross-covariance
    of the centred points ``a``, ``b``."""
    R0 = _edge_frame(X) @ np.swapaxes(_edge_frame(Xm), -1, -2)
    rough = ~np.all(np.isfinite(R0), axis=(-2, -1))
    if np.any(rough):
        U, _, Vt = np.linalg.svd(np.swapaxes(b[rough], -1, -2) @ a[rough])
        R0[rough] = U @ Vt
    return np.asarray(np.argmax(np.einsum("...ij,kji->...k", R0, _PRE_ROTATIONS), axis=-1))


def _aitken(new: FloatArray, old: FloatArray, prev: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Aitken's delta-squared extrapolation of three successive scales where they converge
    monotonically (the iteration converges linearly): the next scale, and the history to
    keep (NaN after a jump)."""
    ratio = (new - old) / np.where(old != prev, old - prev, np.nan)
    jump = np.isfinite(ratio) & (ratio > 0) & (ratio < 0.95)
    with np.errstate(divide="ignore", invalid="ignore"):
        extrapolated = new - (new - old) ** 2 / (new - 2 * old + prev)
    jump &= np.isfinite(extrapolated) & (extrapolated > 0)
    return np.where(jump, extrapolated, new), np.where(jump, np.nan, old)


def _iterate_scale(
    Xm: FloatArray,
    X: FloatArray,
    a: FloatArray,
    b: FloatArray,
    lam: FloatArray,
    k: NDArray[np.intp],
    *,
    fixed: bool,
    steps: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eqs. (24)-(26) for the model pre-rotated by P_k at the scale lam, then the
    least-squares scale given R (X0 free, so from the centred a, b), until the scale no
    longer changes (once with a fixed scale). Returns R, X0, lam."""
    shape = lam.shape
    XmP = _apply(_PRE_ROTATIONS[k], Xm)
    R = np.zeros((*shape, 3, 3))
    X0 = np.zeros((*shape, 3))
    rows: NDArray[np.bool_] = np.ones(shape, dtype=bool)  # problems whose scale still changes
    before = np.full(shape, np.nan)  # the scale of the previous iteration (Aitken's history)
    for _ in range(steps):
        q, w = _cayley_once(lam[rows][..., None, None] * XmP[rows], X[rows])
        R[rows] = matrix_from_cayley(q) @ _PRE_ROTATIONS[k[rows]]  # eq. (24)
        X0[rows] = _x0_from_w(q, w)
        if fixed:
            break
        new = np.sum(b[rows] * _apply(R[rows], a[rows]), axis=(-2, -1)) / np.sum(
            a[rows] * a[rows], axis=(-2, -1)
        )
        old = lam[rows]
        new, before[rows] = _aitken(new, old, before[rows])
        moving = np.abs(new - old) > 1e-13 * np.abs(new)
        lam[rows] = new
        if not np.any(moving):
            break
        idx = np.flatnonzero(rows.reshape(-1))[moving.reshape(-1)]
        flat_rows = np.zeros(rows.size, dtype=bool)
        flat_rows[idx] = True
        rows = flat_rows.reshape(shape)
    return R, X0, lam


# --------------------------------------------------------------------------------------
# partially known object coordinates
# --------------------------------------------------------------------------------------
def _start_rotations() -> FloatArray:
    """120 rotations: the 24 of the cube and 96 quasi-random ones (a fixed generator state)."""
    cube = []
    for perm in ((0, 1, 2), (1, 2, 0), (2, 0, 1), (1, 0, 2), (0, 2, 1), (2, 1, 0)):
        for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).T.reshape(-1, 3):
            M = np.zeros((3, 3))
            M[np.arange(3), perm] = signs
            if np.linalg.det(M) > 0:
                cube.append(M)
    rng = np.random.default_rng(19970601)
    rand = matrix_from_quaternion(rng.normal(size=(96, 4)))
    return np.concatenate([np.array(cube), rand])


_STARTS = _start_rotations()


def _residual_and_jacobian(
    R: FloatArray, X0: FloatArray, lam: FloatArray, Xm: FloatArray, X: FloatArray, mask: NDArray
) -> tuple[FloatArray, FloatArray]:
    """Residuals (..., 12) of ``X0 + lam R Xm - X`` (zero where unknown) and J (..., 12, 7)
    w.r.t. (X0, lam, small rotation d with ``R <- exp(skew d) R``)."""
    RXm = _apply(R, Xm)
    r = np.where(mask, X0[..., None, :] + lam[..., None, None] * RXm - np.nan_to_num(X), 0.0)
    J = np.zeros((*R.shape[:-2], 4, 3, 7))
    J[..., :3] = np.eye(3)
    J[..., 3] = RXm
    sk = np.zeros((*RXm.shape, 3))  # -skew(RXm) * lam, d/d(d) of d x (lam RXm)
    v = lam[..., None, None] * RXm
    sk[..., 0, 1], sk[..., 0, 2] = v[..., 2], -v[..., 1]
    sk[..., 1, 0], sk[..., 1, 2] = -v[..., 2], v[..., 0]
    sk[..., 2, 0], sk[..., 2, 1] = v[..., 1], -v[..., 0]
    J[..., 4:] = sk
    J = J * mask[..., None]
    return r.reshape(*r.shape[:-2], 12), J.reshape(*J.shape[:-3], 12, 7)


def _gauss_newton(
    R: FloatArray, X0: FloatArray, lam: FloatArray, Xm: FloatArray, X: FloatArray, mask: NDArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Levenberg-Marquardt on the known coordinates; returns R, X0, lam, cost (...)."""
    mu = np.full(lam.shape, 1e-3)
    r, J = _residual_and_jacobian(R, X0, lam, Xm, X, mask)
    cost = np.sum(r * r, axis=-1)
    active = np.ones(lam.shape, dtype=bool)
    for _ in range(200):
        JtJ = np.swapaxes(J, -1, -2) @ J
        g = np.einsum("...mi,...m->...i", J, r)
        diag = np.diagonal(JtJ, axis1=-2, axis2=-1)
        damp = (mu[..., None] * (diag + 1e-12 * diag.max(axis=-1, keepdims=True)))[
            ..., None
        ] * np.eye(7)
        step = -np.linalg.solve(JtJ + damp, g[..., None])[..., 0]
        R_new = matrix_from_rotvec(step[..., 4:]) @ R
        X0_new = X0 + step[..., :3]
        lam_new = lam + step[..., 3]
        r_new, J_new = _residual_and_jacobian(R_new, X0_new, lam_new, Xm, X, mask)
        cost_new = np.sum(r_new * r_new, axis=-1)
        better = (cost_new < cost) & active
        small = np.max(np.abs(step), axis=-1) <= 1e-14 * (1.0 + np.abs(lam))
        R = np.where(better[..., None, None], R_new, R)
        X0 = np.where(better[..., None], X0_new, X0)
        lam = np.where(better, lam_new, lam)
        r = np.where(better[..., None], r_new, r)
        J = np.where(better[..., None, None], J_new, J)
        cost = np.where(better, cost_new, cost)
        mu = np.where(better, mu / 3.0, mu * 4.0)
        active &= ~small & (mu < 1e12)
        if not np.any(active):
            break
    return R, X0, lam, cost


def _partial_solution(
    Xm: FloatArray, X: FloatArray, mask: NDArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Best and second-best distinct local solutions from the 120 starts (batched)."""
    G = Xm.shape[0]
    K = _STARTS.shape[0]
    RXm = np.einsum("kij,gnj->gkni", _STARTS, Xm)  # (G, K, 4, 3)
    # given R, the known coordinates are linear in (X0, lam): rows [e_axis, (R Xm)_axis]
    A = np.zeros((G, K, 4, 3, 4))
    A[..., :3] = np.eye(3)
    A[..., 3] = RXm
    m = mask[:, None, :, :, None]
    A = (A * m).reshape(G, K, 12, 4)
    b = np.where(mask, np.nan_to_num(X), 0.0).reshape(G, 1, 12)
    N = np.swapaxes(A, -1, -2) @ A + 1e-12 * np.eye(4)
    rhs = np.einsum("gkmi,gkm->gki", A, np.broadcast_to(b, (G, K, 12)))
    sol = np.linalg.solve(N, rhs[..., None])[..., 0]
    lin_cost = np.sum((np.einsum("gkmi,gki->gkm", A, sol) - b) ** 2, axis=-1)
    lin_cost = np.where(sol[..., 3] > 0, lin_cost, np.inf)
    top = np.argsort(lin_cost, axis=1)[:, :8]  # (G, 8)
    R0 = _STARTS[top]
    s0 = np.take_along_axis(sol, top[..., None], 1)
    Rk, X0k, lamk, cost = _gauss_newton(
        R0, s0[..., :3], np.abs(s0[..., 3]), Xm[:, None], X[:, None], mask[:, None]
    )
    cost = np.where(lamk > 0, cost, np.inf)
    order = np.argsort(cost, axis=1)
    best = order[:, 0]
    g = np.arange(G)
    # the best solution that differs from the first by more than 1e-6 rad
    diff = np.linalg.norm(Rk - Rk[g, best][:, None], axis=(-2, -1))
    other_cost = np.where(diff > 1e-6, cost, np.inf)
    return Rk[g, best], X0k[g, best], lamk[g, best], cost[g, best], np.min(other_cost, axis=1)


def _datum_check(
    R: FloatArray, X0: FloatArray, lam: FloatArray, Xm: FloatArray, mask: NDArray
) -> str | None:
    """Rank test of the design of the known coordinates; the deficiency named, or None."""
    X = X0[..., None, :] + lam[..., None, None] * _apply(R, Xm)
    _, J = _residual_and_jacobian(R, X0, lam, Xm, X, mask)
    norms = np.linalg.norm(J, axis=-2, keepdims=True)
    Jn = J / np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(Jn)
    weak = (s[..., -1] <= 1e-9 * s[..., 0]) | np.any(norms[..., 0, :] == 0, axis=-1)
    if not np.any(weak):
        return None
    idx = np.unravel_index(int(np.flatnonzero(weak)[0]), weak.shape) if weak.ndim else ()
    null = np.abs(Vt[idx][-1]) if np.all(norms[idx] > 0) else (norms[idx][0] == 0).astype(float)
    return _PARAMETER_NAMES[int(np.argmax(null))]


def exterior_orientation(model: ArrayLike, object_points: ArrayLike) -> ExteriorOrientation:
    """Step 2 (section 6): R, X0 and lambda from the model and >= 7 object coordinates.

    Parameters
    ----------
    model : array-like, shape (..., 4, 3)
        Model points of step 1 (camera frame, any scale).
    object_points : array-like, shape (4, 3) or (..., 4, 3)
        Object coordinates of P1..P4; NaN for the unknown ones. At least 7 given, and
        they must fix the 7 datum parameters (3 translations, 3 rotations, scale).

    Returns
    -------
    ExteriorOrientation

    Raises
    ------
    DegenerateConfigurationError
        Fewer than 7 coordinates, or the known ones leave a datum parameter free (named in
        the message, e.g. "translation along Z" when no Z is given).

    Examples
    --------
    >>> from photogeom.parallelogram import exterior_orientation
    >>> from photogeom.core.camera import FrameCamera
    >>> from photogeom.core.rotation import matrix_from_opk
    >>> rect = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]], dtype=float)
    >>> cam = FrameCamera(1000.0, [2.0, -8.0, 6.0], matrix_from_opk(np.radians([50, 10, 5])))
    >>> model = cam.to_camera_frame(rect)
    >>> known = rect.copy(); known[3] = np.nan  # P4 unknown: 9 coordinates given
    >>> eo = exterior_orientation(model, known)
    >>> np.round(eo.projection_centre, 6), round(float(eo.scale), 6)
    (array([ 2., -8.,  6.]), 1.0)
    """
    Xm, Xo = _checked_points(model, object_points)
    given = ~np.isnan(Xo)
    n_given = np.sum(given, axis=(-2, -1))
    X = complete_parallelogram(Xo)
    known = ~np.isnan(X)
    complete = np.all(known, axis=(-2, -1))
    shape = complete.shape
    R, X0, lam = np.zeros((*shape, 3, 3)), np.zeros((*shape, 3)), np.zeros(shape)
    ambiguous = np.zeros(shape, dtype=bool)
    warnings: tuple[str, ...] = ()
    if np.any(complete):
        try:
            R[complete], X0[complete], lam[complete] = cayley_similarity(Xm[complete], X[complete])
        except DegenerateConfigurationError:
            raise DegenerateConfigurationError(
                "object_points do not fix the datum: the corners lie on one line (or "
                "coincide), so the rotation about that line and the scale are free"
            ) from None
    part = ~complete
    if np.any(part):
        R[part], X0[part], lam[part], ambiguous[part], warnings = _partial_patterns(
            Xm[part], X[part], known[part]
        )
        # complete problems fix the datum unless collinear (refused by cayley_similarity);
        # the others get the rank test of their design at the solution
        name = _datum_check(R[part], X0[part], lam[part], Xm[part], known[part])
        if name is not None:
            raise DegenerateConfigurationError(
                f"object_points do not fix the datum: the {name} is not determined by the "
                "given coordinates"
            )
    fitted = X0[..., None, :] + lam[..., None, None] * _apply(R, Xm)
    return ExteriorOrientation(
        rotation_matrix=R,
        projection_centre=X0,
        scale=lam,
        residuals=np.where(given, Xo - fitted, np.nan),
        redundancy=int(np.min(n_given)) - 7,
        ambiguous=ambiguous,
        warnings=warnings,
    )


def _checked_points(model: ArrayLike, object_points: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Model and object points broadcast to one leading shape; refused when fewer than 7
    coordinates are given or an axis has none."""
    Xm = as_array(model, "model", (4, 3))
    Xo = as_array(object_points, "object_points", (4, 3), finite=False)
    if np.any(np.isinf(Xo)):
        raise InputError("object_points: contains inf (use NaN/null for unknown coordinates)")
    shape = np.broadcast_shapes(Xm.shape[:-2], Xo.shape[:-2])
    Xm = np.broadcast_to(Xm, (*shape, 4, 3))
    Xo = np.broadcast_to(Xo, (*shape, 4, 3))
    given = ~np.isnan(Xo)
    n_given = np.sum(given, axis=(-2, -1))
    if np.any(n_given < 7):
        raise DegenerateConfigurationError(
            f"object_points: only {int(np.min(n_given))} coordinates are given; at least 7 "
            "are needed to fix the datum (3 translations, 3 rotations and the scale)"
        )
    for k in range(3):
        if np.any(~np.any(given[..., k], axis=-1)):
            raise DegenerateConfigurationError(
                f"object_points do not fix the datum: no {_AXES[k]} coordinate is given, "
                f"so the translation along {_AXES[k]} is free"
            )
    return Xm, Xo


def _partial_patterns(
    Xm: FloatArray, X: FloatArray, known: NDArray[np.bool_]
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_], tuple[str, ...]]:
    """The similarity of m problems (m, 4, 3) with unknown coordinates, one pattern of
    known coordinates at a time: R, X0, lam, ambiguous and the warnings."""
    m = len(known)
    patterns, inverse = np.unique(known.reshape(-1, 12), axis=0, return_inverse=True)
    R, X0, lam = np.zeros((m, 3, 3)), np.zeros((m, 3)), np.zeros(m)
    ambiguous = np.zeros(m, dtype=bool)
    warnings: list[str] = []
    for u in range(len(patterns)):
        sel = inverse.reshape(-1) == u
        msk = np.broadcast_to(patterns[u].reshape(4, 3), (int(sel.sum()), 4, 3))
        Rb, X0b, lb, cost, other = _partial_solution(Xm[sel], X[sel], msk)
        scale2 = np.sum(np.where(msk, np.nan_to_num(X[sel]) ** 2, 0), axis=(-2, -1)) + 1e-300
        twin = other <= 1e-20 * scale2 + 1e2 * cost
        if np.any(twin):
            warnings.append(
                "object_points admit more than one exterior orientation that fits the "
                "given coordinates equally well; the first found is reported"
            )
        ambiguous[sel] = twin
        R[sel], X0[sel], lam[sel] = Rb, X0b, lb
    return R, X0, lam, ambiguous, tuple(dict.fromkeys(warnings))
