"""The package's exceptions: one failure style for single problems.

Every public function validates its input and raises one of these with a sentence that
names the problem (expected versus actual). Batch solvers never raise for a bad row; they
report a per-row status instead (see :func:`photogeom.parallelogram.orient_parallelogram`).
"""

from __future__ import annotations

__all__ = ["DegenerateConfigurationError", "InputError", "PhotogeomError"]


class PhotogeomError(Exception):
    """Base class of all errors raised by photogeom.

    Examples
    --------
    >>> from photogeom.errors import InputError, PhotogeomError
    >>> issubclass(InputError, PhotogeomError)
    True
    """


class InputError(PhotogeomError, ValueError):
    """The input has the wrong shape, type, range, or contains NaN or inf.

    Examples
    --------
    >>> from photogeom.core.validation import as_positive
    >>> from photogeom.errors import InputError
    >>> try:
    ...     as_positive(-1.0, "focal_length")
    ... except ValueError as exc:  # an InputError is a ValueError
    ...     print(type(exc).__name__, exc)
    InputError focal_length: must be positive, got -1
    """


class DegenerateConfigurationError(PhotogeomError, ArithmeticError):
    """The input is well-formed, but the geometry does not determine the answer.

    Examples: three image corners on one line, the optical axis perpendicular to the
    parallelogram when the focal length is to be estimated, object coordinates that do not
    fix the datum.

    Examples
    --------
    >>> from photogeom.core.quadrilateral import check_quadrilateral
    >>> from photogeom.errors import DegenerateConfigurationError
    >>> try:
    ...     check_quadrilateral([[0, 0], [1, 1], [2, 2], [0, 1]])
    ... except ArithmeticError as exc:  # a DegenerateConfigurationError is an ArithmeticError
    ...     print(type(exc).__name__)
    DegenerateConfigurationError
    """
