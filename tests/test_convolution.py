"""Frames of one non-convex control among convex ones, from its triangles' operands
(``bipcad.exact.convolution.one_part``, issue 29): no convex decomposition.

What is shown here, against manifold3d's Minkowski sum made origin-safe
(``bipcad.verify.reference``; volume 1e-6, Hausdorff 1e-6 of the diagonal, supports):

* real parts from public repositories (tests/data: CAD STLs with holes, pockets,
  a hollow box; build123d's and CadQuery's example parts) with convex controls;
  frames from faces or their union, cells tested;
* three controls (the convex sum K(t) of two), a B-spline whose spans leave the
  part out (the convex controls alone), the part at either end;
* the union the route falls back on is the same solid;
* the route's size follows the part: a moved or scaled part has the same operands
  and carrying faces (hypothesis);
* the faces that carry are the part's own locally extreme features: a hole's wall
  (reflex edges) carries none outward, and ``convolution=False`` takes the convex
  pieces' route to the same solid.
"""
from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import Polyhedron, shapes
from bipcad.exact.exact_bip import ExactBIP
from bipcad.verify.reference import minkowski_manifold
from _oracles import signed_volume
from _solids import assert_same_solid

DATA = os.path.join(os.path.dirname(__file__), "data")


def part(path: str) -> Polyhedron:
    return Polyhedron.load(os.path.join(DATA, path))


def _placed(poly: Polyhedron, scale: float, offset) -> Polyhedron:
    m = np.eye(4) * scale
    m[3, 3] = 1.0
    m[:3, 3] = offset
    return poly.transformed(m)


def _box_near(poly: Polyhedron, frac=(0.2, 0.1, 0.15)) -> Polyhedron:
    lo, hi = poly.bounds
    d = float(np.linalg.norm(hi - lo))
    return shapes.box(tuple(f * d for f in frac), center=hi + d)


REAL = {
    "plate_holes+box": (lambda: part("meshes/trimesh/plate_holes.STL"), _box_near),
    "idler_riser+box": (lambda: part("meshes/trimesh/idler_riser.STL"), _box_near),
    "cray-hollow-box+box": (lambda: part("meshes/manifold/Cray_left.obj"), _box_near),
    "havocglass+octahedron": (lambda: part("meshes/manifold/Havocglass8_left.obj"),
                              lambda p: shapes.octahedron(0.1 * float(np.linalg.norm(p.bounds[1] - p.bounds[0])),
                                                          center=(-6, 2, 1))),
    "xyz-cube+box": (lambda: part("meshes/trimesh/20mm-xyz-cube.stl"), _box_near),
    "sloping_hole+box": (lambda: part("meshes/prusaslicer/sloping_hole.obj"), _box_near),
    # build123d's and CadQuery's own example parts (STL exports: tests/data/README.md)
    "cq-countersunk-holes+box": (lambda: part("meshes/cadquery/Ex019_Counter_Sunk_Holes.stl"), _box_near),
    "cq-lofts+box": (lambda: part("meshes/cadquery/Ex018_Making_Lofts.stl"), _box_near),
    "b3d-pillow-block+box": (lambda: part("meshes/build123d/pillow_block.stl"), _box_near),
}


@pytest.mark.parametrize("name", list(REAL))
def test_real_parts_with_a_convex_control_match_manifold3d(name):
    make, other = REAL[name]
    a = make()
    controls = [a, other(a)]
    exact = ExactBIP.build(controls)
    assert exact.convolution is not None and exact._pending is not None  # no pieces were made
    assert exact.estimate["operands"] == len(a.triangles)
    for t in ((0.3, 0.7) if len(a.triangles) < 1500 else (0.6,)):
        w = exact.weights(t)
        ours = exact.solid(t)
        assert exact.last_frame_method.startswith("convolution")
        assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


def test_copies_of_one_flat_face_fall_in_one_plane():
    """build123d's vase (3,844 triangles; its flat faces in many triangles each): the
    copies of one flat face in the operands are grouped by the face's own normal, so the
    frame closes from faces. Grouped by each copy's own (Newell's) normal, which differ
    in the last bits, this frame took manifold3d's union of the operands."""
    a = part("meshes/build123d/vase.stl")
    controls = [a, _box_near(a)]
    exact = ExactBIP.build(controls)
    w = exact.weights(0.6)
    ours = exact.solid(0.6)
    assert exact.last_frame_method == "convolution"
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


def test_the_part_between_two_convex_controls_and_at_the_ends():
    a = part("meshes/prusaslicer/cube_with_concave_hole.obj")
    controls = [shapes.box((3, 2, 1), center=(-10, 0, 0)), a, shapes.octahedron(2.0, center=(5, 5, 5))]
    exact = ExactBIP.build(controls)
    assert exact.convolution is not None and exact.convolution.a == 1
    for t in (0.25, 0.6):
        w = exact.weights(t)
        assert_same_solid(exact.solid(t), minkowski_manifold(controls, w), controls, w)
    for t, k in ((0.0, 0), (1.0, 2)):  # a control alone
        v, tri = exact.solid_arrays(t)
        assert exact.last_frame_method == "control"
        assert abs(signed_volume(v, tri) - controls[k].volume) <= 1e-12 * controls[k].volume


def test_b_spline_spans_without_the_part_are_the_convex_sum():
    a = part("meshes/prusaslicer/cube_with_hole.obj")  # an extrusion: that route is asked off
    controls = [a, shapes.box((2, 1, 1), center=(3, 0, 0)), shapes.octahedron(1.5, center=(0, 4, 0)),
                shapes.box((1, 1, 3), center=(0, 0, 6))]
    exact = ExactBIP.build(controls, basis="bspline", degree=1, extrusions=False)
    assert exact.convolution is not None
    seen = set()
    for t in (0.2, 0.5, 0.8):
        w = exact.weights(t)
        ours = exact.solid(t)
        seen.add(exact.last_frame_method)
        assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)
    assert "convex" in seen and any(m.startswith("convolution") for m in seen)


def test_the_union_it_falls_back_on_is_the_same_solid(monkeypatch):
    import bipcad.exact.faces.boundary as ub

    a = part("meshes/prusaslicer/sloping_hole.obj")
    controls = [a, _box_near(a)]
    faces = ExactBIP.build(controls)
    t = 0.4
    w = faces.weights(t)
    ref = minkowski_manifold(controls, w)
    assert_same_solid(faces.solid(t), ref, controls, w)
    assert faces.last_frame_method == "convolution"
    monkeypatch.setattr(ub, "boundary_of", lambda *args, **kw: None)
    union = ExactBIP.build(controls)
    ours = union.solid(t)
    assert union.last_frame_method == "convolution-union"
    assert_same_solid(ours, ref, controls, w)


def test_a_real_frame_that_does_not_close_from_faces_takes_the_operands_it_needs():
    """angle_block (a 32-bit STL: its chamfers' facets are flat only to the file's last
    bits) with a box does not close from faces; its frame is the union of the operands
    whose carrying faces kept a region and of those round the faces' holes, checked at
    sample points: fewer than all, and the same solid."""
    a = part("meshes/trimesh/angle_block.STL")
    controls = [a, _box_near(a)]
    exact = ExactBIP.build(controls)
    t = 0.45
    w = exact.weights(t)
    ours = exact.solid(t)
    assert exact.last_frame_method == "convolution-union"
    assert exact.last_frame_operands < len(a.triangles) + 1
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


def test_the_pieces_route_on_request_gives_the_same_solid():
    a = part("meshes/prusaslicer/cube_with_concave_hole.obj")
    controls = [a, shapes.octahedron(1.0, center=(-6, 2, 1))]
    conv = ExactBIP.build(controls)
    pieces = ExactBIP.build(controls, convolution=False, extrusions=False)
    assert pieces.convolution is None and pieces.pieces is not None
    x, y = conv.solid(0.5), pieces.solid(0.5)
    assert abs(x.volume - y.volume) <= 1e-9 * abs(y.volume)
    # the pieces wait for first use on the convolution's ExactBIP, then are the same decomposition
    assert len(conv.pieces[0]) == len(pieces.pieces[0])


def test_a_holes_wall_carries_nothing_outward():
    # a plate with a drilled hole: the hole's wall is concave, its edges reflex; an outward
    # normal of a face the wall's edges carry would point into the plate
    a = part("meshes/prusaslicer/cube_with_hole.obj")
    controls = [a, _box_near(a)]
    exact = ExactBIP.build(controls, extrusions=False)
    conv = exact.convolution
    span = conv._span_of((0, 1))
    lo, hi = a.bounds
    centre = 0.5 * (lo + hi)
    n = a.face_normals[a.triangle_faces]
    P = a.vertices[a.triangles]
    # the wall's triangles: their normals point at the hole's axis (z), towards the centre
    radial = (P.mean(axis=1) - centre)[:, :2]
    wall = (np.abs(n[:, 2]) < 1e-9) & (np.einsum("ij,ij->i", n[:, :2], radial) < 0)
    assert wall.any()
    topo = span.topology
    owner = np.searchsorted(topo.tstart, span.carrying, side="right") - 1
    v = topo.vertices(exact.weights(0.5)[[0, 1]])
    tri = v[topo.triangles[span.carrying]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    # every carrying face of a wall triangle's operand faces into the hole (its own normal's side)
    on_wall = wall[owner]
    assert on_wall.any()
    toward = np.einsum("ij,ij->i", normal[on_wall][:, :2], -radial[owner[on_wall]])
    assert np.all(toward > -1e-9)


@settings(max_examples=6, deadline=None)
@given(scale=st.sampled_from([1e-3, 0.5, 1.0, 37.0, 1e3]),
       offset=st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False)] * 3))
def test_placement_changes_neither_operands_nor_route(scale, offset):
    base = part("meshes/prusaslicer/sloping_hole.obj")
    moved = _placed(base, scale, offset)
    counts = []
    for a in (base, moved):
        exact = ExactBIP.build([a, _box_near(a)])
        span = exact.convolution._span_of((0, 1))
        counts.append((len(span.topology), int(span.topology.vstart[-1]), len(span.carrying)))
        exact.solid(0.5)
        counts[-1] += (exact.last_frame_method,)
    assert counts[0] == counts[1]
