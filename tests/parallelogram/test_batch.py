"""Batches of orient_parallelogram: leading dimensions, per-row statuses, and the good rows
of a batch equal to the single results."""

from __future__ import annotations

import numpy as np
import pytest

from pg_cases import random_cases
from photogeom import DegenerateConfigurationError, orient_parallelogram

PP = np.array([640.0, 480.0])  # principal point, pixels


def _outputs(res):
    """Every numeric output of a result, by name."""
    out = {
        "distances": res.distances,
        "model_points": res.model_points,
        "width_height_ratio": res.width_height_ratio,
        "angle_deg": res.angle_deg,
        "focal_length": res.focal_length,
    }
    if res.rectangularity is not None:
        out |= {f"rect.{k}": v for k, v in res.rectangularity.items() if k != "alpha"}
    for part in ("exterior_orientation", "relative_orientation"):
        d = getattr(res, part)
        out |= {f"{part}.{k}": v for k, v in (d or {}).items()}
    out |= {f"covariance.{k}": v for k, v in res.covariance.items()}
    if res.second_solution is not None:
        out |= {f"second.{k}": v for k, v in res.second_solution.items() if v is not None}
    return out


TRAILING = {
    "distances": (4,),
    "model_points": (4, 3),
    "exterior_orientation.rotation_matrix": (3, 3),
    "exterior_orientation.projection_centre": (3,),
    "exterior_orientation.omega_phi_kappa_deg": (3,),
}


@pytest.mark.parametrize("refine", [False, True])
def test_leading_dimensions_of_a_3_5_batch(refine):
    rng = np.random.default_rng(104)
    case = random_cases(rng, 15, rectangle=True)
    xy = (case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)).reshape(3, 5, 4, 2)
    c = case.focal_length.reshape(3, 5)
    obj = case.object_points.reshape(3, 5, 4, 3)
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.3, "refine": refine}
    res = orient_parallelogram(xy, focal_length=c, object_points=obj, **kw)
    flat = orient_parallelogram(
        xy.reshape(15, 4, 2), focal_length=c.ravel(), object_points=obj.reshape(15, 4, 3), **kw
    )
    assert res.shape == (3, 5) and res.status.shape == (3, 5) and res.warnings.shape == (3, 5)
    assert np.all(res.status == "ok") and res.message.shape == (3, 5)
    outs, flats = _outputs(res), _outputs(flat)
    assert set(outs) == set(flats)
    if refine:
        assert {"covariance.angle_deg", "covariance.projection_centre"} <= set(outs)
    for name, a in outs.items():
        trailing = TRAILING.get(name, flats[name].shape[1:])
        assert a.shape == (3, 5, *trailing), name
        np.testing.assert_array_equal(a.reshape(flats[name].shape), flats[name], err_msg=name)
    for i, j in ((0, 0), (1, 3), (2, 4)):
        one = orient_parallelogram(xy[i, j], focal_length=c[i, j], object_points=obj[i, j], **kw)
        for name, a in _outputs(one).items():
            assert a.shape == outs[name].shape[2:], name
            np.testing.assert_allclose(a, outs[name][i, j], rtol=1e-12, atol=1e-12, err_msg=name)
        assert _same_json(res.to_json((i, j)), one.to_json())


def _same_json(a, b, tol=1e-12):
    """Equal JSON trees, numbers to ``tol`` (relative and absolute)."""
    if isinstance(a, dict):
        return set(a) == set(b) and all(_same_json(a[k], b[k], tol) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same_json(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= tol * max(1.0, abs(a), abs(b))
    return a == b


@pytest.mark.parametrize("refine", [False, True])
def test_batch_with_bad_rows_gives_statuses_and_good_rows_equal_single_results(refine):
    rng = np.random.default_rng(105)
    case = random_cases(rng, 15, rectangle=True)
    xy = case.photo_points + rng.normal(0.0, 0.3, case.photo_points.shape)
    c = case.focal_length.copy()
    obj = case.object_points.copy()
    xy[2, 1, 0] = np.inf  # invalid input
    xy[6] = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]  # three corners on one line
    xy[9] = xy[9, [0, 2, 1, 3]]  # self-intersecting
    obj[12, 2:] = np.nan  # six object coordinates: the datum is not fixed
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.3, "refine": refine}
    res = orient_parallelogram(
        xy.reshape(3, 5, 4, 2),
        focal_length=c.reshape(3, 5),
        object_points=obj.reshape(3, 5, 4, 3),
        errors="status",
        **kw,
    )
    status = res.status.ravel()
    message = res.message.ravel()
    bad = {
        2: ("invalid_input", "NaN or inf"),
        6: ("degenerate", "one line"),
        9: ("degenerate", "self-intersecting"),
        12: ("degenerate", "only 6"),
    }
    for k, (st, text) in bad.items():
        assert status[k] == st, (k, status[k], message[k])
        assert text in message[k], (k, message[k])
    good = [k for k in range(15) if k not in bad]
    assert all(status[k] == "ok" and message[k] == "" for k in good)
    outs = {name: a.reshape(15, *a.shape[2:]) for name, a in _outputs(res).items()}
    for k in bad:
        assert np.isnan(outs["exterior_orientation.projection_centre"][k]).all()
        if k != 12:  # step 1 of row 12 is fine; only its step 2 failed
            assert np.isnan(res.focal_length.ravel()[k]) and np.isnan(outs["distances"][k]).all()
    for k in good:
        one = orient_parallelogram(xy[k], focal_length=c[k], object_points=obj[k], **kw)
        for name, a in _outputs(one).items():
            np.testing.assert_allclose(a, outs[name][k], rtol=1e-12, atol=1e-12, err_msg=name)


def test_absurd_coordinates_give_the_package_error_and_no_warning():
    # pytest turns warnings into errors: an overflow inside the check would fail this test
    with pytest.raises(DegenerateConfigurationError, match="one line"):
        orient_parallelogram(
            [[-1e300, -5.0], [1e300, -5.0], [10.0, 5.0], [-10.0, 5.0]],
            frame="photo",
            focal_length=1000.0,
        )


def test_warnings_given_to_many_rows_at_once_read_as_row_by_row():
    """RowWarnings.add_rows keeps one text per row as given, and the result's array reads
    as if every text had been appended row by row: in order, repeats dropped, rows that
    had warnings already keeping theirs first."""
    from photogeom.parallelogram._batch import RowWarnings, warning_texts

    def by_rows(events, n):
        rows = [[] for _ in range(n)]
        for where, texts in events:
            for r, t in zip(where, texts, strict=True):
                rows[r].append(t)
        return [tuple(dict.fromkeys(r)) for r in rows]

    rng = np.random.default_rng(8)
    n = 200
    bulk_rows = np.sort(rng.choice(n, 60, replace=False))
    bulk_texts = [f"rejected {r}" for r in bulk_rows]
    for before in ([], [([3, int(bulk_rows[0])], ["first", "first too"])]):
        w = RowWarnings()
        events = [*before]
        for where, texts in before:
            for r, t in zip(where, texts, strict=True):
                w[r].append(t)
        w.add_rows(bulk_rows, bulk_texts)
        events.append((bulk_rows.tolist(), bulk_texts))
        assert bool(w.bulk) == (not before)  # kept at once only when no row had any yet
        later = [int(bulk_rows[1]), int(bulk_rows[1]), 7]
        later_texts = ["later", bulk_texts[1], "later"]  # a repeat of its bulk text
        for r, t in zip(later, later_texts, strict=True):
            w[r].append(t)
        events.append((later, later_texts))
        w[150]  # a row looked up without a warning: still none
        assert warning_texts(n, w).tolist() == by_rows(events, n)
    few = RowWarnings()
    few.add_rows(np.array([1, 2]), ["a", "b"])  # a few rows: row by row
    assert not few.bulk and few[2] == ["b"]


def test_rejected_rectangles_of_a_batch_warn_as_each_alone():
    """The warning of eq. (20)'s rejection, given to the rejected rows of a batch at once,
    is the one each row gets alone (its own p-value)."""
    rng = np.random.default_rng(9)
    case = random_cases(rng, 300, rectangle=True)
    xy = case.photo_points + rng.normal(0.0, 2.0, case.photo_points.shape)
    kw = {"frame": "photo", "shape": "rectangle", "sigma": 0.5, "refine": False}
    res = orient_parallelogram(xy, focal_length=case.focal_length, **kw)
    rejected = ~np.asarray(res.rectangularity["accepted"])
    assert 20 < rejected.sum() < 290
    for i in range(len(xy)):
        alone = orient_parallelogram(xy[i], focal_length=case.focal_length[i], **kw)
        assert res.warnings[i] == alone.warnings[()]
        assert bool(rejected[i]) == any("rectangularity rejected" in t for t in res.warnings[i])
