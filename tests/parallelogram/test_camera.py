"""Several parallelograms, one camera (_camera): the joint adjustment against the true
synthetic camera, Monte-Carlo checks of its stated sigmas, the refusals, the JSON, and the
camera block read by the exporter (photogeom.export) and OpenCV."""

import copy
import json
import math
import pathlib

import cv2
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pg_cases import look_at
from photogeom.core.camera import FrameCamera, opencv_from_exterior, photo_to_pixel
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._camera import camera_problem_from_json, orient_camera
from photogeom.parallelogram._camera_result import CameraResult

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
C_PX = 1500.0
PP = np.array([960.0, 540.0])
X0_TRUE = np.array([-4.0, -10.0, 6.5])
R_TRUE = look_at(X0_TRUE[None], np.array([[2.2, -1.5, 0.8]]), np.array([0.03]))[0]
CAM = FrameCamera(C_PX, X0_TRUE, R_TRUE)
GROUND = np.array([[0, -1, 0], [4, -1, 0], [4, -4, 0], [0, -4, 0]], float)
FACADE = np.array([[0.5, 0, 0.5], [3.5, 0, 0.5], [3.5, 0, 2.5], [0.5, 0, 2.5]], float)
PLANE_Y0 = [[None, 0.0, None]] * 4  # the facade is in the plane Y = 0, nothing else known


def _px(X):
    return photo_to_pixel(CAM.project(np.asarray(X, float)), PP)


def _seg(A, B):
    return np.concatenate([_px([A])[0], _px([B])[0]])


def _sides(P):
    return np.array(
        [
            _seg(P[i] + 0.2 * (P[(i + 1) % 4] - P[i]), P[i] + 0.7 * (P[(i + 1) % 4] - P[i]))
            for i in range(4)
        ]
    )


def _facade_lines(n1=3, n2=2):
    rows = [_seg([0.8, 0, z], [3.2, 0, z]) for z in np.linspace(0.9, 2.2, n1)]
    cols = [_seg([x, 0, 0.7], [x, 0, 2.3]) for x in np.linspace(1.2, 2.8, n2)]
    return {"direction_1": np.array(rows), "direction_2": np.array(cols)}


def _scene(facade_kind="sides", facade_known=PLANE_Y0, ground_known=GROUND):
    ground = {"image_points": _px(GROUND), "shape": "rectangle", "object_points": ground_known}
    facade = {"shape": "rectangle", "object_points": facade_known}
    if facade_kind == "corners":
        facade["image_points"] = _px(FACADE)
    elif facade_kind == "sides":
        facade["sides"], facade["lines"] = _sides(FACADE), _facade_lines()
    else:  # lines alone: the first two of each direction are the sides
        lines = _facade_lines(4, 3)
        lines["direction_1"] = np.vstack([_sides(FACADE)[[0, 2]], lines["direction_1"]])
        lines["direction_2"] = np.vstack([_sides(FACADE)[[3, 1]], lines["direction_2"]])
        facade["lines"] = lines
    return [ground, facade]


def _noisy(items, sigma, rng):
    out = copy.deepcopy(items)
    for item in out:
        for key in ("image_points", "sides"):
            if key in item:
                item[key] = item[key] + rng.normal(0, sigma, item[key].shape)
        for key, segs in item.get("lines", {}).items():
            item["lines"][key] = segs + rng.normal(0, sigma, segs.shape)
    return out


def _assert_true_camera(res, pp_tol=1e-6):
    cam = res.camera
    assert cam.focal_length == pytest.approx(C_PX, rel=1e-9)
    np.testing.assert_allclose(cam.principal_point, PP, rtol=0, atol=pp_tol)  # 1e-6 px
    np.testing.assert_allclose(cam.rotation_matrix, R_TRUE, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cam.projection_centre, X0_TRUE, rtol=0, atol=1e-8)  # 10 nm


# --- noise-free: the true camera ---------------------------------------------------------
@pytest.mark.parametrize("kind", ["corners", "sides", "lines"])
def test_two_rectangles_give_the_true_camera_and_principal_point(kind):
    res = orient_camera(_scene(kind), principal_point="estimate", sigma=0.5)
    _assert_true_camera(res)
    np.testing.assert_allclose(res.parallelograms[1].object_points, FACADE, atol=1e-8)
    assert res.parallelograms[1].angle_deg == pytest.approx(90.0, abs=1e-9)
    assert res.global_test.chi2 < 1e-12


def test_known_principal_point_and_focal_length():
    res = orient_camera(_scene(), principal_point=PP, sigma=0.5)
    _assert_true_camera(res)
    fixed = orient_camera(_scene(), principal_point=PP, focal_length=C_PX, sigma=0.5)
    _assert_true_camera(fixed)
    assert fixed.redundancy == res.redundancy + 1
    assert "focal_length" in fixed.camera.covariance and fixed.camera.covariance[
        "focal_length"
    ] == pytest.approx(0.0, abs=1e-9)


def test_without_object_points_the_rotation_is_relative_to_the_first_plane():
    items = _scene("corners", facade_known=None, ground_known=None)
    res = orient_camera(items[:1], principal_point=PP, sigma=0.5)
    # the ground's plane frame: X along P1 -> P2 (+X), Y towards P4 (-Y), Z = -Z
    D = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(res.camera.rotation_matrix, D @ R_TRUE, atol=1e-9)
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    assert res.camera.projection_centre is None and res.datum == "first parallelogram"
    assert res.parallelograms[0].width_height_ratio == pytest.approx(4 / 3, rel=1e-9)
    assert any("relative to the first parallelogram" in w for w in res.warnings)


def test_the_example_file():
    with open(EXAMPLES / "camera_two_rectangles.json") as f:
        kwargs = camera_problem_from_json(json.load(f))
    res = orient_camera(**kwargs)
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    np.testing.assert_allclose(res.camera.principal_point, PP, atol=1e-6)
    np.testing.assert_allclose(res.camera.projection_centre, X0_TRUE, atol=1e-8)


# --- against OpenCV and the exporter ------------------------------------------------------
def test_camera_block_projects_like_opencv_and_the_exporter():
    from photogeom.export import camera_from_result

    rng = np.random.default_rng(4)
    res = orient_camera(_noisy(_scene(), 0.3, rng), principal_point="estimate", sigma=0.3)
    data = res.to_json()
    cam = data["camera"]
    K = np.array(
        [
            [cam["focal_length"], 0, cam["principal_point"][0]],
            [0, cam["focal_length"], cam["principal_point"][1]],
            [0, 0, 1.0],
        ]
    )
    rvec, tvec = opencv_from_exterior(np.array(cam["rotation_matrix"]), cam["projection_centre"])
    corners = np.array(data["parallelograms"][0]["object_points"])
    cv_px = cv2.projectPoints(corners, rvec, tvec, K, None)[0].reshape(-1, 2)
    model = camera_from_result(data, image_size=(1920, 1080))
    np.testing.assert_allclose(model.project(corners), cv_px, atol=1e-6)  # 1e-6 px
    # the exporter places each parallelogram's corners by X = X0 + scale R m (eq. 21)
    both = np.concatenate([p["object_points"] for p in data["parallelograms"]])
    np.testing.assert_allclose(model.points, both, atol=1e-9)
    assert len(model.faces) == 2
    # the adjusted corners project to the measured ones within the noise
    assert np.max(np.abs(cv_px - _scene()[0]["image_points"])) < 5 * 0.3


# --- statistics ---------------------------------------------------------------------------
def _stated_and_scatter(runs, seed, **kwargs):
    rng = np.random.default_rng(seed)
    truth = orient_camera(_scene(), sigma=0.5, **kwargs).camera
    rows = []
    for _ in range(runs):
        cam = orient_camera(_noisy(_scene(), 0.5, rng), sigma=0.5, **kwargs).camera
        rows.append(np.r_[cam.focal_length, cam.principal_point, cam.omega_phi_kappa_deg])
    cov = truth.covariance
    stated = np.sqrt(
        np.r_[
            cov["focal_length"],
            np.diag(cov["principal_point"]),
            np.diag(cov["omega_phi_kappa_deg"]),
        ]
    )
    return stated, np.std(np.array(rows), axis=0, ddof=1)


@pytest.mark.slow
def test_stated_sigmas_match_monte_carlo():
    stated, scatter = _stated_and_scatter(300, 21, principal_point="estimate")
    np.testing.assert_allclose(scatter, stated, rtol=0.10)  # focal length, pp, omega-phi-kappa


def test_joint_camera_is_more_precise_than_each_rectangle():
    items = _scene("corners", facade_known=FACADE)
    joint = orient_camera(items, principal_point=PP, sigma=0.5).camera.covariance
    alone = [
        orient_camera([item], principal_point=PP, sigma=0.5).camera.covariance for item in items
    ]
    for key in ("focal_length", "omega_phi_kappa_deg", "projection_centre"):
        joint_var = np.trace(np.atleast_2d(joint[key]))
        for single in alone:
            assert joint_var < np.trace(np.atleast_2d(single[key]))


# --- bad input ----------------------------------------------------------------------------
def test_refusals_name_the_field():
    items = _scene("lines")
    items[1]["lines"]["direction_2"] = items[1]["lines"]["direction_2"][:1]
    with pytest.raises(InputError, match=r"^parallelograms\[1\]\.lines\.direction_2: at least 2"):
        orient_camera(items, principal_point=PP)
    with pytest.raises(InputError, match=r"^principal_point: \"estimate\" needs three .* got 1$"):
        orient_camera(_scene()[:1], principal_point="estimate")
    untied = _scene("corners", facade_known=None, ground_known=None)
    with pytest.raises(
        InputError, match=r"^principal_point: \"estimate\" needs the parallelograms tied"
    ):
        orient_camera(untied, principal_point="estimate")
    mixed = _scene()
    mixed[1]["frame"] = "photo"
    with pytest.raises(InputError, match=r"^parallelograms\[1\]\.frame: the camera fields"):
        orient_camera(mixed, principal_point=PP)
    with pytest.raises(InputError, match=r"^parallelograms\[0\]\.sides\[3\]: the segment has zero"):
        orient_camera(
            [{"sides": [[0, 0, 1, 0], [1, 0, 1, 1], [1, 1, 0, 1], [5, 5, 5, 5]]}],
            principal_point=PP,
            focal_length=1000,
        )
    with pytest.raises(InputError, match=r"^focal_length: required unless"):
        orient_camera([{"image_points": _px(GROUND)}], principal_point=PP)


def test_undetermined_focal_length_is_named():
    ground = {"image_points": _px(GROUND), "shape": "parallelogram"}
    facade = {"image_points": _px(FACADE), "shape": "parallelogram"}
    with pytest.raises((InputError, DegenerateConfigurationError), match="focal_length"):
        orient_camera([ground, facade], principal_point=PP)


# --- JSON ---------------------------------------------------------------------------------
def test_json_round_trip():
    rng = np.random.default_rng(8)
    res = orient_camera(_noisy(_scene(), 0.5, rng), principal_point="estimate", sigma=0.5)
    text = json.dumps(res.to_json())
    back = CameraResult.from_json(json.loads(text))
    assert back.to_json() == json.loads(text)
    assert back.camera.focal_length == res.camera.focal_length
    cam = json.loads(text)["camera"]
    assert set(cam) >= {
        "focal_length",
        "principal_point",
        "projection_centre",
        "rotation_matrix",
        "omega_phi_kappa_deg",
        "covariance",
    }
    assert math.isfinite(json.loads(text)["global_test"]["p_value"])


def test_json_input_matches_the_api():
    items = _scene()
    data = {
        "parallelograms": json.loads(json.dumps(items, default=lambda a: a.tolist())),
        "principal_point": "estimate",
        "sigma": 0.5,
        "_note": "a comment",
    }
    kwargs = camera_problem_from_json(data)
    assert orient_camera(**kwargs).camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    with pytest.raises(InputError, match=r"^input: unknown field 'colour'"):
        camera_problem_from_json({**data, "colour": 1})
    with pytest.raises(InputError, match=r"^parallelograms: required"):
        camera_problem_from_json({"principal_point": "estimate"})


def test_one_rectangle_matches_eq_19_and_its_propagated_sigma():
    """Redundancy 0: the adjusted focal length is eq. (19)'s, and its stated sigma is the
    first-order propagation of the corner noise through eq. (19) (central differences)."""
    from photogeom.parallelogram import focal_length_from_rectangle

    rng = np.random.default_rng(6)
    px = _px(FACADE) + rng.normal(0, 0.5, (4, 2))
    res = orient_camera([{"image_points": px, "shape": "rectangle"}], principal_point=PP, sigma=0.5)
    assert res.redundancy == 0 and res.global_test.p_value is None

    def eq19(flat):
        uv = flat.reshape(4, 2)
        return float(focal_length_from_rectangle(np.c_[uv[:, 0] - PP[0], PP[1] - uv[:, 1]]))

    h = 1e-4  # px
    grad = np.array(
        [(eq19(px.ravel() + h * e) - eq19(px.ravel() - h * e)) / (2 * h) for e in np.eye(8)]
    )
    assert res.camera.focal_length == pytest.approx(eq19(px.ravel()), rel=1e-9)
    sigma_c = 0.5 * float(np.linalg.norm(grad))
    assert math.sqrt(res.camera.covariance["focal_length"]) == pytest.approx(sigma_c, rel=1e-5)


def test_a_vanishing_point_at_infinity_with_object_points_is_not_refused():
    """Issue 11's refusal: the right angle alone cannot fix c when one pair of sides is
    parallel in the image, but the known object points can (least squares of all)."""
    X0 = np.array([2.0, -10.0, 6.0])
    R = look_at(X0[None], np.array([[2.0, 0.0, 1.5]]), np.array([0.0]))[0]  # X || image x
    cam = FrameCamera(C_PX, X0, R)
    px = photo_to_pixel(cam.project(FACADE), PP)
    with pytest.raises(DegenerateConfigurationError, match=r"direction_1 is \(near\) infinity"):
        orient_camera([{"image_points": px, "shape": "rectangle"}], principal_point=PP)
    rng = np.random.default_rng(9)
    item = {"image_points": px + rng.normal(0, 0.5, (4, 2)), "object_points": FACADE}
    res = orient_camera([{**item, "shape": "rectangle"}], principal_point=PP, sigma=0.5)
    sigma_c = math.sqrt(res.camera.covariance["focal_length"])
    assert abs(res.camera.focal_length - C_PX) < 4 * sigma_c and sigma_c < 0.05 * C_PX


def test_photo_frame_gives_the_same_camera():
    items = _scene("sides")
    flip = np.array([1.0, -1.0])
    photo = copy.deepcopy(items)
    for item in photo:  # photo frame: x = u - u0, y = -(v - v0)
        if "image_points" in item:
            item["image_points"] = (item["image_points"] - PP) * flip
        for key in ("sides",):
            if key in item:
                item[key] = (item[key] - np.tile(PP, 2)) * np.tile(flip, 2)
        for key, segs in item.get("lines", {}).items():
            item["lines"][key] = (segs - np.tile(PP, 2)) * np.tile(flip, 2)
    res = orient_camera(photo, frame="photo", principal_point="estimate", sigma=0.5)
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    np.testing.assert_allclose(res.camera.principal_point, [0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(res.camera.rotation_matrix, R_TRUE, atol=1e-9)


def test_vanishing_points_are_the_projected_directions():
    res = orient_camera(_scene("sides"), principal_point="estimate", sigma=0.5)
    K = np.array([[C_PX, 0, PP[0]], [0, C_PX, PP[1]], [0, 0, 1.0]])
    R_cv = np.diag([1.0, -1.0, -1.0]) @ R_TRUE.T  # OpenCV's camera frame
    for item, P in zip(res.parallelograms, (GROUND, FACADE), strict=True):
        for V, d in zip(item.vanishing_points, (P[1] - P[0], P[3] - P[0]), strict=True):
            true = K @ R_cv @ d
            true /= np.linalg.norm(true) * np.sign(true[2])
            np.testing.assert_allclose(V, true, atol=1e-9)
        cov = item.covariance["vanishing_points"]
        assert cov.shape == (2, 3, 3) and np.all(np.linalg.eigvalsh(cov) > -1e-15)


def test_inconsistent_known_corners_are_said():
    items = _scene("corners", facade_known=FACADE)
    wrong = GROUND.copy()
    wrong[2] += [0.05, 0.0, 0.0]  # P3 5 cm off: no longer a parallelogram
    items[0]["object_points"] = wrong
    res = orient_camera(items, principal_point=PP, sigma=0.5)
    assert any("depend on the others and miss by" in w for w in res.warnings)


@settings(max_examples=80, deadline=None)
@given(
    field=st.sampled_from(
        ["image_points", "sides", "lines", "shape", "object_points", "known_distance", "other"]
    ),
    value=st.one_of(
        st.none(),
        st.text(max_size=5),
        st.floats(allow_nan=True, allow_infinity=True),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
        st.lists(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=5), max_size=6),
        st.dictionaries(
            st.sampled_from(["direction_1", "direction_2", "angle_deg", "between", "value", "x"]),
            st.one_of(
                st.floats(),
                st.lists(st.lists(st.floats(-1e3, 1e3), max_size=5), max_size=3),
                st.lists(st.sampled_from(["P1", "P2", "P3", "P4", "P5"]), max_size=3),
            ),
            max_size=2,
        ),
    ),
)
def test_bad_values_give_one_sentence(field, value):
    items = json.loads(json.dumps(_scene("sides"), default=lambda a: a.tolist()))
    items[1][field] = value
    try:
        orient_camera(items, principal_point="estimate", sigma=0.5)
    except (InputError, DegenerateConfigurationError) as exc:
        text = str(exc)
        assert text and "\n" not in text and len(text) < 400


def test_refine_false_gives_the_direct_start():
    res = orient_camera(_scene("corners"), principal_point=PP, sigma=0.5, refine=False)
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)  # eq. (19), noise-free
    assert res.camera.covariance == {} and res.iterations == 0 and res.redundancy == 0
    np.testing.assert_allclose(res.camera.rotation_matrix, R_TRUE, atol=1e-9)


@pytest.mark.parametrize(
    "shape",
    [
        {"angle_deg": 70.0},
        {"width_height_ratio": 1.5, "angle_deg": 70.0},
        {"segment_ratio": {"numerator": "P1P3", "denominator": "P1P2", "value": None}},
    ],
)
def test_any_known_shape_parameter_gives_the_true_focal_length(shape):
    a = math.radians(70.0)
    P = np.array([[0, 0, 0], [3, 0, 0], [3 + 2 * math.cos(a), 0, 2 * math.sin(a)], [0, 0, 0]])
    P[3] = P[0] + P[2] - P[1]  # a 3 x 2 parallelogram with 70 degrees at P1, in Y = 0
    shape = copy.deepcopy(shape)
    if "segment_ratio" in shape:
        shape["segment_ratio"]["value"] = float(np.linalg.norm(P[2] - P[0]) / 3.0)
    item = {"image_points": _px(P), "shape": shape}
    res = orient_camera([item], principal_point=PP, sigma=0.5)
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    assert res.parallelograms[0].angle_deg == pytest.approx(70.0, abs=1e-9)
    assert res.redundancy == (1 if len(shape) == 2 else 0)


@settings(max_examples=100, deadline=None)
@given(
    field=st.sampled_from(
        ["parallelograms", "frame", "principal_point", "focal_length", "sigma", "alpha", "refine"]
    ),
    value=st.one_of(
        st.none(),
        st.booleans(),
        st.text(max_size=8),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**30), 10**30),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
        st.lists(st.dictionaries(st.text(max_size=3), st.integers(), max_size=2), max_size=2),
    ),
)
@example(field="principal_point", value=[0.0, 4.49423283715579e307])  # the DLT overflowed
@example(field="principal_point", value=[-1e308, 1e308])
def test_bad_top_level_values_give_one_sentence(field, value):
    data = {
        "parallelograms": json.loads(json.dumps(_scene("corners"), default=lambda a: a.tolist())),
        "principal_point": PP.tolist(),
        field: value,
    }
    try:
        orient_camera(**camera_problem_from_json(data))
    except (InputError, DegenerateConfigurationError) as exc:
        text = str(exc)
        assert text and "\n" not in text and len(text) < 400


def test_a_bad_line_stands_out_in_the_line_residuals():
    rng = np.random.default_rng(12)
    items = _noisy(_scene("sides"), 0.3, rng)
    # window row 2 tilted: its second endpoint 6 px off (a shift alone would be another row)
    items[1]["lines"]["direction_1"][1] += [0.0, 0.0, 0.0, 6.0]
    res = orient_camera(items, principal_point=PP, sigma=0.3)
    residuals = res.line_residuals[1]
    worst = {key: float(np.abs(v).max()) for key, v in residuals.items()}
    assert max(worst, key=worst.get) == "direction_1"
    assert int(np.argmax(np.abs(residuals["direction_1"]).max(axis=1))) == 1
    assert res.global_test.accepted is False and any(
        "global test rejects" in w for w in res.warnings
    )


# --- known_distance: the scale without object points --------------------------------------
def _plane_frame(P):
    """Rows: X along P1 -> P2, Y in the plane towards P4, Z = the normal a x b."""
    e1 = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
    e3 = np.cross(P[1] - P[0], P[3] - P[0])
    e3 /= np.linalg.norm(e3)
    return np.stack([e1, np.cross(e3, e1), e3])


@pytest.mark.parametrize("kind", ["corners", "sides", "lines"])
def test_known_distances_give_the_true_pose_in_the_plane_frame(kind):
    items = _scene(kind, facade_known=None, ground_known=None)
    items[0]["known_distance"] = {"between": ["P1", "P3"], "value": 5.0}  # the diagonal
    items[1]["known_distance"] = {"between": ["P2", "P3"], "value": 2.0}
    res = orient_camera(items, principal_point=PP, sigma=0.5)
    Rp = _plane_frame(GROUND)
    assert res.datum == "known_distance"
    assert res.camera.focal_length == pytest.approx(C_PX, rel=1e-9)
    np.testing.assert_allclose(res.camera.rotation_matrix, Rp @ R_TRUE, rtol=0, atol=1e-9)
    X0 = Rp @ (X0_TRUE - GROUND[0])
    np.testing.assert_allclose(res.camera.projection_centre, X0, rtol=0, atol=1e-9 * 14)
    for k, P in enumerate((GROUND, FACADE)):
        np.testing.assert_allclose(
            res.parallelograms[k].object_points, (P - GROUND[0]) @ Rp.T, rtol=0, atol=1e-8
        )
    assert res.camera.covariance["projection_centre"].shape == (3, 3)
    assert any("scaled by its known_distance" in w for w in res.warnings)


def test_a_known_distance_of_the_first_alone_leaves_the_second_unsized():
    items = _scene("corners", facade_known=None, ground_known=None)
    items[0]["known_distance"] = {"between": ["P1", "P2"], "value": 4.0}
    res = orient_camera(items, principal_point=PP, sigma=0.5)
    Rp = _plane_frame(GROUND)
    np.testing.assert_allclose(res.camera.projection_centre, Rp @ (X0_TRUE - GROUND[0]), atol=1e-8)
    assert res.parallelograms[1].object_points is None
    assert any("parallelograms[1]: no object points fix its size" in w for w in res.warnings)


def test_a_known_distance_with_object_points_is_one_more_condition():
    base = orient_camera(_scene(), principal_point=PP, sigma=0.5)
    items = _scene()
    items[1]["known_distance"] = {"between": ["P1", "P2"], "value": 3.0}
    res = orient_camera(items, principal_point=PP, sigma=0.5)
    _assert_true_camera(res)
    assert res.redundancy == base.redundancy + 1
    # a distance that the object points give in full is checked, not added
    items[0]["known_distance"] = {"between": ["P2", "P3"], "value": 3.0}
    assert orient_camera(items, principal_point=PP, sigma=0.5).redundancy == res.redundancy


def test_known_distance_noisy_scale_matches_its_stated_sigma():
    rng = np.random.default_rng(11)
    items = _scene("corners", facade_known=None, ground_known=None)[:1]
    items[0]["known_distance"] = {"between": ["P1", "P2"], "value": 4.0}
    X0 = _plane_frame(GROUND) @ (X0_TRUE - GROUND[0])
    errors, stated = [], []
    for _ in range(150):
        res = orient_camera(_noisy(items, 0.5, rng), principal_point=PP, sigma=0.5)
        errors.append(res.camera.projection_centre - X0)
        stated.append(np.sqrt(np.diag(res.camera.covariance["projection_centre"])))
    ratio = np.std(errors, axis=0) / np.median(stated, axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.3)), ratio  # 150 runs: about +-12 % (2 sd)


@pytest.mark.parametrize(
    ("where", "value", "message"),
    [
        (
            0,
            {"between": ["P1", "P1"], "value": 2.0},
            r"^parallelograms\[0\]\.known_distance"
            r"\.between: expected two different corners of P1\.\.P4, got \['P1', 'P1'\]$",
        ),
        (
            0,
            {"between": ["P1", "P2"], "value": -1},
            r"^parallelograms\[0\]\.known_distance"
            r"\.value: expected a positive number, got -1$",
        ),
        (0, {"between": ["P1", "P2"]}, r"^parallelograms\[0\]\.known_distance: expected "),
        (
            1,
            {"between": ["P1", "P2"], "value": 3.0},
            r"^parallelograms\[1\]\.known_distance: "
            r"without object points .* needs a known_distance on parallelograms\[0\] first$",
        ),
    ],
)
def test_bad_known_distances_are_refused_in_one_sentence(where, value, message):
    items = _scene("corners", facade_known=None, ground_known=None)
    items[where]["known_distance"] = value
    with pytest.raises(InputError, match=message):
        camera_problem_from_json({"parallelograms": items, "principal_point": [960, 540]})


def test_a_known_distance_against_the_object_points_is_refused():
    items = _scene()
    items[0]["known_distance"] = {"between": ["P1", "P2"], "value": 4.5}
    with pytest.raises(
        InputError,
        match=r"^parallelograms\[0\]\.known_distance: 4\.5 between P1 and P2, but its object "
        r"points give 4; remove one or correct it$",
    ):
        orient_camera(items, principal_point=PP)


def test_a_known_distance_camera_exports_to_opencv():
    from photogeom.export import camera_from_result

    items = _scene("sides", facade_known=None, ground_known=None)
    items[0]["known_distance"] = {"between": ["P1", "P2"], "value": 4.0}
    items[1]["known_distance"] = {"between": ["P1", "P4"], "value": 2.0}
    data = orient_camera(items, principal_point=PP, sigma=0.5).to_json()
    assert CameraResult.from_json(data).datum == "known_distance"
    cam = data["camera"]
    K = np.array([[C_PX, 0, PP[0]], [0, C_PX, PP[1]], [0, 0, 1.0]])
    rvec, tvec = opencv_from_exterior(np.array(cam["rotation_matrix"]), cam["projection_centre"])
    model = camera_from_result(data, image_size=(1920, 1080))
    for k, P in enumerate((GROUND, FACADE)):
        corners = np.array(data["parallelograms"][k]["object_points"])
        cv_px = cv2.projectPoints(corners, rvec, tvec, K, None)[0].reshape(-1, 2)
        np.testing.assert_allclose(cv_px, _px(P), rtol=0, atol=1e-6)  # the true pixels
        np.testing.assert_allclose(model.project(corners), cv_px, rtol=0, atol=1e-6)


def test_gross_known_distances_are_refused_in_one_sentence():
    untied = _scene("corners", facade_known=None, ground_known=None)
    untied[0]["known_distance"] = {"between": ["P1", "P2"], "value": 1e300}
    with pytest.raises(
        InputError,
        match=r"^parallelograms\[0\]\.known_distance\.value: expected a distance from 1e-06 to "
        r"1e\+09 \(object units\), got 1e\+300$",
    ):
        orient_camera(untied, principal_point=PP)
    tied = _scene()  # the facade's size follows from the plane Y = 0 and the image: 3 m
    tied[1]["known_distance"] = {"between": ["P1", "P2"], "value": 30.0}
    with pytest.raises(
        InputError,
        match=r"^parallelograms\[1\]\.known_distance: 30 between P1 and P2, but the object "
        r"points and the image give about 3; remove one or correct it$",
    ):
        orient_camera(tied, principal_point=PP, sigma=0.5)
