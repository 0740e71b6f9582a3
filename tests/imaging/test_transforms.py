"""Plane transformations and their estimation from point pairs against scikit-image.

Conventions compared: scikit-image's transforms map (col, row) -> (x, y) with pixel centres at
integers, as ours do.
"""

import numpy as np
import pytest
import skimage.transform as skt
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.imaging import (
    AffineTransform,
    BilinearTransform,
    ConformalTransform,
    ProjectiveTransform,
    transform_class,
)

RNG = np.random.default_rng(20261212)
H_TRUE = np.array([[1.05, 0.12, 14.0], [-0.08, 0.93, -9.0], [2e-4, -1.5e-4, 1.0]])
SKIMAGE = {
    "affine": skt.AffineTransform,
    "conformal": skt.SimilarityTransform,
    "projective": skt.ProjectiveTransform,
}


def control_points(n: int = 25, noise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    src = RNG.uniform(0.0, 500.0, (n, 2))
    dst = skt.ProjectiveTransform(matrix=H_TRUE)(src) + RNG.normal(0.0, noise, (n, 2))
    return src, dst


def exact_pairs(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Control points mapped by a known skimage transform of the kind ``name``."""
    src = RNG.uniform(0.0, 500.0, (12, 2))
    if name == "affine":
        ref = skt.AffineTransform(scale=(1.1, 0.9), rotation=0.3, shear=0.1, translation=(5, -7))
    elif name == "conformal":
        ref = skt.SimilarityTransform(scale=1.3, rotation=-0.4, translation=(20, 3))
    else:
        ref = skt.ProjectiveTransform(matrix=H_TRUE)
    return src, ref(src), ref.params / ref.params[2, 2]


# -- smoke and shape ------------------------------------------------------------------------
def test_identity_and_batched_shapes():
    for cls in (BilinearTransform, AffineTransform, ConformalTransform, ProjectiveTransform):
        t = cls.identity()
        p = RNG.normal(size=(3, 4, 2))
        assert t(p).shape == (3, 4, 2)
        assert np.array_equal(t(p), p)
        assert np.allclose(t.inverse(p), p, atol=1e-12)


# -- accuracy against scikit-image ------------------------------------------------------------
@pytest.mark.parametrize("name", ["affine", "conformal", "projective"])
def test_estimate_exact_matches_skimage(name):
    src, dst, matrix = exact_pairs(name)
    ours = transform_class(name).estimate(src, dst)
    theirs = SKIMAGE[name].from_estimate(src, dst)
    assert np.allclose(ours.matrix, theirs.params / theirs.params[2, 2], rtol=1e-9, atol=1e-9)
    assert np.allclose(ours.matrix, matrix, rtol=1e-9, atol=1e-9)
    assert np.all(ours.residuals(src, dst) < 1e-8)  # pixels
    # application and inverse against skimage's
    p = RNG.uniform(-50, 550, (100, 2))
    assert np.allclose(ours(p), theirs(p), atol=1e-8)  # 1e-8 px
    assert np.allclose(ours.inverse(p), theirs.inverse(p), atol=1e-8)


def test_estimate_noisy_conformal_matches_skimage_and_affine_is_least_squares():
    src, dst = control_points(40, noise=0.7)
    # Similarity: both solve the same linear least squares problem.
    ours = ConformalTransform.estimate(src, dst)
    theirs = skt.SimilarityTransform.from_estimate(src, dst)
    assert np.allclose(ours.matrix, theirs.params, rtol=1e-9, atol=1e-9)
    assert np.allclose(ours.residuals(src, dst), theirs.residuals(src, dst), atol=1e-9)  # px
    # Affine: ours is ordinary least squares on the residuals, so its sum of squares is the
    # minimum; skimage's total least squares (SVD) may only be as good or worse.
    aff = AffineTransform.estimate(src, dst)
    ska = skt.AffineTransform.from_estimate(src, dst)
    assert np.sum(aff.residuals(src, dst) ** 2) <= np.sum(ska.residuals(src, dst) ** 2) + 1e-9
    design = np.column_stack([np.ones(len(src)), src])
    ref, *_ = np.linalg.lstsq(design, dst, rcond=None)
    assert np.allclose(aff.matrix[:2], ref.T[:, [1, 2, 0]], atol=1e-9)


def test_estimate_noisy_projective_close_to_skimage():
    src, dst = control_points(40, noise=0.5)
    ours = ProjectiveTransform.estimate(src, dst)
    theirs = skt.ProjectiveTransform.from_estimate(src, dst)
    # Both are normalised DLT; the normalisations differ in detail, so the algebraic optima
    # differ slightly: residuals agree to 1e-3 px, the RMS residual is near the noise.
    assert np.allclose(ours.residuals(src, dst), theirs.residuals(src, dst), atol=1e-3)
    assert 0.3 < np.sqrt(np.mean(ours.residuals(src, dst) ** 2)) < 0.8


def test_bilinear_estimate_and_newton_inverse_round_trip():
    a = np.array([3.0, 1.02, 0.07, 2e-4, -5.0, -0.05, 0.97, -1.5e-4, 0, 0])
    t = BilinearTransform(a)
    src = RNG.uniform(0, 512, (30, 2))
    fit = BilinearTransform.estimate(src, t(src))
    assert np.allclose(fit.coefficients, a, rtol=1e-9, atol=1e-12)
    grid = np.stack(np.meshgrid(np.arange(0, 512, 8.0), np.arange(0, 512, 8.0)), -1)
    assert np.allclose(t.inverse(t(grid)), grid, atol=1e-8)  # 1e-8 px
    # eq. (5) written out for one point
    c, r = 100.0, 200.0
    x = a[0] + a[1] * c + a[2] * r + a[3] * c * r
    y = a[4] + a[5] * c + a[6] * r + a[7] * c * r
    assert np.allclose(t([c, r]), [x, y], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),
    st.lists(st.floats(-1e-3, 1e-3), min_size=2, max_size=2),
)
def test_hypothesis_bilinear_and_projective_round_trips(lin, quad):
    d1, d2, d5, d6, t0, t4 = lin
    points = np.stack(np.meshgrid(np.linspace(0, 100, 7), np.linspace(0, 100, 7)), -1)
    b = BilinearTransform([40 * t0, 1 + d1, d2, quad[0], 40 * t4, d5, 1 + d6, quad[1], 0, 0])
    try:
        back = b.inverse(b(points))
    except DegenerateConfigurationError:
        return  # the mapping folds inside the grid: refusing is the right answer
    assert np.allclose(back, points, atol=1e-7)
    p = ProjectiveTransform([40 * t0, 1 + d1, d2, 0, 40 * t4, d5, 1 + d6, 0, quad[0], quad[1]])
    assert np.allclose(p.inverse(p(points)), points, atol=1e-7)


def test_conformal_coupling_and_parameters():
    t = ConformalTransform.from_parameters(5.0, 0.8, 0.6, -2.0)
    a = t.coefficients
    assert a[6] == a[1] and a[5] == -a[2]
    # a similarity: distances scale by sqrt(a1^2 + a2^2) = 1
    p, q = np.array([0.0, 0.0]), np.array([3.0, 4.0])
    assert np.isclose(np.linalg.norm(t(q) - t(p)), 5.0)
    with pytest.raises(InputError, match="a6 = a1"):
        ConformalTransform([0, 1, 0, 0, 0, 0, 2, 0, 0, 0])


# -- exceptions -----------------------------------------------------------------------------
def test_errors():
    with pytest.raises(DegenerateConfigurationError, match="at least 3"):
        AffineTransform.estimate([[0, 0], [1, 1]], [[0, 0], [1, 1]])
    line = np.array([[0.0, 0], [1, 1], [2, 2], [3, 3], [4, 4]])
    for cls in (AffineTransform, BilinearTransform, ProjectiveTransform):
        with pytest.raises(DegenerateConfigurationError):
            cls.estimate(line, line * 2)
    with pytest.raises(InputError, match="a3 must be 0"):
        AffineTransform([0, 1, 0, 0.1, 0, 0, 1, 0, 0, 0])
    with pytest.raises(InputError, match="same shape"):
        AffineTransform.estimate(np.zeros((4, 2)), np.zeros((5, 2)))
    with pytest.raises(InputError, match="valid choices"):
        transform_class("helmert")
    with pytest.raises(DegenerateConfigurationError, match="singular"):
        AffineTransform([0, 1, 2, 0, 0, 2, 4, 0, 0, 0]).inverse([[1.0, 1.0]])


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["bilinear", "affine", "conformal", "projective"]),
    st.lists(st.floats(-0.5, 0.5), min_size=8, max_size=8),
    st.integers(0, 2**32 - 1),
)
def test_hypothesis_estimate_recovers_exact_parameters(kind, p, seed):
    """Exact control points of a random transformation of each kind give it back."""
    a = np.zeros(10)
    a[[0, 1, 2, 4, 5, 6]] = [50 * p[0], 1 + p[1], p[2], 50 * p[3], p[4], 1 + p[5]]
    if kind == "bilinear":
        a[3], a[7] = 1e-3 * p[6], 1e-3 * p[7]
    if kind == "projective":
        a[8], a[9] = 1e-3 * p[6], 1e-3 * p[7]
    if kind == "conformal":
        a[5], a[6] = -a[2], a[1]
    cls = transform_class(kind)
    truth = cls(a)
    src = np.random.default_rng(seed).uniform(0, 100, (15, 2))
    fit = cls.estimate(src, truth(src))
    # same mapping over the area (1e-6 px), whatever the conditioning of the coefficients
    grid = np.stack(np.meshgrid(np.linspace(0, 100, 5), np.linspace(0, 100, 5)), -1)
    assert np.allclose(fit(grid), truth(grid), atol=1e-6)
    assert fit.residuals(src, truth(src)).max() < 1e-6
