"""The engine of the refinement: a batched Gauss-Newton (SQP) adjustment of the eight photo
coordinates of a parallelogram's corners under its constraints (van den Heuvel 1997, eq. 17
and eq. 20 as conditions; the collinearity equations).

Internal: the public entry point is :func:`photogeom.parallelogram.refine_parallelogram`,
whose module docstring describes the model, the datums and the numerics. Here: the
affine parametrisation of the corners (known coordinates and the parallelogram condition),
the collinearity equations and their Jacobian, the constraints (|P1| = 1, eq. 20, eq. 17),
the bordered normal equations, the iteration, the propagation of the covariance to the
outputs, and the reflected start for the second minimum of the planar ambiguity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.parallelogram._refinement_guard import divergence, solve_finite

MAX_ITERATIONS = 50
STEP_TOLERANCE = 1e-8  # relative step at which an iteration has converged (error ~1e-16 noise-free)
RCOND = 1e-12  # reciprocal condition of the (equilibrated) bordered matrix: degenerate
MAX_STEP = 0.2  # trust region, relative to each parameter's scale
SECOND_ITERATIONS = 20  # a start by reflection that needs more is not near-affine
#: the view counts as near-affine (and the second minimum is searched) when the reflected
#: start reprojects within this RMS, in units of sigma: the perspective cue that tells the
#: two solutions apart is then weak
NEAR_AFFINE_RMS = 25.0


# --------------------------------------------------------------------------------------
# Small unchecked helpers for the inner loop (the inputs are the engine's own arrays)
# --------------------------------------------------------------------------------------
def _skew(v: FloatArray) -> FloatArray:
    """``[v]x`` (..., 3, 3) of v (..., 3), without the input checks of rotation.skew."""
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([z, -w, y, w, z, -x, -y, x, z], axis=-1).reshape(*v.shape[:-1], 3, 3)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross products of (..., 3) arrays."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _opk(R: FloatArray) -> FloatArray:
    """omega, phi, kappa (m, 3) in radians of the engine's own rotations (m, 3, 3): the
    formulas of rotation.opk_from_matrix without its input check."""
    phi = np.arcsin(np.clip(R[:, 0, 2], -1.0, 1.0))
    omega = np.arctan2(-R[:, 1, 2], R[:, 2, 2])
    kappa = np.arctan2(-R[:, 0, 1], R[:, 0, 0])
    lock = np.hypot(R[:, 0, 0], R[:, 0, 1]) < 1e-12
    if np.any(lock):
        omega = np.where(lock, np.arctan2(R[:, 2, 1], R[:, 1, 1]), omega)
        kappa = np.where(lock, 0.0, kappa)
    return np.stack([omega, phi, kappa], axis=-1)


def _exp_rotation(d: FloatArray) -> FloatArray:
    """Rodrigues' formula ``exp([d]x)`` (n, 3, 3) for rotation vectors d (n, 3)."""
    theta2 = np.sum(d * d, axis=-1)[:, None, None]
    small = theta2 < 1e-16
    theta = np.sqrt(np.where(small, 1.0, theta2))
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(theta) / theta)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(theta)) / (theta * theta))
    K = _skew(d)
    return np.eye(3) + a * K + b * (K @ K)


# --------------------------------------------------------------------------------------
# Structure of one group of problems (same datum, same pattern of known coordinates)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Structure:
    """What a group of problems shares: the datum, the unknowns and the constraints."""

    object_frame: bool
    estimate_focal: bool
    shape: str
    ratio: float
    base: FloatArray  # (12, 12): X = base @ known_values + gen @ z
    gen: FloatArray  # (12, m)
    n_rot: int  # 3 in the object frame, else 0

    @property
    def m(self) -> int:
        return int(self.gen.shape[1])

    @property
    def n_params(self) -> int:
        return 2 * self.n_rot + self.m + int(self.estimate_focal)

    @property
    def n_slots(self) -> int:
        """Constraint slots: |P1| = 1 (camera frame) and the shape condition."""
        return int(not self.object_frame) + int(self.shape != "parallelogram")


def linear_structure(known: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
    """The affine parametrisation of the 12 corner coordinates (P1 x, y, z, ..., P4 z).

    Known coordinates are fixed; on every axis where not all four are known, the
    parallelogram condition ``X1 - X2 + X3 - X4 = 0`` is imposed on the unknown ones, which
    are then ``u = u0 + N z`` (minimum-norm particular solution plus a null-space basis).
    Returns ``base`` (12, 12) and ``gen`` (12, m) with ``X = base @ x_known + gen @ z``.
    """
    unknown = np.flatnonzero(~known)
    rows = []
    for axis in range(3):
        idx = [3 * i + axis for i in range(4)]
        if not known[idx].all():
            row = np.zeros(12)
            row[idx] = (1.0, -1.0, 1.0, -1.0)
            rows.append(row)
    base = np.diag(known.astype(float))
    if unknown.size == 0:
        return base, np.zeros((12, 0))
    A = np.array(rows).reshape(len(rows), 12)
    A_u = A[:, unknown]
    _, s, Vt = np.linalg.svd(A_u)
    rank = int(np.sum(s > 1e-12))
    null = Vt[rank:].T  # (n_unknown, m)
    pinv = np.linalg.pinv(A_u) if rows else np.zeros((unknown.size, 0))
    base[unknown, :] = -(pinv @ A) * known  # u0 = -pinv(A_u) A_k x_k
    gen = np.zeros((12, null.shape[1]))
    gen[unknown, :] = null
    return base, gen


# --------------------------------------------------------------------------------------
# The model: corners, projection, Jacobians and constraints for a group (n problems)
# --------------------------------------------------------------------------------------
@dataclass
class State:
    """The unknowns of n problems: R (n, 3, 3), X0 (n, 3), free coordinates z (n, m), c (n,)."""

    R: FloatArray  # (n, 3, 3)
    X0: FloatArray  # (n, 3)
    z: FloatArray  # (n, m)
    c: FloatArray  # (n,)


def corner_coordinates(st: Structure, xk: FloatArray, s: State) -> tuple[FloatArray, FloatArray]:
    """Corner coordinates X (n, 4, 3) in the datum frame and p (n, 4, 3) in the camera
    frame: ``p = R^T (X - X0)`` (the identity in the camera-frame datum)."""
    X = (xk @ st.base.T + s.z @ st.gen.T).reshape(-1, 4, 3)
    if not st.object_frame:
        return X, X
    return X, (X - s.X0[:, None, :]) @ s.R


def project(p: FloatArray, c: FloatArray) -> FloatArray:
    """Collinearity: ``x = -c p_x / p_z``, ``y = -c p_y / p_z``; (n, 4, 3) -> (n, 4, 2)."""
    return -c[:, None, None] * p[..., :2] / p[..., 2:3]


def jacobian(st: Structure, s: State, p: FloatArray, xy: FloatArray) -> FloatArray:
    """d(photo coordinates)/d(parameters), shape (n, 8, P).

    With ``f = -c / p_z`` and ``u = p_xy / p_z``, ``d(x, y)/dp`` has the rows
    ``g_x = f (1, 0, -u_x)`` and ``g_y = f (0, 1, -u_y)``. Rotation increment
    (R <- R exp([d]x), dp/dd = [p]x, row ``g x p``), projection centre (dp/dX0 = -R^T,
    row ``-R g``), free object coordinates z (row ``(R g) G_i``), focal length (``x / c``).
    """
    n = p.shape[0]
    f = -s.c[:, None] / p[..., 2]  # (n, 4)
    ux, uy = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    J = np.empty((n, 4, 2, st.n_params))
    G = st.gen.reshape(4, 3, st.m)
    zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
    if st.object_frame:
        px, py, pz = p[..., 0], p[..., 1], p[..., 2]
        J[:, :, 0, 0], J[:, :, 0, 1], J[:, :, 0, 2] = f * ux * py, -f * (ux * px + pz), f * py
        J[:, :, 1, 0], J[:, :, 1, 1], J[:, :, 1, 2] = f * (pz + uy * py), -f * uy * px, -f * px
        R = s.R[:, None]  # (n, 1, 3, 3); R g is a combination of R's columns
        qx = f[..., None] * (R[..., 0] - ux[..., None] * R[..., 2])  # (n, 4, 3)
        qy = f[..., None] * (R[..., 1] - uy[..., None] * R[..., 2])
        J[:, :, 0, 3:6], J[:, :, 1, 3:6] = -qx, -qy
        if st.m:
            J[:, :, 0, zs] = np.einsum("nai,aim->nam", qx, G)
            J[:, :, 1, zs] = np.einsum("nai,aim->nam", qy, G)
    else:
        g = np.zeros((n, 4, 2, 3))
        g[..., 0, 0], g[..., 1, 1] = f, f
        g[..., 0, 2], g[..., 1, 2] = -f * ux, -f * uy
        J[..., zs] = g @ G[None]
    if st.estimate_focal:
        J[..., -1] = xy / s.c[:, None, None]
    return J.reshape(n, 8, st.n_params)


def constraint_values(
    st: Structure, X: FloatArray, active: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Constraint values h (n, K) and gradients C (n, P, K); inactive slots are zero.

    Camera frame: ``|P1|^2 - 1 = 0`` (datum). Rectangle, eq. (20) in the object:
    ``(P2 - P1) . (P4 - P1) = 0``. Known ratio r, eq. (17): ``|P2 - P1|^2 - r^2
    |P4 - P1|^2 = 0``.
    """
    n = X.shape[0]
    K = st.n_slots
    h = np.zeros((n, K))
    C = np.zeros((n, st.n_params, K))
    G = st.gen.reshape(4, 3, st.m)
    zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
    k = 0
    if not st.object_frame:
        h[:, 0] = np.sum(X[:, 0] ** 2, axis=-1) - 1.0
        C[:, zs, 0] = 2.0 * X[:, 0] @ G[0]
        k = 1
    if st.shape != "parallelogram":
        E1, E2 = X[:, 1] - X[:, 0], X[:, 3] - X[:, 0]
        D1, D2 = G[1] - G[0], G[3] - G[0]
        if st.shape == "rectangle":
            h[:, k] = np.sum(E1 * E2, axis=-1)
            C[:, zs, k] = E2 @ D1 + E1 @ D2
        else:
            r2 = st.ratio**2
            h[:, k] = np.sum(E1 * E1, axis=-1) - r2 * np.sum(E2 * E2, axis=-1)
            C[:, zs, k] = 2.0 * (E1 @ D1) - 2.0 * r2 * (E2 @ D2)
        h[:, k] *= active
        C[:, :, k] *= active[:, None]
    return h, C


def constraint_hessians(st: Structure) -> FloatArray:
    """Second derivatives (K, m, m) of the constraints in z (they are quadratic in z)."""
    G = st.gen.reshape(4, 3, st.m)
    out = []
    if not st.object_frame:
        out.append(2.0 * G[0].T @ G[0])
    if st.shape != "parallelogram":
        D1, D2 = G[1] - G[0], G[3] - G[0]
        if st.shape == "rectangle":
            out.append(D1.T @ D2 + D2.T @ D1)
        else:
            out.append(2.0 * (D1.T @ D1 - st.ratio**2 * D2.T @ D2))
    return np.array(out).reshape(len(out), st.m, st.m)


def equilibration(M: FloatArray, P: int) -> FloatArray:
    """Jacobi scaling S (n, P + K) of the bordered matrix: unit diagonal of the normal
    matrix and unit constraint gradients, so that its condition says something."""
    d = np.diagonal(M, axis1=-2, axis2=-1)[:, :P]
    sp = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    norms = np.sqrt(np.sum((M[:, :P, P:] * sp[:, :, None]) ** 2, axis=1))
    sk = 1.0 / np.where(norms > 0, norms, 1.0)
    return np.concatenate([sp, sk], axis=-1)


def bordered_matrix(
    st: Structure, J: FloatArray, C: FloatArray, active: FloatArray
) -> tuple[FloatArray, int]:
    """The bordered normal matrix (n, P + K, P + K); an inactive slot gets a unit diagonal."""
    P = st.n_params
    K = st.n_slots
    n = J.shape[0]
    M = np.zeros((n, P + K, P + K))
    M[:, :P, :P] = np.swapaxes(J, -1, -2) @ J
    M[:, :P, P:] = C
    M[:, P:, :P] = np.swapaxes(C, -1, -2)
    if st.shape != "parallelogram":
        M[:, P + K - 1, P + K - 1] = 1.0 - active
    return M, P


def retract(st: Structure, s: State, d: FloatArray) -> State:
    """Apply a parameter step d (n, P): ``R exp([d_rot]x)``, ``X0 + d``, ``z + d``, ``c + d``."""
    o = 2 * st.n_rot
    R, X0 = s.R, s.X0
    if st.object_frame:
        R = R @ _exp_rotation(d[:, :3])
        X0 = X0 + d[:, 3:6]
    z = s.z + d[:, o : o + st.m]
    c = s.c + d[:, -1] if st.estimate_focal else s.c
    return State(R, X0, z, c)


def output_covariances(
    st: Structure, xk: FloatArray, s: State, Q: FloatArray
) -> dict[str, FloatArray]:
    """Propagate the parameter covariance Q (n, P, P) to every output, ``Jo Q Jo^T``.

    The outputs' Jacobians are analytic in the corners: model points ``p / |p1|`` (eq. 5),
    distance ratios ``|p_j| / |p1|`` (eq. 4), ``|E1| / |E2|`` (eq. 17) and the angle
    between E1 and E2 (eq. 18), with ``E1 = P2 - P1``, ``E2 = P4 - P1``; the focal length
    and X0 are parameters; omega-phi-kappa by central differences in the rotation
    increment (step 1e-6 rad).
    """
    n, P = Q.shape[0], st.n_params
    X, p = corner_coordinates(st, xk, s)
    G = st.gen.reshape(4, 3, st.m)
    zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
    dX = np.zeros((n, 4, 3, P))
    dX[..., zs] = G
    if st.object_frame:
        Rt = np.swapaxes(s.R, -1, -2)
        dp = np.zeros((n, 4, 3, P))
        dp[..., 0:3] = _skew(p)
        dp[..., 3:6] = -Rt[:, None]
        dp[..., zs] = Rt[:, None] @ G[None]
    else:
        dp = dX
    dist = np.linalg.norm(p, axis=-1)  # (n, 4)
    ddist = np.sum(p[..., None] * dp, axis=-2) / dist[..., None]  # (n, 4, P)
    d1, dd1 = dist[:, 0], ddist[:, 0]
    J: dict[str, FloatArray] = {}
    J["model_points"] = (
        dp / d1[:, None, None, None] - p[..., None] * (dd1 / d1[:, None] ** 2)[:, None, None, :]
    ).reshape(n, 12, P)
    J["distances"] = (
        ddist / d1[:, None, None] - (dist / d1[:, None] ** 2)[..., None] * dd1[:, None, :]
    )
    E1, E2 = X[:, 1] - X[:, 0], X[:, 3] - X[:, 0]
    dE1, dE2 = dX[:, 1] - dX[:, 0], dX[:, 3] - dX[:, 0]
    n1, n2 = np.linalg.norm(E1, axis=-1), np.linalg.norm(E2, axis=-1)
    dn1 = np.sum(E1[..., None] * dE1, axis=-2) / n1[:, None]
    dn2 = np.sum(E2[..., None] * dE2, axis=-2) / n2[:, None]
    J["width_height_ratio"] = (dn1 / n2[:, None] - (n1 / n2**2)[:, None] * dn2)[:, None]
    cos_a = np.sum(E1 * E2, axis=-1) / (n1 * n2)
    dcos = np.sum(dE1 * E2[..., None] + E1[..., None] * dE2, axis=-2) / (n1 * n2)[:, None] - cos_a[
        :, None
    ] * (dn1 / n1[:, None] + dn2 / n2[:, None])
    sin_a = np.sqrt(np.maximum(1.0 - cos_a**2, 1e-300))
    J["angle_deg"] = np.degrees(-dcos / sin_a[:, None])[:, None]
    if st.estimate_focal:
        J["focal_length"] = np.zeros((n, 1, P))
        J["focal_length"][:, 0, -1] = 1.0
    if st.object_frame:
        J["projection_centre"] = np.zeros((n, 3, P))
        J["projection_centre"][:, :, 3:6] = np.eye(3)
        h = 1e-6
        eye = np.eye(3) * h
        Rpm = s.R[None] @ _exp_rotation(np.concatenate([eye, -eye]))[:, None]  # (6,n,3,3)
        opk = _opk(Rpm.reshape(-1, 3, 3)).reshape(2, 3, n, 3)
        diff = (opk[0] - opk[1] + np.pi) % (2.0 * np.pi) - np.pi  # (3, n, 3)
        J["omega_phi_kappa_deg"] = np.zeros((n, 3, P))
        J["omega_phi_kappa_deg"][:, :, 0:3] = np.degrees(np.moveaxis(diff, 0, -1) / (2.0 * h))
    cov = {key: Jo @ Q @ np.swapaxes(Jo, -1, -2) for key, Jo in J.items()}
    for key in ("width_height_ratio", "angle_deg", "focal_length"):
        if key in cov:
            # a variance; a quantity fixed by the constraints (a known ratio) has 0, which
            # rounding can leave a few ulps below it
            cov[key] = np.maximum(cov[key][:, 0, 0], 0.0)
    return cov


# --------------------------------------------------------------------------------------
# Gauss-Newton on a group
# --------------------------------------------------------------------------------------
@dataclass
class GroupResult:
    """The adjusted state, corners, photo coordinates, iteration counts, convergence flags,
    parameter covariance Q (n, P, P) and redundancy of a group."""

    state: State
    X: FloatArray
    p: FloatArray
    xy: FloatArray
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    Q: FloatArray
    redundancy: NDArray[np.int64]
    diverged: NDArray[np.int8]  # a key of DIVERGED, 0 where the iteration did not diverge


def shape_activity(st: Structure, xk: FloatArray) -> FloatArray:
    """1.0 where the shape condition constrains the free coordinates, 0.0 where the known
    object coordinates already fix the shape (the condition is then data, not a constraint)."""
    n = xk.shape[0]
    if st.shape == "parallelogram":
        return np.zeros(n)
    if not st.object_frame:
        return np.ones(n)
    if st.m == 0:
        return np.zeros(n)
    G = st.gen.reshape(4, 3, st.m)
    D1, D2 = G[1] - G[0], G[3] - G[0]
    X = (xk @ st.base.T).reshape(n, 4, 3)
    E1, E2 = X[:, 1] - X[:, 0], X[:, 3] - X[:, 0]
    if st.shape == "rectangle":
        quad = D1.T @ D2 + D2.T @ D1
        lin = E2 @ D1 + E1 @ D2
    else:
        r2 = st.ratio**2
        quad = D1.T @ D1 - r2 * D2.T @ D2
        lin = E1 @ D1 - r2 * (E2 @ D2)
    scale = 1.0 + np.abs(xk).max(axis=-1)
    on = (np.abs(quad).max() > 1e-12) | (np.abs(lin).max(axis=-1) > 1e-12 * scale)
    return on.astype(float)


def _newton_step(
    st: Structure,
    xk: FloatArray,
    obs: FloatArray,
    w: FloatArray,
    active: FloatArray,
    mu: FloatArray,
    s: State,
    hess: FloatArray,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """One Gauss-Newton (SQP) step of the problems of ``s``: the step (m, P) and the new
    multipliers (m, n_slots), NaN replaced by zero, and where the solution was not finite
    (normal equations with infinite or NaN entries); ``hess`` the constraints' Hessians."""
    P = st.n_params
    X, p = corner_coordinates(st, xk, s)
    xy = project(p, s.c)
    J = jacobian(st, s, p, xy) * w
    r = ((obs - xy) * w).reshape(-1, 8, 1)
    h, C = constraint_values(st, X, active)
    M, _ = bordered_matrix(st, J, C, active)
    # SQP: the Hessian of the Lagrangian carries the constraints' curvature times the
    # multipliers of the last step (else the convergence is only linear with noise)
    if st.n_slots and st.m:
        zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
        M[:, zs, zs] += (mu @ hess.reshape(st.n_slots, -1)).reshape(-1, st.m, st.m)
    rhs = np.concatenate([(np.swapaxes(J, -1, -2) @ r)[..., 0], -h], axis=-1)
    S = equilibration(M, P)
    sol = solve_finite(M * S[:, :, None] * S[:, None, :], rhs * S) * S
    mu_new = np.where(np.isfinite(sol[:, P:]), sol[:, P:], 0.0)
    broken = np.asarray(~np.isfinite(sol).all(axis=-1), dtype=bool)
    return np.where(np.isfinite(sol[:, :P]), sol[:, :P], 0.0), mu_new, broken


def _inverse_at(
    st: Structure, xk: FloatArray, s: State, w: FloatArray, active: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """At the solution ``s``: corners X, model p, projections xy, the inverse of the
    bordered matrix (NaN where it is singular: 1-norm condition of the equilibrated matrix
    above 1/RCOND) and where it is regular."""
    X, p = corner_coordinates(st, xk, s)
    xy = project(p, s.c)
    J = jacobian(st, s, p, xy) * w
    _, C = constraint_values(st, X, active)
    M, _ = bordered_matrix(st, J, C, active)
    S = equilibration(M, st.n_params)
    Ms = M * S[:, :, None] * S[:, None, :]
    finite = np.isfinite(Ms).all(axis=(-2, -1))
    Ms[~finite] = np.eye(Ms.shape[-1])  # a diverged problem: not regular, below
    try:
        inv_s = np.linalg.inv(Ms)
        # 1-norm condition number of the equilibrated matrix
        cond = np.abs(Ms).sum(axis=-2).max(axis=-1) * np.abs(inv_s).sum(axis=-2).max(axis=-1)
        regular = finite & np.isfinite(cond) & (cond < 1.0 / RCOND)
    except np.linalg.LinAlgError:  # an exactly singular matrix somewhere in the batch
        ev = np.abs(np.linalg.eigvalsh(Ms))
        regular = finite & (ev.min(axis=-1) > RCOND * ev.max(axis=-1))
        inv_s = np.full_like(M, np.nan)
        if regular.any():
            inv_s[regular] = np.linalg.inv(Ms[regular])
    Minv = np.where(regular[:, None, None], inv_s * S[:, :, None] * S[:, None, :], np.nan)
    return X, p, xy, Minv, regular


def solve_group(
    st: Structure,
    xk: FloatArray,
    obs: FloatArray,
    sigma: FloatArray,
    s: State,
    length: FloatArray,
    max_iterations: int = MAX_ITERATIONS,
    avoid_normal: FloatArray | None = None,
) -> GroupResult:
    """Gauss-Newton (SQP) on the bordered normal equations; each iteration works on the
    problems that have not converged yet. With ``avoid_normal`` (n, 3), the search for a
    second minimum, a problem is given up as soon as its plane normal comes back within
    1e-4 rad of the first solution's or a corner goes behind the camera."""
    n = obs.shape[0]
    active = shape_activity(st, xk)
    P = st.n_params
    iterations = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    scale = np.ones((n, P))
    scale[:, st.n_rot : 2 * st.n_rot + st.m] = length[:, None]
    if st.estimate_focal:
        scale[:, -1] = s.c
    w = 1.0 / sigma[:, None, None]
    mu = np.zeros((n, st.n_slots))
    hess = constraint_hessians(st)
    gave_up = np.zeros(n, dtype=bool)
    diverged = np.zeros(n, dtype=np.int8)
    R, X0, z, c = s.R.copy(), s.X0.copy(), s.z.copy(), s.c.copy()
    for _ in range(max_iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        sa = State(R[act], X0[act], z[act], c[act])
        step, mu[act], broken = _newton_step(
            st, xk[act], obs[act], w[act], active[act], mu[act], sa, hess
        )
        # a trust region: no step larger than 0.2 of each parameter's scale (radians, the
        # object distance, the focal length), so a poor start cannot throw it far away
        rel = np.abs(step / scale[act]).max(axis=-1, initial=0.0)
        step *= np.minimum(1.0, MAX_STEP / np.maximum(rel, 1e-300))[:, None]
        moved = retract(st, sa, step)
        R[act], X0[act], z[act], c[act] = moved.R, moved.X0, moved.z, moved.c
        iterations[act] += 1
        done[act] = rel < STEP_TOLERANCE
        code = divergence(st, moved, scale[act, -1], broken)
        diverged[act] = code
        done[act] |= code > 0
        if avoid_normal is not None:
            _, p_new = corner_coordinates(st, xk[act], moved)
            back = np.sum(plane_normal(p_new) * avoid_normal[act], axis=-1) > np.cos(1e-4)
            lost = back | ~(p_new[..., 2] < 0).all(axis=-1)
            done[act] |= lost
            gave_up[act] |= lost
    s = State(R, X0, z, c)
    X, p, xy, Minv, regular = _inverse_at(st, xk, s, w, active)
    finite = np.isfinite(p).all(axis=(-2, -1)) & (p[..., 2] < 0).all(axis=-1)
    converged = done & ~gave_up & regular & finite & (diverged == 0)
    redundancy = (8 - P + np.round(active).astype(np.int64) + int(not st.object_frame)).astype(
        np.int64
    )
    Q = Minv[:, :P, :P]
    return GroupResult(s, X, p, xy, iterations, converged, Q, redundancy, diverged)


def flip_state(st: Structure, s: State, p: FloatArray) -> State:
    """Start for the second minimum: reflect the plane normal about the line of sight to
    the centroid (Collins & Bartoli 2014, the two-fold IPPE solution in the affine limit)
    and rotate the corners about the centroid accordingly."""
    centroid = p.mean(axis=1)
    v = centroid / np.linalg.norm(centroid, axis=-1, keepdims=True)
    n1 = _cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    n1 /= np.linalg.norm(n1, axis=-1, keepdims=True)
    n2 = 2.0 * np.sum(n1 * v, axis=-1, keepdims=True) * v - n1
    axis = _cross(n1, n2)
    sin_t = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(sin_t, np.sum(n1 * n2, axis=-1, keepdims=True))
    Rf = _exp_rotation(axis / np.where(sin_t > 0, sin_t, 1.0) * angle)
    if st.object_frame:
        R2 = s.R @ np.swapaxes(Rf, -1, -2)
        shift = centroid - np.einsum("nji,nj->ni", Rf, centroid)
        X02 = s.X0 + np.einsum("nij,nj->ni", s.R, shift)
        return State(R2, X02, s.z.copy(), s.c.copy())
    flipped = centroid[:, None] + np.einsum("nij,naj->nai", Rf, p - centroid[:, None])
    flipped /= np.linalg.norm(flipped[:, 0], axis=-1)[:, None, None]
    return State(s.R, s.X0, flipped.reshape(-1, 12) @ st.gen, s.c.copy())


def plane_normal(p: FloatArray) -> FloatArray:
    n = _cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    return n / np.linalg.norm(n, axis=-1, keepdims=True)
