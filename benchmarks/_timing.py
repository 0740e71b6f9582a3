"""The one timer of the benchmark scripts (a helper module: run_all.py does not run it)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(fn: Callable[[], object], repeat: int = 5, number: int = 1) -> float:
    """The best of ``repeat`` runs of ``number`` calls of ``fn``, in seconds per call.

    The minimum, not the mean: on a shared machine every disturbance only adds time.
    """
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - start) / number)
    return min(times)


def best_times(
    fns: dict[str, Callable[[], object]], repeat: int = 7, number: int = 1
) -> dict[str, float]:
    """The best of ``repeat`` rounds for each of ``fns``, seconds per call, the functions
    interleaved within every round (peer, photogeom, peer, ...), so that a disturbance of
    the shared machine falls on all of them alike rather than on one."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeat):
        for name, fn in fns.items():
            start = time.perf_counter()
            for _ in range(number):
                fn()
            best[name] = min(best[name], (time.perf_counter() - start) / number)
    return best
