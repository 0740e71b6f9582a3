"""The frames a lab process has drawn lately, by sheet and values, with their ETags.

A frame is a pure function of its sheet and the sheet's values (the URL holds the whole
state, the sheets' noise is seeded), so a frame asked for again is answered from
:class:`FrameCache` instead of being drawn again: a class following the teacher's
screen, or a student going back and forth over the same values, costs one drawing per
frame and process. The cache is bounded by the bytes of the payloads it holds (least
recently used out first), and a frame being drawn is drawn once: other requests for it
wait for that drawing instead of starting their own (at most :data:`WAIT_SECONDS`).

Each payload carries a strong ETag (a digest of its bytes), so that a browser or a
reverse proxy that keeps frames can ask again with ``If-None-Match`` and get a
``304 Not Modified`` without the body.

Examples
--------
>>> from photogeom.lab.app._frame_cache import FrameCache
>>> cache = FrameCache(max_bytes=10)
>>> sheet = object()
>>> frame = cache.get_or_draw(sheet, (("kappa", 4.0),), lambda: b"12345678")
>>> frame.body, frame.etag == cache.get_or_draw(sheet, (("kappa", 4.0),), lambda: b"?").etag
(b'12345678', True)
>>> _ = cache.get_or_draw(sheet, (("kappa", 5.0),), lambda: b"1234")  # 12 bytes: 4.0 goes
>>> cache.hits, cache.misses, len(cache), cache.nbytes
(1, 2, 1, 4)
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass

__all__ = ["FRAME_CACHE_BYTES", "WAIT_SECONDS", "Frame", "FrameCache", "etag_of"]

#: The most payload bytes one process keeps (a cameras frame is about 45 kB).
FRAME_CACHE_BYTES = 64 * 2**20
#: Seconds a request waits for another request's drawing of the same frame before it
#: draws the frame itself.
WAIT_SECONDS = 10.0


def etag_of(body: bytes) -> str:
    """A strong ETag of ``body``: a quoted digest of its bytes (SHA-256, cut to 128 bits:
    twice as fast as BLAKE2b where the processor has SHA instructions, as this machine's).

    Examples
    --------
    >>> from photogeom.lab.app._frame_cache import etag_of
    >>> etag_of(b"{}")
    '"44136fa355b3678a1146ad16f7e8649e"'
    """
    return '"' + hashlib.sha256(body).hexdigest()[:32] + '"'


@dataclass(frozen=True)
class Frame:
    """A payload and its ETag; ``sheet`` is the sheet object that drew it (held, so
    that a key made from ``id(sheet)`` cannot name another sheet while it is cached)."""

    sheet: object
    body: bytes
    etag: str


class FrameCache:
    """Payloads by (sheet, values), bounded by ``max_bytes``, thread-safe (see the module).

    Parameters
    ----------
    max_bytes : int
        The most payload bytes kept; 0 keeps nothing (every frame is drawn).

    Attributes
    ----------
    hits, misses : int
        Frames answered from the cache, and frames drawn.
    waiting : int
        Requests waiting now for another request's drawing of their frame.
    """

    def __init__(self, max_bytes: int = FRAME_CACHE_BYTES) -> None:
        self.max_bytes = int(max_bytes)
        self.hits = 0
        self.misses = 0
        self.nbytes = 0
        self.waiting = 0
        self._frames: OrderedDict[Hashable, Frame] = OrderedDict()
        self._drawing: dict[Hashable, threading.Event] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._frames)

    def resize(self, max_bytes: int) -> None:
        """Bound the cache to ``max_bytes`` from now on (0: keep nothing), evicting the
        oldest frames down to it (``photogeom lab --frame-cache MB``)."""
        if max_bytes < 0:
            raise ValueError(f"a cache cannot hold a negative number of bytes: {max_bytes}")
        with self._lock:
            self.max_bytes = int(max_bytes)
            self._evict()

    def clear(self) -> None:
        """Forget every frame (the counters stay)."""
        with self._lock:
            self._frames.clear()
            self.nbytes = 0

    def get_or_draw(self, sheet: object, values: Hashable, draw: Callable[[], bytes]) -> Frame:
        """The frame of ``sheet`` at ``values``: the cached one, or ``draw()``'s (kept).

        ``values`` must name the frame wholly (every parameter, in the sheet's order).
        An exception of ``draw`` reaches the caller and nothing is kept; a request that
        was waiting for that drawing then draws itself (and meets the same error).
        """
        key = (id(sheet), values)
        done: threading.Event | None = None
        while True:
            with self._lock:
                frame = self._frames.get(key)
                if frame is not None and frame.sheet is sheet:
                    self._frames.move_to_end(key)
                    self.hits += 1
                    return frame
                waiting = self._drawing.get(key)
                if waiting is None:
                    done = self._drawing[key] = threading.Event()
                    break
                self.waiting += 1
            drawn = waiting.wait(WAIT_SECONDS)
            with self._lock:
                self.waiting -= 1
            if not drawn:
                break  # the other drawing is stuck: draw without it
        try:
            body = draw()
            frame = Frame(sheet, body, etag_of(body))
            with self._lock:  # kept before the waiters wake, so that they find it
                self.misses += 1
                self._keep(key, frame)
        finally:
            if done is not None:
                with self._lock:
                    self._drawing.pop(key, None)
                done.set()
        return frame

    def _keep(self, key: Hashable, frame: Frame) -> None:
        """Store an exact copy of ``frame`` (the lock held), then evict the oldest down to
        the bound; a frame the cache cannot hold is not copied.

        The copy: orjson's bytes keep the capacity its writer grew to (often several
        times the payload), which a cache of many frames would hold too.
        """
        if len(frame.body) > self.max_bytes:
            return
        frame = Frame(frame.sheet, bytes(memoryview(frame.body)), frame.etag)
        old = self._frames.pop(key, None)
        if old is not None:
            self.nbytes -= len(old.body)
        self._frames[key] = frame
        self.nbytes += len(frame.body)
        self._evict()

    def _evict(self) -> None:
        while self.nbytes > self.max_bytes:
            _, gone = self._frames.popitem(last=False)
            self.nbytes -= len(gone.body)
