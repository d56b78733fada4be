"""The exact solid S(t) of non-convex controls (bipcad.decompose.convex, bipcad.exact.exact_bip).

What is shown here, with every control placed away from the origin:

* ``convex_pieces`` cuts an L-prism, a torus, a half-torus and a plate with a
  hole into convex pieces that tile the control exactly (volumes add up, the
  union is the control, the pieces do not overlap);
* ``ExactBIP.solid(t)`` is a closed, manifold solid equal to manifold3d's
  Minkowski sum (``bipcad.verify.reference.minkowski_manifold``: volume, sampled
  symmetric Hausdorff distance, topology) and has the support function
  ``sum_i w_i(t) h_{P_i}``; a few cases also against OpenSCAD's ``minkowski()``;
* at t = 0 and t = 1 the solid is exactly the end control's boundary (volume,
  extent, shells, genus, no interior walls);
* a decomposition given by the caller gives the same solid;
* ``solid(bip, t)`` on a convex BIP is ``bip.mesh(t)``, on a non-convex BIP it
  builds an ExactBIP once and keeps it;
* moving a control by d moves S(t) by w_i(t) d;
* an empty list as a control is refused.

Minkowski sums commute, so a reference chain may take the controls in another
order than the BIP: manifold3d's non-convex path is slow once the running sum is
non-convex, so the convex controls go first there (a reference run stays around
a second or less).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

import bipcad
from bipcad import BIP, InvalidParameter, shapes
from bipcad.decompose.convex import convex_pieces
from bipcad.core.manifold import from_manifold
from bipcad.verify.reference import minkowski_manifold, minkowski_openscad
from bipcad.exact.exact_bip import _EXACT_OF, ExactBIP, solid  # _EXACT_OF: the ExactBIPs solid() keeps per BIP
from bipcad.verify.checks import hausdorff, support_error

import manifold3d as m3d
from _solids import (SAMPLES, SUPPORT_TOL, assert_closed_solid, assert_same_solid, diagonal,  # tests/_solids.py
                     manifold_of, manifold_of_poly, torus_8x6)

T_MID = (0.3, 0.5, 0.8)


# ------------------------------------------------------------------ controls
def l_small():
    return shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5))


def half_torus():
    return shapes.half_torus(2.0, 0.75, 4, 6, center=(-6, 2, 1))


def plate():
    return shapes.plate_with_hole(3.0, 1.0, 0.5, center=(-6, 2, 1))


NONCONVEX = {
    "l-prism": l_small,
    "torus": torus_8x6,
    "half-torus": half_torus,
    "plate-with-hole": plate,
}

# name -> (controls, order of the reference chain)
CASES = {
    "L+L": (lambda: [shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)),
                     shapes.l_prism(3.0, 1.2, 0.8, center=(-6, 2, 1))], None),
    # the same as a union of solids: two extrusions along z otherwise take their 2D sum
    "L+L solids": (lambda: [shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)),
                            shapes.l_prism(3.0, 1.2, 0.8, center=(-6, 2, 1))], None),
    "torus+box": (lambda: [torus_8x6(), shapes.box((1.0, 2.0, 1.5), center=(-6, 2, 1))], None),
    "half-torus+sphere": (lambda: [shapes.half_torus(2.0, 0.75, 4, 6, center=(4, 3, 5)),
                                   shapes.uv_sphere(1.0, 8, 4, center=(-6, 2, 1))], None),
    "plate+octahedron": (lambda: [shapes.plate_with_hole(3.0, 1.0, 0.5, center=(4, 3, 5)),
                                  shapes.octahedron(1.0, center=(-6, 2, 1))], None),
    # four controls, one non-convex (the L, second); the reference takes the convex ones first
    "box+L+octahedron+cone": (lambda: [shapes.box((1.0, 1.0, 1.0), center=(4, 3, 5)),
                                       shapes.l_prism(2.0, 1.0, 1.0, center=(-6, 2, 1)),
                                       shapes.octahedron(0.8, center=(1, -4, 2)),
                                       shapes.cone(0.7, 1.2, 6, center=(2, 5, -3))], [0, 2, 3, 1]),
    # three controls, two non-convex
    "L+octahedron+plate": (lambda: [shapes.l_prism(1.5, 0.5, 0.7, center=(-6, 2, 1)),
                                    shapes.octahedron(0.8, center=(1, -4, 2)),
                                    shapes.plate_with_hole(2.0, 0.8, 0.4, center=(4, 3, 5))], [1, 0, 2]),
}

_built: dict = {}


def case(name):
    """(controls, reference order, ExactBIP), built once per test session."""
    if name not in _built:
        make, order = CASES[name]
        controls = make()
        _built[name] = (controls, order or list(range(len(controls))),
                        ExactBIP.build(controls, extrusions=not name.endswith(" solids")))
    return _built[name]


# ------------------------------------------------------------------ convex_pieces
@pytest.mark.parametrize("name", list(NONCONVEX))
def test_convex_pieces_tile_the_control(name):
    poly = NONCONVEX[name]()
    assert not poly.is_convex
    pieces = convex_pieces(poly)
    assert len(pieces) >= 2
    assert all(p.is_convex for p in pieces)
    assert all(p.volume > 0 for p in pieces)
    # the volumes add up to the control's
    total = sum(p.volume for p in pieces)
    assert math.isclose(total, poly.volume, rel_tol=1e-9), (total, poly.volume)
    # the union is the control
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in pieces], m3d.OpType.Add)
    assert union.status() == m3d.Error.NoError
    assert math.isclose(union.volume(), poly.volume, rel_tol=1e-9), (union.volume(), poly.volume)
    control = manifold_of_poly(poly)
    assert (control - union).volume() <= 1e-9 * poly.volume
    assert (union - control).volume() <= 1e-9 * poly.volume
    # no two pieces overlap: the sum of the volumes is the union's volume (and pairwise, no volume in common)
    assert math.isclose(total, union.volume(), rel_tol=1e-9)
    solids = [manifold_of_poly(p) for p in pieces]
    for i in range(len(solids)):
        for j in range(i + 1, len(solids)):
            assert (solids[i] ^ solids[j]).volume() <= 1e-9 * poly.volume, (i, j)
    # every piece lies in the control's bounding box
    lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
    for p in pieces:
        assert np.all(p.vertices >= lo - 1e-12) and np.all(p.vertices <= hi + 1e-12)


def test_convex_pieces_of_a_convex_control_is_itself():
    b = shapes.box((1.0, 2.0, 3.0), center=(4, 3, 5))
    pieces = convex_pieces(b)
    assert len(pieces) == 1 and pieces[0] is b


# manifold3d's split_by_plane gives the two halves of a cut slightly different
# coordinates (~1e-15) for the vertices they share; convex_pieces welds them, so
# neighbouring pieces meet exactly and their union has no walls between them.
def assert_same_boundary(mesh, poly):
    """The mesh is the boundary of the polyhedron: same volume, same genus, one shell per
    shell of it, and no triangle away from its surface (no interior walls)."""
    m, ref = manifold_of(mesh), manifold_of_poly(poly)
    assert math.isclose(m.volume(), ref.volume(), rel_tol=1e-9)
    assert len(m.decompose()) == len(ref.decompose())
    assert m.genus() == ref.genus()
    target = poly.to_trimesh()
    _, dist, _ = trimesh.proximity.closest_point(target, mesh.triangles_center)
    assert dist.max() <= 1e-9 * diagonal(target), f"{(dist > 1e-9).sum()} triangles inside the solid"


@pytest.mark.parametrize("name", list(NONCONVEX))
def test_convex_pieces_meet_exactly(name):
    poly = NONCONVEX[name]()
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in convex_pieces(poly)], m3d.OpType.Add)
    assert_same_boundary(trimesh.Trimesh(*from_manifold(union), process=False), poly)


# Far from the origin (CAD coordinates in the thousands): these placements used to make
# convex_pieces give up or leave interior walls, before it cut about the part's own
# centre and measured volumes about a point of the mesh.
FAR = [
    pytest.param(lambda c: shapes.torus(2.0, 0.75, 8, 6, center=c), (1000.0, 1000.0, 1000.0), id="torus-1e3"),
    pytest.param(lambda c: shapes.half_torus(2.0, 0.75, 4, 6, center=c), (0.0, 0.0, 1e4), id="half-torus-z1e4"),
    pytest.param(lambda c: shapes.plate_with_hole(3.0, 1.0, 0.5, center=c), (3000.0, -2000.0, 1000.0), id="plate-3e3"),
    # BipcadError: could not split a piece into convex parts
    pytest.param(lambda c: shapes.torus(2.0, 0.75, 8, 6, center=c), (5000.0, 5000.0, 5000.0), id="torus-5e3"),
    pytest.param(lambda c: shapes.half_torus(2.0, 0.75, 4, 6, center=c), (3000.0, -2000.0, 1000.0),
                 id="half-torus-3e3"),
    # InvalidPolyhedron: neighbouring facets are coplanar ... all the way round a band (of a piece)
    pytest.param(lambda c: shapes.l_prism(2.0, 1.0, 1.0, center=c), (1e4, 0.0, 0.0), id="l-prism-x1e4"),
    # 8 pieces, but their union keeps interior walls (Hausdorff to the torus about 0.26)
    pytest.param(lambda c: shapes.torus(2.0, 0.75, 8, 6, center=c), (-190.896, -602.974, -818.494),
                 id="torus-walls"),
    # pieces 0 and 3 share a cut hexagon; their union used to keep a wall there
    # (31 vertices / 58 triangles against the control's 30 / 56, 0.15 off its surface)
    pytest.param(lambda c: shapes.half_torus(2.0, 0.75, 4, 6, center=c), (-6.9, -4.6, 7.6), id="half-torus-walls"),
]


@pytest.mark.parametrize("make,center", FAR)
def test_convex_pieces_far_from_the_origin(make, center):
    poly = make(center)
    pieces = convex_pieces(poly)
    assert all(p.is_convex for p in pieces)
    near = make(None)  # the same control at the origin
    assert len(pieces) == len(convex_pieces(near))
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in pieces], m3d.OpType.Add)
    mesh = trimesh.Trimesh(*from_manifold(union), process=False)
    # Polyhedron.volume loses digits this far out, so compare with the control at the origin
    assert math.isclose(union.volume(), near.volume, rel_tol=1e-6)
    control = manifold_of_poly(poly)
    assert len(union.decompose()) == 1 and union.genus() == control.genus()
    _, dist, _ = trimesh.proximity.closest_point(poly.to_trimesh(), mesh.triangles_center)
    assert dist.max() <= 1e-9 * diagonal(mesh) + 1e-12 * float(np.abs(poly.vertices).max())


# ------------------------------------------------------------------ against manifold3d
@pytest.mark.parametrize("t", T_MID)
@pytest.mark.parametrize("name", list(CASES))
def test_solid_matches_manifold3d(name, t):
    controls, order, exact = case(name)
    ours = exact.solid(t)
    w = exact.weights(t)
    assert np.all(w > 0) and math.isclose(w.sum(), 1.0)
    ref = minkowski_manifold([controls[i] for i in order], w[order])
    assert ref.is_watertight
    m = assert_same_solid(ours, ref, controls, w)
    assert m.genus() == manifold_of(ref).genus()
    assert exact.last_frame_seconds > 0


@pytest.mark.parametrize("name,t", [(n, t) for n in CASES for t in (0.0, 1.0)])
def test_solid_at_the_ends_has_the_end_controls_boundary(name, t):
    controls, _, exact = case(name)
    assert_same_boundary(exact.solid(t), controls[0] if t == 0.0 else controls[-1])


@pytest.mark.parametrize("t", (0.0, 1.0))
@pytest.mark.parametrize("name", list(CASES))
def test_solid_at_the_ends_is_the_end_control(name, t):
    controls, _, exact = case(name)
    end = controls[0] if t == 0.0 else controls[-1]
    ours = exact.solid(t)
    # manifold3d accepts it; whether it reads back the same solid is test_solid_at_the_ends_has_...
    assert_closed_solid(ours, round_trip=False)
    assert math.isclose(ours.volume, end.volume, rel_tol=1e-9), (ours.volume, end.volume)
    assert np.allclose(ours.bounds, [end.vertices.min(axis=0), end.vertices.max(axis=0)], rtol=0, atol=1e-12)
    assert support_error(ours.vertices, [end], [1.0]) <= SUPPORT_TOL * diagonal(ours)


def test_exactbip_structure():
    controls, _, exact = case("box+L+octahedron+cone")
    assert exact.n_controls == 4
    assert [len(p) for p in exact.pieces] == [1, 2, 1, 1]
    assert len(exact.bips) == len(exact.combinations) == 2
    assert all(b.exact for b in exact.bips)
    assert all(p.is_convex for ps in exact.pieces for p in ps)
    assert exact.build_seconds > 0
    w = exact.weights(0.4)
    assert np.allclose(w, bipcad.bernstein(0.4, 3))
    _, _, tb = case("torus+box")
    assert [len(p) for p in tb.pieces] == [8, 1]


@pytest.mark.parametrize("basis", ["linear", "bspline"])
def test_solid_with_a_bspline_basis(basis):
    """A piecewise (linear) or cubic B-spline basis: controls of weight zero drop out of the frame."""
    controls = [shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)), shapes.box((1.0, 2.0, 1.0), center=(-6, 2, 1)),
                shapes.octahedron(1.0, center=(1, -4, 2)), shapes.l_prism(1.0, 0.5, 0.5, center=(2, 5, -3))]
    exact = ExactBIP.build(controls, basis)
    for t in (0.2, 0.5, 0.9):
        w = exact.weights(t)
        assert math.isclose(w.sum(), 1.0)
        live = np.flatnonzero(w > 0)
        ref = minkowski_manifold([controls[i] for i in live], w[live])
        assert_same_solid(exact.solid(t), ref, controls, w)


# ------------------------------------------------------------------ against OpenSCAD
# minkowski_openscad draws the operands about their centres, 1024 times larger
# (OpenSCAD snaps to a 2^-20 grid), and reads OpenSCAD's binary STL (32-bit floats),
# so the reference is good to about 1e-7 of the model's size: the same 1e-6
# criteria apply, curved controls included.
OPENSCAD_CASES = {
    "L+L": lambda: [shapes.l_prism(1.0, 0.5, 0.5, center=(4, 3, 5)),
                    shapes.l_prism(1.5, 0.5, 0.7, center=(-6, 2, 1))],
    "plate+octahedron": lambda: [shapes.plate_with_hole(3.0, 1.0, 0.5, center=(4, 3, 5)),
                                 shapes.octahedron(1.0, center=(-6, 2, 1))],
    "half-torus+box": lambda: [shapes.half_torus(2.0, 0.75, 4, 6, center=(4, 3, 5)),
                               shapes.box((1.0, 1.0, 1.0), center=(-6, 2, 1))],
}


@pytest.mark.parametrize("t", T_MID)
@pytest.mark.parametrize("name", list(OPENSCAD_CASES))
def test_solid_matches_openscad(name, t):
    controls = OPENSCAD_CASES[name]()
    exact = ExactBIP.build(controls)
    w = exact.weights(t)
    ref = minkowski_openscad(controls, w, timeout=120)
    assert ref.is_watertight
    assert_same_solid(exact.solid(t), ref, controls, w)


# ------------------------------------------------------------------ user-supplied decomposition
@pytest.mark.parametrize("overlap", [False, True], ids=["tiling", "overlapping"])
def test_given_decomposition_gives_the_same_solid(overlap):
    c = np.array([4.0, 3.0, 5.0])
    lp = shapes.l_prism(2.0, 1.0, 1.0, center=c)  # [0,2]^2 minus [1,2]^2, depth 1, moved by c
    if overlap:  # two 2x1 bars overlapping in the corner cube
        parts = [shapes.box((2, 1, 1), center=c + (1.0, 0.5, 0.5)), shapes.box((1, 2, 1), center=c + (0.5, 1.0, 0.5))]
    else:
        parts = [shapes.box((2, 1, 1), center=c + (1.0, 0.5, 0.5)), shapes.box((1, 1, 1), center=c + (0.5, 1.5, 0.5))]
    other = shapes.torus(1.5, 0.5, 8, 6, center=(-6, 2, 1))
    given = ExactBIP.build([parts, other])
    derived = ExactBIP.build([lp, other])
    assert len(given.pieces[0]) == 2
    assert [len(p) for p in given.pieces][1] == [len(p) for p in derived.pieces][1]
    for t in (0.0,) + T_MID:
        a, b = given.solid(t), derived.solid(t)
        assert_closed_solid(a)
        assert math.isclose(a.volume, b.volume, rel_tol=1e-9), (t, a.volume, b.volume)
        assert hausdorff(a, b, samples=SAMPLES, seed=3) <= 1e-9 * diagonal(b)
    assert math.isclose(given.solid(0.0).volume, lp.volume, rel_tol=1e-9)


def test_given_decomposition_with_a_nonconvex_piece_is_decomposed_further():
    other = shapes.octahedron(1.0, center=(-6, 2, 1))
    lp = shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5))
    box = shapes.box((1, 1, 1), center=(5.5, 4.5, 5.5))  # the L's missing corner: L + it = a 2x2x1 block
    given = ExactBIP.build([[lp, box], other])
    assert all(p.is_convex for p in given.pieces[0])
    block = ExactBIP.build([shapes.box((2, 2, 1), center=(5, 4, 5.5)), other])
    for t in T_MID:
        a, b = given.solid(t), block.solid(t)
        assert_closed_solid(a)
        assert math.isclose(a.volume, b.volume, rel_tol=1e-9)
        assert hausdorff(a, b, samples=SAMPLES, seed=4) <= 1e-9 * diagonal(b)


# ------------------------------------------------------------------ solid(...)
def test_solid_of_a_convex_bip_is_its_mesh():
    controls = [shapes.box((2, 1, 1), center=(4, 3, 5)), shapes.uv_sphere(1.0, 8, 4, center=(-6, 2, 1)),
                shapes.octahedron(1.0, center=(1, -4, 2))]
    bip = BIP.build(controls)
    assert bip.exact
    for t in (0.0, 0.3, 0.5, 1.0):
        got, want = solid(bip, t), bip.mesh(t)
        assert np.array_equal(got.vertices, want.vertices)
        assert np.array_equal(got.faces, want.faces)
    assert _EXACT_OF.get(bip) is None  # nothing built for a convex BIP


def test_solid_of_a_nonconvex_bip_builds_once_and_matches_exactbip():
    controls = [shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)), shapes.torus(1.5, 0.5, 8, 6, center=(-6, 2, 1))]
    bip = BIP.build(controls)
    assert not bip.exact
    assert _EXACT_OF.get(bip) is None
    first = solid(bip, 0.3)
    cached = _EXACT_OF[bip]
    assert isinstance(cached, ExactBIP)
    second = solid(bip, 0.5)
    assert _EXACT_OF[bip] is cached
    solid(bip, 0.8)
    assert _EXACT_OF[bip] is cached
    reference = ExactBIP.build(controls)
    for t, got in ((0.3, first), (0.5, second)):
        want = reference.solid(t)
        assert_closed_solid(got)
        assert math.isclose(got.volume, want.volume, rel_tol=1e-12)
        assert hausdorff(got, want, samples=SAMPLES, seed=5) <= 1e-12 * diagonal(want)
    # and it is the exact S(t), not the AGREL surface
    w = reference.weights(0.5)
    assert_same_solid(second, minkowski_manifold(controls, w), controls, w)


def test_solid_of_controls_and_of_an_exactbip():
    controls, _, exact = case("plate+octahedron")
    a = solid(controls, 0.5)
    b = solid(exact, 0.5)
    assert_closed_solid(a)
    assert math.isclose(a.volume, b.volume, rel_tol=1e-12)
    assert np.allclose(a.bounds, b.bounds, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ translation
@pytest.mark.parametrize("name", ["torus+box", "box+L+octahedron+cone"])
def test_moving_a_control_moves_the_solid_by_its_weight(name):
    controls, _, exact = case(name)
    d = np.array([1.25, -2.5, 0.75])
    for i in range(len(controls)):
        moved = list(controls)
        moved[i] = controls[i].translated(d)
        shifted = ExactBIP.build(moved)
        for t in T_MID:
            a, b = exact.solid(t), shifted.solid(t)
            wi = exact.weights(t)[i]
            assert np.allclose(b.bounds, a.bounds + wi * d, rtol=0, atol=1e-9), (i, t)
            assert math.isclose(a.volume, b.volume, rel_tol=1e-9)
            assert hausdorff(b, a.copy().apply_translation(wi * d), samples=200, seed=6) <= 1e-9 * diagonal(a)


# ------------------------------------------------------------------ bad input
def test_empty_list_as_a_control_is_refused():
    good = shapes.box((1, 1, 1), center=(4, 3, 5))
    with pytest.raises(InvalidParameter, match="empty"):
        ExactBIP.build([good, []])
    with pytest.raises(InvalidParameter, match="empty"):
        ExactBIP.build([(), good])
    with pytest.raises(InvalidParameter):
        solid([good, []], 0.5)
    with pytest.raises(InvalidParameter):
        ExactBIP.build([])
