"""photogeom.orient_parallelogram: the public API, batches and statuses (the JSON in and
out: test_json.py)."""

import numpy as np
import pytest
from scipy.optimize import root

import photogeom
from pg_cases import camera_frame, random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError

RTOL = 1e-9
PP = np.array([640.0, 480.0])
FACADE = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])  # 4 m x 3 m, Z = 0
CAM = FrameCamera(994.978, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
UV = photo_to_pixel(CAM.project(FACADE), PP)


def test_exported():
    assert photogeom.orient_parallelogram is orient_parallelogram


@pytest.mark.parametrize("refine", [False, True])
def test_batch_noise_free_outputs_are_exact(refine):
    case = random_cases(np.random.default_rng(21), 200, rectangle=True)
    uv = photo_to_pixel(case.photo_points, PP)
    res = orient_parallelogram(
        uv,
        principal_point=PP,
        focal_length=case.focal_length,
        shape="rectangle",
        object_points=case.object_points,
        refine=refine,
    )
    assert res.shape == (200,)
    assert np.all(res.status == "ok")
    true = np.linalg.norm(case.object_points - case.projection_centre[:, None], axis=-1)
    np.testing.assert_allclose(res.distances, true / true[:, :1], rtol=RTOL)
    np.testing.assert_allclose(res.model_points, camera_frame(case), atol=RTOL)
    np.testing.assert_allclose(res.width_height_ratio, case.width_height_ratio, rtol=RTOL)
    np.testing.assert_allclose(res.angle_deg, 90.0, rtol=RTOL)
    eo = res.exterior_orientation
    np.testing.assert_allclose(eo["rotation_matrix"], case.rotation_matrix, atol=RTOL)
    np.testing.assert_allclose(eo["projection_centre"], case.projection_centre, atol=1e-8)  # m
    np.testing.assert_allclose(eo["scale"], true[:, 0], rtol=RTOL)
    assert np.all(res.rectangularity["accepted"])
    assert bool(res.covariance) == refine


@pytest.mark.parametrize(("shape", "source"), [("rectangle", "rectangle"), (None, "ratio")])
def test_focal_length_estimated(shape, source):
    case = random_cases(np.random.default_rng(22), 100, rectangle=shape is not None)
    shp = shape or {"width_height_ratio": 1.0}
    if shape is None:  # one common ratio for the batch
        case = random_cases(np.random.default_rng(22), 100)
        from pg_cases import parallelogram

        obj = parallelogram(np.full(100, 3.0), np.full(100, 3.0), case.angle)
        cam = FrameCamera(case.focal_length, case.projection_centre, case.rotation_matrix)
        case.photo_points = cam.project(obj)
    res = orient_parallelogram(case.photo_points, frame="photo", shape=shp, refine=False)
    assert res.focal_length_source == source
    assert res.rectangularity is None
    np.testing.assert_allclose(res.focal_length, case.focal_length, rtol=RTOL)


def test_relative_orientation_through_the_api():
    cam2 = FrameCamera(1000.0, [-3.0, -9.0, 4.0], matrix_from_opk(np.radians([80.0, -15.0, -5.0])))
    uv2 = photo_to_pixel(cam2.project(FACADE), PP)
    res = orient_parallelogram(
        UV,
        principal_point=PP,
        focal_length=994.978,
        second_image={"image_points": uv2, "focal_length": 1000.0},
    )
    ro = res.to_json()["relative_orientation"]
    R_true = CAM.rotation_matrix.T @ cam2.rotation_matrix
    b = CAM.rotation_matrix.T @ (cam2.projection_centre - CAM.projection_centre)
    np.testing.assert_allclose(ro["rotation_matrix"], R_true, atol=1e-9)
    np.testing.assert_allclose(ro["base_direction"], b / np.linalg.norm(b), atol=1e-9)
    cov = res.covariance  # of the adjusted relative orientation, with refine=True
    for key in ("omega_phi_kappa_deg", "base", "base_direction"):
        c = cov[f"relative_{key}"]
        assert c.shape == (3, 3) and np.all(np.linalg.eigvalsh(c) >= -1e-12 * np.trace(c))
        assert np.trace(c) > 0
    assert cov["relative_scale_ratio"] > 0
    assert res.to_json()["covariance"]["relative_scale_ratio"] == float(cov["relative_scale_ratio"])


def test_status_mode_isolates_bad_rows():
    case = random_cases(np.random.default_rng(23), 6, rectangle=True)
    xy = case.photo_points.copy()
    xy[1, 2] = np.nan
    xy[3] = [[0, 0], [1, 0], [2, 0], [0, 1]]  # three corners on one line
    xy[4] = xy[4, [0, 2, 1, 3]]  # self-intersecting
    res = orient_parallelogram(xy, frame="photo", shape="rectangle", errors="status", refine=False)
    assert list(res.status) == ["ok", "invalid_input", "ok", "degenerate", "degenerate", "ok"]
    assert "NaN" in res.message[1] and "one line" in res.message[3]
    assert "self-intersecting" in res.message[4]
    assert np.all(np.isnan(res.focal_length[[1, 3, 4]]))
    np.testing.assert_allclose(res.focal_length[[0, 2, 5]], case.focal_length[[0, 2, 5]], rtol=RTOL)
    with pytest.raises(InputError, match=r"image_points: contains NaN or inf \(problem 1\)$"):
        orient_parallelogram(xy, frame="photo", shape="rectangle", refine=False)


def test_rejected_rectangle_is_not_imposed():
    from pg_cases import parallelogram

    obj = parallelogram(4.0, 3.0, np.radians(80.0))
    uv = photo_to_pixel(CAM.project(obj), PP)
    res = orient_parallelogram(
        uv, principal_point=PP, focal_length=994.978, shape="rectangle", sigma=0.1, refine=False
    )
    assert not res.rectangularity["accepted"]
    assert res.angle_deg == pytest.approx(80.0, rel=RTOL)
    assert "rectangularity rejected" in res.warnings[()][0]


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"principal_point": None}, InputError, "principal_point: required"),
        ({"frame": "film"}, InputError, "valid choices are pixel, photo"),
        ({"focal_length": None}, InputError, "focal_length: required unless"),
        ({"focal_length": -3.0}, InputError, "focal_length: must be positive"),
        ({"focal_length": 0.0}, InputError, "focal_length: must be positive"),
        ({"shape": "square"}, InputError, "shape: unknown value"),
        ({"shape": {"width_height_ratio": -1}}, InputError, "positive number"),
        ({"alpha": 2.0}, InputError, "alpha"),
        ({"sigma": 0.0}, InputError, "sigma"),
        ({"errors": "ignore"}, InputError, "errors: unknown value"),
        ({"object_points": np.full((4, 3), np.nan)}, DegenerateConfigurationError, "only 0"),
        ({"image_points": UV[:3]}, InputError, r"shape \(\.\.\., 4, 2\)"),
        ({"image_points": UV[[0, 2, 1, 3]]}, DegenerateConfigurationError, "self-intersecting"),
    ],
)
def test_bad_arguments(kwargs, error, message):
    args = {"principal_point": PP, "focal_length": 994.978, "image_points": UV} | kwargs
    with pytest.raises(error, match=message):
        orient_parallelogram(args.pop("image_points"), **args)


def test_frontal_rectangle_focal_length_not_estimable():
    cam = FrameCamera(1000.0, [2.0, 1.5, 10.0], np.eye(3))
    with pytest.raises(DegenerateConfigurationError, match="perpendicular"):
        orient_parallelogram(cam.project(FACADE), frame="photo", shape="rectangle")


def test_noisy_batch_solves_every_problem_and_bisects_to_bad_rows():
    rng = np.random.default_rng(24)
    case = random_cases(rng, 3000, rectangle=True)
    noisy = case.photo_points + rng.normal(0, 0.5, case.photo_points.shape)
    frontal = FrameCamera(1000.0, [2.0, 1.5, 10.0], np.eye(3)).project(FACADE)
    noisy[1234] = frontal  # the focal length of this one cannot be estimated
    res = orient_parallelogram(
        noisy, frame="photo", shape="rectangle", errors="status", refine=False, sigma=0.5
    )
    assert res.status[1234] == "degenerate" and "perpendicular" in res.message[1234]
    ok = np.delete(np.arange(3000), 1234)
    # with noise, a weakly tilted view can give c^2 <= 0: only such rows may fail
    failed = ok[res.status[ok] != "ok"]
    assert failed.size < 0.1 * ok.size
    assert all("focal_length cannot be estimated" in m for m in res.message[failed])
    assert np.all(np.isfinite(res.focal_length[res.status == "ok"]))
    # with the focal length known, the rectangle test, adjustment and step 2 run on all
    res = orient_parallelogram(
        noisy[ok],
        frame="photo",
        focal_length=case.focal_length[ok],
        shape="rectangle",
        object_points=case.object_points[ok],
        errors="status",
        refine=False,
        sigma=0.5,
    )
    assert np.all(res.status == "ok"), res.message[res.status != "ok"]
    rejected = 1 - res.rectangularity["accepted"].mean()
    assert rejected < 0.05 + 4 * np.sqrt(0.05 * 0.95 / ok.size)  # at most alpha, binomial
    np.testing.assert_allclose(res.angle_deg[res.rectangularity["accepted"]], 90.0, atol=1e-9)


# --------------------------------------------------------------------------------------
# the rectangularity condition imposed on the observations (eq. 20): the adjusted corners,
# recomputed here as the minimum-norm solution of the condition, feed step 1 and step 2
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
