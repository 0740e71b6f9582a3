"""The compiled direct solution of orient_parallelogram (photogeom.parallelogram._direct, from
src/photogeom/parallelogram/_direct.c) against the general functions of
photogeom.parallelogram._step1(_orientation): the same numbers, the same verdicts."""

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import photogeom.parallelogram._batch as batch_module
import photogeom.parallelogram._kernel_layout as kernel_layout
import photogeom.parallelogram._orient as orient_module
from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE, quadrilateral_status
from photogeom.core.rotation import opk_from_matrix
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram import (
    _direct,
    angle_at_p1,
    cayley_similarity,
    distance_ratios_volumetric,
    distances_from_ratios,
    exterior_orientation,
    focal_length_from_rectangle,
    focal_rectangle_status,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
    width_height_ratio,
)
from photogeom.parallelogram._step1 import FOCAL_OK  # the status code has no public name


def _noisy(state, n, rectangle, noise=0.3):
    rng = np.random.default_rng(state)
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
        xy,
        frame="photo",
        focal_length=c,
        shape=shape,
        object_points=case.object_points,
        sigma=0.3,
        refine=False,
    )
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
    np.testing.assert_allclose(e["rotation_matrix"], eo.rotation_matrix, atol=1e-10)  # unitless
    np.testing.assert_allclose(e["projection_centre"], eo.projection_centre, atol=1e-9)  # m
    np.testing.assert_allclose(e["scale"], eo.scale, rtol=1e-10)
    np.testing.assert_allclose(
        e["omega_phi_kappa_deg"], np.degrees(opk_from_matrix(eo.rotation_matrix)), atol=1e-8
    )  # degrees


def test_fast_path_does_not_call_the_general_functions(monkeypatch):
    """Good rows never reach the general stage functions (no bisection, no fallback)."""
    case, xy = _noisy(8, 50, rectangle=True)

    def boom(*args, **kwargs):
        raise AssertionError("general path used")

    for name in ("impose_rectangle", "exterior_orientation", "image_vectors"):
        monkeypatch.setattr(orient_module, name, boom)
    res = orient_parallelogram(
        xy,
        frame="photo",
        focal_length=case.focal_length,
        shape="rectangle",
        object_points=case.object_points,
        sigma=0.3,
        refine=False,
    )
    assert np.all(res.status == "ok")
    one = orient_parallelogram(
        xy[0],
        frame="photo",
        focal_length=case.focal_length[0],
        shape="rectangle",
        object_points=case.object_points[0],
        sigma=0.3,
        refine=False,
    )
    assert one.status == "ok"


@pytest.mark.parametrize("shape", ["rectangle", "parallelogram", {"width_height_ratio": 1.5}])
def test_single_problem_equals_its_row_of_the_batch(shape):
    """The single-problem path (one kernel call, no batch machinery) gives the batch's
    numbers to 1e-12."""
    case, xy = _noisy(9, 20, rectangle=shape != "parallelogram")
    given = shape != {"width_height_ratio": 1.5}
    kw = {"frame": "photo", "shape": shape, "sigma": 0.3, "refine": False}
    obj = case.object_points[0]  # one set of object points: only the rows that fit it
    batch = orient_parallelogram(
        xy,
        focal_length=case.focal_length if given else None,
        object_points=obj,
        errors="status",
        **kw,
    )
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


def _solve(xy, c, sigma=0.3, obj=None, *, validate_only=False, test=True, impose=False):
    """One call of the kernel on xy (n, 4, 2): (table, codes, adjusted)."""
    n = len(xy)
    out, codes, adjusted = np.empty((n, _direct.N_OUT)), np.empty(n, np.int8), np.empty((n, 8))
    stride = 0 if obj is None or obj.size == 12 else 12
    _direct.solve(
        np.ascontiguousarray(xy, dtype=float),
        np.ascontiguousarray(np.broadcast_to(c, (n,))),
        np.full(n, float(sigma)),
        None if obj is None else np.ascontiguousarray(obj, dtype=float),
        stride,
        validate_only,
        test,
        impose,
        0.05,
        COLLINEAR_TOLERANCE,
        out,
        codes,
        adjusted,
    )
    return out, codes, adjusted.reshape(n, 4, 2)


def test_kernel_adjustment_equals_impose_rectangle():
    case, xy = _noisy(10, 300, rectangle=True)
    c = case.focal_length
    out, codes, adjusted = _solve(xy, c, impose=True)
    acc = out[:, _direct.OUT_P_VALUE] >= 0.05  # the test's acceptance (alpha 0.05)
    assert np.all(codes == _direct.CODE_OK) and 250 < acc.sum() < 300
    np.testing.assert_array_equal(out[:, _direct.OUT_IMPOSED] == 1.0, acc)
    np.testing.assert_allclose(
        adjusted[acc], impose_rectangle(xy[acc], c[acc], sigma=0.3)[0], rtol=0, atol=1e-9
    )  # photo units (pixels); both stop at 1e-12 of the largest coordinate
    np.testing.assert_array_equal(adjusted[~acc], xy[~acc])  # rejected: not adjusted
    np.testing.assert_allclose(np.radians(out[acc, _direct.OUT_ANGLE_DEG]), np.pi / 2, atol=1e-10)


def test_cayley_kernel_equals_cayley_similarity():
    case, xy = _noisy(11, 200, rectangle=False, noise=1.0)
    h = image_vectors(xy, case.focal_length)
    m = model_points(distance_ratios_volumetric(h), h)
    for obj in (case.object_points, case.object_points[0]):  # one set each, one for all
        out, codes, _ = _solve(xy, case.focal_length, obj=obj)
        assert np.all(codes == _direct.CODE_OK)
        rows = slice(None) if obj.ndim == 3 else slice(0, 1)  # the rows that fit the points
        Rg, X0g, lg = cayley_similarity(m[rows], np.broadcast_to(obj, (len(xy), 4, 3))[rows])
        R = out[rows, _direct.OUT_ROTATION : _direct.OUT_ROTATION + 9].reshape(-1, 3, 3)
        np.testing.assert_allclose(R, Rg, atol=1e-11)
        X0 = out[rows, _direct.OUT_CENTRE : _direct.OUT_CENTRE + 3]
        np.testing.assert_allclose(X0, X0g, atol=1e-9)  # metres
        np.testing.assert_allclose(out[rows, _direct.OUT_SCALE], lg, rtol=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False), min_size=8, max_size=8),
    st.sampled_from([0, 1, 2, 3]),
)
def test_kernel_classifies_quadrilaterals_as_the_general_classifier(coords, squash):
    """Random quadrilaterals, some squashed towards a line: the kernel's verdict (good /
    bad) is quadrilateral_status's, so every refused row gets the general message."""
    xy = np.array(coords).reshape(1, 4, 2)
    if squash:  # move corner `squash` onto (near) the line of two others
        a, b = xy[0, (squash + 1) % 4], xy[0, (squash + 2) % 4]
        xy[0, squash] = a + 0.37 * (b - a) + 1e-7 * squash * (b - a)[::-1]
    _, codes, _ = _solve(xy, 1000.0, validate_only=True)
    status, _ = quadrilateral_status(xy)
    assert (codes[0] == _direct.CODE_QUADRILATERAL) == (status[0] != 0)


def test_kernel_codes_name_the_stage_that_failed():
    case, xy = _noisy(13, 4, rectangle=False)
    bad = xy.copy()
    bad[0, 2, 0] = np.nan  # not finite
    bad[1, 2] = bad[1, 0] + 0.5 * (bad[1, 1] - bad[1, 0])  # P3 on the line P1 P2
    bad[2, [1, 2]] = bad[2, [2, 1]]  # self-intersecting
    _, codes, adjusted = _solve(bad, case.focal_length)
    assert codes.tolist() == [
        _direct.CODE_NOT_FINITE,
        _direct.CODE_QUADRILATERAL,
        _direct.CODE_QUADRILATERAL,
        _direct.CODE_OK,
    ]
    assert np.all(np.isnan(adjusted[:3])) and np.array_equal(adjusted[3], bad[3])
    flat = np.repeat(case.object_points[:1], 4, axis=0)
    flat[:, :, 1] = 0.0  # the object points on one line: step 2 refuses
    _, codes, _ = _solve(xy, case.focal_length, obj=flat)
    assert np.all(codes == _direct.CODE_STEP2)


def test_kernel_refuses_buffers_of_the_wrong_size():
    xy = np.zeros((3, 8))
    out, codes = np.empty((3, _direct.N_OUT)), np.empty(3, np.int8)
    args = (np.ones(3), np.ones(3), None, 0, False, True, False, 0.05, 1e-9)
    with pytest.raises(ValueError, match="xy must hold 24 items"):
        _direct.solve(np.zeros((2, 8)), *args, out, codes, None)
    with pytest.raises(ValueError, match="out must hold"):
        _direct.solve(xy, *args, np.empty((3, 5)), codes, None)
    with pytest.raises(ValueError, match="format d"):
        _direct.solve(xy.astype(np.float32), *args, out, codes, None)
    with pytest.raises(ValueError, match="obj_stride"):
        _direct.solve(xy, np.ones(3), np.ones(3), None, 5, *args[4:], out, codes, None)


def test_batch_split_across_threads_gives_the_same_numbers(monkeypatch):
    case, xy = _noisy(14, 900, rectangle=True)
    kw = {
        "frame": "photo",
        "focal_length": case.focal_length,
        "shape": "rectangle",
        "object_points": case.object_points,
        "sigma": 0.3,
        "refine": False,
    }
    whole = orient_parallelogram(xy, **kw)
    monkeypatch.setattr(kernel_layout, "_ROWS_PER_THREAD", 100)
    monkeypatch.setattr(kernel_layout, "cores", lambda: 3)  # three parts, whatever the machine
    split = orient_parallelogram(xy, **kw)
    for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
        np.testing.assert_array_equal(getattr(split, name), getattr(whole, name))
    for k, v in whole.exterior_orientation.items():
        np.testing.assert_array_equal(split.exterior_orientation[k], v)
    np.testing.assert_array_equal(
        split.rectangularity["statistic"], whole.rectangularity["statistic"]
    )


def test_near_perpendicular_views_get_a_status_per_row_without_bisection(monkeypatch):
    """Tilts of 0-3 degrees: many rows cannot give c; each gets its status and message,
    the stage runs once over the batch (the general path is never entered)."""
    rng = np.random.default_rng(12)
    case = random_cases(rng, 200, rectangle=True, min_tilt_deg=0.0, max_tilt_deg=3.0)
    xy = case.photo_points + rng.normal(0.0, 0.5, case.photo_points.shape)
    calls = []
    run = batch_module.Batch.run

    def counting(self, stage, idx):
        calls.append(idx.size)
        return run(self, stage, idx)

    monkeypatch.setattr(batch_module.Batch, "run", counting)
    res = orient_parallelogram(
        xy,
        frame="photo",
        focal_length=None,
        shape="rectangle",
        sigma=0.5,
        errors="status",
        refine=False,
    )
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


def _baseline_module(tmp_path):
    """core/_direct.c built again without the AVX2 clone (the instruction set every x86-64
    processor has), with the compiler and flags Python was built with."""
    import importlib.util
    import subprocess
    import sysconfig
    from pathlib import Path

    source = Path(_direct.__file__).with_name("_direct.c")
    target = tmp_path / ("_direct" + sysconfig.get_config_var("EXT_SUFFIX"))
    cc = sysconfig.get_config_var("CC").split()
    flags = ["-shared", "-fPIC", "-O3", "-std=gnu11", "-fno-math-errno", "-fno-trapping-math"]
    include = "-I" + sysconfig.get_paths()["include"]
    subprocess.run(
        [*cc, *flags, "-DPHOTOGEOM_NO_CLONES", include, str(source), "-o", str(target), "-lm"],
        check=True,
        capture_output=True,
    )
    spec = importlib.util.spec_from_file_location("_direct", target)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_baseline_build_gives_the_same_numbers_bit_for_bit(tmp_path):
    """Whatever clone the loader picked here (AVX2 on most machines), the baseline build
    gives the very same bits: no FMA, no reassociation, only the lanes differ."""
    baseline = _baseline_module(tmp_path)
    rng = np.random.default_rng(15)
    for rectangle, shared in ((True, False), (False, True)):
        case = random_cases(rng, 203, rectangle=rectangle)  # not a multiple of the block
        xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
        xy[5, 0, 0] = np.nan
        xy[7, 2] = xy[7, 0]
        n = len(xy)
        obj = case.object_points[0].reshape(12) if shared else case.object_points.reshape(n, 12)
        results = []
        for module in (_direct, baseline):
            out, codes, adjusted = (
                np.empty((n, module.N_OUT)),
                np.empty(n, np.int8),
                np.empty((n, 8)),
            )
            module.solve(
                np.ascontiguousarray(xy.reshape(n, 8)),
                np.ascontiguousarray(case.focal_length),
                np.full(n, 0.3),
                np.ascontiguousarray(obj),
                0 if shared else 12,
                False,
                True,
                rectangle,
                0.05,
                COLLINEAR_TOLERANCE,
                out,
                codes,
                adjusted,
            )
            results.append((out, codes, adjusted))
        (o1, c1, a1), (o2, c2, a2) = results
        np.testing.assert_array_equal(c1, c2)
        np.testing.assert_array_equal(o1, o2)  # NaN where NaN, and every other bit equal
        np.testing.assert_array_equal(a1, a2)
        assert np.count_nonzero(c1 == _direct.CODE_OK) > 190


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_split_batch_works_in_a_forked_child(monkeypatch):
    """The thread pool of a parent does not survive fork: the child makes its own."""
    import os
    import signal
    import warnings

    monkeypatch.setattr(kernel_layout, "_ROWS_PER_THREAD", 10)
    case, xy = _noisy(16, 60, rectangle=False)
    kw = {"frame": "photo", "focal_length": case.focal_length, "refine": False}
    parent = orient_parallelogram(xy, **kw)  # the parent's pool exists now
    read, write = os.pipe()
    with warnings.catch_warnings():  # Python 3.12+ warns about fork with threads running
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: solve, report, leave without running pytest's teardown
        signal.alarm(30)  # a child that hangs (waiting for the parent's threads) dies
        try:
            child = orient_parallelogram(xy, **kw)
            ok = np.array_equal(child.distances, parent.distances)
            os.write(write, b"1" if ok else b"0")
        finally:
            os._exit(0)
    os.close(write)
    _, status = os.waitpid(pid, 0)
    assert os.read(read, 1) == b"1" and status == 0


def test_first_distance_is_exactly_one():
    """distances[0] == 1 exactly (as the output JSON promises), also where 1 / d1 * d1
    would not round back to 1 (found by the fuzz test: a long thin quadrilateral)."""
    xy = np.array([[1830.5, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    out, codes, _ = _solve(xy[None], 800.0, test=False)
    assert codes[0] == _direct.CODE_OK
    assert out[0, _direct.OUT_DISTANCES] == 1.0
    res = orient_parallelogram(xy, frame="photo", focal_length=800.0, refine=False)
    assert res.distances[0] == 1.0
    rng = np.random.default_rng(17)
    case, noisy = _noisy(17, 400, rectangle=False, noise=0.5)
    batch = orient_parallelogram(
        noisy * rng.uniform(0.01, 3.0, (400, 1, 1)),
        frame="photo",
        focal_length=case.focal_length,
        refine=False,
    )
    assert np.all(batch.distances[:, 0] == 1.0)


def test_step1_finite_looks_at_the_step1_block_only():
    """The overflow check of the batch: a NaN or inf among distances, model points, ratio or
    angle fails the row; one in the other columns (step 2 not run) does not."""
    kl = kernel_layout
    table = np.ones((7, kl.N_OUT))
    kl.column(table, "distances")[1, 2] = np.nan
    kl.column(table, "model_points")[2, 3, 1] = np.inf
    kl.column(table, "angle_deg")[3] = -np.inf
    kl.column(table, "rotation_matrix")[4] = np.nan  # outside the block
    kl.column(table, "p_value")[5] = np.nan  # outside the block
    kl.column(table, "width_height_ratio")[6] = 1e308
    kl.column(table, "model_points")[6] = 1e308  # finite terms whose sum overflows
    assert kl.step1_finite(table).tolist() == [True, False, False, False, True, True, False]


def test_outputs_the_numpy_functions_wrote_are_checked_for_overflow(monkeypatch):
    """The rows the kernel finishes have finite step-1 outputs (it hands overflowed ones to
    the general functions), so the result's finite check reads only the rows the numpy
    functions wrote: an overflow there still fails its row, and only it."""
    rng = np.random.default_rng(44)
    case = random_cases(rng, 6, rectangle=False)
    real_kernel, real_step1 = orient_module.Work.run_kernel, orient_module._general_step1

    def kernel_hands_row_3_on(self, **kw):
        out = real_kernel(self, **kw)
        out.codes[3] = kernel_layout.CODE_STEP1  # as for an overflowed row
        return out

    def overflowing(w, idx):
        res = real_step1(w, idx)
        res["model_points"] = res["model_points"] * 1e308  # to inf
        return res

    monkeypatch.setattr(orient_module.Work, "run_kernel", kernel_hands_row_3_on)
    monkeypatch.setattr(orient_module, "_general_step1", overflowing)
    res = orient_parallelogram(
        case.photo_points,
        frame="photo",
        focal_length=case.focal_length,
        refine=False,
        errors="status",
    )
    assert res.status.tolist() == ["ok"] * 3 + ["degenerate"] + ["ok"] * 2
    assert "not finite" in res.message[3]
