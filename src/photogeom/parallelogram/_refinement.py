"""Least-squares refinement of the parallelogram orientation, with covariances, and the
two-fold planar ambiguity.

Beyond van den Heuvel (1997): the direct solution (eqs. 4-5, 17-26) uses the eight image
coordinates of the four corners without redundancy, or imposes the rectangularity
condition (eq. 20) on the observations only. Here all eight image coordinates are adjusted
together under every constraint that applies — the parallelogram ``P1 + P3 = P2 + P4``, a
right angle (eq. 20), a known width/height ratio (eq. 17) — with the focal length as an
unknown when it is to be estimated. The model is Gauss-Markov with constraints: the
observations are the photo coordinates ``l``, the adjusted ones ``l + v = f(theta)`` follow
the collinearity equations (``X - X0 = lambda R (x, y, -c)``, docs/conventions.md), and each
Gauss-Newton step solves the bordered (KKT) normal equations

    [ J^T P J   C ] [ dtheta ]   [ J^T P (l - f) ]
    [ C^T       0 ] [ mu     ] = [ -h            ]

for all problems at once (numpy batched linear algebra). The upper-left block of the
inverse of the bordered matrix is the covariance of ``theta`` (the a-priori ``sigma`` is
in ``P``); every output's covariance is propagated through its Jacobian.

Two datums:

- *camera frame* (no object coordinates): the unknowns are the model points in the photo
  camera frame (``P3 = P2 + P4 - P1`` eliminated), the scale fixed by ``|P1| = 1``;
- *object frame* (object coordinates with NaN for unknown ones, at least 7 known): a
  resection with rotation, projection centre and the unknown object coordinates (under the
  parallelogram condition) as parameters; known coordinates are held fixed.

The planar ambiguity: for a plane seen nearly affinely the reprojection error has two local
minima whose plane normals are mirror images about the line of sight (Collins & Bartoli
2014, "Infinitesimal plane-based pose estimation", IJCV 109: the two-fold solution of
IPPE). The second minimum is reached by reflecting the refined normal about the line of
sight to the centroid, rotating the corners about the centroid accordingly, and refining
again; it is reported with its residual when it is a distinct local minimum in front of
the camera. The view counts as near-affine, and the search is made, when that reflected
start reprojects within 25 sigma (RMS) of the observations; beyond that the perspective
tells the two apart and no second minimum of any statistical weight exists.

Numerics: the step is a sequential-quadratic-programming step (the constraints' curvature
times the last multipliers is added to the normal matrix, which keeps the convergence fast
when a constraint works against the data), limited to a trust region of 0.2 of each
parameter's scale; the bordered matrix is equilibrated (Jacobi scaling) before it is
solved, and its 1-norm condition decides degeneracy (above 1e12).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.rotation import check_rotation_matrix
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.parallelogram._problem import parse_shape
from photogeom.parallelogram._refinement_engine import (
    MAX_ITERATIONS,
    NEAR_AFFINE_RMS,
    SECOND_ITERATIONS,
    State,
    Structure,
    corner_coordinates,
    flip_state,
    linear_structure,
    output_covariances,
    plane_normal,
    project,
    solve_group,
)
from photogeom.parallelogram._refinement_guard import DIVERGED, single_failure

__all__ = ["RefinedSolution", "refine_parallelogram"]


@dataclass(frozen=True)
class RefinedSolution:
    """The statistically optimal pose and shape of a parallelogram, with covariances.

    Attributes
    ----------
    model_points : ndarray, shape (..., 4, 3)
        Corners in the photo camera frame (z < 0 in front), scaled so that ``|P1| = 1``.
    distances : ndarray, shape (..., 4)
        ``|P_j| / |P1|`` (eq. 4).
    width_height_ratio : ndarray, shape (...)
        ``|P1P2| / |P1P4|`` (eq. 17).
    angle_deg : ndarray, shape (...)
        Interior angle at P1 in degrees (eq. 18).
    focal_length : ndarray, shape (...)
        The focal length (adjusted when estimated, else the given one), photo units.
    rotation_matrix : ndarray, shape (..., 3, 3) or None
        R (photo frame to object frame); None without object coordinates.
    projection_centre : ndarray, shape (..., 3) or None
        X0 in object units; None without object coordinates.
    scale : ndarray, shape (...) or None
        lambda with ``X - X0 = scale * R @ model_point``: the object distance to P1.
    adjusted_image_points : ndarray, shape (..., 4, 2)
        The adjusted photo coordinates ``l + v``.
    residuals : ndarray, shape (..., 4, 2)
        ``v = adjusted - observed``, photo units.
    sigma0 : ndarray, shape (...)
        A-posteriori standard deviation of unit weight ``sqrt(v^T v / sigma^2 / r)``;
        NaN where the redundancy ``r`` is 0 (nothing to estimate it from).
    redundancy : int or ndarray of int, shape (...)
        Observations minus free parameters; an int when the same for every problem.
    covariance : dict of str to ndarray
        Covariances computed with the a-priori ``sigma`` (multiply by ``sigma0**2`` for the
        a-posteriori ones): ``"distances"`` (..., 4, 4), ``"width_height_ratio"`` (...),
        ``"angle_deg"`` (...) in deg², ``"model_points"`` (..., 12, 12) (P1 x, y, z, P2 ...),
        and where they apply ``"focal_length"`` (...), ``"projection_centre"``
        (..., 3, 3), ``"omega_phi_kappa_deg"`` (..., 3, 3) in deg².
    iterations : ndarray of int, shape (...)
        Gauss-Newton iterations used.
    converged : ndarray of bool, shape (...)
        False where the iteration did not converge or the normal equations were singular
        (only possible in a batch; a single problem raises instead).
    failure : ndarray of str, shape (...)
        Why the iteration was stopped as diverged ("the refinement diverged: the focal
        length went to 0", ...), "" where it did not diverge.
    second_solution : dict or None
        The other local minimum of the two-fold planar ambiguity: ``"model_points"``
        (..., 4, 3), ``"rotation_matrix"`` (..., 3, 3) and ``"projection_centre"`` (..., 3) (None
        without object coordinates), ``"residual_rms"`` (...) in photo units and
        ``"found"`` (...) bool (entries where it is False are NaN). None when no problem
        has a distinct second minimum.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram, refine_parallelogram
    >>> xy = np.array([[-80, -60], [90, -50], [70, 70], [-60, 50]], dtype=float)
    >>> direct = orient_parallelogram(xy, frame='photo', focal_length=200.0, refine=False)
    >>> sol = refine_parallelogram(xy, 200.0, estimate_focal=False, shape='parallelogram',
    ...                            initial_model_points=direct.model_points)
    >>> type(sol).__name__, bool(sol.converged), sol.redundancy
    ('RefinedSolution', True, 0)
    """

    model_points: FloatArray
    distances: FloatArray
    width_height_ratio: FloatArray
    angle_deg: FloatArray
    focal_length: FloatArray
    rotation_matrix: FloatArray | None
    projection_centre: FloatArray | None
    scale: FloatArray | None
    adjusted_image_points: FloatArray
    residuals: FloatArray
    sigma0: FloatArray
    redundancy: int | NDArray[np.int64]
    covariance: dict[str, FloatArray]
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    second_solution: dict[str, Any] | None
    failure: NDArray[np.str_] = field(default_factory=lambda: np.array(""))


# --------------------------------------------------------------------------------------
# The public function
# --------------------------------------------------------------------------------------
def _parse_shape(shape: object) -> tuple[str, float]:
    """The shape condition as orient_parallelogram spells it; (kind, ratio or 0.0)."""
    kind, ratio = parse_shape(shape)
    if kind == "general":  # a known angle or segment ratio: orient_parallelogram adjusts those
        raise InputError(
            'shape: refine_parallelogram takes "parallelogram", "rectangle" or '
            '{"width_height_ratio": r}; orient_parallelogram takes any known shape'
        )
    return kind, 0.0 if ratio is None else ratio


def refine_parallelogram(
    photo_points: ArrayLike,
    focal_length: ArrayLike,
    *,
    estimate_focal: bool,
    shape: object,
    initial_model_points: ArrayLike,
    object_points: ArrayLike | None = None,
    initial_rotation: ArrayLike | None = None,
    initial_centre: ArrayLike | None = None,
    initial_scale: ArrayLike | None = None,
    sigma: ArrayLike = 1.0,
) -> RefinedSolution:
    """Least-squares adjustment of the four image corners of a parallelogram.

    Parameters
    ----------
    photo_points : array-like, shape (..., 4, 2)
        Observed corners P1..P4 in cyclic order, photo frame (x right, y up, origin at the
        principal point), in the unit of ``focal_length``.
    focal_length : array-like, shape (...)
        The focal length; the initial value when ``estimate_focal``.
    estimate_focal : bool
        Treat the focal length as an unknown.
    shape : "parallelogram", "rectangle" or {"width_height_ratio": r}
        The shape condition in object space: none beyond parallelism, a right angle at P1
        (eq. 20), or a known width/height ratio ``|P1P2| / |P1P4| = r`` (eq. 17).
    initial_model_points : array-like, shape (..., 4, 3)
        Initial corners in the photo camera frame, ``|P1| = 1``, z < 0 (from eq. 5).
    object_points : array-like, shape (..., 4, 3), optional
        Object coordinates of the corners, NaN where unknown, at least 7 known. When given,
        the adjustment is a resection in the object frame; else the datum is the camera
        frame at the scale ``|P1| = 1``.
    initial_rotation : array-like, shape (..., 3, 3), optional
        Initial R (required with ``object_points``; eqs. 23-26).
    initial_centre : array-like, shape (..., 3), optional
        Initial X0 (required with ``object_points``).
    initial_scale : array-like, shape (...), optional
        Initial lambda of eq. (22) with ``X - X0 = lambda R P_model``; by default fitted to
        the known object coordinates.
    sigma : array-like, shape (...)
        A-priori standard deviation of each image coordinate, in photo units.

    Returns
    -------
    RefinedSolution
        Pose, shape, adjusted observations, covariances, sigma0, redundancy and the second
        solution of the planar ambiguity.

    Raises
    ------
    InputError
        Wrong shapes, NaN or inf, non-positive focal length or sigma, unknown shape, corners
        behind the camera, fewer than 7 known object coordinates, missing initial pose.
    DegenerateConfigurationError
        For a single problem: singular normal equations (the object coordinates do not fix
        the datum, or the focal length is not estimable because the optical axis is
        perpendicular to the plane) or no convergence.

    Examples
    --------
    >>> from photogeom.parallelogram import orient_parallelogram, refine_parallelogram
    >>> xy = np.array([[-80, -60], [90, -50], [70, 70], [-60, 50]], dtype=float)
    >>> direct = orient_parallelogram(xy, frame='photo', shape='rectangle', refine=False)
    >>> sol = refine_parallelogram(xy, direct.focal_length, estimate_focal=True,
    ...                            shape='rectangle', initial_model_points=direct.model_points)
    >>> round(float(sol.angle_deg), 9), round(float(sol.focal_length), 2), sol.redundancy
    (90.0, 257.14, 0)
    """
    inp = _check(**locals())  # the arguments, named as the parameters of _check
    start = _start(inp)
    out = _Buffers.empty(inp.n, start.c)
    # a problem that diverges overflows on its way: it is found (DIVERGED) and reported
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for g, pattern in enumerate(start.patterns):
            _solve_pattern(inp, start, out, np.flatnonzero(start.group_of == g), pattern)
    if inp.batch == () and not out.conv[0]:
        _raise_single(inp, out)
    return _solution(inp, out)


@dataclass(frozen=True)
class _Inputs:
    """The checked arguments, flattened to n problems of leading shape ``batch``."""

    batch: tuple[int, ...]
    n: int
    kind: str
    ratio: float
    estimate_focal: bool
    obs: FloatArray  # (n, 4, 2)
    c: FloatArray  # (n,)
    sigma: FloatArray  # (n,)
    model: FloatArray  # (n, 4, 3)
    objects: FloatArray | None  # (n, 12) with NaN, in the object frame
    one_pattern: bool  # one set of object points for the whole batch
    R: FloatArray | None  # (n, 3, 3)
    X0: FloatArray | None  # (n, 3)
    scale: FloatArray | None  # (n,)

    @property
    def object_frame(self) -> bool:
        return self.objects is not None


def _check(
    *,
    photo_points: ArrayLike,
    focal_length: ArrayLike,
    estimate_focal: bool,
    shape: object,
    initial_model_points: ArrayLike,
    object_points: ArrayLike | None,
    initial_rotation: ArrayLike | None,
    initial_centre: ArrayLike | None,
    initial_scale: ArrayLike | None,
    sigma: ArrayLike,
) -> _Inputs:
    """The arguments of refine_parallelogram checked and broadcast to one batch."""
    xy = as_array(photo_points, "photo_points", (4, 2))
    c0 = as_positive(focal_length, "focal_length")
    sig = as_positive(sigma, "sigma")
    kind, ratio = _parse_shape(shape)
    model0 = as_array(initial_model_points, "initial_model_points", (4, 3))
    if np.any(model0[..., 2] >= 0):
        raise InputError(
            "initial_model_points: expected every corner in front of the camera (z < 0)"
        )
    estimate_focal = bool(estimate_focal)
    if estimate_focal and object_points is None and kind == "parallelogram":
        raise InputError(
            "estimate_focal: the focal length of a parallelogram of unknown shape cannot be "
            'estimated; give shape "rectangle" or {"width_height_ratio": r}, or object_points'
        )
    shapes = [xy.shape[:-2], c0.shape, sig.shape, model0.shape[:-2]]
    obj = R0 = X00 = lam0 = None
    if object_points is not None:
        obj, R0, X00, lam0 = _check_object_frame(
            object_points, initial_rotation, initial_centre, initial_scale
        )
        shapes += [obj.shape[:-2], R0.shape[:-2], X00.shape[:-1]]
        if lam0 is not None:
            shapes.append(lam0.shape)
    try:
        batch = np.broadcast_shapes(*shapes)
    except ValueError:
        raise InputError(
            "inputs: leading dimensions do not broadcast: " + ", ".join(str(s) for s in shapes)
        ) from None
    n = int(np.prod(batch, dtype=np.int64))

    def flat(a: FloatArray, trailing: tuple[int, ...]) -> FloatArray:
        return np.broadcast_to(a, (*batch, *trailing)).reshape(n, *trailing).copy()

    return _Inputs(
        batch=batch,
        n=n,
        kind=kind,
        ratio=ratio,
        estimate_focal=estimate_focal,
        obs=flat(xy, (4, 2)),
        c=flat(c0, ()),
        sigma=flat(sig, ()),
        model=flat(model0, (4, 3)),
        objects=None if obj is None else flat(obj, (4, 3)).reshape(n, 12),
        one_pattern=obj is not None and obj.ndim == 2,
        R=None if R0 is None else flat(R0, (3, 3)),
        X0=None if X00 is None else flat(X00, (3,)),
        scale=None if lam0 is None else flat(lam0, ()),
    )


def _check_object_frame(
    object_points: ArrayLike,
    initial_rotation: ArrayLike | None,
    initial_centre: ArrayLike | None,
    initial_scale: ArrayLike | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None]:
    """Object points (>= 7 known) and the initial pose of a resection."""
    obj = as_array(object_points, "object_points", (4, 3), finite=False)
    if np.any(np.isinf(obj)):
        raise InputError("object_points: contains inf (use NaN for an unknown coordinate)")
    n_known = np.isfinite(obj).sum(axis=(-2, -1))
    if np.any(n_known < 7):
        raise InputError(
            f"object_points: at least 7 known coordinates are needed to fix the datum, "
            f"got {int(n_known.min())}"
        )
    if initial_rotation is None or initial_centre is None:
        raise InputError(
            "initial_rotation and initial_centre: both are required with object_points"
        )
    R0 = check_rotation_matrix(initial_rotation, "initial_rotation")
    X00 = as_array(initial_centre, "initial_centre", (3,))
    lam0 = None if initial_scale is None else as_positive(initial_scale, "initial_scale")
    return obj, R0, X00, lam0


@dataclass(frozen=True)
class _Start:
    """The initial state of every problem and the groups of one pattern of known
    coordinates."""

    R: FloatArray
    X0: FloatArray
    lam: FloatArray
    X_init: FloatArray  # (n, 12) initial corners in the datum frame
    xk: FloatArray  # (n, 12) the known coordinates (0 elsewhere)
    c: FloatArray
    patterns: NDArray[np.bool_]  # (g, 12)
    group_of: NDArray[np.int64]  # (n,)


def _start(inp: _Inputs) -> _Start:
    n, mp = inp.n, inp.model
    if inp.objects is None:
        return _Start(
            R=np.broadcast_to(np.eye(3), (n, 3, 3)),
            X0=np.zeros((n, 3)),
            lam=np.ones(n),
            X_init=mp.reshape(n, 12),
            xk=np.zeros((n, 12)),
            c=inp.c,
            patterns=np.zeros((1, 12), dtype=bool),
            group_of=np.zeros(n, dtype=np.int64),
        )
    assert inp.R is not None and inp.X0 is not None
    ob, R, X0 = inp.objects, inp.R, inp.X0
    known = np.isfinite(ob)
    ray = np.einsum("nij,naj->nai", R, mp).reshape(n, 12)  # R P_model
    if inp.scale is not None:
        lam = inp.scale
    else:  # least-squares scale on the known coordinates: X - X0 = lam R P
        dX = np.where(known, ob - np.tile(X0, 4), 0.0)
        a = np.where(known, ray, 0.0)
        lam = np.sum(a * dX, axis=-1) / np.maximum(np.sum(a * a, axis=-1), 1e-300)
        if np.any(lam <= 0):
            raise InputError(
                "initial_rotation, initial_centre: the known object points are behind "
                "the initial camera"
            )
    if inp.one_pattern:  # one pattern for the whole batch
        patterns, group_of = known[:1], np.zeros(n, dtype=np.int64)
    else:  # 12 bits per problem as one integer code
        codes = known @ (1 << np.arange(12))
        ucodes, group_of = np.unique(codes, return_inverse=True)
        patterns = ((ucodes[:, None] >> np.arange(12)) & 1).astype(bool)
    X_init = np.tile(X0, 4) + lam[:, None] * ray
    return _Start(R, X0, lam, X_init, np.where(known, ob, 0.0), inp.c, patterns, group_of)


@dataclass(frozen=True)
class _Buffers:
    """The outputs of n problems, filled one group at a time."""

    model: FloatArray
    c: FloatArray
    R: FloatArray
    X0: FloatArray
    xy: FloatArray
    sigma0: FloatArray
    scale: FloatArray
    red: NDArray[np.int64]
    it: NDArray[np.int64]
    conv: NDArray[np.bool_]
    diverged: NDArray[np.int8]
    cov: dict[str, FloatArray]
    sec_model: FloatArray
    sec_R: FloatArray
    sec_X0: FloatArray
    sec_rms: FloatArray
    sec_found: NDArray[np.bool_]

    @classmethod
    def empty(cls, n: int, c: FloatArray) -> _Buffers:
        nan = np.nan
        return cls(
            model=np.full((n, 4, 3), nan),
            c=c.copy(),
            R=np.full((n, 3, 3), nan),
            X0=np.full((n, 3), nan),
            xy=np.full((n, 4, 2), nan),
            sigma0=np.full(n, nan),
            scale=np.full(n, nan),
            red=np.zeros(n, dtype=np.int64),
            it=np.zeros(n, dtype=np.int64),
            conv=np.zeros(n, dtype=bool),
            diverged=np.zeros(n, dtype=np.int8),
            cov={},
            sec_model=np.full((n, 4, 3), nan),
            sec_R=np.full((n, 3, 3), nan),
            sec_X0=np.full((n, 3), nan),
            sec_rms=np.full(n, nan),
            sec_found=np.zeros(n, dtype=bool),
        )


def _solve_pattern(
    inp: _Inputs, start: _Start, out: _Buffers, idx: NDArray[np.intp], pattern: NDArray[np.bool_]
) -> None:
    """Refine the problems ``idx`` (one pattern of known coordinates) into ``out``."""
    object_frame = inp.object_frame
    base, gen = linear_structure(pattern if object_frame else np.zeros(12, dtype=bool))
    if not object_frame:
        base = np.zeros((12, 12))
    st = Structure(
        object_frame, inp.estimate_focal, inp.kind, inp.ratio, base, gen, 3 * object_frame
    )
    xkg, obs, sg = start.xk[idx], inp.obs[idx], inp.sigma[idx]
    z0 = (start.X_init[idx] - xkg @ base.T) @ gen
    s0 = State(start.R[idx].copy(), start.X0[idx].copy(), z0, start.c[idx].copy())
    lam = start.lam[idx]
    length = lam * np.linalg.norm(inp.model[idx, 0], axis=-1) if object_frame else lam
    res = solve_group(st, xkg, obs, sg, s0, length)
    d1 = np.linalg.norm(res.p[:, 0], axis=-1)
    out.model[idx] = res.p / d1[:, None, None]
    out.scale[idx] = d1
    out.c[idx] = res.state.c
    out.R[idx], out.X0[idx] = res.state.R, res.state.X0
    out.xy[idx] = res.xy
    v2 = np.sum(((res.xy - obs) / sg[:, None, None]) ** 2, axis=(-2, -1))
    with np.errstate(divide="ignore", invalid="ignore"):
        out.sigma0[idx] = np.where(
            res.redundancy > 0, np.sqrt(v2 / np.maximum(res.redundancy, 1)), np.nan
        )
    out.red[idx], out.it[idx], out.conv[idx] = res.redundancy, res.iterations, res.converged
    out.diverged[idx] = res.diverged
    for key, val in output_covariances(st, xkg, res.state, res.Q).items():
        if key not in out.cov:
            out.cov[key] = np.full((inp.n, *val.shape[1:]), np.nan)
        out.cov[key][idx] = val
    _second_minimum(st, xkg, obs, sg, length, res, out, idx)


def _second_minimum(
    st: Structure,
    xkg: FloatArray,
    obs: FloatArray,
    sg: FloatArray,
    length: FloatArray,
    res: Any,
    out: _Buffers,
    idx: NDArray[np.intp],
) -> None:
    """The two-fold planar ambiguity: refine again from the reflected start where the view
    is near-affine, and keep a distinct second minimum in front of the camera."""
    s2 = flip_state(st, res.state, res.p)
    _, p2 = corner_coordinates(st, xkg, s2)
    rms2 = np.sqrt(np.mean((project(p2, s2.c) - obs) ** 2, axis=(-2, -1))) / sg
    sub = np.flatnonzero(res.converged & (rms2 <= NEAR_AFFINE_RMS))
    if sub.size == 0:
        return
    out2 = solve_group(
        st,
        xkg[sub],
        obs[sub],
        sg[sub],
        State(s2.R[sub], s2.X0[sub], s2.z[sub], s2.c[sub]),
        length[sub],
        SECOND_ITERATIONS,
        plane_normal(res.p[sub]),
    )
    cos_n = np.sum(plane_normal(res.p[sub]) * plane_normal(out2.p), axis=-1)
    found = out2.converged & (np.arccos(np.clip(cos_n, -1.0, 1.0)) > 1e-6)
    hit, fsub = idx[sub[found]], sub[found]
    out.sec_found[hit] = True
    p2f = out2.p[found]
    out.sec_model[hit] = p2f / np.linalg.norm(p2f[:, 0], axis=-1)[:, None, None]
    out.sec_R[hit] = out2.state.R[found]
    out.sec_X0[hit] = out2.state.X0[found]
    out.sec_rms[hit] = np.sqrt(np.mean((out2.xy[found] - obs[fsub]) ** 2, axis=(-2, -1)))


def _raise_single(inp: _Inputs, out: _Buffers) -> None:
    """A single problem that did not converge raises, naming why."""
    singular = not np.isfinite(out.cov["distances"][0]).all()
    raise DegenerateConfigurationError(
        single_failure(
            int(out.diverged[0]), singular, inp.object_frame, inp.estimate_focal, MAX_ITERATIONS
        )
    )


def _solution(inp: _Inputs, out: _Buffers) -> RefinedSolution:
    batch, object_frame = inp.batch, inp.object_frame

    def shaped(a: NDArray[Any], trailing: tuple[int, ...] = ()) -> NDArray[Any]:
        return a.reshape((*batch, *trailing))

    redundancy: int | NDArray[np.int64] = (
        int(out.red[0]) if out.red.min() == out.red.max() else shaped(out.red)
    )
    second: dict[str, Any] | None = None
    if out.sec_found.any():
        second = {
            "model_points": shaped(out.sec_model, (4, 3)),
            "rotation_matrix": shaped(out.sec_R, (3, 3)) if object_frame else None,
            "projection_centre": shaped(out.sec_X0, (3,)) if object_frame else None,
            "residual_rms": shaped(out.sec_rms),
            "found": shaped(out.sec_found),
        }
    m = out.model
    E1, E2 = m[:, 1] - m[:, 0], m[:, 3] - m[:, 0]
    n1, n2 = np.linalg.norm(E1, axis=-1), np.linalg.norm(E2, axis=-1)
    cos_a = np.clip(np.sum(E1 * E2, axis=-1) / (n1 * n2), -1.0, 1.0)
    return RefinedSolution(
        model_points=shaped(m, (4, 3)),
        distances=shaped(np.linalg.norm(m, axis=-1), (4,)),
        width_height_ratio=shaped(n1 / n2),
        angle_deg=shaped(np.degrees(np.arccos(cos_a))),
        focal_length=shaped(out.c),
        rotation_matrix=shaped(out.R, (3, 3)) if object_frame else None,
        projection_centre=shaped(out.X0, (3,)) if object_frame else None,
        scale=shaped(out.scale) if object_frame else None,
        adjusted_image_points=shaped(out.xy, (4, 2)),
        residuals=shaped(out.xy - inp.obs, (4, 2)),
        sigma0=shaped(out.sigma0),
        redundancy=redundancy,
        covariance={k: shaped(v, v.shape[1:]) for k, v in out.cov.items()},
        iterations=shaped(out.it),
        converged=shaped(out.conv),
        second_solution=second,
        failure=shaped(np.array([DIVERGED.get(int(k), "") for k in out.diverged], dtype=np.str_)),
    )
