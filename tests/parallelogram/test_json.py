"""The JSON of the parallelogram method: the input (problem_from_json, validated as the
API is) and the output (OrientationResult.to_json / from_json)."""

import json

import cv2
import numpy as np
import pytest

from pg_cases import look_at, parallelogram
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera, exterior_from_opencv, photo_to_pixel
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.parallelogram import OrientationResult, problem_from_json

RTOL = 1e-9
PP = np.array([640.0, 480.0])
FACADE = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])  # 4 m x 3 m, Z = 0
CAM = FrameCamera(994.978, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
UV = photo_to_pixel(CAM.project(FACADE), PP)


def test_single_problem_output_json():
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


def test_problem_from_json_and_its_errors():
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
    kwargs = problem_from_json(data)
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
            problem_from_json(data | change)
    with pytest.raises(InputError, match="expected a JSON object"):
        problem_from_json([1, 2])


def _round_trip(res, index=None):
    out = json.loads(json.dumps(res.to_json(index), allow_nan=False))  # plain JSON only
    back = OrientationResult.from_json(out)
    assert back.shape == ()
    assert back.to_json() == out
    return out, back


@pytest.mark.parametrize("refine", [False, True])
def test_output_json_round_trip(refine):
    """to_json -> from_json -> to_json gives the same JSON: one problem with the
    exterior orientation, a batch row, a second image, and a failed row (nulls)."""
    kw = {"principal_point": PP, "focal_length": 994.978, "sigma": 0.5, "refine": refine}
    res = orient_parallelogram(UV, shape="rectangle", object_points=FACADE, **kw)
    _, back = _round_trip(res)
    np.testing.assert_array_equal(
        back.exterior_orientation.rotation_matrix, res.exterior_orientation.rotation_matrix
    )
    assert back.rectangularity.alpha == res.rectangularity.alpha
    assert bool(back.rectangularity.accepted) == bool(res.rectangularity.accepted)
    cam2 = FrameCamera(994.978, [5.0, -7.0, 3.5], matrix_from_opk(np.radians([70.0, 20.0, 2.0])))
    second = {"image_points": photo_to_pixel(cam2.project(FACADE), PP), "focal_length": 994.978}
    res2 = orient_parallelogram(UV, second_image=second, **kw)
    out2, back2 = _round_trip(res2)
    assert out2["relative_orientation"] is not None
    np.testing.assert_array_equal(
        back2.relative_orientation["base"], res2.relative_orientation.base
    )
    bad = np.stack([UV, UV[[0, 2, 1, 3]]])
    batch = orient_parallelogram(bad, errors="status", **kw)
    out3, back3 = _round_trip(batch, 1)
    assert out3["status"] == "degenerate" and out3["distances"] == [None] * 4
    assert np.all(np.isnan(back3.distances)) and str(back3.message) == batch.message[1]


def test_output_json_round_trip_of_the_second_solution():
    """A near-affine view: the refinement reports the other solution of the planar
    ambiguity, which survives the round trip (found is implied by its presence)."""
    rng = np.random.default_rng(103)
    R = matrix_from_opk(np.radians([30.0, 0.0, 10.0]))
    X0 = FACADE.mean(0) + 75.0 * R[:, 2]  # 75 m along the optical axis, 30 deg tilt
    photo = FrameCamera(2000.0, X0, R).project(FACADE) + rng.normal(0.0, 0.3, (4, 2))
    res = orient_parallelogram(
        photo, frame="photo", focal_length=2000.0, object_points=FACADE, sigma=0.3
    )
    out, back = _round_trip(res)
    assert "second_solution" in out
    assert bool(back.second_solution.found)
    assert set(back.second_solution) >= {"model_points", "residual_rms", "found"}


def test_from_json_refuses_what_is_not_a_result():
    with pytest.raises(InputError, match="expected a JSON object"):
        OrientationResult.from_json([1])
    with pytest.raises(InputError, match="missing field 'status'"):
        OrientationResult.from_json(
            {"distances": [1, 1, 1, 1]}
            | dict.fromkeys(
                (
                    "model_points",
                    "width_height_ratio",
                    "angle_deg",
                    "focal_length",
                    "focal_length_source",
                )
            )
        )


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("alpha", 2.0, "alpha: expected a number between 0 and 1, got 2.0"),
        (
            "shape",
            {"width_height_ratio": -1},
            "shape: width_height_ratio: expected a positive number, got -1",
        ),
        (
            "shape",
            "square",
            "shape: unknown value 'square'; valid choices are parallelogram, rectangle",
        ),
        (
            "shape",
            ["ratio", 1.5],
            'shape: expected one of parallelogram, rectangle, {"width_height_ratio": r}',
        ),
        ("refine", "yes", "refine: expected true or false, got 'yes'"),
        ("frame", "film", "frame: unknown value 'film'; valid choices are pixel, photo"),
        ("second_image", {"foo": 1}, "second_image: unknown field 'foo'"),
    ],
)
def test_api_and_json_validate_alike(field, value, message):
    """One check per value: the API and the JSON refuse it with the same message."""
    data = {"image_points": UV.tolist(), "principal_point": PP.tolist(), "focal_length": 994.978}
    with pytest.raises(InputError) as from_json:
        problem_from_json(data | {field: value})
    with pytest.raises(InputError) as from_api:
        orient_parallelogram(**(data | {field: value}))
    assert str(from_json.value) == str(from_api.value)
    assert message in str(from_api.value)


def test_comment_keys_are_ignored_in_the_api_and_the_json():
    cam2 = FrameCamera(994.978, [5.0, -7.0, 3.5], matrix_from_opk(np.radians([70.0, 20.0, 2.0])))
    second = {"image_points": photo_to_pixel(cam2.project(FACADE), PP).tolist(), "_note": "x"}
    second["focal_length"] = 994.978
    data = {"image_points": UV.tolist(), "principal_point": PP.tolist(), "focal_length": 994.978}
    kwargs = problem_from_json(data | {"second_image": second, "_note": "y"})
    a = orient_parallelogram(**kwargs)
    b = orient_parallelogram(**(data | {"second_image": second}))
    np.testing.assert_array_equal(a.relative_orientation.base, b.relative_orientation.base)


# --------------------------------------------------------------------------------------
# the two-fold planar ambiguity in the JSON, against OpenCV's IPPE + LM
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
