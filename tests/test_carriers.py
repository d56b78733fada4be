"""Frames that union only the combinations that can carry the boundary
(:mod:`bipcad.exact.select.carriers`): the same solids as the union of every kept combination,
and as manifold3d's Minkowski sum.

The left-out operands are checked independently: a covered operand's carrying
triangles lie inside another operand's convex hull (scipy's Delaunay, not the BIP's own
face planes), and each carrying triangle lies in a supporting plane of its operand.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from bipcad import Polyhedron, shapes
from bipcad.exact.select.carriers import carrying_normals, covered, planes_of
from bipcad.exact.exact_bip import ExactBIP
from bipcad.verify.reference import minkowski_manifold
from _solids import assert_closed_solid, assert_same_solid, scaled_spiky, spiky, star  # tests/_solids.py


def frame_without_carriers(exact, t):
    """The frame as it was before: the union of every kept combination."""
    kept, exact.carriers = exact.carriers, None
    try:
        return exact.solid(t)
    finally:
        exact.carriers = kept


@pytest.fixture(scope="module")
def stars():
    controls = [spiky(0, (10.0, -7.0, 4.0)), spiky(1, (14.0, -6.0, 5.5))]
    return controls, ExactBIP.build(controls)


@pytest.mark.parametrize("t", (0.3, 0.5, 0.8))
def test_star_frames_leave_operands_out_and_match_manifold3d(stars, t):
    """The union of the carrying operands (the frames from faces:
    tests/test_union_boundary.py)."""
    controls, exact = stars
    exact.face_union = False
    try:
        ours = exact.solid(t)
    finally:
        exact.face_union = True
    w = exact.weights(t)
    assert exact.carrying is not None
    no_face = sum(1 for c in exact.carrying if len(c) == 0)
    assert no_face > 0.1 * len(exact.bips)  # 116 of 566 on the bench's stars
    assert exact.last_frame_operands < len(exact.bips) - no_face  # some left out as covered, too
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)
    before = frame_without_carriers(exact, t)
    assert abs(ours.volume - before.volume) <= 1e-9 * before.volume


def test_covered_operands_lie_in_other_operands(stars):
    """Independently of the BIP's face planes: each carrying triangle of a left-out
    operand has its corners in the convex hull of some other operand's vertices."""
    _, exact = stars
    idx = [k for k, c in enumerate(exact.carrying) if len(c)]
    bips = [exact.bips[k] for k in idx]
    meshes = [b.frame_arrays(0.45) for b in bips]
    planes = [planes_of(b, v) for b, (v, _) in zip(bips, meshes)]
    inside = covered(meshes, planes, [exact.carrying[k] for k in idx], 1e-9)
    assert 0 < inside.sum() < len(idx)
    hulls = [Delaunay(v) for v, _ in meshes]
    rng = np.random.default_rng(3)
    for j in rng.choice(np.flatnonzero(inside), size=min(25, int(inside.sum())), replace=False):
        v, tri = meshes[j]
        for corners in v[tri[exact.carrying[idx[j]]]]:
            assert any(np.all(h.find_simplex(corners) >= 0) for k, h in enumerate(hulls) if k != j)


def test_the_builds_trial_stops_once_it_has_enough(stars):
    """The build's yes-or-no trial (a tenth of the operands inside others) may stop
    early: what it marks then is covered, and there are enough of them."""
    _, exact = stars
    idx = [k for k, c in enumerate(exact.carrying) if len(c)]
    bips = [exact.bips[k] for k in idx]
    meshes = [b.frame_arrays(0.45) for b in bips]
    planes = [planes_of(b, v) for b, (v, _) in zip(bips, meshes)]
    tris = [exact.carrying[k] for k in idx]
    full = covered(meshes, planes, tris, 1e-9)
    for need in (1, int(np.ceil(0.1 * len(idx))), int(full.sum()), int(full.sum()) + 1):
        early = covered(meshes, planes, tris, 1e-9, need)
        assert not np.any(early & ~full)  # only operands that are covered
        assert (early.sum() >= need) == (full.sum() >= need)  # the same decision


def test_carrying_triangles_lie_in_supporting_planes_of_their_normals(stars):
    _, exact = stars
    starts, index = carrying_normals(exact.selection, [len(p) for p in exact.pieces])
    dirs = exact.selection.directions
    for c in range(0, len(exact.bips), 7):
        v, tri = exact.bips[c].frame_arrays(0.6)
        lin = 1e-9 * float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        n = dirs[index[starts[c]:starts[c + 1]]]
        for k in exact.carrying[c]:
            a, b, d = v[tri[k]]
            normal = np.cross(b - a, d - a)
            normal /= np.linalg.norm(normal)
            assert np.max(n @ normal) > 1 - 1e-6  # the triangle faces one of the normals that kept it
            assert np.max(v @ normal) - a @ normal < lin  # and its operand lies below it


def test_the_build_decides_whether_frames_test_operands_inside_others(stars):
    _, exact = stars
    assert exact._cover == {(0, 1)}  # 72 of the 450 star operands lie inside others
    tori = ExactBIP.build([shapes.torus(2.0, 0.75, 8, 6, center=(4, 3, 5)),
                           shapes.torus(1.5, 0.5, 8, 6, center=(10, 4, 7))])
    assert all(len(c) for c in tori.carrying) and len(tori.bips) >= 64
    assert tori._cover == set()  # none of the 64 does: the frames skip the test
    assert tori.solid(0.5).is_watertight and tori.last_frame_operands == 64


@pytest.mark.parametrize("basis,degree", [("linear", None), ("bspline", 2)])
def test_bspline_frames_inside_a_span_leave_operands_out_and_match_manifold3d(basis, degree):
    """A B-spline's frames inside a knot span union the carrying combinations of that
    span's controls; at a knot (a weight reaches zero) every combination as before."""
    controls = [spiky(0, (10.0, -7.0, 4.0)), spiky(1, (14.0, -6.0, 5.5)),
                shapes.octahedron(1.0, center=(3, 4, -2)), shapes.box((1.0, 2.0, 1.0), center=(-5, 1, 2))]
    exact = ExactBIP.build(controls, basis, degree=degree)
    assert exact.carriers is not None and len(exact.carriers) >= 2 and exact.carrying is None
    lo, hi = exact.domain
    for t in (lo + 0.13 * (hi - lo), lo + 0.61 * (hi - lo), lo + 0.92 * (hi - lo)):
        w = exact.weights(t)
        live = np.flatnonzero(w > 0)
        ours = exact.solid(t)
        ref = minkowski_manifold([controls[i] for i in live], w[live])
        assert_same_solid(ours, ref, controls, w)
        used = exact.last_frame_operands
        before = frame_without_carriers(exact, t)
        assert abs(ours.volume - before.volume) <= 1e-9 * before.volume
        if 0 in live and 1 in live:  # the stars' span: many combinations with no carrying face
            assert used < exact.last_frame_operands


def test_every_kept_combination_has_its_normals():
    """Each kept combination was kept by at least one normal: the lists cover them all."""
    controls = [spiky(2, (3.0, 1.0, -2.0)), star(5, 1.5, 0.7, 0.8, (5, 1, 2))]
    exact = ExactBIP.build(controls)
    starts, index = carrying_normals(exact.selection, [len(p) for p in exact.pieces])
    assert len(starts) == len(exact.bips) + 1
    assert np.all(np.diff(starts) > 0)
    assert np.all((index >= 0) & (index < len(exact.selection.directions)))


@pytest.mark.parametrize("make", [
    lambda: [shapes.torus(2.0, 0.75, 8, 6, center=(4, 3, 5)), shapes.torus(1.5, 0.5, 8, 6, center=(10, 4, 7))],
    lambda: [star(7, 2.0, 1.0, 0.5, (20, 0, 0)), star(5, 1.5, 0.7, 0.8, (25, 1, 2))],
    lambda: [spiky(4, (-8.0, 2.0, 1.0)), shapes.torus(1.5, 0.5, 8, 6, center=(-3, 1, 2))],
], ids=["tori", "star-prisms", "star-torus"])
def test_other_pairs_match_manifold3d(make):
    controls = make()
    exact = ExactBIP.build(controls, extrusions=False)  # the star prisms' union of solids, not their 2D sum
    assert exact.carriers is not None
    for t in (0.35, 0.65):
        w = exact.weights(t)
        ours = exact.solid(t)
        assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


@settings(max_examples=6)
@given(seeds=st.tuples(st.integers(0, 10_000), st.integers(0, 10_000)),
       offset=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50)),
       scale=st.floats(0.2, 20.0), t=st.floats(0.05, 0.95))
def test_frames_are_those_of_every_kept_combination(seeds, offset, scale, t):
    """Random star pairs, scaled and placed away from the origin: leaving out the
    combinations that cannot carry the boundary changes nothing."""
    a = scaled_spiky(seeds[0], scale, offset)
    b = scaled_spiky(seeds[1], scale, np.add(offset, (4.0 * scale, scale, scale)))
    exact = ExactBIP.build([a, b])
    ours = exact.solid(t)
    assert_closed_solid(ours)
    before = frame_without_carriers(exact, t)
    assert abs(ours.volume - before.volume) <= 1e-9 * before.volume
    assert np.allclose(ours.bounds, before.bounds, rtol=0, atol=1e-9 * scale * 10)
