"""Geodetic -> ENU of 1,000,000 points against pymap3d; bilinear resampling of a 2048 x 2048
image against OpenCV's remap; and the frame time of the transformation/geodesy sheets.

Each figure is the best of several runs, photogeom / peer as a ratio with the goal beside it.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
import pymap3d

from _timing import best_time  # benchmarks/_timing.py
from photogeom.geodesy import geodetic_to_enu
from photogeom.imaging import AffineTransform, remap, warp
from photogeom.lab.sheets import get_sheet


def paired(
    ours: Callable[[], object], peer: Callable[[], object], repeat: int = 7
) -> tuple[float, float]:
    """Best times of ``ours`` and ``peer``, run alternately (a shared machine's load then
    weighs on both alike)."""
    a, b = [], []
    for _ in range(repeat):
        a.append(best_time(ours, 1))
        b.append(best_time(peer, 1))
    return min(a), min(b)


def report(what: str, ours: float, peer: float, peer_name: str, goal: str, ok: bool) -> None:
    print(
        f"{what:<58} photogeom {ours * 1e3:8.1f} ms  {peer_name} {peer * 1e3:8.1f} ms  "
        f"ratio {peer / ours:6.2f}x  goal {goal:<14} {'PASS' if ok else 'MISS'}"
    )


def geodesy() -> None:
    rng = np.random.default_rng(1)
    n = 1_000_000
    lat = rng.uniform(-1.5, 1.5, n)
    lon = rng.uniform(-np.pi, np.pi, n)
    h = rng.uniform(-100.0, 9000.0, n)
    origin = np.array([0.91, 0.087, 40.0])
    g = np.stack([lat, lon, h], -1)
    ours, theirs = paired(
        lambda: geodetic_to_enu(g, origin),
        lambda: pymap3d.geodetic2enu(lat, lon, h, origin[0], origin[1], origin[2], deg=False),
    )
    ref = np.stack(
        pymap3d.geodetic2enu(lat, lon, h, origin[0], origin[1], origin[2], deg=False), -1
    )
    err = np.abs(geodetic_to_enu(g, origin) - ref).max()
    report(
        f"geodetic -> ENU, 1e6 points (max diff {err:.1e} m)",
        ours,
        theirs,
        "pymap3d",
        ">= 1 (faster)",
        theirs / ours >= 1.0,
    )


def resampling() -> None:
    rng = np.random.default_rng(2)
    n = 2048
    image = rng.integers(0, 256, (n, n)).astype(np.float32)
    t = AffineTransform([12.5, 0.97, 0.06, 0, -7.25, -0.05, 1.02, 0, 0, 0])
    # The peer: cv2.remap with its float32 maps already made (the maps are not charged).
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    cr = t.inverse(np.stack([x, y], -1)).astype(np.float32)
    map_c, map_r = np.ascontiguousarray(cr[..., 0]), np.ascontiguousarray(cr[..., 1])

    def peer() -> object:
        return cv2.remap(image, map_c, map_r, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    fast, theirs = paired(lambda: warp(image, t, method="bilinear"), peer)
    report(
        "bilinear warp 2048^2, photogeom.imaging.warp (OpenCV path)",
        fast,
        theirs,
        "cv2.remap",
        "within 2x",
        theirs / fast >= 0.5,
    )
    core, theirs = paired(
        lambda: warp(image, t, method="bilinear", backend="numpy"), peer, repeat=3
    )
    report(
        'bilinear warp 2048^2, warp backend="numpy" (maps incl.)',
        core,
        theirs,
        "cv2.remap",
        "within 2x",
        theirs / core >= 0.5,
    )
    core_remap, theirs = paired(
        lambda: remap(image, map_c, map_r, method="bilinear"), peer, repeat=3
    )
    report(
        "bilinear remap 2048^2, core numpy, same maps as the peer",
        core_remap,
        theirs,
        "cv2.remap",
        "within 2x",
        theirs / core_remap >= 0.5,
    )


def sheets() -> None:
    for name in ("grid_transform", "resampling", "geocentric"):
        try:
            sheet = get_sheet(name)
        except Exception as exc:  # a sheet not (yet) in the tree: say so, do not fail
            print(f"sheet {name}: not available ({exc})")
            continue
        params = sheet.defaults()
        sheet.draw(params)
        t = best_time(lambda s=sheet, p=params: s.draw(p), repeat=20)
        print(
            f"sheet {name:<16} draw {t * 1e3:6.2f} ms  goal <= 10 ms  "
            f"{'PASS' if t <= 0.01 else 'MISS'}"
        )


if __name__ == "__main__":
    print(
        f"OpenCV {cv2.__version__} with {cv2.getNumThreads()} threads; "
        f"pymap3d {pymap3d.__version__}"
    )
    geodesy()
    resampling()
    sheets()
