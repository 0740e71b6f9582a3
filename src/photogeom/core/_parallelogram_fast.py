"""Fast kernels of van den Heuvel's (1997) direct solution, for the batch and for one problem.

Every function here works on *columns*: the photo coordinates ``x[i], y[i]`` of the corners
P1..P4 (and object / model coordinates likewise) are passed as separate values, each either
a 1-D float64 array of shape (n,) (one entry per problem of a batch) or a Python float (one
problem). The arithmetic is written once and runs with numpy ufuncs on the arrays and with
:mod:`math` on the floats (the namespace ``K`` chooses), so both give the same numbers as
the general functions of :mod:`photogeom.core.parallelogram` and
:mod:`photogeom.core.parallelogram_orientation` (the tests check 1e-12). The inputs are
not validated again: the callers (:func:`photogeom.orient_parallelogram`) check them once.

Nothing here raises for bad geometry: each stage returns a per-problem ``ok`` flag, and the
caller passes the rows that are not ok to the general functions, which give the message.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import special

from photogeom.core.parallelogram import COLLINEAR_TOLERANCE

__all__ = [
    "NUMPY",
    "PRE_ROTATIONS",
    "SCALAR",
    "cayley_scale_iteration",
    "collinear",
    "cos_angle_gradient",
    "impose_rectangle_fast",
    "moment_sums",
    "opk_degrees",
    "opk_degrees_scalar",
    "quadrilateral_codes",
    "rectangularity_statistic",
    "step1_outputs",
    "step2_complete",
    "triangle_dets",
]

Col = Any  # a float64 array of shape (n,) or a Python float
FloatArray = NDArray[np.float64]


class _Namespace:
    """The few non-arithmetic operations, for arrays (numpy) or floats (math)."""

    def __init__(
        self,
        sqrt: Callable[[Col], Col],
        where: Callable[[Col, Col, Col], Col],
        absolute: Callable[[Col], Col],
        maximum: Callable[[Col, Col], Col],
        atan2: Callable[[Col, Col], Col],
        erfc: Callable[[Col], Col],
        isfinite: Callable[[Col], Col],
        indicator: Callable[[Col], Col],
        any_true: Callable[[Col], bool],
    ) -> None:
        self.sqrt = sqrt
        self.where = where
        self.abs = absolute
        self.maximum = maximum
        self.atan2 = atan2
        self.erfc = erfc
        self.isfinite = isfinite
        self.indicator = indicator
        self.any = any_true


NUMPY = _Namespace(
    np.sqrt,
    np.where,
    np.abs,
    np.maximum,
    np.arctan2,
    special.erfc,
    np.isfinite,
    lambda b: b.astype(np.int8),
    lambda b: bool(np.any(b)),
)
SCALAR = _Namespace(
    math.sqrt,
    lambda m, a, b: a if m else b,
    abs,
    max,
    math.atan2,
    math.erfc,
    math.isfinite,
    int,
    bool,
)


# --------------------------------------------------------------------------------------
# step 1: the quadrilateral, the ratios (eq. 4), the model (eq. 5), the shape (17, 18)
# --------------------------------------------------------------------------------------
def triangle_dets(x: Sequence[Col], y: Sequence[Col]) -> list[Col]:
    """Twice the signed areas ``D_m`` of the triangles (P_{m+1}, P_{m+2}, P_{m+3}).

    With a common third component -c the determinants ``[j, k, l]`` of eq. (4) are
    ``-c D_m``, so ``C_j = D_j / D_0`` (remark 1 after eq. 4: c cancels)."""
    out = []
    for m in range(4):
        a, b, e = (m + 1) % 4, (m + 2) % 4, (m + 3) % 4
        out.append((x[b] - x[a]) * (y[e] - y[a]) - (x[e] - x[a]) * (y[b] - y[a]))
    return out


def quadrilateral_codes(x: Sequence[Col], y: Sequence[Col], K: _Namespace) -> tuple[Col, list]:
    """The :class:`~photogeom.core.parallelogram.QuadrilateralStatus` code per problem
    (0 OK, 1 collinear, 2 self-intersecting, 3 non-convex) and the dets ``D_m``."""
    D = triangle_dets(x, y)
    longest2: Col = 0.0
    for i in range(4):
        for j in range(i + 1, 4):
            dx, dy = x[j] - x[i], y[j] - y[i]
            d2 = dx * dx + dy * dy
            longest2 = K.where(d2 > longest2, d2, longest2)
    near = longest2 == 0
    positive: Col = 0
    for m in range(4):
        near = near | (K.abs(D[m]) <= COLLINEAR_TOLERANCE * longest2)
        positive = positive + K.indicator(D[m] > 0)
    odd = K.where(positive < 4 - positive, positive, 4 - positive)
    code = K.where(near, 1, K.where(odd == 2, 2, K.where(odd == 1, 3, 0)))
    return code, D


def step1_outputs(
    x: Sequence[Col], y: Sequence[Col], c: Col, K: _Namespace
) -> tuple[list[Col], list[list[Col]], Col, Col, Col]:
    """Distances (eqs. 4, 5), model points (eq. 5, ``|X_1| = 1``), width/height ratio
    (eq. 17) and the angle at P1 (eq. 18, radians) from valid corners.

    Returns
    -------
    distances : list of 4 columns
    model : list of 4 lists ``[X, Y, Z]`` (camera frame, z < 0 in front)
    ratio, angle : columns
    ok : column of bool, False where a ratio C_i is not positive or not finite
    """
    D = triangle_dets(x, y)
    C = [D[m] / D[0] for m in range(4)]  # eq. (4)
    norm = [K.sqrt(x[i] * x[i] + y[i] * y[i] + c * c) for i in range(4)]
    inv1 = 1.0 / norm[0]
    d = [C[i] * norm[i] for i in range(4)]
    distances = [d[i] / d[0] for i in range(4)]  # exactly 1 for P1
    model = [[C[i] * x[i] * inv1, C[i] * y[i] * inv1, -(C[i] * c) * inv1] for i in range(4)]
    u = [model[1][k] - model[0][k] for k in range(3)]
    v = [model[3][k] - model[0][k] for k in range(3)]
    uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    ratio = K.sqrt(uu) / K.sqrt(vv)
    w = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    cross = K.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    angle = K.atan2(cross, u[0] * v[0] + u[1] * v[1] + u[2] * v[2])
    ok = (C[1] > 0) & (C[2] > 0) & (C[3] > 0) & K.isfinite(C[1] + C[2] + C[3] + ratio)
    return distances, model, ratio, angle, ok


# --------------------------------------------------------------------------------------
# rectangularity (eq. 20): test and adjustment
# --------------------------------------------------------------------------------------
def cos_angle_gradient(
    x: Sequence[Col], y: Sequence[Col], c: Col, K: _Namespace
) -> tuple[Col, list[Col], list[Col]]:
    """cos of the angle at P1 (eqs. 4, 5, 18) and its gradient w.r.t. x_i and y_i
    (reverse mode, the same as ``parallelogram._cos_angle_gradient``)."""
    D = triangle_dets(x, y)
    C1, C3 = D[1] / D[0], D[3] / D[0]
    ux, uy = C1 * x[1] - x[0], C1 * y[1] - y[0]
    vx, vy = C3 * x[3] - x[0], C3 * y[3] - y[0]
    du, dv = c * (C1 - 1.0), c * (C3 - 1.0)
    uv = ux * vx + uy * vy + du * dv
    uu = ux * ux + uy * uy + du * du
    vv = vx * vx + vy * vy + dv * dv
    s = 1.0 / K.sqrt(uu * vv)
    cos = uv * s
    g_uu, g_vv = -cos / (2 * uu), -cos / (2 * vv)
    ubx, uby = s * vx + 2 * g_uu * ux, s * vy + 2 * g_uu * uy
    vbx, vby = s * ux + 2 * g_vv * vx, s * uy + 2 * g_vv * vy
    dub = s * dv + 2 * g_uu * du
    dvb = s * du + 2 * g_vv * dv
    gx: list[Col] = [-(ubx + vbx), C1 * ubx, 0.0, C3 * vbx]
    gy: list[Col] = [-(uby + vby), C1 * uby, 0.0, C3 * vby]
    Cb1 = ubx * x[1] + uby * y[1] + c * dub
    Cb3 = vbx * x[3] + vby * y[3] + c * dvb
    for m, dbar in ((1, Cb1 / D[0]), (3, Cb3 / D[0]), (0, -(Cb1 * C1 + Cb3 * C3) / D[0])):
        a, b, e = (m + 1) % 4, (m + 2) % 4, (m + 3) % 4
        gx[a] = gx[a] + dbar * (y[b] - y[e])
        gy[a] = gy[a] + dbar * (x[e] - x[b])
        gx[b] = gx[b] + dbar * (y[e] - y[a])
        gy[b] = gy[b] - dbar * (x[e] - x[a])
        gx[e] = gx[e] - dbar * (y[b] - y[a])
        gy[e] = gy[e] + dbar * (x[b] - x[a])
    return cos, gx, gy


def rectangularity_statistic(
    cos: Col, gx: Sequence[Col], gy: Sequence[Col], sigma: Col, K: _Namespace
) -> tuple[Col, Col, Col]:
    """Eq. (20) as a test: ``z = |cos| / (sigma |grad cos|)``, its two-sided p-value, and
    ok (False where the angle does not depend on the corners)."""
    g2 = gx[0] * gx[0] + gy[0] * gy[0]
    for i in range(1, 4):
        g2 = g2 + gx[i] * gx[i] + gy[i] * gy[i]
    sig_w = sigma * K.sqrt(g2)
    ok = sig_w > 0
    z = K.abs(cos) / K.where(ok, sig_w, 1.0)
    return z, K.erfc(z / math.sqrt(2.0)), ok


def impose_rectangle_fast(
    x: Sequence[Col],
    y: Sequence[Col],
    c: Col,
    first: tuple[Col, list[Col], list[Col]],
    K: _Namespace,
    *,
    iterations: int = 12,
    tolerance: float = 1e-12,
) -> tuple[list[Col], list[Col], Col]:
    """Minimum-norm corrections making the angle at P1 right (eq. 20), by the iterated
    linearisation of :func:`photogeom.core.adjustment.adjust_conditions` with one
    condition: ``v_{k+1} = B_k^T (B_k v_k - g_k) / (B_k B_k^T)``.

    ``first`` is (cos, gx, gy) at the observations. The iteration runs a fixed number of
    times at most; a problem is done when the largest change of v is below ``tolerance``
    times its largest coordinate. Returns the adjusted x, y and ``ok`` (converged); where
    not converged, the observations unchanged."""
    if K is NUMPY:
        return _impose_rectangle_batch(x, y, c, first, iterations, tolerance)
    scale: Col = K.abs(x[0])
    for col in (*x, *y):
        scale = K.maximum(scale, K.abs(col))
    cos, gx, gy = first
    vx: list[Col] = [0.0] * 4
    vy: list[Col] = [0.0] * 4
    done: Col = False
    prev: tuple[list[Col], list[Col]] | None = None  # F(v) and F(v) - v of the last step
    for _ in range(iterations):
        n2 = gx[0] * gx[0] + gy[0] * gy[0]
        bv = gx[0] * vx[0] + gy[0] * vy[0]
        for i in range(1, 4):
            n2 = n2 + gx[i] * gx[i] + gy[i] * gy[i]
            bv = bv + gx[i] * vx[i] + gy[i] * vy[i]
        k = (bv - cos) / n2
        full = [gx[i] * k for i in range(4)] + [gy[i] * k for i in range(4)]
        v = vx + vy
        f = [full[j] - v[j] for j in range(8)]
        change: Col = K.abs(f[0])
        for j in range(1, 8):
            change = K.maximum(change, K.abs(f[j]))
        step_done = change <= tolerance * scale
        # Anderson acceleration (depth 1) of the fixed-point map, as adjust_conditions
        nxt = full
        if prev is not None:
            df = [f[j] - prev[1][j] for j in range(8)]
            dd = df[0] * df[0]
            dfd = df[0] * f[0]
            for j in range(1, 8):
                dd = dd + df[j] * df[j]
                dfd = dfd + df[j] * f[j]
            gamma = K.where(dd > 0, dfd / K.where(dd > 0, dd, 1.0), 0.0)
            nxt = [full[j] - gamma * (full[j] - prev[0][j]) for j in range(8)]
        prev = (full, f)
        # a problem that is done keeps the plain step F(v) (as adjust_conditions)
        nxt = [K.where(step_done, full[j], nxt[j]) for j in range(8)]
        nxt = [K.where(done, v[j], nxt[j]) for j in range(8)]
        vx, vy = nxt[:4], nxt[4:]
        done = done | step_done
        if not K.any(~done if K is NUMPY else not done):
            break
        cos, gx, gy = cos_angle_gradient(
            [x[i] + vx[i] for i in range(4)], [y[i] + vy[i] for i in range(4)], c, K
        )
    return [x[i] + vx[i] for i in range(4)], [y[i] + vy[i] for i in range(4)], done


def _impose_rectangle_batch(
    x: Sequence[Col],
    y: Sequence[Col],
    c: Col,
    first: tuple[Col, list[Col], list[Col]],
    iterations: int,
    tolerance: float,
) -> tuple[list[Col], list[Col], Col]:
    """:func:`impose_rectangle_fast` for arrays: the same iteration on (4, m) / (8, m)
    stacks, and the problems that are done leave the stack (each iteration works on the
    problems still changing only)."""
    X, Y = np.array(x, dtype=np.float64), np.array(y, dtype=np.float64)
    n = X.shape[1]
    out_x, out_y = X.copy(), Y.copy()
    ok = np.zeros(n, dtype=bool)
    C = np.broadcast_to(np.asarray(c, dtype=np.float64), (n,)).copy()
    scale = np.max(np.abs(np.concatenate([X, Y])), axis=0)
    idx = np.arange(n)
    cos = np.asarray(first[0])
    G = np.concatenate([np.array(first[1]), np.array(first[2])])  # (8, m): gx, gy
    V = np.zeros((8, n))
    PF = PD = V
    for it in range(iterations):
        k = (np.sum(G * V, axis=0) - cos) / np.sum(G * G, axis=0)
        full = G * k
        f = full - V
        done = np.max(np.abs(f), axis=0) <= tolerance * scale
        nxt = full
        if it:  # Anderson acceleration (depth 1), as adjust_conditions
            df = f - PD
            dd = np.sum(df * df, axis=0)
            gamma = np.where(dd > 0, np.sum(df * f, axis=0) / np.where(dd > 0, dd, 1.0), 0.0)
            nxt = np.where(done, full, full - gamma * (full - PF))
        rows = idx[done]
        out_x[:, rows] = X[:, done] + full[:4, done]
        out_y[:, rows] = Y[:, done] + full[4:, done]
        ok[rows] = True
        keep = ~done
        if not np.any(keep):
            break
        if np.any(done):
            X, Y, C, scale, idx = X[:, keep], Y[:, keep], C[keep], scale[keep], idx[keep]
            V, PF, PD = nxt[:, keep], full[:, keep], f[:, keep]
        else:
            V, PF, PD = nxt, full, f
        cos, gx, gy = cos_angle_gradient(list(X + V[:4]), list(Y + V[4:]), C, NUMPY)
        G = np.concatenate([np.array(gx), np.array(gy)])
    return list(out_x), list(out_y), ok


# --------------------------------------------------------------------------------------
# step 2: the Cayley solution with the iterated scale (eqs. 22-26)
# --------------------------------------------------------------------------------------
def _cayley_step(S: Sequence[Col], lam: Col, K: _Namespace) -> tuple[list[Col], Col, Col]:
    """One linear Cayley solution for a given scale, from the moment sums S.

    ``S`` = (Saa (6: xx yy zz xy xz yz), Sbb (6), Sab (9, row-major ``sum a_i b_j``),
    sum|a|^2) of the centred, pre-rotated model a and the centred object points b. With
    ``s = b + lam a`` and ``d = b - lam a`` the least squares of eq. (25) after eliminating
    w (eq. 26) is ``(sum |s|^2 I - s s^T) q = sum s x d = 2 lam sum a x b``.

    Returns the Cayley rotation (9, row-major, eq. 24), the new least-squares scale
    ``sum b.(R a) / sum |a|^2`` and ok (normal matrix regular)."""
    axx, ayy, azz, axy, axz, ayz = S[0:6]
    bxx, byy, bzz, bxy, bxz, byz = S[6:12]
    ab = S[12:21]
    aa = S[21]
    l2 = lam * lam
    tr = (bxx + byy + bzz) + 2 * lam * (ab[0] + ab[4] + ab[8]) + l2 * aa
    # sum s s^T = Sbb + lam (Sab + Sab^T) + lam^2 Saa
    mxx = tr - (bxx + 2 * lam * ab[0] + l2 * axx)
    myy = tr - (byy + 2 * lam * ab[4] + l2 * ayy)
    mzz = tr - (bzz + 2 * lam * ab[8] + l2 * azz)
    mxy = -(bxy + lam * (ab[1] + ab[3]) + l2 * axy)
    mxz = -(bxz + lam * (ab[2] + ab[6]) + l2 * axz)
    myz = -(byz + lam * (ab[5] + ab[7]) + l2 * ayz)
    # rhs = 2 lam sum a x b
    rx = 2 * lam * (ab[5] - ab[7])
    ry = 2 * lam * (ab[6] - ab[2])
    rz = 2 * lam * (ab[1] - ab[3])
    # the symmetric 3x3 system by its adjugate
    c00 = myy * mzz - myz * myz
    c01 = mxz * myz - mxy * mzz
    c02 = mxy * myz - mxz * myy
    c11 = mxx * mzz - mxz * mxz
    c12 = mxy * mxz - mxx * myz
    c22 = mxx * myy - mxy * mxy
    det = mxx * c00 + mxy * c01 + mxz * c02
    ok = K.abs(det) > 1e-30 * tr * tr * tr
    inv = 1.0 / K.where(ok, det, 1.0)
    qx = (c00 * rx + c01 * ry + c02 * rz) * inv
    qy = (c01 * rx + c11 * ry + c12 * rz) * inv
    qz = (c02 * rx + c12 * ry + c22 * rz) * inv
    # eq. (24): R = I + 2 (S + S^2) / (1 + q.q), S = skew(q)
    f = 2.0 / (1.0 + (qx * qx + qy * qy + qz * qz))
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    R = [
        1.0 - f * (yy + zz),
        f * (xy - qz),
        f * (xz + qy),
        f * (xy + qz),
        1.0 - f * (xx + zz),
        f * (yz - qx),
        f * (xz - qy),
        f * (yz + qx),
        1.0 - f * (xx + yy),
    ]
    # sum_i b_i . (R a_i) = sum_jk R_jk Sab[k, j]
    tb = (
        R[0] * ab[0]
        + R[1] * ab[3]
        + R[2] * ab[6]
        + R[3] * ab[1]
        + R[4] * ab[4]
        + R[5] * ab[7]
        + R[6] * ab[2]
        + R[7] * ab[5]
        + R[8] * ab[8]
    )
    return R, tb / aa, ok


def moment_sums(a: Sequence[Sequence[Col]], b: Sequence[Sequence[Col]]) -> list[Col]:
    """The 22 sums of :func:`_cayley_step` from 4 centred points a[i][k], b[i][k]."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    out: list[Col] = []
    for p0, p1, p2, p3 in ((a0, a1, a2, a3), (b0, b1, b2, b3)):
        for j, k in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
            out.append(p0[j] * p0[k] + p1[j] * p1[k] + p2[j] * p2[k] + p3[j] * p3[k])
    for j in range(3):
        for k in range(3):
            out.append(a0[j] * b0[k] + a1[j] * b1[k] + a2[j] * b2[k] + a3[j] * b3[k])
    out.append(out[0] + out[1] + out[2])
    return out


def cayley_scale_iteration(
    S: Sequence[Col], lam: Col, K: _Namespace, *, max_iterations: int = 30
) -> tuple[list[Col], Col, Col, Col]:
    """The scale iteration of ``cayley_similarity`` (with its Aitken extrapolation).

    Returns the Cayley rotation (9 columns) of the last solve, the scale used in it, the
    final scale, and ok (converged with regular normal matrices)."""
    if K is NUMPY:
        return _cayley_scale_batch(S, lam, max_iterations)
    before: Col = math.nan
    moving: Col = True
    R, new, ok = _cayley_step(S, lam, K)
    used = lam
    for it in range(max_iterations):
        if it:
            R_t, new_t, ok_t = _cayley_step(S, lam, K)
            R = [K.where(moving, R_t[k], R[k]) for k in range(9)]
            ok = K.where(moving, ok_t, ok)
            used = K.where(moving, lam, used)
            new = K.where(moving, new_t, lam)
        prev, old = before, lam
        # Aitken's delta-squared extrapolation where three scales converge monotonically
        den = K.where(old != prev, old - prev, math.nan)
        ratio = _divide(new - old, den, K)
        jump = K.isfinite(ratio) & (ratio > 0) & (ratio < 0.95)
        extra = new - _divide((new - old) ** 2, new - 2 * old + prev, K)
        jump = jump & K.isfinite(extra) & (extra > 0)
        nxt = K.where(jump, extra, new)
        step_moving = K.abs(nxt - old) > 1e-13 * K.abs(nxt)
        lam = K.where(moving, nxt, lam)
        before = K.where(moving, K.where(jump, math.nan, old), before)
        moving = moving & step_moving
        if not K.any(moving):
            return R, used, lam, ok
    return R, used, lam, (ok & ~moving) if K is NUMPY else (ok and not moving)


def _cayley_scale_batch(
    S: Sequence[Col], lam: Col, max_iterations: int
) -> tuple[list[Col], Col, Col, Col]:
    """:func:`cayley_scale_iteration` for arrays: each iteration solves only the problems
    whose scale is still changing (the others leave the (22, m) stack of sums)."""
    Sa = np.array(np.broadcast_arrays(*S), dtype=np.float64)  # (22, m)
    n = Sa.shape[1]
    lam_a = np.broadcast_to(np.asarray(lam, dtype=np.float64), (n,)).copy()
    R_out = np.empty((9, n))
    used_out = lam_a.copy()
    lam_out = lam_a.copy()
    ok_out = np.zeros(n, dtype=bool)
    act = np.arange(n)
    before = np.full(n, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(max_iterations):
            R_a, new, ok_a = _cayley_step(list(Sa), lam_a, NUMPY)
            R_out[:, act] = R_a
            used_out[act] = lam_a
            ok_out[act] = ok_a
            prev, old = before, lam_a
            # Aitken's delta-squared extrapolation where three scales converge monotonically
            ratio = (new - old) / np.where(old != prev, old - prev, np.nan)
            jump = np.isfinite(ratio) & (ratio > 0) & (ratio < 0.95)
            extra = new - (new - old) ** 2 / (new - 2 * old + prev)
            jump &= np.isfinite(extra) & (extra > 0)
            nxt = np.where(jump, extra, new)
            lam_out[act] = nxt
            keep = np.abs(nxt - old) > 1e-13 * np.abs(nxt)
            if not np.any(keep):
                return list(R_out), used_out, lam_out, ok_out
            before = np.where(jump, np.nan, old)[keep]
            act, Sa, lam_a = act[keep], Sa[:, keep], nxt[keep]
    ok_out[act] = False
    return list(R_out), used_out, lam_out, ok_out


def _divide(a: Col, b: Col, K: _Namespace) -> Col:
    """a / b with IEEE results (inf, nan) for both arrays and floats."""
    if K is NUMPY:
        with np.errstate(divide="ignore", invalid="ignore"):
            return a / b
    return _div(a, b)


def _div(a: float, b: float) -> float:
    """a / b for floats with numpy's IEEE results (inf, nan) instead of ZeroDivisionError."""
    if b == 0:
        return (
            math.nan
            if a == 0 or math.isnan(a)
            else math.copysign(math.inf, a) * (math.copysign(1.0, b))
        )
    return a / b


def _cross(u: Sequence[Col], v: Sequence[Col]) -> list[Col]:
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _dot(u: Sequence[Col], v: Sequence[Col]) -> Col:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def collinear(P: Sequence[Sequence[Col]], K: _Namespace) -> Col:
    """``parallelogram_orientation._collinear`` on points P[i][k]: True where they lie on
    (or within 1e-10 relative of) one line, or coincide."""
    d = [[P[i][k] - P[0][k] for k in range(3)] for i in range(1, len(P))]
    a2: Col = 0.0
    l2: Col = 0.0
    for i in range(len(d)):
        n = _dot(d[i], d[i])
        l2 = K.where(n > l2, n, l2)
        for j in range(i + 1, len(d)):
            w = _cross(d[i], d[j])
            n = _dot(w, w)
            a2 = K.where(n > a2, n, a2)
    return (a2 <= 1e-20 * l2 * l2) | (l2 <= 0)


def _frame_diagonal(P: Sequence[Sequence[Col]], K: _Namespace) -> list[list[Col]]:
    """The columns e1, e2, e3 of ``parallelogram_orientation._edge_frame``."""
    e1 = [P[1][k] - P[0][k] for k in range(3)]
    e3 = _cross(e1, [P[2][k] - P[0][k] for k in range(3)])
    n1, n3 = K.sqrt(_dot(e1, e1)), K.sqrt(_dot(e3, e3))
    e1 = [e / n1 for e in e1]
    e3 = [e / n3 for e in e3]
    return [e1, _cross(e3, e1), e3]


#: Diagonals of the four pre-rotations of ``cayley_similarity`` (identity, 180 deg about
#: x, y, z).
PRE_ROTATIONS = ((1.0, 1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0))


def step2_complete(
    model: Sequence[Sequence[Col]], obj: Sequence[Sequence[Col]], K: _Namespace
) -> tuple[list[Col], list[Col], Col, Col]:
    """``cayley_similarity(model, obj)`` for 4 whole points (eqs. 21-26).

    Parameters are columns ``model[i][k]`` and ``obj[i][k]`` (i the corner, k the axis);
    the object columns may be floats shared by all problems of a batch.

    Returns
    -------
    rotation : list of 9 columns (row-major), photo frame to object space
    projection_centre : list of 3 columns
    scale : column
    ok : column of bool; False where the points are collinear, the rough rotation is not
        defined, or the iteration did not converge (the caller uses the general path).
    """
    n = len(model)
    bad = collinear(obj, K) | collinear(model, K)
    mm = [sum_k / n for sum_k in _sum_points(model)]
    mo = [sum_k / n for sum_k in _sum_points(obj)]
    a = [[model[i][k] - mm[k] for k in range(3)] for i in range(n)]
    b = [[obj[i][k] - mo[k] for k in range(3)] for i in range(n)]
    aa = sum(_dot(p, p) for p in a[1:]) + _dot(a[0], a[0])
    bb = sum(_dot(p, p) for p in b[1:]) + _dot(b[0], b[0])
    lam0 = K.sqrt(bb / aa)  # eq. (22)
    # the pre-rotation from the rough R0 = E_X E_m^T: only its diagonal is needed
    EX, Em = _frame_diagonal(obj, K), _frame_diagonal(model, K)
    r = [EX[0][i] * Em[0][i] + EX[1][i] * Em[1][i] + EX[2][i] * Em[2][i] for i in range(3)]
    bad = (
        bad | ~K.isfinite(r[0] + r[1] + r[2])
        if K is NUMPY
        else bad or not math.isfinite(r[0] + r[1] + r[2])
    )
    traces = [p[0] * r[0] + p[1] * r[1] + p[2] * r[2] for p in PRE_ROTATIONS]
    best: Col = traces[0]
    sign = [1.0, 1.0, 1.0]
    sx: Col = 1.0
    sy: Col = 1.0
    sz: Col = 1.0
    for k in (1, 2, 3):
        better = traces[k] > best
        best = K.where(better, traces[k], best)
        sx = K.where(better, PRE_ROTATIONS[k][0], sx)
        sy = K.where(better, PRE_ROTATIONS[k][1], sy)
        sz = K.where(better, PRE_ROTATIONS[k][2], sz)
    sign = [sx, sy, sz]
    ap = [[p[k] * sign[k] for k in range(3)] for p in a]
    S = moment_sums(ap, b)
    Rc, used, lam, ok = cayley_scale_iteration(S, lam0, K)
    # R = Rc P (P diagonal); X0 = mean X - lam R mean Xm (eq. 26 with w eliminated)
    R = [Rc[3 * j + k] * sign[k] for j in range(3) for k in range(3)]
    X0 = [mo[j] - used * (R[3 * j] * mm[0] + R[3 * j + 1] * mm[1] + R[3 * j + 2] * mm[2])
          for j in range(3)]  # fmt: skip
    good = ok & ~bad if K is NUMPY else ok and not bad
    return R, X0, lam, good


def _sum_points(P: Sequence[Sequence[Col]]) -> list[Col]:
    return [sum((p[k] for p in P[1:]), P[0][k]) for k in range(3)]


def opk_degrees(R: FloatArray) -> FloatArray:
    """``degrees(rotation.opk_from_matrix(R))`` for rotation matrices (m, 3, 3) that are
    rotations by construction (no check): omega, phi, kappa (m, 3) in degrees."""
    phi = np.arcsin(np.clip(R[:, 0, 2], -1.0, 1.0))
    omega = np.arctan2(-R[:, 1, 2], R[:, 2, 2])
    kappa = np.arctan2(-R[:, 0, 1], R[:, 0, 0])
    lock = np.hypot(R[:, 0, 0], R[:, 0, 1]) < 1e-12
    if np.any(lock):
        omega = np.where(lock, np.arctan2(R[:, 2, 1], R[:, 1, 1]), omega)
        kappa = np.where(lock, 0.0, kappa)
    return np.degrees(np.stack([omega, phi, kappa], axis=-1))


def opk_degrees_scalar(R: Sequence[float]) -> list[float]:
    """:func:`opk_degrees` of one rotation matrix given as 9 floats (row-major)."""
    phi = math.asin(min(max(R[2], -1.0), 1.0))
    omega = math.atan2(-R[5], R[8])
    kappa = math.atan2(-R[1], R[0])
    if math.hypot(R[0], R[1]) < 1e-12:
        omega, kappa = math.atan2(R[7], R[4]), 0.0
    return [math.degrees(omega), math.degrees(phi), math.degrees(kappa)]
