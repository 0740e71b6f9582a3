"""The parts of the compiled kernel (photogeom.parallelogram._direct) that make a large batch
cheap: the object frame kept from one row to the next when the object points repeat, the
written-out atan2 and asin of omega, phi, kappa and of the angle of eq. (18), and the one
pass over the rows that finds the overflowed solutions (``finite_rows``)."""

import itertools

import numpy as np
import pytest

import photogeom.parallelogram._kernel_layout as kl
from pg_cases import random_cases
from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE
from photogeom.core.rotation import opk_from_matrix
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
    case = random_cases(rng, 60, rectangle=False)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    obj = case.object_points.reshape(60, 12).copy()
    obj[10:20] = obj[10]  # a run
    obj[21:25] = obj[10]  # the same points again after a break
    obj[40:44] = obj[40] * 1.5  # scaled: other numbers, the same shape
    obj[44] = obj[40]  # the points of the row before the run
    obj[30] = np.nan  # unknown points in the middle of a run: the general step 2
    obj[31] = obj[29]
    table, codes = _solve(xy, case.focal_length, obj, 12)
    for i in range(60):
        alone, code = _solve(xy[i : i + 1], case.focal_length[i : i + 1], obj[i].copy(), 0)
        assert codes[i] == code[0]
        np.testing.assert_array_equal(table[i], alone[0])  # NaN where NaN, every bit equal
    assert np.all(np.isnan(table[30, kl.OUTPUT_COLUMNS[8][2] :]))  # no step 2 without points
    assert np.all(np.isfinite(table[31]))


def test_omega_phi_kappa_and_the_angle_agree_with_numpy_to_rounding():
    """The kernel's own atan2 and asin (Cephes' rational approximation, no library call):
    omega, phi, kappa of its rotation as opk_from_matrix gives them, and the angle of
    eq. (18) as arctan2 of its two parts, to a few units in the last place."""
    rng = np.random.default_rng(8)
    case = random_cases(rng, 3000, rectangle=False)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    table, codes = _solve(xy, case.focal_length, case.object_points.reshape(-1, 12), 12)
    assert np.mean(codes == 0) > 0.99
    table = table[codes == 0]
    R = kl.column(table, "rotation_matrix")
    opk = kl.column(table, "omega_phi_kappa_deg")
    np.testing.assert_allclose(opk, np.degrees(opk_from_matrix(R)), rtol=0, atol=1e-12)
    m = kl.column(table, "model_points")
    u, v = m[:, 1] - m[:, 0], m[:, 3] - m[:, 0]
    angle = np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, -1))
    np.testing.assert_allclose(kl.column(table, "angle_deg"), np.degrees(angle), rtol=1e-14)


def test_opk_near_the_gimbal_lock_and_at_kappa_180_matches_numpy():
    """Views with phi near +-90 degrees (omega and kappa hardly separable) and kappa near
    180 degrees (atan2 at the sign change of its first argument): the kernel's omega, phi,
    kappa of its rotation as opk_from_matrix gives them."""
    from photogeom.core.camera import FrameCamera
    from photogeom.core.rotation import matrix_from_opk

    P = np.array([[0.0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0]])
    opk = np.radians(
        [[0.3, 89.9999, 20.0], [-30.0, -89.99999, 5.0], [10.0, 5.0, 180.0], [10, 5, -179.9999]]
    )
    R = matrix_from_opk(opk)
    X0 = P.mean(axis=0) + 10.0 * R[:, :, 2]
    xy = np.stack([FrameCamera(1000.0, x0, r).project(P) for x0, r in zip(X0, R, strict=True)])
    table, codes = _solve(xy, np.full(4, 1000.0), P.reshape(12).copy(), 0)
    assert np.all(codes == 0)
    Rk = kl.column(table, "rotation_matrix")
    np.testing.assert_allclose(Rk, R, atol=1e-9)  # the views are what they claim
    got = kl.column(table, "omega_phi_kappa_deg")
    np.testing.assert_allclose(got, np.degrees(opk_from_matrix(Rk)), rtol=0, atol=1e-9)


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
