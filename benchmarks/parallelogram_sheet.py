"""The parallelogram sheet and the photo mode (issue 6).

- frame compute time of sheet "parallelogram" with its 200-sample Monte Carlo: the draw
  alone and draw + the JSON payload of ``/api/frame`` (goal <= 20 ms), while a geometry
  parameter moves (every frame recomputes the stated covariance) and while sigma moves
  (the stated covariance is cached) and while the tilt moves (the steady axes' optimum
  recomputed too); peer: the Monte Carlo's 200 orientations against a
  Python loop of 200 OpenCV ``solvePnP`` (IPPE) calls on the same noisy corners;
- the steady axes' optimum (the resection's covariance at 72 azimuths in one batched
  closed form) against the same azimuths one scene at a time;
- the frame with ``mc_refine`` on (the refined Monte Carlo, not the default: over budget);
- the frame with each switchable part of issue 16 on (rectangle adjustment, second camera,
  focal length from a known angle or from the diagonals), against the default frame;
- rectification of the default photo (the Middlebury motorcycle, the shelf rectangle)
  and of the rendered chessboard sample (goal <= 50 ms), photogeom against
  ``cv2.getPerspectiveTransform`` +
  ``cv2.warpPerspective`` to the same output size, and photogeom's numpy reference path.

Each figure is the best of several runs; ratios are peer / photogeom (> 1: photogeom is
faster).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from _timing import best_time  # benchmarks/_timing.py
from photogeom.imaging.rectify import rectify_parallelogram
from photogeom.lab.app.photo import DEFAULT_CORNERS, default_photo
from photogeom.lab.app.photo_model import sample_corners, sample_photo
from photogeom.lab.render.plotly import frame_payload
from photogeom.lab.sheets import get_sheet
from photogeom.lab.sheets._parallelogram_model import (
    MC_SAMPLES,
    _noise,
    _refined_from_truth,
    scene_from_params,
)
from photogeom.lab.sheets._parallelogram_ranges import AZIMUTHS_DEG, _spread
from photogeom.parallelogram import orient_parallelogram


def line(what: str, ms: float, goal_ms: float | None, extra: str = "") -> None:
    verdict = "" if goal_ms is None else ("PASS" if ms <= goal_ms else "MISS")
    goal = "" if goal_ms is None else f"goal <= {goal_ms:g} ms"
    print(f"{what:<72} {ms:8.2f} ms  {extra:<42} {goal:<15} {verdict}".rstrip())


def sheet_frames() -> None:
    sheet = get_sheet("parallelogram")
    base = sheet.defaults()
    azimuths = iter(np.linspace(20.0, 70.0, 400))
    sigmas = iter(np.linspace(0.3, 2.0, 400))
    tilts = iter(np.linspace(30.0, 60.0, 400))

    def moving(name: str, values: object, payload: bool) -> Callable[[], object]:
        def frame() -> object:
            params = dict(base, **{name: float(next(values))})  # type: ignore[call-overload]
            drawing = sheet.draw(params)
            return frame_payload(drawing) if payload else drawing

        return frame

    sheet.draw(base)  # warm up imports and caches
    for label, name, values in (
        ("azimuth moving (stated covariance recomputed)", "cam_azimuth", azimuths),
        ("sigma moving (stated covariance cached)", "sigma", sigmas),
        ("tilt moving (covariance and the axes' optimum recomputed)", "cam_tilt", tilts),
    ):
        line(f"sheet draw, {label}", 1e3 * best_time(moving(name, values, False), 25), 20.0)
        line(
            f"sheet draw + frame JSON, {label}",
            1e3 * best_time(moving(name, values, True), 25),
            20.0,
        )
    # why the default Monte Carlo is the direct one (compared with its own propagated
    # covariance): through the refinement the frame is at or over the budget
    base = dict(base, mc_refine=True)
    sheet.draw(base)
    refined_ms = 1e3 * best_time(moving("sigma", iter(np.linspace(0.3, 2.0, 400)), False), 25)
    line(
        "sheet draw, mc_refine on, sigma moving (not the default)",
        refined_ms,
        None,
        "over the 20 ms goal here" if refined_ms > 20.0 else "within 20 ms here, at the limit",
    )


def axes_optimum() -> None:
    """The optimum behind the steady axes (72 azimuths, one batched closed form) against
    the same 72 azimuths one scene at a time (the sheet's per-scene closed form)."""
    sheet = get_sheet("parallelogram")
    base = sheet.defaults()
    tilts = iter(np.linspace(30.0, 60.0, 4000))

    def ours() -> object:
        return _spread.__wrapped__((4.0, 3.0, 90.0, 1200.0, 10.0, float(next(tilts))), True)

    def one_at_a_time() -> object:
        tilt = float(next(tilts))
        return [
            _refined_from_truth(
                scene_from_params({**base, "cam_tilt": tilt, "cam_azimuth": a, "cam_roll": 0.0}),
                "rectangle",
            )
            for a in AZIMUTHS_DEG
        ]

    ms, peer = 1e3 * best_time(ours, 25), 1e3 * best_time(one_at_a_time, 7)
    line(
        "axes' optimum over 72 azimuths (a held tilt, distance or shape pays it)",
        ms,
        None,
        f"one scene at a time {peer:.2f} ms, ratio {peer / ms:.1f}x",
    )


def monte_carlo_vs_opencv() -> None:
    params = get_sheet("parallelogram").defaults()
    scene = scene_from_params(params)
    sigma = float(params["sigma"])
    photos = scene.photo + sigma * _noise(int(params["seed"]))[1:]
    c = scene.focal_length
    K = np.array([[c, 0, 0], [0, c, 0], [0, 0, 1.0]])
    pixels = np.ascontiguousarray(np.stack([photos[..., 0], -photos[..., 1]], -1))  # y down
    obj = np.ascontiguousarray(scene.corners)

    def ours_given() -> object:
        return orient_parallelogram(
            photos, frame="photo", focal_length=c, sigma=sigma, refine=False, errors="status"
        )

    def ours_rectangle() -> object:
        return orient_parallelogram(
            photos, frame="photo", shape="rectangle", sigma=sigma, refine=False, errors="status"
        )

    def opencv_loop() -> object:
        out = []
        for p in pixels:
            out.append(cv2.solvePnP(obj, p, K, None, flags=cv2.SOLVEPNP_IPPE))
        return out

    ours_g, ours_r, peer = best_time(ours_given), best_time(ours_rectangle), best_time(opencv_loop)
    line(
        f"Monte Carlo {MC_SAMPLES} orientations, focal given (batch API)",
        1e3 * ours_g,
        None,
        f"OpenCV IPPE loop {1e3 * peer:.2f} ms, ratio {peer / ours_g:.2f}x",
    )
    line(
        f"Monte Carlo {MC_SAMPLES} orientations, focal from rectangle",
        1e3 * ours_r,
        None,
        f"(OpenCV cannot estimate c) ratio {peer / ours_r:.2f}x",
    )


def rectification() -> None:
    photo = default_photo()
    corners = np.asarray(DEFAULT_CORNERS)
    res = orient_parallelogram(
        corners,
        principal_point=photo.principal_point,
        focal_length=photo.focal_length,
        shape="rectangle",
    )
    ratio = float(res.width_height_ratio)
    rect = rectify_parallelogram(photo.image, corners, ratio)
    rows, cols = rect.image.shape[:2]
    src32 = corners.astype(np.float32)
    dst32 = rect.corners.astype(np.float32)

    def peer() -> object:
        H = cv2.getPerspectiveTransform(src32, dst32)
        return cv2.warpPerspective(photo.image, H, (cols, rows), flags=cv2.INTER_LINEAR)

    ours = best_time(lambda: rectify_parallelogram(photo.image, corners, ratio), 15)
    ref = best_time(lambda: rectify_parallelogram(photo.image, corners, ratio, backend="numpy"), 7)
    theirs = best_time(peer, 15)
    diff = np.abs(peer().astype(float) - rect.image.astype(float))[1:-1, 1:-1]
    line(
        f"rectify default photo ({cols} x {rows} px out), OpenCV path",
        1e3 * ours,
        50.0,
        f"cv2 warpPerspective {1e3 * theirs:.2f} ms, ratio {theirs / ours:.2f}x",
    )
    line(
        "rectify default photo, numpy reference path",
        1e3 * ref,
        50.0,
        f"ratio to cv2 {theirs / ref:.2f}x",
    )
    print(f"  rectified vs OpenCV: mean |difference| {diff.mean():.3f} grey levels")
    sample = sample_photo()
    sc = np.asarray(sample_corners())
    sres = orient_parallelogram(sc, principal_point=sample.principal_point, shape="rectangle")
    sratio = float(sres.width_height_ratio)
    line(
        "rectify the chessboard sample (640 x 480 px in), OpenCV path",
        1e3 * best_time(lambda: rectify_parallelogram(sample.image, sc, sratio, max_side=768), 15),
        50.0,
        f"its focal length estimated: {float(sres.focal_length):.3f} px (true 800)",
    )
    big = np.ascontiguousarray(np.tile(photo.image, (3, 3, 1)))
    big_corners = corners * 3
    line(
        "rectify a 2223 x 1500 photo (the default tiled 3 x 3), OpenCV path",
        1e3 * best_time(lambda: rectify_parallelogram(big, big_corners, ratio), 5),
        None,
    )


def switchable_parts() -> None:
    """The frame with each part of issue 16 switched on (azimuth moving, so the geometry
    changes every frame), against the default frame in the same run: the rectangle
    adjustment, the second camera (section 7, its 200-pair Monte Carlo and the first-order
    covariance by central differences), and the focal length from a known angle and from
    the diagonals (the library's general shape conditions instead of the compiled kernel)."""
    sheet = get_sheet("parallelogram")
    cases = (
        ("default (rectangle, one camera)", {}),
        ("adjust_show on (rectangle adjustment)", {"adjust_show": True}),
        ("cam2_show on (second camera, section 7)", {"cam2_show": True}),
        ("focal_source angle, pg_angle 70", {"focal_source": "angle", "pg_angle": 70.0}),
        ("focal_source diagonal, pg_angle 70", {"focal_source": "diagonal", "pg_angle": 70.0}),
    )
    reference = None
    for label, values in cases:
        base = dict(sheet.defaults(), **values)
        azimuths = iter(np.linspace(20.0, 70.0, 400))

        def frame(base: dict = base, azimuths: object = azimuths) -> object:
            return sheet.draw(dict(base, cam_azimuth=float(next(azimuths))))  # type: ignore[call-overload]

        sheet.draw(base)
        ms = 1e3 * best_time(frame, 9)
        reference = ms if reference is None else reference
        line(f"sheet draw, azimuth moving, {label}", ms, None, f"{ms / reference:.1f}x the default")


if __name__ == "__main__":
    sheet_frames()
    axes_optimum()
    switchable_parts()
    monte_carlo_vs_opencv()
    rectification()
