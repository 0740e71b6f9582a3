"""The single-parallelogram solution from measured lines (_shape_lines): sides instead of
corners, further lines refining the vanishing points in one adjustment with the corners;
noise-free, corners, sides and lines give the same answers; residuals per segment; the
vanishing points against OpenCV's line fits; a batch of sides; lines in a batch refused."""

import cv2
import numpy as np
import pytest

from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.parallelogram import OrientationResult, problem_from_json

FACADE = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])
PP = np.array([640.0, 480.0])
CAM = FrameCamera(1000.0, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
UV = photo_to_pixel(CAM.project(FACADE), PP)


def _segment(a, b, t0, t1):
    ends = np.stack([a + t0 * (b - a), a + t1 * (b - a)])
    return photo_to_pixel(CAM.project(ends), PP).reshape(4)


SIDES = np.array([_segment(FACADE[k], FACADE[(k + 1) % 4], 0.2, 0.8) for k in range(4)])
LINES = {
    "direction_1": [
        _segment(np.array([0, y, 0.0]), np.array([4, y, 0.0]), 0.1, 0.7) for y in (0.7, 1.5, 2.2)
    ],
    "direction_2": [
        _segment(np.array([x, 0, 0.0]), np.array([x, 3, 0.0]), 0.3, 0.9) for x in (1.0, 2.5)
    ],
}


@pytest.mark.parametrize(
    "shape_and_points",
    [
        {"shape": "rectangle"},
        {"shape": "rectangle", "object_points": FACADE},
        {"shape": "parallelogram", "focal_length": 1000.0, "object_points": FACADE},
        {"shape": {"angle_deg": 90, "width_height_ratio": 4 / 3}},
    ],
)
def test_noise_free_corners_sides_and_lines_give_the_same_answers(shape_and_points):
    kw = {"principal_point": PP, **shape_and_points}
    results = [
        orient_parallelogram(UV, **kw),
        orient_parallelogram(sides=SIDES, **kw),
        orient_parallelogram(UV, lines=LINES, **kw),
        orient_parallelogram(sides=SIDES, lines=LINES, **kw),
    ]
    first = results[0]
    assert first.focal_length == pytest.approx(1000.0, rel=1e-9)
    for res in results[1:]:
        assert res.status == "ok"
        assert res.focal_length == pytest.approx(first.focal_length, rel=1e-9)
        np.testing.assert_allclose(res.model_points, first.model_points, atol=1e-9)
        if first.exterior_orientation is not None:
            eo, eo1 = res.exterior_orientation, first.exterior_orientation
            np.testing.assert_allclose(eo["projection_centre"], eo1["projection_centre"], atol=1e-9)
            np.testing.assert_allclose(eo["rotation_matrix"], eo1["rotation_matrix"], atol=1e-9)
        for values in (res.line_residuals or {}).values():
            assert np.all(np.abs(values) < 1e-8)


def _opencv_vanishing_point(segments):
    """Independent: the least-squares intersection of the lines OpenCV fits to each segment."""
    A, b = [], []
    for s in segments:
        vx, vy, x0, y0 = cv2.fitLine(
            np.float32(s.reshape(2, 2)), cv2.DIST_L2, 0, 0.01, 0.01
        ).ravel()
        n = np.array([-vy, vx], dtype=float)
        A.append(n)
        b.append(n @ [x0, y0])
    return np.linalg.lstsq(np.array(A), np.array(b), rcond=None)[0]


def test_vanishing_points_are_those_of_every_line_and_residuals_show_a_bad_one():
    res = orient_parallelogram(
        UV, principal_point=PP, focal_length=1000.0, lines=LINES, refine=False
    )
    vp = res.vanishing_points
    assert vp.shape == (2, 3)
    np.testing.assert_allclose(np.linalg.norm(vp, axis=-1), 1.0, rtol=1e-12)
    segments = np.r_[SIDES[[0, 2]], LINES["direction_1"]]
    point = vp[0, :2] / vp[0, 2]
    cv = _opencv_vanishing_point(segments)  # float32 inside OpenCV: to 1e-4 of its distance
    assert np.linalg.norm(point - cv) < 1e-4 * np.linalg.norm(cv)
    h = np.c_[segments.reshape(-1, 2), np.ones(2 * len(segments))].reshape(-1, 2, 3)
    lines = np.cross(h[:, 0], h[:, 1])
    for other in lines[1:]:  # every pair of the lines meets there (float64)
        v = np.cross(lines[0], other)
        np.testing.assert_allclose(v[:2] / v[2], point, rtol=1e-9)
    bad = {
        **LINES,
        "direction_1": [*LINES["direction_1"][:2], LINES["direction_1"][2] + [0, 0, 0, 6.0]],
    }
    res = orient_parallelogram(
        UV, principal_point=PP, focal_length=1000.0, lines=bad, sigma=0.5, refine=False
    )
    r = np.abs(res.line_residuals["direction_1"]).max(axis=-1)
    assert np.argmax(r) == 2 and r[2] > 1.0 > r[:2].max()
    assert not bool(res.shape_test.accepted)


def test_sides_batch_and_lines_only_for_one_problem():
    sides = np.stack([SIDES, SIDES + 0.1])
    res = orient_parallelogram(sides=sides, principal_point=PP, shape="rectangle", refine=False)
    assert res.shape == (2,) and np.all(res.status == "ok")
    with pytest.raises(InputError, match="lines: for one problem only"):
        orient_parallelogram(sides=sides, principal_point=PP, shape="rectangle", lines=LINES)
    with pytest.raises(InputError, match="not both"):
        orient_parallelogram(UV, sides=SIDES, principal_point=PP, shape="rectangle")
    with pytest.raises(InputError, match=r"lines.direction_1\[1\]: the segment has zero length"):
        orient_parallelogram(
            UV,
            principal_point=PP,
            shape="rectangle",
            lines={"direction_1": [[0, 0, 1, 1], [3, 3, 3, 3]]},
        )


def test_lines_and_sides_in_json_and_back():
    data = {
        "sides": SIDES.tolist(),
        "principal_point": PP.tolist(),
        "shape": "rectangle",
        "object_points": FACADE.tolist(),
        "lines": {k: np.array(v).tolist() for k, v in LINES.items()},
    }
    res = orient_parallelogram(**problem_from_json(data))
    out = res.to_json()
    assert set(out["line_residuals"]) == {"sides", "direction_1", "direction_2"}
    assert len(out["vanishing_points"]) == 2
    assert {"vanishing_point_1", "vanishing_point_2"} <= set(out["covariance"])
    assert OrientationResult.from_json(out).to_json() == out
    with pytest.raises(InputError, match="lines: unknown field 'direction_3'"):
        problem_from_json(data | {"lines": {"direction_3": []}})
    with pytest.raises(InputError, match=r"sides: expected an array of shape \(4, 4\)"):
        problem_from_json(data | {"sides": SIDES[:3].tolist()})


def test_lines_alone_give_focal_length_rotation_and_vanishing_points():
    res = orient_parallelogram(principal_point=PP, lines=LINES, shape="rectangle")
    assert res.focal_length_source == "vanishing_points"
    assert res.focal_length == pytest.approx(1000.0, rel=1e-9)
    np.testing.assert_allclose(res.camera["rotation_matrix"], CAM.rotation_matrix, atol=1e-9)
    assert np.all(np.isnan(res.distances)) and res.angle_deg == pytest.approx(90.0)
    with_corners = orient_parallelogram(UV, principal_point=PP, focal_length=1000.0, lines=LINES)
    np.testing.assert_allclose(res.vanishing_points, with_corners.vanishing_points, atol=1e-9)
    out = res.to_json()
    assert OrientationResult.from_json(out).to_json() == out
    with pytest.raises(InputError, match="at least 2 segments per direction"):
        orient_parallelogram(
            principal_point=PP,
            lines={**LINES, "direction_2": LINES["direction_2"][:1]},
            shape="rectangle",
        )
    with pytest.raises(InputError, match="a right angle or a known angle"):
        orient_parallelogram(principal_point=PP, lines=LINES, shape={"width_height_ratio": 1.3})


def test_stated_sigmas_from_lines_alone_match_monte_carlo():
    """200 noisy sets of lines (0.05 px: the far vanishing point of direction 1 makes c
    nonlinear in the endpoints beyond that): the scatter of c and of the rotation angles within
    10 % of the stated first-order standard deviations."""
    rng = np.random.default_rng(5)
    stated = orient_parallelogram(principal_point=PP, lines=LINES, shape="rectangle", sigma=0.05)
    c, opk = [], []
    for _ in range(200):
        noisy = {k: np.array(v) + rng.normal(0.0, 0.05, np.shape(v)) for k, v in LINES.items()}
        r = orient_parallelogram(
            principal_point=PP, lines=noisy, shape="rectangle", sigma=0.05, refine=False
        )
        c.append(float(r.focal_length))
        opk.append(r.camera["omega_phi_kappa_deg"])
    assert np.std(c) == pytest.approx(np.sqrt(stated.covariance["focal_length"]), rel=0.10)
    np.testing.assert_allclose(
        np.std(opk, axis=0), np.sqrt(np.diag(stated.covariance["omega_phi_kappa_deg"])), rtol=0.10
    )
