"""The focal length from every condition (issue 11): photogeom's least squares over the
two homography conditions of four known object points against OpenCV's calibrateCamera
(principal point fixed, one view per problem) on the same 300 noisy rectangles (0.5 px,
tilt 20-60 deg), in the same run: agreement of c and time per problem; and the scatter of
c from a known angle and ratio with 0, 2, 4 and 8 further lines per direction at the same
endpoint noise. One process, one core (numpy may use more for its BLAS calls)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from pg_cases import random_cases
from photogeom import orient_parallelogram
from photogeom.core.camera import FrameCamera
from photogeom.core.rotation import matrix_from_opk

FLAGS = (
    cv2.CALIB_USE_INTRINSIC_GUESS
    | cv2.CALIB_FIX_PRINCIPAL_POINT
    | cv2.CALIB_FIX_ASPECT_RATIO
    | cv2.CALIB_ZERO_TANGENT_DIST
    | cv2.CALIB_FIX_K1
    | cv2.CALIB_FIX_K2
    | cv2.CALIB_FIX_K3
)
CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 500, 1e-15)


def _opencv(case, xy):
    out = np.empty(len(xy))
    for i in range(len(xy)):
        obj = np.c_[case.object_points[i, :, :2], np.zeros(4)].astype(np.float32)
        img = np.c_[xy[i, :, 0], -xy[i, :, 1]].astype(np.float32)
        c0 = 1.1 * case.focal_length[i]
        K0 = np.array([[c0, 0, 0], [0, c0, 0], [0, 0, 1.0]])
        res = cv2.calibrateCamera(
            [obj], [img], (4000, 4000), K0, np.zeros(5), flags=FLAGS, criteria=CRITERIA
        )
        out[i] = res[1][0, 0]
    return out


def versus_opencv() -> None:
    case = random_cases(np.random.default_rng(11), 300, rectangle=True, max_tilt_deg=60.0)
    xy = case.photo_points + np.random.default_rng(5).normal(0.0, 0.5, case.photo_points.shape)
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.5, "refine": False, "errors": "status"}
    t0 = time.perf_counter()
    res = orient_parallelogram(xy, object_points=case.object_points, **kw)
    t_pg = time.perf_counter() - t0
    t0 = time.perf_counter()
    c_cv = _opencv(case, xy)
    t_cv = time.perf_counter() - t0
    rel = np.abs(res.focal_length / c_cv - 1.0)
    print(f"300 rectangles, four object points, 0.5 px: {np.sum(res.status == 'ok')} solved")
    print(f"  c against OpenCV calibrateCamera: max |rel. difference| {rel.max():.2e}")
    print(
        f"  time per problem: photogeom {1e3 * t_pg / 300:.3f} ms (one batch), "
        f"OpenCV {1e3 * t_cv / 300:.3f} ms (a loop); ratio OpenCV/photogeom {t_cv / t_pg:.2f}"
    )


def _segment(cam, a, b, t0, t1):
    ends = np.stack([a + t0 * (b - a), a + t1 * (b - a)])
    return cam.project(ends).reshape(4)


def lines_scatter() -> None:
    cam = FrameCamera(1000.0, [2.0, -8.0, 3.0], matrix_from_opk(np.radians([75.0, 10.0, 5.0])))
    facade = np.array([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0.0]])
    xy = cam.project(facade)
    rng = np.random.default_rng(3)
    shape = {"angle_deg": 90, "width_height_ratio": 4 / 3}
    print("c from a known angle and ratio, 0.3 px on every coordinate, 200 samples:")
    for k in (0, 2, 4, 8):
        ys, xs = np.linspace(0.3, 2.7, k), np.linspace(0.4, 3.6, k)
        lines = {
            "direction_1": [
                _segment(cam, np.array([0, y, 0.0]), np.array([4, y, 0.0]), 0.1, 0.9) for y in ys
            ],
            "direction_2": [
                _segment(cam, np.array([x, 0, 0.0]), np.array([x, 3, 0.0]), 0.1, 0.9) for x in xs
            ],
        }
        cs = []
        for _ in range(200):
            noisy = {d: np.array(v) + rng.normal(0, 0.3, np.shape(v)) for d, v in lines.items()}
            r = orient_parallelogram(
                xy + rng.normal(0, 0.3, (4, 2)),
                frame="photo",
                shape=shape,
                sigma=0.3,
                lines=noisy if k else None,
                refine=False,
                errors="status",
            )
            cs.append(float(r.focal_length))
        print(f"  {k} lines per direction: std(c) {np.std(cs):.2f} px (c = 1000)")


if __name__ == "__main__":
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores shared)")
    versus_opencv()
    lines_scatter()
