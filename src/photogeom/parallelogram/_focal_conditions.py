"""The focal length from every condition the input gives, by least squares: van den Heuvel
(1997), eqs. (17)-(20), generalised.

Each known shape parameter (a right angle, eq. 19; another angle, eq. 18; a ratio of two
segments, eq. 17) is one condition ``g(x, c) = 0`` on the observations x (the corners) and
the focal length c. Four known coplanar object points give two more, Zhang-style with the
principal point known: the homography H from the object plane (an orthonormal frame in it)
to the photo frame maps the plane's axes to the camera directions
``r_j = diag(1, 1, -c) h_j`` (h_j the columns of H), which must be orthogonal and of equal
length::

    r_1 . r_2 / (|r_1| |r_2|) = 0,        ln(|r_1| / |r_2|) = 0.

Several conditions for the one unknown ``t = ln c`` are a Gauss-Helmert adjustment:
minimise ``v^T v`` subject to ``g(x + v, c) = 0`` (equal weights: the coordinates have the
one standard deviation sigma). Linearised at ``(x + v, t)`` with ``B = dg/dx``,
``A = dg/dt`` and ``w = g - B v``::

    M = B B^T,   dt = -(A^T M^-1 A)^-1 A^T M^-1 w,   v = -B^T M^-1 (w + A dt)

iterated to convergence. The redundancy is ``k - 1`` for k conditions (k with c given); the
test of the conditions is ``v^T v / sigma^2 ~ chi^2(redundancy)`` (eq. 20 for a single
right angle with c given: the statistic is z^2), and
``sigma_t^2 = sigma^2 / (A^T M^-1 A)`` the variance of ``ln c``. The adjusted corners
``x + v`` satisfy every condition, so that step 1 on them gives the known shape exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError

__all__ = [
    "CODE_DEPENDENT",
    "CODE_NOT_DETERMINED",
    "CODE_NO_SOLUTION",
    "CODE_OK",
    "ConditionSolution",
    "homography_conditions",
    "plane_coordinates",
    "solve_conditions",
]

CODE_OK, CODE_NOT_DETERMINED, CODE_NO_SOLUTION, CODE_DEPENDENT = 0, 1, 2, 3
#: Conditions whose sensitivity to ln c (in corner shifts relative to the image size) is
#: below this do not determine c.
MIN_SENSITIVITY = 1e-7
#: The range of c / (image size) searched; a solution outside it has run away.
_LOW, _HIGH = 1e-3, 1e3
_GRID = np.linspace(np.log(0.05), np.log(50.0), 61)
_STEP = 1e-30

Conditions = Callable[..., NDArray]


@dataclass(frozen=True)
class ConditionSolution:
    """The adjustment of :func:`solve_conditions` for n problems.

    Attributes
    ----------
    focal_length : (n,) c (given or estimated), NaN where it failed.
    adjusted : (n, m) the observations ``x + v``.
    chi2 : (n,) ``v^T v / sigma^2``.
    dof : int, the redundancy.
    sigma_focal : (n,) standard deviation of c (0 when given).
    code : (n,) CODE_OK or the cause of the failure.
    """

    focal_length: FloatArray
    adjusted: FloatArray
    chi2: FloatArray
    dof: int
    sigma_focal: FloatArray
    code: NDArray[np.int_]


def plane_coordinates(objects: FloatArray) -> FloatArray:
    """Object points (..., 4, 3) -> coordinates (..., 4, 2) in an orthonormal frame of their
    plane (origin P1, X along P1P2); raises when they are not coplanar or are collinear."""
    d = objects - objects[..., :1, :]
    e1 = d[..., 1, :] / np.linalg.norm(d[..., 1, :], axis=-1, keepdims=True)
    n = np.cross(e1, d[..., 3, :])
    size = np.max(np.linalg.norm(d, axis=-1), axis=-1)
    nn = np.linalg.norm(n, axis=-1)
    if np.any(~(nn > 1e-9 * size)):
        raise DegenerateConfigurationError("object_points: P1, P2 and P4 lie on one line")
    n = n / nn[..., None]
    off = np.abs(np.einsum("...j,...ij->...i", n, d))
    if np.any(off > 1e-6 * size[..., None]):
        raise DegenerateConfigurationError(
            "object_points: the four points are not coplanar (to 1e-6 of their extent)"
        )
    e2 = np.cross(n, e1)
    return np.stack(
        [np.einsum("...ij,...j->...i", d, e1), np.einsum("...ij,...j->...i", d, e2)], -1
    )


def homography_conditions(xy: NDArray, c: NDArray, plane: FloatArray) -> NDArray:
    """The two conditions (..., 2) of the homography from ``plane`` (..., 4, 2) to the
    corners xy (..., 4, 2) (photo frame) at focal length c (...); complex-safe."""
    plane = np.broadcast_to(plane, np.broadcast_shapes(plane.shape, xy.shape))
    X, Y = plane[..., 0], plane[..., 1]
    x, y = xy[..., 0], xy[..., 1]
    zero, one = np.zeros_like(X), np.ones_like(X)
    rows_u = np.stack([X, Y, one, zero, zero, zero, -x * X, -x * Y], axis=-1)
    rows_v = np.stack([zero, zero, zero, X, Y, one, -y * X, -y * Y], axis=-1)
    A = np.concatenate([rows_u, rows_v], axis=-2)  # (..., 8, 8)
    b = np.concatenate([x, y], axis=-1)
    h = np.linalg.solve(A, b[..., None])[..., 0]
    r1 = np.stack([h[..., 0], h[..., 3], -c * h[..., 6]], axis=-1)
    r2 = np.stack([h[..., 1], h[..., 4], -c * h[..., 7]], axis=-1)
    n1, n2 = np.sum(r1 * r1, -1), np.sum(r2 * r2, -1)
    return np.stack([np.sum(r1 * r2, -1) / np.sqrt(n1 * n2), 0.5 * np.log(n1 / n2)], axis=-1)


def _jacobians(
    fn: Conditions, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Misclosure (n, k), B = dg/dx (n, k, m) and A = dg/dt (n, k), by the complex step;
    ``params`` are per-row constants (n, ...) of the conditions."""
    m = obs.shape[-1]
    c = np.exp(t)
    xc = obs[:, None, :] + 1j * _STEP * np.eye(m)  # (n, m, m): row j perturbs x_j
    g = np.asarray(fn(xc, c[:, None], *[p[:, None] for p in params]))  # (n, m, k)
    gt = np.asarray(fn(obs.astype(np.complex128), np.exp(t + 1j * _STEP), *params))
    return gt.real, np.swapaxes(g.imag / _STEP, -1, -2), gt.imag / _STEP


def _chi_grid(fn: Conditions, obs: FloatArray, params: tuple[FloatArray, ...]) -> FloatArray:
    """ln c (n,) of the smallest ``w^T (B B^T)^-1 w`` over a grid of c / (image size)."""
    n = obs.shape[0]
    g = _GRID.size
    o = np.repeat(obs, g, axis=0)
    t = np.tile(_GRID, n)
    w, B, _ = _jacobians(fn, o, t, tuple(np.repeat(p, g, axis=0) for p in params))
    M = B @ np.swapaxes(B, -1, -2)
    with np.errstate(all="ignore"):
        try:
            q = np.einsum("ij,ij->i", w, np.linalg.solve(M, w[..., None])[..., 0])
        except np.linalg.LinAlgError:
            q = np.einsum("ij,ij->i", w, w)
    q = np.where(np.isfinite(q), q, np.inf).reshape(n, g)
    return _GRID[np.argmin(q, axis=-1)]


def _iterate(
    fn: Conditions,
    obs: FloatArray,
    t: FloatArray,
    estimate: bool,
    params: tuple[FloatArray, ...],
    iterations: int = 60,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """The Gauss-Helmert iteration: (t, v, information A^T M^-1 A, converged) per row; each
    row stops on its own (so that a row's result does not depend on its batch)."""
    n = obs.shape[0]
    t = t.copy()
    v = np.zeros_like(obs)
    info = np.full(n, np.nan)
    done = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        va = v[act]
        w, B, A = _jacobians(fn, obs[act] + va, t[act], tuple(p[act] for p in params))
        wp = w - np.einsum("nkm,nm->nk", B, va)
        M = B @ np.swapaxes(B, -1, -2)
        rhs = np.concatenate([A[..., None], wp[..., None]], axis=-1)
        sol = np.linalg.solve(M, rhs)  # (n, k, 2)
        info[act] = np.einsum("nk,nk->n", A, sol[..., 0])
        dt = -np.einsum("nk,nk->n", A, sol[..., 1]) / info[act] if estimate else 0.0 * info[act]
        dt = np.clip(np.where(np.isfinite(dt), dt, 0.0), -0.5, 0.5)
        lam = sol[..., 1] + sol[..., 0] * dt[:, None]
        v_new = -np.einsum("nkm,nk->nm", B, lam)
        change = np.maximum(np.abs(dt), np.max(np.abs(v_new - va), axis=-1))
        v[act], t[act] = v_new, t[act] + dt
        done[act] = change < 1e-13
    return t, v, info, done


def solve_conditions(
    obs: FloatArray,
    fn: Conditions,
    sigma: FloatArray,
    focal_length: FloatArray | None = None,
    params: tuple[FloatArray, ...] = (),
) -> ConditionSolution:
    """Adjust observations obs (n, m) to the conditions ``fn(obs, c) -> (n, k)``, with c
    estimated (``focal_length`` None or NaN rows) or given.

    Examples
    --------
    >>> from photogeom.parallelogram._focal_conditions import solve_conditions
    >>> from photogeom.parallelogram._shape_conditions import condition_values, parse_shape_spec
    >>> rect = parse_shape_spec("rectangle").conditions
    >>> xy = np.array([[-80, -60], [90, -50], [70, 70], [-60, 50.0]]).reshape(1, 8)
    >>> def fn(o, c):
    ...     return condition_values(o.reshape(*o.shape[:-1], 4, 2), c, rect)
    >>> sol = solve_conditions(xy, fn, np.ones(1))
    >>> np.round(sol.focal_length, 4), sol.dof, sol.code
    (array([257.137]), 0, array([0]))
    """
    n = obs.shape[0]
    s = np.max(np.abs(obs), axis=-1)
    s = np.where(s > 0, s, 1.0)
    o = obs / s[:, None]
    estimate = focal_length is None
    with np.errstate(all="ignore"):
        k = fn(o[:1].astype(np.complex128), np.ones(1), *[p[:1] for p in params]).shape[-1]
        if estimate:
            t0 = _chi_grid(fn, o, params)
        else:
            t0 = np.log(np.asarray(focal_length, dtype=np.float64) / s)
        try:
            t, v, info, done = _iterate(fn, o, t0, estimate, params)
        except np.linalg.LinAlgError:
            raise DegenerateConfigurationError(
                "the shape conditions are dependent: they do not fix the focal length"
            ) from None
        sig = sigma / s
        chi2 = np.sum(v * v, axis=-1) / sig**2
        code = np.full(n, CODE_OK)
        if estimate:  # a given c needs no sensitivity to it, and cannot run away
            code[~(np.sqrt(np.abs(info)) >= MIN_SENSITIVITY)] = CODE_NOT_DETERMINED
            bad = ~done | ~np.isfinite(t) | (t < np.log(_LOW)) | (t > np.log(_HIGH))
        else:
            bad = ~done
        code[(code == CODE_OK) & bad] = CODE_NO_SOLUTION
        c = np.where(code == CODE_OK, np.exp(t) * s, np.nan)
        sigma_c = c * sig / np.sqrt(info) if estimate else np.zeros(n)
    return ConditionSolution(
        focal_length=c,
        adjusted=(o + v) * s[:, None],
        chi2=chi2,
        dof=k - 1 if estimate else k,
        sigma_focal=sigma_c,
        code=code,
    )
