"""Rotations against OpenCV (cv2.Rodrigues) and van den Heuvel (1997), eq. (24)."""

import cv2
import numpy as np
import pytest

from photogeom.core.rotation import (
    cayley_from_matrix,
    matrix_from_cayley,
    matrix_from_opk,
    matrix_from_quaternion,
    matrix_from_rotvec,
    opk_from_matrix,
    quaternion_from_matrix,
    rotvec_from_matrix,
    skew,
)
from photogeom.errors import InputError

RNG = np.random.default_rng(20261212)


def random_opk(n: int) -> np.ndarray:
    return RNG.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], (n, 3))


def test_opk_round_trip_and_factor_order():
    opk = random_opk(200)
    R = matrix_from_opk(opk)
    assert np.allclose(opk_from_matrix(R), opk, atol=1e-12)
    o, p, k = opk[0]
    Ro = np.array([[1, 0, 0], [0, np.cos(o), -np.sin(o)], [0, np.sin(o), np.cos(o)]])
    Rp = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rk = np.array([[np.cos(k), -np.sin(k), 0], [np.sin(k), np.cos(k), 0], [0, 0, 1]])
    assert np.allclose(R[0], Ro @ Rp @ Rk, atol=1e-15)


def test_cayley_is_eq24():
    R = matrix_from_opk(random_opk(50))
    q = cayley_from_matrix(R)
    assert np.allclose(matrix_from_cayley(q), R, atol=1e-12)
    S = skew(q[3])
    assert np.allclose(np.linalg.inv(np.eye(3) - S) @ (np.eye(3) + S), R[3], atol=1e-12)


def test_quaternion_and_rotvec_against_opencv():
    R = matrix_from_opk(random_opk(50))
    assert np.allclose(matrix_from_quaternion(quaternion_from_matrix(R)), R, atol=1e-12)
    rv = rotvec_from_matrix(R)
    for r, M in zip(rv, R, strict=True):
        assert np.allclose(cv2.Rodrigues(r)[0], M, atol=1e-12)
    assert np.allclose(matrix_from_rotvec(rv), R, atol=1e-12)


def test_bad_rotation_input_names_the_problem():
    with pytest.raises(InputError, match="NaN"):
        matrix_from_opk([np.nan, 0, 0])
