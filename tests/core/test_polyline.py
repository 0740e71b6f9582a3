"""Parts joined by NaN rows (core.polyline.join_parts and its two users)."""

import numpy as np
import pytest

from photogeom.core.polyline import join_parts
from photogeom.errors import InputError
from photogeom.lab.drawing import join_polylines
from photogeom.lab.scenes.base import polyline3d


def test_parts_are_separated_by_one_nan_row_and_empty_parts_skipped():
    a, b = np.arange(6.0).reshape(3, 2), np.array([[9.0, 9.0]])
    out = join_parts([a, np.empty((0, 2)), b], 2)
    assert out.shape == (5, 2)
    assert np.array_equal(out[:3], a) and np.all(np.isnan(out[3])) and np.array_equal(out[4], b[0])
    assert join_parts([], 3).shape == (0, 3)


def test_single_points_and_the_two_wrappers():
    assert np.array_equal(polyline3d([[1.0, 2.0, 3.0]]), [[1.0, 2.0, 3.0]])
    assert join_polylines([np.zeros((2, 3)), np.ones((1, 3))]).shape == (4, 3)
    assert join_polylines([]).shape == (0, 2)


def test_a_part_of_the_wrong_shape_is_named():
    with pytest.raises(InputError, match="part 1: expected an array of shape"):
        polyline3d([np.zeros((2, 3)), np.zeros((2, 2))])
