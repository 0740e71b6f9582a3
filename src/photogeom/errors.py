"""The package's exceptions: one failure style for single problems.

Every public function validates its input and raises one of these with a sentence that
names the problem (expected versus actual). Batch solvers never raise for a bad row; they
report a per-row status instead (see :mod:`photogeom.parallelogram._orient`).
"""

from __future__ import annotations

__all__ = ["DegenerateConfigurationError", "InputError", "PhotogeomError"]


class PhotogeomError(Exception):
    """Base class of all errors raised by photogeom."""


class InputError(PhotogeomError, ValueError):
    """The input has the wrong shape, type, range, or contains NaN or inf."""


class DegenerateConfigurationError(PhotogeomError, ArithmeticError):
    """The input is well-formed, but the geometry does not determine the answer.

    Examples: three image corners on one line, the optical axis perpendicular to the
    parallelogram when the focal length is to be estimated, object coordinates that do not
    fix the datum.
    """
