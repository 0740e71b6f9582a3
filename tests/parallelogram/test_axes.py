"""Object axes in orient_camera (_camera_axes): lines parallel to X, Y, Z (fSpy's two- and
three-point modes) and parallelograms with a ``plane``, against the true synthetic camera,
OpenCV, an independent Caprile & Torre (1990) computation and Monte Carlo; the refusals."""

import copy
import json
import math
import pathlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pg_cases import look_at
from photogeom.cli import main
from photogeom.core.camera import FrameCamera, opencv_from_exterior, photo_to_pixel
from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.lab.app._photo_scene import ground_segments, panel_segments, scene_truth
from photogeom.parallelogram._camera import camera_problem_from_json, orient_camera
from photogeom.parallelogram._camera_result import CameraResult
from photogeom.parallelogram._lines import fit_vanishing_point

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
C_PX = 1200.0
PP = np.array([640.3, 480.7])
X0_TRUE = np.array([-6.0, -9.0, 4.0])
# X and Y point away from the camera, Z up in the image: the stated sign convention
R_TRUE = look_at(X0_TRUE[None], np.array([[1.0, 1.0, 1.0]]), np.array([0.04]))[0]
CAM = FrameCamera(C_PX, X0_TRUE, R_TRUE)
# a box 3 m x 3 m x 2.5 m at the origin; corners of its faces
GROUND = np.array([[0, 0, 0], [3, 0, 0], [3, 3, 0], [0, 3, 0]], float)  # plane xy
WALL = np.array([[0, 0, 0], [3, 0, 0], [3, 0, 2.5], [0, 0, 2.5]], float)  # plane xz


def _px(X):
    return photo_to_pixel(CAM.project(np.asarray(X, float)), PP)


def _seg(A, B):
    A, B = np.asarray(A, float), np.asarray(B, float)
    return np.concatenate(_px([A + 0.1 * (B - A), A + 0.9 * (B - A)]))


def _axis_lines():
    """Three or four segments per axis, on the box's edges and faces."""
    return {
        "x": np.array(
            [_seg([0, y, z], [3, y, z]) for y, z in ((0, 0), (0, 2.5), (3, 0), (0, 1.2))]
        ),
        "y": np.array([_seg([x, 0, z], [x, 3, z]) for x, z in ((0, 0), (3, 0), (0, 2.5))]),
        "z": np.array(
            [_seg([x, y, 0], [x, y, 2.5]) for x, y in ((0, 0), (3, 0), (0, 3), (1.5, 0))]
        ),
    }


def _noisy(axis_lines, sigma, rng):
    return {k: v + rng.normal(0, sigma, v.shape) for k, v in axis_lines.items()}


def _assert_camera(res, c=C_PX, pp=PP, R=R_TRUE):
    cam = res.camera
    assert cam.focal_length == pytest.approx(c, rel=1e-9)
    np.testing.assert_allclose(cam.principal_point, pp, rtol=0, atol=1e-7)  # 1e-7 px
    np.testing.assert_allclose(cam.rotation_matrix, R, rtol=0, atol=1e-9)


# --- noise-free: the true camera ---------------------------------------------------------
def test_two_axes_and_the_principal_point_give_c_and_the_rotation():
    lines = _axis_lines()
    for pair in (("x", "y"), ("x", "z"), ("y", "z")):
        res = orient_camera(axis_lines={k: lines[k] for k in pair}, principal_point=PP)
        _assert_camera(res)
        assert res.datum == "axes" and res.camera.projection_centre is None
        assert res.redundancy == sum(len(lines[k]) for k in pair) - 4  # 2 per segment - s - 4
        assert "projection_centre" not in res.camera.covariance
        assert set(res.axis_line_residuals) == set(pair)
        assert np.abs(np.concatenate(list(res.axis_line_residuals.values()))).max() < 1e-9


def test_three_axes_give_the_principal_point():
    res = orient_camera(axis_lines=_axis_lines(), principal_point="estimate", sigma=0.5)
    _assert_camera(res)
    assert res.redundancy == 11 - 6
    assert res.global_test.chi2 < 1e-12
    assert "signs of the axes are a convention" in res.warnings[0]


def test_the_signs_do_not_depend_on_the_order_of_the_endpoints():
    lines = {k: v[:, [2, 3, 0, 1]] for k, v in _axis_lines().items()}
    _assert_camera(orient_camera(axis_lines=lines, principal_point="estimate"))


def _plane_items(kind="corners"):
    ground = {"shape": "rectangle", "plane": "xy"}
    wall = {"plane": "xz"}  # the right angle follows from the plane
    if kind == "corners":
        ground["image_points"], wall["image_points"] = _px(GROUND), _px(WALL)
    else:
        for item, P in ((ground, GROUND), (wall, WALL)):
            item["lines"] = {
                "direction_1": [_seg(P[0], P[1]), _seg(P[3], P[2])],
                "direction_2": [_seg(P[0], P[3]), _seg(P[1], P[2])],
            }
    return [ground, wall]


@pytest.mark.parametrize("kind", ["corners", "lines"])
def test_a_ground_and_a_wall_plane_give_the_principal_point(kind):
    res = orient_camera(_plane_items(kind), principal_point="estimate")
    _assert_camera(res)
    assert res.datum == "axes" and res.camera.projection_centre is None
    assert "those of parallelograms[0]'s P1->P2 and P1->P4" in res.warnings[0]
    assert res.parallelograms[0].angle_deg == pytest.approx(90, abs=1e-9)
    # scaled by a known distance: the pose in the frame of the axes, origin at P1
    items = _plane_items(kind)
    items[0]["known_distance"] = {"between": ["P1", "P3"], "value": 3 * math.sqrt(2)}
    res = orient_camera(items, principal_point="estimate")
    _assert_camera(res)
    assert res.datum == "axes+known_distance"
    np.testing.assert_allclose(res.camera.projection_centre, X0_TRUE, atol=1e-8)  # 10 nm
    np.testing.assert_allclose(res.parallelograms[0].object_points, GROUND, atol=1e-8)
    assert res.parallelograms[1].object_points is None  # nothing fixes the wall's size


def test_planes_with_object_points_and_axis_lines_together():
    items = _plane_items()
    items[0]["object_points"] = GROUND
    items[1]["object_points"] = [[None, 0.0, None]] * 4
    lines = _axis_lines()
    res = orient_camera(items, axis_lines=lines, principal_point="estimate", sigma=0.5)
    _assert_camera(res)
    assert res.datum == "object_points"
    np.testing.assert_allclose(res.camera.projection_centre, X0_TRUE, atol=1e-8)
    np.testing.assert_allclose(res.parallelograms[1].object_points, WALL, atol=1e-8)
    assert res.global_test.chi2 < 1e-12


def test_a_plane_parallelogram_fixes_the_signs_of_the_axes():
    """Its P1 -> P2 along +X and P1 -> P4 along +Y: numbered from the other end of the
    ground, X and Y turn round (and Z = X x Y stays)."""
    turned = GROUND[[2, 3, 0, 1]]
    item = {"image_points": _px(turned), "plane": "xy"}
    res = orient_camera([item], axis_lines={"z": _axis_lines()["z"]}, principal_point="estimate")
    _assert_camera(res, R=np.diag([-1.0, -1.0, 1.0]) @ R_TRUE)


def test_the_rendered_scene_of_the_photo_page():
    """_photo_scene's ground (plane xy) and wall panel (plane xz), noise-free pixels."""
    truth = scene_truth()
    ground, panel = ground_segments(), panel_segments()
    lines = {
        "x": ground["direction_1"] + panel["direction_1"],
        "y": ground["direction_2"],
        "z": panel["direction_3"],
    }
    pp = np.array(truth.principal_point)
    res = orient_camera(axis_lines=lines, principal_point="estimate")
    _assert_camera(res, truth.focal_length, pp, truth.rotation)
    wall = {"lines": {"direction_1": panel["direction_1"], "direction_2": panel["direction_3"]}}
    items = [
        {"lines": ground, "shape": "rectangle", "plane": "xy"},
        {**wall, "plane": "xz", "known_distance": {"between": ["P1", "P2"], "value": 3.0}},
    ]
    items[0]["known_distance"] = {"between": ["P1", "P2"], "value": 3.5}  # PAVING: 0.5 .. 4
    res = orient_camera(items, principal_point="estimate")
    _assert_camera(res, truth.focal_length, pp, truth.rotation)
    origin = np.array([0.5, -3.0, 0.0])  # the paving's P1
    np.testing.assert_allclose(res.camera.projection_centre, truth.projection_centre - origin)
    wall_p1 = np.array([0.8, 0.0, 0.6]) - origin  # the panel's P1
    np.testing.assert_allclose(res.parallelograms[1].object_points[0], wall_p1, atol=1e-8)


# --- independent checks -------------------------------------------------------------------
def test_the_camera_projects_like_opencv():
    """Lines alone leave the projection centre at the origin: OpenCV's projection of the
    object points relative to the true centre gives the measured endpoints, and of far
    points along the axes the reported vanishing points."""
    lines = _axis_lines()
    data = orient_camera(axis_lines=lines, principal_point="estimate").to_json()
    cam = data["camera"]
    c, (u0, v0) = cam["focal_length"], cam["principal_point"]
    K = np.array([[c, 0, u0], [0, c, v0], [0, 0, 1.0]])
    rvec, tvec = opencv_from_exterior(np.array(cam["rotation_matrix"]), np.zeros(3))
    ends = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [0, 0, 2.5], [3, 3, 2.5]], float)
    cv_px = cv2.projectPoints(ends - X0_TRUE, rvec, tvec, K, None)[0].reshape(-1, 2)
    np.testing.assert_allclose(cv_px, _px(ends), atol=1e-6)  # 1e-6 px
    far = cv2.projectPoints(1e9 * np.eye(3), rvec, tvec, K, None)[0].reshape(-1, 2)
    for k, axis in enumerate("xyz"):
        V = np.array(data["axis_vanishing_points"][axis])
        np.testing.assert_allclose(V[:2] / V[2], far[k], rtol=1e-9)


def _orthocentre(a, b, c):
    """The intersection of two altitudes: (p - c) . (a - b) = 0, (p - a) . (b - c) = 0."""
    M = np.array([a - b, b - c])
    return np.linalg.solve(M, [c @ (a - b), a @ (b - c)])


def _caprile_torre(points):
    a, b, c = (V[:2] / V[2] for V in points)
    H = _orthocentre(a, b, c)
    return np.r_[math.sqrt(-(a - H) @ (b - H)), H]


def test_caprile_torre_from_three_independent_vanishing_points():
    """Three axes and six camera unknowns: the joint adjustment is the three ML vanishing
    points reparametrised, so its c and principal point are those of the orthocentre of the
    independently fitted points, and its covariance their propagated covariance."""
    rng = np.random.default_rng(7)
    lines = _noisy(_axis_lines(), 0.5, rng)
    res = orient_camera(axis_lines=lines, principal_point="estimate", sigma=0.5)
    fits = [fit_vanishing_point(lines[k], 0.5) for k in "xyz"]
    points = [f.point for f in fits]
    ours = np.r_[res.camera.focal_length, res.camera.principal_point]
    np.testing.assert_allclose(ours, _caprile_torre(points), rtol=0, atol=1e-6)  # 1e-6 px
    # the covariance of (c, u0, v0): the vanishing points' covariances propagated
    J = np.zeros((3, 9))
    for j in range(9):
        step = np.zeros(9)
        step[j] = 1e-7
        up = [p + step[3 * k : 3 * k + 3] for k, p in enumerate(points)]
        down = [p - step[3 * k : 3 * k + 3] for k, p in enumerate(points)]
        J[:, j] = (_caprile_torre(up) - _caprile_torre(down)) / 2e-7
    cov_vp = np.zeros((9, 9))
    for k, f in enumerate(fits):
        cov_vp[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = f.covariance
    expected = J @ cov_vp @ J.T
    cov = res.camera.covariance
    stated = np.zeros((3, 3))
    stated[0, 0], stated[1:, 1:] = cov["focal_length"], cov["principal_point"]
    np.testing.assert_allclose(stated[0, 0], expected[0, 0], rtol=0.01)
    np.testing.assert_allclose(stated[1:, 1:], expected[1:, 1:], rtol=0.01)


@pytest.mark.slow
def test_stated_sigmas_of_c_and_the_principal_point_match_monte_carlo():
    """250 runs with 0.5 px of noise: the stated sigmas within 10 % of the scatter."""
    rng = np.random.default_rng(11)
    truth = orient_camera(axis_lines=_axis_lines(), principal_point="estimate", sigma=0.5)
    rows = []
    for _ in range(250):
        lines = _noisy(_axis_lines(), 0.5, rng)
        cam = orient_camera(axis_lines=lines, principal_point="estimate", sigma=0.5).camera
        rows.append(np.r_[cam.focal_length, cam.principal_point])
    cov = truth.camera.covariance
    stated = np.sqrt(np.r_[cov["focal_length"], np.diag(cov["principal_point"])])
    scatter = np.std(np.array(rows), axis=0, ddof=1)
    np.testing.assert_allclose(scatter, stated, rtol=0.10)
    bias = np.abs(np.mean(rows, axis=0) - np.r_[C_PX, PP])
    assert (bias < 4 * scatter / math.sqrt(len(rows))).all()  # no bias beyond 4 standard errors


def _planes_with_lines():
    items = _plane_items()
    items[0]["lines"] = {
        "direction_1": np.array([_seg([0, y, 0], [3, y, 0]) for y in (1, 2)]),
        "direction_2": np.array([_seg([x, 0, 0], [x, 3, 0]) for x in (1, 2)]),
    }
    items[1]["lines"] = {
        "direction_1": np.array([_seg([0, 0, z], [3, 0, z]) for z in (0.8, 1.6)]),
        "direction_2": np.array([_seg([x, 0, 0], [x, 0, 2.5]) for x in (1, 2)]),
    }
    return items


@pytest.mark.slow
def test_the_planes_stated_sigmas_match_monte_carlo():
    """The ground and the wall by their corners and two further lines per direction, 200
    runs with 0.5 px: the stated sigmas of c and of the principal point within 10 % of
    the scatter (measured: 1.01, 0.95, 0.91; the first-order sigma of v0 is a little
    high, the estimate being nonlinear in the far vanishing points)."""
    rng = np.random.default_rng(5)
    truth = orient_camera(_planes_with_lines(), principal_point="estimate", sigma=0.5)
    rows = []
    for _ in range(200):
        items = copy.deepcopy(_planes_with_lines())
        for item in items:
            item["image_points"] = item["image_points"] + rng.normal(0, 0.5, (4, 2))
            item["lines"] = {k: v + rng.normal(0, 0.5, v.shape) for k, v in item["lines"].items()}
        cam = orient_camera(items, principal_point="estimate", sigma=0.5).camera
        rows.append(np.r_[cam.focal_length, cam.principal_point])
    cov = truth.camera.covariance
    stated = np.sqrt(np.r_[cov["focal_length"], np.diag(cov["principal_point"])])
    np.testing.assert_allclose(np.std(np.array(rows), axis=0, ddof=1), stated, rtol=0.10)


# --- the JSON and the command line ----------------------------------------------------
def test_json_round_trip_and_the_example_file(capsys):
    res = orient_camera(axis_lines=_axis_lines(), principal_point="estimate", sigma=0.5)
    data = json.loads(json.dumps(res.to_json(), allow_nan=False))
    assert set(data["axis_vanishing_points"]) == {"x", "y", "z"}
    assert np.array(data["axis_vanishing_point_covariance"]["z"]).shape == (3, 3)
    assert len(data["axis_line_residuals"]["x"]) == 4
    back = CameraResult.from_json(data)
    np.testing.assert_allclose(back.axis_vanishing_points["y"], res.axis_vanishing_points["y"])
    assert main(["orient", str(EXAMPLES / "camera_axes.json")]) == 0
    out = json.loads(capsys.readouterr().out)
    example = json.loads((EXAMPLES / "camera_axes.json").read_text())
    truth = example["_truth"]
    assert out["camera"]["focal_length"] == pytest.approx(truth["focal_length"], rel=1e-9)
    np.testing.assert_allclose(out["camera"]["principal_point"], truth["principal_point"])
    np.testing.assert_allclose(
        out["camera"]["rotation_matrix"], truth["rotation_matrix"], rtol=0, atol=1e-9
    )
    assert orient_camera(**camera_problem_from_json(example)).datum == "axes"


def test_photo_frame_gives_the_same_camera():
    lines = _axis_lines()
    photo = {k: v - np.tile(PP, 2) for k, v in lines.items()}
    for v in photo.values():
        v[:, 1::2] *= -1.0
    res = orient_camera(axis_lines=photo, frame="photo", principal_point="estimate")
    _assert_camera(res, pp=np.zeros(2))


# --- bad input ----------------------------------------------------------------------------
def _refused(error, match, items=(), **kwargs):
    with pytest.raises(error, match=match) as info:
        orient_camera(list(items), **kwargs)
    assert "\n" not in str(info.value)


def test_refusals_are_one_sentence():
    lines = _axis_lines()
    _refused(
        InputError,
        r"axis_lines\.y: an axis needs at least 2 segments",
        axis_lines={"x": lines["x"], "y": lines["y"][:1], "z": lines["z"]},
        principal_point=PP,
    )
    _refused(InputError, r"one axis only \(z\)", axis_lines={"z": lines["z"]}, principal_point=PP)
    _refused(
        InputError,
        r'"estimate" needs three axes .* got x, z',
        axis_lines={"x": lines["x"], "z": lines["z"]},
        principal_point="estimate",
    )
    same = {"x": lines["x"], "y": lines["x"][::-1] + 0.0, "z": lines["z"]}
    _refused(
        DegenerateConfigurationError,
        "vanishing points of x and y coincide",
        axis_lines=same,
        principal_point=PP,
    )
    _refused(
        InputError,
        "axis_lines: unknown field 'w'",
        axis_lines={"w": lines["x"]},
        principal_point=PP,
    )
    _refused(
        InputError,
        r"axis_lines\.x\[1\]: contains NaN",
        principal_point=PP,
        axis_lines={"x": [[0, 0, 1, 1], [0, 0, float("nan"), 1]]},
    )
    _refused(InputError, "parallelograms: expected 1 to 64", principal_point=PP)


def test_parallel_image_lines_cannot_give_the_principal_point():
    """A camera looking along -Y with its axis horizontal: the X and Z lines stay parallel
    in the image (vanishing points at infinity)."""
    R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # photo frame -> object
    cam = FrameCamera(C_PX, np.array([1.5, -10.0, 1.2]), R)

    def seg(A, B):
        return np.concatenate(photo_to_pixel(cam.project(np.array([A, B], float)), PP))

    lines = {
        "x": [seg([0, 0, 0], [3, 0, 0]), seg([0, 0, 2], [3, 0, 2])],
        "y": [seg([0, 0, 0], [0, 3, 0]), seg([3, 0, 0], [3, 3, 0])],
        "z": [seg([0, 0, 0], [0, 0, 2]), seg([3, 0, 0], [3, 0, 2])],
    }
    _refused(
        DegenerateConfigurationError,
        "three finite vanishing points, but the lines of x",
        axis_lines=lines,
        principal_point="estimate",
    )
    _refused(
        DegenerateConfigurationError,
        "both vanishing points are \\(near\\) infinity",
        axis_lines={"x": lines["x"], "z": lines["z"]},
        principal_point=PP,
    )


def test_a_plane_that_contradicts_the_object_points_or_the_shape_is_refused():
    items = _plane_items()
    items[1]["object_points"] = [[0, 0, 0], [3, 0.2, 0], [3, 0, 2.5], [0, 0, 2.5]]
    _refused(
        InputError,
        r'parallelograms\[1\]\.plane: "xz" says P1 -> P2 is parallel to the '
        r"x axis, but the object_points of P1 and P2 differ in y \(0 and 0\.2\)",
        items,
        principal_point=PP,
    )
    items = _plane_items()
    items[1]["shape"] = {"angle_deg": 80}
    _refused(
        InputError,
        r"parallelograms\[1\]\.plane: .* 90 deg, but its shape says 80 deg",
        items,
        principal_point=PP,
    )
    items[1]["shape"], items[1]["plane"] = "rectangle", "zx"
    _refused(
        InputError,
        r"parallelograms\[1\]\.plane: unknown value 'zx'; valid choices are "
        "xy, xz, yz",
        items,
        principal_point=PP,
    )
    items = copy.deepcopy(_plane_items())
    _refused(
        InputError,
        r"parallelograms\[0\]\.frame: the camera fields",
        [{**items[0], "frame": "photo"}],
        principal_point=PP,
    )


def test_axis_lines_that_contradict_the_object_points_are_refused():
    items = _plane_items()
    items[0]["object_points"] = GROUND
    lines = _axis_lines()
    _refused(
        InputError,
        r"axis_lines\.x: its lines meet at a vanishing point 7\d\.\d deg from the x axis of "
        "the object points",
        items,
        axis_lines={"x": lines["y"], "y": lines["x"]},
        principal_point=PP,
    )
    # one axis of lines beside object points that fix the rotation: one more observation
    item = {"image_points": _px(GROUND), "object_points": GROUND}
    res = orient_camera([item], axis_lines={"x": lines["x"]}, principal_point=PP)
    _assert_camera(res)
    assert res.datum == "object_points"


def test_a_parallelogram_without_a_plane_among_axis_lines():
    """The axes come from the lines, the rectangle is placed in their frame (origin at its
    P1, |P1P2| = 1), its orientation found from the image."""
    lines = _axis_lines()
    item = {"image_points": _px(GROUND[[1, 2, 3, 0]]), "shape": "rectangle"}  # P1 -> P2: +Y
    res = orient_camera([item], axis_lines={"x": lines["x"], "z": lines["z"]}, principal_point=PP)
    _assert_camera(res)
    assert res.datum == "axes"
    model = np.asarray(res.parallelograms[0].model_points)
    sides = (model[1] - model[0]) @ R_TRUE.T, (model[3] - model[0]) @ R_TRUE.T
    np.testing.assert_allclose(sides[0] / np.linalg.norm(sides[0]), [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(sides[1] / np.linalg.norm(sides[1]), [-1, 0, 0], atol=1e-9)


def test_refine_false_gives_the_start_from_the_vanishing_points():
    res = orient_camera(axis_lines=_axis_lines(), principal_point="estimate", refine=False)
    _assert_camera(res)  # noise-free: the orthocentre start is the camera
    assert res.iterations == 0 and res.axis_vanishing_point_covariance["x"] is None


_COORD = st.one_of(
    st.floats(-2000, 2000), st.sampled_from([0.0, 1e-300, 1e300, -1e300, 1e12]), st.integers()
)


@settings(max_examples=80, deadline=None)
@given(
    segments=st.dictionaries(
        st.sampled_from("xyz"), st.lists(st.lists(_COORD, min_size=4, max_size=4), max_size=4)
    ),
    estimate=st.booleans(),
)
def test_any_axis_lines_give_a_finite_camera_or_one_sentence(segments, estimate):
    try:
        res = orient_camera(axis_lines=segments, principal_point="estimate" if estimate else PP)
    except PhotogeomError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    cam = res.camera
    assert np.isfinite(cam.focal_length) and np.isfinite(cam.rotation_matrix).all()
    assert np.isfinite(cam.principal_point).all()
    json.dumps(res.to_json(), allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), noise=st.sampled_from([1.0, 30.0, 300.0]))
def test_gross_errors_give_a_finite_camera_or_one_sentence(seed, noise):
    rng = np.random.default_rng(seed)
    lines = _noisy(_axis_lines(), noise, rng)
    try:
        res = orient_camera(axis_lines=lines, principal_point="estimate", sigma=0.5)
    except PhotogeomError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert np.isfinite(res.camera.focal_length) and res.camera.focal_length > 0
    assert np.isfinite(np.asarray(res.camera.covariance["principal_point"])).all()
    if noise >= 30.0:
        assert res.global_test.accepted is False  # the noise is far beyond the stated sigma


def test_a_yz_wall_and_the_ground():
    side = np.array([[0, 0, 0], [0, 3, 0], [0, 3, 2.5], [0, 0, 2.5]], float)  # plane x = 0
    items = [
        {"image_points": _px(side), "plane": "yz"},
        {"image_points": _px(GROUND), "plane": "xy"},
    ]
    res = orient_camera(items, principal_point="estimate")
    _assert_camera(res)  # the wall's P1 -> P2 along +Y, P1 -> P4 along +Z: X = Y x Z
    items[0]["known_distance"] = {"between": ["P1", "P4"], "value": 2.5}
    res = orient_camera(items, principal_point="estimate")
    np.testing.assert_allclose(res.camera.projection_centre, X0_TRUE, atol=1e-8)
    _refused(
        InputError,
        r'"estimate" needs three axes \(lines of x, y and z, or planes that show them\), got y, z',
        items[:1],
        principal_point="estimate",
    )


def test_the_photo_tools_measurement_is_solved_by_photogeom_orient(tmp_path, capsys):
    """The document of the photo tool (its saved file): axis lines, rectangles with
    planes, lines and a known distance, null fields and a comment key."""
    ground, panel = ground_segments(), panel_segments()
    truth = scene_truth()
    doc = {
        "frame": "pixel",
        "principal_point": "estimate",
        "focal_length": None,
        "sigma": 0.5,
        "axis_lines": {"x": panel["direction_1"], "y": [], "z": panel["direction_3"]},
        "parallelograms": [
            {
                "lines": ground,
                "shape": "rectangle",
                "plane": "xy",
                "known_distance": {"between": ["P1", "P2"], "value": 3.5},
            }
        ],
        "_photo": {"key": "scene", "name": "scene.png", "size": [900, 600]},
    }
    path = tmp_path / "measurement.json"
    path.write_text(json.dumps(doc))
    assert main(["orient", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["datum"] == "axes+known_distance"
    assert out["camera"]["focal_length"] == pytest.approx(truth.focal_length, rel=1e-9)
    np.testing.assert_allclose(out["camera"]["rotation_matrix"], truth.rotation, atol=1e-9)
    origin = np.array([0.5, -3.0, 0.0])  # the paving's P1
    np.testing.assert_allclose(out["camera"]["projection_centre"], truth.projection_centre - origin)
    assert set(out["axis_line_residuals"]) == {"x", "z"}
    doc["axis_lines"] = {"z": panel["direction_3"][:1]}
    path.write_text(json.dumps(doc))
    assert main(["orient", str(path)]) != 0
    err = capsys.readouterr().err
    assert "axis_lines.z: an axis needs at least 2 segments" in err and err.count("\n") == 1
