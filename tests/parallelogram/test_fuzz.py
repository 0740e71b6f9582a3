"""Fuzz tests: arbitrary quadrilaterals and JSON never give a traceback or a silent NaN."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from photogeom import orient_parallelogram
from photogeom.errors import PhotogeomError
from photogeom.parallelogram import problem_from_json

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
