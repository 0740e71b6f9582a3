"""Least squares with condition equations, and the test of the conditions.

The observations ``l`` (shape (..., n)) with cofactor ``sigma^2 I`` must satisfy ``r``
conditions ``g(l + v) = 0``. The minimum-norm corrections are found by the iterated
linearisation (Gauss-Helmert model without unknowns)::

    B_k = dg/dl at l + v_k
    v_{k+1} = B_k^T (B_k B_k^T)^-1 (B_k v_k - g(l + v_k))

and, before adjustment, the misclosure ``w = g(l)`` is tested with
``T = w^T (sigma^2 B B^T)^-1 w ~ chi^2(r)`` under the null hypothesis that the conditions
hold. Jacobians are computed by the complex step ``Im g(l + i h e_j) / h`` (exact to
machine precision), so the condition functions must be written with analytic operations
only (``+ - * /``, ``sqrt``, ``np.cross``; no ``abs``, ``norm``, ``arctan2``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import BoolArray, FloatArray, IntArray
from photogeom.core.statistics import chi2_sf
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError

__all__ = [
    "AdjustmentResult",
    "ConditionTest",
    "adjust_conditions",
    "complex_step_jacobian",
    "conditions_test",
]

ConditionFunction = Callable[..., NDArray[np.complex128]]
JacobianFunction = Callable[..., tuple[FloatArray, FloatArray]]

_STEP = 1e-30  # complex step; any tiny value gives the derivative to machine precision


def complex_step_jacobian(
    func: ConditionFunction, x: ArrayLike, params: Sequence[ArrayLike] = ()
) -> tuple[FloatArray, FloatArray]:
    """Value and Jacobian of ``func`` at ``x`` by the complex step.

    Parameters
    ----------
    func : callable
        ``func(x, *params)`` maps complex arrays of shape (..., n) to shape (..., m),
        analytically; it must broadcast over leading dimensions.
    x : array-like, shape (..., n)
    params : sequence of array-like, each of shape (...)
        Per-problem constants passed to ``func`` (broadcast against x's leading shape).

    Returns
    -------
    value : ndarray, shape (..., m)
    jacobian : ndarray, shape (..., m, n)

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.adjustment import complex_step_jacobian
    >>> value, jac = complex_step_jacobian(lambda x: x[..., :1] * x[..., 1:], [3.0, 4.0])
    >>> value, jac  # d(x0 x1) / d(x0, x1) = (x1, x0)
    (array([12.]), array([[4., 3.]]))
    """
    x = as_array(x, "x", (None,))
    n = x.shape[-1]
    lead = x.shape[:-1]
    ps = [np.broadcast_to(np.asarray(p, dtype=np.float64), lead) for p in params]
    xc = x[..., None, :] + 1j * _STEP * np.eye(n)  # (..., n, n): row j perturbs x_j
    g = np.asarray(func(xc, *[p[..., None] for p in ps]))  # (..., n, m)
    value = np.asarray(func(x.astype(np.complex128), *ps)).real
    return value, np.swapaxes(g.imag / _STEP, -1, -2)


@dataclass(frozen=True)
class ConditionTest:
    """Test of ``r`` condition equations.

    Attributes
    ----------
    chi2 : ndarray, shape (...)
        ``w^T (sigma^2 B B^T)^-1 w``; chi-square with ``dof`` degrees of freedom under H0.
    dof : int
        The number of conditions r.
    p_value : ndarray, shape (...)
        Probability of a chi2 at least this large under H0.
    accepted : ndarray of bool, shape (...)
        ``p_value >= alpha``.
    alpha : float

    Examples
    --------
    >>> from photogeom.core.adjustment import conditions_test
    >>> test = conditions_test([0.3], [[1.0, 1.0, 1.0]], sigma=0.1)
    >>> round(float(test.chi2), 6), test.dof, bool(test.accepted)
    (3.0, 1, True)
    """

    chi2: FloatArray
    dof: int
    p_value: FloatArray
    accepted: NDArray[np.bool_]
    alpha: float


def _solve_normal(B: FloatArray, rhs: FloatArray) -> FloatArray:
    """``B^T (B B^T)^-1 rhs`` for B (..., r, n), rhs (..., r); raises if B B^T is singular."""
    if B.shape[-2] == 1:  # one condition: B B^T is the squared norm of the gradient
        n2 = np.sum(B[..., 0, :] ** 2, axis=-1)
        if np.any(~(n2 > 0) | ~np.isfinite(n2)):
            raise DegenerateConfigurationError(
                "the condition equation is insensitive to the observations"
            )
        return B[..., 0, :] * (rhs[..., 0] / n2)[..., None]
    N = B @ np.swapaxes(B, -1, -2)
    cond = np.linalg.cond(N)
    if np.any(~np.isfinite(cond) | (cond > 1e14)):
        raise DegenerateConfigurationError(
            "the condition equations are dependent or insensitive to the observations"
        )
    k = np.linalg.solve(N, rhs[..., None])[..., 0]
    return np.einsum("...rn,...r->...n", B, k)


def conditions_test(
    misclosure: ArrayLike, jacobian: ArrayLike, sigma: ArrayLike = 1.0, alpha: float = 0.05
) -> ConditionTest:
    """Chi-square test of condition misclosures.

    Parameters
    ----------
    misclosure : array-like, shape (..., r)
        ``w = g(l)`` at the observations.
    jacobian : array-like, shape (..., r, n)
        ``B = dg/dl``.
    sigma : float or array-like, shape (...)
        Standard deviation of each observation (all uncorrelated, equal precision).
    alpha : float
        Significance level, 0 < alpha < 1.

    Examples
    --------
    >>> from photogeom.core.adjustment import conditions_test
    >>> # three angles with sigma 0.01 rad that miss their sum by 0.05 rad: chi2 = 8.33
    >>> test = conditions_test([0.05], [[1.0, 1.0, 1.0]], sigma=0.01, alpha=0.05)
    >>> round(float(test.chi2), 2), round(float(test.p_value), 4), bool(test.accepted)
    (8.33, 0.0039, False)
    """
    w = as_array(misclosure, "misclosure", (None,))
    B = as_array(jacobian, "jacobian", (None, None))
    s = as_positive(sigma, "sigma")
    if not 0.0 < alpha < 1.0:
        raise InputError(f"alpha: must lie between 0 and 1, got {alpha:g}")
    N = B @ np.swapaxes(B, -1, -2) * (s**2)[..., None, None]
    chi2 = np.einsum("...r,...r->...", w, np.linalg.solve(N, w[..., None])[..., 0])
    r = w.shape[-1]
    p = chi2_sf(chi2, r)
    return ConditionTest(chi2=chi2, dof=r, p_value=p, accepted=p >= alpha, alpha=float(alpha))


@dataclass(frozen=True)
class AdjustmentResult:
    """Result of :func:`adjust_conditions`.

    Attributes
    ----------
    adjusted : ndarray, shape (..., n)
        ``l + v``, satisfying the conditions.
    residuals : ndarray, shape (..., n)
        The corrections ``v``.
    test : ConditionTest
        The test of the misclosure before adjustment.
    iterations : int

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.adjustment import adjust_conditions
    >>> res = adjust_conditions([1.0, 2.0, 0.5], lambda x: x[..., :1] + x[..., 1:2] - x[..., 2:])
    >>> res.adjusted.round(12), res.iterations
    (array([0.16666667, 1.16666667, 1.33333333]), 2)
    """

    adjusted: FloatArray
    residuals: FloatArray
    test: ConditionTest
    iterations: int


def adjust_conditions(
    observations: ArrayLike,
    condition: ConditionFunction,
    *,
    params: Sequence[ArrayLike] = (),
    sigma: ArrayLike = 1.0,
    alpha: float = 0.05,
    max_iterations: int = 200,
    tolerance: float = 1e-12,
    jacobian: JacobianFunction | None = None,
) -> AdjustmentResult:
    """Minimum-norm corrections so that ``condition(observations + v, *params) == 0``.

    Parameters
    ----------
    observations : array-like, shape (..., n)
    condition : callable
        Complex-analytic map ``(x (..., n), *params) -> (..., r)``, ``r < n``.
    params : sequence of array-like, each of shape (...)
        Per-problem constants of the conditions (e.g. the focal length).
    sigma : float or array-like, shape (...)
        Standard deviation of the observations (equal weights, so it only enters the test).
    alpha : float
        Significance level of the test.
    max_iterations : int
        The iteration converges linearly, faster the flatter the conditions are; each
        problem stops on its own.
    jacobian : callable, optional
        ``jacobian(x, *params) -> (value (..., r), B (..., r, n))`` analytically; by
        default the complex step of ``condition``.
    tolerance : float
        A problem has converged when the largest change of its ``v`` relative to its
        largest ``|l|`` is below this.

    Raises
    ------
    DegenerateConfigurationError
        When the conditions are dependent or the iteration does not converge.

    Examples
    --------
    Three measured angles of a triangle must sum to pi (one condition, three
    observations): the misclosure is spread equally.

    >>> import numpy as np
    >>> from photogeom.core.adjustment import adjust_conditions
    >>> angles = np.radians([60.01, 59.99, 60.03])
    >>> res = adjust_conditions(angles, lambda x: x.sum(axis=-1, keepdims=True) - np.pi)
    >>> np.degrees(res.residuals).round(6)
    array([-0.01, -0.01, -0.01])
    >>> round(float(np.degrees(res.adjusted).sum()), 9), res.test.dof
    (180.0, 1)
    """
    obs = as_array(observations, "observations", (None,))
    lead = obs.shape[:-1]
    ps = [np.broadcast_to(np.asarray(p, dtype=np.float64), lead) for p in params]
    w0, B0 = _value_and_jacobian(condition, jacobian, obs, ps)
    if w0.shape[-1] >= obs.shape[-1]:
        raise InputError(
            f"condition: {w0.shape[-1]} conditions on {obs.shape[-1]} observations; need fewer"
        )
    test = conditions_test(w0, B0, sigma, alpha)
    flat = obs.reshape(-1, obs.shape[-1])
    v, iterations = _iterate(
        _Problems(flat, [p.reshape(-1) for p in ps], condition, jacobian),
        w0.reshape(len(flat), -1),
        B0.reshape(len(flat), *B0.shape[-2:]),
        max_iterations,
        tolerance,
    )
    return AdjustmentResult(
        adjusted=(flat + v).reshape(obs.shape),
        residuals=v.reshape(obs.shape),
        test=test,
        iterations=iterations,
    )


def _value_and_jacobian(
    condition: ConditionFunction,
    jacobian: JacobianFunction | None,
    x: FloatArray,
    pars: Sequence[FloatArray],
) -> tuple[FloatArray, FloatArray]:
    if jacobian is not None:
        return jacobian(x, *pars)
    return complex_step_jacobian(condition, x, pars)


@dataclass(frozen=True)
class _Problems:
    """The flattened problems of one call: observations (P, n), constants, conditions."""

    flat: FloatArray
    params: list[FloatArray]
    condition: ConditionFunction
    jacobian: JacobianFunction | None

    def value_and_jacobian(
        self, x: FloatArray, pars: Sequence[FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        """``g(x)`` (..., r) and ``B = dg/dx`` (..., r, n)."""
        return _value_and_jacobian(self.condition, self.jacobian, x, pars)

    def misclosure_norm(self, rows: IntArray, v: FloatArray) -> FloatArray:
        """``|g(l + v)|`` of the problems ``rows`` with corrections ``v`` (len(rows), n)."""
        g = self.condition(
            (self.flat[rows] + v).astype(np.complex128), *[p[rows] for p in self.params]
        )
        return np.asarray(np.linalg.norm(np.asarray(g).real, axis=-1), dtype=np.float64)


class _Anderson:
    """Anderson acceleration (depth 1) of the fixed-point map near the solution, where the
    plain iteration converges linearly; it keeps the same fixed point."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.F_prev = np.zeros(shape)
        self.f_prev = np.zeros(shape)
        self.has_prev = np.zeros(shape[0], dtype=bool)

    def step(
        self, active: IntArray, v_full: FloatArray, f: FloatArray, near: BoolArray
    ) -> FloatArray:
        """The accelerated step of the ``active`` problems (plain where not ``near``)."""
        df = f - self.f_prev[active]
        dd = np.sum(df * df, axis=-1)
        use = near & self.has_prev[active] & (dd > 0)
        gamma = np.where(use, np.sum(df * f, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0)
        dF = v_full - self.F_prev[active]
        self.F_prev[active], self.f_prev[active], self.has_prev[active] = v_full, f, near
        return np.asarray(v_full - gamma[:, None] * dF, dtype=np.float64)


def _backtrack(
    problems: _Problems,
    active: IntArray,
    v: FloatArray,
    v_full: FloatArray,
    gnorm: FloatArray,
    g_floor: FloatArray,
) -> FloatArray:
    """The full step, or the longest of up to 10 halvings that does not make the misclosure
    worse (only the rows that need it are re-evaluated)."""
    v_new = v_full.copy()
    trial = np.arange(active.size)
    for _ in range(10):
        rows = active[trial]
        n_try = problems.misclosure_norm(rows, v_new[trial])
        worse = (n_try > gnorm[trial]) & (n_try > g_floor[rows])
        trial = trial[worse]
        if trial.size == 0:
            break
        v_new[trial] = 0.5 * (v[active[trial]] + v_new[trial])
    return v_new


def _iterate(
    problems: _Problems, g: FloatArray, B: FloatArray, max_iterations: int, tolerance: float
) -> tuple[FloatArray, int]:
    """The corrections v (P, n) of every problem and the iterations of the slowest."""
    flat = problems.flat
    v = np.zeros_like(flat)
    scale = np.maximum(np.max(np.abs(flat), axis=-1), 1e-300)
    active = np.arange(len(flat))  # problems still iterating
    gnorm = np.linalg.norm(g, axis=-1)
    # Backtracking guards only against overshooting far from the solution: it is off once
    # the misclosure is below 1e-3 of the initial one (or at the rounding level), where the
    # iteration's slow tangential correction may raise the misclosure a little.
    g_floor = np.maximum(1e-3 * gnorm, 1e-13 * np.linalg.norm(B, axis=(-2, -1)) * scale)
    anderson = _Anderson(flat.shape)
    for it in range(1, max_iterations + 1):
        rhs = np.einsum("...rn,...n->...r", B, v[active]) - g
        v_full = _solve_normal(B, rhs)
        f = v_full - v[active]
        v_full = anderson.step(active, v_full, f, gnorm <= g_floor[active])
        v_new = _backtrack(problems, active, v, v_full, gnorm, g_floor)
        # converged: the plain fixed-point residual F(v) - v is negligible (then F(v) is kept)
        done = np.max(np.abs(f), axis=-1) <= tolerance * scale[active]
        v[active] = np.where(done[:, None], f + v[active], v_new)
        active = active[~done]
        if active.size == 0:
            return v, it
        g, B = problems.value_and_jacobian(
            flat[active] + v[active], [p[active] for p in problems.params]
        )
        gnorm = np.linalg.norm(g, axis=-1)
    raise DegenerateConfigurationError(
        f"the condition adjustment did not converge in {max_iterations} iterations"
    )
