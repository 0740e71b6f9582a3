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
image; and the least-squares refinement with covariances (photogeom.core.refinement).
With ``errors="status"`` a bad problem of a batch gets NaN outputs, a status and a message
instead of failing the batch.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom.core import _parallelogram_fast as fast
from photogeom.core.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.core.parallelogram import (
    _focal_message,
    angle_at_p1,
    distance_ratios_volumetric,
    distances_from_ratios,
    focal_ratio_status,
    focal_rectangle_status,
    image_vectors,
    impose_rectangle,
    model_points,
    quadrilateral_status,
    width_height_ratio,
)
from photogeom.core.parallelogram_orientation import (
    exterior_orientation,
    relative_orientation,
    relative_orientation_covariance,
)
from photogeom.core.rotation import opk_from_matrix
from photogeom.core.validation import as_array, as_positive, check_choice

__all__ = ["INPUT_FIELDS", "OrientationResult", "from_json", "orient_parallelogram"]

FloatArray = NDArray[np.float64]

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
        From the refinement (see photogeom.core.refinement); with a second image also
        "relative_omega_phi_kappa_deg", "relative_base", "relative_base_direction"
        (..., 3, 3) and "relative_scale_ratio" (...) of the adjusted relative orientation
        (photogeom.core.parallelogram_orientation.relative_orientation_covariance);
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
        self.status = np.full(n, _STATUS_OK, dtype=object)
        self.ok = np.ones(n, dtype=bool)
        self.message = np.full(n, "", dtype=object)
        self.warnings: defaultdict[int, list[str]] = defaultdict(list)  # rows with warnings

    @property
    def good(self) -> NDArray[np.intp]:
        return np.flatnonzero(self.ok)

    def fail(self, i: int, exc: PhotogeomError) -> None:
        if self.errors == "raise":
            pos = tuple(int(k) for k in np.unravel_index(i, self.shape))
            where = "" if not pos else f" (problem {pos[0] if len(pos) == 1 else pos})"
            raise type(exc)(f"{exc}{where}") from None
        self.status[i] = "invalid_input" if isinstance(exc, InputError) else "degenerate"
        self.ok[i] = False
        self.message[i] = str(exc)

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


def _columns(a: FloatArray) -> tuple[Any, list[Any]]:
    """The fast kernels' namespace and columns of ``a`` (m, ...): Python floats for one
    problem (m == 1), contiguous arrays (m,) otherwise; C order of the trailing axes."""
    flat = a.reshape(len(a), -1)
    if len(a) == 1:
        return fast.SCALAR, flat[0].tolist()
    return fast.NUMPY, list(np.ascontiguousarray(flat.T))


def _column(a: FloatArray, K: Any) -> Any:
    """One column (m,) for the namespace K (a float for the scalar one)."""
    return float(a[0]) if K is fast.SCALAR else np.ascontiguousarray(a)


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
    n = int(np.prod(lead, dtype=np.int64))
    c_in = None if focal_length is None else _positive(focal_length, "focal_length")
    if c_in is None and kind == "parallelogram":
        raise InputError(
            'focal_length: required unless shape is "rectangle" or {"width_height_ratio": r}'
        )
    sig_in = _positive(sigma, "sigma")
    obj = None
    obj_shared: list[float] | None = None
    if object_points is not None:
        obj = as_array(object_points, "object_points", (4, 3), finite=False)
        if np.any(np.isinf(obj)):
            raise InputError("object_points: contains inf (use null/NaN for unknown ones)")
        if obj.ndim == 2 and not np.any(np.isnan(obj)):
            obj_shared = obj.reshape(-1).tolist()  # one set of points for the whole batch
    if (
        not lead
        and second_image is None
        and not refine
        and sig_in.ndim == 0
        and (c_in is None or c_in.ndim == 0)
        and (obj is None or obj.ndim == 2)
    ):
        # one problem: the scalar path (Python floats); None sends it to the general one
        one = _orient_one(xy_all, c_in, kind, ratio, float(sig_in), float(alpha), obj)
        if one is not None:
            return one
    sig = _flat(sig_in, lead, n, ())
    if obj is not None:
        obj = _flat(obj, lead, n, (4, 3))
    xy = _flat(xy_all, lead, n, (4, 2))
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
    # -- validation of each problem -----------------------------------------------------
    for name, pts in (("image_points", xy), ("second_image", xy2)):
        if pts is None:
            continue
        finite = np.all(np.isfinite(pts), axis=(-2, -1))
        for i in np.flatnonzero(~finite & batch.ok):
            batch.fail(int(i), InputError(f"{name}: contains NaN or inf"))
        good = batch.good
        if good.size:
            K, cols = _columns(pts[good])
            code, _ = fast.quadrilateral_codes(cols[0::2], cols[1::2], K)
            bad = np.flatnonzero(np.atleast_1d(code))
            if bad.size:  # the messages from the general classifier, for the bad rows only
                st, msgs = quadrilateral_status(pts[good[bad]])
                for j in np.flatnonzero(st):
                    text = msgs[j].replace("photo_points", name)
                    batch.fail(int(good[bad[j]]), DegenerateConfigurationError(text))

    # -- focal length ---------------------------------------------------------------------
    source = "given"
    if c_in is None:
        source = kind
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

    # -- rectangularity (eq. 20) ----------------------------------------------------------
    rect: dict[str, Any] | None = None
    xy_used = xy.copy()
    imposed = np.zeros(n, dtype=bool)
    if source == "given":
        rect = {
            "statistic": np.full(n, np.nan),
            "p_value": np.full(n, np.nan),
            "accepted": np.zeros(n, dtype=bool),
            "alpha": float(alpha),
        }
        good = batch.good
        if good.size:
            K, cols = _columns(xy[good])
            cg, sg = _column(c[good], K), _column(sig[good], K)
            first = fast.cos_angle_gradient(cols[0::2], cols[1::2], cg, K)
            z, p, fine = fast.rectangularity_statistic(*first, sg, K)
            fine = np.atleast_1d(fine)
            for j in np.flatnonzero(~fine):
                batch.fail(
                    int(good[j]),
                    DegenerateConfigurationError(
                        "the angle does not depend on the image coordinates"
                    ),
                )
            rect["statistic"][good] = z
            rect["p_value"][good] = p
            rect["accepted"][good] = np.atleast_1d(p >= alpha) & fine
            if kind == "rectangle":
                accepted = rect["accepted"][good]
                for i in good[fine & ~accepted]:
                    batch.warnings[i].append(
                        f"rectangularity rejected at alpha = {alpha:g} (p = "
                        f"{rect['p_value'][i]:.3g}): the right angle was not imposed"
                    )
                sel = np.flatnonzero(accepted)
                if sel.size:
                    todo = good[sel]
                    if K is fast.SCALAR:
                        sub_cols, sub_c, sub_first = cols, cg, first
                    else:
                        sub_cols = [col[sel] for col in cols]
                        sub_c = cg[sel]
                        sub_first = (
                            first[0][sel],
                            [g[sel] for g in first[1]],
                            [g[sel] for g in first[2]],
                        )
                    ax, ay, done = fast.impose_rectangle_fast(
                        sub_cols[0::2], sub_cols[1::2], sub_c, sub_first, K
                    )
                    done = np.atleast_1d(done)
                    xy_used[todo, :, 0] = np.stack(np.broadcast_arrays(*ax), axis=-1)
                    xy_used[todo, :, 1] = np.stack(np.broadcast_arrays(*ay), axis=-1)
                    imposed[todo[done]] = True

                    def adjust(idx: NDArray[np.intp]) -> dict[str, Any]:
                        return {"xy": impose_rectangle(xy[idx], c[idx], sigma=sig[idx])[0]}

                    ok, out = batch.run(adjust, todo[~done])  # the general path, rarely
                    if ok.size:
                        xy_used[ok] = out["xy"]
                        imposed[ok] = True

    # -- step 1: ratios, model, shape -----------------------------------------------------
    def step1(idx: NDArray[np.intp]) -> dict[str, Any]:
        h = image_vectors(xy_used[idx], c[idx])
        C = distance_ratios_volumetric(h)
        m = model_points(C, h)
        return {
            "distances": distances_from_ratios(C, h),
            "model": m,
            "ratio": width_height_ratio(m),
            "angle": np.degrees(angle_at_p1(m)),
        }

    distances = np.full((n, 4), np.nan)
    model = np.full((n, 4, 3), np.nan)
    whr = np.full(n, np.nan)
    ang = np.full(n, np.nan)
    good = batch.good
    if good.size:
        K, cols = _columns(xy_used[good])
        d_f, m_f, r_f, a_f, fine = fast.step1_outputs(
            cols[0::2], cols[1::2], _column(c[good], K), K
        )
        fine = np.atleast_1d(fine)
        distances[good] = np.stack(np.broadcast_arrays(*d_f), axis=-1)
        model[good] = np.stack([np.stack(np.broadcast_arrays(*p), axis=-1) for p in m_f], axis=-2)
        whr[good] = r_f
        ang[good] = np.degrees(a_f)
        if not np.all(fine):  # the general path gives the message
            for arr in (distances, model, whr, ang):
                arr[good[~fine]] = np.nan
            ok, out = batch.run(step1, good[~fine])
            if ok.size:
                distances[ok], model[ok], whr[ok], ang[ok] = (
                    out["distances"],
                    out["model"],
                    out["ratio"],
                    out["angle"],
                )

    # -- step 2 -----------------------------------------------------------------------------
    eo: dict[str, FloatArray] | None = None
    if obj is not None:
        eo = {
            "projection_centre": np.full((n, 3), np.nan),
            "rotation_matrix": np.full((n, 3, 3), np.nan),
            "omega_phi_kappa_deg": np.full((n, 3), np.nan),
            "scale": np.full(n, np.nan),
        }
        o = obj

        def step2(idx: NDArray[np.intp]) -> dict[str, Any]:
            res = exterior_orientation(model[idx], o[idx])
            for i in idx[np.asarray(res.ambiguous).reshape(-1)]:
                batch.warnings[i].extend(res.warnings)
            return {"X0": res.projection_centre, "R": res.rotation, "scale": res.scale}

        good = batch.good
        complete = ~np.any(np.isnan(obj[good]), axis=(-2, -1))
        general = good[~complete]
        if np.any(complete):
            sel = np.flatnonzero(complete)
            rows = good[sel]
            K, mcols = _columns(model[rows])
            ocols = obj_shared if obj_shared is not None else _columns(obj[rows])[1]
            R_f, X0_f, lam_f, fine = fast.step2_complete(
                [mcols[3 * i : 3 * i + 3] for i in range(4)],
                [ocols[3 * i : 3 * i + 3] for i in range(4)],
                K,
            )
            fine = np.atleast_1d(fine)
            eo["rotation_matrix"][rows] = np.stack(np.broadcast_arrays(*R_f), axis=-1).reshape(
                -1, 3, 3
            )
            eo["projection_centre"][rows] = np.stack(np.broadcast_arrays(*X0_f), axis=-1)
            eo["scale"][rows] = lam_f
            general = np.sort(np.concatenate([general, rows[~fine]]))
        ok, out = batch.run(step2, general)  # partly known points, or degenerate rows
        if ok.size:
            eo["projection_centre"][ok] = out["X0"]
            eo["rotation_matrix"][ok] = out["R"]
            eo["scale"][ok] = out["scale"]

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
                "R": res.rotation,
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
        fine = ~np.isnan(eo["rotation_matrix"][:, 0, 0])
        if np.any(fine):
            eo["omega_phi_kappa_deg"][fine] = fast.opk_degrees(eo["rotation_matrix"][fine])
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
    failed = bool(np.any(bad))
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
        status=batch.status.astype(str).reshape(lead) if failed else np.full(lead, _STATUS_OK),
        message=batch.message.astype(str).reshape(lead) if failed else np.full(lead, ""),
        second_solution=None if second is None else {k: shaped(v) for k, v in second.items()},
    )


def _orient_one(
    xy: FloatArray,
    c_in: FloatArray | None,
    kind: str,
    ratio: float | None,
    sigma: float,
    alpha: float,
    obj: FloatArray | None,
) -> OrientationResult | None:
    """The direct solution of one good problem with Python floats (the same kernels and
    numbers as the batch); None when anything is amiss, so that the general path gives
    the status or the exception with its message."""
    K = fast.SCALAR
    vals = xy.reshape(8).tolist()
    if not all(map(math.isfinite, vals)):
        return None
    x, y = vals[0::2], vals[1::2]
    warnings: list[str] = []
    try:
        code, _ = fast.quadrilateral_codes(x, y, K)
        if code:
            return None
        source = "given"
        if c_in is None:
            source = kind
            if kind == "rectangle":
                c_est, status = focal_rectangle_status(xy)
            else:
                c_est, status = focal_ratio_status(xy, float(ratio))  # type: ignore[arg-type]
            if status:
                return None
            c = float(c_est)
        else:
            c = float(c_in)
        rect: dict[str, Any] | None = None
        xu, yu = x, y
        if source == "given":
            first = fast.cos_angle_gradient(x, y, c, K)
            z, p, fine = fast.rectangularity_statistic(*first, sigma, K)
            if not fine:
                return None
            accepted = bool(p >= alpha)
            rect = {
                "statistic": np.array(z),
                "p_value": np.array(p),
                "accepted": np.array(accepted),
                "alpha": alpha,
            }
            if kind == "rectangle":
                if accepted:
                    xu, yu, done = fast.impose_rectangle_fast(x, y, c, first, K)
                    if not done:
                        return None
                else:
                    warnings.append(
                        f"rectangularity rejected at alpha = {alpha:g} (p = {p:.3g}): the "
                        "right angle was not imposed"
                    )
        d, m, r, a, fine = fast.step1_outputs(xu, yu, c, K)
        if not fine:
            return None
        eo: dict[str, FloatArray] | None = None
        if obj is not None:
            ov = obj.reshape(12).tolist()
            if not all(map(math.isfinite, ov)):
                return None  # partly known points: the general path
            R, X0, lam, fine = fast.step2_complete(m, [ov[3 * i : 3 * i + 3] for i in range(4)], K)
            if not fine:
                return None
            eo = {
                "projection_centre": np.array(X0),
                "rotation_matrix": np.array(R).reshape(3, 3),
                "omega_phi_kappa_deg": np.array(fast.opk_degrees_scalar(R)),
                "scale": np.array(lam),
            }
    except (ZeroDivisionError, OverflowError, ValueError):
        return None
    warn = np.empty(1, dtype=object)
    warn[0] = tuple(warnings)
    return OrientationResult(
        distances=np.array(d),
        model_points=np.array(m),
        width_height_ratio=np.array(r),
        angle_deg=np.array(math.degrees(a)),
        focal_length=np.array(c),
        focal_length_source=source,
        rectangularity=rect,
        exterior_orientation=eo,
        relative_orientation=None,
        covariance={},
        warnings=warn.reshape(()),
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
    """Fill covariances and the refined values from photogeom.core.refinement (optional)."""
    try:
        from photogeom.core.refinement import refine_parallelogram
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
        if eo is not None and sol.rotation is not None and sol.projection_centre is not None:
            eo["rotation_matrix"][use] = sol.rotation[sel]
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
                name = "rotation_matrix" if k == "rotation" else k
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

    arr = np.asarray(conv(value), dtype=np.float64)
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
