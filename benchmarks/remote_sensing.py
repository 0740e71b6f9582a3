"""Remote-sensing sheets part A: frame compute time of the push-broom, orbit and laser
sheets (goal <= 10 ms with defaults); the sgp4 ground track against skyfield's on the same
TLE and times (speed ratio and agreement); push-broom ground -> image by iteration against
OpenCV's frame-camera projectPoints on as many points (what a line sensor costs more).

Each figure is the best of several runs; photogeom and the peer run alternately, so the
load of a shared machine weighs on both alike.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np
from skyfield.api import EarthSatellite, load
from skyfield.framelib import itrs

from _timing import best_time  # benchmarks/_timing.py
from photogeom.lab.sheets import get_sheet
from photogeom.remote_sensing import (
    LineSensor,
    PolynomialTrajectory,
    PushbroomScanner,
    TLEOrbit,
    latlon_from_xyz,
    sgp4_verification_tles,
)


def paired(ours: Callable[[], object], peer: Callable[[], object], repeat: int = 7):
    a, b = [], []
    for _ in range(repeat):
        a.append(best_time(ours, 1))
        b.append(best_time(peer, 1))
    return min(a), min(b)


def cpu_best(fn: Callable[[], object], repeat: int = 5, number: int = 20) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        for _ in range(number):
            fn()
        times.append((time.process_time() - start) / number)
    return min(times)


def frame_times() -> None:
    print(
        "Frame compute time of each sheet with defaults, best of 5 x 20 draws; the goal is "
        "judged on CPU time (process_time), since on a shared machine the wall time also "
        "counts the waits for a core; wall time beside it:"
    )
    for name in ("pushbroom", "pushbroom_events", "orbit", "laser"):
        sheet = get_sheet(name)
        sheet.draw()  # warm: the orbit sheet's first draw contours the coastlines
        cpu = cpu_best(sheet.draw) * 1e3
        wall = best_time(sheet.draw, 5, 20) * 1e3
        print(
            f"  {name:<20} CPU {cpu:6.2f} ms  wall {wall:6.2f} ms   goal <= 10 ms   "
            f"{'PASS' if cpu <= 10 else 'MISS'}"
        )


def ground_track() -> None:
    line1, line2 = sgp4_verification_tles()["28057"]
    orbit = TLEOrbit(line1, line2)
    minutes = np.linspace(0.0, 1440.0, 10_000)
    ts = load.timescale(builtin=True)
    sat = EarthSatellite(line1, line2, ts=ts)
    when = ts.tt_jd(sat.epoch.tt + minutes / 1440.0)

    def ours() -> np.ndarray:
        return orbit.subsatellite_point(minutes * 60.0)

    def peer() -> np.ndarray:
        return latlon_from_xyz(sat.at(when).frame_xyz(itrs).m.T)

    a, b = paired(ours, peer, 5)
    diff = np.rad2deg(ours() - peer())
    dlon = (diff[:, 1] + 180.0) % 360.0 - 180.0
    print(
        f"sgp4 ground track, 10,000 times over a day (TLE 28057):  photogeom {a * 1e3:7.1f} ms"
        f"  skyfield {b * 1e3:7.1f} ms  ratio {b / a:6.1f}x  goal >= 1   "
        f"{'PASS' if b / a >= 1 else 'MISS'}"
    )
    print(
        f"  agreement: max |dlat| {np.abs(diff[:, 0]).max():.1e} deg, max |dlon| "
        f"{np.abs(dlon).max():.1e} deg (UT1 = UTC here, IERS UT1 in skyfield)"
    )


def pushbroom_projection() -> None:
    rng = np.random.default_rng(0)
    n = 100_000
    X = np.c_[rng.uniform(-1000, 3000, n), rng.uniform(-700, 700, n), rng.uniform(0, 200, n)]
    c = 6000.0
    sensor = LineSensor(c, 4000, np.deg2rad(15.0), 1 / 300)
    att = np.deg2rad([[0.5, 0.02, -0.001], [-0.3, 0.01, 0.002], [1.0, -0.02, 0.001]])
    scanner = PushbroomScanner(
        sensor, PolynomialTrajectory([[0, 100, 0.4], [0, 1, -0.1], [2000, 0.5, 0]], att)
    )
    K = np.array([[c, 0, 0], [0, c, 0], [0, 0, 1.0]])
    rvec = np.array([0.01, 0.02, 0.03])
    tvec = np.array([10.0, 20.0, 2500.0])

    def ours() -> object:
        return scanner.ground_to_image(X)

    def peer() -> object:
        return cv2.projectPoints(X, rvec, tvec, K, None)

    a, b = paired(ours, peer, 5)
    its = scanner.ground_to_image(X).iterations
    print(
        f"push-broom ground->image, 100,000 points (Newton, max {its.max()} iterations): "
        f"photogeom {a * 1e3:7.1f} ms  OpenCV projectPoints (one frame) {b * 1e3:6.1f} ms  "
        f"ratio {b / a:5.2f}x  goal >= 0.1 (an iterated line sensor within 10x of a frame)  "
        f"{'PASS' if b / a >= 0.1 else 'MISS'}"
    )


if __name__ == "__main__":
    frame_times()
    ground_track()
    pushbroom_projection()
