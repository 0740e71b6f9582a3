"""The least-squares refinement of the parallelogram orientation (core/refinement.py).

Initial values come from the truth plus perturbations, so these tests do not depend on the
direct solution. References: OpenCV's solvePnPGeneric(SOLVEPNP_IPPE) and solvePnPRefineLM
run in the test; Monte Carlo with noise from fixed generators for the covariances.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pg_cases import random_cases
from photogeom.core import FrameCamera
from photogeom.core.camera import exterior_from_opencv
from photogeom.core.rotation import matrix_from_opk, opk_from_matrix
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import (
    distance_ratios_volumetric,
    image_vectors,
    model_points,
    orient_parallelogram,
    refine_parallelogram,
    width_height_ratio,
)

FOCAL = 1000.0  # pixels
RECT = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]])  # m
K_CV = np.diag([FOCAL, FOCAL, 1.0])
STRICT = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15)


def _parallelogram(angle_deg: float = 90.0) -> np.ndarray:
    a = np.radians(angle_deg)
    e2 = 3.0 * np.array([np.cos(a), np.sin(a), 0.0])
    return np.array([[0.0, 0, 0], [4.0, 0, 0], [4.0 + e2[0], e2[1], 0], [e2[0], e2[1], 0]])


def scene(rng, n, obj=RECT, distance=10.0, tilt=0.45):
    """n cameras looking down at the object from about ``distance`` metres."""
    # omega and phi at least 0.15 rad (8.6 degrees) away from a face-on view
    opk = rng.uniform(0.15, tilt, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3))
    opk[:, 2] = rng.uniform(-np.pi, np.pi, n)
    R = matrix_from_opk(opk)
    centre = obj.mean(axis=0)
    # put X0 on the optical axis at the given distance above the object's centre
    X0 = centre + distance * R[..., :, 2] + rng.uniform(-0.5, 0.5, (n, 3))
    cam = FrameCamera(FOCAL, X0, R)
    xy = cam.project(obj)
    p = cam.to_camera_frame(obj)
    model = p / np.linalg.norm(p[:, :1], axis=-1, keepdims=True)
    return R, X0, xy, model


def perturbed(rng, model, R, X0):
    m0 = model + rng.normal(0.0, 0.01, model.shape)
    m0[..., 2] = np.minimum(m0[..., 2], -0.1)
    R0 = R @ matrix_from_opk(rng.normal(0.0, 0.02, (len(R), 3)))
    return m0, R0, X0 + rng.normal(0.0, 0.05, X0.shape)


# ---------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize(
    ("shape", "estimate_focal", "redundancy"),
    [
        ("parallelogram", False, 0),
        ("rectangle", False, 1),
        ("rectangle", True, 0),
        ({"width_height_ratio": 4.0 / 3.0}, False, 1),
        ({"width_height_ratio": 4.0 / 3.0}, True, 0),
    ],
)
def test_noise_free_camera_frame_converges_to_truth(shape, estimate_focal, redundancy):
    rng = np.random.default_rng(1)
    R, X0, xy, model = scene(rng, 50)
    m0, _, _ = perturbed(rng, model, R, X0)
    c0 = FOCAL * (1.03 if estimate_focal else 1.0)
    sol = refine_parallelogram(
        xy, c0, estimate_focal=estimate_focal, shape=shape, initial_model_points=m0, sigma=0.5
    )
    assert sol.converged.all()
    assert sol.redundancy == redundancy
    assert np.allclose(sol.model_points, model, rtol=0, atol=1e-9)  # 1e-9 of |P1|
    assert np.allclose(sol.focal_length, FOCAL, rtol=1e-9, atol=0)
    assert np.abs(sol.residuals).max() < 1e-9  # pixels
    assert sol.rotation_matrix is None
    assert sol.projection_centre is None
    d = np.linalg.norm(model, axis=-1)
    assert np.allclose(
        sol.covariance["distances"].diagonal(axis1=-2, axis2=-1)[:, 0], 0, atol=1e-18
    )
    assert sol.covariance["model_points"].shape == (50, 12, 12)
    assert np.allclose(d, np.linalg.norm(sol.model_points, axis=-1), rtol=1e-9)
    if redundancy == 0:
        assert np.isnan(sol.sigma0).all()
    else:
        assert (sol.sigma0 < 1e-8).all()


@pytest.mark.parametrize(
    "known",
    [
        "all",
        "design",  # the docs' example: P4 = (0, null, null)
        "seven",  # P1, P2 and P4's Z: the rectangle condition fixes P4's X
    ],
)
def test_noise_free_object_frame_converges_to_truth(known):
    rng = np.random.default_rng(2)
    R, X0, xy, model = scene(rng, 40)
    m0, R0, X00 = perturbed(rng, model, R, X0)
    obj = RECT.copy()
    if known == "design":
        obj[3, 1:] = np.nan
    elif known == "seven":
        obj[2] = np.nan
        obj[3, :2] = np.nan
    sol = refine_parallelogram(
        xy,
        FOCAL,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=m0,
        object_points=obj,
        initial_rotation=R0,
        initial_centre=X00,
    )
    assert sol.converged.all()
    assert sol.redundancy == {"all": 2, "design": 2, "seven": 1}[known]
    assert np.allclose(sol.rotation_matrix, R, rtol=0, atol=1e-9)
    assert np.allclose(sol.projection_centre, X0, rtol=0, atol=1e-8)  # 10 nm at 10 m
    assert np.allclose(sol.model_points, model, rtol=0, atol=1e-9)
    assert np.allclose(sol.scale, np.linalg.norm(RECT[0] - X0, axis=-1), rtol=1e-9)
    assert sol.covariance["projection_centre"].shape == (40, 3, 3)
    assert sol.covariance["omega_phi_kappa_deg"].shape == (40, 3, 3)


def test_unknown_focal_with_object_points():
    rng = np.random.default_rng(3)
    R, X0, xy, model = scene(rng, 20, tilt=0.6)
    m0, R0, X00 = perturbed(rng, model, R, X0)
    sol = refine_parallelogram(
        xy,
        FOCAL * 0.97,
        estimate_focal=True,
        shape="rectangle",
        initial_model_points=m0,
        object_points=RECT,
        initial_rotation=R0,
        initial_centre=X00,
    )
    assert sol.redundancy == 1
    assert np.allclose(sol.focal_length, FOCAL, rtol=1e-9)
    assert np.allclose(sol.projection_centre, X0, atol=1e-8)


def _focal_sensitivity(xy: np.ndarray, c: float) -> float:
    """|d ln(width/height) / d ln c|: how strongly a known ratio fixes the focal length."""

    def ratio(f: float) -> float:
        h = image_vectors(xy, f)
        return float(width_height_ratio(model_points(distance_ratios_volumetric(h), h)))

    return abs(ratio(c * 1.001) - ratio(c * 0.999)) / 0.002 / ratio(c)


@settings(max_examples=40, deadline=None)
@given(
    omega=st.floats(0.15, 0.7),
    phi=st.floats(-0.7, -0.15),
    kappa=st.floats(-np.pi, np.pi),
    distance=st.floats(4.0, 30.0),
    angle=st.floats(60.0, 120.0),
    kind=st.sampled_from(["parallelogram", "ratio", "ratio-focal", "object"]),
    state=st.integers(0, 2**16),
)
def test_property_noise_free_recovery(omega, phi, kappa, distance, angle, kind, state):
    """Any view of any parallelogram: the adjustment recovers the truth from a start 1 %
    (model) / 0.02 rad (rotation) / 2 % (focal length) away.

    With the focal length estimated from a known ratio, only views in which the ratio fixes c
    (a 1 % change of c changes the ratio by at least 0.2 %): where it barely does, c is
    weakly determined and Gauss-Newton from a start off in both the model and c may stop
    elsewhere (15 of 4,000 random draws of this generator; none of 1,151 above the bound).
    """
    rng = np.random.default_rng(state)
    obj = _parallelogram(angle)
    R = matrix_from_opk([omega, phi, kappa])
    X0 = obj.mean(axis=0) + distance * R[:, 2]
    cam = FrameCamera(FOCAL, X0, R)
    xy = cam.project(obj)
    p = cam.to_camera_frame(obj)
    model = p / np.linalg.norm(p[0])
    m0 = model + rng.normal(0.0, 0.01, model.shape)
    kwargs = {}
    estimate = kind == "ratio-focal"
    if estimate:
        assume(_focal_sensitivity(xy, FOCAL) >= 0.2)
    shape = {"width_height_ratio": 4.0 / 3.0} if kind.startswith("ratio") else "parallelogram"
    if kind == "object":
        kwargs = {
            "object_points": obj,
            "initial_rotation": R @ matrix_from_opk(rng.normal(0.0, 0.02, 3)),
            "initial_centre": X0 + rng.normal(0.0, 0.02 * distance, 3),
        }
    sol = refine_parallelogram(
        xy,
        FOCAL * (1.02 if estimate else 1.0),
        estimate_focal=estimate,
        shape=shape,
        initial_model_points=m0,
        **kwargs,
    )
    assert bool(sol.converged)
    assert np.allclose(sol.model_points, model, rtol=0, atol=1e-9)
    assert sol.focal_length == pytest.approx(FOCAL, rel=1e-9)
    assert sol.angle_deg == pytest.approx(angle, abs=1e-7)  # degrees
    if kind == "object":
        assert np.allclose(sol.rotation_matrix, R, atol=1e-9)


def _opencv_refined(img, obj):
    """Both IPPE solutions, each refined by LM, as (R, X0, cost) in our convention."""
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K_CV, None, flags=cv2.SOLVEPNP_IPPE)
    out = []
    for j in range(n):
        rv, tv = rvecs[j].copy(), tvecs[j].copy()
        for _ in range(5):  # LM stops early on flat near-affine minima; restart it
            rv, tv = cv2.solvePnPRefineLM(obj, img, K_CV, None, rv, tv, criteria=STRICT)
        proj, _ = cv2.projectPoints(obj, rv, tv, K_CV, None)
        cost = float(np.sum((proj.reshape(-1, 2) - img) ** 2))
        R, X0 = exterior_from_opencv(rv.ravel(), tv.ravel())
        out.append((R, X0, cost))
    return out


def test_noise_free_pose_is_an_ippe_solution():
    rng = np.random.default_rng(4)
    R, X0, xy, model = scene(rng, 10)
    m0, R0, X00 = perturbed(rng, model, R, X0)
    sol = refine_parallelogram(
        xy,
        FOCAL,
        estimate_focal=False,
        shape="parallelogram",
        initial_model_points=m0,
        object_points=RECT,
        initial_rotation=R0,
        initial_centre=X00,
    )
    for i in range(10):
        img = np.ascontiguousarray(xy[i] * [1.0, -1.0])  # photo (y up) -> OpenCV (v down)
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(RECT, img, K_CV, None, flags=cv2.SOLVEPNP_IPPE)
        errs = []
        for j in range(n):
            Rj, X0j = exterior_from_opencv(rvecs[j].ravel(), tvecs[j].ravel())
            errs.append(
                max(
                    np.abs(Rj - sol.rotation_matrix[i]).max(),
                    np.abs(X0j - sol.projection_centre[i]).max(),
                )
            )
        assert min(errs) < 1e-8  # rad and metres (10 nm at 10 m)


def test_noisy_pose_equals_opencv_refined_ippe():
    rng = np.random.default_rng(5)
    R, X0, xy, model = scene(rng, 30, distance=8.0)
    xy = xy + rng.normal(0.0, 0.5, xy.shape)  # 0.5 px
    m0, R0, X00 = perturbed(rng, model, R, X0)
    sol = refine_parallelogram(
        xy,
        FOCAL,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=m0,
        object_points=RECT,
        initial_rotation=R0,
        initial_centre=X00,
        sigma=0.5,
    )
    assert sol.converged.all()
    for i in range(30):
        img = np.ascontiguousarray(xy[i] * [1.0, -1.0])
        best = min(_opencv_refined(img, RECT), key=lambda t: t[2])
        assert np.abs(best[0] - sol.rotation_matrix[i]).max() < 1e-6  # rad
        assert np.abs(best[1] - sol.projection_centre[i]).max() < 1e-5  # 10 µm at 8 m
        assert np.sum(sol.residuals[i] ** 2) == pytest.approx(best[2], rel=1e-6)


def test_second_solution_matches_opencv_other_ippe_solution():
    rng = np.random.default_rng(6)
    R, X0, xy, model = scene(rng, 30, distance=40.0, tilt=0.5)  # near-affine: 4 m at 40 m
    xy = xy + rng.normal(0.0, 0.3, xy.shape)
    m0, R0, X00 = perturbed(rng, model, R, X0)
    sol = refine_parallelogram(
        xy,
        FOCAL,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=m0,
        object_points=RECT,
        initial_rotation=R0,
        initial_centre=X00,
        sigma=0.3,
    )
    second = sol.second_solution
    assert second is not None
    found = second["found"]
    assert found.mean() > 0.8
    checked = 0
    for i in np.flatnonzero(found):
        img = np.ascontiguousarray(xy[i] * [1.0, -1.0])
        sols = sorted(_opencv_refined(img, RECT), key=lambda t: t[2])
        if len(sols) < 2 or np.abs(sols[0][0] - sols[1][0]).max() < 1e-3:
            continue  # OpenCV's second solution fell into the first minimum
        other = sols[1]
        assert np.abs(other[0] - second["rotation_matrix"][i]).max() < 1e-5  # rad
        assert np.abs(other[1] - second["projection_centre"][i]).max() < 1e-4  # 0.1 mm at 40 m
        assert second["residual_rms"][i] == pytest.approx(np.sqrt(other[2] / 8), rel=1e-5)
        # the first solution is the better one
        assert np.sqrt(np.mean(sol.residuals[i] ** 2)) <= second["residual_rms"][i]
        checked += 1
    assert checked > 0.7 * found.size


# ----------------------------------------------------------------------- Monte Carlo
def _variance_check(samples, stated, name):
    """Observed variance against the stated one. With N = 4000 replicas the sample
    variance of a normal variable has a relative standard error sqrt(2 / N) = 2.2 %, so
    10 % is 4.5 standard errors (the nonlinearity at 0.5 px adds well under 1 %)."""
    observed = np.var(samples, axis=0, ddof=1)
    ratio = observed / stated
    assert np.all(np.abs(ratio - 1.0) < 0.10), f"{name}: observed/stated variance {ratio}"


def test_monte_carlo_covariance_rectangle_unknown_focal():
    rng = np.random.default_rng(7)
    _, _, xy, model = scene(rng, 1, tilt=0.5)
    N, sigma = 4000, 0.5
    noisy = xy + rng.normal(0.0, sigma, (N, 4, 2))
    sol = refine_parallelogram(
        noisy,
        FOCAL,
        estimate_focal=True,
        shape="rectangle",
        initial_model_points=model,
        sigma=sigma,
    )
    assert sol.converged.all()
    cov = sol.covariance
    _variance_check(sol.focal_length, cov["focal_length"].mean(), "focal_length")
    _variance_check(sol.width_height_ratio, cov["width_height_ratio"].mean(), "ratio")
    assert np.allclose(sol.width_height_ratio, _ratio(sol), rtol=1e-12)
    _variance_check(
        sol.model_points[:, 1:].reshape(N, 9),
        cov["model_points"].mean(axis=0).diagonal()[3:],
        "model_points",
    )
    d = np.linalg.norm(sol.model_points, axis=-1)
    assert np.allclose(d, sol.distances, rtol=1e-12)
    _variance_check(d[:, 1:], cov["distances"].mean(axis=0).diagonal()[1:], "distances")
    assert np.allclose(cov["angle_deg"], 0.0, atol=1e-10)  # the angle is fixed at 90 degrees


def test_monte_carlo_covariance_parallelogram_shape():
    rng = np.random.default_rng(11)
    _, _, xy, model = scene(rng, 1, obj=_parallelogram(75.0), tilt=0.5)
    N, sigma = 4000, 0.5
    noisy = xy + rng.normal(0.0, sigma, (N, 4, 2))
    sol = refine_parallelogram(
        noisy,
        FOCAL,
        estimate_focal=False,
        shape="parallelogram",
        initial_model_points=model,
        sigma=sigma,
    )
    assert sol.converged.all()
    assert sol.redundancy == 0
    cov = sol.covariance
    assert np.mean(sol.angle_deg) == pytest.approx(75.0, abs=0.1)
    _variance_check(sol.angle_deg, cov["angle_deg"].mean(), "angle_deg")
    _variance_check(sol.width_height_ratio, cov["width_height_ratio"].mean(), "ratio")
    _variance_check(sol.distances[:, 1:], cov["distances"].mean(axis=0).diagonal()[1:], "d")


def test_single_problem_near_affine_reports_the_second_solution():
    rng = np.random.default_rng(12)
    R, X0, xy, model = scene(rng, 1, distance=40.0)
    xy = xy + rng.normal(0.0, 0.3, xy.shape)
    sol = refine_parallelogram(
        xy[0],
        FOCAL,
        estimate_focal=False,
        shape="parallelogram",
        initial_model_points=model[0],
        object_points=RECT,
        initial_rotation=R[0],
        initial_centre=X0[0],
        sigma=0.3,
    )
    assert sol.model_points.shape == (4, 3)
    assert sol.rotation_matrix.shape == (3, 3)
    assert sol.focal_length.shape == ()
    assert sol.covariance["omega_phi_kappa_deg"].shape == (3, 3)
    assert isinstance(sol.redundancy, int)
    second = sol.second_solution
    assert second is not None and bool(second["found"])
    assert second["rotation_matrix"].shape == (3, 3)
    angle = np.degrees(
        np.arccos((np.trace(second["rotation_matrix"].T @ sol.rotation_matrix) - 1) / 2)
    )
    assert angle > 1.0  # a distinct pose, degrees
    assert float(second["residual_rms"]) >= np.sqrt(np.mean(sol.residuals**2))


def _ratio(sol):
    m = sol.model_points
    return np.linalg.norm(m[:, 1] - m[:, 0], axis=-1) / np.linalg.norm(m[:, 3] - m[:, 0], axis=-1)


def test_monte_carlo_covariance_resection_and_sigma0():
    rng = np.random.default_rng(8)
    N, sigma = 4000, 0.5
    obj = _parallelogram(80.0)
    R, X0, xy, model = scene(rng, 1, obj=obj, tilt=0.5)
    noisy = xy + rng.normal(0.0, sigma, (N, 4, 2))
    known = obj.copy()
    known[2] = np.nan  # 9 known: P3 from the parallelogram condition, redundancy 2
    sol = refine_parallelogram(
        noisy,
        FOCAL,
        estimate_focal=False,
        shape="parallelogram",
        initial_model_points=model,
        object_points=known,
        initial_rotation=R,
        initial_centre=X0,
        sigma=sigma,
    )
    assert sol.converged.all()
    assert sol.redundancy == 2
    cov = sol.covariance
    _variance_check(sol.projection_centre, cov["projection_centre"].mean(axis=0).diagonal(), "X0")
    opk = np.degrees(opk_from_matrix(sol.rotation_matrix))
    _variance_check(opk, cov["omega_phi_kappa_deg"].mean(axis=0).diagonal(), "opk")
    # a-posteriori variance factor: v^T P v / sigma^2 is chi-square with 2 degrees of
    # freedom, so mean(sigma0^2) = 1 with a standard error of 1 / sqrt(N) = 1.6 %
    assert np.mean(sol.sigma0**2) == pytest.approx(1.0, abs=0.06)


# ------------------------------------------------------------------ shapes and batches
def test_batch_shapes_and_mixed_object_patterns():
    rng = np.random.default_rng(9)
    R, X0, xy, model = scene(rng, 6)
    m0, R0, X00 = perturbed(rng, model, R, X0)
    obj = np.broadcast_to(RECT, (6, 4, 3)).copy()
    obj[::2, 3, 1:] = np.nan  # two patterns of known coordinates in one batch
    sol = refine_parallelogram(
        xy.reshape(2, 3, 4, 2),
        FOCAL,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=m0.reshape(2, 3, 4, 3),
        object_points=obj.reshape(2, 3, 4, 3),
        initial_rotation=R0.reshape(2, 3, 3, 3),
        initial_centre=X00.reshape(2, 3, 3),
    )
    assert sol.rotation_matrix.shape == (2, 3, 3, 3)
    assert sol.covariance["distances"].shape == (2, 3, 4, 4)
    assert sol.iterations.shape == (2, 3)
    assert np.allclose(sol.rotation_matrix.reshape(6, 3, 3), R, atol=1e-9)


# --------------------------------------------------------------------------- errors
def _good():
    rng = np.random.default_rng(10)
    R, X0, xy, model = scene(rng, 1)
    return xy[0], model[0], R[0], X0[0]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"photo_points": np.zeros((3, 2))}, "photo_points: expected an array of shape"),
        ({"photo_points": np.full((4, 2), np.nan)}, "photo_points: contains NaN"),
        ({"focal_length": -5.0}, "focal_length: must be positive"),
        ({"sigma": 0.0}, "sigma: must be positive"),
        ({"shape": "square"}, "shape: unknown value 'square'"),
        ({"shape": {"width_height_ratio": -1.0}}, "width_height_ratio: expected a positive number"),
        (
            {"shape": ("ratio", 1.5)},
            'expected one of parallelogram, rectangle, {"width_height_ratio"',
        ),
        ({"initial_model_points": np.ones((4, 3))}, "in front of the camera"),
        ({"estimate_focal": True, "shape": "parallelogram"}, "cannot be estimated"),
        ({"object_points": np.full((4, 3), np.nan)}, "at least 7 known coordinates"),
        ({"object_points": RECT}, "initial_rotation and initial_centre"),
    ],
)
def test_bad_input_raises_input_error(change, message):
    xy, model, _, _ = _good()
    kwargs = {
        "photo_points": xy,
        "focal_length": FOCAL,
        "estimate_focal": False,
        "shape": "rectangle",
        "initial_model_points": model,
    }
    kwargs.update(change)
    with pytest.raises(InputError, match=message):
        refine_parallelogram(**kwargs)


def test_object_points_that_do_not_fix_the_datum():
    xy, model, R, X0 = _good()
    obj = RECT.copy()
    obj[2:, 2] = np.nan  # all X, Y known: the plane's tilt about X is free to first order
    with pytest.raises(DegenerateConfigurationError, match="datum"):
        refine_parallelogram(
            xy,
            FOCAL,
            estimate_focal=False,
            shape="parallelogram",
            initial_model_points=model,
            object_points=obj,
            initial_rotation=R,
            initial_centre=X0,
        )


def test_focal_not_estimable_face_on():
    cam = FrameCamera(FOCAL, [2.0, 1.5, 10.0], np.eye(3))  # optical axis normal to the plane
    xy = cam.project(RECT)
    p = cam.to_camera_frame(RECT)
    with pytest.raises(DegenerateConfigurationError, match="focal length"):
        refine_parallelogram(
            xy,
            FOCAL,
            estimate_focal=True,
            shape="rectangle",
            initial_model_points=p / np.linalg.norm(p[0]),
        )


def test_a_degenerate_row_does_not_fail_the_batch():
    rng = np.random.default_rng(13)
    _, _, xy, model = scene(rng, 3, tilt=0.5)
    face_on = FrameCamera(FOCAL, [2.0, 1.5, 10.0], np.eye(3))
    xy[1] = face_on.project(RECT)
    p = face_on.to_camera_frame(RECT)
    model[1] = p / np.linalg.norm(p[0])
    sol = refine_parallelogram(
        xy, FOCAL, estimate_focal=True, shape="rectangle", initial_model_points=model
    )
    assert sol.converged.tolist() == [True, False, True]
    assert np.isnan(sol.covariance["focal_length"][1])
    assert np.allclose(sol.focal_length[[0, 2]], FOCAL, rtol=1e-9)
    assert np.isfinite(sol.covariance["focal_length"][[0, 2]]).all()


# A rectangle seen straight down from 1 m (the lab's parallelogram sheet at cam_distance=1,
# cam_tilt=0, a Monte Carlo sample): eq. (19) gives c = 324,413, and the refinement of c
# runs it to 0, where the Jacobian divides by c (issue 15, defect 1: LinAlgError from pinv).
FRONTAL = [
    [-2978.5302967451985, -358.8292267599977],
    [1177.748294602218, -2758.679320005421],
    [2978.135328576431, 359.2769492101476],
    [-1178.52376512467, 2759.1803034323843],
]
# P4's X is the lab's 3 m * cos(90 deg): with it the old engine's pinv raised LinAlgError
FRONTAL_OBJECTS = [
    [0.0, 0.0, 0.0],
    [4.0, 0.0, 0.0],
    [4.0, 3.0, 0.0],
    [1.8369701987210297e-16, 3.0, 0.0],
]
DIVERGED = "the refinement diverged: the focal length went to 0"


def test_a_refinement_that_sends_c_to_zero_fails_that_problem_alone():
    kwargs = {"frame": "photo", "shape": "rectangle", "object_points": FRONTAL_OBJECTS}
    with pytest.raises(DegenerateConfigurationError, match=DIVERGED):
        orient_parallelogram(FRONTAL, **kwargs, sigma=0.5)
    good = random_cases(np.random.default_rng(151), 3, rectangle=True)
    xy = np.concatenate([good.photo_points, [FRONTAL]])
    res = orient_parallelogram(
        xy,
        frame="photo",
        shape="rectangle",
        object_points=np.concatenate([good.object_points, [FRONTAL_OBJECTS]]),
        sigma=0.5,
        errors="status",
    )
    assert res.status.tolist() == ["ok", "ok", "ok", "degenerate"]
    assert res.message[3] == DIVERGED
    np.testing.assert_allclose(res.focal_length[:3], good.focal_length, rtol=1e-6)
    assert orient_parallelogram(FRONTAL, **kwargs, sigma=0.5, refine=False).status == "ok"


@pytest.mark.parametrize(
    "shape", [{"angle_deg": 80.0}, {"width_height_ratio": 1.3, "angle_deg": 90}]
)
def test_a_shape_it_does_not_model_is_refused_in_one_sentence(shape):
    """refine_parallelogram models the right angle and the width/height ratio; any other
    known shape is orient_parallelogram's (a sentence, not "singular normal equations")."""
    rng = np.random.default_rng(3)
    R, X0, xy, model = scene(rng, 20, tilt=0.6)
    m0, _, _ = perturbed(rng, model, R, X0)
    with pytest.raises(InputError, match="refine_parallelogram takes"):
        refine_parallelogram(xy, FOCAL, estimate_focal=False, shape=shape, initial_model_points=m0)
