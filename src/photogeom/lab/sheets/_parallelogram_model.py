"""The model of sheet "parallelogram": the library's solution and the Monte Carlo.

parameters -> scene (:mod:`photogeom.lab.sheets._parallelogram_scene`: a parallelogram on
the ground Z = 0 and a frame camera aimed at its centre) -> the camera's photo (true
corners plus noise from a fixed rng) -> the library's solution
(:func:`photogeom.orient_parallelogram`, the step-1 functions of
:mod:`photogeom.parallelogram._step1`) and a Monte Carlo of 200 noisy photos through the
batch API, next to the covariance stated for the same estimator: the direct solution's
own (the image covariance propagated through the direct method's Jacobian) for the
direct Monte Carlo, the refinement's for the refined one. No drawing here: the pictures
are made in :mod:`photogeom.lab.sheets.parallelogram`.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom._typing import FloatArray
from photogeom.errors import DegenerateConfigurationError, PhotogeomError
from photogeom.lab.sheets._parallelogram_scene import (
    GEOMETRY_KEYS,
    Scene,
    camera_rotation,
    diagonal_ratio,
    known_shape_text,
    scene_from_params,
)
from photogeom.lab.sheets._parallelogram_scene import problem_fields as _problem
from photogeom.lab.sheets.base import ParamValue
from photogeom.parallelogram import (
    OrientationResult,
    distance_ratios_vanishing,
    distance_ratios_volumetric,
    distances_from_ratios,
    image_vectors,
    orient_parallelogram,
    rectangularity_test,
)

__all__ = [
    "ALPHA",
    "FRAME_SIZE",
    "GEOMETRY_KEYS",
    "MC_SAMPLES",
    "Scene",
    "Solution",
    "camera_rotation",
    "diagonal_ratio",
    "known_shape_text",
    "scene_from_params",
    "solve",
    "vanishing_points",
]


#: The photo: columns x rows in pixels, principal point in the middle.
FRAME_SIZE = (1600.0, 1200.0)
#: Number of noisy repetitions of the Monte Carlo.
MC_SAMPLES = 200
#: Significance level of the rectangularity test.
ALPHA = 0.05
#: sigma used for the tests and the stated covariance when the noise is switched off.
_SIGMA_FLOOR = 1e-3


@lru_cache(maxsize=8)
def _noise(rng_seed: int) -> FloatArray:
    """Standard-normal noise (1 + MC_SAMPLES, 4, 2): row 0 for the observed photo."""
    return np.random.default_rng(rng_seed).standard_normal((1 + MC_SAMPLES, 4, 2))


# --------------------------------------------------------------------------------------
# the solution
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Solution:
    """What the sheet computes for one set of parameters (see :func:`solve`).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> sol = solve(get_sheet("parallelogram").resolve())
    >>> sol.source, len(sol.mc_centres)
    ('rectangle', 200)
    """

    scene: Scene
    observed: FloatArray
    source: str
    sigma: float
    result: OrientationResult
    focal_message: str
    ratios: FloatArray
    true_ratios: FloatArray
    distances_volumetric: FloatArray
    distances_vanishing: FloatArray
    rect_test: Any
    refined_mc: bool
    stated_centre_cov: FloatArray | None
    stated_focal_sd: float | None
    stated_message: str
    stated_source: str
    refined_centre_cov: FloatArray | None
    refined_focal_sd: float | None
    mc_centres: FloatArray
    mc_focal: FloatArray
    mc_failed: int
    mc_failure: str


#: Below this tilt (deg) c is barely determined: the whole solution (and its refusals).
_REFINE_FROM_TRUTH_MIN_TILT = 2.0


def resection_covariances(
    corners: FloatArray, R: FloatArray, X0: FloatArray, c: float, focal_unknown: bool = True
) -> FloatArray:
    """The least-squares resection's covariance for sigma = 1 px at the truth, for K
    cameras at once: ``(A^T A)^-1`` (K, 7, 7) of the unknowns X0, a small rotation q of
    the camera and c ((K, 6, 6) without c when ``focal_unknown`` is False); NaN where A
    is (nearly) rank deficient.

    The observations are the eight photo coordinates ``x = -c v_x / v_z,
    y = -c v_y / v_z`` of ``v = R^T (X - X0)`` of the four ``corners`` (4, 3); A (8, 7)
    holds their derivatives by X0, by q (``R = R_true (I + [q]x)``, so ``dv/dq = [v]x``)
    and by c. ``R`` (K, 3, 3) and ``X0`` (K, 3) are the true cameras.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets._parallelogram_model import resection_covariances
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params
    >>> scene = scene_from_params(get_sheet("parallelogram").resolve())
    >>> cam = scene.camera
    >>> cov = resection_covariances(
    ...     scene.corners, cam.rotation_matrix[None], cam.projection_centre[None], 1200.0
    ... )
    >>> cov.shape, round(float(np.sqrt(cov[0, 6, 6])), 2)  # sd of c in px for 1 px noise
    ((1, 7, 7), 30.84)
    """
    v = (corners[None, :, :] - X0[:, None, :]) @ R  # (K, 4, 3): R^T (X - X0) per corner
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(vx)
    # d(x, y)/dv (K, 4, 2, 3): x = -c vx / vz, y = -c vy / vz
    dxy_dv = -c * np.stack(
        [
            np.stack([1.0 / vz, zero, -vx / vz**2], axis=-1),
            np.stack([zero, 1.0 / vz, -vy / vz**2], axis=-1),
        ],
        axis=-2,
    )
    dv_dx0 = np.broadcast_to(-R.transpose(0, 2, 1)[:, None], (len(R), 4, 3, 3))
    dv_dq = np.zeros((*v.shape, 3))  # [v]x: the cross-product matrix of each v
    dv_dq[..., 0, 1], dv_dq[..., 0, 2], dv_dq[..., 1, 2] = -vz, vy, -vx
    dv_dq[..., 1, 0], dv_dq[..., 2, 0], dv_dq[..., 2, 1] = vz, -vy, vx
    parts = [dxy_dv @ dv_dx0, dxy_dv @ dv_dq]
    if focal_unknown:
        parts.append(-np.stack([vx / vz, vy / vz], axis=-1)[..., None])  # d(x, y)/dc
    A = np.concatenate(parts, axis=-1).reshape(len(R), 8, -1)
    singular = np.linalg.svd(A, compute_uv=False)
    good = np.all(np.isfinite(singular), axis=-1) & (singular[:, -1] > 1e-10 * singular[:, 0])
    cov = np.full((len(R), A.shape[-1], A.shape[-1]), np.nan)
    if np.any(good):
        At = A[good].transpose(0, 2, 1)
        cov[good] = np.linalg.inv(At @ A[good])
    return cov


def _refined_from_truth(
    scene: Scene, source: str
) -> tuple[FloatArray | None, float | None, str] | None:
    """The refinement's covariance of X0 and sd of c for sigma = 1 px at the true
    solution of the noise-free photo, where the whole solution converges.

    With the four object points known the refinement is a resection (the shape
    condition of ``source`` follows from the object points and adds nothing): at its
    solution it states ``(A^T A)^-1`` for sigma = 1 (:func:`resection_covariances`),
    equal to what :func:`photogeom.parallelogram.refine_parallelogram` started at the
    truth states (tests/lab/sheets/test_parallelogram.py), at a tenth of its time. None
    when A is (nearly) rank deficient: then ask the whole solution."""
    cam = scene.camera
    cov = resection_covariances(
        scene.corners, cam.rotation_matrix[None], cam.projection_centre[None], scene.focal_length
    )[0]
    if not np.all(np.isfinite(cov)):
        return None
    return cov[:3, :3], float(np.sqrt(cov[6, 6])), ""


@lru_cache(maxsize=64)
def _stated(key: tuple[float, ...], source: str) -> tuple[FloatArray | None, float | None, str]:
    """Covariance of X0 (3, 3) and sd of c for sigma = 1 px from the refinement of the
    noise-free photo; (None, None, why) when the library refuses the configuration.

    For a focal length from the rectangle or the width/height ratio at a tilt of at least
    :data:`_REFINE_FROM_TRUTH_MIN_TILT` it is the refinement's covariance at the true
    solution in closed form (:func:`_refined_from_truth`, equal to the whole solution's
    to 1e-4 relative at worst, tests/lab/sheets/test_frame_caches.py); otherwise, or
    when A is rank deficient, it is the whole solution's."""
    params = dict(zip(GEOMETRY_KEYS, key, strict=True))
    scene = scene_from_params(params)
    if source in ("rectangle", "ratio") and params["cam_tilt"] >= _REFINE_FROM_TRUTH_MIN_TILT:
        quick = _refined_from_truth(scene, source)
        if quick is not None:
            return quick
    try:
        res = orient_parallelogram(
            scene.photo,
            frame="photo",
            object_points=scene.corners,
            sigma=1.0,
            refine=True,
            **_problem(scene, source),
        )
    except PhotogeomError as exc:
        return None, None, str(exc)
    cov = res.covariance.get("projection_centre")
    if cov is None:
        return None, None, "the refinement gave no covariance"
    sd = res.covariance.get("focal_length")
    return np.asarray(cov), (None if sd is None else float(np.sqrt(sd))), ""


#: Step of the central differences of the direct method's Jacobian (pixels): the direct
#: solution is smooth, so the truncation error (~ step^2) and the rounding error
#: (~ 1e-16 / step) are both far below the 1e-6 relative level.
_JACOBIAN_STEP = 1e-4


def _direct_estimates(
    scene: Scene, source: str, photos: FloatArray, sigma: float
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.str_]]:
    """The direct solution (no refinement) of photos (n, 4, 2) in two batch calls, in
    van den Heuvel's order: the focal length and the model from the shape alone (step 1,
    eqs. 4-19), then the model placed on the object points (step 2, eqs. 21-26, the
    linear Cayley solution) with each photo's focal length. Step 2 is given the shape
    "parallelogram", so it takes step 1's model as it is (for a rectangle it would first
    impose the right angle, eq. 20, where the test accepts it: an estimator that would
    change with the test's verdict from photo to photo). Centres (n, 3), focal lengths
    (n,), the mask of solved problems (n,) and their messages (n,)."""
    common: dict[str, Any] = {"frame": "photo", "sigma": sigma, "refine": False}
    step2_shape = "parallelogram"
    n = len(photos)
    if source == "given":
        focal, ok, message = np.full(n, scene.focal_length), np.ones(n, dtype=bool), [""] * n
    else:
        step1 = orient_parallelogram(photos, errors="status", **common, **_problem(scene, source))
        focal = np.asarray(step1.focal_length, dtype=float)
        ok = np.asarray(step1.status == "ok", dtype=bool)
        message = [str(m) for m in step1.message]
    centres = np.full((n, 3), np.nan)
    rows = np.flatnonzero(ok)
    if rows.size:
        step2 = orient_parallelogram(
            photos[rows],
            errors="status",
            focal_length=focal[rows],
            shape=step2_shape,
            object_points=scene.corners,
            **common,
        )
        solved = np.asarray(step2.status == "ok", dtype=bool)
        if step2.exterior_orientation is not None:
            centres[rows[solved]] = np.asarray(step2.exterior_orientation["projection_centre"])[
                solved
            ]
        for i in np.flatnonzero(~solved):
            ok[rows[i]] = False
            message[rows[i]] = str(step2.message[i])
    return centres, focal, ok, np.asarray(message)


def _jacobian_photos(scene: Scene) -> FloatArray:
    """The 16 photos (16, 4, 2) of the central differences: each of the eight photo
    coordinates of the noise-free photo moved by +step, then by -step."""
    steps = _JACOBIAN_STEP * np.eye(8).reshape(8, 4, 2)
    return scene.photo + np.concatenate([steps, -steps])


def _direct_covariance(
    centres: FloatArray,
    focal: FloatArray,
    ok: NDArray[np.bool_],
    message: NDArray[np.str_],
    source: str,
) -> tuple[FloatArray | None, float | None, str]:
    """Covariance of X0 (3, 3) and sd of c of the *direct* solution for sigma = 1 px from
    its estimates at the 16 photos of :func:`_jacobian_photos`: ``J J^T`` with J (4, 8)
    the Jacobian of (X0, c) with respect to the eight photo coordinates (independent, sd
    1 px); (None, None, why) when the direct method refuses a neighbouring photo."""
    if not np.all(ok):
        return None, None, str(message[~ok][0])
    est = np.column_stack([centres, focal])
    J = (est[:8] - est[8:]).T / (2.0 * _JACOBIAN_STEP)  # (4, 8): d(X0, c) / d(x1, ..., y4)
    cov = J @ J.T
    sd = None if source == "given" else float(np.sqrt(cov[3, 3]))
    return cov[:3, :3], sd, ""


#: (geometry, source) -> the direct solution's covariance for sigma = 1 px (LRU, 64).
_DirectCov = tuple[FloatArray | None, float | None, str]
_DIRECT_COV: OrderedDict[tuple[tuple[float, ...], str], _DirectCov] = OrderedDict()


def _remember(ck: tuple[tuple[float, ...], str], value: _DirectCov) -> _DirectCov:
    _DIRECT_COV[ck] = value
    _DIRECT_COV.move_to_end(ck)
    while len(_DIRECT_COV) > 64:
        _DIRECT_COV.popitem(last=False)
    return value


def _stated_direct(key: tuple[float, ...], source: str) -> _DirectCov:
    """The direct solution's covariance for sigma = 1 px (see :func:`_direct_covariance`),
    cached per geometry; the 16 problems in one batch call."""
    ck = (key, source)
    if ck in _DIRECT_COV:
        _DIRECT_COV.move_to_end(ck)
        return _DIRECT_COV[ck]
    scene = scene_from_params(dict(zip(GEOMETRY_KEYS, key, strict=True)))
    est = _direct_estimates(scene, source, _jacobian_photos(scene), 1.0)
    return _remember(ck, _direct_covariance(*est, source))


def _monte_carlo(
    scene: Scene,
    source: str,
    sigma: float,
    noise: FloatArray,
    refined: bool,
    key: tuple[float, ...] = (),
) -> tuple[FloatArray, FloatArray, int, str]:
    """Centres (n_ok, 3), focal lengths (n_ok,), number failed, first failure message.

    For the direct solution of a geometry ``key`` whose direct covariance is not yet
    cached, the 16 photos of its Jacobian ride along in the same batch call (one call per
    frame instead of two) and the covariance is cached.

    ``refined``: every sample through the least-squares refinement with the object
    coordinates (the estimator whose covariance the library states; about twice the
    time); else the direct solution (:func:`_direct_estimates`).
    """
    if sigma <= 0.0:
        return np.empty((0, 3)), np.empty(0), 0, ""
    photos = scene.photo + sigma * noise
    if not refined:
        ck = (tuple(float(v) for v in key), source)
        if ck not in _DIRECT_COV:  # a new geometry: the 16 Jacobian photos in the same call
            photos = np.concatenate([photos, _jacobian_photos(scene)])
        centres, focal, ok, messages = _direct_estimates(scene, source, photos, sigma)
        if len(photos) > len(noise):
            n = len(noise)
            _remember(ck, _direct_covariance(centres[n:], focal[n:], ok[n:], messages[n:], source))
            centres, focal, ok, messages = centres[:n], focal[:n], ok[:n], messages[:n]
        failed = int(np.count_nonzero(~ok))
        message = str(messages[~ok][0]) if failed else ""
        return centres[ok], focal[ok], failed, message
    res = orient_parallelogram(
        photos,
        frame="photo",
        sigma=sigma,
        refine=True,
        errors="status",
        object_points=scene.corners,
        **_problem(scene, source),
    )
    ok = np.asarray(res.status == "ok", dtype=bool)
    failed = int(np.count_nonzero(~ok))
    message = str(res.message[~ok][0]) if failed else ""
    if not np.any(ok) or res.exterior_orientation is None:
        return np.empty((0, 3)), np.empty(0), len(ok), message or "no orientation"
    centres = np.asarray(res.exterior_orientation["projection_centre"])[ok]
    return centres, np.asarray(res.focal_length)[ok], failed, message


def _orient(
    observed: FloatArray, scene: Scene, source: str, sigma: float
) -> tuple[OrientationResult, str]:
    """The direct solution for the observed photo, and "" or why the focal length could
    not be estimated (then the orientation uses the camera's focal length).

    Van den Heuvel's order: the focal length from the shape alone (step 1, eqs. 17-19,
    without the object points, which would fix it too), then the exterior orientation
    from the known object points with that focal length (step 2, eqs. 21-26)."""

    def orient(focal_length: float) -> OrientationResult:
        return orient_parallelogram(
            observed,
            frame="photo",
            object_points=scene.corners,
            sigma=sigma,
            refine=False,
            focal_length=focal_length,
            shape=_problem(scene, "given")["shape"],
        )

    if source == "given":
        return orient(scene.focal_length), ""
    try:
        step1 = orient_parallelogram(
            observed, frame="photo", sigma=sigma, refine=False, **_problem(scene, source)
        )
    except DegenerateConfigurationError as exc:
        return orient(scene.focal_length), str(exc)
    return orient(float(step1.focal_length)), ""


def solve(params: Mapping[str, ParamValue]) -> Solution:
    """The library's results for the sheet's parameters (no drawing).

    The observed photo is the true one plus sigma times standard-normal noise
    (the rng seeded by the parameter ``seed``). The
    orientation uses the chosen focal-length source; when the focal length cannot be
    estimated (optical axis perpendicular to the plane) the message is kept and the
    orientation is computed with the camera's focal length instead.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> sol = solve(get_sheet("parallelogram").resolve())  # c = 1200 px, sigma = 1 px
    >>> round(float(sol.result.focal_length), 2)  # van den Heuvel (1997), eq. (19)
    1181.71
    """
    key = tuple(float(params[k]) for k in GEOMETRY_KEYS)
    return _solve(key, str(params["focal_source"]), *(float(params[k]) for k in _NOISE_KEYS))


#: The parameters besides the geometry that the solution depends on (the view does not).
_NOISE_KEYS = ("sigma", "seed", "mc_refine")


@lru_cache(maxsize=16)
def _solve(
    key: tuple[float, ...], source: str, sigma: float, seed: float, mc_refine: float
) -> Solution:
    """:func:`solve` of the geometry ``key`` (GEOMETRY_KEYS' order), the focal-length
    source and the noise, once: a frame in which only the view moves draws the kept
    solution (read-only arrays) again."""
    params: dict[str, Any] = dict(zip(GEOMETRY_KEYS, key, strict=True))
    params.update(focal_source=source, sigma=sigma, seed=seed, mc_refine=bool(mc_refine))
    scene = scene_from_params(params)
    source = str(params["focal_source"])
    if source == "rectangle" and not scene.rectangle:
        source = "ratio"  # not a rectangle: eq. (19) does not apply, the known ratio does
    sigma = float(params["sigma"])
    sig = max(sigma, _SIGMA_FLOOR)
    noise = _noise(int(params["seed"]))
    observed = scene.photo + sigma * noise[0]
    result, focal_message = _orient(observed, scene, source, sig)
    c = float(result.focal_length)
    h = image_vectors(observed, c)
    C = distance_ratios_volumetric(h)  # eq. (4): independent of c
    C_true = distance_ratios_volumetric(image_vectors(scene.photo, scene.focal_length))
    d_vol = distances_from_ratios(C, h)
    d_van = distances_from_ratios(distance_ratios_vanishing(h), h)  # eqs. (6)-(8)
    rect = rectangularity_test(observed, scene.focal_length, sigma=sig, alpha=ALPHA)  # eq. (20)
    refined_mc = bool(params["mc_refine"])
    # like for like: the stated covariance belongs to the estimator of the Monte Carlo
    rcov1, rsd1, refined_message = _stated(key, source)
    rcov = None if rcov1 is None else rcov1 * sigma**2
    rsd = None if rsd1 is None else rsd1 * sigma
    centres, focal, failed, failure = _monte_carlo(scene, source, sigma, noise[1:], refined_mc, key)
    if refined_mc:
        cov, sd, stated_message = rcov, rsd, refined_message
    else:
        dcov1, dsd1, stated_message = _stated_direct(key, source)  # cached by the MC
        cov = None if dcov1 is None else dcov1 * sigma**2
        sd = None if dsd1 is None else dsd1 * sigma
    solution = Solution(
        scene=scene,
        observed=observed,
        source=source,
        sigma=sigma,
        result=result,
        focal_message=focal_message,
        ratios=C,
        true_ratios=C_true,
        distances_volumetric=d_vol,
        distances_vanishing=d_van,
        rect_test=rect,
        refined_mc=refined_mc,
        stated_centre_cov=cov,
        stated_focal_sd=sd,
        stated_message=stated_message,
        stated_source="refinement" if refined_mc else "direct (propagated)",
        refined_centre_cov=rcov,
        refined_focal_sd=rsd,
        mc_centres=centres,
        mc_focal=focal,
        mc_failed=failed,
        mc_failure=failure,
    )
    for value in vars(solution).values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return solution


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross products of (n, 3) arrays, written out (np.cross costs ten times
    as much on a few rows)."""
    return np.stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ],
        axis=-1,
    )


def vanishing_points(photo: FloatArray, focal_length: float) -> tuple[FloatArray, FloatArray]:
    """r1, r2 of eq. (6) (camera frame, shape (2, 3)) and the vanishing points (2, 3)
    as homogeneous photo points ``(x, y, w)``: w = 0 for a vanishing point at infinity.

    ``r1 = (x1 x x2) x (x4 x x3)`` is the direction of the sides P1P2 and P4P3 (as
    ``x_i = (x, y, -c)``), ``r2 = (x1 x x4) x (x2 x x3)`` that of P1P4 and P2P3; the image
    of a direction r is ``(-c r_x / r_z, -c r_y / r_z)``.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params, vanishing_points
    >>> scene = scene_from_params(get_sheet("parallelogram").resolve())
    >>> _, vp = vanishing_points(scene.photo, scene.focal_length)
    >>> (vp[:, :2] / vp[:, 2:]).round(1).tolist()  # V1, V2 from homogeneous (x, y, w), px
    [[-3233.5, 1430.1], [1077.8, 1430.1]]
    """
    h = image_vectors(photo, focal_length)
    # eq. (6): the cross products of the rows of (2, 3) arrays, r1 and r2 at once
    a = _cross(h[[0, 0]], h[[1, 3]])  # x1 x x2, x1 x x4
    b = _cross(h[[3, 1]], h[[2, 2]])  # x4 x x3, x2 x x3
    r = _cross(a, b)
    r = r / np.sqrt(np.sum(r * r, axis=-1, keepdims=True))
    vp = np.stack([-focal_length * r[:, 0], -focal_length * r[:, 1], r[:, 2]], axis=-1)
    return r, vp
