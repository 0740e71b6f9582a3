"""Fuzz tests: arbitrary quadrilaterals and JSON never give a traceback or a silent NaN."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.errors import InputError, PhotogeomError
from photogeom.parallelogram import problem_from_json
from photogeom.parallelogram._result import STATUS_CHOICES

coords = st.floats(-2000, 2000, allow_nan=False, allow_infinity=False)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    xy=arrays(np.float64, (6, 4, 2), elements=coords),
    shape=st.sampled_from(["parallelogram", "rectangle", {"width_height_ratio": 1.5}]),
    given_focal=st.booleans(),
)
def test_random_quadrilaterals_status_or_finite(xy, shape, given_focal):
    focal = 800.0 if (given_focal or shape == "parallelogram") else None
    res = orient_parallelogram(
        xy, frame="photo", focal_length=focal, shape=shape, errors="status", refine=False
    )
    ok = res.status == "ok"
    assert np.all(np.isfinite(res.distances[ok])) and np.all(np.isfinite(res.model_points[ok]))
    assert np.all(np.isfinite(res.focal_length[ok]) & (res.focal_length[ok] > 0))
    assert np.all(res.model_points[ok][..., 2] < 0)  # in front of the camera
    assert np.all(res.distances[ok][:, 0] == 1.0)
    assert np.all(np.isnan(res.distances[~ok]))
    assert all(m for m in res.message[~ok]) and not any(m for m in res.message[ok])
    for row in range(6):  # raise mode: the same rows fail, with a package exception
        try:
            orient_parallelogram(
                xy[row], frame="photo", focal_length=focal, shape=shape, refine=False
            )
            assert ok[row]
        except PhotogeomError as exc:
            assert not ok[row] and str(exc) == res.message[row]


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.text(max_size=5) | st.integers(),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=20,
)
FIELDS = ("image_points", "frame", "principal_point", "focal_length", "shape", "object_points")
fields = st.sampled_from([*FIELDS, "sigma", "alpha", "second_image", "refine", "other"])


@settings(max_examples=200, deadline=None)
@given(data=st.dictionaries(fields, json_values, max_size=6))
def test_problem_from_json_fails_only_with_input_errors(data):
    try:
        kwargs = problem_from_json(data)
    except PhotogeomError as exc:
        assert "\n" not in str(exc)
        return
    try:
        orient_parallelogram(**kwargs)
    except PhotogeomError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("bad", [None, 3, "x", [[1, 2]] * 3, [[], 0.0], [[1, 2], [3]] * 2])
def test_problem_from_json_rejects_non_objects_and_bad_points(bad):
    with pytest.raises(PhotogeomError):
        problem_from_json(bad if not isinstance(bad, list) else {"image_points": bad})


# --------------------------------------------------------------------------------------
# a batch of problems of every kind (issue 15, defect 1): one bad row never fails the batch
# --------------------------------------------------------------------------------------
GOOD = random_cases(np.random.default_rng(1515), 12, rectangle=True)
SPECIAL = [np.nan, np.inf, -np.inf, 1e300, -1e300, 1e-310, 5e-324, 0.0, -1.0, 1e-12, 1e12]
special = st.sampled_from(SPECIAL)
number = st.floats(-2000, 2000, allow_nan=False) | special
FUZZ = settings(
    max_examples=int(os.environ.get("PHOTOGEOM_FUZZ_EXAMPLES", 40)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@st.composite
def corners(draw):
    """The corners of one problem: a true view, scaled, perturbed, degenerate or random."""
    k = draw(st.integers(0, GOOD.photo_points.shape[0] - 1))
    kind = draw(st.sampled_from(["good", "scaled", "special", "line", "repeat", "random"]))
    with np.errstate(all="ignore"):  # inf * 0 while drawing is part of the game
        return k, _corners(draw, kind, GOOD.photo_points[k].copy())


def _corners(draw, kind, xy):
    if kind == "scaled":
        xy *= draw(st.sampled_from([1e-300, 1e-150, 1e-8, 1e8, 1e150, 1e300]))
    elif kind == "special":
        xy[draw(st.integers(0, 3)), draw(st.integers(0, 1))] = draw(special)
    elif kind == "line":
        xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]) * draw(number)
    elif kind == "repeat":
        xy[2] = xy[1]
    elif kind == "random":
        xy = np.array(draw(st.lists(number, min_size=8, max_size=8))).reshape(4, 2)
    return xy


@st.composite
def problems(draw):
    rows = draw(st.lists(corners(), min_size=1, max_size=5))
    idx = [k for k, _ in rows]
    kw = {
        "image_points": np.stack([xy for _, xy in rows]),
        "frame": "photo",
        "shape": draw(
            st.sampled_from(["parallelogram", "rectangle"])
            | st.builds(
                lambda r: {"width_height_ratio": r}, st.sampled_from([1.5, 0.75, 1e-300, 1e300])
            )
        ),
        "refine": draw(st.booleans()),
        "sigma": draw(st.sampled_from([1.0, 0.5, 1e-310, 1e-8])),
    }
    if draw(st.booleans()):  # pixel frame: the same problems shifted by a principal point
        kw["frame"], kw["principal_point"] = "pixel", [640.0, 480.0]
        with np.errstate(all="ignore"):
            kw["image_points"] = kw["image_points"] * [1.0, -1.0] + [640.0, 480.0]
    if kw["shape"] == "parallelogram" or draw(st.booleans()):
        c = GOOD.focal_length[idx] * draw(st.sampled_from([1.0, 1.0, 0.5, 1e-8, 1e8]))
        kw["focal_length"] = c
    if draw(st.booleans()):
        obj = GOOD.object_points[idx].copy()
        if draw(st.booleans()):
            obj[:, 3] = np.nan  # P4 unknown
        if draw(st.booleans()):
            obj[0, draw(st.integers(0, 3)), draw(st.integers(0, 2))] = draw(special)
        kw["object_points"] = obj
    return kw


def _same(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9, equal_nan=True)


@FUZZ
@given(kw=problems())
def test_a_batch_of_every_kind_gives_every_row_a_status(kw):
    try:
        res = orient_parallelogram(**kw, errors="status")
    except InputError:  # malformed input (inf object coordinates, a bad ratio, ...)
        return
    n = kw["image_points"].shape[0]
    assert res.status.shape == (n,)
    assert set(res.status.tolist()) <= set(STATUS_CHOICES)
    for i in range(n):
        one = {
            k: (v[i] if isinstance(v, np.ndarray) and v.ndim and k != "principal_point" else v)
            for k, v in kw.items()
        }
        if res.status[i] != "ok":
            assert res.message[i] and len(res.message[i]) <= 300
            with pytest.raises(PhotogeomError):
                orient_parallelogram(**one)
            continue
        single = orient_parallelogram(**one)
        assert np.isfinite(res.focal_length[i]) and np.all(np.isfinite(res.distances[i]))
        _same(single.focal_length, res.focal_length[i])
        _same(single.distances, res.distances[i])
        _same(single.model_points, res.model_points[i])
        _same(single.angle_deg, res.angle_deg[i])
