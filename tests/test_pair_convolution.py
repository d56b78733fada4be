"""Frames of two non-convex controls from their reduced convolution
(``bipcad.exact.convolution.two_parts``, issue 29): no convex decomposition of either.

What is shown here, against manifold3d's Minkowski sum made origin-safe
(``bipcad.verify.reference``; volume 1e-6, Hausdorff 1e-6 of the diagonal, supports):

* pairs of non-convex shapes placed away from the origin (tori, an L-prism, a plate
  with a hole: flat faces parallel across the parts, ridges, holes), from faces and by
  the union the route falls back on, the same solid;
* a pair of real parts nobody here wrote (OpenSCAD's example016, manifold's
  Havocglass8: neither cuts into 64 pieces) through ``ExactBIP.build``, which then
  makes no pieces;
* the route's size follows the parts: moved and scaled parts have the same operands
  (hypothesis);
* its pieces hold what they must: each slab's pyramid lies in its part, and the frame
  helpers it needs (a thin cell gets a test point, a body covered twice is dropped, a
  cavity kept).
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import Polyhedron, shapes
from bipcad.core.bases import resolve_basis
from bipcad.core.manifold import to_manifold
from bipcad.exact.exact_bip import ExactBIP
from bipcad.exact.convolution.two_parts import PairConvolution
from bipcad.verify.reference import minkowski_manifold
from _solids import assert_same_solid

DATA = os.path.join(os.path.dirname(__file__), "data", "meshes")

PAIRS = {
    "torus+torus": lambda: [shapes.torus(2, 0.75, 8, 6), shapes.torus(1.5, 0.5, 8, 6, center=(3, 1, 0.5))],
    "l-prism+torus": lambda: [shapes.l_prism(center=(1, 2, 3)), shapes.torus(1.5, 0.5, 10, 6)],
    "plate+l-prism": lambda: [shapes.plate_with_hole(center=(0.3, 0, 0)), shapes.l_prism(center=(5, 5, 5))],
    "torus+plate": lambda: [shapes.torus(1.2, 0.4, 12, 8, center=(-2, 1, 0)),
                            shapes.plate_with_hole(center=(4, 4, 1))],
}


def _mesh(v, tri):
    import trimesh

    return trimesh.Trimesh(v, tri, process=False)


@pytest.mark.parametrize("name", list(PAIRS))
def test_pairs_of_non_convex_shapes_match_manifold3d(name):
    controls = PAIRS[name]()
    pair = PairConvolution(controls, resolve_basis("bezier"))
    assert pair.prepare()
    for t in (0.3, 0.8):
        w = np.array([1 - t, t])
        frame = pair.frame_arrays(w)
        assert frame.method == "pair-faces"  # every one of these closes from faces
        assert_same_solid(_mesh(frame.vertices, frame.triangles), minkowski_manifold(controls, w), controls, w)


def test_the_union_it_falls_back_on_is_the_same_solid():
    """The frame from the operands' union (and the parts moved into S(t)), its cells
    filled in passes, against the frame from faces: the L-prism's seams with the torus
    leaked one 0.8 % cell when the operands met along edges only. The union of only the
    operands whose carrying faces kept a region (what a frame that does not close from
    faces takes) is the same solid too, with fewer operands."""
    controls = PAIRS["l-prism+torus"]()
    pair = PairConvolution(controls, resolve_basis("bezier"))
    w = np.array([0.5, 0.5])
    faces = pair.frame_arrays(w)
    union = pair._union_frame(w)
    out, survivors = pair._from_faces(w)
    assert out is not None and 0 < len(survivors) < pair.counts["operands"]
    some = pair._union_frame(w, survivors)
    assert union.method == some.method == "pair-union" and faces.method == "pair-faces"
    assert some.operands == len(survivors) + 2 < union.operands
    ref = minkowski_manifold(controls, w)
    for f in (faces, union, some):
        assert_same_solid(_mesh(f.vertices, f.triangles), ref, controls, w)


def test_a_union_of_too_few_operands_is_caught_at_the_sample_points():
    """Two operands do not hold the boundary of S(t): their union with the parts moved
    into it misses most of the solid, the sample points see it, and the frame is the
    union of every operand."""
    from bipcad.exact.union.frame import agrees

    controls = PAIRS["plate+l-prism"]()
    pair = PairConvolution(controls, resolve_basis("bezier"))
    assert pair.prepare()
    w = np.array([0.4, 0.6])
    frame = pair._union_frame(w, np.array([0, 1]))
    assert frame.operands == pair.counts["operands"] + 2
    ref = minkowski_manifold(controls, w)
    assert_same_solid(_mesh(frame.vertices, frame.triangles), ref, controls, w)
    v, tri = np.asarray(ref.vertices), np.asarray(ref.faces)
    wholes = [(p.vertices, p.triangles) for p in controls]
    assert agrees(v, tri, wholes, w)
    centre = v.mean(axis=0)
    assert not agrees(centre + 0.97 * (v - centre), tri, wholes, w)  # 3 % smaller: some sample point sees it


def test_two_real_parts_through_exact_bip():
    a = Polyhedron.load(os.path.join(DATA, "openscad", "example016.stl"))
    b = Polyhedron.load(os.path.join(DATA, "manifold", "Havocglass8_left.obj")).translated(np.array([3.0, 1.0, 2.0]))
    controls = [a, b]
    exact = ExactBIP.build(controls)
    assert isinstance(exact.convolution, PairConvolution) and exact._pending is not None  # no pieces made
    assert exact.estimate["pairs"] and exact.estimate["operands"] == exact.convolution.counts["operands"]
    t = 0.7
    w = exact.weights(t)
    ours = exact.solid(t)
    assert exact.last_frame_method == "pair-faces"
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


def test_parts_that_cut_into_few_pieces_keep_the_pieces_route():
    controls = PAIRS["torus+torus"]()
    exact = ExactBIP.build(controls)
    assert exact.convolution is None and exact.pieces is not None


def _real_pair():
    """Two real parts (PrusaSlicer's sloping_hole, trimesh's 7_8ths_cube: a 32-bit file)."""
    return [Polyhedron.load(os.path.join(DATA, "prusaslicer", "sloping_hole.obj")),
            Polyhedron.load(os.path.join(DATA, "trimesh", "7_8ths_cube.stl")).translated(np.array([3.0, 1.0, 2.0]))]


@pytest.mark.parametrize("real", [False, True], ids=["l-prism+torus", "sloping_hole+7_8ths_cube"])
@settings(max_examples=6, deadline=None)
@given(scale=st.floats(0.05, 20.0), dx=st.floats(-500, 500), dy=st.floats(-500, 500), dz=st.floats(-500, 500))
def test_placement_does_not_change_the_operands(real, scale, dx, dy, dz):
    base = _real_pair() if real else PAIRS["l-prism+torus"]()
    m = np.eye(4) * scale
    m[3, 3] = 1.0
    m[:3, 3] = (dx, dy, dz)
    moved = [p.transformed(m) for p in base]
    counts = []
    for controls in (base, moved):
        pair = PairConvolution(controls, resolve_basis("bezier"))
        assert pair.prepare()
        counts.append(pair.counts)
    assert counts[0] == counts[1]


def test_each_slab_pyramid_lies_in_its_part():
    from bipcad.exact.convolution.pair_features import Side
    from bipcad.exact.convolution.pair_slabs import face_pieces, pyramid_under

    for part in (shapes.plate_with_hole(center=(0.3, 0, 0)), Polyhedron.load(os.path.join(DATA, "openscad", "example016.stl"))):
        side = Side(part)
        solid = to_manifold(part.vertices, part.triangles)
        tf = part.triangle_faces
        checked = 0
        for f in range(len(part.face_normals)):
            tris = np.flatnonzero(tf == f)
            if len(tris) < 2:
                continue
            for cycle in face_pieces(side, tris, part.face_normals[f]):
                y = pyramid_under(side, cycle, part.face_normals[f])
                assert y is not None
                from scipy.spatial import ConvexHull

                hull = ConvexHull(y)
                pyr = to_manifold(y, _outward(y, hull.simplices))
                assert pyr.volume() > 0
                assert (pyr - solid).volume() <= 1e-9 * pyr.volume()
                checked += 1
        assert checked > 0


def _outward(points, simplices):
    c = points.mean(axis=0)
    p = points[simplices]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", n, p[:, 0] - c) < 0
    out = simplices.copy()
    out[flip] = out[flip][:, ::-1]
    return out


def test_a_thin_cell_gets_a_test_point():
    """A cell 0.006 thick and 100 across: 1e-4 of its size (0.013) behind its largest
    faces is past its far side; halfway across is inside (a sheet between two parts'
    operands, 0.06 thick and 100 across, was left out before)."""
    from bipcad.core.triangles import winding_numbers
    from bipcad.exact.union.cells import Cell, cell_point

    box = shapes.box((100.0, 80.0, 0.006), center=(5, 5, 5))
    v, tri = box.vertices, box.triangles
    cell = Cell(v, tri, np.ones(len(tri), dtype=bool), float(box.volume))  # faces point out of the cell
    x = cell_point(cell, 1e-6 * 128.0)
    assert x is not None
    assert abs(winding_numbers(v, tri, x[None])[0] - 1.0) < 1e-9


def test_a_body_covered_twice_is_dropped_and_a_cavity_kept():
    from bipcad.exact.union.cells import shells
    from bipcad.exact.union.frame import _without_slivers

    outer = shapes.box((4.0, 4.0, 4.0), center=(10, 0, 0))
    inner = shapes.box((1.0, 1.0, 1.0), center=(10, 0, 0))
    for tri_inner, expect in ((inner.triangles, 4.0 ** 3), (inner.triangles[:, ::-1], 4.0 ** 3 - 1.0)):
        v = np.vstack([outer.vertices, inner.vertices])
        tri = np.vstack([outer.triangles, tri_inner + len(outer.vertices)])
        labels = shells(v, tri)
        v2, t2 = _without_slivers(v, tri, 1e-12, 10.0, labels)
        assert abs(_mesh(v2, t2).volume - expect) < 1e-9


REAL_UNION = {  # real parts whose frames do not close from faces at these t (PrusaSlicer's and trimesh's test parts)
    "7_8ths_cube+overhang": (("trimesh", "7_8ths_cube.stl"), ("prusaslicer", "overhang.obj"), 0.3),
    "ipadstand+7_8ths_cube": (("prusaslicer", "ipadstand.obj"), ("trimesh", "7_8ths_cube.stl"), 0.8),
}


@pytest.mark.parametrize("name", list(REAL_UNION))
def test_real_frames_that_do_not_close_from_faces(name):
    """Where the faces leave a hole, the union of the operands that kept a region and of
    those round the hole is the solid (7_8ths_cube with overhang lost a 20 mm^3 cell when
    the operands round the hole were left out), and so is the union of every operand (it
    kept cracks of no thickness between touching operands as cavities: walls 4-13 mm
    inside the solid)."""
    (da, fa), (db, fb), t = REAL_UNION[name]
    controls = [Polyhedron.load(os.path.join(DATA, da, fa)),
                Polyhedron.load(os.path.join(DATA, db, fb)).translated(np.array([3.0, 1.0, 2.0]))]
    pair = PairConvolution(controls, resolve_basis("bezier"))
    w = np.array([1 - t, t])
    frame = pair.frame_arrays(w)
    assert frame.method == "pair-union" and frame.operands < pair.counts["operands"] + 2
    ref = minkowski_manifold(controls, w)
    for f in (frame, pair._union_frame(w)):
        assert_same_solid(_mesh(f.vertices, f.triangles), ref, controls, w)


def test_a_crack_of_no_thickness_is_not_kept_as_a_cavity():
    """A cavity thinner on average than a test point needs (1e-6 of the diagonal) is a
    crack and leaves the frame; a thin but real cavity stays."""
    from bipcad.exact.union.cells import shells
    from bipcad.exact.union.frame import _without_slivers

    outer = shapes.box((10.0, 10.0, 10.0))
    for thickness, kept in ((1e-7, False), (1e-2, True)):
        inner = shapes.box((6.0, 6.0, thickness))
        v = np.concatenate([outer.vertices, inner.vertices])
        tri = np.concatenate([outer.triangles, inner.triangles[:, ::-1] + len(outer.vertices)])
        diag = float(np.linalg.norm(np.ptp(v, axis=0)))
        out_v, out_tri = _without_slivers(v, tri, 1e-12 * diag ** 3, diag, shells(v, tri))
        assert (len(out_tri) == len(tri)) == kept
        assert len(out_tri) >= len(outer.triangles)
