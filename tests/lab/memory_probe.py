"""The lab's memory, measured in a fresh process (issue 15, goal "bounded memory").

Idle: RSS after ``create_app()``, one frame of every sheet at its defaults (with its
rasters fetched) and the photo page at its start. Then ``--frames`` distinct frame
requests through the Flask test client, spread over every sheet and every numeric
parameter (each value new; the geocentric sheet with its coastlines on, the radius
moving), the rasters of every fifth frame fetched, and ``--uploads`` distinct photo
uploads through the photo page's upload path (decode, store, analyse). Prints one JSON
line: idle and final RSS (MB), the growth, the counts and the statuses seen.

Usage: ``python tests/lab/memory_probe.py [--frames 10000] [--uploads 1000]`` (the
issue's figures; ``tests/lab/test_memory.py`` runs it with smaller counts).
"""

from __future__ import annotations

import argparse
import base64
import gc
import io
import json
import sys
import time
from collections import Counter
from typing import Any

import numpy as np

GOLDEN = 0.6180339887498949


def rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def frame_queries(n: int) -> list[tuple[str, dict[str, str]]]:
    """``n`` distinct (sheet, query) pairs, round-robin over sheets and parameters."""
    from photogeom.lab import sheets as registry

    plans = []
    for sheet in registry.all_sheets():
        numeric = [p for p in sheet.parameters if p.numeric]
        plans.append((sheet, numeric))
    out = []
    for k in range(n):
        sheet, numeric = plans[k % len(plans)]
        p = numeric[(k // len(plans)) % len(numeric)]
        frac = (k * GOLDEN) % 1.0
        value = p.minimum + (p.maximum - p.minimum) * frac
        query = {p.name: repr(float(value))}
        if sheet.name == "geocentric":
            query = {"coastlines": "true", "radius": repr(100.0 + 49_900.0 * frac)}
            if "radius" not in {q.name for q in sheet.parameters}:
                query = {"coastlines": "true", p.name: repr(float(value))}
        out.append((sheet.name, query))
    return out


def photo_url(k: int, size: tuple[int, int] = (1600, 1200)) -> str:
    """A distinct PNG photo (a gradient with a band that moves with ``k``) as a data URL."""
    from PIL import Image

    w, h = size
    u = np.linspace(0, 255, w, dtype=np.float32)[None, :]
    v = np.linspace(0, 255, h, dtype=np.float32)[:, None]
    rgb = np.stack(np.broadcast_arrays(u + 0 * v, v + 0 * u, (u + v) / 2), axis=-1)
    rgb[(k * 7) % h] = 255 - k % 256
    buf = io.BytesIO()
    Image.fromarray(rgb.astype(np.uint8)).save(buf, format="PNG", compress_level=1)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def fetch_rasters(client: Any, body: bytes, statuses: Counter[int]) -> None:
    frame = json.loads(body)
    for image in frame.get("layout", {}).get("images", []):
        source = image.get("source", "")
        if source.startswith("/api/raster/"):
            statuses[client.get(source).status_code] += 1


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--uploads", type=int, default=1_000)
    args = parser.parse_args(argv)
    start = time.perf_counter()

    from photogeom.lab import sheets as registry
    from photogeom.lab.app import create_app
    from photogeom.lab.app import photo as ph
    from photogeom.lab.app.photo_model import upload_corners
    from photogeom.lab.app.server import FRAMES

    app = create_app()
    client = app.server.test_client()
    statuses: Counter[int] = Counter()
    for sheet in registry.all_sheets():
        response = client.get(f"/api/frame/{sheet.name}")
        statuses[response.status_code] += 1
        fetch_rasters(client, response.data, statuses)
    ph.page()  # the photo page at its start: the default photo analysed
    gc.collect()
    idle = rss_mb()

    for k, (name, query) in enumerate(frame_queries(args.frames)):
        response = client.get(f"/api/frame/{name}", query_string=query)
        statuses[response.status_code] += 1
        if k % 5 == 0 and response.status_code == 200:
            fetch_rasters(client, response.data, statuses)
    after_frames = rss_mb()
    for k in range(args.uploads):
        photo = ph.decode_upload(photo_url(k), f"photo-{k}.png")
        ph.PHOTOS.put(photo)
        ph.analyse(photo, upload_corners(photo))
    gc.collect()
    final = rss_mb()
    return {
        "idle_mb": round(idle, 1),
        "after_frames_mb": round(after_frames, 1),
        "final_mb": round(final, 1),
        "growth_mb": round(final - idle, 1),
        "frames": args.frames,
        "uploads": args.uploads,
        "photo_store_mb": round(ph.PHOTOS.nbytes / 2**20, 1),
        "frame_cache_mb": round(FRAMES.nbytes / 2**20, 1),
        "frame_cache_bound_mb": round(FRAMES.max_bytes / 2**20, 1),
        "statuses": dict(sorted(statuses.items())),
        "seconds": round(time.perf_counter() - start, 1),
    }


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1:])), flush=True)
