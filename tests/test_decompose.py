"""Fewer, larger convex pieces (bipcad.decompose.convex): merging and star-shaped cones.

What is shown here:

* every decomposition tiles its control exactly: the pieces are convex, their
  volumes add up to the control's (1e-9), their manifold3d union is the control
  (both differences 1e-9 of its volume) and has the volume of their sum, so no
  two pieces overlap;
* the merged decomposition (and with ``star=True``, the cones of a star-shaped
  control where they are fewer; with ``crossings=True``, cuts chosen by the reflex
  edges they cross too) never has more pieces than the cuts alone (the
  decomposition before merging, ``merge=False``), and has at most the counts
  measured when this was written (regression bounds); merging the cuts changes
  their total volume by rounding only;
* a star-shaped control's cones from one kernel point tile it and use only its
  own vertices and that point;
* ``merge_convex`` merges two halves of a box and refuses the two boxes of an L;
* the result is deterministic, and the same far from the origin.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bipcad import shapes
from bipcad.decompose.convex import convex_pieces
from bipcad.decompose.merge import merge_convex
from bipcad.decompose.star import star_pieces
from _solids import corpus_part, manifold_of_poly, spiky, star

import manifold3d as m3d

# name -> (control, the most pieces allowed by the cuts (star=False, crossings=False,
# merged), with star=True (cones where they are fewer) and with crossings=True (cuts chosen
# by the reflex edges they cross too, merged)): the counts measured when this was written;
# the cuts as they were before (no merging) gave the count in the comment
CASES = {
    "spiky0": (lambda: spiky(0, (4, 3, 5)), 61, 42, 47),  # 70
    "spiky1": (lambda: spiky(1, (-6, 2, 1)), 50, 40, 39),  # 54
    "spiky0-320": (lambda: spiky(0, (4, 3, 5), 2), 334, 168, 263),  # 385
    "star7": (lambda: star(7, 2.0, 1.0, 0.5, (4, 3, 5)), 7, 7, 7),  # 8
    "star5": (lambda: star(5, 1.5, 0.7, 0.8, (-6, 2, 1)), 5, 5, 5),  # 6
    "l-prism": (lambda: shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)), 2, 2, 2),  # 2
    "torus16x12": (lambda: shapes.torus(2.0, 0.75, 16, 12, center=(4, 3, 5)), 16, 16, 16),  # 16
    "7_8ths_cube": (lambda: corpus_part("meshes/trimesh/7_8ths_cube.stl"), 5, 5, 5),  # 5
    "tube": (lambda: corpus_part("meshes/trimesh/tube.obj"), 14, 14, 14),  # 15
    "example003": (lambda: corpus_part("scad/example003.scad"), 36, 36, 36),  # 52
    "example002": (lambda: corpus_part("scad/example002.scad"), 20, 20, 20),  # 22
}
CORPUS = ("7_8ths_cube", "tube", "example003", "example002")


def assert_tiles(pieces, poly, rel=1e-9):
    """Convex pieces with disjoint interiors whose union is the control."""
    assert all(p.is_convex and p.volume > 0 for p in pieces)
    total = sum(p.volume for p in pieces)
    assert math.isclose(total, poly.volume, rel_tol=rel), (total, poly.volume)
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in pieces], m3d.OpType.Add)
    assert union.status() == m3d.Error.NoError
    control = manifold_of_poly(poly)
    assert (control - union).volume() <= rel * poly.volume
    assert (union - control).volume() <= rel * poly.volume
    # the sum of the volumes is the union's: no volume is counted twice
    assert math.isclose(total, union.volume(), rel_tol=rel), (total, union.volume())


@pytest.mark.parametrize("mode", ["cuts", "star", "crossings"])
@pytest.mark.parametrize("name", list(CASES))
def test_merged_pieces_tile_the_control_and_are_fewer(name, mode):
    make, *most = CASES[name]
    poly = make()
    stats = {}
    pieces = convex_pieces(poly, stats=stats, star=mode == "star", crossings=mode == "crossings")
    cuts = convex_pieces(poly, merge=False, crossings=mode == "crossings")
    # the corpus parts' cuts snap vertices within 1e-9 of the diagonal onto their planes
    # (and a float32 STL's faces are planar to its precision only): their volumes agree to
    # 1e-6 with the control, and merging changes them by no more than rounding
    assert_tiles(pieces, poly, rel=1e-6 if name in CORPUS else 1e-9)
    total, before = sum(p.volume for p in pieces), sum(p.volume for p in cuts)
    if stats["method"] == "cuts":
        assert math.isclose(total, before, rel_tol=1e-12), (total, before)
    assert len(pieces) <= len(cuts), (len(pieces), len(cuts))
    bound = most[["cuts", "star", "crossings"].index(mode)]
    assert len(pieces) <= bound, (len(pieces), bound)
    assert stats["pieces"] == len(pieces) and stats["method"] in (("cuts", "star") if mode == "star" else ("cuts",))


def test_star_cones_tile_with_the_controls_own_vertices():
    poly = spiky(0, (4, 3, 5))
    stats = {}
    cones = star_pieces(poly, stats)
    assert cones is not None and len(cones) == len(poly.triangles) == stats["cones"]
    assert_tiles(cones, poly)
    # every vertex of a cone is one of the control's, or the one apex they all share
    apex = [set(map(tuple, c.vertices)) - set(map(tuple, poly.vertices)) for c in cones]
    assert all(len(a) == 1 for a in apex) and len(set.union(*apex)) == 1
    merged = convex_pieces(poly, star=True)
    assert len(merged) < len(convex_pieces(poly, star=False))
    # the merged cones still meet at one point (the apex, as convex_pieces computed it)
    shared = set.intersection(*(set(map(tuple, p.vertices)) for p in merged))
    assert len(shared) == 1


def test_no_cones_for_a_solid_that_is_not_star_shaped():
    assert star_pieces(shapes.torus(2.0, 0.75, 8, 6, center=(4, 3, 5)), {}) is None
    assert star_pieces(corpus_part("meshes/prusaslicer/cube_with_hole.obj"), {}) is None


def _halves(poly, normal, offset):
    from bipcad.decompose.cuts import piece_of, split
    from bipcad.core.manifold import from_manifold, to_manifold

    out = [piece_of(*from_manifold(h), poly) for h in split(to_manifold(poly.vertices, poly.triangles),
                                                                 normal, offset)]
    return out


def test_merge_convex_joins_two_halves_and_keeps_an_l_apart():
    box = shapes.box((2.0, 1.0, 1.0), center=(4, 3, 5))
    halves = _halves(box, (1.0, 0.0, 0.0), 4.3)
    assert len(halves) == 2
    stats = {}
    (whole,) = merge_convex(halves, box, stats)
    assert stats["merges"] == 1 and whole.is_convex and len(whole.face_loops) == 6
    assert math.isclose(whole.volume, box.volume, rel_tol=1e-12)
    ell = shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5))
    parts = convex_pieces(ell, merge=False)
    assert len(parts) == 2
    stats = {}
    assert len(merge_convex(parts, ell, stats)) == 2 and stats["merges"] == 0 and stats["merge_tests"] == 1


@pytest.mark.parametrize("star_shaped", [False, True], ids=["cuts", "star"])
def test_decomposition_is_deterministic(star_shaped):
    poly = spiky(3, (4, 3, 5))
    a, b = convex_pieces(poly, star=star_shaped), convex_pieces(poly, star=star_shaped)
    assert len(a) == len(b)
    assert all(np.array_equal(p.vertices, q.vertices) and np.array_equal(p.triangles, q.triangles)
               for p, q in zip(a, b))


@pytest.mark.parametrize("star_shaped", [False, True], ids=["cuts", "star"])
def test_star_far_from_the_origin(star_shaped):
    near = spiky(0, (0.0, 0.0, 0.0))
    far = spiky(0, (1000.0, -2000.0, 3000.0))
    pieces = convex_pieces(far, star=star_shaped)
    assert len(pieces) == len(convex_pieces(near, star=star_shaped))
    assert all(p.is_convex for p in pieces)
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in pieces], m3d.OpType.Add)
    # Polyhedron.volume loses digits this far out: compare with the control at the origin
    assert math.isclose(union.volume(), near.volume, rel_tol=1e-9)
    assert math.isclose(sum(p.volume for p in pieces), near.volume, rel_tol=1e-6)


def test_a_pinched_piece_is_hulled_only_within_the_tolerance():
    """Two cubes touching along an edge do not clean into one solid; their hull is
    far from them (half its volume is gap), so it is not taken for the piece."""
    from bipcad.core.manifold import from_manifold, to_manifold
    from bipcad.decompose.piece import tolerance_hull

    a, b = shapes.box((1, 1, 1)), shapes.box((1, 1, 1), center=(1.0, 1.0, 0.0))
    v = np.concatenate([a.vertices, b.vertices])
    t = np.concatenate([a.triangles, b.triangles + len(a.vertices)])
    solid = to_manifold(v, t)
    assert tolerance_hull(solid, *from_manifold(solid), a) is None
    # one cube, for a control: the same test takes a convex piece's hull
    one = to_manifold(a.vertices, a.triangles)
    hull = tolerance_hull(one, *from_manifold(one), a)
    assert hull is not None and math.isclose(hull.volume, 1.0, rel_tol=1e-12)


def test_a_cut_along_a_face_leaves_no_flap_behind():
    """A tube standing on a wide foot, cut at the foot's top: the upper side is the tube
    alone (manifold3d's split_by_plane kept both sides of the foot's top with it, a
    flap of no thickness that no later cut takes away)."""
    from bipcad.core.manifold import from_manifold, to_manifold
    from bipcad.decompose.cuts import split

    foot = to_manifold(*_arrays(shapes.box((8, 8, 2), center=(0, 0, -1))))
    tube = to_manifold(*_arrays(shapes.cylinder(2.0, 3.0, 24, center=(0, 0, 1.5))))
    hole = to_manifold(*_arrays(shapes.cylinder(1.0, 3.2, 24, center=(0, 0, 1.5))))
    ring = tube - hole
    part = foot + ring
    upper = split(part, (0.0, 0.0, 1.0), 0.0, faces=True)
    lower = split(part, (0.0, 0.0, -1.0), 0.0, faces=True)
    assert len(upper) == 2 and len(lower) == 2  # each side of the plane, from both normals
    for sides in (upper, lower):
        top = max(sides, key=lambda h: h.bounding_box()[5])
        v, t = from_manifold(top)
        flat = np.all(np.abs(v[t][:, :, 2]) < 1e-12, axis=1)
        normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        assert np.all(normals[flat, 2] < 0), "a face at the cut that faces up: the foot's top left behind"
        assert math.isclose(top.volume(), ring.volume(), rel_tol=1e-9)


def _arrays(poly):
    return poly.vertices, poly.triangles
