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
    "PLANE_CONDITIONS",
    "ConditionSolution",
    "PlaneConditions",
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


class PlaneConditions:
    """The two homography conditions on corners obs (..., 8) (photo frame) with the object
    plane's coordinates (..., 4, 2) as the one parameter, and their linearisation in
    closed form.

    The homography h does not depend on c: one 8x8 solve per row gives h and its
    derivatives with respect to the corners, ``dh/dx_i = A^-1 e_i (1 + X_i h_6 + Y_i h_7)``
    (the derivative of ``A h = b``, in which x_i enters row i of A and b); the
    conditions and their derivatives at any number of focal lengths are then algebra on
    ``r_1 = (h_0, h_3, -c h_6)``, ``r_2 = (h_1, h_4, -c h_7)``.

    Examples
    --------
    >>> from photogeom.parallelogram._focal_conditions import PLANE_CONDITIONS
    >>> plane = np.array([[[0, 0], [4, 0], [4, 3], [0, 3.0]]])
    >>> xy = np.array([[-80, -60, 90, -50, 70, 70, -60, 50.0]])
    >>> g, B, A = PLANE_CONDITIONS.linearise(xy, np.log([[200.0, 400.0]]), (plane,))
    >>> g.shape, B.shape, A.shape
    ((1, 2, 2), (1, 2, 2, 8), (1, 2, 2))
    >>> bool(np.allclose(g[0, 1], PLANE_CONDITIONS(xy, np.array([400.0]), plane)[0]))
    True
    """

    def __call__(self, obs: NDArray, c: NDArray, plane: FloatArray) -> NDArray:
        """The conditions (..., 2) at focal lengths c (...); complex-safe."""
        return homography_conditions(obs.reshape(*obs.shape[:-1], 4, 2), c, plane)

    def linearise(
        self, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Misclosures g (n, G, 2), B = dg/dx (n, G, 2, 8) and A = dg/dt (n, G, 2) at the
        corners obs (n, 8) and ``t = ln c`` (n, G) (G focal lengths per row)."""
        h, dh = _homography_derivatives(obs, params[0])
        c2 = np.exp(2.0 * t)
        h0, h1, h3, h4, h6, h7 = (h[:, j, None] for j in (0, 1, 3, 4, 6, 7))
        q6, q7 = c2 * h6, c2 * h7
        n1 = h0 * h0 + h3 * h3 + q6 * h6  # |r_1|^2
        n2 = h1 * h1 + h4 * h4 + q7 * h7  # |r_2|^2
        root = np.sqrt(n1 * n2)
        g1 = (h0 * h1 + h3 * h4 + q6 * h7) / root
        g = np.stack([g1, 0.5 * np.log(n1 / n2)], axis=-1)
        a1, a2 = g1 / n1, g1 / n2
        J = np.zeros((*t.shape, 2, 8))  # dg/dh
        J[..., 0, 0], J[..., 0, 3], J[..., 0, 6] = (
            h1 / root - a1 * h0,
            h4 / root - a1 * h3,
            q7 / root - a1 * q6,
        )
        J[..., 0, 1], J[..., 0, 4], J[..., 0, 7] = (
            h0 / root - a2 * h1,
            h3 / root - a2 * h4,
            q6 / root - a2 * q7,
        )
        J[..., 1, 0], J[..., 1, 3], J[..., 1, 6] = h0 / n1, h3 / n1, q6 / n1
        J[..., 1, 1], J[..., 1, 4], J[..., 1, 7] = -h1 / n2, -h4 / n2, -q7 / n2
        s1, s2 = q6 * h6 / n1, q7 * h7 / n2  # d(ln |r_j|^2)/dt / 2
        A = np.stack([2.0 * q6 * h7 / root - g1 * (s1 + s2), s1 - s2], axis=-1)
        return g, J @ dh[:, None], A


def _homography_derivatives(obs: FloatArray, plane: FloatArray) -> tuple[FloatArray, FloatArray]:
    """h (n, 8) of the homography from plane (n, 4, 2) to the corners obs (n, 8), and
    dh/dx (n, 8, 8) (column j: the derivative by obs[:, j])."""
    n = obs.shape[0]
    x, y = obs[:, 0::2], obs[:, 1::2]
    X, Y = plane[..., 0], plane[..., 1]
    M = np.zeros((n, 8, 8))
    M[:, :4, 0], M[:, :4, 1], M[:, :4, 2] = X, Y, 1.0
    M[:, 4:, 3], M[:, 4:, 4], M[:, 4:, 5] = X, Y, 1.0
    M[:, :4, 6], M[:, :4, 7], M[:, 4:, 6], M[:, 4:, 7] = -x * X, -x * Y, -y * X, -y * Y
    rhs = np.zeros((n, 8, 9))
    rhs[:, :4, 0], rhs[:, 4:, 0] = x, y
    rhs[:, :, 1:] = np.eye(8)
    sol = np.asarray(np.linalg.solve(M, rhs), dtype=np.float64)
    h, inverse = sol[..., 0], sol[..., 1:]
    weight = 1.0 + X * h[:, 6, None] + Y * h[:, 7, None]  # (n, 4)
    dh = np.empty((n, 8, 8))
    dh[:, :, 0::2] = inverse[:, :, :4] * weight[:, None, :]
    dh[:, :, 1::2] = inverse[:, :, 4:] * weight[:, None, :]
    return h, dh


#: The object-point conditions as :func:`solve_conditions` takes them (``params`` the
#: plane coordinates of :func:`plane_coordinates`).
PLANE_CONDITIONS = PlaneConditions()


def _singular(M: FloatArray) -> NDArray[np.bool_]:
    """Where LAPACK's LU with partial pivoting of M (..., k, k), k <= 2, meets an exactly
    zero pivot (``np.linalg.solve``'s LinAlgError); its arithmetic, to the bit: the
    multiplier is the reciprocal of the pivot times the entry below it."""
    if M.shape[-1] == 1:
        return M[..., 0, 0] == 0.0
    a, b, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
    swap = np.abs(b) > np.abs(a)
    with np.errstate(all="ignore"):
        last = np.where(swap, b - a * (1.0 / b) * d, d - b * (1.0 / a) * b)
    return (np.where(swap, b, a) == 0.0) | (last == 0.0)


def _solve_small(M: FloatArray, rhs: FloatArray) -> FloatArray:
    """``M^-1 rhs`` for symmetric M (..., k, k) and rhs (..., k, r), k = 1 and 2 written
    out; raises ``np.linalg.LinAlgError`` where ``np.linalg.solve`` would."""
    k = M.shape[-1]
    if k > 2:
        return np.asarray(np.linalg.solve(M, rhs), dtype=np.float64)
    if np.any(_singular(M)):
        raise np.linalg.LinAlgError("Singular matrix")
    if k == 1:
        return rhs / M
    a, b, d = M[..., 0, 0, None], M[..., 0, 1, None], M[..., 1, 1, None]
    r0, r1 = rhs[..., 0, :], rhs[..., 1, :]
    return np.stack([d * r0 - b * r1, a * r1 - b * r0], axis=-2) / (a * d - b * b)[..., None]


def _linearise(
    fn: Conditions, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Misclosure (n, k), B = dg/dx (n, k, m) and A = dg/dt (n, k): the conditions' own
    closed form where they have one (``fn.linearise``), else the complex step."""
    closed = getattr(fn, "linearise", None)
    if closed is None:
        return _jacobians(fn, obs, t, params)
    g, B, A = closed(obs, t[:, None], params)
    return g[:, 0], B[:, 0], A[:, 0]


def _chi_grid(fn: Conditions, obs: FloatArray, params: tuple[FloatArray, ...]) -> FloatArray:
    """ln c (n,) of the smallest ``w^T (B B^T)^-1 w`` over a grid of c / (image size)."""
    n = obs.shape[0]
    g = _GRID.size
    closed = getattr(fn, "linearise", None)
    if closed is None:
        o = np.repeat(obs, g, axis=0)
        t = np.tile(_GRID, n)
        w, B, _ = _jacobians(fn, o, t, tuple(np.repeat(p, g, axis=0) for p in params))
    else:
        w, B, _ = closed(obs, np.broadcast_to(_GRID, (n, g)), params)
        w, B = w.reshape(n * g, -1), B.reshape(n * g, *B.shape[2:])
    M = B @ np.swapaxes(B, -1, -2)
    with np.errstate(all="ignore"):
        if M.shape[-1] > 2:
            q = _quadratic_by_rows(M.reshape(n, g, *M.shape[1:]), w.reshape(n, g, -1))
        else:  # a row with a singular M somewhere on the grid: w^T w on its whole grid
            plain = np.repeat(np.any(_singular(M).reshape(n, g), axis=-1), g)
            M[plain] = np.eye(M.shape[-1])
            q = np.einsum("ij,ij->i", w, _solve_small(M, w[..., None])[..., 0])
    q = np.where(np.isfinite(q), q, np.inf).reshape(n, g)
    return _GRID[np.argmin(q, axis=-1)]


def _quadratic_by_rows(M: FloatArray, w: FloatArray) -> FloatArray:
    """``w^T M^-1 w`` (n * g,) for M (n, g, k, k), w (n, g, k); ``w^T w`` on the whole grid
    of a row whose M is singular somewhere on it (that row alone; the others keep theirs)."""
    try:
        return np.einsum("...j,...j->...", w, np.linalg.solve(M, w[..., None])[..., 0]).ravel()
    except np.linalg.LinAlgError:
        if len(M) == 1:
            return np.einsum("...j,...j->...", w, w).ravel()
        return np.concatenate(
            [_quadratic_by_rows(M[i : i + 1], w[i : i + 1]) for i in range(len(M))]
        )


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
        w, B, A = _linearise(fn, obs[act] + va, t[act], tuple(p[act] for p in params))
        wp = w - np.einsum("nkm,nm->nk", B, va)
        M = B @ np.swapaxes(B, -1, -2)
        rhs = np.concatenate([A[..., None], wp[..., None]], axis=-1)
        sol = _solve_small(M, rhs)  # (n, k, 2)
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
