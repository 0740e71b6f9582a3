"""The lab's projection routine and sheets: ``project_polylines`` against OpenCV's
``projectPoints`` on the same points, and the draw time of the perspective and cameras
sheets against projectPoints of the same number of vertices (what any frame must cost
at least).

Each figure is the best of several alternating runs; photogeom / peer as a ratio, with the
goal beside it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np

from photogeom.core import FrameCamera
from photogeom.core.camera import project_polylines
from photogeom.lab.drawing import Points, Polyline
from photogeom.lab.scenes import get_scene
from photogeom.lab.sheets import get_sheet


def paired(
    ours: Callable[[], object], peer: Callable[[], object], repeat: int = 30, inner: int = 20
) -> tuple[float, float]:
    """Best per-call times (s) of ``ours`` and ``peer``, measured alternately."""
    a, b = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(inner):
            ours()
        a.append((time.perf_counter() - t) / inner)
        t = time.perf_counter()
        for _ in range(inner):
            peer()
        b.append((time.perf_counter() - t) / inner)
    return min(a), min(b)


def cv_peer(cam: FrameCamera, points: np.ndarray) -> Callable[[], object]:
    rvec, tvec = cam.opencv_pose()
    K = cam.opencv_camera_matrix()
    pts = np.ascontiguousarray(points[~np.isnan(points[:, 0])])
    return lambda: cv2.projectPoints(pts, rvec, tvec, K, None)


def line(label: str, ours: float, peer: float, goal: float) -> None:
    ratio = ours / peer
    mark = "ok" if ratio <= goal else "MISSED"
    print(
        f"{label:<46} {ours * 1e3:8.3f} ms  peer {peer * 1e3:7.3f} ms  "
        f"ratio {ratio:5.2f}  (goal <= {goal:g})  {mark}"
    )


def main() -> None:
    lines = get_scene("dtm").layer("grid").lines  # 3,443 rows, 41 x 41 grid
    aerial = FrameCamera.from_opk(153.0, [0.0, 0.0, 970.0], np.radians([2.0, -1.0, 10.0]))
    ours, peer = paired(lambda: project_polylines(aerial, lines), cv_peer(aerial, lines))
    line("project_polylines, DTM, all in front", ours, peer, 2.0)
    low = FrameCamera.from_opk(50.0, [0.0, 0.0, 120.0], np.radians([60.0, 0.0, 20.0]))
    ours, peer = paired(lambda: project_polylines(low, lines), cv_peer(low, lines))
    line("project_polylines, DTM, clipped at the plane", ours, peer, 5.0)

    print(
        "\nsheet draw (defaults) against projectPoints of the same vertex count; goal for "
        "the draw itself: <= 5 ms (cameras <= 4 ms)"
    )
    cases = [("perspective", {"scene": s}) for s in ("box", "buildings", "landscape", "dtm", "dem")]
    cases += [("perspective", {"scene": "dtm", "anaglyph": True}), ("cameras", {})]
    for name, values in cases:
        sheet = get_sheet(name)
        params = sheet.resolve(values)
        drawing = sheet.draw(params)
        n = sum(
            len(it.points)
            for p in drawing.panels
            for it in p.items
            if isinstance(it, Polyline | Points)
        )
        pts = np.zeros((n, 3))
        pts[:, :2] = np.random.default_rng(1).uniform(-500, 500, (n, 2))
        ours, peer = paired(
            lambda s=sheet, p=params: s.draw_function(p), cv_peer(aerial, pts), repeat=15, inner=5
        )
        label = f"{name} {values}"[:46]
        line(label, ours, peer, 25.0)
        goal_ms = 4.0 if name == "cameras" else 5.0  # cameras: two cameras and the view
        print(
            f"{'':<46} draw {ours * 1e3:.2f} ms for {n:,} vertices: "
            f"{'ok' if ours <= goal_ms * 1e-3 else 'MISSED'} (goal <= {goal_ms:g} ms)"
        )


if __name__ == "__main__":
    main()
