"""Plane transformations of image grids, estimated from point pairs.

One general form covers the four transformations of Grabmaier's ITC sheet
"Transformations of square grid patterns" and the projective one. Input pixel coordinates
are (c, r) — column and row, pixel centres at integers, c right and r down — and output
coordinates are (x, y)::

    x = (a0 + a1 c + a2 r + a3 c r) / (1 + a8 c + a9 r)
    y = (a4 + a5 c + a6 r + a7 c r) / (1 + a8 c + a9 r)

- bilinear: a8 = a9 = 0 — Grabmaier (ITC), eq. (5);
- affine: also a3 = a7 = 0;
- conformal (similarity): also a6 = a1 and a5 = -a2 (the coupling Grabmaier suggests);
- projective: a3 = a7 = 0, a8 and a9 free (the homography [[a1, a2, a0], [a5, a6, a4],
  [a8, a9, 1]]).

Each transformation is a small class in the style of scikit-image: ``T(points)`` maps
(c, r) to (x, y), ``T.inverse(points)`` maps back (closed form, or Newton iteration for the
bilinear one), ``T.residuals(src, dst)`` gives the distances, and
``Cls.estimate(src, dst)`` fits the parameters to control points by least squares (with
Hartley normalisation for the projective one) or raises DegenerateConfigurationError.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from photogeom._typing import FloatArray
from photogeom.core.validation import as_array, check_choice
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.imaging._estimation import normalisation, pairs, solve

__all__ = [
    "TRANSFORMS",
    "AffineTransform",
    "BilinearTransform",
    "ConformalTransform",
    "PlaneTransform",
    "ProjectiveTransform",
    "transform_class",
]


class PlaneTransform:
    """Base class: a plane transformation in the general form of this module.

    Parameters
    ----------
    coefficients : array-like, shape (10,)
        a0 ... a9 of the general form; the subclass checks its constraints.

    Attributes
    ----------
    coefficients : ndarray, shape (10,)
        Read-only copy.

    Examples
    --------
    >>> from photogeom.imaging import PlaneTransform
    >>> t = PlaneTransform([1.0, 2.0, 0.0, 0.0, 3.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    >>> t([[1.0, 1.0]])  # x = 1 + 2 c, y = 3 + r
    array([[3., 4.]])
    >>> t.inverse([[3.0, 4.0]])
    array([[1., 1.]])
    """

    name: ClassVar[str] = "general"
    #: indices of the coefficients that are free in this class (for the sheet and the fit)
    free: ClassVar[tuple[int, ...]] = tuple(range(10))
    minimum_points: ClassVar[int] = 4

    def __init__(self, coefficients: ArrayLike) -> None:
        a = as_array(coefficients, "coefficients", (10,))
        if a.ndim != 1:
            raise InputError(f"coefficients: expected shape (10,), got {a.shape}")
        self._check(a)
        a = a.copy()
        a.setflags(write=False)
        self.coefficients: FloatArray = a

    @classmethod
    def _check(cls, a: FloatArray) -> None:
        fixed = [i for i in range(10) if i not in cls.free and i not in (5, 6)]
        bad = [i for i in fixed if a[i] != 0.0]
        if bad:
            raise InputError(f"{cls.name} transformation: a{bad[0]} must be 0, got {a[bad[0]]:g}")

    @classmethod
    def identity(cls) -> PlaneTransform:
        """x = c, y = r."""
        a = np.zeros(10)
        a[1] = a[6] = 1.0
        return cls(a)

    def __repr__(self) -> str:
        terms = ", ".join(f"a{i}={self.coefficients[i]:.6g}" for i in self.free)
        return f"{type(self).__name__}({terms})"

    # -- mapping -----------------------------------------------------------------------
    def __call__(self, points: ArrayLike) -> FloatArray:
        """Map input (c, r) to output (x, y).

        Parameters
        ----------
        points : array-like, shape (..., 2)
            Column and row of input positions (pixels).

        Returns
        -------
        ndarray, shape (..., 2)
            Output coordinates.
        """
        p = as_array(points, "points", (2,))
        return self._forward(p[..., 0], p[..., 1])

    def _forward(self, c: FloatArray, r: FloatArray) -> FloatArray:
        a = self.coefficients
        cr = c * r
        out = np.empty((*np.shape(c), 2))
        # Grabmaier (ITC) eq. (5), divided by the projective denominator (1 for all but projective).
        out[..., 0] = a[0] + a[1] * c + a[2] * r + a[3] * cr
        out[..., 1] = a[4] + a[5] * c + a[6] * r + a[7] * cr
        if a[8] != 0.0 or a[9] != 0.0:
            w = 1.0 + a[8] * c + a[9] * r
            if np.any(w == 0.0):
                raise DegenerateConfigurationError(
                    "points: a point lies on the line that the projective transformation "
                    "maps to infinity (1 + a8 c + a9 r = 0)"
                )
            out /= w[..., None]
        return out

    def inverse(self, points: ArrayLike) -> FloatArray:
        """Map output (x, y), shape (..., 2), back to input (c, r), shape (..., 2)."""
        p = as_array(points, "points", (2,))
        return self._inverse(p[..., 0], p[..., 1])

    def _inverse(self, x: FloatArray, y: FloatArray) -> FloatArray:
        m = np.linalg.inv(self._checked_matrix())
        w = m[2, 0] * x + m[2, 1] * y + m[2, 2]
        if np.any(w == 0.0):
            raise DegenerateConfigurationError(
                "points: a point lies on the line that the inverse transformation maps to infinity"
            )
        out = np.empty((*np.shape(x), 2))
        out[..., 0] = (m[0, 0] * x + m[0, 1] * y + m[0, 2]) / w
        out[..., 1] = (m[1, 0] * x + m[1, 1] * y + m[1, 2]) / w
        return out

    @property
    def matrix(self) -> FloatArray:
        """The 3 x 3 homogeneous matrix (only when a3 = a7 = 0), (c, r, 1) -> (x, y, 1)."""
        a = self.coefficients
        if a[3] != 0.0 or a[7] != 0.0:
            raise InputError(f"{self.name} transformation with a3 or a7 non-zero has no matrix")
        return np.array([[a[1], a[2], a[0]], [a[5], a[6], a[4]], [a[8], a[9], 1.0]])

    def _checked_matrix(self) -> FloatArray:
        m = self.matrix
        det = np.linalg.det(m)
        if abs(det) <= 1e-14 * max(1.0, np.abs(m).max() ** 3):
            raise DegenerateConfigurationError(
                f"{self.name} transformation is singular (determinant {det:.3g}); it has no inverse"
            )
        return m

    def residuals(self, src: ArrayLike, dst: ArrayLike) -> FloatArray:
        """Distances |T(src) - dst|, shape (N,), in output units."""
        s, d = pairs(src, dst)
        return np.asarray(np.linalg.norm(self(s) - d, axis=-1), dtype=np.float64)

    # -- estimation ----------------------------------------------------------------------
    @classmethod
    def estimate(cls, src: ArrayLike, dst: ArrayLike) -> PlaneTransform:
        """Fit the transformation to control points by least squares.

        Parameters
        ----------
        src : array-like, shape (N, 2)
            Input (c, r) of the control points.
        dst : array-like, shape (N, 2)
            Their output (x, y).

        Returns
        -------
        PlaneTransform
            Of this class.

        Raises
        ------
        DegenerateConfigurationError
            Too few points, or points that do not determine the parameters (collinear).
        """
        s, d = pairs(src, dst)
        if len(s) < cls.minimum_points:
            raise DegenerateConfigurationError(
                f"a {cls.name} transformation needs at least {cls.minimum_points} control "
                f"points, got {len(s)}"
            )
        return cls(cls._fit(s, d))

    @classmethod
    def _fit(cls, s: FloatArray, d: FloatArray) -> FloatArray:
        raise NotImplementedError  # pragma: no cover - every concrete class overrides it


class BilinearTransform(PlaneTransform):
    """x = a0 + a1 c + a2 r + a3 c r, y = a4 + a5 c + a6 r + a7 c r (Grabmaier (ITC), eq. (5)).

    The inverse is found by Newton's method from the affine part's inverse; it fails
    (DegenerateConfigurationError) where the Jacobian vanishes or the iteration does not
    converge, e.g. beyond a fold of the mapping.

    Examples
    --------
    >>> from photogeom.imaging import BilinearTransform
    >>> src = [[0, 0], [10, 0], [10, 10], [0, 10], [5, 5]]
    >>> dst = [[0, 0], [20, 0], [22, 11], [0, 10], [10.5, 5.25]]
    >>> t = BilinearTransform.estimate(src, dst)
    >>> t.coefficients.round(9) + 0.0  # + 0.0: no negative zeros
    array([0.  , 2.  , 0.  , 0.02, 0.  , 0.  , 1.  , 0.01, 0.  , 0.  ])
    >>> t.inverse([[22.0, 11.0]]).round(9)
    array([[10., 10.]])
    """

    name = "bilinear"
    free = (0, 1, 2, 3, 4, 5, 6, 7)
    #: Newton: stop when the step is below this many pixels (or output units)
    tolerance = 1e-10
    max_iterations = 50

    @classmethod
    def _fit(cls, s: FloatArray, d: FloatArray) -> FloatArray:
        c, r = s[:, 0], s[:, 1]
        c0, r0 = c.mean(), r.mean()
        # Centre the input for conditioning: x = b0 + b1 c' + b2 r' + b3 c' r', c' = c - c0.
        cc, rr = c - c0, r - r0
        design = np.stack([np.ones_like(c), cc, rr, cc * rr], -1)
        b = solve(design, d, cls.name)  # (4, 2): columns x and y
        a = np.zeros(10)
        for k, col in ((0, 0), (4, 1)):
            b0, b1, b2, b3 = b[:, col]
            a[k + 0] = b0 - b1 * c0 - b2 * r0 + b3 * c0 * r0
            a[k + 1] = b1 - b3 * r0
            a[k + 2] = b2 - b3 * c0
            a[k + 3] = b3
        return a

    def _inverse(self, x: FloatArray, y: FloatArray) -> FloatArray:
        a = self.coefficients
        lin = np.array([[a[1], a[2]], [a[5], a[6]]])
        if abs(np.linalg.det(lin)) < 1e-300 and a[3] == 0.0 and a[7] == 0.0:
            raise DegenerateConfigurationError("bilinear transformation is singular")
        # Start: the inverse of the affine part (exact when a3 = a7 = 0).
        try:
            li = np.linalg.inv(lin)
        except np.linalg.LinAlgError:
            li = np.linalg.pinv(lin)
        dx, dy = x - a[0], y - a[4]
        c = li[0, 0] * dx + li[0, 1] * dy
        r = li[1, 0] * dx + li[1, 1] * dy
        if a[3] == 0.0 and a[7] == 0.0:
            return np.stack([c, r], -1)
        scale = 1.0 + np.maximum(np.abs(x), np.abs(y))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for _ in range(self.max_iterations):
                # Residual of eq. (5) and its Jacobian d(x, y)/d(c, r).
                fx = a[0] + a[1] * c + a[2] * r + a[3] * c * r - x
                fy = a[4] + a[5] * c + a[6] * r + a[7] * c * r - y
                j11 = a[1] + a[3] * r
                j12 = a[2] + a[3] * c
                j21 = a[5] + a[7] * r
                j22 = a[6] + a[7] * c
                det = j11 * j22 - j12 * j21
                step_c = (j22 * fx - j12 * fy) / det
                step_r = (j11 * fy - j21 * fx) / det
                c = c - step_c
                r = r - step_r
                if np.all(np.abs(step_c) + np.abs(step_r) <= self.tolerance * scale):
                    break
            fx = a[0] + a[1] * c + a[2] * r + a[3] * c * r - x
            fy = a[4] + a[5] * c + a[6] * r + a[7] * c * r - y
            bad = ~(np.hypot(fx, fy) <= 1e-8 * scale)
        if np.any(bad):
            raise DegenerateConfigurationError(
                f"bilinear inverse: Newton's method did not converge for {int(bad.sum())} of "
                f"{bad.size} point(s) (the mapping folds or the Jacobian vanishes there)"
            )
        return np.stack([c, r], -1)


class AffineTransform(PlaneTransform):
    """x = a0 + a1 c + a2 r, y = a4 + a5 c + a6 r (Grabmaier (ITC), eq. (5) with a3 = a7 = 0).

    Examples
    --------
    >>> from photogeom.imaging import AffineTransform
    >>> t = AffineTransform.estimate([[0, 0], [1, 0], [0, 1]], [[5, 5], [7, 5], [5, 8]])
    >>> t([[1.0, 1.0]]).round(12)
    array([[7., 8.]])
    >>> t.matrix.round(12) + 0.0
    array([[2., 0., 5.],
           [0., 3., 5.],
           [0., 0., 1.]])
    """

    name = "affine"
    free = (0, 1, 2, 4, 5, 6)
    minimum_points = 3

    @classmethod
    def _fit(cls, s: FloatArray, d: FloatArray) -> FloatArray:
        centre = s.mean(axis=0)
        cc = s - centre
        design = np.column_stack([np.ones(len(s)), cc])
        b = solve(design, d, cls.name)  # rows: constant, c, r; columns: x, y
        a = np.zeros(10)
        a[1], a[2] = b[1, 0], b[2, 0]
        a[5], a[6] = b[1, 1], b[2, 1]
        a[0] = b[0, 0] - a[1] * centre[0] - a[2] * centre[1]
        a[4] = b[0, 1] - a[5] * centre[0] - a[6] * centre[1]
        return a


class ConformalTransform(PlaneTransform):
    """x = a0 + a1 c + a2 r, y = a4 - a2 c + a1 r (a6 = a1, a5 = -a2: a similarity).

    Scale sqrt(a1^2 + a2^2); with c right and r down, the input axes turn by
    atan2(-a2, a1) in the output frame. No reflection.

    Examples
    --------
    >>> from photogeom.imaging import ConformalTransform
    >>> t = ConformalTransform.from_parameters(10.0, 0.0, 2.0, 0.0)  # scale 2, turned
    >>> t([[1.0, 0.0], [0.0, 1.0]])
    array([[10., -2.],
           [12.,  0.]])
    >>> fit = ConformalTransform.estimate([[1, 0], [0, 1]], t([[1, 0], [0, 1]]))
    >>> fit.coefficients[:3].round(12) + 0.0
    array([10.,  0.,  2.])
    """

    name = "conformal"
    free = (0, 1, 2, 4)
    minimum_points = 2

    @classmethod
    def _check(cls, a: FloatArray) -> None:
        super()._check(a)
        if not (
            np.isclose(a[6], a[1], rtol=1e-12, atol=1e-15)
            and np.isclose(a[5], -a[2], rtol=1e-12, atol=1e-15)
        ):
            raise InputError(
                f"conformal transformation: needs a6 = a1 and a5 = -a2, got a1={a[1]:g}, "
                f"a6={a[6]:g}, a2={a[2]:g}, a5={a[5]:g}"
            )

    @classmethod
    def from_parameters(cls, a0: float, a1: float, a2: float, a4: float) -> ConformalTransform:
        """The conformal transformation with a6 = a1 and a5 = -a2 filled in."""
        return cls([a0, a1, a2, 0.0, a4, -a2, a1, 0.0, 0.0, 0.0])

    @classmethod
    def _fit(cls, s: FloatArray, d: FloatArray) -> FloatArray:
        centre = s.mean(axis=0)
        cc, rr = (s - centre).T
        n = len(s)
        one, zero = np.ones(n), np.zeros(n)
        # Unknowns (b0, a1, a2, b4): x = b0 + a1 c' + a2 r', y = b4 - a2 c' + a1 r'.
        design = np.concatenate(
            [np.stack([one, cc, rr, zero], -1), np.stack([zero, rr, -cc, one], -1)]
        )
        rhs = np.concatenate([d[:, 0], d[:, 1]])
        b0, a1, a2, b4 = solve(design, rhs, cls.name)
        a0 = b0 - a1 * centre[0] - a2 * centre[1]
        a4 = b4 + a2 * centre[0] - a1 * centre[1]
        return np.array([a0, a1, a2, 0.0, a4, -a2, a1, 0.0, 0.0, 0.0])


class ProjectiveTransform(PlaneTransform):
    """x = (a0 + a1 c + a2 r) / (1 + a8 c + a9 r), y = (a4 + a5 c + a6 r) / (...).

    Examples
    --------
    >>> from photogeom.imaging import ProjectiveTransform
    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> t = ProjectiveTransform.estimate(square, [[0, 0], [2, 0], [1.5, 1], [0.5, 1]])
    >>> t([[0.5, 0.5]]).round(6)
    array([[1.      , 0.666667]])
    >>> t.inverse(t([[0.25, 0.75]])).round(12)
    array([[0.25, 0.75]])
    """

    name = "projective"
    free = (0, 1, 2, 4, 5, 6, 8, 9)

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> ProjectiveTransform:
        """From a 3 x 3 homography (c, r, 1) -> (x, y, 1), scaled so that H[2, 2] = 1."""
        h = as_array(matrix, "matrix", (3, 3))
        if h.ndim != 2:
            raise InputError(f"matrix: expected shape (3, 3), got {h.shape}")
        if abs(h[2, 2]) < 1e-12 * np.abs(h).max():
            raise DegenerateConfigurationError(
                "matrix: H[2, 2] = 0 (the origin maps to infinity); not representable with "
                "a denominator 1 + a8 c + a9 r"
            )
        h = h / h[2, 2]
        return cls(
            [h[0, 2], h[0, 0], h[0, 1], 0.0, h[1, 2], h[1, 0], h[1, 1], 0.0, h[2, 0], h[2, 1]]
        )

    @classmethod
    def _fit(cls, s: FloatArray, d: FloatArray) -> FloatArray:
        # Direct linear transformation with Hartley normalisation (Hartley & Zisserman,
        # "Multiple View Geometry", 2nd ed., algorithm 4.2).
        ts, td = normalisation(s), normalisation(d)
        sn = s @ ts[:2, :2].T + ts[:2, 2]
        dn = d @ td[:2, :2].T + td[:2, 2]
        n = len(s)
        c, r = sn[:, 0], sn[:, 1]
        x, y = dn[:, 0], dn[:, 1]
        one, zero = np.ones(n), np.zeros(n)
        rows_x = np.stack([c, r, one, zero, zero, zero, -x * c, -x * r, -x], -1)
        rows_y = np.stack([zero, zero, zero, c, r, one, -y * c, -y * r, -y], -1)
        a = np.concatenate([rows_x, rows_y])
        _, sv, vt = np.linalg.svd(a)
        if sv[7] < 1e-10 * sv[0]:
            raise DegenerateConfigurationError(
                "the control points do not determine a projective transformation "
                "(three of them on one line, or too few distinct points)"
            )
        hn = vt[-1].reshape(3, 3)
        h = np.linalg.inv(td) @ hn @ ts
        return cls.from_matrix(h).coefficients


#: The transformation classes by name, in the order the lab offers them.
TRANSFORMS: dict[str, type[PlaneTransform]] = {
    "bilinear": BilinearTransform,
    "affine": AffineTransform,
    "conformal": ConformalTransform,
    "projective": ProjectiveTransform,
}


def transform_class(name: str) -> type[PlaneTransform]:
    """The class called ``name`` (one of :data:`TRANSFORMS`).

    Parameters
    ----------
    name : {"bilinear", "affine", "conformal", "projective"}

    Returns
    -------
    type of PlaneTransform

    Raises
    ------
    InputError
        An unknown name, with the list of valid choices.

    Examples
    --------
    >>> from photogeom.imaging import transform_class
    >>> transform_class("affine").__name__
    'AffineTransform'
    """
    return TRANSFORMS[check_choice(name, "transform", tuple(TRANSFORMS))]
