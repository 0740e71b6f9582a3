"""One problem: photogeom's single call against OpenCV's solvePnP on the same input in the
same run, and where the single call's time goes.

The scene of benchmarks/orient.py (a 4 m x 3 m rectangle from about 10 m, c = 1000 px,
0.5 px noise, its object points given). The calls, interleaved and best of ``ROUNDS``
rounds of ``CALLS`` calls (``_timing.best_times``), one core (one call at a time):

- direct: ``orient_parallelogram(xy, frame="photo", focal_length=c, shape="parallelogram",
  object_points=P, refine=False)`` and its pose read, against ``cv2.solvePnP(P, xy, K, None,
  flags=cv2.SOLVEPNP_IPPE)`` (goal <= 0.5);
- the same in pixels (``principal_point`` given) and as a rectangle (the test of eq. 20 and
  the adjustment of the corners), against IPPE;
- the default call (refined, covariances) against IPPE + ``cv2.solvePnPRefineLM`` (goal
  <= 1.0);
- the steps of the direct call (the one-pass reading of ``_single``, the kernel call and the
  result of ``_fast_path``, ``to_json``), as fractions of IPPE's time.
"""

from __future__ import annotations

import os
import sys

import cv2
import numpy as np

from _timing import best_times  # benchmarks/_timing.py
from photogeom import orient_parallelogram

FOCAL, SIGMA = 1000.0, 0.5
RECT = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0], [0.0, 3.0, 0.0]])
K_CV = np.diag([FOCAL, FOCAL, 1.0])
PP = np.array([640.0, 480.0])
#: many short rounds: on a loaded machine a round of a few milliseconds is often not
#: interrupted, and the best of them is the call's own time
ROUNDS, CALLS = 200, 50


def _problem() -> tuple[np.ndarray, np.ndarray]:
    """The photo corners of one noisy view and OpenCV's image points of them."""
    from photogeom.core.camera import FrameCamera
    from photogeom.core.rotation import matrix_from_opk

    rng = np.random.default_rng(20261217)
    R = matrix_from_opk([0.3, -0.25, 0.7])
    X0 = RECT.mean(axis=0) + 10.0 * R[:, 2]
    xy = FrameCamera(FOCAL, X0, R).project(RECT) + rng.normal(0.0, SIGMA, (4, 2))
    return xy, np.ascontiguousarray(xy * [1.0, -1.0])


def _line(what: str, t: float, peer: float, goal: float | None = None) -> None:
    verdict = "" if goal is None else ("PASS" if t <= goal * peer else "MISS")
    value = f"{t * 1e6:.1f} us / {peer * 1e6:.1f} us = {t / peer:.2f}"
    print(f"{what:<58} {value:<30} {'' if goal is None else f'goal <= {goal}'} {verdict}")


def main() -> None:
    xy, img = _problem()
    uv = np.stack([xy[:, 0] + PP[0], PP[1] - xy[:, 1]], axis=-1)
    kw = {"focal_length": FOCAL, "object_points": RECT, "sigma": SIGMA}
    photo = kw | {"frame": "photo"}

    def pose(res: object) -> tuple[np.ndarray, np.ndarray]:
        eo = res.exterior_orientation  # type: ignore[attr-defined]
        return np.asarray(eo["rotation_matrix"]), np.asarray(eo["projection_centre"])

    def ippe_lm() -> None:
        _, rvec, tvec = cv2.solvePnP(RECT, img, K_CV, None, flags=cv2.SOLVEPNP_IPPE)
        cv2.solvePnPRefineLM(RECT, img, K_CV, None, rvec, tvec)

    calls = {
        "ippe": lambda: cv2.solvePnP(RECT, img, K_CV, None, flags=cv2.SOLVEPNP_IPPE),
        "ippe_lm": ippe_lm,
        "direct": lambda: pose(
            orient_parallelogram(xy, **photo, shape="parallelogram", refine=False)
        ),
        "pixel": lambda: pose(
            orient_parallelogram(uv, principal_point=PP, **kw, shape="parallelogram", refine=False)
        ),
        "rectangle": lambda: pose(
            orient_parallelogram(xy, **photo, shape="rectangle", refine=False)
        ),
        "default": lambda: pose(orient_parallelogram(xy, **photo, shape="rectangle")),
        "to_json": lambda: orient_parallelogram(
            xy, **photo, shape="parallelogram", refine=False
        ).to_json(),
    }
    calls |= _steps(xy)
    load = os.getloadavg()[0]
    t = best_times(calls, repeat=ROUNDS, number=CALLS)
    print(
        f"one problem, one core; OpenCV {cv2.__version__}; best of {ROUNDS} rounds of {CALLS} "
        f"calls, interleaved; load average {load:.2f} before, {os.getloadavg()[0]:.2f} after"
    )
    _line("direct, object points, photo frame / IPPE", t["direct"], t["ippe"], 0.5)
    _line("  the same in pixels (principal point) / IPPE", t["pixel"], t["ippe"])
    _line("  rectangle (eq. 20 test + adjustment) / IPPE", t["rectangle"], t["ippe"])
    _line("  direct and the whole to_json() / IPPE", t["to_json"], t["ippe"])
    _line("default call (refined, covariances) / IPPE + RefineLM", t["default"], t["ippe_lm"], 1.0)
    for name in ("read", "read+kernel", "read+kernel+pose"):
        if name in t:
            _line(f"  steps of the direct call: {name} / IPPE", t[name], t["ippe"])


def _steps(xy: np.ndarray) -> dict[str, object]:
    """The direct call's steps (when this photogeom has the one-pass single path)."""
    try:
        from photogeom.parallelogram._fast_path import solve_single
        from photogeom.parallelogram._single import single_problem
    except ImportError:
        return {}
    args = (xy, "photo", None, FOCAL, "parallelogram", RECT, SIGMA, 0.05, None, False, "raise")
    return {
        "read": lambda: single_problem(*args),
        "read+kernel": lambda: solve_single(single_problem(*args)),
        "read+kernel+pose": lambda: solve_single(single_problem(*args)).exterior_orientation[  # type: ignore[union-attr]
            "rotation_matrix"
        ],
    }


if __name__ == "__main__":
    sys.exit(main())
