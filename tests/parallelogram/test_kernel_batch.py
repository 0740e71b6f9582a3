"""The parts of the compiled kernel (photogeom.parallelogram._direct) that make a large batch
cheap: the object frame kept from one row to the next when the object points repeat (and
spread over the lanes of a whole block of such rows), the written-out atan2 of the angle of
eq. (18), the one pass over the rows that finds the overflowed solutions (``finite_rows``);
and what the kernel leaves out, made when first read: omega, phi, kappa of its rotation and
the test's acceptance."""

import itertools

import numpy as np
import pytest

import photogeom.parallelogram._kernel_layout as kl
from pg_cases import random_cases
from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE
from photogeom.parallelogram import _direct


def _solve(xy, c, obj, stride):
    n = len(xy)
    table, codes = np.empty((n, _direct.N_OUT)), np.empty(n, np.int8)
    args = (False, True, False, 0.05, COLLINEAR_TOLERANCE, table, codes, None)
    _direct.solve(xy.reshape(n, 8), c, np.full(n, 0.3), obj, stride, *args)
    return table, codes


def test_rows_repeating_their_object_points_give_the_bits_of_each_row_alone():
    """Object points per row in runs (A A A B B A C ...): every row gets exactly the numbers
    it gets when solved alone with its points shared (stride 0): the frame kept from the
    row before is that of the same twelve numbers, never that of other points."""
    rng = np.random.default_rng(3)
    n = 101  # the last block of the kernel's 8 lanes is not whole
    case = random_cases(rng, n, rectangle=False)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    obj = case.object_points.reshape(n, 12).copy()
    obj[10:20] = obj[10]  # a run
    obj[21:25] = obj[10]  # the same points again after a break
    obj[40:44] = obj[40] * 1.5  # scaled: other numbers, the same shape
    obj[44] = obj[40]  # the points of the row before the run
    obj[30] = np.nan  # unknown points in the middle of a run: the general step 2
    obj[31] = obj[29]
    obj[60:101] = obj[60]  # whole blocks of one set of points: the lanes kept from the cache
    xy[77] = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]  # a refused row in such a block
    obj[85] = obj[60] * 2.0  # other points in one, then the run again
    table, codes = _solve(xy, case.focal_length, obj, 12)
    assert codes[77] == kl.CODE_QUADRILATERAL
    for i in range(n):
        alone, code = _solve(xy[i : i + 1], case.focal_length[i : i + 1], obj[i].copy(), 0)
        assert codes[i] == code[0]
        np.testing.assert_array_equal(table[i], alone[0])  # NaN where NaN, every bit equal
    assert np.all(np.isnan(table[30, _direct.OUT_ROTATION :]))  # no step 2 without points
    assert np.all(np.isfinite(table[31]))


def test_the_angle_agrees_with_numpy_to_rounding():
    """The kernel's own atan2 (Cephes' rational approximation, no library call): the angle
    of eq. (18) as arctan2 of its two parts, to a few units in the last place."""
    rng = np.random.default_rng(8)
    case = random_cases(rng, 3000, rectangle=False)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    table, codes = _solve(xy, case.focal_length, case.object_points.reshape(-1, 12), 12)
    assert np.mean(codes == 0) > 0.99
    table = table[codes == 0]
    m = kl.column(table, "model_points")
    u, v = m[:, 1] - m[:, 0], m[:, 3] - m[:, 0]
    angle = np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, -1))
    np.testing.assert_allclose(kl.column(table, "angle_deg"), np.degrees(angle), rtol=1e-14)


def test_the_angles_a_batch_reads_are_those_of_its_rotations():
    """omega, phi, kappa are not in the kernel's rows: the result makes them from its
    rotations when first read, near the gimbal lock (phi near +-90 degrees) and at kappa
    180 degrees too, NaN for a failed row; the camera block reads the same array, and the
    acceptance of the test is p >= alpha, made when read."""
    from photogeom.core.camera import FrameCamera
    from photogeom.core.rotation import matrix_from_opk
    from photogeom.parallelogram import orient_parallelogram

    P = np.array([[0.0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    opk = np.radians(
        [[0.3, 89.9999, 20.0], [-30.0, -89.99999, 5.0], [10.0, 5.0, 180.0], [10, 5, -179.9999]]
    )
    R = matrix_from_opk(opk)
    X0 = P.mean(axis=0) + 10.0 * R[:, :, 2]
    xy = np.stack([FrameCamera(1000.0, x0, r).project(P) for x0, r in zip(X0, R, strict=True)])
    xy = np.concatenate([xy, [[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]]])  # a bad row
    res = orient_parallelogram(
        xy, frame="photo", focal_length=1000.0, object_points=P, refine=False, errors="status"
    )
    eo = res.exterior_orientation
    assert "omega_phi_kappa_deg" not in eo.__dict__  # not made yet
    assert list(eo) == ["projection_centre", "rotation_matrix", "omega_phi_kappa_deg", "scale"]
    got = eo["omega_phi_kappa_deg"]
    assert got is eo.omega_phi_kappa_deg is res.camera["omega_phi_kappa_deg"]  # made once
    cam = res.camera  # a read-only mapping that copies and merges into dicts as a dict does
    assert cam.copy() == dict(cam) and (cam | {"k": 1})["k"] == 1 and ({"k": 1} | cam)["k"] == 1
    assert list(cam | {}) == list(cam) and not isinstance(cam, dict)
    np.testing.assert_allclose(eo.rotation_matrix[:4], R, atol=1e-9)
    np.testing.assert_allclose(matrix_from_opk(np.radians(got[:4])), R, atol=1e-9)
    np.testing.assert_allclose(got[2:4], np.degrees(opk[2:]), atol=1e-6)  # away from the lock
    assert np.all(np.isnan(got[4])) and res.status[4] == "degenerate"
    test = res.rectangularity
    np.testing.assert_array_equal(test.accepted, test.p_value >= 0.05)
    assert not test.accepted[4]


def test_finite_rows_looks_at_its_columns_only():
    rng = np.random.default_rng(5)
    table = rng.normal(size=(500, 9))
    table[rng.integers(0, 500, 40), rng.integers(0, 9, 40)] = np.nan
    table[rng.integers(0, 500, 40), rng.integers(0, 9, 40)] = -np.inf
    table[7, 3:5] = 1e308  # finite numbers whose sum overflows: an overflowed solution
    out = np.empty(500, dtype=bool)
    _direct.finite_rows(table, 2, 6, out)
    with np.errstate(over="ignore", invalid="ignore"):
        expected = np.isfinite(table[:, 2:6].sum(axis=1))
    np.testing.assert_array_equal(out, expected)
    assert not out[7]
    _direct.finite_rows(table, 0, 0, out)  # no columns: every row finite
    assert out.all()


def test_finite_rows_refuses_wrong_buffers():
    out = np.empty(4, dtype=bool)
    with pytest.raises(ValueError, match="first <= stop <= width"):
        _direct.finite_rows(np.zeros((4, 3)), 1, 4, out)
    with pytest.raises(ValueError, match="first <= stop <= width"):
        _direct.finite_rows(np.zeros((4, 3), dtype=np.float32), 0, 3, out)
    with pytest.raises(ValueError, match="out must hold"):
        _direct.finite_rows(np.zeros((4, 3)), 0, 3, np.empty(4, dtype=np.int8))


def test_a_large_table_written_by_streaming_stores_holds_the_same_bits():
    """From 4,096 rows the kernel streams its output rows to the table (no read of the
    table's lines into the cache first); a smaller call copies them plainly: the same
    numbers, bit for bit, NaN where NaN."""
    rng = np.random.default_rng(11)
    case = random_cases(rng, 5000, rectangle=False)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    xy[17, 1] = np.nan  # a refused row among them
    obj = case.object_points.reshape(-1, 12)
    whole, codes = _solve(xy, case.focal_length, obj, 12)
    cuts = [0, 1000, 1003, 4000, 5000]
    for a, b in itertools.pairwise(cuts):
        part, part_codes = _solve(xy[a:b], case.focal_length[a:b], obj[a:b], 12)
        np.testing.assert_array_equal(part_codes, codes[a:b])
        np.testing.assert_array_equal(part, whole[a:b])
    assert codes[17] != 0 and np.mean(codes == 0) > 0.99


def test_the_kernel_tells_which_rows_object_points_are_known():
    """``known``: an OBJECT_* per row from the kernel's own pass over the points (a run of
    cached points, a row among them with a NaN, one with an inf, a last block that is not
    whole, the validation alone), as the parser's test would give it."""
    rng = np.random.default_rng(11)
    n = 45
    case = random_cases(rng, n, rectangle=False)
    xy = (case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)).reshape(n, 8)
    obj = case.object_points.reshape(n, 12).copy()
    obj[8:40] = obj[8]  # whole blocks of cached points
    obj[20, 2], obj[30, 5], obj[33, 7], obj[44, 0] = np.nan, np.inf, -np.inf, np.nan
    obj[41, 1] = np.nan  # and NaN beside inf in one row: inf wins
    obj[41, 3] = np.inf
    expected = np.where(np.isfinite(obj).all(axis=1), kl.OBJECT_KNOWN, kl.OBJECT_PARTLY)
    expected[np.isinf(obj).any(axis=1)] = kl.OBJECT_INF
    for validate_only in (False, True):
        known = np.full(n, 99, dtype=np.int8)
        table, codes = np.empty((n, _direct.N_OUT)), np.empty(n, np.int8)
        flags = (validate_only, True, False, 0.05, COLLINEAR_TOLERANCE)
        _direct.solve(
            xy, case.focal_length, np.full(n, 0.3), obj, 12, *flags, table, codes, None, known
        )
        np.testing.assert_array_equal(known, expected)
    with pytest.raises(ValueError, match="known goes with per-problem obj"):
        _direct.solve(
            xy,
            case.focal_length,
            np.full(n, 0.3),
            obj[0].copy(),
            0,
            *flags,
            table,
            codes,
            None,
            known,
        )


@pytest.mark.parametrize("by_kernel", [True, False])
def test_an_inf_among_a_batchs_object_points_fails_its_row_alone(by_kernel):
    """A row whose own object points hold an inf fails with the parser's sentence, alone
    (errors="status": the other rows are solved; "raise": the sentence names the problem),
    whether the kernel found it (a given focal length) or the parser (an estimated one)."""
    from photogeom.errors import InputError
    from photogeom.parallelogram import orient_parallelogram

    rng = np.random.default_rng(12)
    case = random_cases(rng, 30, rectangle=True)
    obj = case.object_points.copy()
    kw = {"frame": "photo", "refine": False, "shape": "rectangle"}
    kw["focal_length"] = case.focal_length if by_kernel else None
    obj[7, 2, 1] = np.inf
    with pytest.raises(InputError, match=r"object_points: contains inf .*\(problem 7\)"):
        orient_parallelogram(case.photo_points, object_points=obj, **kw)
    res = orient_parallelogram(case.photo_points, object_points=obj, errors="status", **kw)
    assert res.status[7] == "invalid_input" and "contains inf" in res.message[7]
    assert np.sum(res.status == "ok") == 29 and np.all(np.isnan(res.distances[7]))
    np.testing.assert_allclose(
        res.exterior_orientation.projection_centre[:7], case.projection_centre[:7], rtol=1e-9
    )


def test_unknown_object_points_of_a_row_go_to_the_general_step_2():
    """Rows with unknown points (NaN) are solved by the general step 2, in a batch whose
    other rows the kernel solved (it found which rows are known), as each alone."""
    from photogeom.parallelogram import orient_parallelogram

    rng = np.random.default_rng(12)
    case = random_cases(rng, 30, rectangle=False)
    obj = case.object_points.copy()
    kw = {"frame": "photo", "focal_length": case.focal_length, "refine": False}
    obj[7, 2, 1] = np.nan  # unknown: Y of P3, which the parallelogram completes
    res = orient_parallelogram(case.photo_points, object_points=obj, errors="status", **kw)
    assert np.all(res.status == "ok")
    alone = orient_parallelogram(
        case.photo_points[7], object_points=obj[7], **kw | {"focal_length": case.focal_length[7]}
    )
    np.testing.assert_allclose(
        res.exterior_orientation.projection_centre[7],
        alone.exterior_orientation.projection_centre,
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        res.exterior_orientation.projection_centre[:7], case.projection_centre[:7], rtol=1e-9
    )
