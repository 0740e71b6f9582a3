"""Raster keys are content-derived: a store that lost a raster (evicted under load, or
another worker process drew the frame) redraws it from the key's recipe (issue 15,
defect 8: with 30 clients on the resampling sheet 31 % of raster fetches got 404)."""

from __future__ import annotations

import base64
import io

import numpy as np
import orjson
import pytest
from PIL import Image

from photogeom.errors import InputError
from photogeom.lab.drawing import Raster
from photogeom.lab.render import _plotly_rasters
from photogeom.lab.render.plotly import (
    INLINE_RASTER_BYTES,
    RASTERS,
    RasterStore,
    frame_payload,
    raster_png,
)
from photogeom.lab.sheets import get_sheet


def raster_keys(sheet: str, values: dict[str, object]) -> list[str]:
    frame = orjson.loads(frame_payload(get_sheet(sheet).draw(values), raster_url="/r/"))
    # served rasters only: marker clouds are inline images (test_plotly_clouds.py)
    images = frame["layout"].get("images", [])
    return [im["source"][3:-4] for im in images if im["source"].startswith("/r/")]


def test_evicted_rasters_are_redrawn_from_their_key(monkeypatch: pytest.MonkeyPatch) -> None:
    small = RasterStore(capacity=2)
    monkeypatch.setattr(_plotly_rasters, "RASTERS", small)
    # 30 clients, each at its own angle: far more rasters than the store keeps
    keys = [k for angle in range(30) for k in raster_keys("resampling", {"angle": angle})]
    assert len(set(keys)) >= 30
    for key in keys:
        png = small.get(key)
        assert png is not None and png.startswith(b"\x89PNG"), key
    # the redrawn picture is the one drawn at first
    rasters = [
        it
        for p in get_sheet("resampling").draw({"angle": 7}).panels
        for it in p.items
        if type(it).__name__ == "Raster"
    ]
    for key in raster_keys("resampling", {"angle": 7}):
        small.forget(key)
        (raster,) = [r for r in rasters if RasterStore.key(r.image) == key[:32]]
        image = np.asarray(Image.open(io.BytesIO(small.png(key))))
        np.testing.assert_array_equal(image, raster.image)
    assert len(small._png) <= 2  # still bounded


def test_another_worker_can_answer() -> None:
    key = raster_keys("resampling", {"angle": 33.5})[-1]
    fresh = RasterStore()  # a process that never drew the frame
    assert fresh.png(key) == RASTERS.png(key)


def test_store_is_bounded_in_bytes() -> None:
    store = RasterStore(capacity=1000, max_bytes=20_000)
    rng = np.random.default_rng(0)
    for _ in range(20):
        store.put(rng.integers(0, 255, (64, 64), dtype=np.uint8))  # ~4 KB of PNG each
    assert store._bytes <= 20_000 and 1 <= len(store._png) < 20


@pytest.mark.parametrize(
    "key",
    [
        "",
        "not-a-key",
        "0" * 31,
        "g" * 32,
        "0" * 32 + "-@@@",
        "0" * 32 + "-" + "A" * 40,  # base64 of no zlib stream
        "0" * 32 + "-" + "x" * 5000,  # too long
    ],
)
def test_malformed_keys_are_refused_in_one_sentence(key: str) -> None:
    with pytest.raises(InputError) as info:
        raster_png(key)
    assert len(str(info.value)) <= 200 and "\n" not in str(info.value)
    assert RASTERS.get(key) is None


def test_unknown_digest_and_bad_recipe() -> None:
    key = raster_keys("resampling", {"angle": 12.5})[-1]
    recipe = key.partition("-")[2]
    with pytest.raises(KeyError, match="expired"):
        raster_png("0" * 32)
    with pytest.raises(KeyError, match="no longer drawn"):
        raster_png("0" * 32 + "-" + recipe)  # a recipe that does not draw these pixels
    bogus = _plotly_rasters._recipe_token(("resampling", (("angle", "abc"),)))
    with pytest.raises(InputError, match="angle"):
        raster_png("0" * 32 + "-" + bogus)
    nosheet = _plotly_rasters._recipe_token(("nonsense", ()))
    with pytest.raises(InputError, match="unknown sheet"):
        raster_png("0" * 32 + "-" + nosheet)


def test_unchanged_raster_keeps_its_url() -> None:
    # the stereo pair's images do not move with the view: one URL for every frame
    a = raster_keys("stereo_pair", {})
    b = raster_keys("stereo_pair", {"view_kappa": 40.0})
    assert a and a == b


def test_small_rasters_go_inline_when_asked() -> None:
    """frame_payload(inline_rasters=N): the resampling sheet's crops (a few kB of PNG each)
    travel in the frame as data URIs that decode to their pixels exactly; its overview
    (about 17 kB) keeps its URL; by default every raster has a URL."""
    drawing = get_sheet("resampling").draw({"angle": 33.0})
    rasters = [it for p in drawing.panels for it in p.items if isinstance(it, Raster)]
    plain = orjson.loads(frame_payload(drawing))["layout"]["images"]
    assert all(im["source"].startswith("/api/raster/") for im in plain)
    images = orjson.loads(frame_payload(drawing, inline_rasters=INLINE_RASTER_BYTES))
    sources = [im["source"] for im in images["layout"]["images"]]
    assert sources[0] == plain[0]["source"]  # the overview: by URL
    assert len(sources) == len(rasters) == 4
    for source, raster in zip(sources[1:], rasters[1:], strict=True):
        head, _, data = source.partition(",")
        assert head == "data:image/png;base64"
        png = base64.b64decode(data)
        assert len(png) <= INLINE_RASTER_BYTES
        np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(png))), raster.image)
