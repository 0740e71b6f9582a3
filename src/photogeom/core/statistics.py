"""The two distribution tails that the tests of photogeom need, in numpy alone.

- :func:`normal_two_sided_p`: the two-sided p-value of a standard normal statistic,
  ``erfc(|z| / sqrt(2))`` (the rectangularity test, van den Heuvel 1997, eq. 20);
- :func:`chi2_sf`: the survival function of the chi-square distribution with an integer
  number of degrees of freedom (the global test of an adjustment of conditions).

For integer degrees of freedom the chi-square tail is a finite sum (Abramowitz & Stegun
26.4.4 and 26.4.5), evaluated term by term in the log domain, so neither cancellation nor
overflow occurs; ``erfc`` is the C library's (``math.erfc``), element by element. This keeps
scipy out of the light install; the tests compare both with scipy.special.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.errors import InputError

__all__ = ["MAX_DEGREES_OF_FREEDOM", "chi2_sf", "erfc", "normal_two_sided_p"]

#: The largest number of degrees of freedom :func:`chi2_sf` accepts (its cost is linear in it).
MAX_DEGREES_OF_FREEDOM = 10_000

_erfc = np.frompyfunc(math.erfc, 1, 1)


def erfc(x: ArrayLike) -> FloatArray:
    """The complementary error function, element by element.

    Parameters
    ----------
    x : array-like, shape (...)

    Returns
    -------
    ndarray, shape (...)
        ``erfc(x) = 1 - erf(x)``, float64 (NaN stays NaN).

    Examples
    --------
    >>> from photogeom.core.statistics import erfc
    >>> [round(float(v), 6) for v in erfc([0.0, 1.0, 3.0])]
    [1.0, 0.157299, 2.2e-05]
    """
    a = np.asarray(x, dtype=np.float64)
    return np.asarray(_erfc(a), dtype=np.float64).reshape(a.shape)


def normal_two_sided_p(z: ArrayLike) -> FloatArray:
    """Two-sided p-value ``P(|N(0, 1)| >= |z|) = erfc(|z| / sqrt(2))``.

    Examples
    --------
    >>> from photogeom.core.statistics import normal_two_sided_p
    >>> round(float(normal_two_sided_p(1.959964)), 4)
    0.05
    """
    return erfc(np.abs(np.asarray(z, dtype=np.float64)) / math.sqrt(2.0))


def chi2_sf(x: ArrayLike, dof: int) -> FloatArray:
    """Survival function ``P(X >= x)`` of a chi-square variable with ``dof`` degrees of freedom.

    Parameters
    ----------
    x : array-like, shape (...)
        Values of the statistic (x <= 0 gives 1).
    dof : int
        Degrees of freedom, 1 <= dof <= :data:`MAX_DEGREES_OF_FREEDOM`.

    Returns
    -------
    ndarray, shape (...)
        The upper-tail probability, float64; equal to ``scipy.special.gammaincc(dof / 2,
        x / 2)`` to about 1e-13 relative.

    Examples
    --------
    >>> from photogeom.core.statistics import chi2_sf
    >>> round(float(chi2_sf(3.841459, 1)), 4), round(float(chi2_sf(5.991465, 2)), 4)
    (0.05, 0.05)
    """
    k = _check_dof(dof)
    y = 0.5 * np.maximum(np.asarray(x, dtype=np.float64), 0.0)  # NaN stays NaN
    finite = np.isfinite(y)
    y_safe = np.where(finite, y, 0.0)
    with np.errstate(divide="ignore"):
        log_y = np.log(y_safe)
    if k % 2 == 0:  # A&S 26.4.4: exp(-y) * sum_{j < k/2} y^j / j!
        total, powers = np.exp(-y_safe), [float(j) for j in range(1, k // 2)]
    else:  # A&S 26.4.5: erfc(sqrt(y)) + exp(-y) * sum_{j=1}^{(k-1)/2} y^(j-1/2) / Gamma(j+1/2)
        total, powers = erfc(np.sqrt(y_safe)), [j - 0.5 for j in range(1, (k - 1) // 2 + 1)]
    for a in powers:  # the term y^a e^-y / Gamma(a + 1), in the log domain
        term = np.exp(-y_safe + a * log_y - math.lgamma(a + 1.0))
        total = total + np.where(y_safe > 0, term, 0.0)
    total = np.minimum(total, 1.0)
    return np.where(finite, total, np.where(np.isnan(y), np.nan, 0.0))


def _check_dof(dof: int) -> int:
    if isinstance(dof, bool) or not isinstance(dof, int | np.integer):
        raise InputError(f"dof: expected an integer, got {type(dof).__name__}")
    if not 1 <= int(dof) <= MAX_DEGREES_OF_FREEDOM:
        raise InputError(f"dof: expected 1 to {MAX_DEGREES_OF_FREEDOM}, got {int(dof)}")
    return int(dof)
