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
