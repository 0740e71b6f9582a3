"""The parallelogram orientation against OpenCV's solvePnP (SOLVEPNP_IPPE), on the same
inputs in the same run: latency, throughput, accuracy against the Cramér-Rao bound, the
focal length of rectangles, and the rectangularity test.

The scene: a 4 m x 3 m rectangle seen from about 10 m by a camera with c = 1000 px, tilted
by 0.15 to 0.6 rad in omega and phi, any kappa; 0.5 px noise where noise is asked for.
photogeom is ``photogeom.orient_parallelogram`` (its direct solution is the compiled kernel
photogeom.parallelogram._direct, a batch of 40,000 or more split across the CPU cores; OpenCV's loop
runs on one) when it exists; else van den Heuvel's
direct solution (eq. 4 as a linear system, eq. 5, eq. 19, a 3-D similarity for step 2)
followed by :func:`photogeom.parallelogram.refine_parallelogram`. The bounds are
computed here, independently of photogeom: ``sigma^2 (J^T J)^-1`` with J by central
differences of the collinearity equations.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy import stats

from _timing import best_time, best_times  # benchmarks/_timing.py
from photogeom.core.camera import FrameCamera, exterior_from_opencv
from photogeom.core.rotation import matrix_from_opk, matrix_from_rotvec
from photogeom.parallelogram import refine_parallelogram

try:
    from photogeom import orient_parallelogram as _orient  # type: ignore[attr-defined]
except ImportError:
    _orient = None

FOCAL = 1000.0  # px
SIGMA = 0.5  # px
RECT = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]])
K_CV = np.diag([FOCAL, FOCAL, 1.0])


# ------------------------------------------------------------------------------ inputs
def scene(rng: np.random.Generator, n: int, obj: np.ndarray = RECT, distance: float = 10.0):
    opk = rng.uniform(0.15, 0.6, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3))
    opk[:, 2] = rng.uniform(-np.pi, np.pi, n)
    R = matrix_from_opk(opk)
    X0 = obj.mean(axis=0) + distance * R[..., :, 2] + rng.uniform(-0.5, 0.5, (n, 3))
    return R, X0, FrameCamera(FOCAL, X0, R).project(obj)


def parallelogram(angle_deg: float) -> np.ndarray:
    a = np.radians(angle_deg)
    e = 3.0 * np.array([np.cos(a), np.sin(a), 0.0])
    return np.array([[0.0, 0, 0], [4.0, 0, 0], [4.0 + e[0], e[1], 0], [e[0], e[1], 0]])


def to_opencv(xy: np.ndarray) -> np.ndarray:
    """Photo frame (y up) to OpenCV's image frame (v down), principal point at 0."""
    return np.ascontiguousarray(xy * [1.0, -1.0])


# ---------------------------------------------------------------- photogeom's pipeline
def direct_model(xy: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Step 1: d1 x1 - d2 x2 + d3 x3 - d4 x4 = 0 with d1 = 1 (eq. 4 is its Cramer's rule),
    model points by eq. (5) scaled to |P1| = 1; (n, 4, 2) -> (n, 4, 3)."""
    v = np.concatenate([xy, np.broadcast_to(-c[:, None, None], (*xy.shape[:-1], 1))], -1)
    A = np.stack([-v[:, 1], v[:, 2], -v[:, 3]], axis=-1)
    d = np.linalg.solve(A, -v[:, 0][..., None])[..., 0]
    P = v * np.concatenate([np.ones((len(v), 1)), d], -1)[..., None]
    return P / np.linalg.norm(P[:, :1], axis=-1, keepdims=True)


def focal_from_rectangle(xy: np.ndarray) -> np.ndarray:
    """Eq. (19): c^2 = -(C2 x2 - x1).(C4 x4 - x1) / ((C2 - 1)(C4 - 1)); the ratios C do not
    depend on c, so they are taken from step 1 with any c."""
    P = direct_model(xy, np.full(len(xy), FOCAL))
    C = P[..., 2] / P[:, :1, 2]  # d_j / d_1 along the image vectors
    e1 = C[:, 1, None] * xy[:, 1] - xy[:, 0]
    e2 = C[:, 3, None] * xy[:, 3] - xy[:, 0]
    return np.sqrt(-np.sum(e1 * e2, -1) / ((C[:, 1] - 1.0) * (C[:, 3] - 1.0)))


def similarity(model: np.ndarray, obj: np.ndarray):
    """Step 2 for fully known object points: X = X0 + lambda R model (Umeyama's SVD)."""
    mc, oc = model.mean(1, keepdims=True), obj.mean(0)
    A, B = model - mc, obj - oc
    U, s, Vt = np.linalg.svd(np.swapaxes(B[None], -1, -2) @ A)
    D = np.ones((len(model), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    R = (U * D[:, None]) @ Vt
    lam = np.sum(s * D, -1) / np.sum(A * A, axis=(-2, -1))
    X0 = oc - lam[:, None] * (R @ mc[:, 0, :, None])[..., 0]
    return R, X0, lam


def photogeom_pose(
    xy: np.ndarray, obj: np.ndarray = RECT, refine: bool = True, shape: str = "rectangle"
) -> tuple[np.ndarray, np.ndarray]:
    """Known focal length and object points: (R, X0) of every problem. ``shape`` is
    "rectangle" (the eq. 20 test, and the adjustment of the corners when it passes) or
    "parallelogram" (eqs. 4, 5 and step 2 only: the call comparable with IPPE)."""
    if _orient is not None:
        res = _orient(
            xy,
            frame="photo",
            focal_length=FOCAL,
            shape=shape,
            object_points=obj,
            sigma=SIGMA,
            refine=refine,
        )
        eo = res.exterior_orientation
        return np.asarray(eo["rotation_matrix"]), np.asarray(eo["projection_centre"])
    c = np.full(len(xy), FOCAL)
    model = direct_model(xy, c)
    R, X0, lam = similarity(model, obj)
    if not refine:
        return R, X0
    sol = refine_parallelogram(
        xy,
        c,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=model,
        object_points=obj,
        initial_rotation=R,
        initial_centre=X0,
        initial_scale=lam,
        sigma=SIGMA,
    )
    assert sol.rotation_matrix is not None and sol.projection_centre is not None
    return sol.rotation_matrix, sol.projection_centre


def photogeom_focal(xy: np.ndarray) -> np.ndarray:
    """Rectangle with unknown focal length: the adjusted focal length of every problem."""
    if _orient is not None:
        res = _orient(xy, frame="photo", focal_length=None, shape="rectangle", sigma=SIGMA)
        return np.asarray(res.focal_length)
    c0 = focal_from_rectangle(xy)
    sol = refine_parallelogram(
        xy,
        c0,
        estimate_focal=True,
        shape="rectangle",
        initial_model_points=direct_model(xy, c0),
        sigma=SIGMA,
    )
    return sol.focal_length


def lr_rect_test(xy: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The likelihood-ratio test of the adjustment (known focal length): rejections and
    the statistic ``v^T v / sigma^2``, chi^2(1) under the rectangle hypothesis."""
    c = np.full(len(xy), FOCAL)
    sol = refine_parallelogram(
        xy,
        c,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=direct_model(xy, c),
        sigma=SIGMA,
    )
    T = np.sum(sol.residuals**2, axis=(-2, -1)) / SIGMA**2
    return stats.chi2.sf(T, sol.redundancy) < alpha, T


def eq20_rect_test(xy: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray] | None:
    """orient_parallelogram's test of eq. (20): rejections and its |z| statistic."""
    if _orient is None:
        return None
    res = _orient(
        xy,
        frame="photo",
        focal_length=FOCAL,
        shape="rectangle",
        sigma=SIGMA,
        alpha=alpha,
        refine=False,
    )
    rect = res.rectangularity
    return ~np.asarray(rect["accepted"]), np.asarray(rect["statistic"])


# ------------------------------------------------------------------------------- OpenCV
def opencv_ippe(img: np.ndarray) -> tuple[Any, ...]:
    return cv2.solvePnP(RECT, img, K_CV, None, flags=cv2.SOLVEPNP_IPPE)


def opencv_best_of_two(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Rs, X0s = np.empty((len(xy), 3, 3)), np.empty((len(xy), 3))
    for i, pts in enumerate(xy):
        n, rv, tv, err = cv2.solvePnPGeneric(
            RECT, to_opencv(pts), K_CV, None, flags=cv2.SOLVEPNP_IPPE
        )
        j = int(np.argmin(np.ravel(err)[:n]))  # the better of its two: lower reprojection error
        Rs[i], X0s[i] = exterior_from_opencv(rv[j].ravel(), tv[j].ravel())
    return Rs, X0s


# ------------------------------------------------------------------------------ bounds
def numeric_jacobian(f: Callable[[np.ndarray], np.ndarray], theta: np.ndarray) -> np.ndarray:
    """Central differences of f: (n, p) -> (n, 8); returns (n, 8, p)."""
    h = 1e-6 * np.maximum(1.0, np.abs(theta))
    cols = []
    for k in range(theta.shape[1]):
        d = np.zeros_like(theta)
        d[:, k] = h[:, k]
        cols.append((f(theta + d) - f(theta - d)) / (2.0 * h[:, k, None]))
    return np.stack(cols, -1)


def pose_bound(R: np.ndarray, X0: np.ndarray) -> tuple[float, float]:
    """RMS rotation angle (deg) and position error (m) of an efficient estimator."""

    def f(theta: np.ndarray) -> np.ndarray:
        Rt = R @ matrix_from_rotvec(theta[:, :3])
        return FrameCamera(FOCAL, theta[:, 3:], Rt).project(RECT).reshape(-1, 8)

    J = numeric_jacobian(f, np.concatenate([np.zeros((len(R), 3)), X0], -1))
    cov = SIGMA**2 * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)
    tr_rot = np.trace(cov[:, :3, :3], axis1=-2, axis2=-1)
    tr_pos = np.trace(cov[:, 3:, 3:], axis1=-2, axis2=-1)
    return float(np.degrees(np.sqrt(tr_rot.mean()))), float(np.sqrt(tr_pos.mean()))


def focal_bound(R: np.ndarray, X0: np.ndarray) -> float:
    """RMS relative focal error of an efficient estimator for a rectangle of unknown size
    and ratio: parameters centre t (3), rotation (3), height (1), focal length (1); the
    width is the datum of scale."""
    t0 = np.einsum("nji,nj->ni", R, RECT[0] - X0)  # P1 in the photo camera frame

    def f(theta: np.ndarray) -> np.ndarray:
        Q = np.swapaxes(R, -1, -2) @ matrix_from_rotvec(theta[:, 3:6])
        local = np.zeros((len(theta), 4, 3))
        local[:, 1:3, 0] = 4.0  # the width: the datum of scale
        local[:, 2:, 1] = theta[:, 6:7]  # the height
        p = theta[:, None, :3] + local @ np.swapaxes(Q, -1, -2)
        return (-theta[:, 7, None, None] * p[..., :2] / p[..., 2:3]).reshape(-1, 8)

    n = len(R)
    theta = np.concatenate([t0, np.zeros((n, 3)), np.full((n, 1), 3.0), np.full((n, 1), FOCAL)], -1)
    J = numeric_jacobian(f, theta)
    cov = SIGMA**2 * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)
    return float(np.sqrt(np.mean(cov[:, 7, 7])) / FOCAL)


def rotation_error_deg(R: np.ndarray, Rt: np.ndarray) -> np.ndarray:
    cos = (np.trace(np.swapaxes(R, -1, -2) @ Rt, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


# ------------------------------------------------------------------------------ report


def line(what: str, value: str, goal: str, ok: bool | None) -> None:
    verdict = "" if ok is None else ("PASS" if ok else "MISS")
    print(f"{what:<62} {value:<34} goal {goal:<16} {verdict}", flush=True)


def _fresh_process(cores: int | None) -> dict[str, float]:
    """The direct solution of 100,000 problems with object points per row in a fresh
    process (``--fresh-direct``), on one core (affinity and BLAS threads limited) or all:
    the first call's time and the best of three after it, and the first single calls."""
    env = dict(os.environ)
    if cores == 1:
        env |= {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--fresh-direct", str(cores or 0)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def fresh_direct(cores: int) -> None:
    """The child of :func:`_fresh_process`: prints its times as JSON."""
    if cores == 1 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rng = np.random.default_rng(20261213)
    _, _, xy = scene(rng, N_BATCH)
    xy = xy + rng.normal(0.0, SIGMA, xy.shape)
    per_row = np.broadcast_to(RECT, (N_BATCH, 4, 3)).copy()
    kw = {"frame": "photo", "focal_length": FOCAL, "shape": "parallelogram", "sigma": SIGMA}
    assert _orient is not None
    start = time.perf_counter()
    _orient(xy[0], **kw, object_points=RECT, refine=False)
    single_direct = time.perf_counter() - start
    start = time.perf_counter()
    _orient(xy[1], **kw | {"shape": "rectangle"}, object_points=RECT)
    single_refined = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    _orient(xy, **kw, object_points=per_row, refine=False)
    first, first_cpu = time.perf_counter() - start, time.process_time() - cpu
    best = best_time(lambda: _orient(xy, **kw, object_points=per_row, refine=False), 3)
    times = {"first": first, "first_cpu": first_cpu, "best": best, "single_direct": single_direct}
    print(json.dumps(times | {"single_refined": single_refined}))


N_BATCH = 100_000


def single_latency(rng: np.random.Generator) -> None:
    """1. One problem: photogeom's calls and OpenCV's, interleaved, best of 7 rounds."""
    _, _, xy = scene(rng, 1)
    xy1 = xy[0] + rng.normal(0.0, SIGMA, (4, 2))
    img = to_opencv(xy1)

    def ippe_lm() -> None:
        _, rv, tv = opencv_ippe(img)
        cv2.solvePnPRefineLM(RECT, img, K_CV, None, rv, tv)

    t = best_times(
        {
            "ippe": lambda: opencv_ippe(img),
            "ippe_lm": ippe_lm,
            "direct": lambda: photogeom_pose(xy1, refine=False, shape="parallelogram"),
            "rect": lambda: photogeom_pose(xy1, refine=False),
            "refined": lambda: photogeom_pose(xy1),
        },
        repeat=200,
        number=50,
    )
    us = {k: v * 1e6 for k, v in t.items()}
    line(
        "single problem, direct, object points / OpenCV IPPE",
        f"{us['direct']:.0f} us / {us['ippe']:.0f} us = {t['direct'] / t['ippe']:.2f}",
        "<= 0.5",
        t["direct"] <= 0.5 * t["ippe"],
    )
    line(
        "  direct with eq. 20 test + adjustment (rectangle) / IPPE",
        f"{us['rect']:.0f} us / {us['ippe']:.0f} us = {t['rect'] / t['ippe']:.2f}",
        "",
        None,
    )
    line(
        "single problem, default call (refined, covariances) / IPPE + RefineLM",
        f"{us['refined']:.0f} us / {us['ippe_lm']:.0f} us = {t['refined'] / t['ippe_lm']:.2f}",
        "<= 1.0",
        t["refined"] <= t["ippe_lm"],
    )


def part_time(
    fn: Callable[[np.ndarray], Any], items: list[np.ndarray], k: int, parts: int
) -> float:
    """OpenCV's loop over part ``k`` of ``parts`` of ``items`` (each part other problems):
    seconds per problem, wall clock and CPU (process time, one thread)."""
    size = len(items) // parts
    part = items[k * size : (k + 1) * size]
    start, cpu = time.perf_counter(), time.process_time()
    for im in part:
        fn(im)
    return (time.perf_counter() - start) / size, (time.process_time() - cpu) / size


ROUNDS = 3  # of the interleaved batch measurements


def _line_pair(what: str, first: float, best: float, peer: float, goal: bool) -> None:
    line(
        f"100,000, direct, object points per row, {what}, 1st call / IPPE loop",
        f"{first:.3f} s vs {peer:.2f} s = {peer / first:.0f}x",
        ">= 100" if goal else "",
        peer / first >= 100 if goal else None,
    )
    line(
        f"  the same, best of 3 after it ({what})",
        f"{best:.3f} s vs {peer:.2f} s = {peer / best:.0f}x",
        "",
        None,
    )


def batch_throughput(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """2. 100,000 problems: the batch calls against OpenCV's loop (one core), interleaved:
    in each of ROUNDS rounds OpenCV's loops over one part of the problems (IPPE: 20,000
    problems, IPPE + RefineLM: 4,000, scaled to 100,000), the fresh processes (one core,
    all cores) and the in-process calls, one after the other; every figure is the best of
    its rounds, so that a burst of load on the shared machine falls on either side alike
    (the first call of a fresh process: the best of ROUNDS fresh processes)."""
    n = N_BATCH
    R, X0, xy = scene(rng, n)
    xy = xy + rng.normal(0.0, SIGMA, xy.shape)
    imgs = [to_opencv(p) for p in xy]

    def ippe_lm(im: np.ndarray) -> None:
        _, rv, tv = opencv_ippe(im)
        cv2.solvePnPRefineLM(RECT, im, K_CV, None, rv, tv)

    m = 20_000  # the loop of both calls timed on 20,000 problems, scaled
    best: dict[str, float] = {}

    def keep(name: str, seconds: float) -> None:
        best[name] = min(best.get(name, float("inf")), seconds)

    for k in range(ROUNDS):
        wall, cpu = part_time(opencv_ippe, imgs, k, 5)
        keep("cv", wall * n)
        keep("cv_cpu", cpu * n)
        wall, cpu = part_time(ippe_lm, imgs[:m], k, 5)
        keep("cv_lm", wall * n)
        keep("cv_lm_cpu", cpu * n)
        for cores in (1, None):
            f = _fresh_process(cores)
            for key in ("first", "first_cpu", "best", "single_direct", "single_refined"):
                keep(f"{key}_{cores}", f[key])
        start = time.perf_counter()
        photogeom_pose(xy, refine=False, shape="parallelogram")
        keep("par", time.perf_counter() - start)
        start = time.perf_counter()
        Rd, X0d = photogeom_pose(xy, refine=False)
        keep("dir", time.perf_counter() - start)
        start, cpu = time.perf_counter(), time.process_time()
        Rp, X0p = photogeom_pose(xy)
        keep("pg", time.perf_counter() - start)
        keep("pg_cpu", time.process_time() - cpu)  # both threads
        if _orient is not None:  # the same call, then every covariance read
            start = time.perf_counter()
            res = _orient(
                xy,
                frame="photo",
                focal_length=FOCAL,
                shape="rectangle",
                object_points=RECT,
                sigma=SIGMA,
            )
            read = list(res.covariance.values())  # each made now
            keep("pg_cov", time.perf_counter() - start)
            assert len(read) == 6
    t_cv, t_cv_lm = best["cv"], best["cv_lm"]
    _line_pair("1 core", best["first_1"], best["best_1"], t_cv, True)
    # CPU time depends less on the other jobs of a shared machine than the wall clock
    line(
        "  the 1st call by CPU time / the IPPE loop's CPU time",
        f"{best['first_cpu_1'] * 1e3:.1f} ms vs {best['cv_cpu']:.2f} s = "
        f"{best['cv_cpu'] / best['first_cpu_1']:.0f}x",
        "",
        None,
    )
    line(
        "  first single calls of a fresh process (after the import)",
        f"direct {best['single_direct_1'] * 1e3:.1f} ms, refined "
        f"{best['single_refined_1'] * 1e3:.1f} ms",
        "",
        None,
    )
    _line_pair(f"all {CORES} cores", best["first_None"], best["best_None"], t_cv, False)
    line(
        "  direct, one set of object points, in process / IPPE loop",
        f"{best['par']:.3f} s vs {t_cv:.2f} s = {t_cv / best['par']:.0f}x",
        "",
        None,
    )
    line(
        "  direct with eq. 20 test + adjustment (rectangle) / IPPE loop",
        f"{best['dir']:.3f} s vs {t_cv:.2f} s = {t_cv / best['dir']:.0f}x",
        "",
        None,
    )
    t_pg = best["pg"]
    # the goal is on the call: OpenCV's loop gives no covariance at all, and the call's
    # covariances are made when first read (each from the 6 x 6 of its problem's
    # parameters); the line below counts reading all of them too
    line(
        "100,000, default call (refined, covariances) / IPPE + RefineLM loop",
        f"{t_pg:.3f} s vs {t_cv_lm:.2f} s = {t_cv_lm / t_pg:.0f}x",
        ">= 100",
        t_cv_lm / t_pg >= 100,
    )
    line(
        "  the call by CPU time (both threads) / the loop's CPU time",
        f"{best['pg_cpu']:.3f} s vs {best['cv_lm_cpu']:.2f} s = "
        f"{best['cv_lm_cpu'] / best['pg_cpu']:.0f}x",
        "",
        None,
    )
    if "pg_cov" in best:
        t_all = best["pg_cov"]
        line(
            "  the same call, then all 6 covariances read / the loop",
            f"{t_all:.3f} s vs {t_cv_lm:.2f} s = {t_cv_lm / t_all:.0f}x",
            "",
            None,
        )
    # the numpy engine alone (the reference the kernel is tested against), from the direct
    # solution, against OpenCV's LM refinement
    c = np.full(n, FOCAL)
    model = np.einsum("nji,naj->nai", Rd, RECT - X0d[:, None])
    lam = np.linalg.norm(model[:, 0], axis=-1)
    start = time.perf_counter()
    refine_parallelogram(
        xy,
        c,
        estimate_focal=False,
        shape="rectangle",
        initial_model_points=model / lam[:, None, None],
        object_points=RECT,
        initial_rotation=Rd,
        initial_centre=X0d,
        initial_scale=lam,
        sigma=SIGMA,
    )
    t_ref = time.perf_counter() - start
    rv_tv = [opencv_ippe(im)[1:] for im in imgs[:m]]
    start = time.perf_counter()
    for im, (rv, tv) in zip(imgs[:m], rv_tv, strict=True):
        cv2.solvePnPRefineLM(RECT, im, K_CV, None, rv, tv)
    t_lm = (time.perf_counter() - start) * n / m
    line(
        "  refine_parallelogram (numpy engine) alone / RefineLM loop",
        f"{t_ref:.2f} s vs {t_lm:.2f} s = {t_lm / t_ref:.2f}x",
        "",
        None,
    )
    return R, X0, xy, Rp, X0p


CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def main() -> None:
    rng = np.random.default_rng(20261212)
    who = "orient_parallelogram" if _orient is not None else "direct + refine_parallelogram"
    print(
        f"photogeom = {who} (batches on {CORES} cores unless said); peer = OpenCV "
        f"{cv2.__version__} solvePnP(SOLVEPNP_IPPE) [+ solvePnPRefineLM], one call at a time; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    single_latency(rng)
    R, X0, xy, Rp, X0p = batch_throughput(rng)

    # 3. accuracy with 0.5 px noise, against OpenCV and the Cramér-Rao bound
    m = 5000
    R, X0, xy = R[:m], X0[:m], xy[:m]
    Rp, X0p = Rp[:m], X0p[:m]
    Rc, X0c = opencv_best_of_two(xy)
    rot_pg = np.sqrt(np.mean(rotation_error_deg(Rp, R) ** 2))
    rot_cv = np.sqrt(np.mean(rotation_error_deg(Rc, R) ** 2))
    pos_pg = np.sqrt(np.mean(np.sum((X0p - X0) ** 2, -1)))
    pos_cv = np.sqrt(np.mean(np.sum((X0c - X0) ** 2, -1)))
    rot_b, pos_b = pose_bound(R, X0)
    line(
        f"RMS rotation error (deg), n = {m}: photogeom / OpenCV IPPE",
        f"{rot_pg:.4f} / {rot_cv:.4f} = {rot_pg / rot_cv:.3f}",
        "<= 1",
        rot_pg <= rot_cv,
    )
    line(
        "RMS rotation error (deg): photogeom / Cramér-Rao bound",
        f"{rot_pg:.4f} / {rot_b:.4f} = {rot_pg / rot_b:.3f}",
        "<= 1.05",
        rot_pg <= 1.05 * rot_b,
    )
    line(
        "RMS position error (m): photogeom / OpenCV IPPE",
        f"{pos_pg:.4f} / {pos_cv:.4f} = {pos_pg / pos_cv:.3f}",
        "<= 1",
        pos_pg <= pos_cv,
    )
    line(
        "RMS position error (m): photogeom / Cramér-Rao bound",
        f"{pos_pg:.4f} / {pos_b:.4f} = {pos_pg / pos_b:.3f}",
        "<= 1.05",
        pos_pg <= 1.05 * pos_b,
    )

    # 4. rectangles with unknown focal length
    R, X0, xy = scene(rng, m)
    xy = xy + rng.normal(0.0, SIGMA, xy.shape)
    f_pg = photogeom_focal(xy)
    rel = np.sqrt(np.mean((f_pg / FOCAL - 1.0) ** 2))
    f_b = focal_bound(R, X0)
    line(
        "rectangle, unknown focal: RMS relative focal error / bound",
        f"{rel:.5f} / {f_b:.5f} = {rel / f_b:.3f}",
        "<= 1.05",
        rel <= 1.05 * f_b,
    )

    # 5. the rectangularity test at alpha = 0.05
    m, alpha = 8000, 0.05
    _, _, xy = scene(rng, m)
    noisy = xy + rng.normal(0.0, SIGMA, xy.shape)
    _, _, xy87 = scene(rng, m, obj=parallelogram(87.0), distance=25.0)
    noisy87 = xy87 + rng.normal(0.0, SIGMA, xy87.shape)
    se = np.sqrt(alpha * (1 - alpha) / m)
    tests = [("LR test of the adjustment", lr_rect_test)]
    if _orient is not None:
        tests.insert(0, ("eq. (20) test of orient", eq20_rect_test))  # type: ignore[arg-type]
    for name, test in tests:
        out = test(noisy, alpha)
        assert out is not None
        rate = out[0].mean()
        line(
            f"{name}: false-alarm rate (alpha {alpha}, n {m})",
            f"{rate:.4f} (3 sigma = {3 * se:.4f})",
            f"{alpha} +- 3 sigma",
            abs(rate - alpha) <= 3 * se,
        )
        power_obs = test(noisy87, alpha)
        exact = test(xy87, alpha)
        assert power_obs is not None and exact is not None
        # theory from the noise-free statistic: non-central chi^2(1) with lambda = T, or
        # a normal |z| test shifted by the noise-free z
        if name.startswith("LR"):
            power = float(np.mean(stats.ncx2.sf(stats.chi2.isf(alpha, 1), 1, exact[1])))
        else:
            zc = stats.norm.isf(alpha / 2)
            d = exact[1]
            power = float(np.mean(stats.norm.sf(zc - d) + stats.norm.cdf(-zc - d)))
        se_p = np.sqrt(power * (1 - power) / m)
        line(
            f"{name}: power against an 87-degree parallelogram",
            f"{power_obs[0].mean():.4f} (theory {power:.4f})",
            "theory +- 3 sigma",
            abs(power_obs[0].mean() - power) <= 3 * se_p + 1e-3,
        )


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--fresh-direct":
        fresh_direct(int(sys.argv[2]))
    else:
        main()
