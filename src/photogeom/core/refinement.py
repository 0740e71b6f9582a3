"""Least-squares refinement of the parallelogram orientation, with covariances, and the
two-fold planar ambiguity.

Beyond van den Heuvel (1997): the direct solution (eqs. 4-5, 17-26) uses the eight image
coordinates of the four corners without redundancy, or imposes the rectangularity
condition (eq. 20) on the observations only. Here all eight image coordinates are adjusted
together under every constraint that applies — the parallelogram ``P1 + P3 = P2 + P4``, a
right angle (eq. 20), a known width/height ratio (eq. 17) — with the focal length as an
unknown when it is to be estimated. The model is Gauss-Markov with constraints: the
observations are the photo coordinates ``l``, the adjusted ones ``l + v = f(theta)`` follow
the collinearity equations (DESIGN.md: ``X - X0 = lambda R (x, y, -c)``), and each
Gauss-Newton step solves the bordered (KKT) normal equations

    [ J^T P J   C ] [ dtheta ]   [ J^T P (l - f) ]
    [ C^T       0 ] [ mu     ] = [ -h            ]

for all problems at once (numpy batched linear algebra). The upper-left block of the
inverse of the bordered matrix is the covariance of ``theta`` (the a-priori ``sigma`` is
in ``P``); every output's covariance is propagated through its Jacobian.

Two datums:

- *camera frame* (no object coordinates): the unknowns are the model points in the photo
  camera frame (``P3 = P2 + P4 - P1`` eliminated), the scale fixed by ``|P1| = 1``;
- *object frame* (object coordinates with NaN for unknown ones, at least 7 known): a
  resection with rotation, projection centre and the unknown object coordinates (under the
  parallelogram condition) as parameters; known coordinates are held fixed.

The planar ambiguity: for a plane seen nearly affinely the reprojection error has two local
minima whose plane normals are mirror images about the line of sight (Collins & Bartoli
2014, "Infinitesimal plane-based pose estimation", IJCV 109: the two-fold solution of
IPPE). The second minimum is reached by reflecting the refined normal about the line of
sight to the centroid, rotating the corners about the centroid accordingly, and refining
again; it is reported with its residual when it is a distinct local minimum in front of
the camera. The view counts as near-affine, and the search is made, when that reflected
start reprojects within 25 sigma (RMS) of the observations; beyond that the perspective
tells the two apart and no second minimum of any statistical weight exists.

Numerics: the step is a sequential-quadratic-programming step (the constraints' curvature
times the last multipliers is added to the normal matrix, which keeps the convergence fast
when a constraint works against the data), limited to a trust region of 0.2 of each
parameter's scale; the bordered matrix is equilibrated (Jacobi scaling) before it is
solved, and its 1-norm condition decides degeneracy (above 1e12).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.core.errors import DegenerateConfigurationError, InputError
from photogeom.core.rotation import (
    check_rotation_matrix,
    matrix_from_rotvec,
    opk_from_matrix,
    skew,
)
from photogeom.core.validation import as_array, as_positive, check_choice

__all__ = ["RefinedSolution", "refine_parallelogram"]

FloatArray = NDArray[np.float64]

_MAX_ITERATIONS = 50
_STEP_TOLERANCE = 1e-10  # relative step size at which an iteration has converged
_RCOND = 1e-12  # reciprocal condition of the (equilibrated) bordered matrix: degenerate
_MAX_STEP = 0.2  # trust region, relative to each parameter's scale
_SECOND_ITERATIONS = 20  # a start by reflection that needs more is not near-affine
#: the view counts as near-affine (and the second minimum is searched) when the reflected
#: start reprojects within this RMS, in units of sigma: the perspective cue that tells the
#: two solutions apart is then weak
_NEAR_AFFINE_RMS = 25.0


@dataclass(frozen=True)
class RefinedSolution:
    """The statistically optimal pose and shape of a parallelogram, with covariances.

    Attributes
    ----------
    model_points : ndarray, shape (..., 4, 3)
        Corners in the photo camera frame (z < 0 in front), scaled so that ``|P1| = 1``.
    distances : ndarray, shape (..., 4)
        ``|P_j| / |P1|`` (eq. 4).
    width_height_ratio : ndarray, shape (...)
        ``|P1P2| / |P1P4|`` (eq. 17).
    angle_deg : ndarray, shape (...)
        Interior angle at P1 in degrees (eq. 18).
    focal_length : ndarray, shape (...)
        The focal length (adjusted when estimated, else the given one), photo units.
    rotation : ndarray, shape (..., 3, 3) or None
        R (photo frame to object frame); None without object coordinates.
    projection_centre : ndarray, shape (..., 3) or None
        X0 in object units; None without object coordinates.
    scale : ndarray, shape (...) or None
        lambda with ``X - X0 = scale * R @ model_point``: the object distance to P1.
    adjusted_image_points : ndarray, shape (..., 4, 2)
        The adjusted photo coordinates ``l + v``.
    residuals : ndarray, shape (..., 4, 2)
        ``v = adjusted - observed``, photo units.
    sigma0 : ndarray, shape (...)
        A-posteriori standard deviation of unit weight ``sqrt(v^T v / sigma^2 / r)``;
        NaN where the redundancy ``r`` is 0 (nothing to estimate it from).
    redundancy : int or ndarray of int, shape (...)
        Observations minus free parameters; an int when the same for every problem.
    covariance : dict of str to ndarray
        Covariances computed with the a-priori ``sigma`` (multiply by ``sigma0**2`` for the
        a-posteriori ones): ``"distances"`` (..., 4, 4), ``"width_height_ratio"`` (...),
        ``"angle_deg"`` (...) in deg², ``"model_points"`` (..., 12, 12) (P1 x, y, z, P2 ...),
        and where they apply ``"focal_length"`` (...), ``"projection_centre"``
        (..., 3, 3), ``"omega_phi_kappa_deg"`` (..., 3, 3) in deg².
    iterations : ndarray of int, shape (...)
        Gauss-Newton iterations used.
    converged : ndarray of bool, shape (...)
        False where the iteration did not converge or the normal equations were singular
        (only possible in a batch; a single problem raises instead).
    second_solution : dict or None
        The other local minimum of the two-fold planar ambiguity: ``"model_points"``
        (..., 4, 3), ``"rotation"`` (..., 3, 3) and ``"projection_centre"`` (..., 3) (None
        without object coordinates), ``"residual_rms"`` (...) in photo units and
        ``"found"`` (...) bool (entries where it is False are NaN). None when no problem
        has a distinct second minimum.
    """

    model_points: FloatArray
    distances: FloatArray
    width_height_ratio: FloatArray
    angle_deg: FloatArray
    focal_length: FloatArray
    rotation: FloatArray | None
    projection_centre: FloatArray | None
    scale: FloatArray | None
    adjusted_image_points: FloatArray
    residuals: FloatArray
    sigma0: FloatArray
    redundancy: int | NDArray[np.int64]
    covariance: dict[str, FloatArray]
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    second_solution: dict[str, Any] | None


# --------------------------------------------------------------------------------------
# Structure of one group of problems (same datum, same pattern of known coordinates)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Structure:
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


def _linear_structure(known: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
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
class _State:
    R: FloatArray  # (n, 3, 3)
    X0: FloatArray  # (n, 3)
    z: FloatArray  # (n, m)
    c: FloatArray  # (n,)


def _corners(st: _Structure, xk: FloatArray, s: _State) -> tuple[FloatArray, FloatArray]:
    """Corner coordinates X (n, 4, 3) in the datum frame and p (n, 4, 3) in the camera
    frame: ``p = R^T (X - X0)`` (the identity in the camera-frame datum)."""
    X = (xk @ st.base.T + s.z @ st.gen.T).reshape(-1, 4, 3)
    if not st.object_frame:
        return X, X
    return X, (X - s.X0[:, None, :]) @ s.R


def _project(p: FloatArray, c: FloatArray) -> FloatArray:
    """Collinearity: ``x = -c p_x / p_z``, ``y = -c p_y / p_z``; (n, 4, 3) -> (n, 4, 2)."""
    return -c[:, None, None] * p[..., :2] / p[..., 2:3]


def _jacobian(st: _Structure, s: _State, p: FloatArray, xy: FloatArray) -> FloatArray:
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


def _constraints(
    st: _Structure, X: FloatArray, active: FloatArray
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


def _constraint_hessians(st: _Structure) -> FloatArray:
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


def _equilibration(M: FloatArray, P: int) -> FloatArray:
    """Jacobi scaling S (n, P + K) of the bordered matrix: unit diagonal of the normal
    matrix and unit constraint gradients, so that its condition says something."""
    d = np.diagonal(M, axis1=-2, axis2=-1)[:, :P]
    sp = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    norms = np.sqrt(np.sum((M[:, :P, P:] * sp[:, :, None]) ** 2, axis=1))
    sk = 1.0 / np.where(norms > 0, norms, 1.0)
    return np.concatenate([sp, sk], axis=-1)


def _bordered(
    st: _Structure, J: FloatArray, C: FloatArray, active: FloatArray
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


def _retract(st: _Structure, s: _State, d: FloatArray) -> _State:
    """Apply a parameter step d (n, P): ``R exp([d_rot]x)``, ``X0 + d``, ``z + d``, ``c + d``."""
    o = 2 * st.n_rot
    R, X0 = s.R, s.X0
    if st.object_frame:
        R = R @ matrix_from_rotvec(d[:, :3])
        X0 = X0 + d[:, 3:6]
    z = s.z + d[:, o : o + st.m]
    c = s.c + d[:, -1] if st.estimate_focal else s.c
    return _State(R, X0, z, c)


def _output_covariances(
    st: _Structure, xk: FloatArray, s: _State, Q: FloatArray
) -> dict[str, FloatArray]:
    """Propagate the parameter covariance Q (n, P, P) to every output, ``Jo Q Jo^T``.

    The outputs' Jacobians are analytic in the corners: model points ``p / |p1|`` (eq. 5),
    distance ratios ``|p_j| / |p1|`` (eq. 4), ``|E1| / |E2|`` (eq. 17) and the angle
    between E1 and E2 (eq. 18), with ``E1 = P2 - P1``, ``E2 = P4 - P1``; the focal length
    and X0 are parameters; omega-phi-kappa by central differences in the rotation
    increment (step 1e-6 rad).
    """
    n, P = Q.shape[0], st.n_params
    X, p = _corners(st, xk, s)
    G = st.gen.reshape(4, 3, st.m)
    zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
    dX = np.zeros((n, 4, 3, P))
    dX[..., zs] = G
    if st.object_frame:
        Rt = np.swapaxes(s.R, -1, -2)
        dp = np.zeros((n, 4, 3, P))
        dp[..., 0:3] = skew(p)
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
        Rpm = s.R[None] @ matrix_from_rotvec(np.concatenate([eye, -eye]))[:, None]  # (6,n,3,3)
        opk = opk_from_matrix(Rpm.reshape(-1, 3, 3)).reshape(2, 3, n, 3)
        diff = (opk[0] - opk[1] + np.pi) % (2.0 * np.pi) - np.pi  # (3, n, 3)
        J["omega_phi_kappa_deg"] = np.zeros((n, 3, P))
        J["omega_phi_kappa_deg"][:, :, 0:3] = np.degrees(np.moveaxis(diff, 0, -1) / (2.0 * h))
    cov = {key: Jo @ Q @ np.swapaxes(Jo, -1, -2) for key, Jo in J.items()}
    for key in ("width_height_ratio", "angle_deg", "focal_length"):
        if key in cov:
            cov[key] = cov[key][:, 0, 0]
    return cov


# --------------------------------------------------------------------------------------
# Gauss-Newton on a group
# --------------------------------------------------------------------------------------
@dataclass
class _GroupResult:
    state: _State
    X: FloatArray
    p: FloatArray
    xy: FloatArray
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    Q: FloatArray
    redundancy: NDArray[np.int64]


def _shape_activity(st: _Structure, xk: FloatArray) -> FloatArray:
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


def _solve_group(
    st: _Structure,
    xk: FloatArray,
    obs: FloatArray,
    sigma: FloatArray,
    s: _State,
    length: FloatArray,
    max_iterations: int = _MAX_ITERATIONS,
    avoid_normal: FloatArray | None = None,
) -> _GroupResult:
    """Gauss-Newton (SQP) on the bordered normal equations; each iteration works on the
    problems that have not converged yet. With ``avoid_normal`` (n, 3), the search for a
    second minimum, a problem is given up as soon as its plane normal comes back within
    1e-4 rad of the first solution's or a corner goes behind the camera."""
    n = obs.shape[0]
    active = _shape_activity(st, xk)
    P = st.n_params
    iterations = np.zeros(n, dtype=np.int64)
    done = np.zeros(n, dtype=bool)
    scale = np.ones((n, P))
    scale[:, st.n_rot : 2 * st.n_rot + st.m] = length[:, None]
    if st.estimate_focal:
        scale[:, -1] = s.c
    w = 1.0 / sigma[:, None, None]
    hess = _constraint_hessians(st)
    zs = slice(2 * st.n_rot, 2 * st.n_rot + st.m)
    mu = np.zeros((n, st.n_slots))
    gave_up = np.zeros(n, dtype=bool)
    R, X0, z, c = s.R.copy(), s.X0.copy(), s.z.copy(), s.c.copy()
    for _ in range(max_iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        sa = _State(R[act], X0[act], z[act], c[act])
        wa, aa = w[act], active[act]
        X, p = _corners(st, xk[act], sa)
        xy = _project(p, sa.c)
        J = _jacobian(st, sa, p, xy) * wa
        r = ((obs[act] - xy) * wa).reshape(-1, 8, 1)
        h, C = _constraints(st, X, aa)
        M, _ = _bordered(st, J, C, aa)
        # SQP: the Hessian of the Lagrangian carries the constraints' curvature times the
        # multipliers of the last step (else the convergence is only linear with noise)
        if st.n_slots and st.m:
            M[:, zs, zs] += (mu[act] @ hess.reshape(st.n_slots, -1)).reshape(-1, st.m, st.m)
        rhs = np.concatenate([(np.swapaxes(J, -1, -2) @ r)[..., 0], -h], axis=-1)
        S = _equilibration(M, P)
        Ms = M * S[:, :, None] * S[:, None, :]
        try:
            sol = np.linalg.solve(Ms, (rhs * S)[..., None])[..., 0] * S
        except np.linalg.LinAlgError:
            sol = (np.linalg.pinv(Ms) @ (rhs * S)[..., None])[..., 0] * S
        mu[act] = np.where(np.isfinite(sol[:, P:]), sol[:, P:], 0.0)
        step = np.where(np.isfinite(sol[:, :P]), sol[:, :P], 0.0)
        # a trust region: no step larger than 0.2 of each parameter's scale (radians, the
        # object distance, the focal length), so a poor start cannot throw it far away
        rel = np.abs(step / scale[act]).max(axis=-1, initial=0.0)
        step *= np.minimum(1.0, _MAX_STEP / np.maximum(rel, 1e-300))[:, None]
        moved = _retract(st, sa, step)
        R[act], X0[act], z[act], c[act] = moved.R, moved.X0, moved.z, moved.c
        iterations[act] += 1
        done[act] = rel < _STEP_TOLERANCE
        if avoid_normal is not None:
            _, p_new = _corners(st, xk[act], moved)
            back = np.sum(_plane_normal(p_new) * avoid_normal[act], axis=-1) > np.cos(1e-4)
            lost = back | ~(p_new[..., 2] < 0).all(axis=-1)
            done[act] |= lost
            gave_up[act] |= lost
    s = _State(R, X0, z, c)
    X, p = _corners(st, xk, s)
    xy = _project(p, s.c)
    J = _jacobian(st, s, p, xy) * w
    h, C = _constraints(st, X, active)
    M, _ = _bordered(st, J, C, active)
    S = _equilibration(M, P)
    Ms = M * S[:, :, None] * S[:, None, :]
    try:
        inv_s = np.linalg.inv(Ms)
        # 1-norm condition number of the equilibrated matrix
        cond = np.abs(Ms).sum(axis=-2).max(axis=-1) * np.abs(inv_s).sum(axis=-2).max(axis=-1)
        regular = np.isfinite(cond) & (cond < 1.0 / _RCOND)
    except np.linalg.LinAlgError:  # an exactly singular matrix somewhere in the batch
        ev = np.abs(np.linalg.eigvalsh(Ms))
        regular = ev.min(axis=-1) > _RCOND * ev.max(axis=-1)
        inv_s = np.full_like(M, np.nan)
        if regular.any():
            inv_s[regular] = np.linalg.inv(Ms[regular])
    Minv = np.where(regular[:, None, None], inv_s * S[:, :, None] * S[:, None, :], np.nan)
    finite = np.isfinite(p).all(axis=(-2, -1)) & (p[..., 2] < 0).all(axis=-1)
    converged = done & ~gave_up & regular & finite
    redundancy = (8 - P + np.round(active).astype(np.int64) + int(not st.object_frame)).astype(
        np.int64
    )
    return _GroupResult(s, X, p, xy, iterations, converged, Minv[:, :P, :P], redundancy)


# --------------------------------------------------------------------------------------
# The public function
# --------------------------------------------------------------------------------------
def _parse_shape(shape: object) -> tuple[str, float]:
    if isinstance(shape, str):
        check_choice(shape, "shape", ["parallelogram", "rectangle", "('ratio', r)"])
        return shape, 0.0
    if (
        isinstance(shape, tuple | list)
        and len(shape) == 2
        and isinstance(shape[0], str)
        and shape[0] == "ratio"
    ):
        r = float(as_positive(shape[1], "shape ratio"))
        return "ratio", r
    raise InputError(
        f"shape: unknown value {shape!r}; valid choices are parallelogram, rectangle, ('ratio', r)"
    )


def _flip_state(st: _Structure, s: _State, p: FloatArray) -> _State:
    """Start for the second minimum: reflect the plane normal about the line of sight to
    the centroid (Collins & Bartoli 2014, the two-fold IPPE solution in the affine limit)
    and rotate the corners about the centroid accordingly."""
    centroid = p.mean(axis=1)
    v = centroid / np.linalg.norm(centroid, axis=-1, keepdims=True)
    n1 = np.cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    n1 /= np.linalg.norm(n1, axis=-1, keepdims=True)
    n2 = 2.0 * np.sum(n1 * v, axis=-1, keepdims=True) * v - n1
    axis = np.cross(n1, n2)
    sin_t = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(sin_t, np.sum(n1 * n2, axis=-1, keepdims=True))
    Rf = matrix_from_rotvec(axis / np.where(sin_t > 0, sin_t, 1.0) * angle)
    if st.object_frame:
        R2 = s.R @ np.swapaxes(Rf, -1, -2)
        shift = centroid - np.einsum("nji,nj->ni", Rf, centroid)
        X02 = s.X0 + np.einsum("nij,nj->ni", s.R, shift)
        return _State(R2, X02, s.z.copy(), s.c.copy())
    flipped = centroid[:, None] + np.einsum("nij,naj->nai", Rf, p - centroid[:, None])
    flipped /= np.linalg.norm(flipped[:, 0], axis=-1)[:, None, None]
    return _State(s.R, s.X0, flipped.reshape(-1, 12) @ st.gen, s.c.copy())


def _plane_normal(p: FloatArray) -> FloatArray:
    n = np.cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def refine_parallelogram(
    photo_points: ArrayLike,
    focal_length: ArrayLike,
    *,
    estimate_focal: bool,
    shape: object,
    initial_model_points: ArrayLike,
    object_points: ArrayLike | None = None,
    initial_rotation: ArrayLike | None = None,
    initial_centre: ArrayLike | None = None,
    initial_scale: ArrayLike | None = None,
    sigma: ArrayLike = 1.0,
) -> RefinedSolution:
    """Least-squares adjustment of the four image corners of a parallelogram.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
        Observed corners P1..P4 in cyclic order, photo frame (x right, y up, origin at the
        principal point), in the unit of ``focal_length``.
    focal_length : array-like, shape (...)
        The focal length; the initial value when ``estimate_focal``.
    estimate_focal : bool
        Treat the focal length as an unknown.
    shape : {"parallelogram", "rectangle"} or ("ratio", r)
        The shape condition in object space: none beyond parallelism, a right angle at P1
        (eq. 20), or a known width/height ratio ``|P1P2| / |P1P4| = r`` (eq. 17).
    initial_model_points : array-like, shape (..., 4, 3)
        Initial corners in the photo camera frame, ``|P1| = 1``, z < 0 (from eq. 5).
    object_points : array-like, shape (..., 4, 3), optional
        Object coordinates of the corners, NaN where unknown, at least 7 known. When given,
        the adjustment is a resection in the object frame; else the datum is the camera
        frame at the scale ``|P1| = 1``.
    initial_rotation : array-like, shape (..., 3, 3), optional
        Initial R (required with ``object_points``; eqs. 23-26).
    initial_centre : array-like, shape (..., 3), optional
        Initial X0 (required with ``object_points``).
    initial_scale : array-like, shape (...), optional
        Initial lambda of eq. (22) with ``X - X0 = lambda R P_model``; by default fitted to
        the known object coordinates.
    sigma : array-like, shape (...)
        A-priori standard deviation of each image coordinate, in photo units.

    Returns
    -------
    RefinedSolution
        Pose, shape, adjusted observations, covariances, sigma0, redundancy and the second
        solution of the planar ambiguity.

    Raises
    ------
    InputError
        Wrong shapes, NaN or inf, non-positive focal length or sigma, unknown shape, corners
        behind the camera, fewer than 7 known object coordinates, missing initial pose.
    DegenerateConfigurationError
        For a single problem: singular normal equations (the object coordinates do not fix
        the datum, or the focal length is not estimable because the optical axis is
        perpendicular to the plane) or no convergence.
    """
    xy = as_array(photo_points, "photo_points", (4, 2))
    c0 = as_positive(focal_length, "focal_length")
    sig = as_positive(sigma, "sigma")
    kind, ratio = _parse_shape(shape)
    model0 = as_array(initial_model_points, "initial_model_points", (4, 3))
    if np.any(model0[..., 2] >= 0):
        raise InputError(
            "initial_model_points: every corner must be in front of the camera (z < 0)"
        )
    estimate_focal = bool(estimate_focal)
    object_frame = object_points is not None
    if estimate_focal and not object_frame and kind == "parallelogram":
        raise InputError(
            "estimate_focal: the focal length of a parallelogram of unknown shape cannot be "
            "estimated; give shape 'rectangle' or ('ratio', r), or object_points"
        )
    shapes = [xy.shape[:-2], c0.shape, sig.shape, model0.shape[:-2]]
    if object_points is not None:
        obj = as_array(object_points, "object_points", (4, 3), finite=False)
        if np.any(np.isinf(obj)):
            raise InputError("object_points: contains inf (use NaN for an unknown coordinate)")
        n_known = np.isfinite(obj).sum(axis=(-2, -1))
        if np.any(n_known < 7):
            raise InputError(
                f"object_points: at least 7 known coordinates are needed to fix the datum, "
                f"got {int(n_known.min())}"
            )
        if initial_rotation is None or initial_centre is None:
            raise InputError(
                "initial_rotation and initial_centre: both are required with object_points"
            )
        R0 = check_rotation_matrix(initial_rotation, "initial_rotation")
        X00 = as_array(initial_centre, "initial_centre", (3,))
        shapes += [obj.shape[:-2], R0.shape[:-2], X00.shape[:-1]]
        lam0 = None if initial_scale is None else as_positive(initial_scale, "initial_scale")
        if lam0 is not None:
            shapes.append(lam0.shape)
    try:
        batch = np.broadcast_shapes(*shapes)
    except ValueError:
        raise InputError(
            "inputs: leading dimensions do not broadcast: " + ", ".join(str(s) for s in shapes)
        ) from None
    n = int(np.prod(batch, dtype=np.int64))

    def flat(a: FloatArray, trailing: tuple[int, ...]) -> FloatArray:
        return np.broadcast_to(a, (*batch, *trailing)).reshape(n, *trailing).copy()

    obs, c, sg, mp = flat(xy, (4, 2)), flat(c0, ()), flat(sig, ()), flat(model0, (4, 3))
    if object_frame:
        ob = flat(obj, (4, 3)).reshape(n, 12)
        known = np.isfinite(ob)
        R, X0 = flat(R0, (3, 3)), flat(X00, (3,))
        ray = np.einsum("nij,naj->nai", R, mp).reshape(n, 12)  # R P_model
        if lam0 is not None:
            lam = flat(lam0, ())
        else:  # least-squares scale on the known coordinates: X - X0 = lam R P
            dX = np.where(known, ob - np.tile(X0, 4), 0.0)
            a = np.where(known, ray, 0.0)
            lam = np.sum(a * dX, axis=-1) / np.maximum(np.sum(a * a, axis=-1), 1e-300)
            if np.any(lam <= 0):
                raise InputError(
                    "initial_rotation, initial_centre: the known object points are behind "
                    "the initial camera"
                )
        X_init = np.tile(X0, 4) + lam[:, None] * ray
        xk = np.where(known, ob, 0.0)
        if obj.ndim == 2:  # one pattern for the whole batch
            patterns, group_of = known[:1], np.zeros(n, dtype=np.int64)
        else:  # 12 bits per problem as one integer code
            codes = known @ (1 << np.arange(12))
            ucodes, group_of = np.unique(codes, return_inverse=True)
            patterns = ((ucodes[:, None] >> np.arange(12)) & 1).astype(bool)
    else:
        R, X0 = np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        X_init = mp.reshape(n, 12)
        xk = np.zeros((n, 12))
        patterns = np.zeros((1, 12), dtype=bool)
        group_of = np.zeros(n, dtype=np.int64)
        lam = np.ones(n)

    # output buffers
    res_model = np.full((n, 4, 3), np.nan)
    res_c = c.copy()
    res_R = np.full((n, 3, 3), np.nan)
    res_X0 = np.full((n, 3), np.nan)
    res_xy = np.full((n, 4, 2), np.nan)
    res_sigma0 = np.full(n, np.nan)
    res_scale = np.full(n, np.nan)
    res_red = np.zeros(n, dtype=np.int64)
    res_it = np.zeros(n, dtype=np.int64)
    res_conv = np.zeros(n, dtype=bool)
    cov: dict[str, FloatArray] = {}
    sec_model = np.full((n, 4, 3), np.nan)
    sec_R = np.full((n, 3, 3), np.nan)
    sec_X0 = np.full((n, 3), np.nan)
    sec_rms = np.full(n, np.nan)
    sec_found = np.zeros(n, dtype=bool)

    for g, pattern in enumerate(patterns):
        idx = np.flatnonzero(group_of == g)
        base, gen = (
            _linear_structure(pattern)
            if object_frame
            else _linear_structure(np.zeros(12, dtype=bool))
        )
        if not object_frame:
            base = np.zeros((12, 12))
        st = _Structure(object_frame, estimate_focal, kind, ratio, base, gen, 3 * object_frame)
        xkg = xk[idx]
        z0 = (X_init[idx] - xkg @ base.T) @ gen
        s0 = _State(R[idx].copy(), X0[idx].copy(), z0, c[idx].copy())
        length = lam[idx] * np.linalg.norm(mp[idx, 0], axis=-1) if object_frame else lam[idx]
        out = _solve_group(st, xkg, obs[idx], sg[idx], s0, length)
        d1 = np.linalg.norm(out.p[:, 0], axis=-1)
        res_model[idx] = out.p / d1[:, None, None]
        res_scale[idx] = d1
        res_c[idx] = out.state.c
        res_R[idx], res_X0[idx] = out.state.R, out.state.X0
        res_xy[idx] = out.xy
        v2 = np.sum(((out.xy - obs[idx]) / sg[idx, None, None]) ** 2, axis=(-2, -1))
        with np.errstate(divide="ignore", invalid="ignore"):
            res_sigma0[idx] = np.where(
                out.redundancy > 0, np.sqrt(v2 / np.maximum(out.redundancy, 1)), np.nan
            )
        res_red[idx], res_it[idx], res_conv[idx] = out.redundancy, out.iterations, out.converged
        gcov = _output_covariances(st, xkg, out.state, out.Q)
        for key, val in gcov.items():
            if key not in cov:
                cov[key] = np.full((n, *val.shape[1:]), np.nan)
            cov[key][idx] = val

        # the two-fold planar ambiguity
        s2 = _flip_state(st, out.state, out.p)
        _, p2 = _corners(st, xkg, s2)
        rms2 = np.sqrt(np.mean((_project(p2, s2.c) - obs[idx]) ** 2, axis=(-2, -1))) / sg[idx]
        near_affine = out.converged & (rms2 <= _NEAR_AFFINE_RMS)
        sub = np.flatnonzero(near_affine)
        if sub.size == 0:
            continue
        out2 = _solve_group(
            st,
            xkg[sub],
            obs[idx][sub],
            sg[idx][sub],
            _State(s2.R[sub], s2.X0[sub], s2.z[sub], s2.c[sub]),
            length[sub],
            _SECOND_ITERATIONS,
            _plane_normal(out.p[sub]),
        )
        cos_n = np.sum(_plane_normal(out.p[sub]) * _plane_normal(out2.p), axis=-1)
        found = out2.converged & (np.arccos(np.clip(cos_n, -1.0, 1.0)) > 1e-6)
        hit, fsub = idx[sub[found]], sub[found]
        sec_found[hit] = True
        p2f = out2.p[found]
        sec_model[hit] = p2f / np.linalg.norm(p2f[:, 0], axis=-1)[:, None, None]
        sec_R[hit] = out2.state.R[found]
        sec_X0[hit] = out2.state.X0[found]
        sec_rms[hit] = np.sqrt(np.mean((out2.xy[found] - obs[idx][fsub]) ** 2, axis=(-2, -1)))

    if batch == () and not res_conv[0]:
        if not np.isfinite(cov["distances"][0]).all():
            what = (
                "the object coordinates do not fix the datum"
                if object_frame and not estimate_focal
                else "the focal length is not estimable (optical axis perpendicular to the "
                "parallelogram) or the object coordinates do not fix the datum"
                if estimate_focal
                else "the corners do not determine the model"
            )
            raise DegenerateConfigurationError(
                f"refine_parallelogram: singular normal equations: {what}"
            )
        raise DegenerateConfigurationError(
            f"refine_parallelogram: the adjustment did not converge in {_MAX_ITERATIONS} "
            "iterations or put corners behind the camera"
        )

    def shaped(a: NDArray[Any], trailing: tuple[int, ...] = ()) -> NDArray[Any]:
        return a.reshape((*batch, *trailing))

    covariance = {k: shaped(v, v.shape[1:]) for k, v in cov.items()}
    redundancy: int | NDArray[np.int64] = (
        int(res_red[0]) if res_red.min() == res_red.max() else shaped(res_red)
    )
    second: dict[str, Any] | None = None
    if sec_found.any():
        second = {
            "model_points": shaped(sec_model, (4, 3)),
            "rotation": shaped(sec_R, (3, 3)) if object_frame else None,
            "projection_centre": shaped(sec_X0, (3,)) if object_frame else None,
            "residual_rms": shaped(sec_rms),
            "found": shaped(sec_found),
        }
    scale_out = shaped(res_scale) if object_frame else None
    E1 = res_model[:, 1] - res_model[:, 0]
    E2 = res_model[:, 3] - res_model[:, 0]
    n1, n2 = np.linalg.norm(E1, axis=-1), np.linalg.norm(E2, axis=-1)
    cos_a = np.clip(np.sum(E1 * E2, axis=-1) / (n1 * n2), -1.0, 1.0)
    return RefinedSolution(
        model_points=shaped(res_model, (4, 3)),
        distances=shaped(np.linalg.norm(res_model, axis=-1), (4,)),
        width_height_ratio=shaped(n1 / n2),
        angle_deg=shaped(np.degrees(np.arccos(cos_a))),
        focal_length=shaped(res_c),
        rotation=shaped(res_R, (3, 3)) if object_frame else None,
        projection_centre=shaped(res_X0, (3,)) if object_frame else None,
        scale=scale_out,
        adjusted_image_points=shaped(res_xy, (4, 2)),
        residuals=shaped(res_xy - obs, (4, 2)),
        sigma0=shaped(res_sigma0),
        redundancy=redundancy,
        covariance=covariance,
        iterations=shaped(res_it),
        converged=shaped(res_conv),
        second_solution=second,
    )
