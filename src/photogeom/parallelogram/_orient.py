"""The public solver: van den Heuvel's (1997) direct orientation from a parallelogram.

:func:`orient_parallelogram` takes the keyword arguments named as the JSON input fields of
DESIGN.md and returns an :class:`OrientationResult` whose attributes are named as the JSON
output fields, as arrays with the leading dimensions of ``image_points``. ``to_json()``
gives the JSON of one problem; :func:`from_json` parses the input JSON.

The pipeline (docs/parallelogram.md): pixel -> photo frame; validation of every problem;
focal length (given, or eq. 19 for a rectangle, eq. 17 for a known ratio); the
rectangularity test (eq. 20) and, for a rectangle that passes it, the adjustment of the
corners; distance ratios (eq. 4) and the model (eq. 5); shape (eqs. 17, 18); step 2
(eqs. 21-26) with object coordinates; the relative orientation (section 7) with a second
image; and the least-squares refinement with covariances (photogeom.parallelogram._refinement).
With ``errors="status"`` a bad problem of a batch gets NaN outputs, a status and a message
instead of failing the batch.
"""

from __future__ import annotations

import itertools
import math
import os
from collections import defaultdict
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import FloatArray
from photogeom.core.quadrilateral import COLLINEAR_TOLERANCE, quadrilateral_status
from photogeom.core.rotation import opk_from_matrix
from photogeom.core.validation import as_array, as_positive, check_choice
from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.parallelogram import _direct
from photogeom.parallelogram._step1 import (
    _focal_message,
    angle_at_p1,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_ratio_status,
    focal_rectangle_status,
    image_vectors,
    impose_rectangle,
    model_points,
    rectangularity_test,
    width_height_ratio,
)
from photogeom.parallelogram._step2 import (
    exterior_orientation,
    relative_orientation,
    relative_orientation_covariance,
)

__all__ = ["INPUT_FIELDS", "OrientationResult", "from_json", "orient_parallelogram"]


#: The JSON input fields (DESIGN.md); keys starting with "_" (comments) are ignored.
INPUT_FIELDS = (
    "image_points",
    "frame",
    "principal_point",
    "focal_length",
    "shape",
    "object_points",
    "sigma",
    "alpha",
    "second_image",
    "refine",
)
_SECOND_FIELDS = ("image_points", "frame", "principal_point", "focal_length")
_STATUS_OK = "ok"


@dataclass
class OrientationResult:
    """The outputs of :func:`orient_parallelogram`; leading dimensions ``(...)`` are those of
    ``image_points`` (``()`` for one problem). Names are the JSON output fields.

    Attributes
    ----------
    distances : ndarray, shape (..., 4)
        Distances from the projection centre to P1..P4 divided by the one to P1.
    model_points : ndarray, shape (..., 4, 3)
        Corners in the photo camera frame (z < 0 in front), scaled to ``|P1| = 1``.
    width_height_ratio : ndarray, shape (...)
        ``|P1P2| / |P1P4|``.
    angle_deg : ndarray, shape (...)
        Interior angle at P1, degrees.
    focal_length : ndarray, shape (...)
        In the units of the image coordinates.
    focal_length_source : str
        "given", "rectangle" or "ratio".
    rectangularity : dict or None
        "statistic", "p_value", "accepted" arrays (...) and "alpha" (float); None when the
        focal length was estimated (no redundancy is left to test with).
    exterior_orientation : dict or None
        "projection_centre" (..., 3), "rotation_matrix" (..., 3, 3),
        "omega_phi_kappa_deg" (..., 3), "scale" (...); None without object_points.
    relative_orientation : dict or None
        "rotation_matrix" (..., 3, 3) (camera 2 to camera 1), "base_direction" (..., 3),
        "base" (..., 3) in model-1 units, "scale_ratio" (...), "omega_phi_kappa_deg".
    covariance : dict
        From the refinement (see photogeom.parallelogram._refinement); with a second image also
        "relative_omega_phi_kappa_deg", "relative_base", "relative_base_direction"
        (..., 3, 3) and "relative_scale_ratio" (...) of the adjusted relative orientation
        (photogeom.parallelogram._step2.relative_orientation_covariance);
        {} with refine=False.
    warnings : ndarray of object, shape (...)
        A tuple of str per problem (empty when there is none).
    status : ndarray of str, shape (...)
        "ok", "invalid_input" or "degenerate".
    message : ndarray of str, shape (...)
        Why a problem failed ("" when ok).
    second_solution : dict or None
        The other solution of the two-fold planar ambiguity, when the refinement found one.
    """

    distances: FloatArray
    model_points: FloatArray
    width_height_ratio: FloatArray
    angle_deg: FloatArray
    focal_length: FloatArray
    focal_length_source: str
    rectangularity: dict[str, Any] | None
    exterior_orientation: dict[str, FloatArray] | None
    relative_orientation: dict[str, FloatArray] | None
    covariance: dict[str, FloatArray]
    warnings: NDArray[np.object_]
    status: NDArray[np.str_]
    message: NDArray[np.str_]
    second_solution: dict[str, FloatArray] | None = field(default=None)

    @property
    def shape(self) -> tuple[int, ...]:
        """The leading dimensions (the batch shape)."""
        return tuple(self.status.shape)

    def to_json(self, index: int | tuple[int, ...] | None = None) -> dict[str, Any]:
        """DESIGN.md's output JSON (plain Python types) for one problem.

        Parameters
        ----------
        index : int or tuple, optional
            Which problem of a batch; omit for a single problem. NaN becomes null.
        """
        if index is None:
            if self.shape != ():
                raise InputError(
                    f"to_json: the result holds a batch of shape {self.shape}; pass index="
                )
            idx: tuple[int, ...] = ()
        else:
            idx = (index,) if isinstance(index, int) else tuple(index)

        def pick(a: ArrayLike) -> Any:
            return _plain(np.asarray(a)[idx])

        out: dict[str, Any] = {
            "distances": pick(self.distances),
            "model_points": pick(self.model_points),
            "width_height_ratio": pick(self.width_height_ratio),
            "angle_deg": pick(self.angle_deg),
            "focal_length": pick(self.focal_length),
            "focal_length_source": self.focal_length_source,
            "rectangularity": None,
            "exterior_orientation": None,
            "relative_orientation": None,
            "covariance": {k: pick(v) for k, v in self.covariance.items()},
            "warnings": list(self.warnings[idx]),
            "status": str(self.status[idx]),
            "message": str(self.message[idx]),
        }
        if self.rectangularity is not None:
            r = self.rectangularity
            out["rectangularity"] = {
                "statistic": pick(r["statistic"]),
                "p_value": pick(r["p_value"]),
                "alpha": r["alpha"],
                "accepted": pick(r["accepted"]),
            }
        for key in ("exterior_orientation", "relative_orientation"):
            part = getattr(self, key)
            if part is not None:
                out[key] = {k: pick(v) for k, v in part.items()}
        if self.second_solution is not None:
            found = np.asarray(self.second_solution.get("found", True))[idx]
            if bool(found):
                out["second_solution"] = {
                    k: pick(v) for k, v in self.second_solution.items() if k != "found"
                }
        return out


def _plain(a: NDArray[Any]) -> Any:
    """ndarray -> nested lists of float/bool/str with NaN as None."""
    if a.ndim:
        return [_plain(x) for x in a]
    v = a.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


# --------------------------------------------------------------------------------------
# input parsing
# --------------------------------------------------------------------------------------
def _parse_shape(shape: object) -> tuple[str, float | None]:
    if isinstance(shape, str):
        check_choice(shape, "shape", ("parallelogram", "rectangle", '{"width_height_ratio": r}'))
        return shape, None
    if isinstance(shape, Mapping) and set(shape) == {"width_height_ratio"}:
        r = shape["width_height_ratio"]
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not r > 0 or math.isinf(r):
            raise InputError(f"shape: width_height_ratio must be a positive number, got {r!r}")
        return "ratio", float(r)
    raise InputError(
        'shape: expected "parallelogram", "rectangle" or {"width_height_ratio": r}, '
        f"got {shape!r}"
    )


def _to_photo(
    points: ArrayLike, frame: str, principal_point: ArrayLike | None, name: str
) -> FloatArray:
    xy = as_array(points, name, (4, 2), finite=False)
    check_choice(frame, "frame", ("pixel", "photo"))
    if frame == "photo":
        if principal_point is not None:
            pp = as_array(principal_point, "principal_point", (2,))
            return xy - pp[..., None, :]
        return xy
    if principal_point is None:
        raise InputError('principal_point: required with frame "pixel" (u0, v0 in pixels)')
    pp = as_array(principal_point, "principal_point", (2,))
    # pixel (u right, v down) -> photo (x right, y up): x = u - u0, y = -(v - v0)
    return np.stack([xy[..., 0] - pp[..., None, 0], -(xy[..., 1] - pp[..., None, 1])], axis=-1)


# --------------------------------------------------------------------------------------
# batch machinery
# --------------------------------------------------------------------------------------
class _Batch:
    """Per-problem status of a flattened batch of n problems."""

    def __init__(self, n: int, errors: str, shape: tuple[int, ...]) -> None:
        self.n = n
        self.errors = errors
        self.shape = shape
        self.ok = np.ones(n, dtype=bool)
        self.failures: dict[int, tuple[str, str]] = {}  # row -> (status, message)
        self.warnings: defaultdict[int, list[str]] = defaultdict(list)  # rows with warnings

    @property
    def good(self) -> NDArray[np.intp]:
        return np.flatnonzero(self.ok)

    def fail(self, i: int, exc: PhotogeomError) -> None:
        if self.errors == "raise":
            pos = tuple(int(k) for k in np.unravel_index(i, self.shape))
            where = "" if not pos else f" (problem {pos[0] if len(pos) == 1 else pos})"
            raise type(exc)(f"{exc}{where}") from None
        self.ok[i] = False
        self.failures[i] = (
            "invalid_input" if isinstance(exc, InputError) else "degenerate",
            str(exc),
        )

    def run(
        self, stage: Callable[[NDArray[np.intp]], dict[str, Any]], idx: NDArray[np.intp]
    ) -> tuple[NDArray[np.intp], dict[str, Any]]:
        """Run ``stage`` on the rows ``idx`` at once; if it fails, bisect so that only the
        bad rows fail (a few bad rows cost O(log n) extra calls, not n). Returns the rows
        that succeeded and their stacked outputs."""
        if idx.size == 0:
            return idx, {}
        try:
            return idx, stage(idx)
        except PhotogeomError as exc:
            if idx.size == 1:
                self.fail(int(idx[0]), exc)
                return idx[:0], {}
        half = idx.size // 2
        ia, a = self.run(stage, idx[:half])
        ib, b = self.run(stage, idx[half:])
        if not a:
            return ib, b
        if not b:
            return ia, a
        return np.concatenate([ia, ib]), {k: np.concatenate([a[k], b[k]]) for k in a}


def _flat(
    a: FloatArray | None, shape: tuple[int, ...], n: int, trailing: tuple[int, ...]
) -> FloatArray | None:
    if a is None:
        return None
    try:
        b = np.broadcast_to(a, (*shape, *trailing))
    except ValueError:
        raise InputError(
            f"inputs: an argument of shape {a.shape} does not broadcast to the batch {shape}"
        ) from None
    return np.array(b, dtype=np.float64).reshape(n, *trailing)


def _positive(value: ArrayLike, name: str) -> FloatArray:
    """``as_positive(value, name)``, with a shortcut for a plain positive finite float (the
    common single-problem call); anything else goes through as_positive."""
    if type(value) is float and 0.0 < value < math.inf:
        return np.array(value)
    return as_positive(value, name)


#: Batches of at least twice this many problems are split across the CPU cores (the
#: kernel releases the GIL).
_ROWS_PER_THREAD = 20_000
_POOL: tuple[int, ThreadPoolExecutor] | None = None  # (the process that made it, the pool)


def _cores() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1  # pragma: no cover - not Linux


class _Direct(NamedTuple):
    """What core/_direct.c wrote for n problems."""

    table: FloatArray  # (n, N_OUT): the OUT_* columns
    codes: NDArray[np.int8]  # (n,): a CODE_* per problem
    adjusted: FloatArray | None  # (n, 4, 2): the corners that step 1 used (with impose)


def _pool() -> ThreadPoolExecutor:
    """The threads of the batch kernel; a new pool in a forked child (its threads are gone)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid():
        _POOL = (os.getpid(), ThreadPoolExecutor(_cores(), thread_name_prefix="photogeom"))
    return _POOL[1]


def _kernel(
    xy: FloatArray,
    c: FloatArray,
    sig: FloatArray,
    obj: FloatArray | None,
    *,
    validate_only: bool = False,
    test: bool = False,
    impose: bool = False,
    alpha: float = 0.05,
) -> _Direct:
    """The direct solution of core/_direct.c on n problems: xy (n, 4, 2), c and sig (n,),
    obj None, (12,) for all problems or (n, 4, 3)."""
    n = len(xy)
    xy8 = np.ascontiguousarray(xy, dtype=np.float64).reshape(n, 8)
    c = np.ascontiguousarray(c, dtype=np.float64)
    sig = np.ascontiguousarray(sig, dtype=np.float64)
    stride = 0
    if obj is not None:
        obj = np.ascontiguousarray(obj, dtype=np.float64)
        if obj.size != 12:
            stride, obj = 12, obj.reshape(n, 12)
    res = _Direct(
        np.empty((n, _direct.N_OUT)),
        np.empty(n, dtype=np.int8),
        np.empty((n, 4, 2)) if impose else None,
    )
    flags = (validate_only, test, impose, alpha, COLLINEAR_TOLERANCE)
    parts = min(n // _ROWS_PER_THREAD, _cores()) if n >= 2 * _ROWS_PER_THREAD else 1
    if parts <= 1:
        _direct.solve(xy8, c, sig, obj, stride, *flags, *res)
        return res
    pool = _pool()
    cut = np.linspace(0, n, parts + 1).astype(int)
    jobs = [
        pool.submit(
            _direct.solve,
            xy8[a:b],
            c[a:b],
            sig[a:b],
            obj if obj is None or stride == 0 else obj[a:b],
            stride,
            *flags,
            *(None if part is None else part[a:b] for part in res),
        )
        for a, b in itertools.pairwise(cut)
    ]
    for job in jobs:
        job.result()
    return res


def _fail_invalid(
    batch: _Batch, codes: NDArray[np.int8], name: str, pts: FloatArray
) -> NDArray[np.intp]:
    """Fail the problems whose corners the kernel found not finite or not a convex
    quadrilateral, with the message of the general classifier. Returns the rows that the
    kernel refused but the classifier accepts (at its tolerance), for the general path."""
    for i in np.flatnonzero((codes == _direct.CODE_NOT_FINITE) & batch.ok):
        batch.fail(int(i), InputError(f"{name}: contains NaN or inf"))
    rows = np.flatnonzero((codes == _direct.CODE_QUADRILATERAL) & batch.ok)
    if rows.size == 0:
        return rows
    status, messages = quadrilateral_status(pts[rows])
    for j in np.flatnonzero(status):
        text = messages[j].replace("photo_points", name)
        batch.fail(int(rows[j]), DegenerateConfigurationError(text))
    return rows[status == 0]


# --------------------------------------------------------------------------------------
# the solver
# --------------------------------------------------------------------------------------
def orient_parallelogram(
    image_points: ArrayLike,
    *,
    frame: str = "pixel",
    principal_point: ArrayLike | None = None,
    focal_length: ArrayLike | None = None,
    shape: str | Mapping[str, float] = "parallelogram",
    object_points: ArrayLike | None = None,
    sigma: ArrayLike = 1.0,
    alpha: float = 0.05,
    second_image: Mapping[str, Any] | None = None,
    refine: bool = True,
    errors: str = "raise",
) -> OrientationResult:
    """Exterior orientation from the four image corners of a parallelogram.

    Parameters
    ----------
    image_points : array-like, shape (..., 4, 2)
        Corners P1..P4 in cyclic order; pixels (u right, v down) or photo coordinates.
    frame : {"pixel", "photo"}
    principal_point : array-like, shape (2,) or (..., 2)
        (u0, v0) in pixels; required for frame "pixel" (for "photo": optional offset).
    focal_length : float or array-like, shape (...), optional
        In the units of the image coordinates. None: estimated, which needs ``shape``
        "rectangle" (eq. 19) or ``{"width_height_ratio": r}`` (eq. 17).
    shape : "parallelogram", "rectangle" or {"width_height_ratio": r}
    object_points : array-like, shape (4, 3) or (..., 4, 3), optional
        Object coordinates (metres), NaN (null) for unknown ones; at least 7 that fix the
        datum -> ``exterior_orientation``.
    sigma : float or array-like, shape (...)
        Standard deviation of each image coordinate (image units), for the tests and the
        covariances.
    alpha : float
        Significance level of the rectangularity test.
    second_image : dict, optional
        {"image_points", "principal_point", "focal_length", "frame"} of a second image of
        the same parallelogram (missing fields are taken from the first image) ->
        ``relative_orientation``.
    refine : bool
        Run the least-squares refinement (covariances, optimal pose) when available.
    errors : {"raise", "status"}
        "raise": a bad problem raises (naming the problem index in a batch); "status":
        bad problems get NaN outputs, ``status`` and ``message``.

    Raises
    ------
    InputError, DegenerateConfigurationError
        See docs/parallelogram.md for every case.
    """
    check_choice(errors, "errors", ("raise", "status"))
    if not isinstance(alpha, (int, float)) or isinstance(alpha, bool) or not 0 < alpha < 1:
        raise InputError(f"alpha: must be a number between 0 and 1, got {alpha!r}")
    kind, ratio = _parse_shape(shape)
    xy_all = _to_photo(image_points, frame, principal_point, "image_points")
    lead = tuple(xy_all.shape[:-2])
    n = math.prod(lead)
    c_in = None if focal_length is None else _positive(focal_length, "focal_length")
    if c_in is None and kind == "parallelogram":
        raise InputError(
            'focal_length: required unless shape is "rectangle" or {"width_height_ratio": r}'
        )
    sig_in = _positive(sigma, "sigma")
    obj = None
    obj_kernel: FloatArray | None = None  # the kernel's object points: (12,) or (n, 4, 3)
    obj_complete: Any = None  # bool, or (n,) bools
    if object_points is not None:
        obj = as_array(object_points, "object_points", (4, 3), finite=False)
        finite = np.isfinite(obj)
        if not finite.all() and np.isinf(obj).any():
            raise InputError("object_points: contains inf (use null/NaN for unknown ones)")
        obj_complete = finite.all(axis=(-2, -1))
        obj_kernel = obj.reshape(12) if obj.ndim == 2 else obj  # one set for the whole batch
    if (
        not lead
        and second_image is None
        and not refine
        and sig_in.ndim == 0
        and c_in is not None
        and c_in.ndim == 0
        and (obj is None or (obj.ndim == 2 and bool(obj_complete)))
    ):
        # one problem: one call of the kernel; None sends it to the general path
        one = _orient_one(xy_all, float(c_in), kind, float(sig_in), float(alpha), obj_kernel)
        if one is not None:
            return one
    sig = _flat(sig_in, lead, n, ())
    if obj is not None and obj_complete is not None:
        if obj.ndim == 2:
            obj = np.broadcast_to(obj, (n, 4, 3))
            obj_complete = np.broadcast_to(obj_complete, (n,))
        else:
            each = _flat(obj, lead, n, (4, 3))
            assert each is not None
            obj = obj_kernel = each
            obj_complete = ~np.any(np.isnan(each), axis=(-2, -1))
    xy = np.ascontiguousarray(xy_all, dtype=np.float64).reshape(n, 4, 2)
    c = _flat(c_in, lead, n, ()) if c_in is not None else np.full(n, np.nan)
    assert xy is not None and c is not None and sig is not None
    xy2, c2 = None, None
    if second_image is not None:
        if not isinstance(second_image, Mapping) or "image_points" not in second_image:
            raise InputError("second_image: expected a mapping with image_points")
        extra = set(second_image) - set(_SECOND_FIELDS)
        if extra:
            raise InputError(
                f"second_image: unknown field {sorted(extra)[0]!r}; valid fields are "
                + ", ".join(_SECOND_FIELDS)
            )
        pp2 = second_image.get("principal_point", principal_point)
        xy2_all = _to_photo(
            second_image["image_points"], second_image.get("frame", frame), pp2, "second_image"
        )
        xy2 = _flat(xy2_all, lead, n, (4, 2))
        f2 = second_image.get("focal_length")
        c2 = (
            None if f2 is None else _flat(as_positive(f2, "second_image.focal_length"), lead, n, ())
        )

    batch = _Batch(n, errors, lead)

    # -- focal length ---------------------------------------------------------------------
    source = "given"
    if c_in is None:
        source = kind
        valid = _kernel(xy, c, sig, None, validate_only=True)
        _fail_invalid(batch, valid.codes, "image_points", xy)
        good = batch.good
        if good.size:
            if kind == "rectangle":
                c_est, code = focal_rectangle_status(xy[good])
                what = "rectangle"
            else:
                c_est, code = focal_ratio_status(xy[good], float(ratio))  # type: ignore[arg-type]
                what = "width/height ratio"
            for j in np.flatnonzero(code):
                batch.fail(
                    int(good[j]), DegenerateConfigurationError(_focal_message(code[j], what))
                )
            c[good] = c_est

    # -- the direct solution: validation, eq. (20), step 1, step 2 (core/_direct.c) ---------
    test = source == "given"
    impose = test and kind == "rectangle"
    table, codes, adjusted = _kernel(xy, c, sig, obj_kernel, test=test, impose=impose, alpha=alpha)
    codes[~batch.ok] = _direct.CODE_OK  # failed already (focal length)
    retest = _fail_invalid(batch, codes, "image_points", xy)
    for i in np.flatnonzero(codes == _direct.CODE_FLAT_ANGLE):
        batch.fail(
            int(i),
            DegenerateConfigurationError("the angle does not depend on the image coordinates"),
        )
    if xy2 is not None:
        valid = _kernel(xy2, c, sig, None, validate_only=True)
        _fail_invalid(batch, valid.codes, "second_image", xy2)
    # the problems the kernel did not finish go to the general functions, which give the
    # message where one fails (rarely more than a few rows)
    xy_used = xy if adjusted is None else adjusted
    distances = table[:, _direct.OUT_DISTANCES : _direct.OUT_DISTANCES + 4]
    model = table[:, _direct.OUT_MODEL : _direct.OUT_MODEL + 12].reshape(n, 4, 3)
    whr = table[:, _direct.OUT_RATIO]
    ang = table[:, _direct.OUT_ANGLE_DEG]
    rows = np.concatenate([retest, np.flatnonzero(codes == _direct.CODE_IMPOSE)])
    rows = rows[batch.ok[rows]]
    if rows.size:

        def general_test(idx: NDArray[np.intp]) -> dict[str, Any]:
            used, m = xy[idx].copy(), idx.size
            z, p = np.full(m, np.nan), np.full(m, np.nan)
            acc, done = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
            if test:
                t = rectangularity_test(xy[idx], c[idx], sigma=sig[idx], alpha=alpha)
                z, p, acc = t.statistic, t.p_value, t.accepted
                if impose and np.any(acc):
                    used[acc] = impose_rectangle(xy[idx][acc], c[idx][acc], sigma=sig[idx][acc])[0]
                    done = acc
            return {"z": z, "p": p, "acc": acc, "xy": used, "imp": done}

        rows, res = batch.run(general_test, np.sort(rows))
        if rows.size:
            table[rows, _direct.OUT_STATISTIC] = res["z"]
            table[rows, _direct.OUT_P_VALUE] = res["p"]
            table[rows, _direct.OUT_ACCEPTED] = res["acc"]
            table[rows, _direct.OUT_IMPOSED] = res["imp"]
            if adjusted is not None:
                adjusted[rows] = res["xy"]
    rows = np.sort(np.concatenate([rows, np.flatnonzero(codes == _direct.CODE_STEP1)]))
    rows = rows[batch.ok[rows]]

    def general_step1(idx: NDArray[np.intp]) -> dict[str, Any]:
        h = image_vectors(xy_used[idx], c[idx])
        C = distance_ratios_volumetric(h)
        m = model_points(C, h)
        return {
            "distances": distances_from_ratios(C, h),
            "model": m,
            "ratio": width_height_ratio(m),
            "angle": np.degrees(angle_at_p1(m)),
        }

    rows, res = batch.run(general_step1, rows)
    if rows.size:
        distances[rows], model[rows] = res["distances"], res["model"]
        whr[rows], ang[rows] = res["ratio"], res["angle"]
    rect: dict[str, Any] | None = None
    if test:
        rect = {
            "statistic": table[:, _direct.OUT_STATISTIC],
            "p_value": table[:, _direct.OUT_P_VALUE],
            "accepted": table[:, _direct.OUT_ACCEPTED] == 1.0,
            "alpha": float(alpha),
        }
        if kind == "rectangle":
            for row in np.flatnonzero(batch.ok & ~rect["accepted"]).tolist():
                batch.warnings[row].append(
                    f"rectangularity rejected at alpha = {alpha:g} (p = "
                    f"{rect['p_value'][row]:.3g}): the right angle was not imposed"
                )
    imposed = table[:, _direct.OUT_IMPOSED] == 1.0

    # -- step 2 -----------------------------------------------------------------------------
    eo: dict[str, FloatArray] | None = None
    if obj is not None and obj_complete is not None:
        eo = {
            "projection_centre": table[:, _direct.OUT_CENTRE : _direct.OUT_CENTRE + 3],
            "rotation_matrix": table[:, _direct.OUT_ROTATION : _direct.OUT_ROTATION + 9].reshape(
                n, 3, 3
            ),
            "omega_phi_kappa_deg": table[:, _direct.OUT_OPK_DEG : _direct.OUT_OPK_DEG + 3],
            "scale": table[:, _direct.OUT_SCALE],
        }
        o = obj

        def general_step2(idx: NDArray[np.intp]) -> dict[str, Any]:
            res = exterior_orientation(model[idx], o[idx])
            for i in idx[np.asarray(res.ambiguous).reshape(-1)]:
                batch.warnings[i].extend(res.warnings)
            return {"X0": res.projection_centre, "R": res.rotation_matrix, "scale": res.scale}

        partial = np.flatnonzero(~obj_complete)
        rows = np.concatenate([rows, partial, np.flatnonzero(codes == _direct.CODE_STEP2)])
        rows = np.unique(rows[batch.ok[rows]])
        rows, res = batch.run(general_step2, rows)
        if rows.size:
            eo["projection_centre"][rows] = res["X0"]
            eo["rotation_matrix"][rows] = res["R"]
            eo["scale"][rows] = res["scale"]
            eo["omega_phi_kappa_deg"][rows] = np.degrees(opk_from_matrix(res["R"]))

    # -- relative orientation -----------------------------------------------------------
    ro: dict[str, FloatArray] | None = None
    ro_cov: dict[str, FloatArray] = {}
    if xy2 is not None:
        ro = {
            "rotation_matrix": np.full((n, 3, 3), np.nan),
            "base_direction": np.full((n, 3), np.nan),
            "base": np.full((n, 3), np.nan),
            "scale_ratio": np.full(n, np.nan),
            "omega_phi_kappa_deg": np.full((n, 3), np.nan),
        }
        p2 = xy2

        def relative(idx: NDArray[np.intp]) -> dict[str, Any]:
            cc2 = c[idx] if c2 is None else c2[idx]
            res = relative_orientation(xy_used[idx], c[idx], p2[idx], cc2, sigma=sig[idx])
            out = {
                "R": res.rotation_matrix,
                "b": res.base,
                "bd": res.base_direction,
                "s": res.scale_ratio,
            }
            if refine:  # the covariances come with refine=True, as the refinement's
                cov = relative_orientation_covariance(res, c[idx], cc2, sigma=sig[idx])
                out.update({f"cov_{k}": v for k, v in cov.items()})
            return out

        ok, out = batch.run(relative, batch.good)
        if ok.size:
            ro["rotation_matrix"][ok] = out["R"]
            ro["base"][ok] = out["b"]
            ro["base_direction"][ok] = out["bd"]
            ro["scale_ratio"][ok] = out["s"]
            for k in [k for k in out if k.startswith("cov_")]:
                full = np.full((n, *out[k].shape[1:]), np.nan)
                full[ok] = out[k]
                ro_cov[f"relative_{k[4:]}"] = full

    # -- refinement -------------------------------------------------------------------------
    covariance: dict[str, FloatArray] = {}
    second: dict[str, FloatArray] | None = None
    if refine:
        covariance, second = _refine(
            batch, xy, c, source, kind, ratio, imposed, model, obj, eo, sig,
            distances, whr, ang,
        )  # fmt: skip

    covariance.update(ro_cov)

    # -- output -----------------------------------------------------------------------------
    bad = ~batch.ok
    for arr in (distances, model, whr, ang, c):
        arr[bad] = np.nan
    if eo is not None:
        for arr in eo.values():
            arr[bad] = np.nan
    if ro is not None:
        fine = ~np.isnan(ro["rotation_matrix"][:, 0, 0])
        if np.any(fine):
            ro["omega_phi_kappa_deg"][fine] = np.degrees(
                opk_from_matrix(ro["rotation_matrix"][fine])
            )
    if rect is not None:
        rect["statistic"][bad] = np.nan
        rect["p_value"][bad] = np.nan
        rect["accepted"][bad] = False

    def shaped(a: FloatArray) -> FloatArray:
        return a.reshape((*lead, *a.shape[1:]))

    warnings = np.empty(n, dtype=object)
    warnings.fill(())
    for row, texts in batch.warnings.items():
        if texts:
            warnings[row] = tuple(dict.fromkeys(texts))
    status, message = np.full(n, _STATUS_OK), np.full(n, "")
    if batch.failures:
        st, msg = status.astype(object), message.astype(object)
        for row, (why, text) in batch.failures.items():
            st[row], msg[row] = why, text
        status, message = st.astype(str), msg.astype(str)
    return OrientationResult(
        distances=shaped(distances),
        model_points=shaped(model),
        width_height_ratio=shaped(whr),
        angle_deg=shaped(ang),
        focal_length=shaped(c),
        focal_length_source=source,
        rectangularity=None
        if rect is None
        else {k: (v if k == "alpha" else shaped(v)) for k, v in rect.items()},
        exterior_orientation=None if eo is None else {k: shaped(v) for k, v in eo.items()},
        relative_orientation=None if ro is None else {k: shaped(v) for k, v in ro.items()},
        covariance={k: shaped(v) for k, v in covariance.items()},
        warnings=warnings.reshape(lead),
        status=status.reshape(lead),
        message=message.reshape(lead),
        second_solution=None if second is None else {k: shaped(v) for k, v in second.items()},
    )


def _orient_one(
    xy: FloatArray, c: float, kind: str, sigma: float, alpha: float, obj: FloatArray | None
) -> OrientationResult | None:
    """One problem with a given focal length and whole (or no) object points: one call of
    the kernel, the result as views of its row. None when the kernel did not finish it, so
    that the general path gives the result or the message."""
    out, code = np.empty((1, _direct.N_OUT)), np.empty(1, dtype=np.int8)
    _direct.solve(
        np.ascontiguousarray(xy, dtype=np.float64), np.array([c]), np.array([sigma]),
        None if obj is None else np.ascontiguousarray(obj, dtype=np.float64), 0,
        False, True, kind == "rectangle", alpha, COLLINEAR_TOLERANCE, out, code, None,
    )  # fmt: skip
    if code[0] != _direct.CODE_OK:
        return None
    row = out[0]

    def one(k: int) -> FloatArray:
        return row[k, ...]  # a 0-d view, as the batch path gives for one problem

    warn = np.empty((), dtype=object)
    warn[()] = ()
    accepted = row[_direct.OUT_ACCEPTED] == 1.0
    if kind == "rectangle" and not accepted:
        p = row[_direct.OUT_P_VALUE]
        warn[()] = (
            f"rectangularity rejected at alpha = {alpha:g} (p = {p:.3g}): the right angle "
            "was not imposed",
        )
    eo: dict[str, FloatArray] | None = None
    if obj is not None:
        eo = {
            "projection_centre": row[_direct.OUT_CENTRE : _direct.OUT_CENTRE + 3],
            "rotation_matrix": row[_direct.OUT_ROTATION : _direct.OUT_ROTATION + 9].reshape(3, 3),
            "omega_phi_kappa_deg": row[_direct.OUT_OPK_DEG : _direct.OUT_OPK_DEG + 3],
            "scale": one(_direct.OUT_SCALE),
        }
    return OrientationResult(
        distances=row[_direct.OUT_DISTANCES : _direct.OUT_DISTANCES + 4],
        model_points=row[_direct.OUT_MODEL : _direct.OUT_MODEL + 12].reshape(4, 3),
        width_height_ratio=one(_direct.OUT_RATIO),
        angle_deg=one(_direct.OUT_ANGLE_DEG),
        focal_length=np.array(c),
        focal_length_source="given",
        rectangularity={
            "statistic": one(_direct.OUT_STATISTIC),
            "p_value": one(_direct.OUT_P_VALUE),
            "accepted": np.array(accepted),
            "alpha": alpha,
        },
        exterior_orientation=eo,
        relative_orientation=None,
        covariance={},
        warnings=warn,
        status=np.array(_STATUS_OK),
        message=np.array(""),
        second_solution=None,
    )


def _refine(
    batch: _Batch,
    xy: FloatArray,
    c: FloatArray,
    source: str,
    kind: str,
    ratio: float | None,
    imposed: NDArray[np.bool_],
    model: FloatArray,
    obj: FloatArray | None,
    eo: dict[str, FloatArray] | None,
    sig: FloatArray,
    distances: FloatArray,
    whr: FloatArray,
    ang: FloatArray,
) -> tuple[dict[str, FloatArray], dict[str, FloatArray] | None]:
    """Fill covariances and the refined values from the refinement (optional)."""
    try:
        from photogeom.parallelogram._refinement import refine_parallelogram
    except ImportError:  # pragma: no cover - the module is optional
        for i in batch.good:
            batch.warnings[i].append("refinement unavailable: no covariances computed")
        return {}, None
    good = batch.good
    if eo is not None:
        good = good[~np.isnan(eo["rotation_matrix"][good, 0, 0])]
    if good.size == 0:
        return {}, None
    n = batch.n
    # A rectangle that failed its test is refined as a parallelogram; one that passed (or
    # whose focal length came from it) keeps the right angle.
    groups: list[tuple[NDArray[np.intp], object]] = []
    if kind == "rectangle" and source == "given":
        groups = [(good[imposed[good]], "rectangle"), (good[~imposed[good]], "parallelogram")]
    elif kind == "ratio":
        groups = [(good, ("ratio", ratio))]
    else:
        groups = [(good, kind)]
    covariance: dict[str, FloatArray] = {}
    second: dict[str, FloatArray] | None = None
    for idx, shp in groups:
        if idx.size == 0:
            continue
        kwargs: dict[str, Any] = {}
        if obj is not None and eo is not None:
            kwargs = {
                "object_points": obj[idx],
                "initial_rotation": eo["rotation_matrix"][idx],
                "initial_centre": eo["projection_centre"][idx],
                "initial_scale": eo["scale"][idx],
            }
        try:
            sol = refine_parallelogram(
                xy[idx],
                c[idx],
                estimate_focal=source != "given",
                shape=shp,
                initial_model_points=model[idx],
                sigma=sig[idx],
                **kwargs,
            )
        except PhotogeomError as exc:
            for i in idx:
                batch.warnings[i].append(f"refinement failed ({exc}); direct solution reported")
            continue
        conv = np.asarray(sol.converged, dtype=bool).reshape(idx.size)
        for i in idx[~conv]:
            batch.warnings[i].append("refinement did not converge; direct solution reported")
        use = idx[conv]
        sel = np.flatnonzero(conv)
        # renormalise exactly: distances[0] == 1 and |P1| == 1 (DESIGN.md)
        mp = sol.model_points[sel]
        model[use] = mp / np.linalg.norm(mp[:, :1], axis=-1, keepdims=True)
        distances[use] = sol.distances[sel] / sol.distances[sel][:, :1]
        whr[use] = sol.width_height_ratio[sel]
        ang[use] = sol.angle_deg[sel]
        c[use] = sol.focal_length[sel]
        if eo is not None and sol.rotation_matrix is not None and sol.projection_centre is not None:
            eo["rotation_matrix"][use] = sol.rotation_matrix[sel]
            eo["omega_phi_kappa_deg"][use] = np.degrees(opk_from_matrix(sol.rotation_matrix[sel]))
            eo["projection_centre"][use] = sol.projection_centre[sel]
            if sol.scale is not None:
                eo["scale"][use] = sol.scale[sel]
        for k, v in sol.covariance.items():
            if k not in covariance:
                covariance[k] = np.full((n, *v.shape[1:]), np.nan)
            covariance[k][use] = v[sel]
        if sol.second_solution is not None:
            if second is None:
                second = {}
            for k, v in sol.second_solution.items():
                if v is None:
                    continue
                arr = np.asarray(v)
                # named as in exterior_orientation
                name = k
                if name not in second:
                    fill: Any = False if arr.dtype == bool else np.nan
                    second[name] = np.full((n, *arr.shape[1:]), fill, dtype=arr.dtype)
                second[name][use] = arr[sel]
    if second is not None and "rotation_matrix" in second:
        R = second["rotation_matrix"]
        ok = np.all(np.isfinite(R), axis=(-2, -1))
        opk = np.full((n, 3), np.nan)
        if np.any(ok):
            opk[ok] = np.degrees(opk_from_matrix(R[ok]))
        second["omega_phi_kappa_deg"] = opk
    return covariance, second


# --------------------------------------------------------------------------------------
# JSON input
# --------------------------------------------------------------------------------------
def _number_array(
    value: object, name: str, shape: tuple[int, ...], *, nulls: bool = False
) -> FloatArray:
    def conv(v: object) -> object:
        if isinstance(v, list):
            return [conv(x) for x in v]
        if v is None and nulls:
            return float("nan")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{name}: expected numbers{' or null' if nulls else ''}, got {v!r}")
        return float(v)

    numbers = conv(value)
    try:
        arr = np.asarray(numbers, dtype=np.float64)
    except ValueError:  # nested lists of unequal lengths
        raise InputError(
            f"{name}: expected an array of shape {shape}, got nested lists of unequal lengths"
        ) from None
    if arr.shape != shape:
        raise InputError(f"{name}: expected an array of shape {shape}, got shape {arr.shape}")
    if not nulls and not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or inf")
    return arr


def _positive_or_null(value: object, name: str) -> float | None:
    if value is None:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not value > 0
        or math.isinf(value)
    ):
        raise InputError(f"{name}: expected a positive number or null, got {value!r}")
    return float(value)


def from_json(data: object) -> dict[str, Any]:
    """Keyword arguments for :func:`orient_parallelogram` from DESIGN.md's input JSON.

    ``orient_parallelogram(**from_json(json.load(f)))`` solves one problem. Every bad field
    raises an InputError with one line that names it.
    """
    if not isinstance(data, Mapping):
        raise InputError(f"input: expected a JSON object, got {type(data).__name__}")
    unknown = [k for k in data if k not in INPUT_FIELDS and not str(k).startswith("_")]
    if unknown:
        raise InputError(
            f"input: unknown field {unknown[0]!r}; valid fields are {', '.join(INPUT_FIELDS)}"
        )
    if "image_points" not in data:
        raise InputError("image_points: required (four [u, v] corners in cyclic order)")
    out: dict[str, Any] = {
        "image_points": _number_array(data["image_points"], "image_points", (4, 2))
    }
    frame = data.get("frame", "pixel")
    if not isinstance(frame, str):
        raise InputError(f'frame: expected "pixel" or "photo", got {frame!r}')
    out["frame"] = check_choice(frame, "frame", ("pixel", "photo"))
    if data.get("principal_point") is not None:
        out["principal_point"] = _number_array(data["principal_point"], "principal_point", (2,))
    out["focal_length"] = _positive_or_null(data.get("focal_length"), "focal_length")
    shape = data.get("shape", "parallelogram")
    _parse_shape(shape)
    out["shape"] = shape
    if data.get("object_points") is not None:
        out["object_points"] = _number_array(
            data["object_points"], "object_points", (4, 3), nulls=True
        )
    sigma = _positive_or_null(data.get("sigma", 1.0), "sigma")
    out["sigma"] = 1.0 if sigma is None else sigma
    alpha = data.get("alpha", 0.05)
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0 < alpha < 1:
        raise InputError(f"alpha: expected a number between 0 and 1, got {alpha!r}")
    out["alpha"] = float(alpha)
    refine = data.get("refine", True)
    if not isinstance(refine, bool):
        raise InputError(f"refine: expected true or false, got {refine!r}")
    out["refine"] = refine
    second = data.get("second_image")
    if second is not None:
        if not isinstance(second, Mapping):
            raise InputError("second_image: expected a JSON object")
        bad = [k for k in second if k not in _SECOND_FIELDS and not str(k).startswith("_")]
        if bad:
            raise InputError(
                f"second_image: unknown field {bad[0]!r}; valid fields are "
                + ", ".join(_SECOND_FIELDS)
            )
        if "image_points" not in second:
            raise InputError("second_image.image_points: required")
        s: dict[str, Any] = {
            "image_points": _number_array(
                second["image_points"], "second_image.image_points", (4, 2)
            )
        }
        if second.get("principal_point") is not None:
            s["principal_point"] = _number_array(
                second["principal_point"], "second_image.principal_point", (2,)
            )
        if "frame" in second:
            f = second["frame"]
            if not isinstance(f, str):
                raise InputError(f'second_image.frame: expected "pixel" or "photo", got {f!r}')
            s["frame"] = check_choice(f, "second_image.frame", ("pixel", "photo"))
        fl = _positive_or_null(second.get("focal_length"), "second_image.focal_length")
        if fl is not None:
            s["focal_length"] = fl
        out["second_image"] = s
    return out
