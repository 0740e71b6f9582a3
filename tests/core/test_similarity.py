"""3-D similarity (absolute orientation), photogeom.core.similarity."""

import numpy as np
import pytest

from photogeom.core.rotation import matrix_from_quaternion
from photogeom.core.similarity import similarity_transform
from photogeom.errors import DegenerateConfigurationError, InputError

RNG = np.random.default_rng(1991)


def test_recovers_a_batch_of_similarities_exactly():
    n = 300
    R = matrix_from_quaternion(RNG.normal(size=(n, 4)))
    s = RNG.uniform(0.1, 10, n)
    t = RNG.normal(0, 100, (n, 3))
    A = RNG.normal(0, 5, (n, 6, 3))
    B = s[:, None, None] * np.einsum("nij,nkj->nki", R, A) + t[:, None]
    sim = similarity_transform(A, B)
    np.testing.assert_allclose(sim.rotation_matrix, R, atol=1e-12)
    np.testing.assert_allclose(sim.scale, s, rtol=1e-12)
    np.testing.assert_allclose(sim.translation, t, atol=1e-9)  # object units
    np.testing.assert_allclose(sim(A), B, atol=1e-9)
    assert np.abs(sim.residuals).max() < 1e-9


def test_weights_ignore_an_outlier_and_reflection_is_excluded():
    R = matrix_from_quaternion([0.3, -0.2, 0.9, 0.1])
    A = RNG.normal(size=(8, 3))
    B = 2.0 * A @ R.T + [1.0, 2.0, 3.0]
    B[0] += 50.0
    w = np.ones(8)
    w[0] = 0.0
    sim = similarity_transform(A, B, weights=w)
    np.testing.assert_allclose(sim.rotation_matrix, R, atol=1e-12)
    mirrored = similarity_transform(A, -A)  # a reflection is the best fit: forced proper
    assert np.linalg.det(mirrored.rotation_matrix) > 0


def test_rigid_and_planar_points():
    R = matrix_from_quaternion([1.0, 0.1, 0.2, 0.3])
    A = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])
    B = A @ R.T + 5
    sim = similarity_transform(A, B, with_scale=False)
    assert sim.scale == 1.0
    np.testing.assert_allclose(sim.rotation_matrix, R, atol=1e-12)


def test_bad_input():
    A = RNG.normal(size=(5, 3))
    with pytest.raises(InputError, match="expected 5 points"):
        similarity_transform(A, A[:4])
    with pytest.raises(InputError, match="at least 3"):
        similarity_transform(A[:2], A[:2])
    with pytest.raises(InputError, match="non-negative"):
        similarity_transform(A, A, weights=-np.ones(5))
    line = np.outer(np.arange(5.0), [1, 2, 3])
    with pytest.raises(DegenerateConfigurationError, match="one line"):
        similarity_transform(line, line)
    with pytest.raises(InputError, match="NaN or inf"):
        similarity_transform(np.full((4, 3), np.nan), A[:4])
