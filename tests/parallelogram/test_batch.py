"""More checks of ``photogeom.orient_parallelogram`` against independent computations.

1. Step 2 with redundancy (all 12 object coordinates): the fixed point of the paper's
   "least squares with an iterated scale", recomputed here with scipy.
2. The rectangularity condition imposed on the observations (eq. 20): the adjusted corners,
   recomputed here as the minimum-norm solution of the condition, feed step 1 and step 2.
3. The two-fold planar ambiguity through the JSON, against OpenCV's IPPE + LM.
4. Leading dimensions and per-row statuses of a batch.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.optimize import brentq, least_squares, root

from pg_cases import look_at, parallelogram, random_cases
from photogeom import DegenerateConfigurationError, orient_parallelogram
from photogeom.core.camera import FrameCamera, exterior_from_opencv, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk

PP = np.array([640.0, 480.0])  # principal point, pixels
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


# --------------------------------------------------------------------------------------
# 1. step 2 with redundancy: the fixed point of the iterated scale
# --------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------
# 2. the rectangularity condition imposed on the observations
# --------------------------------------------------------------------------------------
def _cos_angle(xy, c):
    """cos of the angle at P1 of the model, by the vanishing-point approach (eqs. 6-8),
    written out here independently of photogeom; complex-safe for the complex step."""
    h = np.concatenate([xy, np.full((4, 1), -c, dtype=xy.dtype)], axis=-1)
    r1 = np.cross(np.cross(h[0], h[1]), np.cross(h[3], h[2]))
    r2 = np.cross(np.cross(h[0], h[3]), np.cross(h[1], h[2]))
    n = np.cross(r1, r2)
    C = (h[0] @ n) / (h @ n)  # [x1, r1, r2] / [xi, r1, r2]
    m = C[:, None] * h
    u, v = m[1] - m[0], m[3] - m[0]
    return (u @ v) / np.sqrt((u @ u) * (v @ v))


def _adjusted_corners(xy, c):
    """The minimum-norm correction v of the 8 coordinates with cos(angle) = 0 at xy + v
    (equal weights): the KKT system v = mu grad w(xy + v), w(xy + v) = 0, solved by
    scipy's root with the gradient by the complex step."""

    def grad(p):
        g = np.empty(8)
        for k in range(8):
            z = p.astype(complex).ravel()
            z[k] += 1e-30j
            g[k] = _cos_angle(z.reshape(4, 2), c).imag / 1e-30
        return g

    def kkt(u):
        p = xy + u[:8].reshape(4, 2)
        return np.r_[u[:8] - u[8] * grad(p), _cos_angle(p, c)]

    sol = root(kkt, np.zeros(9), method="hybr", options={"xtol": 1e-14})
    # converged when the KKT equations hold (hybr may only complain that xtol is too small)
    assert np.abs(kkt(sol.x)).max() < 1e-12, sol.message  # px, and cos
    return xy + sol.x[:8].reshape(4, 2)


def test_accepted_rectangle_uses_the_adjusted_corners_and_rejected_is_not_imposed():
    rng = np.random.default_rng(102)
    n_rect, n_par = 16, 8
    rect = random_cases(rng, n_rect, rectangle=True)
    par = random_cases(rng, n_par, c=1500.0)  # angles 34-143 deg: most rejected at 0.05 px
    sigma = np.r_[np.full(n_rect, 0.5), np.full(n_par, 0.05)]  # px
    xy = np.concatenate([rect.photo_points, par.photo_points])
    xy = xy + rng.normal(0.0, 1.0, xy.shape) * sigma[:, None, None]
    c = np.r_[rect.focal_length, par.focal_length]
    obj = np.concatenate([rect.object_points, par.object_points])
    kw = {"frame": "photo", "focal_length": c, "object_points": obj, "refine": False}
    res = orient_parallelogram(xy, shape="rectangle", sigma=sigma, **kw)
    accepted = res.rectangularity["accepted"]
    assert accepted[:n_rect].sum() >= n_rect - 3 and (~accepted[n_rect:]).sum() >= n_par - 2
    np.testing.assert_allclose(res.angle_deg[accepted], 90.0, atol=1e-9)  # degrees
    assert all(w == () for w in res.warnings[accepted])
    assert all("right angle was not imposed" in w[0] for w in res.warnings[~accepted])
    # the same corners taken as a parallelogram: what step 1 and step 2 give without the
    # condition; with the adjusted corners they must give the rectangle's results
    plain = orient_parallelogram(xy, shape="parallelogram", sigma=sigma, **kw)
    adjusted = xy.copy()
    for i in np.flatnonzero(accepted):
        adjusted[i] = _adjusted_corners(xy[i], c[i])
        assert abs(_cos_angle(adjusted[i], c[i])) < 1e-14
    fed = orient_parallelogram(adjusted, shape="parallelogram", sigma=sigma, **kw)
    for name in ("distances", "model_points", "width_height_ratio"):
        np.testing.assert_allclose(
            getattr(res, name)[accepted], getattr(fed, name)[accepted], rtol=1e-10, atol=1e-12
        )
        # rejected: nothing imposed, exactly the parallelogram's numbers
        np.testing.assert_array_equal(
            getattr(res, name)[~accepted], getattr(plain, name)[~accepted]
        )
    np.testing.assert_array_equal(res.angle_deg[~accepted], plain.angle_deg[~accepted])
    assert np.all(np.abs(res.angle_deg[~accepted] - 90.0) > 1.0)
    eo, eo_fed, eo_plain = (r.exterior_orientation for r in (res, fed, plain))
    np.testing.assert_allclose(
        eo["rotation_matrix"][accepted], eo_fed["rotation_matrix"][accepted], atol=1e-10
    )  # rotation elements
    np.testing.assert_allclose(
        eo["projection_centre"][accepted], eo_fed["projection_centre"][accepted], atol=1e-8
    )  # metres at 8-30 m
    np.testing.assert_allclose(eo["scale"][accepted], eo_fed["scale"][accepted], rtol=1e-9)
    for key in ("rotation_matrix", "projection_centre", "scale"):
        np.testing.assert_array_equal(eo[key][~accepted], eo_plain[key][~accepted])
    # the adjustment did change the observations of the accepted ones (noise of 0.5 px)
    assert np.all(np.abs(plain.angle_deg[accepted] - 90.0) > 1e-6)
    # a single problem (the scalar path) imposes the same condition
    i = int(np.flatnonzero(accepted)[0])
    one = orient_parallelogram(
        xy[i],
        frame="photo",
        focal_length=c[i],
        object_points=obj[i],
        refine=False,
        shape="rectangle",
        sigma=float(sigma[i]),
    )
    np.testing.assert_allclose(one.model_points, fed.model_points[i], rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------------------
# 3. the two-fold planar ambiguity in the JSON, against OpenCV
# --------------------------------------------------------------------------------------
CV_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15)


def _opencv_both(obj, uv, K):
    """OpenCV's two IPPE solutions, each refined by LM (restarted: it stops early on the
    flat near-affine minima), as (R, X0, sum of squared residuals px^2), best first."""
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, uv, K, None, flags=cv2.SOLVEPNP_IPPE)
    out = []
    for rv, tv in zip(rvecs, tvecs, strict=True):
        rv, tv = rv.copy(), tv.copy()
        for _ in range(5):
            rv, tv = cv2.solvePnPRefineLM(obj, uv, K, None, rv, tv, criteria=CV_CRITERIA)
        proj, _ = cv2.projectPoints(obj, rv, tv, K, None)
        R, X0 = exterior_from_opencv(rv.ravel(), tv.ravel())
        out.append((R, X0, float(np.sum((proj.reshape(-1, 2) - uv) ** 2))))
    return sorted(out, key=lambda t: t[2])


def test_second_solution_in_the_json_matches_opencv_other_ippe_solution():
    rng = np.random.default_rng(103)
    n, f = 12, 2000.0  # px: a 4 m x 3 m rectangle from 60-90 m, field of view about 4 deg
    obj = parallelogram(4.0, 3.0, np.pi / 2)
    tilt = np.radians(rng.uniform(20.0, 50.0, n))
    azim = rng.uniform(-np.pi, np.pi, n)
    dist = rng.uniform(60.0, 90.0, n)
    centre = obj.mean(0)
    X0 = centre + dist[:, None] * np.stack(
        [np.sin(tilt) * np.cos(azim), np.sin(tilt) * np.sin(azim), np.cos(tilt)], -1
    )
    R = look_at(X0, np.broadcast_to(centre, (n, 3)).copy(), rng.uniform(-np.pi, np.pi, n))
    photo = FrameCamera(np.full(n, f), X0, R).project(obj)
    photo = photo + rng.normal(0.0, 0.3, photo.shape)  # 0.3 px
    uv = photo_to_pixel(photo, PP)
    res = orient_parallelogram(
        uv,
        principal_point=PP,
        focal_length=f,
        shape="parallelogram",
        object_points=obj,
        sigma=0.3,
    )
    assert np.all(res.status == "ok")
    K = np.array([[f, 0.0, PP[0]], [0.0, f, PP[1]], [0.0, 0.0, 1.0]])
    checked = 0
    for i in range(n):
        out = res.to_json(i)
        assert "second_solution" in out, f"problem {i}: no second solution in the JSON"
        second = out["second_solution"]
        # named as in exterior_orientation
        keys = {"rotation_matrix", "omega_phi_kappa_deg", "projection_centre", "residual_rms"}
        assert keys | {"model_points"} <= set(second)
        R2, X02 = np.array(second["rotation_matrix"]), np.array(second["projection_centre"])
        assert np.allclose(
            matrix_from_opk(np.radians(second["omega_phi_kappa_deg"])), R2, atol=1e-12
        )
        first = out["exterior_orientation"]
        R1, X01 = np.array(first["rotation_matrix"]), np.array(first["projection_centre"])
        angle = np.degrees(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1)))
        assert angle > 0.5  # a distinct pose, degrees
        sols = _opencv_both(obj, np.ascontiguousarray(uv[i]), K)
        if len(sols) < 2 or np.abs(sols[0][0] - sols[1][0]).max() < 1e-3:
            continue  # OpenCV's second solution fell into the first minimum
        best, other = sols
        np.testing.assert_allclose(R1, best[0], atol=1e-8)  # rotation elements (rad)
        np.testing.assert_allclose(X01, best[1], atol=1e-6)  # 1 µm at 60-90 m
        np.testing.assert_allclose(R2, other[0], atol=1e-8)  # rotation elements (rad)
        np.testing.assert_allclose(X02, other[1], atol=1e-6)  # 1 µm at 60-90 m
        # residual_rms in photo units (= px here), RMS over the 8 coordinates
        assert second["residual_rms"] == pytest.approx(np.sqrt(other[2] / 8), rel=1e-5)
        rms1 = np.sqrt(np.mean((FrameCamera(f, X01, R1).project(obj) - photo[i]) ** 2))
        assert rms1 == pytest.approx(np.sqrt(best[2] / 8), rel=1e-5)
        assert second["residual_rms"] >= rms1
        checked += 1
    assert checked >= 0.75 * n


# --------------------------------------------------------------------------------------
# 4. leading dimensions and statuses of a batch
# --------------------------------------------------------------------------------------
def _outputs(res):
    """Every numeric output of a result, by name."""
    out = {
        "distances": res.distances,
        "model_points": res.model_points,
        "width_height_ratio": res.width_height_ratio,
        "angle_deg": res.angle_deg,
        "focal_length": res.focal_length,
    }
    if res.rectangularity is not None:
        out |= {f"rect.{k}": v for k, v in res.rectangularity.items() if k != "alpha"}
    for part in ("exterior_orientation", "relative_orientation"):
        d = getattr(res, part)
        out |= {f"{part}.{k}": v for k, v in (d or {}).items()}
    out |= {f"covariance.{k}": v for k, v in res.covariance.items()}
    if res.second_solution is not None:
        out |= {f"second.{k}": v for k, v in res.second_solution.items() if v is not None}
    return out


TRAILING = {
    "distances": (4,),
    "model_points": (4, 3),
    "exterior_orientation.rotation_matrix": (3, 3),
    "exterior_orientation.projection_centre": (3,),
    "exterior_orientation.omega_phi_kappa_deg": (3,),
}


@pytest.mark.parametrize("refine", [False, True])
def test_leading_dimensions_of_a_3_5_batch(refine):
    rng = np.random.default_rng(104)
    case = random_cases(rng, 15, rectangle=True)
    xy = (case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)).reshape(3, 5, 4, 2)
    c = case.focal_length.reshape(3, 5)
    obj = case.object_points.reshape(3, 5, 4, 3)
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.3, "refine": refine}
    res = orient_parallelogram(xy, focal_length=c, object_points=obj, **kw)
    flat = orient_parallelogram(
        xy.reshape(15, 4, 2), focal_length=c.ravel(), object_points=obj.reshape(15, 4, 3), **kw
    )
    assert res.shape == (3, 5) and res.status.shape == (3, 5) and res.warnings.shape == (3, 5)
    assert np.all(res.status == "ok") and res.message.shape == (3, 5)
    outs, flats = _outputs(res), _outputs(flat)
    assert set(outs) == set(flats)
    if refine:
        assert {"covariance.angle_deg", "covariance.projection_centre"} <= set(outs)
    for name, a in outs.items():
        trailing = TRAILING.get(name, flats[name].shape[1:])
        assert a.shape == (3, 5, *trailing), name
        np.testing.assert_array_equal(a.reshape(flats[name].shape), flats[name], err_msg=name)
    for i, j in ((0, 0), (1, 3), (2, 4)):
        one = orient_parallelogram(xy[i, j], focal_length=c[i, j], object_points=obj[i, j], **kw)
        for name, a in _outputs(one).items():
            assert a.shape == outs[name].shape[2:], name
            np.testing.assert_allclose(a, outs[name][i, j], rtol=1e-12, atol=1e-12, err_msg=name)
        assert _same_json(res.to_json((i, j)), one.to_json())


def _same_json(a, b, tol=1e-12):
    """Equal JSON trees, numbers to ``tol`` (relative and absolute)."""
    if isinstance(a, dict):
        return set(a) == set(b) and all(_same_json(a[k], b[k], tol) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same_json(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= tol * max(1.0, abs(a), abs(b))
    return a == b


@pytest.mark.parametrize("refine", [False, True])
def test_batch_with_bad_rows_gives_statuses_and_good_rows_equal_single_results(refine):
    rng = np.random.default_rng(105)
    case = random_cases(rng, 15, rectangle=True)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    c = case.focal_length.copy()
    obj = case.object_points.copy()
    xy[2, 1, 0] = np.inf  # invalid input
    xy[6] = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]  # three corners on one line
    xy[9] = xy[9, [0, 2, 1, 3]]  # self-intersecting
    obj[12, 2:] = np.nan  # six object coordinates: the datum is not fixed
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.3, "refine": refine}
    res = orient_parallelogram(
        xy.reshape(3, 5, 4, 2),
        focal_length=c.reshape(3, 5),
        object_points=obj.reshape(3, 5, 4, 3),
        errors="status",
        **kw,
    )
    status = res.status.ravel()
    message = res.message.ravel()
    bad = {
        2: ("invalid_input", "NaN or inf"),
        6: ("degenerate", "one line"),
        9: ("degenerate", "self-intersecting"),
        12: ("degenerate", "only 6"),
    }
    for k, (st, text) in bad.items():
        assert status[k] == st, (k, status[k], message[k])
        assert text in message[k], (k, message[k])
    good = [k for k in range(15) if k not in bad]
    assert all(status[k] == "ok" and message[k] == "" for k in good)
    outs = {name: a.reshape(15, *a.shape[2:]) for name, a in _outputs(res).items()}
    for k in bad:
        assert np.isnan(outs["exterior_orientation.projection_centre"][k]).all()
        if k != 12:  # step 1 of row 12 is fine; only its step 2 failed
            assert np.isnan(res.focal_length.ravel()[k]) and np.isnan(outs["distances"][k]).all()
    for k in good:
        one = orient_parallelogram(xy[k], focal_length=c[k], object_points=obj[k], **kw)
        for name, a in _outputs(one).items():
            np.testing.assert_allclose(a, outs[name][k], rtol=1e-12, atol=1e-12, err_msg=name)


def test_absurd_coordinates_give_the_package_error_and_no_warning():
    # pytest turns warnings into errors: an overflow inside the check would fail this test
    with pytest.raises(DegenerateConfigurationError, match="one line"):
        orient_parallelogram(
            [[-1e300, -5.0], [1e300, -5.0], [10.0, 5.0], [-10.0, 5.0]],
            frame="photo",
            focal_length=1000.0,
        )
