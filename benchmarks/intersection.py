"""Stereo intersection: photogeom against OpenCV's triangulatePoints, and the frame time of
the restitution sheet.

1. Strict intersection (Grabmaier (ITC), eq. (4)) of 1,000,000 ray pairs of a convergent aerial
   pair, photogeom / cv2.triangulatePoints on the same image points (both starting from
   image coordinates and the two cameras), goal >= 1 (photogeom faster). The ratio is
   OpenCV's time divided by photogeom's; the accuracy of both against the true points is
   printed beside it.
2. Frame compute time of the restitution sheet on the DTM scene (``SHEET.draw`` with
   default parameters, an error set, and with "solve"), median of repeated draws, goal
   <= 10 ms.
"""

from __future__ import annotations

import statistics
import time

import cv2
import numpy as np

from photogeom.core import FrameCamera
from photogeom.core.intersection import intersect_cameras, intersect_strict
from photogeom.lab.sheets import get_sheet

N = 1_000_000
REPEAT = 3


def best_of(fn, repeat=REPEAT):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def intersection_benchmark() -> None:
    rng = np.random.default_rng(1)
    cam1 = FrameCamera.from_opk(0.153, [0.0, 0.0, 1500.0], [0.02, -0.03, 0.01])
    cam2 = FrameCamera.from_opk(0.153, [600.0, 10.0, 1510.0], [-0.01, 0.02, 0.03])
    X = np.column_stack(
        [rng.uniform(-200, 800, N), rng.uniform(-500, 500, N), rng.uniform(0, 100, N)]
    )
    xy1, xy2 = cam1.project(X), cam2.project(X)
    # OpenCV: P = K [R_cv | t_cv], image points with y down (see tests/test_intersection.py)
    Ps = []
    for cam in (cam1, cam2):
        rvec, tvec = cam.opencv_pose()
        Ps.append(cam.opencv_camera_matrix() @ np.hstack([cv2.Rodrigues(rvec)[0], tvec[:, None]]))
    uv1 = np.ascontiguousarray(np.column_stack([xy1[:, 0], -xy1[:, 1]]).T)
    uv2 = np.ascontiguousarray(np.column_stack([xy2[:, 0], -xy2[:, 1]]).T)

    t_cv, H = best_of(lambda: cv2.triangulatePoints(Ps[0], Ps[1], uv1, uv2), repeat=2)
    X_cv = (H[:3] / H[3]).T
    t_pg, res = best_of(lambda: intersect_cameras(cam1, xy1, cam2, xy2, method="strict"))
    d1, d2 = cam1.ray_directions(xy1), cam2.ray_directions(xy2)
    t_rays, _ = best_of(
        lambda: intersect_strict(cam1.projection_centre, d1, cam2.projection_centre, d2)
    )
    err_pg = float(np.abs(res.points - X).max())
    err_cv = float(np.abs(X_cv - X).max())
    print(f"strict intersection of {N:,} ray pairs (best of {REPEAT}):")
    print(f"  OpenCV triangulatePoints          {1000 * t_cv:9.1f} ms   max error {err_cv:.1e} m")
    print(f"  photogeom intersect_cameras       {1000 * t_pg:9.1f} ms   max error {err_pg:.1e} m")
    print(f"  photogeom intersect_strict (rays) {1000 * t_rays:9.1f} ms")
    ratio = t_cv / t_pg
    print(
        f"  speed photogeom / OpenCV = {ratio:.1f} x   goal >= 1   {verdict(ratio >= 1.0)}"
        "   (image points to object points, both)"
    )


def frame_benchmark() -> None:
    sheet = get_sheet("restitution")
    cases = [
        ("default (DTM, strict, omega2 0.2°)", {}),
        ("errors set, simplified", {"method": "simplified", "err2_omega": 0.3, "err1_c": 1.0}),
        ("exercise + solve", {"mode": "exercise", "solve": True}),
    ]
    print(
        "restitution sheet frame compute time (SHEET.draw, median of 40; wall clock and this "
        "process's CPU time, which other jobs on a shared machine disturb less):"
    )
    for label, values in cases:
        params = sheet.resolve(values)
        sheet.draw_function(params)  # warm caches (scene, imports)
        wall, cpu = [], []
        for _ in range(40):
            t, c = time.perf_counter(), time.process_time()
            sheet.draw_function(params)
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        w, c = 1000 * statistics.median(wall), 1000 * statistics.median(cpu)
        print(
            f"  {label:34s} wall {w:6.2f} ms {verdict(w <= 10.0)}   cpu {c:6.2f} ms "
            f"{verdict(c <= 10.0)}   goal <= 10 ms"
        )


if __name__ == "__main__":
    intersection_benchmark()
    frame_benchmark()
