"""The one-problem path (``_single``, ``_fast_path``, ``_single_result``): the same results
as the stages of the general path and as a batch of one, the same refusals, a result whose
fields are made on first access but behaves as any other, and OpenCV's pose."""

import copy
import dataclasses
import pickle
import threading

import cv2
import numpy as np
import pytest

from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.errors import PhotogeomError
from photogeom.parallelogram import OrientationResult
from photogeom.parallelogram import _orient as orient_module
from photogeom.parallelogram._single import single_problem

PP = np.array([640.0, 480.0])
N_RANDOM = 1000


def _general(monkeypatch):
    """orient_parallelogram without the single path (the stages of _orient)."""
    monkeypatch.setattr(orient_module, "solve_single", lambda one: None)


def _close(a, b, where=""):
    """Output JSON ``a`` equal to ``b``: the same keys, types and texts, numbers to 1e-12
    (relative, absolute below 1)."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and list(a) == list(b), where
        for k in b:
            _close(a[k], b[k], f"{where}.{k}")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{where}[{i}]")
    elif isinstance(b, float) and isinstance(a, float):
        assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), (where, a, b)
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def _random_problems(seed, n):
    """n single problems of every kind the single path takes and some it hands on: pixel
    and photo frames, rectangles and parallelograms, refined or not, whole, partial or no
    object points, lists or arrays, other alphas and sigmas."""
    rng = np.random.default_rng(seed)
    rect, para = random_cases(rng, n, rectangle=True), random_cases(rng, n)
    problems = []
    for i in range(n):
        case = rect if i % 3 else para
        xy = case.photo_points[i] + rng.normal(0.0, 0.5, (4, 2))
        kw = {
            "focal_length": float(case.focal_length[i]),
            "sigma": float(rng.choice([0.3, 0.5, 1.0])),
            "shape": ("rectangle", "parallelogram")[i % 2],
            "refine": i % 4 < 2,
            "alpha": 0.2 if i % 13 == 0 else 0.05,
        }
        points = xy
        if i % 5:
            points = np.stack([xy[:, 0] + PP[0], PP[1] - xy[:, 1]], axis=-1)
            kw["principal_point"] = PP.tolist() if i % 10 == 1 else PP
        else:
            kw["frame"] = "photo"
        obj = case.object_points[i].copy()
        if i % 7 == 5:
            obj[3, 1:] = np.nan  # partly known: the general step 2
        if i % 7 != 6:
            kw["object_points"] = obj
        problems.append((points.tolist() if i % 11 == 0 else points, kw))
    return problems


def _solve(points, kw):
    try:
        return orient_parallelogram(points, **kw).to_json()
    except PhotogeomError as exc:
        return f"{type(exc).__name__}: {exc}"


def test_random_problems_equal_the_general_path_and_a_batch_of_one(monkeypatch):
    problems = _random_problems(13, N_RANDOM)
    single = [_solve(points, kw) for points, kw in problems]
    assert sum(isinstance(s, dict) for s in single) == N_RANDOM  # every one solved
    assert sum("covariance" in s and s["covariance"] != {} for s in single) > N_RANDOM // 3
    assert sum(s["exterior_orientation"] is not None for s in single) > N_RANDOM // 2
    for (points, kw), one in zip(problems, single, strict=True):
        batch = orient_parallelogram(np.asarray(points)[None], **kw).to_json(0)
        _close(one, batch, "batch")
    _general(monkeypatch)
    for (points, kw), one in zip(problems, single, strict=True):
        _close(one, _solve(points, kw), "general")


def _refusal(points, **kw):
    base = {"frame": "photo", "focal_length": 1000.0, "shape": "rectangle", "refine": False}
    return _solve(points, base | kw)


XY = np.array([[-80.0, -60.0], [90.0, -50.0], [70.0, 70.0], [-60.0, 50.0]])
OBJ = np.array([[0.0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
NAN_XY = XY.copy()
NAN_XY[2, 1] = np.nan
INF_OBJ = OBJ.copy()
INF_OBJ[1, 0] = np.inf
NAN_OBJ = OBJ.copy()
NAN_OBJ[3, 2] = np.nan
BAD = [
    ({"points": NAN_XY}, "image_points: contains NaN or inf"),
    ({"points": [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]}, "DegenerateConfiguration"),
    ({"points": XY[:3]}, "image_points: expected an array of shape"),
    ({"points": [["a", "b"]] * 4}, "image_points: expected numbers"),
    ({"frame": "pixel"}, "principal_point: required"),
    ({"frame": "pixel", "principal_point": [np.inf, 0.0]}, "principal_point: contains NaN"),
    ({"principal_point": [1.0, 2.0, 3.0]}, "principal_point: expected an array of shape"),
    ({"frame": "camera"}, "frame: unknown value 'camera'"),
    ({"focal_length": -5.0}, "focal_length: must be positive"),
    ({"focal_length": float("nan")}, "focal_length: contains NaN"),
    ({"sigma": 0.0}, "sigma: must be positive"),
    ({"alpha": 1.5}, "alpha: expected a number between 0 and 1"),
    ({"refine": np.bool_(True)}, "refine: expected true or false"),
    ({"errors": "warn"}, "errors: unknown value 'warn'"),
    ({"shape": "square"}, "shape: unknown value 'square'"),
    ({"object_points": INF_OBJ}, "object_points: contains inf"),
    ({"object_points": OBJ[:3]}, "object_points: expected an array of shape"),
    ({"refine": True}, None),  # refined without object points: the general path
    ({"object_points": NAN_OBJ, "refine": True}, None),  # partly known: the general path
    ({"object_points": NAN_OBJ}, None),
    ({"focal_length": 1000}, None),  # an int: parsed, then the single path
    ({"alpha": np.float64(0.1)}, None),
    ({"shape": {"width_height_ratio": 4 / 3}}, None),
    ({"second_image": {}}, None),
]


@pytest.mark.parametrize(("change", "expected"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_refusals_and_the_problems_handed_on_are_those_of_the_general_path(
    monkeypatch, change, expected
):
    change = dict(change)
    points = change.pop("points", XY)
    fast = _refusal(points, **change)
    if expected is None:
        assert isinstance(fast, dict), fast
    else:
        assert isinstance(fast, str) and expected in fast, fast
    _general(monkeypatch)
    slow = _refusal(points, **change)
    if isinstance(slow, dict):
        _close(fast, slow)
    else:
        assert fast == slow


def test_a_plain_problem_goes_the_single_path_and_the_rest_does_not():
    plain = (XY, "photo", None, 1000.0, "rectangle", OBJ, 0.5, 0.05, None, True, "raise")
    assert single_problem(*plain) is not None
    for position, value in [(3, 1000), (6, np.array(0.5)), (8, {}), (9, 1), (10, b"raise")]:
        args = list(plain)
        args[position] = value
        assert single_problem(*args) is None, (position, value)
    assert single_problem(*plain, images=[]) is None


def _one(**kw):
    base = {"frame": "photo", "focal_length": 1000.0, "shape": "rectangle", "sigma": 0.5}
    return orient_parallelogram(XY * 3.0, **(base | {"object_points": OBJ} | kw))


def test_the_result_made_on_first_access_behaves_as_any_other():
    res = _one()
    assert type(res) is OrientationResult
    assert "camera" not in vars(res) and "covariance" not in vars(res)  # not made until read
    eo = res.exterior_orientation
    assert res.camera is res.camera and res.camera["rotation_matrix"] is eo.rotation_matrix
    assert res.covariance is res.covariance and set(res.covariance) >= {"projection_centre"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.distances = None  # type: ignore[misc]
    out = _one().to_json()
    assert res.to_json() == out
    assert OrientationResult.from_json(out).to_json() == out
    for other in (pickle.loads(pickle.dumps(_one())), copy.deepcopy(_one()), copy.copy(_one())):
        assert type(other) is OrientationResult and other.to_json() == out
    replaced = dataclasses.replace(_one(), focal_length_source="rectangle")
    assert replaced.to_json() == out | {"focal_length_source": "rectangle"}
    assert "_pending" not in vars(replaced)  # every field given to __init__
    text = repr(_one())
    assert text.startswith("OrientationResult(distances=array([") and "camera=PoseCamera({" in text
    assert all(hasattr(res, f.name) for f in dataclasses.fields(res))
    assert OrientationResult.second_solution is None  # a default, read on the class
    with pytest.raises(AttributeError):
        _ = OrientationResult.distances


def test_results_own_their_rows():
    """The kernel's rows are each result's own (only the codes are per-thread scratch)."""
    first = _one(refine=False)
    before = first.to_json()
    second = orient_parallelogram(
        XY[::-1] * 2.0, frame="photo", focal_length=800.0, object_points=OBJ, refine=False
    )
    assert second.to_json() != before and first.to_json() == before


def test_threads_get_the_results_of_one_thread():
    problems = [p for p in _random_problems(5, 64) if isinstance(p[0], np.ndarray)]
    expected = [_solve(points, kw) for points, kw in problems]
    got: dict[int, list] = {}

    def work(k):
        got[k] = [_solve(points, kw) for points, kw in problems[k::4]]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(4):
        assert got[k] == expected[k::4]


def test_the_pose_is_opencvs_ippe_on_exact_corners():
    """Exact projections: R and X0 of the single path equal OpenCV's solvePnP(IPPE) (its R_cv
    = D R^T, t_cv = -D R^T X0 with D = diag(1, -1, -1)) to 1e-9."""
    rng = np.random.default_rng(3)
    case = random_cases(rng, 20, rectangle=True)
    D = np.diag([1.0, -1.0, -1.0])
    for i in range(20):
        xy, c, obj = case.photo_points[i], float(case.focal_length[i]), case.object_points[i]
        res = orient_parallelogram(xy, frame="photo", focal_length=c, object_points=obj)
        K = np.array([[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, 1.0]])
        ok, rvec, tvec = cv2.solvePnP(obj, xy * [1.0, -1.0], K, None, flags=cv2.SOLVEPNP_IPPE)
        assert ok
        R_cv = cv2.Rodrigues(rvec)[0]
        R, X0 = res.exterior_orientation.rotation_matrix, res.exterior_orientation.projection_centre
        np.testing.assert_allclose(D @ R.T, R_cv, atol=1e-9)
        np.testing.assert_allclose(-D @ R.T @ X0, tvec.ravel(), atol=1e-9 * np.linalg.norm(X0))
