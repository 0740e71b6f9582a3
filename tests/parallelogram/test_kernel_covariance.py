"""The covariances of the default call (the compiled refinement's problems): each made when
first read (_kernel_covariance.KernelCovariances) from the 6 x 6 parameter covariance the
refinement keeps per problem, the same numbers as the numpy engine's output covariances,
NaN for failed rows, in the batch's leading shape, and pickled as a plain dict."""

import pickle

import numpy as np

from pg_cases import numpy_refined_from, random_cases
from photogeom import orient_parallelogram
from photogeom.parallelogram import _kernel_layout as kl
from photogeom.parallelogram import _kernel_refine as kr
from photogeom.parallelogram._kernel_covariance import KernelCovariances

SIGMA = 0.5


def _batch(seed, n):
    rng = np.random.default_rng(seed)
    case = random_cases(rng, n, rectangle=True, min_tilt_deg=20.0, max_tilt_deg=70.0)
    xy = case.photo_points + rng.normal(0.0, SIGMA, case.photo_points.shape)
    kw = {"frame": "photo", "focal_length": case.focal_length, "shape": "parallelogram"}
    return case, xy, kw | {"object_points": case.object_points, "sigma": SIGMA}


def test_covariances_are_made_when_first_read_and_equal_the_numpy_engine():
    case, xy, kw = _batch(41, 300)
    res = orient_parallelogram(xy, **kw)
    cov = res.covariance
    assert isinstance(cov, KernelCovariances) and cov.made() == []  # none written by the call
    assert list(cov) == list(kr.COVARIANCE_NAMES) and len(cov) == 6 and bool(cov)
    centre = cov["projection_centre"]
    assert cov.made() == ["projection_centre"] and cov["projection_centre"] is centre
    # the numpy engine from the direct solution the refinement starts from
    table = kl.run_kernel(xy, case.focal_length, np.full(len(xy), SIGMA), case.object_points).table
    ref = numpy_refined_from(case, xy, table, SIGMA)
    for name in kr.COVARIANCE_NAMES:
        a, b = cov[name].reshape(len(xy), -1), ref.covariance[name].reshape(len(xy), -1)
        scale = np.maximum(np.abs(b).max(axis=-1), 1e-300)
        tol = 1e-8 if name == "omega_phi_kappa_deg" else 1e-10  # as test_refine_kernel
        assert np.all(np.abs(a - b).max(axis=-1) <= tol * scale), name
    assert cov.made() == list(kr.COVARIANCE_NAMES)


def test_failed_rows_are_nan_and_the_batch_shape_is_kept():
    case, xy, kw = _batch(43, 60)
    xy = xy.copy()
    xy[7] = np.nan  # an invalid problem
    xy[11] = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]  # collinear corners
    kw |= {"focal_length": case.focal_length.reshape(3, 20)}
    kw |= {"object_points": case.object_points.reshape(3, 20, 4, 3)}
    res = orient_parallelogram(xy.reshape(3, 20, 4, 2), errors="status", **kw)
    assert res.status[0, 7] != "ok" and res.status[0, 11] != "ok"
    cov = res.covariance
    assert cov["model_points"].shape == (3, 20, 12, 12)
    assert cov["width_height_ratio"].shape == (3, 20)
    assert cov["omega_phi_kappa_deg"].shape == (3, 20, 3, 3)
    bad = res.status != "ok"
    for name in kr.COVARIANCE_NAMES:
        assert np.all(np.isnan(cov[name][bad])) and np.all(np.isfinite(cov[name][~bad]))
    np.testing.assert_array_equal(cov["width_height_ratio"][~bad], 0.0)  # the points fix it


def test_pickled_and_json_as_a_plain_mapping():
    _, xy, kw = _batch(47, 40)
    res = orient_parallelogram(xy, **kw)
    back = pickle.loads(pickle.dumps(res.covariance))
    assert type(back) is dict and list(back) == list(kr.COVARIANCE_NAMES)
    for name, value in back.items():
        np.testing.assert_array_equal(value, res.covariance[name])
    again = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(again.covariance["distances"], res.covariance["distances"])
    one = res.to_json(5)["covariance"]
    np.testing.assert_array_equal(one["model_points"], res.covariance["model_points"][5])
    assert repr(res.covariance).startswith("{'model_points': array(")


def test_single_problem_covariances_are_its_batch_row():
    _, xy, kw = _batch(53, 8)
    batch = orient_parallelogram(xy, **kw)
    one_kw = kw | {"focal_length": kw["focal_length"][3], "object_points": kw["object_points"][3]}
    one = orient_parallelogram(xy[3], **one_kw)
    assert list(one.covariance) == list(kr.COVARIANCE_NAMES)
    for name in kr.COVARIANCE_NAMES:
        assert one.covariance[name].shape == batch.covariance[name].shape[1:]
        np.testing.assert_array_equal(one.covariance[name], batch.covariance[name][3])


def test_all_made_at_once_equal_those_made_one_at_a_time():
    _, xy, kw = _batch(59, 100)
    together = orient_parallelogram(xy, **kw).covariance
    alone = orient_parallelogram(xy, **kw).covariance
    values = dict(together.items())  # items(): every value made in one pass over the rows
    assert together.made() == list(kr.COVARIANCE_NAMES)
    for count, name in enumerate(reversed(kr.COVARIANCE_NAMES), start=1):
        np.testing.assert_array_equal(alone[name], values[name])
        assert len(alone.made()) == count  # one made at a time, as read


def test_rows_refined_elsewhere_go_over_made_and_pending_values_alike():
    case, xy, _ = _batch(61, 30)
    sigma = np.full(len(xy), SIGMA)
    table = kl.run_kernel(xy, case.focal_length, sigma, case.object_points, test=True).table
    out = kr.run_refine(table, xy, case.focal_length, sigma, case.object_points)
    reference, cov = KernelCovariances(out.extra), KernelCovariances(out.extra)
    made = cov["distances"].copy()  # made before the rows come
    rows, values = np.array([2, 9]), np.full((2, 4, 4), 5.0)
    cov.assign("distances", rows, values)  # over a made value
    cov.assign("model_points", rows, np.full((2, 12, 12), 6.0))  # over a pending one
    made[rows] = values
    np.testing.assert_array_equal(cov["distances"], made)
    expected = reference["model_points"].copy()
    expected[rows] = 6.0
    np.testing.assert_array_equal(cov["model_points"], expected)
    shaped = cov.shaped((5, 6))
    assert shaped["model_points"].shape == (5, 6, 12, 12)
    np.testing.assert_array_equal(shaped["angle_deg"].reshape(30), reference["angle_deg"])


def test_a_row_for_the_numpy_engine_leaves_the_others_pending():
    """A row the numpy engine refines (an unknown object coordinate) is put over the
    kernel's rows without making every covariance of the batch (``in`` does not read)."""
    case, xy, kw = _batch(67, 50)
    obj = case.object_points.copy()
    obj[5, 2] = np.nan  # row 5 goes to the numpy engine
    res = orient_parallelogram(xy, **kw | {"object_points": obj})
    assert res.status[5] == "ok" and res.covariance.made() == []
    assert "model_points" in res.covariance and res.covariance.made() == []
    one = orient_parallelogram(
        xy[5], **kw | {"focal_length": kw["focal_length"][5], "object_points": obj[5]}
    )
    np.testing.assert_allclose(
        res.covariance["model_points"][5], one.covariance["model_points"], rtol=1e-10
    )
    assert res.covariance.made() == ["model_points"]


def test_a_batch_covariance_copies_and_merges_as_a_dict():
    _, xy, kw = _batch(71, 6)
    cov = orient_parallelogram(xy, **kw).covariance
    copied = cov.copy()
    assert type(copied) is dict and list(copied) == list(kr.COVARIANCE_NAMES)
    assert list(cov | {"extra": 1})[-1] == "extra" and type({"a": 1} | cov) is dict
    shaped = cov.shaped((2, 3))
    del shaped["angle_deg"]
    assert "angle_deg" not in list(shaped.shaped((6,))) and "angle_deg" in cov
