"""photogeom.orient_parallelogram: the public API, batches, statuses and the JSON."""

import json

import numpy as np
import pytest

import photogeom
from pg_cases import camera_frame, random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram import from_json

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


def test_single_problem_json_matches_design():
    res = orient_parallelogram(
        UV.tolist(),
        principal_point=PP.tolist(),
        focal_length=994.978,
        shape="rectangle",
        object_points=[[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, None, None]],
        sigma=0.5,
    )
    out = json.loads(json.dumps(res.to_json()))  # plain JSON types only
    assert out["distances"][0] == 1.0
    assert all(p[2] < 0 for p in out["model_points"])
    assert out["width_height_ratio"] == pytest.approx(4 / 3, rel=RTOL)
    assert out["angle_deg"] == pytest.approx(90.0, rel=RTOL)
    assert out["focal_length_source"] == "given"
    assert set(out["rectangularity"]) == {"statistic", "p_value", "alpha", "accepted"}
    eo = out["exterior_orientation"]
    np.testing.assert_allclose(eo["projection_centre"], [2, -8, 3], atol=1e-9)  # m
    np.testing.assert_allclose(eo["omega_phi_kappa_deg"], [75, 10, 5], atol=1e-9)  # deg
    assert out["relative_orientation"] is None
    assert {"distances", "width_height_ratio", "angle_deg"} <= set(out["covariance"])
    assert out["warnings"] == []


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


def test_from_json_round_trip_and_errors():
    data = {
        "_comment": "ignored",
        "image_points": UV.tolist(),
        "principal_point": PP.tolist(),
        "focal_length": 994.978,
        "shape": "rectangle",
        "object_points": [[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, None, None]],
        "sigma": 0.5,
        "alpha": 0.05,
    }
    kwargs = from_json(data)
    assert np.isnan(kwargs["object_points"][3, 1])
    res = orient_parallelogram(**kwargs)
    assert res.exterior_orientation is not None
    bad = [
        ({"image_points": [[1, 2]] * 3}, "image_points: expected an array of shape"),
        ({"image_points": [[1, "a"]] * 4}, "image_points: expected numbers"),
        ({"focal_length": "long"}, "focal_length: expected a positive number or null"),
        ({"frame": 3}, "frame"),
        ({"colour": 1}, "unknown field 'colour'"),
        ({"sigma": -1}, "sigma"),
        ({"refine": "yes"}, "refine"),
        ({"second_image": {"foo": 1}}, "second_image: unknown field"),
        ({"object_points": [[0, 0]] * 4}, "object_points: expected an array"),
    ]
    for change, message in bad:
        with pytest.raises(InputError, match=message):
            from_json(data | change)
    with pytest.raises(InputError, match="expected a JSON object"):
        from_json([1, 2])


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
