"""Flight paths and attitudes as polynomials of time: the push-broom platform.

Grabmaier (ITC), "Push broom scanner(s)": in the version that shows a series of line
imaging events, "the flight path and the rotation angles are modelled by a second order
polynomial"::

    X0(t) = a0 + a1 t + a2 t^2              (each of X, Y, Z; metres, m/s, m/s^2)
    (omega, phi, kappa)(t) = b0 + b1 t + b2 t^2              (rad, rad/s, rad/s^2)

Any order is allowed; a first-order path with a constant attitude is his first version
(straight flight, :meth:`PolynomialTrajectory.straight`). Used by
:class:`photogeom.remote_sensing.pushbroom.PushbroomScanner`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array
from photogeom.errors import InputError

__all__ = ["PolynomialTrajectory"]


@dataclass(frozen=True)
class PolynomialTrajectory:
    """Flight path and attitude as polynomials of time (Grabmaier's: second order).

    Attributes
    ----------
    position : ndarray, shape (3, K)
        Coefficients of X0(t): column k multiplies t^k (metres, m/s, m/s^2, ...).
    attitude : ndarray, shape (3, K)
        Coefficients of (omega, phi, kappa)(t) in rad, rad/s, rad/s^2, ...

    Examples
    --------
    >>> from photogeom.remote_sensing import PolynomialTrajectory
    >>> path = PolynomialTrajectory.straight([0.0, 0.0, 1000.0], [100.0, 0.0, 0.0])
    >>> path.position_at([0.0, 2.0]), path.is_straight
    (array([[   0.,    0., 1000.],
           [ 200.,    0., 1000.]]), True)
    """

    position: FloatArray
    attitude: FloatArray

    def __init__(self, position: ArrayLike, attitude: ArrayLike = ((0.0,), (0.0,), (0.0,))):
        pos = as_array(position, "position", (None,))
        att = as_array(attitude, "attitude", (None,))
        for arr, name in ((pos, "position"), (att, "attitude")):
            if arr.ndim != 2 or arr.shape[0] != 3 or arr.shape[1] < 1:
                raise InputError(f"{name}: expected coefficients of shape (3, K), got {arr.shape}")
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "attitude", att)

    @classmethod
    def straight(
        cls, start: ArrayLike, velocity: ArrayLike, attitude: ArrayLike = (0.0, 0.0, 0.0)
    ) -> PolynomialTrajectory:
        """Version 1: ``X0(t) = start + velocity t`` (m, m/s) with a fixed attitude (rad)."""
        s = as_array(start, "start", (3,))
        v = as_array(velocity, "velocity", (3,))
        a = as_array(attitude, "attitude", (3,))
        if s.shape != (3,) or v.shape != (3,) or a.shape != (3,):
            raise InputError("start, velocity, attitude: expected single vectors of shape (3,)")
        return cls(np.stack([s, v], axis=1), a[:, None])

    @property
    def is_straight(self) -> bool:
        """True for a linear path with a fixed attitude (version 1)."""
        return bool(np.all(self.position[:, 2:] == 0) and np.all(self.attitude[:, 1:] == 0))

    @staticmethod
    def _poly(coef: FloatArray, t: FloatArray, derivative: bool = False) -> FloatArray:
        """sum_k coef[:, k] t^k (or its derivative) by Horner's scheme, shape (..., 3)."""
        c = coef
        if derivative:
            k = np.arange(1, coef.shape[1])
            c = coef[:, 1:] * k
            if c.shape[1] == 0:
                return np.zeros((*t.shape, 3))
        tt = t[..., None]
        out = np.broadcast_to(c[:, -1], (*t.shape, 3)).copy()
        for j in range(c.shape[1] - 2, -1, -1):
            out *= tt
            out += c[:, j]
        return out

    def position_at(self, t: ArrayLike) -> FloatArray:
        """X0(t), shape (..., 3), metres, for times t (...) in seconds."""
        return self._poly(self.position, as_array(t, "t"))

    def velocity_at(self, t: ArrayLike) -> FloatArray:
        """dX0/dt, shape (..., 3), m/s."""
        return self._poly(self.position, as_array(t, "t"), derivative=True)

    def attitude_at(self, t: ArrayLike) -> FloatArray:
        """(omega, phi, kappa)(t), shape (..., 3), radians."""
        return self._poly(self.attitude, as_array(t, "t"))

    def attitude_rate_at(self, t: ArrayLike) -> FloatArray:
        """d(omega, phi, kappa)/dt, shape (..., 3), rad/s."""
        return self._poly(self.attitude, as_array(t, "t"), derivative=True)

    def perturbed(
        self, position_error: ArrayLike = (0.0, 0.0, 0.0), attitude_error: ArrayLike = (0, 0, 0)
    ) -> PolynomialTrajectory:
        """The same trajectory with constant errors added (m, rad): orientation errors."""
        dp = as_array(position_error, "position_error", (3,))
        da = as_array(attitude_error, "attitude_error", (3,))
        pos, att = self.position.copy(), self.attitude.copy()
        pos[:, 0] += dp
        att[:, 0] += da
        return PolynomialTrajectory(pos, att)
