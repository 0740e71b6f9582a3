"""Run every benchmark in this folder (``make bench``).

Each ``benchmarks/<name>.py`` is a script that prints its own figures: photogeom against a
named peer, on the same inputs, in the same run, as ratios with the goal beside them.
They run one after another in fresh processes so that one cannot warm the other's caches.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: scripts that another one runs as its part (lab.py ends with the photo tool's latency)
PARTS = {"lab_photo"}


def main() -> int:
    scripts = sorted(
        p for p in HERE.glob("*.py") if p.name != Path(__file__).name and not p.name.startswith("_")
    )
    only = set(sys.argv[1:])
    failed = []
    for script in scripts:
        if (only and script.stem not in only) or (not only and script.stem in PARTS):
            continue
        print(f"\n=== {script.stem} ===", flush=True)
        start = time.perf_counter()
        code = subprocess.call([sys.executable, str(script)])
        print(f"--- {script.stem}: exit {code}, {time.perf_counter() - start:.1f} s", flush=True)
        if code:
            failed.append(script.stem)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
