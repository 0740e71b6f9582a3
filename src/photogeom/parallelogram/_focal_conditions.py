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

The start is the c of the smallest ``w^T M^-1 w`` on a grid of 61 values of ln c. The
conditions are any complex-analytic function ``fn(obs, c, *params)``, differentiated by the
complex step; conditions that know their own derivatives carry ``fn.linearise(obs, t,
params) -> (g, B, A)`` and ``fn.grid(obs, t, params) -> (g, B B^T)`` at G values of
``t = ln c`` per row (:class:`PlaneConditions` here: the homography h does not depend on c,
so one 8 x 8 solve per row serves the whole grid; ``CornerConditions`` of
``_shape_conditions`` for the known shape), and the same adjustment uses those.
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
    "gram_matrix",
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
        g, (al, be, ga, de, ep) = _plane_terms(h, c2)
        h6, h7 = h[:, 6, None], h[:, 7, None]
        s1, s2 = c2 * h6 * h6 * de, -c2 * h7 * h7 * ep  # d(ln |r_j|^2)/dt / 2
        A = np.stack([2.0 * c2 * h6 * h7 * al - g[..., 0] * (s1 + s2), s1 - s2], axis=-1)
        # dg/dx on the six directions of _plane_bases, with coefficients in (1, c^2)
        zero = np.zeros_like(c2)
        C = np.stack(
            [al, c2 * al, be, be * c2, ga, ga * c2, zero, zero, de, c2 * de, ep, c2 * ep], -1
        )
        B = (C.reshape(t.shape[0], -1, 6) @ _plane_bases(h, dh)).reshape(*t.shape, 2, 8)
        return g, B, A

    def grid(
        self, obs: FloatArray, t: FloatArray, params: tuple[FloatArray, ...]
    ) -> tuple[FloatArray, FloatArray]:
        """Misclosures g (n, G, 2) and ``M = B B^T`` (n, G, 2, 2) at the corners obs (n, 8)
        and ``t = ln c`` (n, G), without B: the inner products of the six directions of
        :func:`_plane_bases` (per row) are polynomials in c^2, and M is made of them."""
        h, dh = _homography_derivatives(obs, params[0])
        E = _plane_bases(h, dh)
        G = E @ np.swapaxes(E, -1, -2)  # (n, 6, 6)
        c2 = np.exp(2.0 * t)
        g, (al, be, ga, de, ep) = _plane_terms(h, c2)

        def product(i: int, j: int) -> FloatArray:  # (D_i + c^2 D_i+1).(D_j + c^2 D_j+1)
            a, b = G[:, i, j, None], G[:, i, j + 1, None] + G[:, i + 1, j, None]
            return a + c2 * (b + c2 * G[:, i + 1, j + 1, None])

        pp, pq, pr, qq, qr, rr = (product(i, j) for i, j in _PAIRS)
        M = np.empty((*t.shape, 2, 2))
        M[..., 0, 0] = al * al * pp + be * be * qq + ga * ga * rr
        M[..., 0, 0] += 2.0 * (al * be * pq + al * ga * pr + be * ga * qr)
        M[..., 0, 1] = de * (al * pq + be * qq + ga * qr) + ep * (al * pr + be * qr + ga * rr)
        M[..., 1, 0] = M[..., 0, 1]
        M[..., 1, 1] = de * de * qq + 2.0 * de * ep * qr + ep * ep * rr
        return g, M


#: The pairs of directions (P, P), (P, Q), (P, R), (Q, Q), (Q, R), (R, R) of ``grid``.
_PAIRS = ((0, 0), (0, 2), (0, 4), (2, 2), (2, 4), (4, 4))


def _plane_terms(h: FloatArray, c2: FloatArray) -> tuple[FloatArray, tuple[FloatArray, ...]]:
    """The conditions g (n, G, 2) at c^2 (n, G) and the coefficients of dg/dx on the
    directions of :func:`_plane_bases`: dg_1/dx = al P + be Q + ga R, dg_2/dx = de Q + ep R
    (P = d(r_1.r_2)/dx, Q = d|r_1|^2/dx / 2, R = d|r_2|^2/dx / 2)."""
    h0, h1, h3, h4, h6, h7 = (h[:, j, None] for j in (0, 1, 3, 4, 6, 7))
    n1 = h0 * h0 + h3 * h3 + c2 * h6 * h6  # |r_1|^2
    n2 = h1 * h1 + h4 * h4 + c2 * h7 * h7  # |r_2|^2
    root = np.sqrt(n1 * n2)
    g1 = (h0 * h1 + h3 * h4 + c2 * h6 * h7) / root
    g = np.stack([g1, 0.5 * np.log(n1 / n2)], axis=-1)
    return g, (1.0 / root, -g1 / n1, -g1 / n2, 1.0 / n1, -1.0 / n2)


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


def _plane_bases(h: FloatArray, dh: FloatArray) -> FloatArray:
    """The six directions (n, 6, 8) in which dg/dx of the plane conditions lies at every c:
    d(r_1.r_2)/dx = U_a + c^2 U_b, d|r_1|^2/dx / 2 = V_1a + c^2 V_1b,
    d|r_2|^2/dx / 2 = V_2a + c^2 V_2b (the rows of dh (n, 8, 8) are dh_j/dx)."""
    d = [dh[:, j] for j in range(8)]
    hj = [h[:, j, None] for j in range(8)]
    return np.stack(
        [
            hj[1] * d[0] + hj[0] * d[1] + hj[4] * d[3] + hj[3] * d[4],
            hj[7] * d[6] + hj[6] * d[7],
            hj[0] * d[0] + hj[3] * d[3],
            hj[6] * d[6],
            hj[1] * d[1] + hj[4] * d[4],
            hj[7] * d[7],
        ],
        axis=1,
    )


#: The object-point conditions as :func:`solve_conditions` takes them (``params`` the
#: plane coordinates of :func:`plane_coordinates`).
PLANE_CONDITIONS = PlaneConditions()


def gram_matrix(B: FloatArray) -> FloatArray:
    """``M = B B^T`` (..., k, k) of B (..., k, m), the products written out for k <= 2."""
    k = B.shape[-2]
    if k > 2:
        return B @ np.swapaxes(B, -1, -2)
    M = np.empty((*B.shape[:-2], k, k))
    M[..., 0, 0] = np.einsum("...m,...m->...", B[..., 0, :], B[..., 0, :])
    if k == 2:
        M[..., 1, 1] = np.einsum("...m,...m->...", B[..., 1, :], B[..., 1, :])
        M[..., 0, 1] = M[..., 1, 0] = np.einsum("...m,...m->...", B[..., 0, :], B[..., 1, :])
    return M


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
    grid = getattr(fn, "grid", None)
    if grid is None:
        o = np.repeat(obs, g, axis=0)
        t = np.tile(_GRID, n)
        w, B, _ = _jacobians(fn, o, t, tuple(np.repeat(p, g, axis=0) for p in params))
        k = B.shape[-2]
        w, M = w.reshape(n, g, k), gram_matrix(B).reshape(n, g, k, k)
    else:
        w, M = grid(obs, np.broadcast_to(_GRID, (n, g)), params)
    with np.errstate(all="ignore"):
        q = _quadratic_by_rows(M, w)
    q = np.where(np.isfinite(q), q, np.inf).reshape(n, g)
    return _GRID[np.argmin(q, axis=-1)]


def _quadratic_by_rows(M: FloatArray, w: FloatArray) -> FloatArray:
    """``w^T M^-1 w`` (n * g,) for M (n, g, k, k), w (n, g, k); ``w^T w`` on the whole grid
    of a row whose M is singular somewhere on it (that row alone; the others keep theirs)."""
    if M.shape[-1] <= 2:
        plain = np.any(_singular(M), axis=-1)[:, None]
        if M.shape[-1] == 1:
            q = w[..., 0] * w[..., 0] / np.where(plain, 1.0, M[..., 0, 0])
        else:  # the 2 x 2 inverse written out
            a, b, d = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
            w0, w1 = w[..., 0], w[..., 1]
            q = (d * w0 * w0 - 2.0 * b * w0 * w1 + a * w1 * w1) / (a * d - b * b)
            q = np.where(plain, w0 * w0 + w1 * w1, q)
        return q.ravel()
    try:
        return np.einsum("...j,...j->...", w, np.linalg.solve(M, w[..., None])[..., 0]).ravel()
    except np.linalg.LinAlgError:
        if len(M) == 1:
            return np.einsum("...j,...j->...", w, w).ravel()
        rows = [_quadratic_by_rows(M[i : i + 1], w[i : i + 1]) for i in range(len(M))]
        return np.concatenate(rows)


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
        M = gram_matrix(B)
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
