"""The compiled refinement (photogeom.parallelogram._direct.refine, wrapped by
_kernel_refine.run_refine) against the numpy engine (refine_parallelogram, the tested
reference), against OpenCV's solvePnPRefineLM and against the covariance computed here by
central differences; and the default call of orient_parallelogram, which uses it, against
the general path."""

import cv2
import numpy as np
import pytest

import photogeom.parallelogram._kernel_layout as kernel_layout
import photogeom.parallelogram._orient as orient_module
import photogeom.parallelogram._refine_stage as refine_stage_module
from pg_cases import numpy_refined_from, random_cases
from photogeom import DegenerateConfigurationError, orient_parallelogram
from photogeom.core.camera import FrameCamera, exterior_from_opencv, opencv_from_exterior
from photogeom.core.rotation import matrix_from_opk, matrix_from_rotvec
from photogeom.parallelogram import _direct
from photogeom.parallelogram import _kernel_refine as kr

SIGMA = 0.5


def _problems(seed, n, *, rectangle=True, min_tilt=20.0, max_tilt=70.0, c=None):
    rng = np.random.default_rng(seed)
    case = random_cases(
        rng, n, rectangle=rectangle, min_tilt_deg=min_tilt, max_tilt_deg=max_tilt, c=c
    )
    xy = case.photo_points + rng.normal(0.0, SIGMA, case.photo_points.shape)
    return case, xy


def _direct_table(case, xy):
    n = len(xy)
    k = kernel_layout.run_kernel(
        xy, case.focal_length, np.full(n, SIGMA), case.object_points, test=True
    )
    assert np.all(k.codes == kernel_layout.CODE_OK)
    return k.table


def _numpy_reference(case, xy, table):
    return numpy_refined_from(case, xy, table, SIGMA)


def _close(a, b, rtol, rows=None):
    """Each problem's array equal to rtol of its own largest entry (so that the near-zero
    entries of a covariance are judged against its scale)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if rows is not None:
        a, b = a[rows], b[rows]
    scale = np.abs(b).reshape(len(b), -1).max(axis=-1)
    err = np.abs(a - b).reshape(len(b), -1).max(axis=-1)
    assert np.all(err <= rtol * scale), float(np.max(err / scale))


def _refined_columns(out):
    """The refinement's columns, its second minimum's and the output covariances."""
    made = kr.output_covariances(out.extra, kr.COVARIANCE_NAMES)
    return kr.refine_columns(out.extra) | kr.second_columns(out.second) | made


@pytest.mark.parametrize(
    ("rectangle", "min_tilt", "max_tilt"), [(True, 20.0, 70.0), (False, 20.0, 70.0)]
)
def test_compiled_refinement_equals_the_numpy_engine(rectangle, min_tilt, max_tilt):
    case, xy = _problems(31, 400, rectangle=rectangle, min_tilt=min_tilt, max_tilt=max_tilt)
    table = _direct_table(case, xy)
    ref = _numpy_reference(case, xy, table)
    out = kr.run_refine(table, xy, case.focal_length, np.full(len(xy), SIGMA), case.object_points)
    assert np.all(out.codes == kr.REFINE_OK) and np.all(ref.converged)
    t, e = kernel_layout.columns(table), _refined_columns(out)
    for name in ("rotation_matrix", "projection_centre", "scale", "model_points", "distances"):
        _close(t[name], getattr(ref, name), 1e-10)
    _close(t["width_height_ratio"], ref.width_height_ratio, 1e-10)
    _close(t["angle_deg"], ref.angle_deg, 1e-10)
    np.testing.assert_array_equal(e["iterations"], ref.iterations)
    for name in ("model_points", "distances", "projection_centre"):
        _close(e[name], ref.covariance[name], 1e-10)
    # omega-phi-kappa: the engine takes central differences of 1e-6 rad, whose rounding
    # error is about 1e-16 / 1e-6 of the angles; the kernel differentiates exactly
    _close(e["omega_phi_kappa_deg"], ref.covariance["omega_phi_kappa_deg"], 1e-8)
    for name in ("width_height_ratio", "angle_deg"):  # fixed by the object points
        np.testing.assert_array_equal(e[name], ref.covariance[name])
    _second_equal(e, ref.second_solution, len(xy))


def _second_equal(e, second, n):
    found = np.zeros(n, bool) if second is None else np.asarray(second["found"])
    np.testing.assert_array_equal(e["second_found"] == 1.0, found)
    if not found.any():
        return
    for name in ("model_points", "rotation_matrix", "projection_centre", "residual_rms"):
        _close(e[f"second_{name}"], second[name], 1e-10, rows=found)


def test_second_solution_of_near_affine_views_equals_the_numpy_engine():
    """Long focal lengths and small tilts: the two-fold ambiguity is real and the search for
    the second minimum runs for most problems and finds one for many."""
    case, xy = _problems(32, 300, min_tilt=2.0, max_tilt=25.0, c=3000.0)
    table = _direct_table(case, xy)
    ref = _numpy_reference(case, xy, table)
    out = kr.run_refine(table, xy, case.focal_length, np.full(len(xy), SIGMA), case.object_points)
    ok = out.codes == kr.REFINE_OK
    np.testing.assert_array_equal(ok, ref.converged)
    e = kr.refine_columns(out.extra) | kr.second_columns(out.second)
    assert ok.mean() > 0.9 and (e["second_found"] == 1.0).sum() > 30
    sub = np.flatnonzero(ok)
    _close(kernel_layout.columns(table)["rotation_matrix"][sub], ref.rotation_matrix[sub], 1e-10)
    found = np.asarray(ref.second_solution["found"])
    np.testing.assert_array_equal(e["second_found"][sub] == 1.0, found[sub])
    for name in ("model_points", "rotation_matrix", "projection_centre", "residual_rms"):
        _close(e[f"second_{name}"], ref.second_solution[name], 1e-9, rows=found & ok)


def test_refined_pose_is_opencv_refine_lm_minimum_and_covariance_the_numeric_one():
    """The same reprojection error minimised by OpenCV's Levenberg-Marquardt (pixels with
    K, the principal point at 0), and sigma^2 (J^T J)^-1 with J by central differences."""
    case, xy = _problems(33, 30)
    table = _direct_table(case, xy)
    out = kr.run_refine(table, xy, case.focal_length, np.full(len(xy), SIGMA), case.object_points)
    assert np.all(out.codes == kr.REFINE_OK)
    t, e = kernel_layout.columns(table), _refined_columns(out)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-15)
    for i in range(len(xy)):
        K = np.diag([case.focal_length[i], case.focal_length[i], 1.0])
        img = np.ascontiguousarray(xy[i] * [1.0, -1.0])
        rv, tv = opencv_from_exterior(case.rotation_matrix[i], case.projection_centre[i])
        rv, tv = rv.reshape(3, 1).copy(), tv.reshape(3, 1).copy()  # from the true pose
        rv, tv = cv2.solvePnPRefineLM(case.object_points[i], img, K, None, rv, tv, criteria)
        R_cv, X0_cv = exterior_from_opencv(rv.ravel(), tv.ravel())
        # LM stops on its own criteria: the same minimum to 1e-6, ours no higher
        np.testing.assert_allclose(t["rotation_matrix"][i], R_cv, atol=1e-6)
        np.testing.assert_allclose(t["projection_centre"][i], X0_cv, rtol=1e-6)
        ours = _squares(case, xy, i, t["rotation_matrix"][i], t["projection_centre"][i])
        assert ours <= _squares(case, xy, i, R_cv, X0_cv) * (1 + 1e-12)
        cov = _numeric_covariance(case, i, t["rotation_matrix"][i], t["projection_centre"][i])
        np.testing.assert_allclose(e["projection_centre"][i], cov[3:, 3:], rtol=1e-5, atol=0)


def _squares(case, xy, i, R, X0):
    cam = FrameCamera(case.focal_length[i], X0, R)
    return float(np.sum((cam.project(case.object_points[i]) - xy[i]) ** 2))


def _numeric_covariance(case, i, R, X0):
    def f(theta):
        cam = FrameCamera(case.focal_length[i], theta[3:], R @ matrix_from_rotvec(theta[:3]))
        return cam.project(case.object_points[i]).reshape(8)

    theta = np.concatenate([np.zeros(3), X0])
    J = np.empty((8, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1e-6 * max(1.0, abs(theta[k]))
        J[:, k] = (f(theta + d) - f(theta - d)) / (2 * d[k])
    return SIGMA**2 * np.linalg.inv(J.T @ J)


def test_what_the_kernel_cannot_judge_goes_back_untouched():
    """A start refine_parallelogram would refuse (scale <= 0, a corner behind) and an
    iteration that does not converge (one iteration allowed) give REFINE_GENERAL and leave
    the row of the direct solution as it was; rows not asked for are SKIPPED."""
    case, xy = _problems(34, 6)
    table = _direct_table(case, xy)
    scale = kernel_layout.column(table, "scale")
    scale[0] = -1.0
    kernel_layout.column(table, "model_points")[1, 2, 2] = 0.5
    before = table.copy()
    n = len(xy)
    todo = np.array([1, 1, 0, 1, 1, 1], dtype=np.int8)
    extra, codes = np.empty((n, kr.N_REF)), np.empty(n, np.int8)
    second = np.full((n, kr.N_SECOND), 7.0)  # written only where a second minimum is found
    settings = (1, 20, 1e-8, 1e-12, 0.2, 25.0)  # one iteration: never converged
    _direct.refine(
        np.ascontiguousarray(xy.reshape(n, 8)),
        case.focal_length,
        np.full(n, SIGMA),
        np.ascontiguousarray(case.object_points.reshape(n, 12)),
        12,
        todo,
        table,
        extra,
        second,
        codes,
        *settings,
    )
    assert codes.tolist() == [2, 2, 1, 2, 2, 2]
    np.testing.assert_array_equal(table, before)
    assert np.all(np.isnan(extra[:, kr.N_REF - 1])) and np.all(extra[:, kr.SECOND_FOUND] == 0)
    assert np.all(second == 7.0)
    with pytest.raises(ValueError, match="obj_stride"):
        _direct.refine(
            xy, case.focal_length, xy, xy, 3, todo, table, extra, second, codes, *settings
        )


def _refine_rows(xy, c, obj, table, todo):
    """_direct.refine on the given rows at once (one thread): the refined table, the
    refinement rows with their second minimum's rows (NaN where none was written) and the
    codes."""
    n = len(xy)
    table, extra, codes = table.copy(), np.empty((n, kr.N_REF)), np.empty(n, np.int8)
    second = np.full((n, kr.N_SECOND), np.nan)
    _direct.refine(
        np.ascontiguousarray(xy.reshape(n, 8)),
        np.ascontiguousarray(c),
        np.full(n, SIGMA),
        np.ascontiguousarray(obj.reshape(n, 12)),
        12,
        np.ascontiguousarray(todo, dtype=np.int8),
        table,
        extra,
        second,
        codes,
        *kr.REFINE_SETTINGS,
    )
    return table, np.concatenate([extra, second], axis=1), codes


def test_each_problem_gets_the_same_bits_in_any_block_and_alone():
    """The kernel refines blocks of 8 problems in lock step: every problem's refined row,
    covariances, second minimum, iteration count and code are the same bits whatever its
    neighbours, its place in a block and the batch's length (small tables copied, large
    ones written by streaming stores), and the same as the problem refined alone. The rows
    mix ordinary views, near-affine ones (the second minimum searched and often found),
    rows not asked for and starts the kernel hands back."""
    case, xy = _problems(35, 60)
    near, xy_near = _problems(36, 40, min_tilt=2.0, max_tilt=25.0, c=3000.0)
    xy = np.concatenate([xy, xy_near])
    c = np.concatenate([case.focal_length, near.focal_length])
    obj = np.concatenate([case.object_points, near.object_points])
    table = np.concatenate([_direct_table(case, xy[:60]), _direct_table(near, xy_near)])
    n = len(xy)
    order = np.random.default_rng(37).permutation(n)
    xy, c, obj, table = xy[order], c[order], obj[order], table[order]
    kernel_layout.column(table, "scale")[5] = -1.0  # a start refine_parallelogram refuses
    todo = np.ones(n, np.int8)
    todo[7] = 0
    alone = [
        _refine_rows(xy[i : i + 1], c[i : i + 1], obj[i : i + 1], table[i : i + 1], todo[i : i + 1])
        for i in range(n)
    ]
    codes_alone = np.array([a[2][0] for a in alone])
    assert codes_alone[5] == kr.REFINE_GENERAL and codes_alone[7] == kr.REFINE_SKIPPED
    found = np.array([a[1][0, kr.SECOND_FOUND] == 1.0 for a in alone])
    assert found.sum() >= 5 and (codes_alone == kr.REFINE_OK).sum() >= 90
    for shift in (0, 3, 5):
        rows = np.roll(np.arange(n), shift)
        t, e, k = _refine_rows(xy[rows], c[rows], obj[rows], table[rows], todo[rows])
        for pos, i in enumerate(rows):
            np.testing.assert_array_equal(k[pos], alone[i][2][0])
            np.testing.assert_array_equal(t[pos], alone[i][0][0])  # NaN where NaN
            np.testing.assert_array_equal(e[pos], alone[i][1][0])
    # a table of 4,096 rows or more is written by streaming stores
    reps = -(-4100 // n)
    rows = np.tile(np.arange(n), reps)[:4100]
    t, e, k = _refine_rows(xy[rows], c[rows], obj[rows], table[rows], todo[rows])
    for pos in (0, 1, 4099, *range(2000, 2100)):
        i = rows[pos]
        np.testing.assert_array_equal(k[pos], alone[i][2][0])
        np.testing.assert_array_equal(t[pos], alone[i][0][0])
        np.testing.assert_array_equal(e[pos], alone[i][1][0])


def test_a_refined_shape_that_is_not_finite_goes_back_and_fails_alike_alone_and_in_a_batch():
    """Object points 4 and 1 a denormal apart: the refined model has P4 on P1 (ratio inf,
    angle NaN). The kernel hands it back; the batch gives the row a status and message,
    the same problem alone raises (no silent inf or NaN either way)."""
    xy = np.array([[[8.13680397, 67.59500976], [-18.21459346, -44.58487888]]])
    xy = np.concatenate([xy, [[[3.88451289, -64.97996429], [32.34300526, 50.16803775]]]], 1)
    obj = np.array([[[0.0, 0, 0], [3.87384082, 0, 0], [3.87384082, 1.35568268, 0]]])
    obj = np.concatenate([obj, [[[8.30116227e-17, 1e-310, 0.0]]]], 1)
    c = np.array([943.21120574])
    direct = kernel_layout.run_kernel(xy, c, np.ones(1), obj)
    assert direct.codes.tolist() == [kernel_layout.CODE_OK]
    out = kr.run_refine(direct.table, xy, c, np.ones(1), obj)
    assert out.codes.tolist() == [kr.REFINE_GENERAL]
    kw = {"frame": "photo", "shape": "parallelogram", "sigma": 1.0}
    res = orient_parallelogram(xy, focal_length=c, object_points=obj, errors="status", **kw)
    assert res.status.tolist() == ["degenerate"] and "not finite" in res.message[0]
    with pytest.raises(DegenerateConfigurationError, match="not finite"):
        orient_parallelogram(xy[0], focal_length=c[0], object_points=obj[0], **kw)


def test_turns_beyond_the_series_of_the_rotation_increment_reach_the_same_minimum():
    """With a trust region of 1.0 (not the engine's 0.2) a start turned by 0.6 rad takes
    turns beyond the Taylor series of exp([d]x) (t^2 > 0.2: the library's sine and cosine
    in that lane): it reaches the minimum the numpy engine finds from the direct solution."""
    case, xy = _problems(38, 40)
    table = _direct_table(case, xy)
    ref = _numpy_reference(case, xy, table)
    n = len(xy)
    R = kernel_layout.column(table, "rotation_matrix")
    R[:] = R @ matrix_from_rotvec(np.tile([0.35, -0.35, 0.35], (n, 1)))  # 0.61 rad
    extra, codes = np.empty((n, kr.N_REF)), np.empty(n, np.int8)
    second = np.empty((n, kr.N_SECOND))
    settings = (*kr.REFINE_SETTINGS[:4], 1.0, kr.REFINE_SETTINGS[5])
    _direct.refine(
        np.ascontiguousarray(xy.reshape(n, 8)),
        case.focal_length,
        np.full(n, SIGMA),
        np.ascontiguousarray(case.object_points.reshape(n, 12)),
        12,
        np.ones(n, np.int8),
        table,
        extra,
        second,
        codes,
        *settings,
    )
    ok = codes == kr.REFINE_OK
    assert ok.mean() > 0.8
    rows = np.flatnonzero(ok)
    _close(R, ref.rotation_matrix, 1e-9, rows=rows)
    centre = kernel_layout.column(table, "projection_centre")
    _close(centre, ref.projection_centre, 1e-9, rows=rows)


# ---------------------------------------------------------------- the default call


def _default_kwargs(case, **extra):
    kw = {"frame": "photo", "focal_length": case.focal_length, "shape": "rectangle"}
    return kw | {"object_points": case.object_points, "sigma": SIGMA} | extra


def _general(monkeypatch):
    """orient_parallelogram without the compiled refinement (and without the single path)."""
    monkeypatch.setattr(refine_stage_module, "_compiled", lambda w, good: (good, {}))
    monkeypatch.setattr(orient_module, "solve_single", lambda inp: None)


def _results_equal(a, b, rtol=1e-10):
    assert np.array_equal(a.status, b.status) and np.array_equal(a.message, b.message)
    assert [tuple(x) for x in np.ravel(a.warnings)] == [tuple(x) for x in np.ravel(b.warnings)]
    ok = np.ravel(a.status == "ok")
    for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=1e-12)
    for k, v in b.exterior_orientation.items():
        np.testing.assert_allclose(a.exterior_orientation[k], v, rtol=rtol, atol=1e-9)
    assert list(a.covariance) == list(b.covariance)
    for k, v in b.covariance.items():
        tol = 1e-8 if k == "omega_phi_kappa_deg" else rtol  # the engine's central differences
        va, vb = np.asarray(a.covariance[k]), np.asarray(v)
        if va.ndim > 1 and ok.any():
            _close(va.reshape(-1, *va.shape[-2:])[ok], vb.reshape(-1, *vb.shape[-2:])[ok], tol)
        np.testing.assert_array_equal(np.isnan(va), np.isnan(vb))
    if b.second_solution is None:
        assert a.second_solution is None
        return
    assert list(a.second_solution) == list(b.second_solution)
    for k, v in b.second_solution.items():
        np.testing.assert_allclose(a.second_solution[k], v, rtol=1e-9, atol=1e-10)


def test_default_batch_with_bad_rows_equals_the_general_path(monkeypatch):
    case, xy = _problems(35, 120, min_tilt=3.0, max_tilt=60.0, c=2500.0)
    xy[5] = np.nan  # a corner not finite
    xy[9] = [[0, 0], [1, 0], [2, 0], [3, 0]]  # collinear
    objects = case.object_points.copy()
    objects[13, 2, 2] = np.nan  # one unknown coordinate: the numpy engine
    kw = _default_kwargs(case, object_points=objects, errors="status")
    fast = orient_parallelogram(xy, **kw)
    assert fast.status[5] != "ok" and fast.status[9] != "ok" and fast.status[13] == "ok"
    assert fast.second_solution is not None and fast.second_solution["found"].sum() > 5
    _general(monkeypatch)
    _results_equal(fast, orient_parallelogram(xy, **kw))


def test_default_single_problem_equals_the_general_path_and_its_batch_row(monkeypatch):
    case, xy = _problems(36, 12, min_tilt=3.0, max_tilt=60.0, c=2500.0)
    batch = orient_parallelogram(xy, **_default_kwargs(case))
    singles = []
    for i in range(len(xy)):
        kw = _default_kwargs(case, focal_length=case.focal_length[i])
        singles.append(orient_parallelogram(xy[i], **kw | {"object_points": case.object_points[i]}))
        assert singles[-1].to_json().keys() == batch.to_json(i).keys()
        np.testing.assert_array_equal(
            singles[-1].exterior_orientation["rotation_matrix"],
            batch.exterior_orientation["rotation_matrix"][i],
        )
    assert any(s.second_solution is not None for s in singles)
    for i, one in enumerate(singles):  # the second minimum's angles: of its rotation, alike
        if one.second_solution is not None:
            opk = one.second_solution["omega_phi_kappa_deg"]
            np.testing.assert_array_equal(opk, batch.second_solution.omega_phi_kappa_deg[i])
            R = one.second_solution.rotation_matrix
            np.testing.assert_allclose(matrix_from_opk(np.radians(opk)), R, atol=1e-12)
    _general(monkeypatch)
    for i, one in enumerate(singles):
        kw = _default_kwargs(case, focal_length=case.focal_length[i])
        _results_equal(
            one, orient_parallelogram(xy[i], **kw | {"object_points": case.object_points[i]})
        )


def test_default_batch_split_across_threads_gives_the_same_bits(monkeypatch):
    case, xy = _problems(37, 700, min_tilt=3.0, max_tilt=60.0)
    kw = _default_kwargs(case)
    whole = orient_parallelogram(xy, **kw)
    whole_covariance = dict(whole.covariance.items())  # made now, in one part: before the patch
    monkeypatch.setattr(kernel_layout, "ROWS_PER_THREAD_REFINE", 100)
    monkeypatch.setattr(kernel_layout, "ROWS_PER_THREAD_COVARIANCE", 100)
    monkeypatch.setattr(kernel_layout, "cores", lambda: 3)  # three parts, whatever the machine
    split = orient_parallelogram(xy, **kw)
    thirds = [
        orient_parallelogram(
            xy[a:b],
            **_default_kwargs(
                case, focal_length=case.focal_length[a:b], object_points=case.object_points[a:b]
            ),
        )
        for a, b in ((0, 233), (233, 500), (500, 700))
    ]
    for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
        np.testing.assert_array_equal(getattr(split, name), getattr(whole, name))
        np.testing.assert_array_equal(
            np.concatenate([getattr(t, name) for t in thirds]), getattr(whole, name)
        )
    for k, v in whole.exterior_orientation.items():
        np.testing.assert_array_equal(split.exterior_orientation[k], v)
    for k, v in whole_covariance.items():
        np.testing.assert_array_equal(split.covariance[k], v)
        np.testing.assert_array_equal(np.concatenate([t.covariance[k] for t in thirds]), v)


def test_rows_the_compiled_refinement_hands_back_start_from_the_imposed_direct_solution(
    monkeypatch,
):
    # The default call skips the right-angle adjustment (eq. 20's rectangles) for the rows
    # the compiled refinement takes; the rows it hands back to the numpy engine get the
    # imposed direct solution again, so they are refined exactly as when every row was
    # imposed (the batch's old way, here forced by refined_in_kernel -> False) -- but for
    # rows whose adjustment the kernel does not finish (CODE_IMPOSE), which keep the
    # unadjusted start and reach the same minimum to the refinement's step tolerance.
    case, xy = _problems(38, 60, min_tilt=3.0, max_tilt=60.0)
    kw = _default_kwargs(case)
    real, real_kernel = kr.run_refine, kernel_layout.run_kernel
    back = np.ones(len(xy), dtype=bool)
    unfinished = np.zeros(len(xy), dtype=bool)

    def spy(xy, c, sigma, obj, **options):  # the rows impose_rows could not adjust
        out = real_kernel(xy, c, sigma, obj, **options)
        if options.get("impose") and len(xy) == back.sum():
            unfinished[np.flatnonzero(back)[out.codes == kernel_layout.CODE_IMPOSE]] = True
        return out

    def hand_back(table, xy, c, sigma, obj, todo=None):
        todo = np.ones(len(table), dtype=bool) if todo is None else todo.copy()
        todo[back] = False  # as if the kernel could not judge these rows
        out = real(table, xy, c, sigma, obj, todo)
        out.codes[back] = kr.REFINE_GENERAL
        return out

    monkeypatch.setattr(kr, "run_refine", hand_back)
    monkeypatch.setattr(kernel_layout, "run_kernel", spy)
    orient_parallelogram(xy, **kw)  # every row handed back: which ones stay unadjusted
    monkeypatch.setattr(kernel_layout, "run_kernel", real_kernel)
    assert unfinished.sum() >= 2  # rows 11, 16 and 58 of this set
    back[:] = False
    back[::3] = True
    back |= unfinished
    deferred = orient_parallelogram(xy, **kw)
    monkeypatch.setattr(orient_module, "refined_in_kernel", lambda w: False)
    imposed = orient_parallelogram(xy, **kw)
    accepted = np.asarray(imposed.rectangularity["accepted"])
    same = back & ~unfinished
    assert accepted[same].sum() >= 10  # rows whose start the adjustment changed
    for k, v in imposed.exterior_orientation.items():
        # the handed-back rows: the same start, the same engine, the same bits
        np.testing.assert_array_equal(deferred.exterior_orientation[k][same], v[same], err_msg=k)
        # the others: the same minimum from another start, to the step tolerance of the
        # refinement (these near-affine views are flat there)
        np.testing.assert_allclose(deferred.exterior_orientation[k], v, rtol=1e-6, atol=1e-6)
    for k, v in imposed.covariance.items():
        np.testing.assert_array_equal(deferred.covariance[k][same], v[same], err_msg=k)


def test_rows_with_unknown_object_coordinates_keep_the_imposed_direct_solution(monkeypatch):
    # rows the compiled refinement does not take (an object coordinate unknown) are adjusted
    # to the right angle before the numpy engine, as in a batch that adjusts every row
    case, xy = _problems(39, 40, min_tilt=3.0, max_tilt=60.0)
    objects = case.object_points.copy()
    objects[1::4, 3, 2] = np.nan  # every fourth row: one unknown coordinate
    kw = _default_kwargs(case, object_points=objects)
    deferred = orient_parallelogram(xy, **kw)
    monkeypatch.setattr(orient_module, "refined_in_kernel", lambda w: False)
    imposed = orient_parallelogram(xy, **kw)
    assert np.asarray(imposed.rectangularity["accepted"])[1::4].sum() >= 5
    for name in ("distances", "model_points", "width_height_ratio", "angle_deg"):
        np.testing.assert_array_equal(getattr(deferred, name)[1::4], getattr(imposed, name)[1::4])
    for k, v in imposed.exterior_orientation.items():
        np.testing.assert_array_equal(deferred.exterior_orientation[k][1::4], v[1::4], err_msg=k)
