"""The focal-length condition stage (_focal_conditions) against its previous implementation,
kept below verbatim as the reference: complex-step Jacobians of the conditions at every one
of the 61 grid values of ln c, np.linalg.solve for every small system. The closed-form
linearisation of the object-point conditions (one 8x8 solve per row, van den Heuvel 1997
generalised: the homography from the plane) and the written-out 2x2 solves must give the
same focal lengths, adjusted observations, chi-square, standard deviations and codes on a
few thousand random problems: rectangles, known angles, diagonal ratios, two conditions,
a given focal length, object points, near-degenerate views and refused rows. The
homography itself is checked against OpenCV's getPerspectiveTransform."""

from __future__ import annotations

from functools import partial

import cv2
import numpy as np
import pytest

from pg_cases import parallelogram, random_cases
from photogeom.core.camera import FrameCamera
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram import _focal_conditions as fc
from photogeom.parallelogram._shape_conditions import CornerConditions, parse_shape_spec
from photogeom.parallelogram._shape_stage import corner_conditions

# ---- the reference: the implementation before the closed form (session 6), verbatim ----

_GRID = np.linspace(np.log(0.05), np.log(50.0), 61)
_STEP = 1e-30


def ref_homography_conditions(xy, c, plane):
    plane = np.broadcast_to(plane, np.broadcast_shapes(plane.shape, xy.shape))
    X, Y = plane[..., 0], plane[..., 1]
    x, y = xy[..., 0], xy[..., 1]
    zero, one = np.zeros_like(X), np.ones_like(X)
    rows_u = np.stack([X, Y, one, zero, zero, zero, -x * X, -x * Y], axis=-1)
    rows_v = np.stack([zero, zero, zero, X, Y, one, -y * X, -y * Y], axis=-1)
    A = np.concatenate([rows_u, rows_v], axis=-2)  # (..., 8, 8)
    b = np.concatenate([x, y], axis=-1)
    h = np.linalg.solve(A, b[..., None])[..., 0]
    r1 = np.stack([h[..., 0], h[..., 3], -c * h[..., 6]], axis=-1)
    r2 = np.stack([h[..., 1], h[..., 4], -c * h[..., 7]], axis=-1)
    n1, n2 = np.sum(r1 * r1, -1), np.sum(r2 * r2, -1)
    return np.stack([np.sum(r1 * r2, -1) / np.sqrt(n1 * n2), 0.5 * np.log(n1 / n2)], axis=-1)


def ref_object_conditions(obs, c, plane):
    return ref_homography_conditions(obs.reshape(*obs.shape[:-1], 4, 2), c, plane)


def ref_jacobians(fn, obs, t, params):
    m = obs.shape[-1]
    c = np.exp(t)
    xc = obs[:, None, :] + 1j * _STEP * np.eye(m)  # (n, m, m): row j perturbs x_j
    g = np.asarray(fn(xc, c[:, None], *[p[:, None] for p in params]))  # (n, m, k)
    gt = np.asarray(fn(obs.astype(np.complex128), np.exp(t + 1j * _STEP), *params))
    return gt.real, np.swapaxes(g.imag / _STEP, -1, -2), gt.imag / _STEP


def ref_chi_grid(fn, obs, params):
    n = obs.shape[0]
    g = _GRID.size
    o = np.repeat(obs, g, axis=0)
    t = np.tile(_GRID, n)
    w, B, _ = ref_jacobians(fn, o, t, tuple(np.repeat(p, g, axis=0) for p in params))
    M = B @ np.swapaxes(B, -1, -2)
    with np.errstate(all="ignore"):
        try:
            q = np.einsum("ij,ij->i", w, np.linalg.solve(M, w[..., None])[..., 0])
        except np.linalg.LinAlgError:
            q = np.einsum("ij,ij->i", w, w)
    q = np.where(np.isfinite(q), q, np.inf).reshape(n, g)
    return _GRID[np.argmin(q, axis=-1)]


def ref_iterate(fn, obs, t, estimate, params, iterations=60):
    n = obs.shape[0]
    t = t.copy()
    v = np.zeros_like(obs)
    info = np.full(n, np.nan)
    done = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        va = v[act]
        w, B, A = ref_jacobians(fn, obs[act] + va, t[act], tuple(p[act] for p in params))
        wp = w - np.einsum("nkm,nm->nk", B, va)
        M = B @ np.swapaxes(B, -1, -2)
        rhs = np.concatenate([A[..., None], wp[..., None]], axis=-1)
        sol = np.linalg.solve(M, rhs)  # (n, k, 2)
        info[act] = np.einsum("nk,nk->n", A, sol[..., 0])
        dt = -np.einsum("nk,nk->n", A, sol[..., 1]) / info[act] if estimate else 0.0 * info[act]
        dt = np.clip(np.where(np.isfinite(dt), dt, 0.0), -0.5, 0.5)
        lam = sol[..., 1] + sol[..., 0] * dt[:, None]
        v_new = -np.einsum("nkm,nk->nm", B, lam)
        change = np.maximum(np.abs(dt), np.max(np.abs(v_new - va), axis=-1))
        v[act], t[act] = v_new, t[act] + dt
        done[act] = change < 1e-13
    return t, v, info, done


def ref_solve_conditions(obs, fn, sigma, focal_length=None, params=()):
    n = obs.shape[0]
    s = np.max(np.abs(obs), axis=-1)
    s = np.where(s > 0, s, 1.0)
    o = obs / s[:, None]
    estimate = focal_length is None
    with np.errstate(all="ignore"):
        k = fn(o[:1].astype(np.complex128), np.ones(1), *[p[:1] for p in params]).shape[-1]
        if estimate:
            t0 = ref_chi_grid(fn, o, params)
        else:
            t0 = np.log(np.asarray(focal_length, dtype=np.float64) / s)
        try:
            t, v, info, done = ref_iterate(fn, o, t0, estimate, params)
        except np.linalg.LinAlgError:
            raise DegenerateConfigurationError(
                "the shape conditions are dependent: they do not fix the focal length"
            ) from None
        sig = sigma / s
        chi2 = np.sum(v * v, axis=-1) / sig**2
        code = np.full(n, fc.CODE_OK)
        if estimate:
            code[~(np.sqrt(np.abs(info)) >= fc.MIN_SENSITIVITY)] = fc.CODE_NOT_DETERMINED
            bad = ~done | ~np.isfinite(t) | (t < np.log(1e-3)) | (t > np.log(1e3))
        else:
            bad = ~done
        code[(code == fc.CODE_OK) & bad] = fc.CODE_NO_SOLUTION
        c = np.where(code == fc.CODE_OK, np.exp(t) * s, np.nan)
        sigma_c = c * sig / np.sqrt(info) if estimate else np.zeros(n)
    return fc.ConditionSolution(
        focal_length=c,
        adjusted=(o + v) * s[:, None],
        chi2=chi2,
        dof=k - 1 if estimate else k,
        sigma_focal=sigma_c,
        code=code,
    )


# ---- the problems ----

RNG_SEED = 20261217
SIGMA = 0.5  # photo-frame units (the images are ~100-2000 across)


def _noisy(case, rng, sigma=SIGMA):
    xy = case.photo_points + rng.normal(0.0, sigma, case.photo_points.shape)
    return xy.reshape(-1, 8)


def _object_problem(rng, n, **kwargs):
    case = random_cases(rng, n, **kwargs)
    return _noisy(case, rng), fc.plane_coordinates(case.object_points)


def _mismatch(new, ref, obs, refusals_alike=False):
    """Rows where the two solutions differ: the codes (with ``refusals_alike``, any two
    refusals are alike: a degenerate image's refusal may be either "not determined" or
    "no solution", as its diverging iteration ends); where c was found, the focal lengths
    and standard deviations beyond 1e-10 relative, the adjusted observations beyond 1e-10
    of the image size (v is ~0 on a noise-free row), the chi-square beyond 1e-10 relative
    and absolute (a chi-square of rounding errors)."""
    size = np.max(np.abs(obs), axis=-1)

    def far(a, b, rtol, atol=0.0):
        nan = np.isnan(a) & np.isnan(b)
        with np.errstate(invalid="ignore"):
            return ~nan & ~(np.abs(a - b) <= atol + rtol * np.abs(b))

    values = far(new.focal_length, ref.focal_length, 1e-10)
    values |= far(new.sigma_focal, ref.sigma_focal, 1e-10)
    values |= np.any(far(new.adjusted, ref.adjusted, 0.0, 1e-10 * size[:, None]), axis=-1)
    values |= far(new.chi2, ref.chi2, 1e-10, 1e-10)
    codes = new.code != ref.code
    if refusals_alike:
        codes &= (new.code == fc.CODE_OK) | (ref.code == fc.CODE_OK)
    # a refused row's adjusted observations and chi-square are nobody's output
    return codes | (values & (ref.code == fc.CODE_OK))


def _rows(sol, rows):
    return fc.ConditionSolution(
        sol.focal_length[rows], sol.adjusted[rows], sol.chi2[rows], sol.dof,
        sol.sigma_focal[rows], sol.code[rows],
    )  # fmt: off


def _undetermined(sol):
    """Refused, or a standard deviation of c above c itself: c is not known at all."""
    with np.errstate(invalid="ignore"):
        return (sol.code != fc.CODE_OK) | ~(sol.sigma_focal < sol.focal_length)


def _assert_same(new, ref, obs, what, run_ref, refusals_alike=False):
    """The new solution equals the reference on every row, or (where they differ):

    - equals the reference run on that row alone (refused by it with an error, as the
      stage's batch takes it): the reference's start fell back to ``w^T w`` for the whole
      batch when one row's ``B B^T`` was singular, so a bad row cost the good ones;
    - or, on a row whose c is not known at all (refused, or a standard deviation above c
      in both), equals the reference on its observations changed in their last digits
      (a relative 1e-15 to 6e-15): the reference's result on such a row is decided by
      rounding (a criterion of convergence, 1e-13, met or not within rounding errors).

    Returns the number of rows of the second kind."""
    assert new.dof == ref.dof
    rows = np.flatnonzero(_mismatch(new, ref, obs, refusals_alike))
    rounding = 0
    for i in rows.tolist():
        mine = _rows(new, [i])
        for k in (0, 1, -1, 2, -2, 4, -4, 6, -6):
            try:
                alone = run_ref(i, 1.0 + k * 1e-15)
            except (np.linalg.LinAlgError, DegenerateConfigurationError):
                if mine.code[0] != fc.CODE_OK:  # refused alone (the stage's bisection)
                    break
                continue
            if not _mismatch(mine, alone, obs[[i]], refusals_alike)[0]:
                if k != 0:
                    rounding += 1
                    assert _undetermined(mine)[0] and _undetermined(_rows(ref, [i]))[0], i
                break
        else:
            pytest.fail(f"{what}: row {i} differs from the reference at every rounding")
    return rounding


def _compare(obs, new_fn, ref_fn, params=(), what="", focal_length=None, refusals_alike=False):
    sig = np.full(obs.shape[0], SIGMA)
    new = fc.solve_conditions(obs, new_fn, sig, focal_length, params)
    ref = ref_solve_conditions(obs, ref_fn, sig, focal_length, params)

    def run_ref(i, factor):
        c = None if focal_length is None else focal_length[[i]]
        return ref_solve_conditions(
            obs[[i]] * factor, ref_fn, sig[[i]], c, tuple(p[[i]] for p in params)
        )

    rounding = _assert_same(new, ref, obs, what, run_ref, refusals_alike)
    return new, ref, rounding


@pytest.mark.parametrize("kind", ["general", "near_degenerate", "rectangles", "noise_free"])
def test_object_point_conditions_equal_the_complex_step_reference(kind):
    rng = np.random.default_rng([RNG_SEED, len(kind)])
    if kind == "general":
        obs, plane = _object_problem(rng, 500)
    elif kind == "near_degenerate":  # the optical axis within a degree of the normal
        obs, plane = _object_problem(rng, 300, min_tilt_deg=0.0, max_tilt_deg=1.0)
    elif kind == "rectangles":
        obs, plane = _object_problem(rng, 300, rectangle=True, min_tilt_deg=5.0)
    else:
        case = random_cases(rng, 300)
        obs, plane = case.photo_points.reshape(-1, 8), fc.plane_coordinates(case.object_points)
    _, ref, rounding = _compare(obs, fc.PLANE_CONDITIONS, ref_object_conditions, (plane,), kind)
    if kind == "near_degenerate":  # the reference refuses some of these; so must we
        assert np.any(ref.code == fc.CODE_NOT_DETERMINED)
        assert rounding <= 6  # 2 %, all with c unknown (_assert_same)
    else:
        assert np.mean(ref.code == fc.CODE_OK) > 0.95
        assert rounding <= 0.01 * obs.shape[0]  # all with c unknown (_assert_same)


SHAPES = {
    "angle": {"angle_deg": 80.0},
    "rectangle": "rectangle",
    "diagonals": {"segment_ratio": {"numerator": "P1P3", "denominator": "P2P4", "value": 1.3}},
    "ratio_and_angle": {"width_height_ratio": 1.5, "angle_deg": 70.0},
}


def _shape_problem(rng, n, name, **kwargs):
    """Corners of parallelograms that have the named shape exactly (angle 80 deg, 90 deg,
    diagonal ratio 1.3, ratio 1.5 at 70 deg), seen by random cameras, with noise."""
    case = random_cases(rng, n, **kwargs)
    w, h = case.width_height_ratio, np.ones(n)
    if name in ("angle", "rectangle"):
        angle = np.full(n, np.radians(80.0 if name == "angle" else 90.0))
    elif name == "diagonals":  # |d1|^2 / |d2|^2 = (w^2 + h^2 + 2wh cos a) / (... - ...)
        q = 1.3**2
        cos = (q - 1) * (w * w + h * h) / (2 * w * h * (q + 1))
        keep = np.abs(cos) < 0.95
        w, h, cos = w[keep], h[keep], cos[keep]
        angle = np.arccos(cos)
    else:
        w, angle = np.full(n, 1.5), np.full(n, np.radians(70.0))
    obj = parallelogram(w * 3.0, h * 3.0, angle)
    scaled = random_cases(rng, obj.shape[0], **kwargs)
    cam = FrameCamera(scaled.focal_length, scaled.projection_centre, scaled.rotation_matrix)
    offset = obj.mean(axis=-2, keepdims=True) - scaled.object_points.mean(axis=-2, keepdims=True)
    xy = cam.project(obj - offset)
    return (xy + rng.normal(0.0, SIGMA, xy.shape)).reshape(-1, 8), scaled.focal_length


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("given", [False, True])
def test_shape_conditions_equal_the_reference(name, given):
    rng = np.random.default_rng([RNG_SEED, len(name), int(given)])
    obs, true_c = _shape_problem(rng, 300, name)
    conditions = parse_shape_spec(SHAPES[name]).conditions
    fn = partial(corner_conditions, conditions=conditions)
    c = true_c * rng.uniform(0.9, 1.1, obs.shape[0]) if given else None  # 10 % off
    new_fn = CornerConditions(conditions)
    _, ref, rounding = _compare(obs, new_fn, fn, focal_length=c, what=name)
    assert np.mean(ref.code == fc.CODE_OK) > 0.9
    assert rounding <= 0.01 * obs.shape[0]


def test_refused_rows_are_refused_alike_and_cost_the_others_nothing():
    rng = np.random.default_rng([RNG_SEED, 7])
    obs, plane = _object_problem(rng, 40)
    bad = obs.copy()
    bad[::4, 4:6] = 0.5 * (bad[::4, 2:4] + bad[::4, 6:8])  # P3 on the line P2P4
    bad[1::4] *= 1e-9  # a view of a point: the corners almost coincide
    bad[2::4, :2] = np.nan
    new, _, _ = _compare(
        bad, fc.PLANE_CONDITIONS, ref_object_conditions, (plane,), "bad", refusals_alike=True
    )
    alone, _, _ = _compare(obs[3::4], fc.PLANE_CONDITIONS, ref_object_conditions, (plane[3::4],))
    np.testing.assert_array_equal(new.focal_length[3::4], alone.focal_length)
    assert np.all(new.code[2::4] != fc.CODE_OK)


def test_exactly_dependent_conditions_raise_alike():
    """Two identical conditions: B B^T singular, np.linalg.solve's LinAlgError in the
    reference, the stage's one-sentence error in both."""
    rng = np.random.default_rng([RNG_SEED, 8])
    obs, _ = _shape_problem(rng, 20, "angle")
    angle = parse_shape_spec({"angle_deg": 80.0}).conditions

    def twice(o, c):
        g = corner_conditions(o, c, angle)
        return np.concatenate([g, g], axis=-1)

    for solve in (fc.solve_conditions, ref_solve_conditions):
        with pytest.raises(DegenerateConfigurationError, match="dependent"):
            solve(obs, twice, np.ones(20), np.full(20, 1000.0))


def test_homography_and_its_derivatives_against_opencv_and_the_complex_step():
    rng = np.random.default_rng([RNG_SEED, 9])
    obs, plane = _object_problem(rng, 50)
    h, _dh = fc._homography_derivatives(obs, plane)
    for i in range(obs.shape[0]):
        H = cv2.getPerspectiveTransform(
            plane[i].astype(np.float32), obs[i].reshape(4, 2).astype(np.float32)
        )
        np.testing.assert_allclose(h[i], (H / H[2, 2]).ravel()[:8], rtol=1e-4, atol=1e-6)
    # the linearisation at three focal lengths against the complex step of the conditions
    t = np.log(rng.uniform(500.0, 3000.0, (50, 3)))
    g, B, A = fc.PLANE_CONDITIONS.linearise(obs, t, (plane,))
    for j in range(3):
        gr, Br, Ar = ref_jacobians(ref_object_conditions, obs, t[:, j], (plane,))
        np.testing.assert_allclose(g[:, j], gr, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(B[:, j], Br, rtol=1e-9, atol=1e-12 * np.abs(Br).max())
        np.testing.assert_allclose(A[:, j], Ar, rtol=1e-9, atol=1e-12 * np.abs(Ar).max())


@pytest.mark.parametrize("k", [1, 2, 3])
def test_a_row_singular_on_the_grid_costs_the_others_nothing(k):
    """Row 0's B B^T is singular at one grid value: its whole grid is scored by w^T w (as
    the reference scored it alone); the other rows keep w^T (B B^T)^-1 w (the reference
    scored every row of the batch by w^T w then: the refused rows' test shows a row that
    it cost)."""
    rng = np.random.default_rng([RNG_SEED, 10 + k])
    B = rng.normal(size=(5, 61, k, 8))
    B[0, 30, -1] = 0.0  # a condition with no derivative there
    w = rng.normal(size=(5, 61, k))
    M = np.einsum("ngkm,nglm->ngkl", B, B)
    with np.errstate(divide="ignore", invalid="ignore"):  # as _chi_grid calls it
        q = fc._quadratic_by_rows(M, w).reshape(5, 61)
    np.testing.assert_allclose(q[0], np.sum(w[0] ** 2, axis=-1), rtol=1e-14)
    expected = np.einsum("ngk,ngk->ng", w[1:], np.linalg.solve(M[1:], w[1:, ..., None])[..., 0])
    np.testing.assert_allclose(q[1:], expected, rtol=1e-10)
    with pytest.raises(np.linalg.LinAlgError):  # as the reference's solve did, for the batch
        np.linalg.solve(M, w[..., None])
