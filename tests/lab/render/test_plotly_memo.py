"""What the renderer keeps per polyline (render._plotly_memo): frozen arrays are known by
identity, anything that can still change is looked at again, and the payload is the same
whichever way a polyline was found."""

from __future__ import annotations

import numpy as np

from photogeom.lab.render import _plotly_memo
from photogeom.lab.render._plotly_memo import FrozenMemo, SimplifiedStore, extent, is_frozen
from photogeom.lab.render.plotly import frame_payload
from photogeom.lab.render.simplify import simplify_polyline
from photogeom.lab.sheets import get_sheet


def wavy(n: int = 600, phase: float = 0.0) -> np.ndarray:
    t = np.linspace(0.0, 6.0, n)
    return np.column_stack([t, np.sin(3 * t + phase)])


def test_only_arrays_that_cannot_change_are_frozen() -> None:
    owned = wavy()
    assert not is_frozen(owned)
    owned.setflags(write=False)
    assert is_frozen(owned) and is_frozen(owned[::2])  # a view of a frozen array
    base = wavy()
    view = base[:]
    view.setflags(write=False)
    assert not is_frozen(view)  # its base can still write into it
    assert not is_frozen([1.0, 2.0])


def test_a_frozen_polyline_is_simplified_once_and_others_each_time(monkeypatch) -> None:
    calls = []
    real = _plotly_memo.simplify_polyline
    monkeypatch.setattr(
        _plotly_memo, "simplify_polyline", lambda p, t: calls.append(1) or real(p, t)
    )
    store, tol = SimplifiedStore(), (0.01, 0.01)
    frozen = wavy()
    frozen.setflags(write=False)
    first = store.get(frozen, tol)
    assert store.get(frozen, tol) is first and len(calls) == 1
    assert np.array_equal(first, simplify_polyline(frozen, tol))
    # a writeable array changed in place between frames: simplified again, not stale
    moving = wavy(phase=0.5)
    before = store.get(moving, tol)
    moving[:] = wavy(phase=1.0)
    after = store.get(moving, tol)
    assert len(calls) == 3
    assert np.array_equal(after, simplify_polyline(wavy(phase=1.0), tol))
    assert not np.array_equal(before, after)
    # another tolerance is another answer
    assert len(store.get(frozen, (0.1, 0.1))) < len(first)


def test_extents_skip_gaps_and_are_kept_for_frozen_arrays() -> None:
    points = np.array([[1.0, np.nan], [np.nan, np.nan], [-2.0, 5.0], [4.0, 3.0]])
    low, high = extent(points)
    assert low.tolist() == [-2.0, 3.0] and high.tolist() == [4.0, 5.0]
    assert extent(np.full((3, 2), np.nan)) is None
    points.setflags(write=False)
    assert extent(points)[0] is extent(points)[0]
    shared = extent(points)  # handed to every later frame: nobody may change it
    assert not shared[0].flags.writeable and not shared[1].flags.writeable


def test_the_memo_is_bounded_and_holds_what_it_keys() -> None:
    memo = FrozenMemo(capacity=3)
    arrays = [np.full(2, float(k)) for k in range(5)]
    for k, a in enumerate(arrays):
        a.setflags(write=False)
        memo.put(a, "k", k)
    assert [memo.get(a, "k") for a in arrays] == [None, None, 2, 3, 4]
    assert memo.get(arrays[4], "other") is None


def test_a_frame_is_the_same_bytes_with_or_without_what_was_kept(monkeypatch) -> None:
    """Frames are a function of their values: any worker, warm or cold, sends the same."""
    sheet = get_sheet("cameras")
    warm = [frame_payload(sheet.draw({"cam1_omega": w})) for w in (1.0, 2.0, 1.0)]
    monkeypatch.setattr(_plotly_memo, "SIMPLIFIED", SimplifiedStore())
    monkeypatch.setattr(_plotly_memo, "EXTENTS", FrozenMemo())
    from photogeom.lab.render import _plotly_traces

    monkeypatch.setattr(_plotly_traces, "SIMPLIFIED", _plotly_memo.SIMPLIFIED)
    cold = frame_payload(sheet.draw({"cam1_omega": 1.0}))
    assert warm[0] == warm[2] == cold


def test_a_writable_lines_lean_form_is_not_kept_and_a_frozen_ones_is() -> None:
    # a writable line is drawn afresh each frame: its lean form is worked out each time
    # (kept, it could never be met again and would push the frozen lines' entries out)
    from photogeom.lab.render._plotly_memo import LEAN, lean_polyline

    steps = np.column_stack([np.arange(41.0), np.arange(41.0) % 2])
    parts = [np.vstack([steps[k : k + 2], [np.nan, np.nan]]) for k in range(40)]
    parts[7] = np.array([[3.0, 3.0], [3.0, 3.0], [np.nan, np.nan]])  # a speck
    line = np.concatenate(parts)[:-1]  # 40 parts: specks looked for
    before = len(LEAN._values)
    for _ in range(5):
        out = lean_polyline(line.copy(), (0.01, 0.01), 0.2)
        assert len(out) == len(line) - 3 and not out.flags.writeable  # the speck left out
    assert len(LEAN._values) == before
    frozen = line.copy()
    frozen.setflags(write=False)
    lean = lean_polyline(frozen, (0.01, 0.01), 0.2)
    np.testing.assert_array_equal(lean, out)
    assert lean_polyline(frozen, (0.01, 0.01), 0.2) is lean  # kept
