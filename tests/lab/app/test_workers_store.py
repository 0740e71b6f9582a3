"""The store the lab's processes share (``_store.SharedFiles``) and the photo store on top
of it: atomic writes, least recently used out first, keys that cannot leave the
directory, and a photo put by one process decoded again by another."""

from __future__ import annotations

import base64
import io
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from photogeom.lab.app._photo_sources import _PhotoStore, decode_upload
from photogeom.lab.app._store import SharedFiles


def test_files_are_kept_and_the_least_recently_used_go_first(tmp_path):
    store = SharedFiles(tmp_path, max_bytes=30)
    for key in ("a", "b", "c"):
        store.put(key, key.encode() * 10)
        time.sleep(0.01)  # distinct modification times
    assert store.nbytes == 30
    assert store.get("a") == b"a" * 10  # now the most recently used
    time.sleep(0.01)
    store.put("d", b"d" * 10)
    assert store.get("b") is None  # the oldest unread went
    assert {store.get(k) is not None for k in ("a", "c", "d")} == {True}
    store.put("huge", b"x" * 100)  # the newest is kept even when larger than the bound
    assert store.get("huge") == b"x" * 100 and store.nbytes == 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["huge.item"]  # no temporary left


@pytest.mark.parametrize("key", ["../x", "a/b", "", "x" * 65, "é", None, 3, ".."])
def test_keys_cannot_name_a_file_elsewhere(tmp_path, key):
    store = SharedFiles(tmp_path / "store")
    assert store.get(key) is None
    if isinstance(key, str):
        with pytest.raises(ValueError, match="not a key of the store"):
            store.put(key, b"data")
    assert list((tmp_path / "store").iterdir()) == []


def test_a_write_is_atomic_for_readers_in_other_processes(tmp_path):
    """A reader in another process polls while this one rewrites the key with files of
    two kinds: it sees one whole file or the other, never a mixture or a part."""
    store = SharedFiles(tmp_path)
    one, two = b"1" * 200_000, b"2" * 300_000
    store.put("k", one)
    reader = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from photogeom.lab.app._store import SharedFiles\n"
            f"store = SharedFiles({str(tmp_path)!r})\n"
            "seen = set()\n"
            "end = time.monotonic() + 2.0\n"
            "while time.monotonic() < end:\n"
            "    data = store.get('k')\n"
            "    seen.add((len(data), data[:1], data[-1:], len(set(data))))\n"
            "print(sorted(seen))\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    end = time.monotonic() + 2.5
    while time.monotonic() < end:
        store.put("k", two)
        store.put("k", one)
    out, _ = reader.communicate(timeout=60)
    assert out.strip() in (
        "[(200000, b'1', b'1', 1)]",
        "[(200000, b'1', b'1', 1), (300000, b'2', b'2', 1)]",
        "[(300000, b'2', b'2', 1)]",
    ), out


def upload_url(image: Image.Image, fmt: str, **save: object) -> str:
    buf = io.BytesIO()
    image.save(buf, fmt, **save)
    mime = "image/png" if fmt == "PNG" else "image/jpeg"
    return f"data:{mime};base64," + base64.b64encode(buf.getvalue()).decode()


def gradient(size: tuple[int, int]) -> Image.Image:
    w, h = size
    pixels = np.add.outer(np.arange(h) * 3, np.arange(w) * 2).astype(np.uint8)
    return Image.fromarray(np.dstack([pixels, 255 - pixels, pixels // 3]))


def test_a_photo_put_by_one_store_is_found_by_another_on_the_same_directory(tmp_path):
    """As in two worker processes: the second store never saw the upload."""
    exif = Image.Exif()
    exif[0x0112] = 6  # orientation: turned 90 degrees (served as a PNG of the turned pixels)
    uploads = [
        decode_upload(upload_url(gradient((64, 40)), "PNG"), "flat.png"),
        decode_upload(upload_url(gradient((64, 40)), "JPEG", exif=exif), "turned.jpg"),
        decode_upload(upload_url(gradient((48, 32)), "JPEG", quality=90), "plain.jpg"),
    ]
    assert uploads[1].size == (40, 64)
    writer, reader = _PhotoStore(), _PhotoStore()
    writer.share(tmp_path)
    reader.share(tmp_path)
    for photo in uploads:
        writer.put(photo)
        again = reader.get(photo.key)
        assert again is not None and again is not photo
        assert (again.name, again.mimetype, again.data) == (photo.name, photo.mimetype, photo.data)
        assert (again.focal_length, again.principal_point) == (None, photo.principal_point)
        np.testing.assert_array_equal(again.image, photo.image)
        assert reader.get(photo.key) is again  # then held in memory
    alone = _PhotoStore()  # no shared directory: this process's uploads only
    assert alone.get(uploads[0].key) is None
    assert reader.get("0123456789abcdef") is None


def test_an_unreadable_file_in_the_directory_is_a_missing_photo(tmp_path):
    writer, reader = _PhotoStore(), _PhotoStore()
    writer.share(tmp_path)
    reader.share(tmp_path)
    photo = decode_upload(upload_url(gradient((32, 32)), "PNG"), "x.png")
    writer.put(photo)
    path = Path(tmp_path) / f"{photo.key}.item"
    path.write_bytes(path.read_bytes()[:60])  # cut short, as by a full disk
    assert reader.get(photo.key) is None
    os.unlink(path)
    assert reader.get(photo.key) is None
