"""Polygon-mirror laser scanner: the reflection is on the facet hit, the law of reflection,
deflection twice the rotation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from photogeom.errors import InputError
from photogeom.remote_sensing.laser import PolygonMirror, beam_to_ground, hit_mirror, reflect

SOURCE = np.array([-0.5, -0.05])  # metres, left of the mirror, a little below its axis
BEAM = np.array([1.0, 0.0])  # horizontal, towards the mirror


def _inside_polygon(mirror: PolygonMirror, rotation: np.ndarray, point: np.ndarray) -> bool:
    # Independent check: the point lies on the boundary segment between two consecutive
    # vertices (distance to the segment ~ 0) and no vertex lies beyond it.
    V = mirror.vertices(rotation)
    a, b = V, np.roll(V, -1, axis=0)
    t = np.clip(np.sum((point - a) * (b - a), axis=1) / np.sum((b - a) ** 2, axis=1), 0, 1)
    dist = np.linalg.norm(a + t[:, None] * (b - a) - point, axis=1)
    return bool(dist.min() < 1e-12)


@settings(max_examples=300, deadline=None)
@given(
    facets=st.integers(3, 20),
    rotation=st.floats(-10.0, 10.0),
    offset=st.floats(-0.099, 0.099),
    angle=st.floats(-0.3, 0.3),
)
def test_reflection_lies_on_the_facet_hit(
    facets: int, rotation: float, offset: float, angle: float
) -> None:
    mirror = PolygonMirror(facets, 0.1)
    beam = np.array([np.cos(angle), np.sin(angle)])
    source = np.array([-0.5, offset])
    h = hit_mirror(mirror, rotation, source, beam)
    # Whether the beam line passes within the circumcircle decides (nearly) about a hit.
    closest = abs(beam[0] * source[1] - beam[1] * source[0])  # distance of centre to line
    if closest < mirror.apothem:
        assert bool(h.hit)
    if not h.hit:
        return
    assert 0 <= int(h.facet) < facets
    assert -1e-9 <= float(h.position) <= 1 + 1e-9  # on the active facet, ends included
    # The point is on the facet's line and on the polygon's boundary.
    assert float(h.normal @ h.point) == pytest.approx(mirror.apothem, abs=1e-12)
    assert _inside_polygon(mirror, np.asarray(rotation), h.point)
    # It is the first point of the polygon along the beam: the source side is outside.
    before = h.point - 1e-6 * beam
    assert np.any(mirror.normals(rotation) @ before > mirror.apothem)
    # Law of reflection: incidence = reflection, in the plane, reflected beam unit.
    cos_i = -float(beam @ h.normal)
    cos_r = float(h.reflected @ h.normal)
    assert cos_i == pytest.approx(cos_r, abs=1e-12)
    assert cos_i > 0  # the beam meets the reflecting side
    assert float(np.linalg.norm(h.reflected)) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("facets", [3, 4, 6, 8, 12, 20])
def test_deflection_is_twice_the_rotation(facets: int) -> None:
    mirror = PolygonMirror(facets, 0.1)
    # Beam aimed at the centre: at rotation theta0 the middle of facet k0 faces it.
    source = np.array([-0.5, 0.0])
    steps = np.linspace(-0.4, 0.4, 9) * mirror.facet_angle / 2  # stay on one facet
    theta0 = 1.5 * np.pi  # facet 0's normal then points along -y, towards the source
    h = hit_mirror(mirror, theta0 + steps, source, BEAM)
    assert h.hit.all() and np.all(h.facet == h.facet[0])
    angles = np.unwrap(np.arctan2(h.reflected[:, 1], h.reflected[:, 0]))
    np.testing.assert_allclose(angles - angles[4], 2 * steps, atol=1e-12)  # radians
    # Mid-facet, normal incidence: the beam goes straight back.
    np.testing.assert_allclose(h.reflected[4], -BEAM, atol=1e-12)


def test_scan_sweeps_and_jumps_back_at_the_next_facet() -> None:
    mirror = PolygonMirror(6, 0.1)
    theta = np.linspace(0.0, 2 * mirror.facet_angle, 241)
    h = hit_mirror(mirror, theta, SOURCE, BEAM)
    ground, ok = beam_to_ground(h, -2.0)
    assert h.hit.all()
    assert len(np.unique(h.facet)) >= 2
    # The facet changes exactly where the beam passes a vertex.
    change = np.flatnonzero(np.diff(h.facet) != 0)
    assert len(change) >= 2
    for k in change:
        # one side at an end of the old facet, the other at the far end of the new one
        assert abs(h.position[k] - h.position[k + 1]) > 0.9
    # Where the reflected beam goes down, the ground point moves one way within a facet.
    y = ground[:, 0]
    for f in np.unique(h.facet):
        sel = ok & (h.facet == f)
        if sel.sum() > 3:
            d = np.diff(y[sel])
            assert np.all(d > 0) or np.all(d < 0)


def test_reflect_matches_formula() -> None:
    n = np.array([0.0, 1.0])
    np.testing.assert_allclose(reflect([1.0, -1.0], n), [1.0, 1.0])


def test_bad_input() -> None:
    with pytest.raises(InputError, match="facets"):
        PolygonMirror(2, 0.1)
    with pytest.raises(InputError, match="facets"):
        PolygonMirror(21, 0.1)
    with pytest.raises(InputError, match="radius"):
        PolygonMirror(6, 0.0)
    with pytest.raises(InputError, match="inside"):
        hit_mirror(PolygonMirror(6, 0.1), 0.0, [0.0, 0.0], BEAM)
    with pytest.raises(InputError, match="zero"):
        hit_mirror(PolygonMirror(6, 0.1), 0.0, SOURCE, [0.0, 0.0])
