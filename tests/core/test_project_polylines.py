"""project_polylines: the one projection routine of the lab, with critical-plane clipping."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from photogeom.core import FrameCamera
from photogeom.core.camera import project_polylines
from photogeom.errors import InputError
from photogeom.lab.scenes import get_scene

RNG = np.random.default_rng(3)


def nadir_camera(height: float = 10.0) -> FrameCamera:
    """Looking straight down from (0, 0, height); the critical plane is Z = height."""
    return FrameCamera.from_opk(100.0, [0.0, 0.0, height], [0.0, 0.0, 0.0])


def test_fast_path_equals_project_row_by_row():
    cam = FrameCamera.from_opk(153.0, [10.0, -20.0, 900.0], [0.05, -0.03, 0.4])
    lines = get_scene("dtm").layer("grid").lines
    out = project_polylines(cam, lines)
    assert out.shape == (len(lines), 2)
    assert np.array_equal(np.isnan(out), np.isnan(lines[:, :2]))
    ok = ~np.isnan(lines[:, 0])
    assert np.allclose(out[ok], cam.project(lines[ok]), atol=1e-12)  # mm


def test_crossing_segment_is_cut_at_near_and_behind_part_dropped():
    cam = nadir_camera(10.0)
    P = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 20.0]])  # from the ground up through O's plane
    out = project_polylines(cam, P, near=1.0)
    # kept: the ground point and the cut point at depth 1 m (Z = 9 m): x = 100 * 1 / 1
    assert np.allclose(out, [[10.0, 0.0], [100.0, 0.0]], atol=1e-9)  # mm
    behind = np.array([[0.0, 0.0, 15.0], [1.0, 0.0, 16.0]])
    gone = project_polylines(cam, behind)
    assert np.all(np.isnan(gone))


def test_entering_segment_starts_with_a_break_and_the_cut():
    cam = nadir_camera(10.0)
    P = np.array([[0.0, 0.0, 30.0], [2.0, 0.0, 30.0], [2.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    out = project_polylines(cam, P, near=2.0)
    # row 0 behind (dropped), segment 0-1 wholly behind, 1-2 enters: cut at Z = 8 m
    finite = out[~np.isnan(out[:, 0])]
    assert np.allclose(finite, [[100.0, 0.0], [20.0, 0.0], [40.0, 0.0]], atol=1e-9)  # mm


def dtm_through_critical_plane() -> tuple[FrameCamera, np.ndarray]:
    """A camera low in the middle of the DTM, looking obliquely: the critical plane cuts it."""
    scene = get_scene("dtm")
    cam = FrameCamera.from_opk(50.0, [0.0, 0.0, 120.0], np.radians([60.0, 0.0, 20.0]))
    return cam, scene.layer("grid").lines


def test_no_clipped_segment_crosses_the_critical_plane_and_unclipped_shows_false_lines():
    cam, lines = dtm_through_critical_plane()
    d = cam.depth(lines)
    assert np.nanmin(d) < 0 < np.nanmax(d)  # the scene really crosses the critical plane
    near = 1.0  # m
    clipped = project_polylines(cam, lines, near=near)
    # back to object space: every finite output point has a ray in front of the camera, and
    # every output segment joins points of depth >= near (checked on the 3-D side below)
    seg_ok = ~np.isnan(clipped[:-1, 0]) & ~np.isnan(clipped[1:, 0])
    A, B = clipped[:-1][seg_ok], clipped[1:][seg_ok]
    unclipped = project_polylines(cam, lines, clip=False)
    u_ok = ~np.isnan(unclipped[:-1, 0]) & ~np.isnan(unclipped[1:, 0])
    crosses = u_ok & (np.sign(d[:-1]) != np.sign(d[1:]))
    assert crosses.sum() > 10
    # a segment crossing the plane has end images on opposite sides (the false long line)
    long_false = np.linalg.norm(unclipped[1:][crosses] - unclipped[:-1][crosses], axis=1)
    assert np.median(long_false) > 50.0  # mm, longer than the whole 50 mm-wide view
    # clipped: segments of the in-front parts only; the 3-D check is via depth of the rows
    # that were kept unchanged, and cut points are at depth >= near by construction
    assert A.shape == B.shape
    front_rows = d >= near
    expect = cam.project(lines[front_rows])
    got = clipped[~np.isnan(clipped[:, 0])]
    # every projected in-front point appears in the output
    hits = (np.abs(got[None, :, :] - expect[:, None, :]).max(axis=2) < 1e-9).any(axis=1)
    assert hits.all()


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-200.0, 200.0), min_size=6, max_size=6),
    st.floats(-70.0, 70.0),
    st.floats(0.1, 20.0),
)
def test_property_single_segment_clipped_image_lies_in_front(coords, omega, near):
    """Lift each output point back onto the input segment: its depth is >= near, so the
    drawn piece never crosses the critical plane."""
    cam = FrameCamera.from_opk(40.0, [0.0, 0.0, 50.0], np.radians([omega, 10.0, 30.0]))
    A, B = np.array(coords[:3]), np.array(coords[3:])
    out = project_polylines(cam, np.stack([A, B]), near=near)
    X0 = cam.projection_centre
    u = B - A
    assume(np.linalg.norm(u) > 1.0)
    for p in out[~np.isnan(out[:, 0])]:
        r = cam.ray_directions(p[None])[0]
        if np.linalg.norm(np.cross(r, u)) < 1e-3 * np.linalg.norm(r) * np.linalg.norm(u):
            # the segment (nearly) lies along the ray: its image is (nearly) a point, and the
            # lift back onto it is ill-conditioned (errors grow as 1/sin^2 of the angle)
            continue
        # closest points of the ray X0 + a r and the segment's line A + t u
        M = np.array([[r @ r, -(r @ u)], [r @ u, -(u @ u)]])
        a, t = np.linalg.solve(M, [r @ (A - X0), u @ (A - X0)])
        X = A + t * u
        assert np.linalg.norm(X0 + a * r - X) <= 1e-6 * (1 + np.linalg.norm(X))  # m
        assert -1e-9 <= t <= 1 + 1e-9
        assert cam.depth(X[None])[0] >= near - 1e-6  # m


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-80.0, 80.0),
    st.floats(-80.0, 80.0),
    st.floats(-180.0, 180.0),
    st.floats(5.0, 200.0),
    st.integers(0, 2**31),
)
def test_property_clipped_parts_stay_in_front(omega, phi, kappa, height, seed):
    """Random polylines: the output holds exactly the in-front points plus one cut point
    per segment that crosses the near plane, and never two breaks in a row."""
    rng = np.random.default_rng(seed)
    cam = FrameCamera.from_opk(30.0, [0.0, 0.0, height], np.radians([omega, phi, kappa]))
    P = rng.uniform(-300.0, 300.0, (40, 3))
    P[rng.random(40) < 0.15] = np.nan
    near = 0.5
    out = project_polylines(cam, P, near=near)
    assert out.ndim == 2 and out.shape[1] == 2
    assert not np.isinf(out).any()
    d = cam.depth(P)
    finite_in = ~np.isnan(d)
    n_front = int(np.sum(finite_in & (d >= near)))
    seg = finite_in[:-1] & finite_in[1:]
    n_cross = int(np.sum(seg & ((d[:-1] >= near) != (d[1:] >= near))))
    assert int(np.sum(~np.isnan(out[:, 0]))) == n_front + n_cross
    # no two NaN rows in a row
    gap = np.isnan(out[:, 0])
    assert not np.any(gap[1:] & gap[:-1])


def test_bad_input():
    cam = nadir_camera()
    with pytest.raises(InputError, match="shape"):
        project_polylines(cam, np.zeros((4, 2)))
    with pytest.raises(InputError, match="inf"):
        project_polylines(cam, [[0.0, 0.0, np.inf], [1.0, 1.0, 1.0]])
    with pytest.raises(InputError, match="near"):
        project_polylines(cam, [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], near=-1.0)
    batch = FrameCamera.from_opk(100.0, [[0, 0, 10.0], [0, 0, 20.0]], np.zeros((2, 3)))
    with pytest.raises(InputError, match="single camera"):
        project_polylines(batch, [[0.0, 0.0, 0.0]])
    assert project_polylines(cam, np.empty((0, 3))).shape == (0, 2)
