"""Lines against corners, and several parallelograms against one, for the camera of
``photogeom.parallelogram._camera.orient_camera``; its time per call against OpenCV's
solvePnP (SOLVEPNP_IPPE) on the same corners.

Scenes (synthetic, noise-free truth known): a 4 m x 3 m facade rectangle seen from about
12 m by a camera with c = 1500 px, principal point (960, 540), tilted 25-45 degrees; and
the two-rectangle scene of examples/camera_two_rectangles.json (the ground rectangle with
its corners known, the facade in the plane Y = 0). Noise: SIGMA px on every measured
coordinate (corners and segment endpoints alike).

1. Accuracy of the focal length and of the rotation (angle of R_est^T R_true) from the
   four corners and from 2, 4 and 8 lines per direction (2: the four sides; more: window
   rows and jambs), rectangle shape, no object points: RMS and robust error against the
   truth, the median stated sigma and the RMS of each error divided by its own stated
   sigma (near 1: the covariance is right). The heavy tail of the RMS comes from near-
   critical views, counted: a side nearly parallel to the image plane (its vanishing
   point beyond 10 c), where the right angle hardly fixes c; each such problem states a
   large sigma of its own (hundreds to thousands of px), so the errors agree with their
   own sigmas. They are not wrong minima: restarting each trial from c = 1000, 1500 and
   2500 px reached no lower cost in any of the 150 (helper J, December 2026).
2. The joint camera of the two rectangles against each rectangle alone (both with known
   corners here, so that each alone is solvable): RMS error and stated sigma of c.
3. Time per call, one process, the first call of the process counted separately:
   orient_camera (corners, known c and object points: the pose and its covariance)
   against cv2.solvePnP(SOLVEPNP_IPPE) on the same corners.
4. Object axes (fSpy's three-point mode, a box seen from 11 m): the closed form of fSpy
   (each axis's vanishing point from two lines, the principal point their orthocentre,
   Caprile & Torre 1990) against orient_camera's joint adjustment of the same two lines
   per axis (the same estimate, now with covariances) and of four lines per axis; the
   time per call of orient_camera against that closed form (numpy).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import ArrayLike

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _timing import best_time  # benchmarks/_timing.py
from pg_cases import look_at  # tests/pg_cases.py: the synthetic camera of the tests
from photogeom.core.camera import FrameCamera, photo_to_pixel
from photogeom.errors import DegenerateConfigurationError
from photogeom.parallelogram._camera import orient_camera

C_PX = 1500.0
PP = np.array([960.0, 540.0])
SIGMA = 0.5  # px
TRIALS = int(os.environ.get("PHOTOGEOM_BENCH_TRIALS", "150"))
FACADE = np.array([[0.0, 0, 0], [4.0, 0, 0], [4.0, 0, 3.0], [0.0, 0, 3.0]])


def camera(rng: np.random.Generator) -> FrameCamera:
    tilt = math.radians(rng.uniform(25.0, 45.0))
    azim = math.radians(rng.uniform(-30.0, 30.0)) - math.pi / 2
    X0 = np.array([2.0, 0.0, 1.5]) + 12.0 * np.array(
        [math.cos(tilt) * math.cos(azim), math.cos(tilt) * math.sin(azim), math.sin(tilt)]
    )
    R = look_at(X0[None], np.array([[2.0, 0.0, 1.5]]), np.array([rng.uniform(-0.1, 0.1)]))[0]
    return FrameCamera(C_PX, X0, R)


def pixels(cam: FrameCamera, X: ArrayLike) -> np.ndarray:
    return photo_to_pixel(cam.project(np.asarray(X, float)), PP)


def lines_item(cam: FrameCamera, n: int, rng: np.random.Generator) -> dict:
    """n segments per direction: the sides first, then interior rows and jambs."""
    rows = [0.0, 3.0, *np.linspace(0.5, 2.5, n - 2)]
    cols = [0.0, 4.0, *np.linspace(0.6, 3.4, n - 2)]
    d1 = [np.r_[pixels(cam, [[0.3, 0, z]])[0], pixels(cam, [[3.7, 0, z]])[0]] for z in rows]
    d2 = [np.r_[pixels(cam, [[x, 0, 0.3]])[0], pixels(cam, [[x, 0, 2.7]])[0]] for x in cols]
    noisy = [np.array(d) + rng.normal(0, SIGMA, (n, 4)) for d in (d1, d2)]
    return {"lines": {"direction_1": noisy[0], "direction_2": noisy[1]}, "shape": "rectangle"}


def corners_item(cam: FrameCamera, rng: np.random.Generator) -> dict:
    return {
        "image_points": pixels(cam, FACADE) + rng.normal(0, SIGMA, (4, 2)),
        "shape": "rectangle",
    }


def rotation_error_deg(R: np.ndarray, R_true: np.ndarray) -> float:
    cos = (np.trace(R.T @ R_true) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


#: A side direction within this angle of the image plane has its vanishing point beyond
#: cot(5.7 deg) = 10 focal lengths from the principal point: the right angle alone then
#: hardly fixes c (c^2 = -(x1 x2 + y1 y2) / (w1 w2) with w1 -> 0, van den Heuvel 1997 eq. 19).
NEAR_CRITICAL_DEG = 5.7


def vanishing_angle_deg(cam: FrameCamera) -> float:
    """The smallest angle (degrees) between a side direction of FACADE and the image plane."""
    p = cam.rotation_matrix.T @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).T
    return float(np.degrees(np.arcsin(np.abs(p[2]).min())))


def accuracy_lines_vs_corners() -> None:
    print(f"1. one rectangle, c estimated, {TRIALS} trials, sigma {SIGMA} px")
    print("   c: RMS error, robust error (1.4826 x median |error|), median stated sigma, px;")
    print("   z: RMS of error / its own stated sigma (1 when the covariance is right);")
    print(f"   near: trials with a side within {NEAR_CRITICAL_DEG} deg of the image plane (its")
    print("   vanishing point beyond 10 c: near the critical configuration where the right")
    print("   angle cannot fix c), c RMS without them; R: RMS angle error, median stated")
    print("   sigma, RMS without the near ones, degrees; ref: refused, no real solution")
    print("   input         c RMS  robust  stated   z RMS  near  c RMS far", end="")
    print("   R RMS  stated  far  refused")
    # the plane frame of FACADE: X along P1->P2 = +X, Y towards P4 = +Z, Z = -Y
    plane = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    geometry: tuple[list[float], list[bool], list[float]] = ([], [], [])
    for label, make in [
        ("4 corners", None),
        ("2 lines/dir", 2),
        ("4 lines/dir", 4),
        ("8 lines/dir", 8),
    ]:
        rng, noise = np.random.default_rng(1), np.random.default_rng(101)  # same cameras
        dc, dr, sc, sr, near, azimuths = [], [], [], [], [], []
        refused = refused_near = 0
        for _ in range(TRIALS):
            cam = camera(rng)
            item = corners_item(cam, noise) if make is None else lines_item(cam, make, noise)
            try:
                res = orient_camera([item], principal_point=PP, sigma=SIGMA).camera
            except DegenerateConfigurationError:  # noise made c^2 <= 0: no real solution
                refused += 1
                refused_near += vanishing_angle_deg(cam) < NEAR_CRITICAL_DEG
                continue
            dc.append(res.focal_length - C_PX)
            dr.append(rotation_error_deg(res.rotation_matrix, plane @ cam.rotation_matrix))
            sc.append(math.sqrt(res.covariance["focal_length"]))
            sr.append(math.degrees(math.sqrt(np.trace(res.covariance["rotation"]))))
            near.append(vanishing_angle_deg(cam) < NEAR_CRITICAL_DEG)
            off = cam.projection_centre - np.array([2.0, 0.0, 1.5])
            azimuths.append(math.degrees(math.atan2(off[0], -off[1])))
        z = np.divide(dc, sc)
        far = [d for d, n in zip(dc, near, strict=True) if not n]
        far_r = [d for d, n in zip(dr, near, strict=True) if not n]
        c_part = f"{rms(dc):7.1f} {robust(dc):7.1f} {np.median(sc):7.1f} {rms(list(z)):7.2f}"
        r_part = f"{rms(dr):7.3f} {np.median(sr):7.3f} {rms(far_r):5.2f}"
        tail = f"{refused:4d} ({refused_near} near)"
        print(f"   {label:12s} {c_part} {sum(near):5d} {rms(far):10.1f} {r_part} {tail}")
        if make is None:
            geometry = (sc, near, azimuths)
    sc, near, azimuths = geometry
    stated_near = [s for s, n in zip(sc, near, strict=True) if n]
    azim_near = [a for a, n in zip(azimuths, near, strict=True) if n]
    print(
        f"   the near ones (4 corners): camera azimuth {min(azim_near):+.1f} to "
        f"{max(azim_near):+.1f} deg off the facade normal (drawn from -30 to +30:"
    )
    print(
        "   the horizontal sides nearly parallel to the image plane), stated c sigma "
        f"{min(stated_near):.0f} to {max(stated_near):.0f} px (median {np.median(stated_near):.0f})"
    )


def rms(values: list[float]) -> float:
    return math.sqrt(float(np.mean(np.square(values))))


def robust(values: list[float]) -> float:
    """1.4826 x the median absolute error: the sigma of the bulk, blind to a heavy tail."""
    return 1.4826 * float(np.median(np.abs(values)))


def two_rectangle_items(rng: np.random.Generator) -> list[dict]:
    X0 = np.array([-4.0, -10.0, 6.5])
    R = look_at(X0[None], np.array([[2.2, -1.5, 0.8]]), np.array([0.03]))[0]
    cam = FrameCamera(C_PX, X0, R)
    ground = np.array([[0, -1, 0], [4, -1, 0], [4, -4, 0], [0, -4, 0]], float)
    facade = np.array([[0.5, 0, 0.5], [3.5, 0, 0.5], [3.5, 0, 2.5], [0.5, 0, 2.5]], float)
    return [
        {
            "image_points": pixels(cam, P) + rng.normal(0, SIGMA, (4, 2)),
            "shape": "rectangle",
            "object_points": P,
        }
        for P in (ground, facade)
    ]


def joint_vs_alone() -> None:
    print(f"2. two rectangles (ground, facade), c estimated, {TRIALS} trials")
    print("   solution           c RMS err  median stated sigma (px)")
    for label, pick in [
        ("joint", slice(0, 2)),
        ("ground alone", slice(0, 1)),
        ("facade alone", slice(1, 2)),
    ]:
        rng = np.random.default_rng(2)
        dc, sc = [], []
        for _ in range(TRIALS):
            res = orient_camera(two_rectangle_items(rng)[pick], principal_point=PP, sigma=SIGMA)
            dc.append(res.camera.focal_length - C_PX)
            sc.append(math.sqrt(res.camera.covariance["focal_length"]))
        print(f"   {label:16s} {rms(dc):9.2f}  {np.median(sc):9.2f}")


def timing() -> None:
    rng = np.random.default_rng(3)
    cam = camera(rng)
    px = pixels(cam, FACADE) + rng.normal(0, SIGMA, (4, 2))
    item = {"image_points": px, "shape": "rectangle", "object_points": FACADE}
    K = np.array([[C_PX, 0, PP[0]], [0, C_PX, PP[1]], [0, 0, 1.0]])
    start = time.perf_counter()
    orient_camera([item], principal_point=PP, focal_length=C_PX, sigma=SIGMA)
    first = time.perf_counter() - start
    ours = best_time(
        lambda: orient_camera([item], principal_point=PP, focal_length=C_PX, sigma=SIGMA),
        repeat=5,
        number=5,
    )
    peer = best_time(
        lambda: cv2.solvePnP(FACADE, px, K, None, flags=cv2.SOLVEPNP_IPPE), repeat=5, number=200
    )
    print("3. time per call, 4 corners, known c (one process)")
    print(
        f"   orient_camera    {ours * 1e3:9.3f} ms (first call of the process {first * 1e3:.1f} ms)"
    )
    print(f"   solvePnP IPPE    {peer * 1e3:9.3f} ms")
    print(f"   ratio            {ours / peer:9.1f} x (an adjustment with covariances")
    print("                    against a closed form)")


BOX = (3.0, 3.0, 2.5)  # the object of the axes scenes: a box at the origin, metres


def axis_lines(cam: FrameCamera, per_axis: int, rng: np.random.Generator) -> dict:
    """``per_axis`` noisy segments along each edge direction of the box (inner 10-90 %)."""
    out = {}
    for k, axis in enumerate("xyz"):
        segs = []
        for _ in range(per_axis):
            A = rng.uniform(0.0, 1.0, 3) * BOX
            A[k] = 0.0
            B = A.copy()
            B[k] = BOX[k]
            ends = pixels(cam, [A + 0.1 * (B - A), A + 0.9 * (B - A)]).ravel()
            segs.append(ends + rng.normal(0.0, SIGMA, 4))
        out[axis] = np.array(segs)
    return out


def axes_camera(rng: np.random.Generator) -> FrameCamera:
    azim = math.radians(rng.uniform(200.0, 250.0))
    X0 = np.array([1.5, 1.5, 1.0]) + 11.0 * np.array(
        [math.cos(azim), math.sin(azim), rng.uniform(0.2, 0.5)]
    )
    R = look_at(X0[None], np.array([[1.5, 1.5, 1.0]]), np.array([rng.uniform(-0.05, 0.05)]))[0]
    return FrameCamera(C_PX, X0, R)


def caprile_torre(lines: dict) -> np.ndarray:
    """fSpy's three-point mode: each axis's vanishing point as the intersection of its
    first two lines, the principal point their orthocentre, c from it (closed form)."""
    v = []
    for segs in lines.values():
        p, q = (np.cross(np.r_[s[:2], 1.0], np.r_[s[2:], 1.0]) for s in segs[:2])
        w = np.cross(p, q)
        v.append(w[:2] / w[2])
    a, b, c = v
    H = np.linalg.solve(np.array([a - b, b - c]), [c @ (a - b), a @ (b - c)])
    c2 = -(a - H) @ (b - H)
    if not c2 > 0:  # an obtuse triangle: no camera
        raise DegenerateConfigurationError("the vanishing points form an obtuse triangle")
    return np.r_[math.sqrt(c2), H]


def axes_accuracy_and_time() -> None:
    print(f"4. three object axes by lines (fSpy's three-point mode), {TRIALS} trials, sigma")
    print(f"   {SIGMA} px: the principal point and c estimated; RMS error of c and of the")
    print("   principal point (px), median stated sigma; time per call")
    truth = np.r_[C_PX, PP]
    keys = ("closed form, 2 lines", "joint, 2 lines", "joint, 4 lines")
    rows: dict[str, list] = {key: [] for key in keys}
    stated: dict[str, list] = {key: [] for key in keys}
    refused = dict.fromkeys(keys, 0)
    for trial in range(TRIALS):
        rng = np.random.default_rng(1000 + trial)
        lines4 = axis_lines(axes_camera(rng), 4, rng)
        lines2 = {k: v[:2] for k, v in lines4.items()}
        try:
            rows[keys[0]].append(caprile_torre(lines2) - truth)
        except DegenerateConfigurationError:
            refused[keys[0]] += 1
        for key, lines in ((keys[1], lines2), (keys[2], lines4)):
            try:
                res = orient_camera(axis_lines=lines, principal_point="estimate", sigma=SIGMA)
            except DegenerateConfigurationError:
                refused[key] += 1
                continue
            rows[key].append(np.r_[res.camera.focal_length, res.camera.principal_point] - truth)
            cov = res.camera.covariance
            stated[key].append(np.sqrt(np.r_[cov["focal_length"], cov["principal_point"][0, 0]]))
    print("   solution               c RMS  stated   u0 RMS  v0 RMS  stated u0  refused")
    for key in keys:
        r = np.sqrt(np.mean(np.array(rows[key]) ** 2, axis=0))
        sd = np.median(stated[key], axis=0) if stated[key] else [math.nan, math.nan]
        print(
            f"   {key:<22} {r[0]:6.1f}  {sd[0]:6.1f}   {r[1]:6.1f}  {r[2]:6.1f}  {sd[1]:9.1f}"
            f"  {refused[key]:7d}"
        )
    rng = np.random.default_rng(7)
    lines4 = axis_lines(axes_camera(rng), 4, rng)
    first = time.perf_counter()
    orient_camera(axis_lines=lines4, principal_point="estimate", sigma=SIGMA)
    first = time.perf_counter() - first
    ours = best_time(lambda: orient_camera(axis_lines=lines4, principal_point="estimate"))
    peer = best_time(lambda: caprile_torre(lines4))
    print(
        f"   orient_camera, 4 lines per axis {ours * 1e3:8.3f} ms (first call {first * 1e3:.1f} ms)"
    )
    print(f"   closed form (numpy)             {peer * 1e3:8.3f} ms")
    print(f"   ratio                           {ours / peer:8.1f} x (an adjustment with")
    print("                                   covariances against a closed form)")


def main() -> None:
    print(f"cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    accuracy_lines_vs_corners()
    joint_vs_alone()
    timing()
    axes_accuracy_and_time()


if __name__ == "__main__":
    main()
