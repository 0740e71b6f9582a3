"""The joint adjustment of one camera and several parallelograms: the observation
equations, the conditions and the constrained Gauss-Newton iteration.

Unknowns x (the layout of :class:`Layout`):

- the camera: focal length c, principal point (u0, v0) (internal frame, u right, v down),
  an increment q of the rotation (Cayley, van den Heuvel 1997 eq. 24: ``R = R0 (I - S)^-1
  (I + S)``, folded into R0 after every step) and the projection centre X0;
- per parallelogram k: its corner P1, and the sides ``a = P2 - P1``, ``b = P4 - P1`` in
  the object frame, so that ``P3 = P1 + a + b`` (a parallelogram by construction);
- per further segment: the offset s of its object line in the plane (``P1 + s b + t a``
  for direction 1, ``P1 + s a + t b`` for direction 2);
- per segment of ``axis_lines``: the offset s (image units) of its image line from the
  segment's measured midpoint m, along the segment's unit normal n.

Observation equations (each divided by sigma), with the homogeneous image
``h(X) = M R^T (X - X0)``, ``M = [[c, 0, -u0], [0, -c, -v0], [0, 0, -1]]``, i.e. the
collinearity equations ``u = u0 + c p_x / w``, ``v = v0 - c p_y / w``, ``w = -p_z``:

- a measured corner: ``(h_u / h_w - u, h_v / h_w - v)``;
- a segment on a side Pi Pj: the distances of its two endpoints e from the image line
  ``l = h(Pi) x h(Pj)``, ``l . (e, 1) / hypot(l_0, l_1)``;
- a further segment: the same with ``l = h(A) x (M R^T a)`` (the line through the image of
  a point A of the object line and the vanishing point of its direction);
- a segment of an object line parallel to the axis e_k: the same with
  ``l = (M R^T e_k) x (m + s n, 1)``, the line through the axis's vanishing point and the
  point at offset s from the segment's midpoint.

Conditions g(x) = 0: the known shape parameters (``a . b = |a| |b| cos(angle)``, eq. 18;
``|Pi Pj|^2 = r^2 |Pk Pl|^2``, eq. 17), the known object coordinates, a fixed focal length
or principal point, and the datum. Dependent conditions (e.g. twelve known coordinates of
one parallelogram, which has nine parameters) are dropped before the adjustment by a
rank-revealing selection and checked after it.

The step solves the Karush-Kuhn-Tucker system ``[[J^T J, C^T], [C, 0]] [dx; k] = [-J^T r;
-g]`` with column equilibration; the covariance of x is the upper-left block of its
inverse (a priori, from sigma). Jacobians are exact by the complex step
(:func:`photogeom.core.adjustment.complex_step_jacobian`), so every function here is
written with analytic operations only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram._camera_problem import Item

__all__ = [
    "CORNER_WEIGHTS",
    "Adjustment",
    "Arr",
    "JointModel",
    "Layout",
    "adjust",
    "cayley_complex",
    "jacobian",
    "linearise",
]

#: P_i = P1 + alpha_i a + beta_i b.
CORNER_WEIGHTS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
N_CAMERA = 9  # c, u0, v0, q (3), X0 (3)
_MAX_ITERATIONS = 60

#: Arrays of float or complex numbers (the complex step runs through every function).
Arr = NDArray[Any]
Constraint = Callable[..., Any]


def cayley_complex(q: Arr) -> Arr:
    """Eq. (24) in closed form, complex-safe: ``I + 2 (S + S^2) / (1 + q . q)``, (..., 3, 3),
    each element written out (no stacking: this runs in every evaluation of the model).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.rotation import matrix_from_cayley
    >>> from photogeom.parallelogram._camera_model import cayley_complex
    >>> q = np.array([0.1, -0.2, 0.3])
    >>> bool(np.allclose(cayley_complex(q), matrix_from_cayley(q), rtol=0, atol=1e-15))
    True
    """
    q0, q1, q2 = q[..., 0], q[..., 1], q[..., 2]
    f = 2.0 / (1.0 + q0 * q0 + q1 * q1 + q2 * q2)
    out = np.empty((*q.shape[:-1], 3, 3), dtype=np.result_type(q, np.float64))
    # S + S^2 written out: S = [q]_x, S^2 = q q^T - (q . q) I
    out[..., 0, 0] = 1.0 - f * (q1 * q1 + q2 * q2)
    out[..., 1, 1] = 1.0 - f * (q0 * q0 + q2 * q2)
    out[..., 2, 2] = 1.0 - f * (q0 * q0 + q1 * q1)
    out[..., 0, 1] = f * (q0 * q1 - q2)
    out[..., 1, 0] = f * (q0 * q1 + q2)
    out[..., 0, 2] = f * (q0 * q2 + q1)
    out[..., 2, 0] = f * (q0 * q2 - q1)
    out[..., 1, 2] = f * (q1 * q2 - q0)
    out[..., 2, 1] = f * (q1 * q2 + q0)
    return out


@dataclass(frozen=True)
class Layout:
    """Where each unknown sits in x."""

    item_start: tuple[int, ...]  # first of the 9 parameters of item k
    line_start: tuple[tuple[int, int], ...]  # first offset of direction 1 and 2 of item k
    size: int
    axis_start: tuple[int, int, int, int] = (0, 0, 0, 0)  # offsets of x, y, z lines; end

    @classmethod
    def of(cls, items: tuple[Item, ...], axis_counts: tuple[int, ...] = (0, 0, 0)) -> Layout:
        """The layout of a problem's items.

        Examples
        --------
        >>> from photogeom.parallelogram._camera_model import Layout
        >>> from photogeom.parallelogram._camera_problem import parse_camera_problem
        >>> rect = {"image_points": [[0, 0], [4, 0], [4, 3], [0, 3]],
        ...         "lines": {"direction_1": [[0, 1, 4, 1]]}}
        >>> problem = parse_camera_problem([rect, rect], "photo", focal_length=10.0)
        >>> layout = Layout.of(problem.items)  # 9 camera, 9 + 9 sides, 1 + 1 line offsets
        >>> layout.item_start, layout.line_start, layout.size, layout.owner(19)
        ((9, 18), ((27, 28), (28, 29)), 29, 'parallelograms[1]')
        """
        starts, lines = [], []
        pos = N_CAMERA
        for _ in items:
            starts.append(pos)
            pos += 9
        for item in items:
            n1, n2 = len(item.lines[0]), len(item.lines[1])
            lines.append((pos, pos + n1))
            pos += n1 + n2
        axes = [pos]
        for n in axis_counts:
            axes.append(axes[-1] + n)
        a = (axes[0], axes[1], axes[2], axes[3])
        return cls(tuple(starts), tuple(lines), axes[3], a)

    def owner(self, index: int) -> str:
        """The unknown at ``index``, as a message names it."""
        if self.axis_start[0] <= index < self.axis_start[3]:
            axis = int(np.searchsorted(self.axis_start, index, side="right")) - 1
            return f"axis_lines.{'xyz'[axis]}"
        if index == 0:
            return "focal_length"
        if index < 3:
            return "principal_point"
        if index < 6:
            return "the rotation"
        if index < N_CAMERA:
            return "the projection centre"
        for k in range(len(self.item_start) - 1, -1, -1):
            first = self.item_start[k]
            if first <= index < first + 9 or self.line_start[k][0] <= index:
                return f"parallelograms[{k}]"
        return "parallelograms[0]"


class JointModel:
    """Observation equations and conditions of one camera and its parallelograms."""

    def __init__(
        self,
        items: tuple[Item, ...],
        sigma: float,
        R0: FloatArray,
        axis_lines: tuple[FloatArray, ...] = (),
    ) -> None:
        self.items = items
        self.sigma = float(sigma)
        self.R0 = np.array(R0, dtype=np.float64)
        self.axis_lines = tuple(axis_lines) or (np.zeros((0, 4)),) * 3
        self.layout = Layout.of(items, tuple(len(s) for s in self.axis_lines))
        # each axis segment's midpoint m and unit normal n: its line passes through m + s n
        self.axis_anchor = []
        for segs in self.axis_lines:
            d = segs[:, 2:] - segs[:, :2]
            n = np.stack([-d[:, 1], d[:, 0]], axis=-1) / np.hypot(d[:, :1], d[:, 1:])
            self.axis_anchor.append((0.5 * (segs[:, :2] + segs[:, 2:]), n))
        self.conditions: list[tuple[str, Constraint]] = []
        self.active: NDArray[np.intp] | None = None  # the independent rows (None: all)

    # --- geometry -----------------------------------------------------------------------
    def frame_parts(self, x: Arr) -> tuple[Arr, ...]:
        """c, (u0, v0), R (..., 3, 3), X0 (..., 3) of x (..., n)."""
        R = self.R0 @ cayley_complex(x[..., 3:6])
        return x[..., 0], x[..., 1:3], R, x[..., 6:9]

    def sides_of(self, x: Arr, k: int) -> tuple[Arr, ...]:
        """P1, a, b (each (..., 3)) of item k."""
        s = self.layout.item_start[k]
        return x[..., s : s + 3], x[..., s + 3 : s + 6], x[..., s + 6 : s + 9]

    def corners(self, x: Arr, k: int) -> Arr:
        """The object corners (..., 4, 3) of item k."""
        P1, a, b = self.sides_of(x, k)
        w = CORNER_WEIGHTS
        return P1[..., None, :] + w[:, :1] * a[..., None, :] + w[:, 1:] * b[..., None, :]

    def image(self, x: Arr, X: Arr, *, point: bool = True, parts: Any = None) -> Arr:
        """Homogeneous images (..., K, 3) of object points X (..., K, 3), or of directions
        (``point=False``: their vanishing points); ``parts``: frame_parts(x) if known."""
        c, pp, R, X0 = self.frame_parts(x) if parts is None else parts
        d = X - X0[..., None, :] if point else X
        p = d @ R  # rows d^T R: each (R^T d)^T
        out = np.empty(p.shape, dtype=p.dtype)
        w = out[..., 2]
        np.negative(p[..., 2], out=w)
        out[..., 0] = pp[..., None, 0] * w + c[..., None] * p[..., 0]
        out[..., 1] = pp[..., None, 1] * w - c[..., None] * p[..., 1]
        return out

    # --- observation equations ----------------------------------------------------------
    def residual_parts(self, x: Arr, parts: Any = None) -> list[dict[str, Arr]]:
        """Per item: "image_points" (..., 4, 2), "sides" (..., 4, 2), "direction_1" and
        "direction_2" (..., n, 2), in image units (not divided by sigma); ``parts``:
        frame_parts(x) if known."""
        out = []
        cam = self.frame_parts(x) if parts is None else parts
        for k, item in enumerate(self.items):
            part: dict[str, Arr] = {}
            h = self.image(x, self.corners(x, k), parts=cam)
            if item.corners is not None:
                part["image_points"] = h[..., :2] / h[..., 2:] - item.corners
            if item.sides is not None:
                lines = _cross(h, np.roll(h, -1, axis=-2))  # side i: P_i x P_{i+1}
                part["sides"] = _distances(lines, item.sides)
            P1, a, b = self.sides_of(x, k)
            for j, (along, across) in enumerate(((a, b), (b, a))):
                segs = item.lines[j]
                if not len(segs):
                    continue
                s0 = self.layout.line_start[k][j]
                s = x[..., s0 : s0 + len(segs)]
                A = P1[..., None, :] + s[..., None] * across[..., None, :]
                vp = self.image(x, along[..., None, :], point=False, parts=cam)
                hA = self.image(x, A, parts=cam)
                part[f"direction_{j + 1}"] = _distances(_cross(hA, vp), segs)
            out.append(part)
        return out

    def axis_residual_parts(self, x: Arr, parts: Any = None) -> dict[str, Arr]:
        """Per axis with lines ("x", "y", "z"): the endpoint distances (..., n, 2), image
        units, of its segments from the lines ``(M R^T e_k) x (m + s n, 1)``."""
        cam = self.frame_parts(x) if parts is None else parts
        out = {}
        for k, segs in enumerate(self.axis_lines):
            if not len(segs):
                continue
            vp = self.image(x, np.eye(3)[k : k + 1], point=False, parts=cam)  # (..., 1, 3)
            first = self.layout.axis_start[k]
            s = x[..., first : first + len(segs)]
            m, n = self.axis_anchor[k]
            through = np.stack([m[:, 0] + s * n[:, 0], m[:, 1] + s * n[:, 1], s * 0.0 + 1.0], -1)
            out["xyz"[k]] = _distances(_cross(vp, through), segs)
        return out

    def residuals(self, x: Arr) -> Arr:
        """All observation equations (..., m), divided by sigma."""
        cam = self.frame_parts(x)
        parts = [*self.residual_parts(x, cam), self.axis_residual_parts(x, cam)]
        flat = [v.reshape(*v.shape[:-2], -1) for part in parts for v in part.values()]
        return np.concatenate(flat, axis=-1) / self.sigma

    # --- conditions ---------------------------------------------------------------------
    def add(self, name: str, g: Constraint) -> None:
        """Conditions ``g(x) = 0`` (g returns (..., r)), named for messages."""
        self.conditions.append((name, g))

    def all_constraints(self, x: Arr) -> Arr:
        """Every condition (..., r_all), in the order added."""
        rows = []
        for _, g in self.conditions:
            value = np.asarray(g(x))
            rows.append(value[..., None] if value.ndim == np.ndim(x) - 1 else value)
        return np.concatenate(rows, axis=-1)

    def row_names(self, x: FloatArray) -> list[str]:
        """The name of each row of :meth:`all_constraints` (x of shape (n,))."""
        return [name for name, g in self.conditions for _ in range(np.size(g(x)))]

    def constraints(self, x: Arr) -> Arr:
        """The independent conditions (..., r)."""
        g = self.all_constraints(x)
        return g if self.active is None else g[..., self.active]


def _cross(p: Arr, q: Arr) -> Arr:
    """p x q along the last axis, written out (complex-safe, broadcasting)."""
    c0 = p[..., 1] * q[..., 2] - p[..., 2] * q[..., 1]
    out = np.empty((*c0.shape, 3), dtype=c0.dtype)
    out[..., 0] = c0
    out[..., 1] = p[..., 2] * q[..., 0] - p[..., 0] * q[..., 2]
    out[..., 2] = p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]
    return out


def _distances(lines: Arr, segments: FloatArray) -> Arr:
    """Signed distances (..., n, 2) of the endpoints of segments (n, 4) from lines (..., n, 3)."""
    l0, l1, l2 = lines[..., 0], lines[..., 1], lines[..., 2]
    norm = np.sqrt(l0**2 + l1**2)
    out = np.empty((*lines.shape[:-1], 2), dtype=lines.dtype)
    out[..., 0] = (l0 * segments[:, 0] + l1 * segments[:, 1] + l2) / norm
    out[..., 1] = (l0 * segments[:, 2] + l1 * segments[:, 3] + l2) / norm
    return out


# --------------------------------------------------------------------------------------
# the constrained Gauss-Newton iteration
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Adjustment:
    """The solution of :func:`adjust`."""

    x: FloatArray  # (n,), the rotation increment folded into model.R0 (x[3:6] = 0)
    covariance: FloatArray  # (n, n), a priori
    residuals: FloatArray  # (m,), divided by sigma
    redundancy: int
    iterations: int
    dropped: tuple[str, ...]  # conditions that depend on the others (checked at the end)
    dropped_misclosure: float


_STEP = 1e-30  # the complex step: the derivative to machine precision


def linearise(model: JointModel, x: FloatArray) -> tuple[FloatArray, ...]:
    """Residuals r (m,), their Jacobian J (m, n), conditions g (r,) and their Jacobian C
    (r, n) at x, by the complex step in one evaluation of the model: row 0 of the batch is
    x itself (its real part gives the values), row j + 1 perturbs x_j by i 1e-30.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.core.adjustment import complex_step_jacobian
    >>> from photogeom.parallelogram._camera_model import JointModel, linearise
    >>> from photogeom.parallelogram._camera_problem import parse_camera_problem
    >>> rect = {"image_points": [[-2, -1], [2, -1.2], [2.1, 1], [-2, 1.1]]}
    >>> model = JointModel(parse_camera_problem([rect], "photo").items, 0.5, np.eye(3))
    >>> model.add("focal_length", lambda x: x[..., 0] - 10.0)
    >>> x = np.r_[9.0, 0, 0, 0.1, 0.2, 0.3, 0, 0, 20, -2, -1, 0, 4, 0, 0, 0, 2, 0]
    >>> r, J, g, C = linearise(model, x)
    >>> r_ref, J_ref = complex_step_jacobian(model.residuals, x)
    >>> bool(np.array_equal(r, r_ref) and np.array_equal(J, J_ref)), g, C[0, :2]
    (True, array([-1.]), array([1., 0.]))
    """
    n = x.shape[-1]
    xc = np.empty((n + 1, n), dtype=np.complex128)
    xc[:] = x
    xc[1:] += 1j * _STEP * np.eye(n)
    r = model.residuals(xc)
    g = model.constraints(xc)
    return r[0].real, (r[1:].imag / _STEP).T, g[0].real, (g[1:].imag / _STEP).T


def jacobian(
    func: Callable[[Arr], Arr], x: FloatArray, columns: Sequence[int] | None = None
) -> FloatArray:
    """The Jacobian (m, n) of ``func`` ((..., n) -> (..., m), analytic) at x (n,), by the
    complex step in one batch evaluation (no separate evaluation of the value).

    ``columns``: the only unknowns ``func`` depends on (the others' columns are zero, as
    the complex step would give them exactly), so that the batch perturbs only those.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.parallelogram._camera_model import jacobian
    >>> jacobian(lambda x: x[..., :1] * x[..., 1:2], np.array([3.0, 4.0, 5.0]))
    array([[4., 3., 0.]])
    >>> jacobian(lambda x: x[..., :1] * x[..., 1:2], np.array([3.0, 4.0, 5.0]), [0, 1])
    array([[4., 3., 0.]])
    """
    n = x.shape[-1]
    cols = np.arange(n) if columns is None else np.asarray(columns, dtype=np.intp)
    xc = np.empty((len(cols), n), dtype=np.complex128)
    xc[:] = x
    xc[np.arange(len(cols)), cols] += 1j * _STEP
    values = func(xc).imag / _STEP  # (len(cols), m)
    if columns is None:
        return np.asarray(values.T, dtype=np.float64)
    J = np.zeros((values.shape[-1], n))
    J[:, cols] = values.T
    return J


def independent_conditions(model: JointModel, x: FloatArray) -> tuple[list[int], list[int]]:
    """Indices of a maximal set of independent conditions at x, and of the rest (greedy
    Gram-Schmidt over the rows of the conditions' Jacobian, in the order given; each row
    projected off the basis twice, classical Gram-Schmidt with reorthogonalisation)."""
    C = jacobian(model.all_constraints, x)
    scale = np.maximum(np.abs(C).max(axis=0), 1e-300)
    rows = C / scale
    norms = np.sqrt(np.sum(rows * rows, axis=1))
    basis = np.zeros((min(rows.shape), rows.shape[1]))  # its first len(keep) rows
    keep: list[int] = []
    drop: list[int] = []
    for i, row in enumerate(rows):
        B = basis[: len(keep)]
        v = row - (row @ B.T) @ B
        v -= (v @ B.T) @ B
        norm = math.sqrt(float(v @ v))
        if norm > 1e-9 * max(float(norms[i]), 1e-300) and len(keep) < len(basis):
            basis[len(keep)] = v / norm
            keep.append(i)
        else:
            drop.append(i)
    return keep, drop


def _kkt(
    J: FloatArray, r: FloatArray, C: FloatArray, g: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The equilibrated KKT matrix, its right-hand side and the column scales D."""
    n = J.shape[1]
    D = 1.0 / np.maximum(np.sqrt(np.sum(J * J, 0) + np.sum(C * C, 0)), 1e-300)
    JD, CD = J * D, C * D
    row = 1.0 / np.maximum(np.linalg.norm(CD, axis=1), 1e-300)
    CD, g = CD * row[:, None], g * row
    K = np.zeros((n + len(g), n + len(g)))
    K[:n, :n] = JD.T @ JD
    K[:n, n:] = CD.T
    K[n:, :n] = CD
    return K, np.concatenate([-JD.T @ r, -g]), D


def _check_rank(K: FloatArray, model: JointModel) -> None:
    """Refuse a singular system, naming the unknown that moves freely."""
    n = model.layout.size
    values = np.abs(np.linalg.eigvalsh(K))  # K is symmetric
    if values.min() > 1e-12 * values.max():
        return
    values, vectors = np.linalg.eigh(K)
    free = np.abs(vectors[:n, int(np.argmin(np.abs(values)))])
    owner = model.layout.owner(int(np.argmax(free)))
    hint = {
        "principal_point": ": it needs three mutually perpendicular directions (e.g. a "
        "facade and the ground tied by object_points)",
        "focal_length": ": give focal_length, or a shape that fixes it (rectangle, angle, ratio)",
    }.get(owner, ": give object_points that fix it")
    raise DegenerateConfigurationError(
        f"the input does not determine {owner} (it can move without changing the images){hint}"
    )


DIVERGED = (
    "the joint adjustment diverged: a measurement is far from what the others say (look "
    "for a wrong corner, side or line) or the start values are too far off"
)


def adjust(
    model: JointModel, x0: FloatArray, *, max_iterations: int = _MAX_ITERATIONS
) -> Adjustment:
    """Constrained Gauss-Newton from x0 to the least-squares solution.

    A singular or non-finite system on the way, or a cost 1e6 times the start's, is refused
    with :data:`DIVERGED` (gross errors; hostile values never leave a NaN behind)."""
    with np.errstate(all="ignore"):
        try:
            return _adjust(model, x0, max_iterations)
        except np.linalg.LinAlgError:
            raise DegenerateConfigurationError(DIVERGED) from None


def _adjust(model: JointModel, x0: FloatArray, max_iterations: int) -> Adjustment:
    keep, drop = independent_conditions(model, x0)
    model.active = np.array(keep, dtype=np.intp)
    x = x0.astype(np.float64).copy()
    cost0 = None
    for iteration in range(1, max_iterations + 1):
        r, J, g, C = linearise(model, x)
        cost = float(np.sum(r * r))
        cost0 = cost if cost0 is None else cost0
        if not (np.isfinite(J).all() and np.isfinite(C).all()) or cost > 1e6 * (cost0 + 1.0):
            raise DegenerateConfigurationError(DIVERGED)
        K, rhs, D = _kkt(J, r, C, g)
        if iteration == 1:
            _check_rank(K, model)
        K_inv = np.linalg.inv(K)
        step = (K_inv @ rhs)[: len(x)]
        if not np.isfinite(step).all():
            raise DegenerateConfigurationError(DIVERGED)
        x = x + D * step
        model.R0 = model.R0 @ cayley_complex(x[3:6]).real
        x[3:6] = 0.0
        # converged: a step below 1e-10 (equilibrated units) or below 1e-6 of the standard
        # deviation of every unknown (the rounding floor of an ill-conditioned problem)
        sd = np.sqrt(np.abs(np.diag(K_inv)[: len(x)]))
        if np.max(np.abs(step)) < 1e-10 or np.max(np.abs(step) / np.maximum(sd, 1e-300)) < 1e-6:
            break
    else:
        raise DegenerateConfigurationError(
            f"the joint adjustment did not converge in {max_iterations} iterations"
        )
    r, J, g, C = linearise(model, x)
    K, _, D = _kkt(J, r, C, g)
    Q = np.linalg.inv(K)[: len(x), : len(x)] * D[:, None] * D[None, :]
    if not (np.isfinite(Q).all() and np.isfinite(r).all()):
        raise DegenerateConfigurationError(DIVERGED)
    misclosure = 0.0
    names = model.row_names(x)
    if drop:
        misclosure = float(np.max(np.abs(model.all_constraints(x)[drop])))
    return Adjustment(
        x,
        0.5 * (Q + Q.T),
        r,
        len(r) - len(x) + len(keep),
        iteration,
        tuple(names[i] for i in drop),
        misclosure,
    )
