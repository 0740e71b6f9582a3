"""The sheets' speed-ups give the pictures of the plain computation.

Sheets keep what a moving view does not change (``viewing.model_key``, small LRU caches),
the parallelogram sheet's stated covariance starts its refinement at the true solution,
and a few loops became array operations: each is checked here against the computation
it replaces.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from photogeom.lab.drawing import Drawing
from photogeom.lab.sheets import _parallelogram_model as pm
from photogeom.lab.sheets import _parallelogram_photo as photo
from photogeom.lab.sheets import get_sheet, pushbroom, pushbroom_events, stereo_pair
from photogeom.lab.sheets.viewing import VIEW_NAMES, model_key
from photogeom.parallelogram import orient_parallelogram


def _arrays(drawing: Drawing) -> list[tuple[str, np.ndarray]]:
    """Every item's points of a drawing, with the panel key and item name."""
    out = []
    for panel in drawing.panels:
        for item in panel.items:
            points = getattr(item, "points", None)
            if points is not None:
                out.append((f"{panel.key}/{getattr(item, 'name', '')}", np.asarray(points)))
    return out


def _same(a: Drawing, b: Drawing) -> None:
    left, right = _arrays(a), _arrays(b)
    assert [name for name, _ in left] == [name for name, _ in right]
    for (name, x), (_, y) in zip(left, right, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=name)
    rows_a = [getattr(i, "rows", None) for p in a.panels for i in p.items]
    rows_b = [getattr(i, "rows", None) for p in b.panels for i in p.items]
    assert rows_a == rows_b
    assert a.caption == b.caption


def test_model_key_ignores_the_view_and_only_the_view():
    params = get_sheet("pushbroom").resolve()
    moved = {**params, "view_kappa": 75.0, "view_omega": -60.0, "clip": False}
    assert model_key(params) == model_key(moved)
    assert model_key(params) != model_key({**params, "time": 2.0})
    assert {"view_kappa", "view_distance", "clip", "anaglyph", "eye_base"} <= VIEW_NAMES
    assert "time" not in VIEW_NAMES and "scene" not in VIEW_NAMES


@pytest.mark.parametrize(
    ("name", "caches"),
    [
        ("stereo_pair", (stereo_pair._restitute, stereo_pair._coloured_points)),
        ("pushbroom", (pushbroom._model,)),
        ("pushbroom_events", (pushbroom_events._model,)),
    ],
)
def test_a_moving_view_draws_what_a_fresh_computation_draws(name, caches):
    sheet = get_sheet(name)
    first = {"view_kappa": 10.0}
    second = {"view_kappa": 55.0, "view_omega": -40.0}
    if name == "pushbroom_events":
        first["restitution"] = second["restitution"] = True
    sheet.draw(first)  # fills the caches
    kept = sheet.draw(second)  # the model from the cache, the view new
    for cache in caches:
        cache.cache_clear()
    if name == "stereo_pair":
        stereo_pair._readout.cache_clear()
    fresh = sheet.draw(second)
    _same(kept, fresh)
    moved = dict(_arrays(kept))
    before = dict(_arrays(sheet.draw(first)))
    assert any(  # the view did move: the overview differs
        name.startswith("overview/") and not np.array_equal(moved[name], before[name], True)
        for name in moved
        if name in before and moved[name].shape == before[name].shape
    )


def test_cached_arrays_are_read_only():
    rec = stereo_pair.restitute(20, (0.0, 0.001, 0.0))
    assert rec is stereo_pair.restitute(20, (0.0, 0.001, 0.0))
    for field in dataclasses.fields(rec):
        with pytest.raises(ValueError, match="read-only"):
            getattr(rec, field.name)[...] = 0
    model = pushbroom._model(model_key(get_sheet("pushbroom").resolve()))
    with pytest.raises(ValueError, match="read-only"):
        model.res.points[0, 0] = 0.0


def _geometries(count: int, seed: int) -> list[dict[str, float]]:
    """Random configurations of the parallelogram sheet, tilt >= 2 degrees."""
    rng = np.random.default_rng(seed)
    base = get_sheet("parallelogram").resolve()
    out = []
    while len(out) < count:
        p = {
            **base,
            "pg_width": float(rng.uniform(0.5, 50.0)),
            "pg_height": float(rng.uniform(0.5, 50.0)),
            "pg_angle": float(rng.choice([90.0, rng.uniform(30.0, 150.0)])),
            "cam_focal": float(np.exp(rng.uniform(np.log(200.0), np.log(8000.0)))),
            "cam_distance": float(np.exp(rng.uniform(np.log(5.0), np.log(500.0)))),
            "cam_tilt": float(rng.uniform(2.0, 80.0)),
            "cam_azimuth": float(rng.uniform(-180.0, 180.0)),
            "cam_roll": float(rng.uniform(-180.0, 180.0)),
        }
        try:
            pm.scene_from_params(p)
        except Exception:
            continue
        out.append(p)
    return out


def test_stated_covariance_from_the_truth_equals_the_whole_solution():
    """The refinement started at the true solution states the covariance that
    orient_parallelogram (direct solution, then the same refinement) states."""
    errors = []
    for p in _geometries(25, seed=3):
        scene = pm.scene_from_params(p)
        source = "rectangle" if scene.rectangle else "ratio"
        quick = pm._refined_from_truth(scene, source)
        whole = orient_parallelogram(
            scene.photo,
            frame="photo",
            object_points=scene.corners,
            sigma=1.0,
            refine=True,
            **pm._problem(scene, source),
        )
        assert quick is not None
        cov = np.asarray(whole.covariance["projection_centre"])
        sd = float(np.sqrt(whole.covariance["focal_length"]))
        errors.append(np.abs(quick[0] - cov).max() / np.abs(cov).max())
        errors.append(abs(quick[1] - sd) / sd)
    assert max(errors) < 1e-4  # the whole solution stops its iterations near the truth
    assert float(np.median(errors)) < 1e-8


def test_stated_covariance_keeps_the_library_refusal_at_a_vertical_axis():
    p = {**get_sheet("parallelogram").resolve(), "cam_tilt": 0.0}
    key = tuple(float(p[k]) for k in pm.GEOMETRY_KEYS)
    cov, sd, why = pm._stated(key, "rectangle")
    assert cov is None and sd is None
    assert "cannot be estimated" in why


def test_label_spots_count_the_covered_points_like_a_test_per_box():
    rng = np.random.default_rng(1)
    for trial in range(50):
        box = (
            float(rng.uniform(-900, -700)),
            float(rng.uniform(700, 900)),
            float(rng.uniform(-700, -500)),
            float(rng.uniform(500, 700)),
        )
        obstacles = rng.uniform(-1000, 1000, size=(int(rng.integers(0, 2000)), 2))
        texts = ["V1 at (123.4, 567.8)"] if trial % 2 else ["V2 at", "(1.0, 2.0)"]
        _, boxes, _, score = photo._spots(texts, (0.0, 0.0), obstacles, box)
        pad = photo._LINE_H * (box[3] - box[2]) / 3
        ox, oy = obstacles[None, :, 0], obstacles[None, :, 1]
        inside = (
            (ox > boxes[:, :1] - pad)
            & (ox < boxes[:, 1:2] + pad)
            & (oy > boxes[:, 2:3] - pad)
            & (oy < boxes[:, 3:4] + pad)
        )
        np.testing.assert_array_equal(score[:, 0], np.count_nonzero(inside, axis=1))


def test_sampled_segments_are_each_segments_linspace():
    rng = np.random.default_rng(2)
    for _ in range(100):
        m = int(rng.integers(0, 30))
        a = rng.normal(size=(m, 2)) * rng.uniform(1, 3000)
        b = a + rng.normal(size=(m, 2)) * rng.uniform(0.1, 3000)
        step = float(rng.uniform(1, 50))
        loop = [np.empty((0, 2))]
        for p, q in zip(a, b, strict=True):
            n = max(2, int(np.linalg.norm(q - p) / step) + 1)
            loop.append(p + np.linspace(0.0, 1.0, n)[:, None] * (q - p))
        np.testing.assert_array_equal(photo._sampled_segments(a, b, step), np.concatenate(loop))


def test_kept_view_projections_are_the_fresh_projections():
    """The overview keeps the view camera's images of the layers that stayed
    (viewing._ProjectionStore): frames drawn with it equal frames drawn without it."""
    from photogeom.lab.sheets import cameras, viewing

    sheet = get_sheet("cameras")
    frames = [{"cam1_omega": 2.0 * k, "cam2_kappa": -3.0 * k, "clip": k != 2} for k in range(4)]
    kept = [sheet.draw(f) for f in frames]  # each frame finds the last one's layers
    assert len(viewing._PROJECTIONS) > 0
    fresh = []
    for f in frames:
        viewing._PROJECTIONS.clear()
        cameras._camera_lines.cache_clear()
        cameras._overlap.cache_clear()
        fresh.append(sheet.draw(f))
    for a, b in zip(kept, fresh, strict=True):
        _same(a, b)


def test_the_projection_store_keeps_only_read_only_arrays_and_stays_bounded():
    from photogeom.core.camera import project_polylines
    from photogeom.lab.sheets.viewing import _ProjectionStore, view_camera

    params = get_sheet("perspective").resolve()
    cam = view_camera(params, size=100.0)  # read-only arrays, one object while the view stays
    other = view_camera({**params, "view_kappa": 41.0}, size=100.0)
    rng = np.random.default_rng(4)
    store = _ProjectionStore(capacity=3, max_bytes=3_000)
    writeable = 10.0 * rng.normal(size=(50, 3))
    store.put(cam, writeable, True, project_polylines(cam, writeable))
    assert len(store) == 0 and store.get(cam, writeable, True) is None  # it could change
    view = writeable[:10]
    view.setflags(write=False)  # read-only, but a view of memory that can change
    store.put(cam, view, True, project_polylines(cam, view))
    assert len(store) == 0
    frozen = 10.0 * rng.normal(size=(10, 3))
    frozen.setflags(write=False)
    whole = project_polylines(cam, np.concatenate([frozen, frozen]))
    kept = store.put(cam, frozen, True, whole[:10])  # a piece of a larger projection
    assert kept.base is None and store.nbytes == kept.nbytes == 160  # its own bytes only
    store.clear()
    lines = []
    for _ in range(6):
        a = 10.0 * rng.normal(size=(40, 3))
        a.setflags(write=False)
        lines.append(a)
        image = store.put(cam, a, True, project_polylines(cam, a))
        assert store.get(cam, a, True) is image and not image.flags.writeable
        assert len(store) <= 3 and store.nbytes <= 3_000  # 40 x 2 floats: 640 bytes each
    assert store.get(cam, lines[0], True) is None  # the least recently used went first
    assert store.get(cam, lines[-1], False) is None  # not clipped: another image
    assert store.get(other, lines[-1], True) is None  # another camera
    store.clear()
    assert len(store) == 0 and store.nbytes == 0


def test_overview_layers_projected_together_equal_each_projected_alone():
    """The overview projects the layers it has not kept in one call
    (viewing._project_together), or each alone when one crosses the critical plane."""
    from photogeom.core.camera import project_polylines
    from photogeom.lab.drawing import Style
    from photogeom.lab.sheets.viewing import _items, view_camera

    cam = view_camera(get_sheet("perspective").resolve(), size=100.0)
    rng = np.random.default_rng(5)
    line, dots = Style(color="#000000"), Style(color="#000000", marker="circle", width=0.0)
    front = [10.0 * rng.normal(size=(n, 3)) for n in (30, 1, 12)]
    front[0][7] = np.nan  # a break
    behind = np.array([[0.0, 0.0, 0.0], cam.projection_centre + 50 * cam.rotation_matrix[:, 2]])
    for layers in (
        [(front[0], line, "a"), (front[1], dots, "b"), (front[2], line, "c")],
        [(front[0], line, "a"), (behind, line, "d"), (front[1], dots, "b")],
    ):
        for clip in (True, False):
            got = _items(cam, layers, clip)
            for (image, _, name), (lines, style, _) in zip(got, layers, strict=True):
                if style.marker:
                    want = cam.project(lines)
                else:
                    want = project_polylines(cam, lines, clip=clip)
                np.testing.assert_allclose(image, want, rtol=1e-14, atol=1e-12, err_msg=name)
            if clip and len(layers) == 3 and layers[1][2] == "d":
                assert np.isfinite(got[1][0]).all() and len(got[1][0]) == 2  # cut at the plane


def test_steady_ranges_frame_what_they_widen_and_step_now_and_then():
    from photogeom.lab.drawing import steady_range

    rng = np.random.default_rng(6)
    for _ in range(200):
        lo = rng.uniform(-1e4, 1e4)
        hi = lo + 10.0 ** rng.uniform(-3, 5)
        a, b = steady_range(lo, hi)
        assert a <= lo and hi <= b  # frames what it widens
        assert b - a <= 1.5 * (hi - lo) + 1e-9 * abs(lo)  # by at most 2 steps < 0.25 span
    # a strip sliding by 0.5 % of its span a frame: the range changes now and then
    ranges = [steady_range(100.0 + 5.0 * k, 1100.0 + 5.0 * k) for k in range(100)]
    changes = sum(r != s for r, s in itertools.pairwise(ranges))
    assert 0 < changes <= 10
    assert steady_range(1.0, 1.0) == (1.0, 1.0) and steady_range(0.0, np.nan)[0] == 0.0


def test_texts_read_once_read_as_before_and_refusals_stay():
    """Sheet.resolve keeps the values of parameter texts (a frame's URL repeats all but
    the held one): the same values as a fresh reading, refusals every time, bounded."""
    from photogeom.errors import InputError
    from photogeom.lab.sheets import base

    sheet = get_sheet("cameras")
    texts = {"cam1_omega": "-0", "cam1_c": "153.5", "clip": "off", "scene": "box"}
    first, again = sheet.resolve(texts), sheet.resolve(texts)
    fresh = {n: sheet.parameter(n).coerce(t) for n, t in texts.items()}
    for name, value in fresh.items():
        assert first[name] == again[name] == value
        assert type(first[name]) is type(again[name]) is type(value)
    assert math.copysign(1.0, again["cam1_omega"]) == 1.0  # -0 reads as 0
    for _ in range(2):
        with pytest.raises(InputError, match="cam1_c"):
            sheet.resolve({"cam1_c": "1e9"})
    for k in range(base._READ_TEXTS_BOUND + 10):
        sheet.resolve({"cam1_x0": f"{k}.5"})
    assert len(sheet._read_texts) <= base._READ_TEXTS_BOUND
