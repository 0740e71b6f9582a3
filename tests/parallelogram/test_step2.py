"""Step 2 (exterior orientation, van den Heuvel 1997, section 6, eqs. 21-26)."""

import cv2
import numpy as np
import pytest
from scipy.optimize import brentq, least_squares

from pg_cases import parallelogram, random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera, exterior_from_opencv
from photogeom.core.rotation import matrix_from_opk, matrix_from_rotvec
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import (
    cayley_similarity,
    complete_parallelogram,
    distance_ratios_volumetric,
    exterior_orientation,
    image_vectors,
    model_points,
)

RTOL = 1e-9


def _model(xy, c):
    h = image_vectors(xy, c)
    return model_points(distance_ratios_volumetric(h), h)


def test_full_object_coordinates_exact():
    case = random_cases(np.random.default_rng(11), 300)
    m = _model(case.photo_points, case.focal_length)
    eo = exterior_orientation(m, case.object_points)
    np.testing.assert_allclose(eo.rotation_matrix, case.rotation_matrix, atol=RTOL)
    scale = np.linalg.norm(case.projection_centre, axis=-1)
    assert np.all(np.abs(eo.projection_centre - case.projection_centre) <= RTOL * scale[:, None])
    dist1 = np.linalg.norm(case.object_points[:, 0] - case.projection_centre, axis=-1)
    np.testing.assert_allclose(eo.scale, dist1, rtol=RTOL)
    assert eo.redundancy == 5
    assert np.nanmax(np.abs(eo.residuals)) < 1e-9


def test_cayley_singularity_180_degrees():
    # rotations by (nearly) 180 degrees about several axes: the pre-rotated model is used
    axes = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -2, 0.5]])
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R = matrix_from_rotvec(axes * np.pi)
    X = np.random.default_rng(12).normal(size=(5, 4, 3))
    Xm = np.einsum("nji,nkj->nki", R, X - [1.0, 2.0, 3.0]) / 2.5
    Rf, X0, lam = cayley_similarity(Xm, X)
    np.testing.assert_allclose(Rf, R, atol=1e-12)
    np.testing.assert_allclose(X0, np.broadcast_to([1.0, 2, 3], (5, 3)), atol=1e-12)
    np.testing.assert_allclose(lam, 2.5, rtol=1e-12)


def test_partial_object_coordinates():
    case = random_cases(np.random.default_rng(13), 60)
    m = _model(case.photo_points, case.focal_length)
    X = case.object_points.copy()
    X[:, 3] = np.nan  # P4 unknown: completed from the parallelogram
    X[:, 2, 0] = np.nan  # and X of P3: then X3 and X4 stay unknown
    eo = exterior_orientation(m, X)
    np.testing.assert_allclose(eo.rotation_matrix, case.rotation_matrix, atol=1e-8)
    np.testing.assert_allclose(eo.projection_centre, case.projection_centre, atol=1e-7)  # m
    assert eo.redundancy == 1
    filled = complete_parallelogram(case.object_points * np.where([[1], [1], [1], [np.nan]], 1, 1))
    np.testing.assert_allclose(filled, case.object_points)


def test_datum_not_fixed_is_refused_with_the_reason():
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    cam = FrameCamera(1000.0, [2.0, -8.0, 5.0], matrix_from_opk(np.radians([60.0, 5.0, 3.0])))
    m = _model(cam.project(obj), 1000.0)
    six = obj.copy()
    six[2:] = np.nan
    with pytest.raises(DegenerateConfigurationError, match="only 6 coordinates"):
        exterior_orientation(m, six)
    noz = obj.copy()
    noz[:, 2] = np.nan
    with pytest.raises(DegenerateConfigurationError, match="no Z coordinate"):
        exterior_orientation(m, noz)
    axis = obj.copy()
    axis[2:] = np.nan
    axis[3, 0] = 0.0  # X of P4 does not fix the rotation about the line P1P2 (the X axis)
    with pytest.raises(DegenerateConfigurationError, match="rotation about the X axis"):
        exterior_orientation(m, axis)
    with pytest.raises(InputError, match="inf"):
        exterior_orientation(m, np.full((4, 3), np.inf))
    line = np.outer([0.0, 1.0, 2.0, 1.0], [1.0, 2.0, 0.5])  # a "parallelogram" on one line
    with pytest.raises(DegenerateConfigurationError, match="datum: the corners lie on one line"):
        exterior_orientation(m, line)


def test_pose_equals_one_of_the_two_opencv_ippe_solutions():
    rng = np.random.default_rng(14)
    case = random_cases(rng, 40, c=1200.0)
    K = np.array([[1200.0, 0, 0], [0, 1200.0, 0], [0, 0, 1]])
    m = _model(case.photo_points, case.focal_length)
    eo = exterior_orientation(m, case.object_points)
    for n in range(40):
        # OpenCV pixel-like frame: u = x, v = -y (principal point at the origin, K above)
        uv = case.photo_points[n] * [1.0, -1.0]
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            case.object_points[n], uv, K, None, flags=cv2.SOLVEPNP_IPPE
        )
        poses = [
            exterior_from_opencv(r.ravel(), t.ravel()) for r, t in zip(rvecs, tvecs, strict=True)
        ]
        err = min(
            max(
                np.abs(R - eo.rotation_matrix[n]).max(),
                np.abs(X0 - eo.projection_centre[n]).max() / 30,
            )
            for R, X0 in poses
        )
        assert err < 1e-8  # rotation elements, and metres per 30 m of distance


def test_two_fold_ambiguity_is_reported_per_problem():
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    cam = FrameCamera(1000.0, [2.0, -8.0, 5.0], matrix_from_opk(np.radians([60.0, 5.0, 3.0])))
    m = _model(cam.project(obj), 1000.0)
    one = obj.copy()
    one[2:] = np.nan
    one[2, 2] = 0.0  # Z of P3 only: the plane may be tilted up or down about P1P2
    two = obj.copy()
    two[3] = np.nan
    two[2, 0] = np.nan  # Y and Z of P3: unique
    eo = exterior_orientation(np.stack([m, m]), np.stack([one, two]))
    assert list(eo.ambiguous) == [True, False]
    assert "more than one exterior orientation" in eo.warnings[0]
    np.testing.assert_allclose(eo.rotation_matrix[1], cam.rotation_matrix, atol=1e-9)


# --------------------------------------------------------------------------------------
# step 2 with redundancy through orient_parallelogram: the fixed point of the paper's
# "least squares with an iterated scale", recomputed here with scipy
# --------------------------------------------------------------------------------------
# The Cayley pre-rotations of step 2 (docs/parallelogram.md): identity, 180 deg about x, y, z.
PRE_ROTATIONS = np.array(
    [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
)
TIGHT = {"xtol": 1e-15, "ftol": 1e-15, "gtol": 1e-15}


def _skew(q):
    return np.array([[0.0, -q[2], q[1]], [q[2], 0.0, -q[0]], [-q[1], q[0], 0.0]])


def _rotvec_matrix(r):
    """Rodrigues' formula (independent of photogeom.core.rotation)."""
    t = np.linalg.norm(r)
    K = _skew(r / t) if t > 0 else np.zeros((3, 3))
    return np.eye(3) + np.sin(t) * K + (1.0 - np.cos(t)) * K @ K


def _rotvec(R):
    t = np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return axis / np.linalg.norm(axis) * t


def _geometric_similarity(Xm, X, start_R, start_X0, start_lam):
    """argmin over (R, X0, lambda) of sum |X - lambda R Xm - X0|^2 by scipy (rotation
    vector, X0, lambda)."""

    def res(p):
        return (X - p[3:6] - p[6] * Xm @ _rotvec_matrix(p[:3]).T).ravel()

    p0 = np.r_[_rotvec(start_R), start_X0, start_lam]
    p = least_squares(res, p0, method="lm", **TIGHT).x
    return _rotvec_matrix(p[:3]), p[3:6], p[6]


def _paper_fixed_point(Xm, X, R_near):
    """The solution of eqs. (22)-(26) with the scale iterated, recomputed with scipy.

    For a given lambda, R and X0 are the least-squares solution of eq. (25) with Y =
    lambda P Xm (P the pre-rotation, R = (I - S)^-1 (I + S) P, eq. 24), i.e. of the 12
    residuals ``(I - S) X - (I + S) Y - w`` in (q, w), X0 = (I - S)^-1 w (eq. 26). lambda
    is then the least-squares scale given R with X0 free (centred coordinates). The fixed
    point lambda* (where the re-estimated scale equals the one used) is found by Brent's
    method on lambda; each evaluation solves eq. (25) with scipy's Levenberg-Marquardt.
    """
    # the pre-rotation as docs/parallelogram.md defines it: the one that leaves R P farthest
    # from 180 degrees (judged here from R_near, the geometric optimum)
    P = PRE_ROTATIONS[np.argmax([np.trace(R_near @ Pk) for Pk in PRE_ROTATIONS])]
    a, b = Xm - Xm.mean(0), X - X.mean(0)
    Rc = R_near @ P
    S0 = (Rc - np.eye(3)) @ np.linalg.inv(Rc + np.eye(3))
    q0 = np.array([S0[2, 1], S0[0, 2], S0[1, 0]])
    I3 = np.eye(3)

    def solve(lam):
        Y = lam * Xm @ P
        jac = np.concatenate([np.concatenate([_skew(s), -I3], 1) for s in X + Y])

        def res(p):
            S = _skew(p[:3])
            return (X @ (I3 - S).T - Y @ (I3 + S).T - p[3:]).ravel()

        p = least_squares(res, np.r_[q0, np.zeros(3)], jac=lambda p: jac, method="lm", **TIGHT).x
        S = _skew(p[:3])
        R = np.linalg.solve(I3 - S, I3 + S) @ P
        return R, np.linalg.solve(I3 - S, p[3:])

    def excess(lam):
        R = solve(lam)[0]
        return np.sum(b * (a @ R.T)) / np.sum(a * a) - lam

    lam0 = np.sqrt(np.sum(b * b) / np.sum(a * a))  # eq. (22), only to bracket the root
    lam = brentq(excess, 0.9 * lam0, 1.1 * lam0, xtol=1e-14 * lam0, rtol=1e-15)
    R, X0 = solve(lam)
    return R, X0, lam


def test_step2_with_redundancy_is_the_iterated_scale_fixed_point():
    rng = np.random.default_rng(101)
    n = 24
    case = random_cases(rng, n)
    noisy = case.photo_points + rng.normal(0.0, 0.5, case.photo_points.shape)  # 0.5 px
    obj = case.object_points + rng.normal(0.0, 0.01, case.object_points.shape)  # 1 cm
    kwargs = {"frame": "photo", "shape": "parallelogram", "refine": False, "sigma": 0.5}
    res = orient_parallelogram(noisy, focal_length=case.focal_length, object_points=obj, **kwargs)
    assert np.all(res.status == "ok")
    eo = res.exterior_orientation
    moved = 0.0
    for i in range(n):
        Xm, X = res.model_points[i], obj[i]  # the model of step 1 (eq. 5), |P1| = 1
        R, X0, lam = eo["rotation_matrix"][i], eo["projection_centre"][i], eo["scale"][i]
        start = (case.rotation_matrix[i], case.projection_centre[i], eo["scale"][i] * 1.01)
        Rg, X0g, lamg = _geometric_similarity(Xm, X, *start)
        Rf, X0f, lamf = _paper_fixed_point(Xm, X, Rg)
        np.testing.assert_allclose(R, Rf, atol=1e-10)  # rotation elements
        np.testing.assert_allclose(X0, X0f, atol=1e-9)  # metres (at 8-30 m)
        assert lam == pytest.approx(lamf, rel=1e-10)  # metres per model unit
        # The objectives differ: eq. (25) is solved by least squares on its algebraic
        # residual (I - S) e, e = X - X0 - lambda R Xm the 3-D similarity residual, so that
        # |(I - S) e|^2 = e^T ((1 + |q|^2) I - q q^T) e weights e by the Cayley vector of
        # R P, not uniformly. What they share: given R, X0 and lambda are the least-squares
        # values of the similarity residuals (the scale update and eq. 26 via w).
        a, b = Xm - Xm.mean(0), X - X.mean(0)
        assert lam == pytest.approx(np.sum(b * (a @ R.T)) / np.sum(a * a), rel=1e-12)
        np.testing.assert_allclose(X0, X.mean(0) - lam * R @ Xm.mean(0), atol=1e-10)  # m

        def given_R(p, R=R, X=X, Xm=Xm):
            return (X - p[:3] - p[3] * Xm @ R.T).ravel()

        jac = np.concatenate([np.tile(-np.eye(3), (4, 1)), -(Xm @ R.T).reshape(12, 1)], 1)
        p = least_squares(given_R, np.r_[X0g, lamg], jac=lambda p, j=jac: j, method="lm", **TIGHT).x
        np.testing.assert_allclose(p[:3], X0, atol=1e-9)  # m
        assert p[3] == pytest.approx(lam, rel=1e-10)
        # and the rotation is close to, not equal to, the geometric optimum: the geometric
        # cost of the solver's pose is at least the optimum's
        cost = np.sum((X - X0 - lam * Xm @ R.T) ** 2)
        assert cost >= np.sum((X - X0g - lamg * Xm @ Rg.T) ** 2) * (1 - 1e-12)
        moved = max(moved, np.abs(R - Rg).max())
    assert moved > 1e-6  # the two objectives are indeed different (rotation elements)
    # the single-problem (scalar) path gives the same fixed point
    for i in (0, 7):
        one = orient_parallelogram(
            noisy[i], focal_length=case.focal_length[i], object_points=obj[i], **kwargs
        ).exterior_orientation
        np.testing.assert_allclose(one["rotation_matrix"], eo["rotation_matrix"][i], atol=1e-12)
        np.testing.assert_allclose(
            one["projection_centre"], eo["projection_centre"][i], atol=1e-10
        )  # m
