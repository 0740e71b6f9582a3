"""The second camera of sheet "parallelogram": the relative orientation of two images of
one parallelogram (van den Heuvel (1997), section 7, eqs. (27), (28)).

A second frame camera, aimed at the parallelogram's centre like the first, with its own
distance, tilt, azimuth, roll and focal length, photographs the same corners with its own
noise (an rng seeded by ``(seed, 2)``, scaled by sigma). The library solves both images
(:func:`photogeom.orient_parallelogram` with ``second_image``): each image gives its model in
its own camera frame (eqs. 4, 5), the two models are the same parallelogram, so
``X_m1 = base + lambda R X_m2`` (eq. 27), lambda from the widths and heights (eq. 28). The
second camera's focal length is given (a calibrated camera, as ``second_image`` takes it);
the first follows the sheet's focal-length source. The truth: R = R1^T R2, base = R1^T (X02 -
X01) / |P1 - X01|, lambda = |P1 - X02| / |P1 - X01|. The Monte Carlo runs the same 200
noisy photos of the first camera, each with a noisy photo of the second, through one batch
call, beside the first-order covariance of the same estimator (its Jacobian by central
differences, like the one-image direct covariance of the sheet).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.camera import FrameCamera
from photogeom.errors import DegenerateConfigurationError, PhotogeomError
from photogeom.lab.sheets._parallelogram_model import (
    GEOMETRY_KEYS,
    MC_SAMPLES,
    Scene,
    Solution,
    camera_rotation,
    scene_from_params,
)
from photogeom.lab.sheets._parallelogram_model import _noise as first_noise
from photogeom.lab.sheets._parallelogram_scene import problem_fields
from photogeom.lab.sheets.base import Parameter, ParamValue
from photogeom.parallelogram import (
    OrientationResult,
    orient_parallelogram,
)

__all__ = ["PAIR_PARAMETERS", "PairSolution", "second_camera", "solve_pair", "true_relative"]

_GROUP = "second camera (section 7)"

#: The switch and the second camera's own geometry and focal length.
PAIR_PARAMETERS = (
    Parameter(
        "cam2_show",
        "show a second camera (relative orientation)",
        False,
        kind="bool",
        group=_GROUP,
        help="A second photo of the parallelogram and the relative orientation of the two "
        "(van den Heuvel (1997), section 7), with its Monte Carlo.",
    ),
    Parameter(
        "cam2_focal",
        "second camera: focal length c",
        1000.0,
        "px",
        100.0,
        20000.0,
        50.0,
        group=_GROUP,
    ),
    Parameter(
        "cam2_distance",
        "second camera: distance to the centre",
        12.0,
        "m",
        1.0,
        1000.0,
        0.5,
        group=_GROUP,
    ),
    Parameter(
        "cam2_tilt",
        "second camera: tilt of the axis",
        35.0,
        "deg",
        0.0,
        85.0,
        1.0,
        group=_GROUP,
        help="0: the optical axis is perpendicular to the plane.",
    ),
    Parameter(
        "cam2_azimuth",
        "second camera: azimuth",
        -40.0,
        "deg",
        -180.0,
        180.0,
        5.0,
        group=_GROUP,
        wrap=True,
    ),
    Parameter(
        "cam2_roll",
        "second camera: roll about the axis",
        0.0,
        "deg",
        -180.0,
        180.0,
        5.0,
        group=_GROUP,
        wrap=True,
    ),
)

_PAIR_KEYS = tuple(p.name for p in PAIR_PARAMETERS[1:])


def second_camera(params: Mapping[str, ParamValue], scene: Scene) -> FrameCamera:
    """The second camera (pixels), aimed at the parallelogram's centre.

    Raises
    ------
    DegenerateConfigurationError
        When a corner lies behind it.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import scene_from_params
    >>> from photogeom.lab.sheets._parallelogram_pair import second_camera
    >>> params = get_sheet("parallelogram").resolve()
    >>> float(second_camera(params, scene_from_params(params)).principal_distance)
    1000.0
    """
    R = camera_rotation(
        math.radians(float(params["cam2_tilt"])),
        math.radians(float(params["cam2_azimuth"])),
        math.radians(float(params["cam2_roll"])),
    )
    X0 = scene.corners.mean(axis=0) + float(params["cam2_distance"]) * R[:, 2]
    camera = FrameCamera(float(params["cam2_focal"]), X0, R)
    if np.any(camera.depth(scene.corners) <= 0):
        raise DegenerateConfigurationError(
            "the second camera is too close: a corner of the parallelogram lies behind it"
        )
    return camera


def true_relative(scene: Scene, camera2: FrameCamera) -> tuple[FloatArray, FloatArray, float]:
    """The true relative orientation (eq. 27): R (camera 2 -> camera 1), the base direction
    in the camera-1 frame and lambda = |P1 - X02| / |P1 - X01| (eq. 28)."""
    cam1 = scene.camera
    R1 = cam1.rotation_matrix
    d1 = float(np.linalg.norm(scene.corners[0] - cam1.projection_centre))
    d2 = float(np.linalg.norm(scene.corners[0] - camera2.projection_centre))
    base = R1.T @ (camera2.projection_centre - cam1.projection_centre)
    return R1.T @ camera2.rotation_matrix, base / np.linalg.norm(base), d2 / d1


@dataclass(frozen=True, eq=False)
class PairSolution:
    """What the sheet computes for the second camera (see :func:`solve_pair`).

    Attributes
    ----------
    camera : FrameCamera
    photo, observed : ndarray, shape (4, 2)
        The second photo's true and noisy corners (pixels, y up).
    result : OrientationResult or None
        The library's solution of both images (None when it refused: ``message``).
    true_rotation, true_base_direction, true_scale_ratio
        See :func:`true_relative`.
    mc_rotation, mc_base_direction, mc_scale_ratio : ndarray
        The solved samples of the Monte Carlo, (n, 3, 3), (n, 3), (n,).
    mc_failed : int
    mc_failure : str
    stated : dict or None
        The first-order covariances for this sigma (omega_phi_kappa_deg (3, 3) in deg^2,
        base_direction (3, 3), scale_ratio ()); None with ``stated_message``.
    """

    camera: FrameCamera
    photo: FloatArray
    observed: FloatArray
    result: OrientationResult | None
    message: str
    true_rotation: FloatArray
    true_base_direction: FloatArray
    true_scale_ratio: float
    mc_rotation: FloatArray
    mc_base_direction: FloatArray
    mc_scale_ratio: FloatArray
    mc_failed: int
    mc_failure: str
    stated: dict[str, FloatArray] | None
    stated_message: str


@lru_cache(maxsize=8)
def _noise2(rng_seed: int) -> FloatArray:
    """Standard-normal noise (1 + MC_SAMPLES, 4, 2) of the second photo: row 0 observed."""
    return np.random.default_rng((rng_seed, 2)).standard_normal((1 + MC_SAMPLES, 4, 2))


#: Step of the central differences (pixels), as for the one-image direct covariance.
_JACOBIAN_STEP = 1e-4


@lru_cache(maxsize=32)
def _stated(key: tuple[float, ...], source: str) -> tuple[dict[str, FloatArray] | None, str]:
    """The first-order covariances for sigma = 1 px of the sheet's own estimator (the
    library's solution of both photos, with the focal-length source ``source`` and the
    shape conditions it uses): ``J J^T``, J (7, 16) the Jacobian of (omega, phi, kappa,
    base direction, lambda) with respect to the 16 photo coordinates by central
    differences at the noise-free photos, the 32 photo pairs in one batch call."""
    params = dict(zip(_GEOMETRY_AND_PAIR, key, strict=True))
    scene = scene_from_params(params)
    cam2 = second_camera(params, scene)
    photo2 = cam2.project(scene.corners)
    steps = _JACOBIAN_STEP * np.eye(8).reshape(8, 4, 2)
    zero = np.zeros_like(steps)
    d1 = np.concatenate([steps, zero, -steps, zero])
    d2 = np.concatenate([zero, steps, zero, -steps])
    res = _orient_pair(
        scene.photo + d1, photo2 + d2, scene, source, float(cam2.principal_distance), 1.0
    )
    ro = res.relative_orientation
    if ro is None or not np.all(res.status == "ok"):
        bad = np.asarray(res.message)[np.asarray(res.status) != "ok"]
        return None, str(bad[0]) if len(bad) else "no relative orientation"
    opk = np.asarray(ro["omega_phi_kappa_deg"])
    out = np.column_stack([opk, np.asarray(ro.base_direction), np.asarray(ro.scale_ratio)])
    J = (out[:16] - out[16:]).T / (2.0 * _JACOBIAN_STEP)  # (7, 16)
    cov = J @ J.T
    return {
        "omega_phi_kappa_deg": cov[:3, :3],
        "base_direction": cov[3:6, 3:6],
        "scale_ratio": cov[6, 6],
    }, ""


_GEOMETRY_AND_PAIR = (*GEOMETRY_KEYS, *_PAIR_KEYS)  # what the stated covariance depends on


def _orient_pair(
    photo1: FloatArray,
    photo2: FloatArray,
    scene: Scene,
    source: str,
    c2: float,
    sigma: float,
    errors: str = "status",
) -> OrientationResult:
    """orient_parallelogram on both images: the first with the focal-length source
    ``source``, the second with its focal length given."""
    return orient_parallelogram(
        photo1,
        frame="photo",
        sigma=sigma,
        refine=False,
        errors=errors,
        second_image={"image_points": photo2, "focal_length": c2},
        **problem_fields(scene, source),
    )


def _source(sol: Solution) -> str:
    """The sheet's focal-length source for the first image (the camera's focal length
    when it was not determinable)."""
    return "given" if sol.focal_message else sol.source


def _monte_carlo(
    sol: Solution, photo2: FloatArray, c2: float, noise2: FloatArray, seed: int
) -> tuple[FloatArray, FloatArray, FloatArray, int, str]:
    """Rotations, base directions, scale ratios of the solved samples, failures, message."""
    if sol.sigma <= 0.0:
        return np.empty((0, 3, 3)), np.empty((0, 3)), np.empty(0), 0, ""
    photos1 = sol.scene.photo + sol.sigma * first_noise(seed)[1:]
    photos2 = photo2 + sol.sigma * noise2[1:]
    res = _orient_pair(photos1, photos2, sol.scene, _source(sol), c2, sol.sigma)
    ro = res.relative_orientation
    ok = np.asarray(res.status == "ok", dtype=bool)
    if ro is not None:
        ok &= np.all(np.isfinite(ro.base_direction), axis=-1)
    failed = int(np.count_nonzero(~ok))
    message = str(np.asarray(res.message)[~ok][0]) if failed else ""
    if ro is None or not np.any(ok):
        return np.empty((0, 3, 3)), np.empty((0, 3)), np.empty(0), len(ok), message
    R = np.asarray(ro["rotation_matrix"])[ok]
    return R, np.asarray(ro.base_direction)[ok], np.asarray(ro.scale_ratio)[ok], failed, message


def solve_pair(params: Mapping[str, ParamValue], sol: Solution) -> PairSolution:
    """The second photo, the library's relative orientation of the two noisy photos, the
    truth and the Monte Carlo (no drawing).

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> from photogeom.lab.sheets._parallelogram_pair import solve_pair
    >>> params = get_sheet("parallelogram").resolve({"sigma": 0.0})
    >>> pair = solve_pair(params, solve(params))
    >>> ro = pair.result.relative_orientation
    >>> round(float(ro.scale_ratio), 6) == round(pair.true_scale_ratio, 6)
    True
    """
    scene = sol.scene
    cam2 = second_camera(params, scene)
    c2 = float(cam2.principal_distance)
    photo2 = cam2.project(scene.corners)
    seed = int(params["seed"])
    noise2 = _noise2(seed)
    observed2 = photo2 + sol.sigma * noise2[0]
    R, b, lam = true_relative(scene, cam2)
    result: OrientationResult | None = None
    message = ""
    try:
        sigma = max(sol.sigma, 1e-3)
        result = _orient_pair(sol.observed, observed2, scene, _source(sol), c2, sigma, "raise")
    except PhotogeomError as exc:
        message = str(exc)
    mc = _monte_carlo(sol, photo2, c2, noise2, seed)
    key = tuple(float(params[k]) for k in _GEOMETRY_AND_PAIR)
    stated1, stated_message = _stated(key, _source(sol))
    stated = None
    if stated1 is not None:
        stated = {k: np.asarray(v) * sol.sigma**2 for k, v in stated1.items()}
    return PairSolution(
        camera=cam2,
        photo=photo2,
        observed=observed2,
        result=result,
        message=message,
        true_rotation=R,
        true_base_direction=b,
        true_scale_ratio=lam,
        mc_rotation=mc[0],
        mc_base_direction=mc[1],
        mc_scale_ratio=mc[2],
        mc_failed=mc[3],
        mc_failure=mc[4],
        stated=stated,
        stated_message=stated_message,
    )
