"""The fast paths of orient_parallelogram (photogeom.core._parallelogram_fast) against the
general functions of photogeom.core.parallelogram(_orientation): the same numbers."""

import numpy as np
import pytest

import photogeom.orient as orient_module
from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.core import _parallelogram_fast as fast
from photogeom.core.errors import DegenerateConfigurationError
from photogeom.core.parallelogram import (
    FOCAL_OK,
    angle_at_p1,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_length_from_rectangle,
    focal_rectangle_status,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
    width_height_ratio,
)
from photogeom.core.parallelogram_orientation import cayley_similarity, exterior_orientation
from photogeom.core.rotation import opk_from_matrix


def _noisy(seed, n, rectangle, noise=0.3):
    rng = np.random.default_rng(seed)
    case = random_cases(rng, n, rectangle=rectangle)
    return case, case.photo_points + rng.normal(0.0, noise, case.photo_points.shape)


def _general(xy, c, obj, shape, sigma):
    """The pipeline of orient_parallelogram written with the general functions."""
    t = rectangularity_test(xy, c, sigma=sigma)
    used = xy.copy()
    if shape == "rectangle":
        acc = t.accepted
        used[acc] = impose_rectangle(xy[acc], c[acc], sigma=sigma)[0]
    h = image_vectors(used, c)
    C = distance_ratios_volumetric(h)
    m = model_points(C, h)
    eo = exterior_orientation(m, obj)
    return t, distances_from_ratios(C, h), m, width_height_ratio(m), angle_at_p1(m), eo


@pytest.mark.parametrize("shape", ["rectangle", "parallelogram"])
def test_batch_fast_path_equals_the_general_functions(shape):
    case, xy = _noisy(7, 300, rectangle=shape == "rectangle")
    c = case.focal_length
    res = orient_parallelogram(
        xy, frame="photo", focal_length=c, shape=shape, object_points=case.object_points,
        sigma=0.3, refine=False,
    )  # fmt: skip
    t, dist, m, ratio, angle, eo = _general(xy, c, case.object_points, shape, 0.3)
    assert np.all(res.status == "ok")
    # relative 1e-12 on the test; the adjustment stops at 1e-12 of the coordinates, so the
    # outputs agree to about 1e-11 relative
    np.testing.assert_allclose(res.rectangularity["statistic"], t.statistic, rtol=1e-12)
    np.testing.assert_allclose(res.rectangularity["p_value"], t.p_value, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(res.distances, dist, rtol=1e-10)
    np.testing.assert_allclose(res.model_points, m, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.width_height_ratio, ratio, rtol=1e-10)
    np.testing.assert_allclose(np.radians(res.angle_deg), angle, rtol=1e-10)
    e = res.exterior_orientation
    np.testing.assert_allclose(e["rotation_matrix"], eo.rotation, atol=1e-10)  # unitless
    np.testing.assert_allclose(e["projection_centre"], eo.projection_centre, atol=1e-9)  # m
    np.testing.assert_allclose(e["scale"], eo.scale, rtol=1e-10)
    np.testing.assert_allclose(
        e["omega_phi_kappa_deg"], np.degrees(opk_from_matrix(eo.rotation)), atol=1e-8
    )  # degrees


def test_fast_path_does_not_call_the_general_functions(monkeypatch):
    """Good rows never reach the general stage functions (no bisection, no fallback)."""
    case, xy = _noisy(8, 50, rectangle=True)

    def boom(*args, **kwargs):
        raise AssertionError("general path used")

    for name in ("impose_rectangle", "exterior_orientation", "image_vectors"):
        monkeypatch.setattr(orient_module, name, boom)
    res = orient_parallelogram(
        xy, frame="photo", focal_length=case.focal_length, shape="rectangle",
        object_points=case.object_points, sigma=0.3, refine=False,
    )  # fmt: skip
    assert np.all(res.status == "ok")
    one = orient_parallelogram(
        xy[0], frame="photo", focal_length=case.focal_length[0], shape="rectangle",
        object_points=case.object_points[0], sigma=0.3, refine=False,
    )  # fmt: skip
    assert one.status == "ok"


@pytest.mark.parametrize("shape", ["rectangle", "parallelogram", {"width_height_ratio": 1.5}])
def test_single_problem_equals_its_row_of_the_batch(shape):
    """The scalar path (Python floats) gives the batch's numbers to 1e-12."""
    case, xy = _noisy(9, 20, rectangle=shape != "parallelogram")
    given = shape != {"width_height_ratio": 1.5}
    kw = {"frame": "photo", "shape": shape, "sigma": 0.3, "refine": False}
    obj = case.object_points[0]  # one set of object points: only the rows that fit it
    batch = orient_parallelogram(
        xy, focal_length=case.focal_length if given else None, object_points=obj,
        errors="status", **kw,
    )  # fmt: skip
    for i in range(8):
        fl = case.focal_length[i] if given else None
        if batch.status[i] != "ok":  # (a ratio of 1.5 does not fit every rectangle)
            with pytest.raises(DegenerateConfigurationError) as exc:
                orient_parallelogram(xy[i], focal_length=fl, object_points=obj, **kw)
            assert str(exc.value) == batch.message[i]
            continue
        one = orient_parallelogram(xy[i], focal_length=fl, object_points=obj, **kw)
        assert one.to_json().keys() == batch.to_json(i).keys()
        for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
            np.testing.assert_allclose(getattr(one, name), getattr(batch, name)[i], rtol=1e-12)
        for k, v in one.exterior_orientation.items():
            np.testing.assert_allclose(v, batch.exterior_orientation[k][i], rtol=1e-12, atol=1e-12)
        assert tuple(one.warnings[()]) == tuple(batch.warnings[i])


def test_kernels_scalar_equal_numpy():
    case, xy = _noisy(10, 30, rectangle=True)
    c = case.focal_length
    x = [np.ascontiguousarray(xy[:, i, 0]) for i in range(4)]
    y = [np.ascontiguousarray(xy[:, i, 1]) for i in range(4)]
    first = fast.cos_angle_gradient(x, y, c, fast.NUMPY)
    ax, ay, ok = fast.impose_rectangle_fast(x, y, c, first, fast.NUMPY)
    assert np.all(ok)
    np.testing.assert_allclose(
        np.stack([np.stack(ax, -1), np.stack(ay, -1)], -1),
        impose_rectangle(xy, c, sigma=0.3)[0],
        rtol=0,
        atol=1e-9,
    )  # photo units (pixels); both stop at 1e-12 of the largest coordinate
    for j in range(5):
        xs, ys = [float(v[j]) for v in x], [float(v[j]) for v in y]
        f1 = fast.cos_angle_gradient(xs, ys, float(c[j]), fast.SCALAR)
        assert f1[0] == pytest.approx(first[0][j], rel=1e-12, abs=1e-15)
        axs, ays, oks = fast.impose_rectangle_fast(xs, ys, float(c[j]), f1, fast.SCALAR)
        assert oks
        np.testing.assert_allclose(axs, [v[j] for v in ax], rtol=1e-12)
        np.testing.assert_allclose(ays, [v[j] for v in ay], rtol=1e-12)


def test_cayley_kernel_equals_cayley_similarity():
    case, xy = _noisy(11, 200, rectangle=False, noise=1.0)
    h = image_vectors(xy, case.focal_length)
    m = model_points(distance_ratios_volumetric(h), h)
    R, X0, lam, ok = fast.step2_complete(
        [[m[:, i, k] for k in range(3)] for i in range(4)],
        [[case.object_points[:, i, k] for k in range(3)] for i in range(4)],
        fast.NUMPY,
    )
    Rg, X0g, lg = cayley_similarity(m, case.object_points)
    assert np.all(ok)
    np.testing.assert_allclose(np.stack(R, -1).reshape(-1, 3, 3), Rg, atol=1e-11)
    np.testing.assert_allclose(np.stack(X0, -1), X0g, atol=1e-9)  # metres
    np.testing.assert_allclose(lam, lg, rtol=1e-12)


def test_near_perpendicular_views_get_a_status_per_row_without_bisection(monkeypatch):
    """Tilts of 0-3 degrees: many rows cannot give c; each gets its status and message,
    the stage runs once over the batch (the general path is never entered)."""
    rng = np.random.default_rng(12)
    case = random_cases(rng, 200, rectangle=True, min_tilt_deg=0.0, max_tilt_deg=3.0)
    xy = case.photo_points + rng.normal(0.0, 0.5, case.photo_points.shape)
    calls = []
    run = orient_module._Batch.run

    def counting(self, stage, idx):
        calls.append(idx.size)
        return run(self, stage, idx)

    monkeypatch.setattr(orient_module._Batch, "run", counting)
    res = orient_parallelogram(
        xy, frame="photo", focal_length=None, shape="rectangle", sigma=0.5, errors="status",
        refine=False,
    )  # fmt: skip
    assert all(size == 0 for size in calls)
    c, code = focal_rectangle_status(xy)
    bad = code != FOCAL_OK
    assert 0 < bad.sum() < 200
    assert np.array_equal(res.status != "ok", bad)
    assert np.all(np.isnan(res.focal_length[bad])) and np.all(np.isnan(c[bad]))
    for i in np.flatnonzero(bad)[:5]:
        with pytest.raises(DegenerateConfigurationError) as exc:
            focal_length_from_rectangle(xy[i])
        assert str(exc.value) == res.message[i]
    np.testing.assert_allclose(res.focal_length[~bad], c[~bad], rtol=1e-12)
