"""Scale from one known distance (_scale): the plane frame (origin P1, X along P1P2, Z the
normal towards the camera) of a facade that lies in it, the other corner pairs, and the
consistency check against given object points."""

import numpy as np
import pytest

from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk
from photogeom.errors import InputError
from photogeom.parallelogram import OrientationResult, problem_from_json

FACADE = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])  # already the plane frame
CAM = FrameCamera(1000.0, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
XY = CAM.project(FACADE)


@pytest.mark.parametrize(
    ("pair", "value"), [(["P1", "P2"], 4.0), (["P3", "P1"], 5.0), (["P2", "P3"], 3.0)]
)
@pytest.mark.parametrize("refine", [False, True])
def test_known_distance_gives_the_pose_in_the_plane_frame(pair, value, refine):
    known = {"between": pair, "value": value}
    kw = {"frame": "photo", "focal_length": 1000.0, "shape": "rectangle", "refine": refine}
    res = orient_parallelogram(XY, known_distance=known, **kw)
    np.testing.assert_allclose(res.object_points, FACADE, atol=1e-9)
    eo = res.exterior_orientation
    np.testing.assert_allclose(eo["projection_centre"], CAM.projection_centre, atol=1e-9)
    np.testing.assert_allclose(eo["rotation_matrix"], CAM.rotation_matrix, atol=1e-12)
    out = res.to_json()
    assert out["camera"]["projection_centre"] == pytest.approx(CAM.projection_centre.tolist())
    assert OrientationResult.from_json(out).to_json() == out


def test_known_distance_in_a_batch_of_random_cameras_is_their_distance():
    case = random_cases(np.random.default_rng(8), 50, rectangle=True)
    width = np.linalg.norm(case.object_points[:, 1] - case.object_points[:, 0], axis=-1)
    # one value for the batch: scale each problem's truth to it
    res = orient_parallelogram(
        case.photo_points,
        frame="photo",
        focal_length=case.focal_length,
        shape="rectangle",
        known_distance={"between": ["P1", "P2"], "value": 2.0},
        refine=False,
    )
    truth = np.linalg.norm(case.projection_centre - case.object_points[:, 0], axis=-1) * 2.0 / width
    np.testing.assert_allclose(
        np.linalg.norm(res.exterior_orientation["projection_centre"], axis=-1), truth, rtol=1e-9
    )
    assert np.all(res.exterior_orientation["projection_centre"][:, 2] > 0)  # camera side
    np.testing.assert_allclose(
        res.object_points[:, 1], np.c_[np.full(50, 2.0), np.zeros((50, 2))], atol=1e-9
    )


def test_known_distance_with_object_points_must_agree():
    kw = {"frame": "photo", "focal_length": 1000.0, "object_points": FACADE}
    ok = orient_parallelogram(XY, known_distance={"between": ["P1", "P3"], "value": 5.0}, **kw)
    assert ok.status == "ok" and ok.object_points is None
    with pytest.raises(
        InputError, match=r"known_distance: 4\.2 between P1 and P2, but the object points give 4;"
    ):
        orient_parallelogram(XY, known_distance={"between": ["P1", "P2"], "value": 4.2}, **kw)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"between": ["P1", "P1"], "value": 1}, "two different corners"),
        ({"between": ["P1", "P5"], "value": 1}, "two different corners"),
        (
            {"between": ["P1", "P2"], "value": -1},
            "known_distance.value: expected a positive number",
        ),
        ({"between": ["P1", "P2"]}, "known_distance: expected"),
    ],
)
def test_bad_known_distances(value, message):
    with pytest.raises(InputError, match=message):
        problem_from_json(
            {
                "image_points": XY.tolist(),
                "frame": "photo",
                "focal_length": 1000,
                "known_distance": value,
            }
        )
    with pytest.raises(InputError, match=message):
        orient_parallelogram(XY, frame="photo", focal_length=1000.0, known_distance=value)
