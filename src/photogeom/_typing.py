"""The array types of photogeom, declared once.

Every module annotates float64 arrays as :data:`FloatArray`; shapes are written in the
docstrings (``(..., 4, 2)``), as numpy's typing cannot express them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "ComplexArray", "FloatArray", "IntArray"]

#: A float64 array of any shape.
FloatArray = NDArray[np.float64]
#: A complex128 array (complex-step derivatives).
ComplexArray = NDArray[np.complex128]
#: A boolean array (masks).
BoolArray = NDArray[np.bool_]
#: A platform-integer array (indices, status codes).
IntArray = NDArray[np.intp]
