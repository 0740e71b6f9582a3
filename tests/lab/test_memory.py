"""Bounded memory (issue 15, defect 2): the idle lab is at most 300 MB RSS (it was
1.12 GB: importing global_land_mask loaded its 933 MB mask), and distinct frames on
every sheet and photo uploads leave it at most 100 MB above idle (the geocentric
sheet's caches keyed by radius grew 123 KB a request, without limit), beyond the payloads
the frame cache and the photos the photo store keep by design (each at most its bound:
``photogeom lab --frame-cache``, ``MAX_STORE_BYTES``).

Measured by ``memory_probe.py`` in a fresh process, with counts smaller than the
issue's 10,000 frames and 1,000 uploads (``python tests/lab/memory_probe.py`` runs
those).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from photogeom.lab.app._photo_sources import MAX_STORE_BYTES

PROBE = Path(__file__).with_name("memory_probe.py")


def test_idle_lab_and_growth_are_bounded() -> None:
    done = subprocess.run(
        [sys.executable, str(PROBE), "--frames", "600", "--uploads", "100"],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    assert figures["idle_mb"] <= 300.0, figures
    # beyond what the frame cache and the photo store hold by design (each at most its
    # bound: --frame-cache, MAX_STORE_BYTES); with the photo store counted in, the growth
    # measured 73-101 MB on the same tree (idle RSS itself varies by 45 MB between runs)
    assert figures["frame_cache_mb"] <= figures["frame_cache_bound_mb"], figures
    assert figures["photo_store_mb"] <= MAX_STORE_BYTES / 2**20, figures
    kept = figures["frame_cache_mb"] + figures["photo_store_mb"]
    assert figures["growth_mb"] - kept <= 100.0, figures
    assert set(figures["statuses"]) <= {"200", "400"}, figures  # no 404 raster, no 500


def test_global_land_mask_is_never_imported() -> None:
    code = (
        "import sys\n"
        "from photogeom.lab.scenes import globe\n"
        "assert globe.coastlines_latlon().shape[0] > 1000\n"
        "print('global_land_mask' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert done.stdout.strip() == "False"


def test_geocentric_coastlines_do_not_grow_with_the_radius() -> None:
    from photogeom.lab.sheets import geocentric

    first = geocentric._coast(6_378.0)
    for radius in np.linspace(100.0, 50_000.0, 50):
        geocentric._coast(float(radius))
        geocentric._graticule(float(radius))
    assert geocentric._unit_coast.cache_info().currsize == 1
    assert geocentric._unit_graticule.cache_info().currsize == 1
    np.testing.assert_allclose(first, 6_378.0 * geocentric._unit_coast(), rtol=0, atol=0)


def test_photo_store_is_bounded_in_bytes() -> None:
    from photogeom.lab.app import photo as ph

    store = type(ph.PHOTOS)(capacity=100, max_bytes=10 * 2**20)
    base = ph.default_photo()
    for k in range(40):
        store.put(
            type(base)(f"k{k}", "p", base.image.copy(), base.data, "image/png", None, (0.0, 0.0))
        )
    assert store.nbytes <= 10 * 2**20 and store.get("k39") is not None and store.get("k0") is None
